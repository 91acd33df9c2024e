"""The spatial ACROBOTER (model acroboter_spatial, scenarios spatial and spatial_ramps):
the issue's conventions, hand statics, and backends agreeing."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import servoctc
from servoctc import Newton
from servoctc.analysis import equilibrium
from servoctc.model.library import read_builtin
from servoctc.scenario.files import load_scenario

G, M_CC, M_SU, R_A, H_CC = 9.81, 0.5, 9.3, 0.2, 0.8
DEG = np.pi / 180


@pytest.fixture(scope="module")
def model_file():
    return read_builtin("acroboter_spatial")


def pose(model_file, O=(0.0, 0.0, -1.5), psi=0.0, tilt=None, P1=(0.0, 0.0), P2=None):
    """Coordinates of the issue's geometry: O, rotation Rz(psi) (times ``tilt``)."""
    R = Rotation.from_euler("z", psi).as_matrix()
    if tilt is not None:
        R = R @ tilt
    O = np.array(O)
    A = [O + R_A * R @ np.array([np.cos(t), np.sin(t), 0.0]) for t in np.array([0, 120, 240]) * DEG]
    P2 = O + np.array([0, 0, H_CC]) if P2 is None else np.array(P2)
    vals = [*P1, *P2, *A[0], *A[1], *A[2], *R[:, 2]]
    return np.array(vals), R


def test_conventions_points_outputs_and_thrust_directions(model_file):
    md = model_file.model
    assert md.n == 17 and md.m == 6 and len(md.input_names) == 9
    assert md.n - md.m == 11  # 2 + 3 + 6 DoF
    assert md.input_names == ("F_Lx", "F_Ly", "F_1", "F_2", "F_3", "F_4", "F_T1", "F_T2", "F_T3")
    assert md.output_names == (
        "x_CU", "y_CU", "h_CC", "x_SU", "y_SU", "z_SU", "tilt_x", "tilt_y", "yaw"
    )  # fmt: skip
    tilt = Rotation.from_rotvec([0.05, -0.03, 0.0]).as_matrix()
    q, R = pose(model_file, O=(0.1, -0.2, -1.3), psi=0.4, tilt=tilt, P1=(0.3, 0.1))
    np.testing.assert_allclose(md.phi(q), 0, atol=1e-15)
    pos = md.positions(q)
    O = np.array([0.1, -0.2, -1.3])
    e1, e2, e3 = R.T
    np.testing.assert_allclose(pos["P1"], [0.3, 0.1, 0.0])
    np.testing.assert_allclose(pos["SU.O"], O, atol=1e-15)
    np.testing.assert_allclose(pos["SU.C"], O - 0.05 * e3, atol=1e-15)
    for k, phi in enumerate((60, 180, 300)):
        c, s = np.cos(phi * DEG), np.sin(phi * DEG)
        np.testing.assert_allclose(pos[f"SU.T{k + 1}"], O + 0.25 * (c * e1 + s * e2), atol=1e-15)
    np.testing.assert_allclose(md.orientations(q)["SU"], R, atol=1e-15)
    g = md.g(q)
    np.testing.assert_allclose(g[:6], [0.3, 0.1, H_CC, *O], atol=1e-15)
    np.testing.assert_allclose(g[6:8], e3[:2], atol=1e-15)
    assert g[8] == pytest.approx(np.arctan2(e1[1], e1[0]), abs=1e-15)
    # a thrust's column of H gives the virtual power of the force F t_k at T_k
    rng = np.random.default_rng(0)
    w, v0 = rng.normal(size=(2, 3))
    X = q.reshape(-1)[5:].reshape(4, 3)
    qdot = np.concatenate([[0, 0, 0, 0, 0], *(v0 + np.cross(w, X[j] - O) for j in range(3)),
                           np.cross(w, X[3])])  # fmt: skip
    H = md.H(q)
    for k, phi in enumerate((60, 180, 300)):
        t_k = -np.sin(phi * DEG) * e1 + np.cos(phi * DEG) * e2  # counter-clockwise from above
        v_T = v0 + np.cross(w, pos[f"SU.T{k + 1}"] - O)
        assert H[:, 6 + k] @ qdot == pytest.approx(t_k @ v_T, rel=1e-12)
    # the cables in 3D: F_k pulls P2 towards A_k and A_k towards P2 with the actual direction
    qdot_all = rng.normal(size=md.n)
    v = dict(zip(("P2", "A1", "A2", "A3"), (qdot_all[2:5], *qdot_all[5:14].reshape(3, 3)),
                 strict=True))  # fmt: skip
    for k, a in enumerate(("A1", "A2", "A3")):
        n = (pos[a] - pos["P2"]) / np.linalg.norm(pos[a] - pos["P2"])
        assert H[:, 3 + k] @ qdot_all == pytest.approx(n @ (v["P2"] - v[a]), rel=1e-12)
    n1 = (pos["P2"] - pos["P1"]) / np.linalg.norm(pos["P2"] - pos["P1"])
    v1 = np.array([qdot_all[0], qdot_all[1], 0.0])
    assert H[:, 2] @ qdot_all == pytest.approx(n1 @ (v1 - v["P2"]), rel=1e-12)
    # each thrust's yaw moment about e3 through O: +0.25 N m per N (counter-clockwise from
    # above), the virtual power of a unit yaw rate about e3
    yaw_rate = np.concatenate([np.zeros(5), *(np.cross(e3, X[j] - O) for j in range(3)), e3 * 0])
    for k in range(3):
        assert H[:, 6 + k] @ yaw_rate == pytest.approx(0.25, rel=1e-12)


