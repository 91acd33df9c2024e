"""Linearised closed loop: exact Jacobian against finite differences of the one-step map,
gain-independent eigenvalues against their closed forms, and the predicted growth of
the paper's final pose against a long simulation."""

from __future__ import annotations

import doctest
import json
import math

import numpy as np
import pytest

import servoctc.analysis.stability as an
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.cli import main


@pytest.fixture(scope="module")
def scenario():
    return paper_scenario()


@pytest.fixture(scope="module")
def cmap(scenario):
    return an._scenario_map(scenario)


def _fd(cmap, x, z, p, eps=1e-6):
    A = np.zeros((x.size, x.size))
    for j in range(x.size):
        d = np.zeros(x.size)
        d[j] = eps
        A[:, j] = (cmap.step(x + d, z, p) - cmap.step(x - d, z, p)) / (2 * eps)
    return A


def test_equilibrium_is_a_fixed_point_with_the_statics_of_the_paper(scenario, cmap):
    eq = an.equilibrium(scenario.model, scenario.reference(0.0), scenario.qd0)
    np.testing.assert_allclose(eq.q, scenario.qd0, atol=1e-12)  # symmetric start, x2 = 0
    g = 9.81
    # the main cable carries connector and swinging unit; nothing pushes sideways
    assert eq.u[1] == pytest.approx((0.5 + 9.3) * g, rel=1e-12)
    assert abs(eq.u[0]) < 1e-9 and abs(eq.u[4]) < 1e-9
    x, z = cmap.equilibrium_point(eq)
    np.testing.assert_allclose(cmap.step(x, z, eq.p), x, atol=1e-12)


def test_final_pose_statics_independent(scenario):
    """Connector in balance under its three cable forces and weight (numpy, from geometry)."""
    eq = an.equilibrium(scenario.model, scenario.reference(6.0), scenario.qd0)
    x1, x2, z2, x3, z3, x4, z4 = eq.q
    FL, F1, F2, F3, FT = eq.u
    P1, P2, P3, P4 = map(np.array, ((x1, 0.0), (x2, z2), (x3, z3), (x4, z4)))

    def pull(a, b, T):  # force on a from a cable to b
        return T * (b - a) / np.linalg.norm(b - a)

    f_cc = pull(P2, P1, F1) + pull(P2, P3, F2) + pull(P2, P4, F3) + np.array([0.0, -0.5 * 9.81])
    np.testing.assert_allclose(f_cc, 0.0, atol=1e-9)
    assert FL + FT == pytest.approx(0.0, abs=1e-9)  # whole robot: horizontal balance
    assert (x1, z2, (x3 + x4) / 2, (z3 + z4) / 2) == pytest.approx((0.4, -0.5, 0.2, -1.1))
    assert 0.25 < x2 < 0.35  # the connector hangs towards the climbing unit


@pytest.mark.parametrize("pose", ["start", "final"])
def test_jacobian_matches_finite_differences_at_equilibria(scenario, cmap, pose):
    _, T = an.resolve_pose(scenario, pose)
    eq = an.equilibrium(scenario.model, scenario.reference(T), scenario.qd0)
    x, z = cmap.equilibrium_point(eq)
    A = cmap.jacobian(x, z, eq.p)
    np.testing.assert_allclose(A, _fd(cmap, x, z, eq.p), atol=2e-6 * np.abs(A).max())


def test_jacobian_along_the_run_matches_finite_differences(paper_result, cmap):
    (a,) = an.analyze_run(paper_result, cmap, [3.0])
    i = 300
    r = paper_result
    x = np.concatenate([r.q[i], r.qdot[i], r.qd[i], r.yd[i]])
    z = np.concatenate([r.qd[i + 1], r.yd[i + 1], r.u[i], r.lam_d[i]])
    p = cmap.model.g(r.qd[i + 1])
    nxt = cmap.step(x, z, p)
    np.testing.assert_allclose(nxt[14:], np.concatenate([r.qd[i + 1], r.yd[i + 1]]), atol=1e-9)
    np.testing.assert_allclose(nxt[:14], np.concatenate([r.q[i + 1], r.qdot[i + 1]]), atol=1e-9)
    np.testing.assert_allclose(a.A, _fd(cmap, x, z, p), atol=2e-6 * np.abs(a.A).max())
    assert not a.classified and a.modes[0].kind == "full"


