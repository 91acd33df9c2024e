"""The spatial ACROBOTER (model acroboter_spatial, scenarios spatial and spatial_ramps):
the issue's conventions, hand statics, and backends agreeing."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import servoctc
from servoctc import NewtonOptions
from servoctc.analysis.stability import equilibrium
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
    out["vm_fd"] = case.replace(
        backend="vm", newton=NewtonOptions(jacobian="finite-difference")
    ).run()
    if servoctc.backends.compiled.compiler_available():
        out["compiled"] = case.run()
    return case, out


def test_backends_and_finite_difference_jacobian_agree(spatial_runs):
    _, runs = spatial_runs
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