def test_statics_at_the_start_pose_equal_hand_statics(model_file):
    md = model_file.model
    p = np.array([0, 0, H_CC, 0, 0, -1.5, 0, 0, 0.0])
    eq = equilibrium(md, p, model_file.reference_pose)
    ell = np.hypot(H_CC, R_A)
    F = dict(zip(md.input_names, eq.u, strict=True))
    assert F["F_1"] == pytest.approx((M_CC + M_SU) * G, rel=1e-12)
    for k in ("F_2", "F_3", "F_4"):
        assert F[k] == pytest.approx(M_SU * G * ell / (3 * H_CC), rel=1e-12)
    for k in ("F_Lx", "F_Ly", "F_T1", "F_T2", "F_T3"):
        assert abs(F[k]) < 1e-10
    np.testing.assert_allclose(eq.q, model_file.reference_pose, atol=1e-12)


@pytest.fixture(scope="module")
def spatial_runs():
    case = load_scenario("scenarios/spatial.toml")
    out = {"vm": case.replace(backend="vm").run()}
    return case, out


@pytest.mark.slow
def test_backends_and_finite_difference_jacobian_agree(spatial_runs):
    """VM, compiled (first build: tens of seconds) and the finite-difference Jacobian."""
    case, runs = spatial_runs
    runs = dict(runs)
    runs["vm_fd"] = case.replace(backend="vm", solver=Newton(jacobian="finite-difference")).run()
    if servoctc.backends.compiled.compiler_available():
        runs["compiled"] = case.run()
        assert runs["compiled"].info["controller"]["backend"] == "compiled"
    ref = runs["vm"]
    assert ref.success and len(ref) == 801
    for name, res in runs.items():
        assert res.success, name
        assert np.max(np.abs(res.q - ref.q)) < 1e-9, name
        assert np.max(np.abs(res.u - ref.u)) < 1e-6, name
    if "compiled" in runs:
        assert np.array_equal(runs["compiled"].newton_iters, ref.newton_iters)


def test_spatial_task_is_tracked_with_taut_cables(spatial_runs):
    _, runs = spatial_runs
    res = runs["vm"]
    s = res.summary()
    assert min(s["min_cable_tension"].values()) >= 5.0
    final = res.phis[-1]
    assert np.max(np.abs(final)) < 5e-3  # converged to the final pose by t = 8 s
    # the final pose in world coordinates: O at (0.2, 0.15, -1.1), yaw 30 deg, level
    df = res.to_pandas()
    last = df.iloc[-1]
    assert last["pos_O_x"] == pytest.approx(0.2, abs=5e-3)
    assert last["pos_O_y"] == pytest.approx(0.15, abs=5e-3)
    assert last["pos_O_z"] == pytest.approx(-1.1, abs=5e-3)
    yaw = np.arctan2(last["R_SU_21"], last["R_SU_11"])
    assert yaw == pytest.approx(30 * DEG, abs=5e-3)
    assert abs(last["R_SU_13"]) < 1e-3 and abs(last["R_SU_23"]) < 1e-3
    assert np.max(np.abs(res.phi)) < 1e-6  # the rigid-body constraints hold