def test_spectrum_decomposes_into_baumgarte_zero_and_physical_parts(scenario):
    a = an.analyze(scenario, "start")
    md = scenario.model
    assert a.zero_eigenvalues == 2 * (md.l + md.m) == 12
    assert a.decomposition_error < 1e-6
    # Baumgarte: RK4's stability polynomial at h*lambda, lambda = -alpha +- i sqrt(beta^2-alpha^2)
    al, be, h = scenario.baumgarte.alpha, scenario.baumgarte.beta, scenario.h
    zl = h * complex(-al, math.sqrt(be**2 - al**2))
    mu = 1 + zl + zl**2 / 2 + zl**3 / 6 + zl**4 / 24
    (b,) = [m for m in a.modes if m.kind == "baumgarte"]
    assert b.eigenvalue == pytest.approx(mu, abs=1e-9)
    assert a.spectral_radius_baumgarte == pytest.approx(abs(mu), abs=1e-9)
    phys = [m for m in a.modes if m.kind == "physical"]
    # 14 physical eigenvalues: conjugate pairs are one mode each
    n_eig = sum(2 if abs(m.eigenvalue.imag) > 1e-12 else 1 for m in phys)
    assert n_eig == 2 * (md.n - md.m) + 2 * (md.n - md.l - md.m) == 14
    assert a.spectral_radius == pytest.approx(max(a.spectral_radius_physical, abs(mu)))


def test_paper_gains_start_stable_final_unstable(scenario):
    s, f = an.analyze(scenario, "start"), an.analyze(scenario, "final")
    assert s.stable and 0.999 < s.spectral_radius < 1.0
    lead = s.modes[0]  # the connector's lightly damped horizontal swing
    assert lead.shape["x2"] == 1.0 and 3.0 < lead.frequency_hz < 4.0 and lead.damping_ratio < 0.01
    assert not f.stable and f.spectral_radius > 1.004
    grow = f.modes[0]
    assert grow.eigenvalue.imag == 0 and grow.time_constant_s < 0 and grow.shape["z3"] == 1.0


@pytest.mark.slow
def test_predicted_growth_at_final_pose_matches_a_simulation(scenario):
    """Started on the unstable eigenvector of the paper's final pose, the nonlinear loop
    moves away at the rate |mu| per step predicted by the linearisation."""
    from servoctc import Reference
    from servoctc.simulation import simulate

    f = an.analyze(scenario, "final")
    lead = f.modes[0]
    assert lead.eigenvalue.imag == 0 and lead.abs > 1
    eq = an.equilibrium(scenario.model, scenario.reference(6.0), scenario.qd0)
    x_star = np.concatenate([eq.q, np.zeros(7), eq.q, np.zeros(7)])
    v = np.real(lead.vector)
    v = 1e-5 * v / np.abs(v).max()
    x0 = x_star + v
    md = scenario.model
    ref = Reference(dict(zip(md.output_names, map(float, eq.p), strict=True)))
    ctrl, plant = scenario.controller(), scenario.plant()
    res = simulate(
        md,
        ctrl,
        plant,
        ref,
        t_final=3.0,
        q0=x0[:7],
        qdot0=x0[7:14],
        qd0=x0[14:21],
        yd0=x0[21:],
        constraint_tol=1e-8,
    )
    X = np.hstack([res.q, res.qdot, res.qd, res.yd]) - x_star
    d = np.linalg.norm(X, axis=1)
    measured = (d[300] / d[100]) ** (1 / 200)  # per step, between t = 1 s and 3 s
    assert measured == pytest.approx(lead.abs, abs=2e-5)
    assert d[300] / d[0] > 2  # it did grow: the loop is unstable there


