r"""The stable inverse over the horizon (servoctc.inversion, ``servoctc invert``) against
a closed form, the forward method and an open-loop simulation of the plant.

The closed form of ``two_mass_nmp``
-----------------------------------
The model (``servoctc/model/library/two_mass_nmp.toml``): masses ``m1`` at ``x1`` and
``m2`` at ``x2`` joined by a spring-damper (``k``, ``d``, rest length ``L0``), the force
``F`` on ``x1``, the output ``y = (1 - alpha) x1 + alpha x2``; no gravity. With the
deflection ``e = x2 - x1 - L0``::

    m1 x1'' = F + k e + d e'          m2 x2'' = -k e - d e'

Holding ``y = p(t)`` gives ``x1 = p - alpha (L0 + e)``, ``x2 = p + (1 - alpha)(L0 + e)``,
and the second mass's equation becomes the zero dynamics driven by ``p''``::

    a e'' + d e' + k e = -m2 p'',        a = m2 (1 - alpha)

With ``alpha = 1.5`` (``a = -0.5``) its roots are ``s_s = 0.1 - sqrt(2.01) = -1.3177``
and ``s_u = 0.1 + sqrt(2.01) = +1.5177`` 1/s. The only bounded solution is the two-sided
convolution ``e = G * (-m2 p'')`` with the Green's function of ``a D^2 + d D + k``
that decays both ways::

    G(t) = c exp(s_s t)   (t >= 0)        G(t) = c exp(s_u t)   (t < 0)

continuous at 0, with the jump ``a (G'(0+) - G'(0-)) = 1`` of its slope:
``c = 1 / (a (s_s - s_u))`` (= 0.7053). So, for ``p''`` nonzero on ``[t1, t2]`` only::

    e(t)  = -m2 c [ int_{t1}^{min(t, t2)} exp(s_s (t - tau)) p''(tau) dtau
                    + int_{max(t, t1)}^{t2} exp(s_u (t - tau)) p''(tau) dtau ]
    e'(t) = the same with s_s exp(...) and s_u exp(...) (G is continuous)
    e''   = (-m2 p'' - d e' - k e) / a
    F     = m1 x1'' + m2 x2'' = (m1 + m2) p'' + (m2 (1 - alpha) - m1 alpha) e''

Before ``t1`` only the unstable exponential acts (``e ~ exp(s_u t)``: pre-actuation),
after ``t2`` only the stable one (post-actuation). The integrals are evaluated by
40-point Gauss-Legendre on each piece (the integrand is a polynomial times an
exponential: exact to round-off). On a finite horizon the closed form meets the
boundary conditions of the stable inverse exactly (before ``t1`` it is a pure unstable
mode, after ``t2`` a pure stable one), so the discrete inverse converges to it however
little room the horizon leaves; the room only decides how far from rest the inverse is
at ``t = 0`` and ``t_final``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import servoctc
from servoctc import ConvergenceError, Reference, smoothstep
from servoctc._core.fastcall import mapped
from servoctc.analysis.zero_dynamics import scenario_zero_dynamics
from servoctc.cli import main
from servoctc.control.plant import BaumgartePlant
from servoctc.inversion import JSON_KEYS, FeedforwardResult, InversionOptions, invert
from servoctc.scenario.files import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
STEPS = (0.02, 0.01, 0.005)


def scenario(name: str):
    """A shipped scenario file (``None``: the built-in paper scenario), on the VM."""
    path = None if name == "paper" else SCENARIOS / f"{name}.toml"
    return load_scenario(path).replace(backend="vm")


def roomy(sc):
    """``two_mass_nmp`` with the same 0.5 m move from t = 4 to 8 s in a 13 s horizon:
    about 6 time constants of room before and after it (0.659 s, 0.759 s)."""
    y = 1.5 + 0.5 * smoothstep(4.0, 8.0, order=4)
    return sc.replace(reference=Reference({"y": y}), t_final=13.0)


# -- the closed form of two_mass_nmp (module docstring) ----------------------------------
M1 = M2 = 1.0
K, D, ALPHA, L0 = 1.0, 0.1, 1.5, 1.0
A_ZD = M2 * (1.0 - ALPHA)
S_S, S_U = sorted(np.roots([A_ZD, D, K]).real)
C_G = 1.0 / (A_ZD * (S_S - S_U))
_XG, _WG = np.polynomial.legendre.leggauss(40)


def _quad(f, lo, hi):
    tau = 0.5 * (hi - lo)[:, None] * _XG + 0.5 * (hi + lo)[:, None]
    return 0.5 * (hi - lo) * np.sum(_WG * f(tau), axis=1)


def closed_form(reference: Reference, t1: float, t2: float, t: np.ndarray):
    """``(F, x1, x2)`` of the bounded inverse at the times ``t`` (module docstring)."""
    pdd = reference.derivative(2)

    def p2(tau):
        return pdd(tau.ravel())[:, 0].reshape(tau.shape)

    T = t[:, None]
    lo1, hi1 = np.full_like(t, t1), np.clip(t, t1, t2)
    lo2, hi2 = np.clip(t, t1, t2), np.full_like(t, t2)

    def conv(ks, ku):
        return (
            -M2
            * C_G
            * (
                _quad(lambda tau: ks * np.exp(S_S * (T - tau)) * p2(tau), lo1, hi1)
                + _quad(lambda tau: ku * np.exp(S_U * (T - tau)) * p2(tau), lo2, hi2)
            )
        )

    e, ed = conv(1.0, 1.0), conv(S_S, S_U)
    pt2 = pdd(t)[:, 0]
    edd = (-M2 * pt2 - D * ed - K * e) / A_ZD
    F = (M1 + M2) * pt2 + (M2 * (1.0 - ALPHA) - M1 * ALPHA) * edd
    p = reference(t)[:, 0]
    return F, p - ALPHA * (L0 + e), p + (1.0 - ALPHA) * (L0 + e)


def order(errors) -> float:
    return float(np.polyfit(np.log(STEPS), np.log(errors), 1)[0])


@pytest.fixture(scope="module")
def nmp():
    return scenario("two_mass_nmp")


@pytest.fixture(scope="module")
def nmp_inverses(nmp):
    return {h: invert(nmp, h=h) for h in STEPS}


def test_the_closed_form_solves_the_zero_dynamics(nmp):
    # the closed form's own check: the model's equations hold (F drives x1, the spring
    # x2) and the eigenvalues are the model's (servoctc.cases.two_mass_nmp)
    zd = scenario_zero_dynamics(nmp)
    np.testing.assert_allclose(sorted(zd.eigenvalues.real), [S_S, S_U], rtol=1e-12)
    t = np.linspace(0.0, 6.0, 1201)
    F, x1, x2 = closed_form(nmp.reference, 0.5, 4.5, t)
    dt = t[1] - t[0]
    a1, a2 = (np.gradient(np.gradient(x, dt), dt) for x in (x1, x2))
    e = x2 - x1 - L0
    ed = np.gradient(e, dt)
    inner = slice(5, -5)
    np.testing.assert_allclose((M2 * a2 + K * e + D * ed)[inner], 0.0, atol=2e-5)
    np.testing.assert_allclose((M1 * a1 - F - K * e - D * ed)[inner], 0.0, atol=2e-5)
    np.testing.assert_allclose(
        (1 - ALPHA) * x1 + ALPHA * x2, nmp.reference(t)[:, 0], rtol=0, atol=1e-14
    )


def test_two_mass_nmp_converges_to_the_closed_form_at_first_order(nmp, nmp_inverses):
    du, dq = [], []
    for h in STEPS:
        r = nmp_inverses[h]
        assert r.status == "converged" and r.method == "stable"
        assert (r.stable_modes, r.unstable_modes) == (1, 1)
        assert r.iterations == 1  # a linear task: one Newton step solves the horizon
        np.testing.assert_allclose(r.t, np.arange(len(r)) * h, rtol=0, atol=1e-12)
        F, x1, x2 = closed_form(nmp.reference, 0.5, 4.5, r.t)
        du.append(np.max(np.abs(r.u[:, 0] - F)))
        dq.append(max(np.max(np.abs(r.q[:, 0] - x1)), np.max(np.abs(r.q[:, 1] - x2))))
        assert r.max_servo_error < 1e-12
        assert r.boundary_residuals["end_unstable"] < 1e-14
        assert r.boundary_residuals["start_stable"] < 1e-14
    # max |F| = 0.2333 N; the error is Backward Euler's, first order: 0.0167, 0.0083,
    # 0.0042 N (7 %, 3.6 %, 1.8 %)
    assert order(du) == pytest.approx(1.0, abs=0.02)
    assert order(dq) == pytest.approx(1.0, abs=0.02)
    assert du[1] / 0.01 == pytest.approx(du[2] / 0.005, rel=0.01)  # the constant of h
    assert du[1] < 0.04 * np.max(np.abs(closed_form(nmp.reference, 0.5, 4.5, r.t)[0]))


def test_the_pre_actuation_starts_before_the_move_and_rises_like_the_unstable_mode(nmp):
    r = invert(roomy(nmp), h=0.01)
    pre, post = r.pre_actuation, r.post_actuation
    assert r.move_interval() == (4.0, 8.0)
    assert pre is not None and pre[1] == 4.0 and pre[0] < 4.0
    assert post is not None and post[0] == 8.0
    # before the move u - u_rest is the unstable mode alone: Backward Euler's
    # u_i = u_{i+1} (1 - h s_u), i.e. the rate -ln(1 - h s_u)/h (1.5293 1/s at h = 10 ms,
    # s_u = 1.5177 1/s); after it the stable mode, -ln(1 - h s_s)/h (-1.3090)
    t, du = r.t, r.u[:, 0] - r.u_rest[0][0]
    sel = (t > 1.0) & (t < 3.5)
    rate = np.polyfit(t[sel], np.log(np.abs(du[sel])), 1)[0]
    assert rate == pytest.approx(-np.log(1 - 0.01 * S_U) / 0.01, rel=1e-6)
    sel = (t > 9.0) & (t < 12.0)
    du_end = r.u[:, 0] - r.u_rest[1][0]
    rate = np.polyfit(t[sel], np.log(np.abs(du_end[sel])), 1)[0]
    assert rate == pytest.approx(-np.log(1 - 0.01 * S_S) / 0.01, rel=1e-6)
    # with 4 s (6 time constants) of room the inverse starts 2e-4 from rest, the
    # shipped scenario's 0.5 s leave it 0.04 from rest and warn
    assert r.boundary_residuals["start_rest"] < 3e-4 and not r.warnings
    shipped = invert(nmp)
    assert shipped.pre_actuation == (0.0, 0.5)
    assert shipped.boundary_residuals["start_rest"] > 0.03
    assert any("cuts the pre-actuation off" in w for w in shipped.warnings)


def _open_loop(sc, r: FeedforwardResult, q0, qdot0) -> float:
    """max |y - p| of the Baumgarte plant (RK4 at h) under the feedforward alone,
    ``u_{i+1}`` held on ``[t_i, t_{i+1}]``."""
    plant = BaumgartePlant(sc.model, backend="vm")
    q, qd, err = np.array(q0, dtype=float), np.array(qdot0, dtype=float), 0.0
    for i in range(len(r) - 1):
        q, qd = plant.step(q, qd, r.u[i + 1], r.h)
        err = max(err, float(np.max(np.abs(sc.model.g(q) - r.p[i + 1]))))
    return err


def test_the_plant_under_the_feedforward_alone_follows_the_reference(nmp, nmp_inverses):
    errs = [_open_loop(nmp, r, r.q[0], r.qdot[0]) for r in nmp_inverses.values()]
    # 6.7, 3.4, 1.7 mm: the inverse's Backward-Euler error, first order
    assert order(errs) == pytest.approx(1.0, abs=0.03)
    assert errs[1] < 4e-3
    # from rest, with room: the cut-off pre-actuation (2e-4 of the state) adds a drift
    sc = roomy(nmp)
    r = invert(sc, h=0.01)
    assert _open_loop(sc, r, sc.qd0, np.zeros(2)) < 6e-3
    # the forward method's desired motion diverges at the rate of the unstable zero
    f = invert(nmp, "forward")
    assert f.boundary_residuals["end_rest"] > 100.0
    assert any("diverges" in w for w in f.warnings)


@pytest.mark.parametrize(
    ("name", "tol"),
    [
        ("crane", 1e-14),  # index 5: a residual delta reaches F as delta/h^4
        ("crane_winch", 1e-14),
        ("paper", 1e-12),  # the C^0 ramps, marginal internal dynamics (the swing)
        ("cart_pole", 1e-12),  # marginal: the pendulum
        ("two_link_arm", 1e-12),
    ],
)
def test_stable_equals_forward_on_flat_and_marginal_tasks(name, tol):
    # no unstable mode: the stacked system is the forward method's initial value problem
    # solved at once (marginal modes start at rest, as the forward method starts them),
    # from a quasi-static guess in a few Newton steps on the nonlinear residual
    sc = scenario(name)
    opts = InversionOptions(tol=tol)
    r, f = invert(sc, options=opts), invert(sc, "forward", options=opts)
    assert r.unstable_modes == 0 and r.iterations >= 1
    rel = np.max(np.abs(r.u - f.u), axis=0) / np.max(np.abs(f.u), axis=0)
    assert np.all(rel <= 1e-8), rel
    assert np.max(np.abs(r.q - f.q)) < 1e-9


def test_newton_on_the_horizon_never_returns_unconverged():
    sc = scenario("crane")
    with pytest.raises(ConvergenceError, match="Newton on the whole horizon did not converge"):
        invert(sc, options=InversionOptions(max_iter=1))
    with pytest.raises(servoctc.ConfigError, match="method='bogus' is invalid"):
        invert(sc, "bogus")
    with pytest.raises(servoctc.ConfigError, match="not a whole number of steps"):
        invert(sc, h=0.007)


def test_the_rows_and_the_figure(nmp_inverses):
    r = nmp_inverses[0.01]
    df = r.to_pandas()
    assert list(df.columns) == ["t", "q_x1", "q_x2", "qdot_x1", "qdot_x2", "u_F"]
    assert len(df) == 601 and df["t"].iloc[-1] == pytest.approx(6.0)
    assert list(r.to_dict()) == list(JSON_KEYS)
    json.dumps(r.to_dict())
    fig = r.plot()
    assert len(fig.axes) == 3
    assert servoctc.invert is invert


def test_cli_invert_writes_the_feedforward(tmp_path, capsys):
    out = tmp_path / "ff"
    rc = main(["invert", str(SCENARIOS / "two_mass_nmp.toml"), "--out", str(out)])
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == ["feedforward.csv", "feedforward.json"]
    meta = json.loads((out / "feedforward.json").read_text())
    assert list(meta) == list(JSON_KEYS)
    assert meta["status"] == "converged" and meta["method"] == "stable" and meta["h"] == 0.01
    assert (meta["stable_modes"], meta["unstable_modes"]) == (1, 1)
    assert meta["pre_actuation"] == [0.0, 0.5] and meta["post_actuation"] == [4.5, 6.0]
    import pandas as pd

    df = pd.read_csv(out / "feedforward.csv")
    assert list(df.columns) == ["t", "q_x1", "q_x2", "qdot_x1", "qdot_x2", "u_F"]
    np.testing.assert_allclose(df["t"], np.arange(601) * 0.01, atol=1e-12)
    ref = invert(scenario("two_mass_nmp"))
    np.testing.assert_array_equal(df["u_F"].to_numpy(), ref.u[:, 0])  # %.17g: to the bit
    err = capsys.readouterr().err
    assert "warning: the inverse is not at rest at t = 0" in err
    # options: --dt and --t-final; the folder is replaced whole
    rc = main(["invert", str(SCENARIOS / "two_mass_nmp.toml"), "--out", str(out), "-q",
               "--dt", "0.02", "--t-final", "5"])  # fmt: skip
    assert rc == 0 and len(pd.read_csv(out / "feedforward.csv")) == 251
    assert json.loads((out / "feedforward.json").read_text())["h"] == 0.02
    # --set, as for servoctc run: the same rows as --t-final
    rc = main(["invert", str(SCENARIOS / "two_mass_nmp.toml"), "--out", str(out), "-q",
               "--dt", "0.02", "--set", "t_final=5"])  # fmt: skip
    assert rc == 0 and len(pd.read_csv(out / "feedforward.csv")) == 251


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["nothere.toml", "--out", "X"], "no such scenario file"),
        (["S", "--out", "X", "--dt", "-1"], "expected a number > 0"),
        (["S", "--out", "X", "--dt", "0.007"], "not a whole number of steps"),
        (["S", "--out", "X", "--method", "bogus"], "'bogus'"),
        (["S"], "Missing option '--out'"),
        (["S", "--out", "X", "--tol", "0.1"], "tol=0.1 is invalid"),
    ],
)
def test_cli_invert_user_errors_are_one_line_and_exit_2(tmp_path, capsys, args, message):
    args = [str(SCENARIOS / "two_mass_nmp.toml") if a == "S" else a for a in args]
    args = [str(tmp_path / "out") if a == "X" else a for a in args]
    assert main(["invert", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("servoctc: error:") and message in err[0]
    assert not (tmp_path / "out").exists()


def test_cli_invert_failure_exits_1_and_keeps_the_earlier_result(tmp_path, capsys, monkeypatch):
    out = tmp_path / "ff"
    assert main(["invert", str(SCENARIOS / "two_mass_nmp.toml"), "--out", str(out), "-q"]) == 0
    before = (out / "feedforward.csv").read_bytes()
    capsys.readouterr()

    def fail(*args, **kwargs):
        raise ConvergenceError("invert: Newton on the whole horizon did not converge",
                               t=6.0, residual=1.0, iterations=50)  # fmt: skip

    monkeypatch.setattr("servoctc.inversion.invert", fail)
    assert main(["invert", str(SCENARIOS / "two_mass_nmp.toml"), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["servoctc: error: invert: Newton on the whole horizon did not converge"]
    assert (out / "feedforward.csv").read_bytes() == before
    # a folder that is no inversion's is refused before the solve
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    assert main(["invert", str(SCENARIOS / "two_mass_nmp.toml"), "--out",
                 str(tmp_path / "other")]) == 2  # fmt: skip
    assert "holds no feedforward.json" in capsys.readouterr().err


def cart_pole_tip(gamma: float = 1.5, room: float = 3.0):
    """The built-in cart-pole with its output the horizontal position of the point at
    ``gamma L`` along the rod, beyond the bob (the centre of percussion of a point-mass
    pendulum): ``y = xc + gamma (xb - xc)``; the point moves 0.5 m in 2 s, rest to rest,
    with ``room`` seconds before and after. Holding ``y`` with the rod at angle ``theta``
    puts the bob at ``xb = y - (gamma - 1) L sin(theta)``; its motion across the rod,
    ``-(gamma - 1) L theta'' = -g theta`` linearised, is an inverted pendulum of length
    ``(gamma - 1) L``: ``s = +-sqrt(g / ((gamma - 1) L))`` (6.264 1/s for L = 0.5 m)."""
    import tomllib

    from servoctc import Scenario
    from servoctc.model.file import model_from_dict
    from servoctc.model.library import builtin_model_path

    data = tomllib.loads(builtin_model_path("cart_pole").read_text())
    data["model"]["name"] = "cart_pole_tip"
    data["outputs"] = {"y": {"type": "linear", "terms": {"xc": 1 - gamma, "xb": gamma}}}
    md = model_from_dict(data)
    y = 0.5 * smoothstep(room, room + 2.0, order=4)
    return Scenario(
        "cart_pole_tip", md, Reference({"y": y}), KP=0.0, KD=0.0, h=0.01,
        t_final=2 * room + 2.0, q0=[0.0, 0.0, -0.5], backend="vm",
    )  # fmt: skip


def test_a_nonlinear_non_minimum_phase_task_the_cart_pole_tip():
    sc = cart_pole_tip()
    s = np.sqrt(9.81 / (0.5 * 0.5))
    runs = {h: invert(sc, h=h) for h in STEPS}
    r = runs[0.01]
    np.testing.assert_allclose(r.eigenvalues, [-s, s], rtol=1e-10)
    assert (r.stable_modes, r.unstable_modes) == (1, 1)
    assert r.iterations >= 3  # Newton on the nonlinear residual (the rod swings 5 degrees)
    assert np.max(np.abs(r.q[:, 1] - r.q[:, 0])) > 0.04
    assert r.max_servo_error < 1e-12 and not r.warnings
    # pre-actuation from ln(1e6)/6.264 = 2.2 s before the move (the threshold 1e-6 of the
    # largest |u - u_rest|), post-actuation as long after it
    pre, post = r.pre_actuation, r.post_actuation
    assert pre[1] == 3.0 and pre[0] == pytest.approx(3.0 - np.log(1e6) / s, abs=0.25)
    assert post[0] == 5.0 and post[1] == pytest.approx(5.0 + np.log(1e6) / s, abs=0.25)
    # the inputs converge at first order (differences of successive step sizes) and the
    # plant under them alone follows p to the discretisation error: 14.9, 7.4, 3.7 mm
    d1 = np.max(np.abs(runs[0.01].u[::2] - runs[0.02].u))
    d2 = np.max(np.abs(runs[0.005].u[::2] - runs[0.01].u))
    assert d1 / d2 == pytest.approx(2.0, rel=0.05)
    errs = [_open_loop(sc, x, x.q[0], x.qdot[0]) for x in runs.values()]
    assert order(errs) == pytest.approx(1.0, abs=0.02) and errs[1] < 0.01
    # the forward method diverges: its Newton step fails once the rod has fallen over
    with pytest.raises(ConvergenceError, match=r"did not converge at t = 3\.6"):
        invert(sc, "forward")


# -- the two-degree-of-freedom loop: the inverse as feedforward, TV-LQR as feedback ------
def _output_error(sc, res) -> float:
    y = mapped(sc.model.functions["g"], res.q)
    return float(np.max(np.abs(y - sc.reference(res.t))))


def test_the_tracking_loop_on_the_nonlinear_task_on_both_plants():
    from servoctc.inversion import track
    from servoctc.plants import MujocoPlant

    sc = cart_pole_tip()
    errs, opens = [], []
    for h in STEPS:
        ff = invert(sc, h=h)
        res = track(sc.replace(h=h), ff)
        assert res.status == "success" and len(res) == len(ff)
        errs.append(_output_error(sc, res))
        opens.append(_open_loop(sc, ff, sc.q0, sc.qdot0))
    # 6.8, 3.4, 1.7 mm from rest: first order, half the feedforward's error alone
    assert order(errs) == pytest.approx(1.0, abs=0.03)
    assert all(e < 0.6 * o for e, o in zip(errs, opens, strict=True))
    # the same loop on MuJoCo (the exported model, its RK4): the same errors to 1e-6 m
    pytest.importorskip("mujoco")
    ff = invert(sc)
    on_mujoco = track(sc, ff, plant=MujocoPlant(sc.model))
    assert on_mujoco.info.plant["name"] == "mujoco"
    assert _output_error(sc, on_mujoco) == pytest.approx(errs[1], abs=1e-6)
    np.testing.assert_allclose(on_mujoco.q, track(sc, ff).q, atol=1e-6)


def test_the_feedback_corrects_what_the_feedforward_alone_cannot():
    import tomllib

    from servoctc.inversion import track
    from servoctc.model.file import model_from_dict
    from servoctc.model.library import builtin_model_path

    sc = cart_pole_tip()
    ff = invert(sc)
    # the plant 10 % heavier in the cart and 20 % in the bob than the model inverted
    data = tomllib.loads(builtin_model_path("cart_pole").read_text())
    data["model"]["name"] = "cart_pole_tip"
    data["outputs"] = {"y": {"type": "linear", "terms": {"xc": -0.5, "xb": 1.5}}}
    data["parameters"].update(m_cart=2.2, m_bob=0.6)
    heavy = BaumgartePlant(model_from_dict(data), backend="vm")
    closed = _output_error(sc, track(sc, ff, plant=heavy))
    q, qd, opened = sc.q0.copy(), np.zeros(3), 0.0
    for i in range(len(ff) - 1):
        q, qd = heavy.step(q, qd, ff.u[i + 1], ff.h)
        opened = max(opened, abs(sc.model.g(q)[0] - ff.p[i + 1, 0]))
    assert opened > 0.05 and closed < 0.006  # 61 mm open loop, 5.0 mm closed
    # non-minimum phase and linear, from rest with room: 5.1, 2.6, 1.3 mm, first order
    nmp = roomy(scenario("two_mass_nmp"))
    errs = [_output_error(nmp, track(nmp.replace(h=h), invert(nmp, h=h))) for h in STEPS]
    assert order(errs) == pytest.approx(1.0, abs=0.05) and errs[1] < 3e-3


def test_the_tracking_result_has_the_run_columns_and_the_feedforward_provenance(tmp_path):
    from servoctc.inversion import TrackingOptions, track, tracking_gains
    from servoctc.output.io import write_run

    sc = cart_pole_tip(room=1.0)
    ff = invert(sc)
    gains = tracking_gains(sc, ff, TrackingOptions(r=1e-2))
    assert gains.K.shape == (len(ff) - 1, 1, 6)
    res = track(sc, ff, gains=gains)
    ref = sc.replace(t_final=0.5).run()  # a run of the same model (before it diverges)
    assert list(res.to_pandas().columns) == list(ref.to_pandas().columns)
    np.testing.assert_array_equal(res.qd, ff.q)
    assert res.info.controller["feedback"]["weights"]["r"] == 1e-2
    write_run(res, tmp_path / "run", figure=False)
    meta = json.loads((tmp_path / "run" / "result.json").read_text())
    prov = meta["controller"]["feedforward"]
    assert prov["method"] == "stable" and prov["unstable_modes"] == 1 and prov["h"] == 0.01
    assert meta["status"] == "success" and meta["columns"] == list(ref.columns())
    with pytest.raises(servoctc.ConfigError, match="r=-1"):
        TrackingOptions(r=-1)