#: the planar paper gains (scenarios/paper.toml) mapped onto the 3D coordinates: x1 -> x1,
#: y1; x2 -> x2, y2; z2 -> z2; x3, x4 -> the plate points' x and y; z3, z4 -> their z and
#: the normal e3 (the planar model has no e3: it takes the plate points' z gains)
PLANAR_KP = dict(x1=150, y1=150, x2=0, y2=0, z2=10, e3x=3, e3y=3, e3z=3)
PLANAR_KD = dict(x1=1000, y1=1000, x2=0.5, y2=0.5, z2=10, e3x=20, e3y=20, e3z=20)
for _k in (1, 2, 3):
    PLANAR_KP.update({f"xA{_k}": 1, f"yA{_k}": 1, f"zA{_k}": 3})
    PLANAR_KD.update({f"xA{_k}": 15, f"yA{_k}": 15, f"zA{_k}": 20})


def test_tuned_gains_are_stable_along_the_whole_task():
    """Spectral radius <= 0.995 at the start, the final pose and 21 poses along the path
    (the task frozen at p(T), T = 2, 2.1, ..., 4 s); the planar paper gains mapped onto
    the 3D coordinates are stable too but much slower (radius ~0.9996)."""
    from servoctc.analysis.stability import _scenario_map, analyze

    case = load_scenario("scenarios/spatial.toml")
    assert case.KP.shape == (17, 17)  # the full LQR design of `servoctc tune`
    poses = ["start", "final", *np.linspace(2.0, 4.0, 21)]
    cmap = _scenario_map(case)
    radii = [analyze(case, p, closed_loop=cmap).spectral_radius for p in poses]
    assert max(radii) <= 0.995
    coords = case.model.coordinates
    KP = np.diag([float(PLANAR_KP[c]) for c in coords])
    KD = np.diag([float(PLANAR_KD[c]) for c in coords])
    cmap_p = _scenario_map(case, KP, KD)
    planar = [analyze(case, p, KP=KP, KD=KD, closed_loop=cmap_p).spectral_radius
              for p in ("start", "final")]  # fmt: skip
    assert 0.999 < min(planar) and max(planar) < 1.0


def test_ramps_scenario_pushes_only_at_the_ramps_end_as_the_paper():
    """With the paper's C0 ramps the inputs jump where the ramps stop (t = 4 s): the cables
    would push for that one step, as they do in the planar paper case; elsewhere they pull."""
    case = load_scenario("scenarios/spatial_ramps.toml")
    res = case.replace(backend="vm").run()
    assert res.success
    pushes = res.summary()["cable_push_intervals"]
    assert set(pushes) == {"F_1", "F_2", "F_3", "F_4"}
    assert all(iv == [[4.0, 4.01]] for iv in pushes.values()), pushes
    assert np.max(np.abs(res.phis[-1])) < 5e-3


def test_motion_figure_of_a_spatial_run_has_the_3d_view_and_projections(spatial_runs):
    _, runs = spatial_runs
    res = runs["vm"]
    fig = res.plot("motion")
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[:3] == ["(a) stroboscopic motion", "(a1) top view (x-y)", "(a2) side view (x-z)"]
    assert fig.axes[0].name == "3d"
    # the traced point's path in the top view is O's (x, y), in the side view its (x, z)
    O = res.points["SU.O"]
    top = next(ln for ln in fig.axes[1].lines if ln.get_color() == "tab:red")
    side = next(ln for ln in fig.axes[2].lines if ln.get_color() == "tab:red")
    np.testing.assert_array_equal(top.get_xydata(), O[:, :2])
    np.testing.assert_array_equal(side.get_xydata(), O[:, [0, 2]])


def test_cli_runs_the_spatial_scenario_and_bench_rejects_an_unknown_model(tmp_path):
    from tests.helpers import servoctc as cli

    out = tmp_path / "spatial"
    p = cli("run", "scenarios/spatial.toml", "--t-final", "0.5", "--out", str(out), "--no-figure")
    assert p.returncode == 0, p.stderr
    import pandas as pd

    df = pd.read_csv(out / "result.csv")
    cols = [c for c in df.columns if c.startswith(("pos_", "R_"))]
    assert cols[:3] == ["pos_P1_x", "pos_P1_y", "pos_P1_z"]
    assert cols[-9:] == [f"R_SU_{r}{c}" for r in (1, 2, 3) for c in (1, 2, 3)]
    assert {"pos_O_z", "pos_C_z", "pos_T1_x", "pos_A3_y"} <= set(cols)
    np.testing.assert_allclose(df["pos_C_z"], df["pos_O_z"] - 0.05 * df["R_SU_33"], atol=1e-12)
    p = cli("bench", "--model", "quadcopter")
    assert p.returncode == 2 and "--model 'quadcopter' is invalid" in p.stderr