def test_mode_conversions():
    h, zeta, wn = 0.01, 0.1, 2 * math.pi * 3.0
    s = complex(-zeta * wn, wn * math.sqrt(1 - zeta**2))
    m = an.Mode(complex(np.exp(s * h)), "physical", h)
    assert m.frequency_hz == pytest.approx(3.0 * math.sqrt(1 - zeta**2))
    assert m.damping_ratio == pytest.approx(zeta)
    assert m.time_constant_s == pytest.approx(1 / (zeta * wn))
    z = an.Mode(0j, "physical", h)
    assert (z.time_constant_s, z.damping_ratio, z.frequency_hz) == (0.0, 1.0, 0.0)


def test_result_object(scenario):
    a = an.analyze(scenario, 3.0)
    d = a.to_dict()
    assert d["pose"] == 3.0 and json.loads(json.dumps(d))["stable"] == a.stable
    df = a.to_pandas()
    assert len(df) == len(a.modes) and "shape_x2" in df
    assert df["abs"].is_monotonic_decreasing
    fig = a.plot()
    assert fig.axes[0].get_aspect() == 1.0


def test_analyze_json_cli(capsys):
    assert main(["analyze", "--pose", "final", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"pose", "spectral_radius", "stable", "equilibrium", "modes"}
    assert out["pose"] == "final" and out["stable"] is False
    assert out["spectral_radius"] == pytest.approx(1.00471, abs=1e-5)
    assert out["equilibrium"]["x1"] == pytest.approx(0.4)
    assert set(out["modes"][0]) == {"abs", "frequency_hz", "damping_ratio", "shape"}
    assert set(out["modes"][0]["shape"]) == {"x1", "x2", "z2", "x3", "z3", "x4", "z4"}
    assert main(["analyze", "--pose", "2.5", "--json", "--details", "--modes", "2"]) == 0
    det = json.loads(capsys.readouterr().out)
    assert det["pose"] == 2.5 and len(det["modes"]) == 2 and "time_constant_s" in det["modes"][0]
    assert det["spectral_radius_baumgarte"] == pytest.approx(0.6702, abs=1e-4)
    assert main(["analyze", "--pose", "soon", "--json"]) == 2


def test_bad_pose_and_root_errors(scenario, cmap):
    with pytest.raises(an.ModelError, match="pose"):
        an.resolve_pose(scenario, "later")
    eq = an.equilibrium(scenario.model, scenario.reference(0.0), scenario.qd0)
    x, z = cmap.equilibrium_point(eq)
    with pytest.raises(an.ModelError, match="not a root"):
        cmap.jacobian(x, z + 0.1, eq.p)


def test_analysis_is_of_the_nominal_loop(scenario):
    from servoctc import BaumgartePlant
    from servoctc.cases.acroboter_planar import AcroboterParameters, build_model

    heavy = BaumgartePlant(build_model(AcroboterParameters(m_su=12.0)))
    cmap = an.ClosedLoopMap(scenario.controller(), heavy)
    with pytest.raises(an.ModelError, match="not at rest in the plant"):
        an.analyze(scenario, "start", closed_loop=cmap)


def test_doctests():
    failed, attempted = doctest.testmod(an)
    assert attempted > 0 and failed == 0


def test_analysis_tuning_limits_do_not_import_plotting():
    import subprocess
    import sys

    code = (
        "import sys\nfrom servoctc.cases.acroboter_planar import paper_scenario\n"
        "from servoctc import analysis\n"
        "from servoctc.analysis import feasibility, tuning\n"
        "sc = paper_scenario(t_final=0.05)\nanalysis.analyze(sc, 'final')\n"
        "feasibility.feasibility(sc)\ntuning.grid_spectral_radii(sc, levels=2)\n"
        "bad = [m for m in sys.modules if m.startswith('matplotlib')]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
