"""High-index tasks at the usual step (issue 22 §3, docs/inversion.md): the smoothstep's
evaluation, Newton's ``min_iter``, the chains of docs/benchmarks.md and the double
pendulum crane, whose load's x is flat only at rest."""

from __future__ import annotations

import math
import tomllib
from fractions import Fraction
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from servoctc import ConfigError, ConvergenceError, Reference
from servoctc.analysis.feasibility import ideal_inputs
from servoctc.analysis.zero_dynamics import zero_dynamics
from servoctc.cases import mass_spring_chain
from servoctc.control.diagnostics import task_hint
from servoctc.model.file import model_from_dict
from servoctc.model.library import builtin_model_path, load_builtin
from servoctc.scenario.files import load_scenario
from servoctc.solvers import Newton
from servoctc.trajectories import smoothstep
from servoctc.trajectories.profiles import T, smoothstep_coefficients

ROOT = Path(__file__).resolve().parents[1]
CRANE = ROOT / "scenarios" / "double_pendulum_crane.toml"
#: the crane's parameters (its model file)
MC, MH, ML, L1, L2, G = 10.0, 2.0, 5.0, 1.0, 0.5, 9.81


def _fitted_order(hs, errs):
    return float(np.polyfit(np.log(hs), np.log(errs), 1)[0])


def _exact_smoothstep(k: int, tau: Fraction) -> Fraction:
    c = smoothstep_coefficients(k)
    return tau ** (k + 1) * sum(Fraction(cj) * tau**j for j, cj in enumerate(c))


def test_smoothstep_is_accurate_to_round_off_from_order_5():
    t = np.linspace(0.0, 21.0, 701)
    for k in range(1, 11):
        s = smoothstep(0.5, 20.5, order=k)
        v = s(t)
        exact = [
            _exact_smoothstep(k, min(max((Fraction(ti) - Fraction(1, 2)) / 20, Fraction(0)), 1))
            for ti in t
        ]
        err = max(abs(float(Fraction(vi) - e)) for vi, e in zip(v, exact, strict=True))
        # Horner's rule (orders <= 4, bit for bit as before) loses up to 5.7e-14 at order 4;
        # the Bernstein form of orders >= 5 stays at a few ulps
        assert err < (1e-13 if k <= 4 else 1.5e-15), (k, err)
    # orders up to 4 are Horner's rule on the coefficients, the same expression as before
    coef = smoothstep_coefficients(4)
    tau = ca.fmin(ca.fmax((T - 0.5) / 4.0, 0.0), 1.0)
    poly = coef[-2] + coef[-1] * tau
    for c in reversed(coef[:-2]):
        poly = c + tau * poly
    horner = ca.Function("h", [T], [tau**5 * poly])
    tt = np.linspace(0.0, 5.0, 97)
    assert np.array_equal(
        smoothstep(0.5, 4.5, order=4)(tt), np.array(horner(tt.reshape(1, -1))).ravel()
    )


def test_newton_min_iter_option():
    assert Newton().min_iter == 0 and "min_iter" not in Newton().to_dict()  # records as before
    assert Newton(min_iter=1).to_dict()["min_iter"] == 1
    for bad in (-1, 21, True, 1.0):
        with pytest.raises(
            ConfigError, match=r"Newton: min_iter=.* is invalid; expected an integer"
        ):
            Newton(min_iter=bad)
    sc = load_scenario(CRANE)
    assert sc.solver == Newton(tol=1e-10, max_iter=20, min_iter=1)
    # a warm start within tol is returned unchanged with 0, updated once with 1
    md = mass_spring_chain.chain_model(3)
    for min_iter, iters in ((0, 0), (1, 1)):
        s = mass_spring_chain.chain_scenario(3, h=0.02, t_final=0.2, min_iter=min_iter)
        loop = s.controller().loop(s.reference, s.qd0, s.yd0)
        assert loop.step(loop.desired.qd, loop.desired.yd).iterations == iters  # at rest
    assert md.n == 3


def test_min_iter_runs_the_same_on_both_backends():
    base = mass_spring_chain.chain_scenario(3, h=0.02, t_final=8.0, tol=1e-10, min_iter=1)
    a, b = (base.replace(backend=be).run() for be in ("vm", "compiled"))
    assert a.success and b.success
    assert np.array_equal(a.u, b.u) and np.array_equal(a.q, b.q)
    assert np.all(a.newton_iters >= 1) and np.array_equal(a.newton_iters, b.newton_iters)


def test_chains_usable_steps_after_the_remedy():
    """docs/benchmarks.md: the 20 s move, the default tol 1e-10 with min_iter = 1."""
    umax = {2: 0.0627, 3: 0.0710, 4: 0.0852}  # N, max |F| of the flat inverse
    err = mass_spring_chain.feedforward_error
    assert err(2, 0.005, 1e-10, duration=20.0, min_iter=1) < 0.05 * umax[2]
    assert err(3, 0.02, 1e-10, duration=20.0, min_iter=1) < 0.01 * umax[3]
    assert err(4, 0.05, 1e-10, duration=20.0, min_iter=1) < 0.05 * umax[4]
    # first order above the floor: n = 3 from 0.2 s to 0.05 s
    hs = [0.2, 0.1, 0.05]
    e3 = [err(3, h, 1e-10, duration=20.0, min_iter=1) for h in hs]
    assert _fitted_order(hs, e3) == pytest.approx(1.0, abs=0.05)
    # the paper's acceptance of a warm start within tol: tol 2^6 / h^6 in the force
    assert err(3, 0.02, 1e-10, duration=20.0) > 100 * umax[3]
    # what is left is round-off in q: about 2^8 ulp(q) / h^8 for n = 4 at h = 0.02 s
    floor = err(4, 0.02, 1e-10, duration=20.0, min_iter=1)
    assert 10 * umax[4] < floor < 1e3 * 2**8 * np.spacing(3.0) / 0.02**8


def _linear_flat(p):
    """The cart force of the crane linearised at rest along the load's path ``p``:
    ``x_h = p + L2/g p''``, ``x_c = x_h + L1 (m_h x_h'' + m_L p'')/((m_h + m_L) g)``,
    ``F = m_c x_c'' + m_h x_h'' + m_L p''`` (the load, the hook and the cart in turn)."""
    d = [p.derivative(k) for k in range(7)]

    def F(t):
        dv = [np.asarray(dk(t), dtype=float) for dk in d]
        xh = [dv[k] + L2 / G * dv[k + 2] for k in range(5)]
        xc2 = xh[2] + L1 * (MH * xh[4] + ML * dv[4]) / ((MH + ML) * G)
        return MC * xc2 + MH * xh[2] + ML * dv[2]

    return F


def _crane_error(rise: float, h: float, min_iter: int) -> tuple[float, float]:
    p = rise * smoothstep(0.5, 6.5, order=6)
    zero = np.zeros((5, 5))
    sc = load_scenario(CRANE).replace(
        reference=Reference({"x_load": p}),
        h=h,
        solver=Newton(min_iter=min_iter),
        KP=zero,
        KD=zero,
        backend="vm",
    )
    ide = ideal_inputs(sc)
    exact = _linear_flat(p)(ide["t"] + h)
    return float(np.abs(ide["u"][:, 0] - exact).max()), float(np.abs(exact).max())


def test_double_pendulum_crane_is_index_7_at_rest():
    md = load_builtin("double_pendulum_crane")
    chk = md.structural_check([0.0, 0.0, -1.0, 0.0, -1.5])
    assert chk.index == 7 and chk.dof == 3 and chk.relative_degrees == (6,)
    assert zero_dynamics(md, None, [0.0, 0.0, -1.0, 0.0, -1.5]).classification == "flat"


def test_double_pendulum_crane_small_move_converges_at_first_order():
    """A 2 mm move (the linear regime) at the default tol with min_iter = 1: first order
    against the linearised flat inverse down to h = 0.01 s, 0.8 % at 0.005 s; the paper's
    acceptance of a warm start within tol (min_iter = 0) misses by more than max |F|."""
    hs = [0.04, 0.02, 0.01]
    errs = [_crane_error(0.002, h, 1)[0] for h in hs]
    assert _fitted_order(hs, errs) == pytest.approx(1.0, abs=0.03)
    e5, umax = _crane_error(0.002, 0.005, 1)
    assert e5 < 0.01 * umax and umax == pytest.approx(0.00945, rel=1e-3)
    assert _crane_error(0.002, 0.01, 0)[0] > umax


def _accelerated(a: float):
    """The crane in the frame that moves with a constant horizontal acceleration ``a``: the
    inertial forces ``-m a`` on the three masses (coordinate forces), so that its static
    equilibrium is the crane accelerating at ``a`` with both ropes at ``atan(a/g)``."""
    data = tomllib.loads(builtin_model_path("double_pendulum_crane").read_text())
    data.pop("reference_pose")
    data["forces"] = {
        f"inertial_{c}": {"type": "coordinate_force", "coordinate": c, "force": -m * a}
        for c, m in (("xc", MC), ("xh", MH), ("xL", ML))
    }
    th = math.atan(a / G)
    q = [0.0, -L1 * math.sin(th), -L1 * math.cos(th), -1.5 * math.sin(th), -1.5 * math.cos(th)]
    return model_from_dict(data), q


def test_double_pendulum_crane_in_motion_is_non_minimum_phase():
    """Accelerating, the ropes lean and the cart force reaches the load's x at once (by
    sin^2 of the angle): relative degree 2 and four zeros, a quartet ±σ ± iω about both
    axes (a conservative system), two of them unstable; as the angle θ ≈ a/g goes to 0
    the zeros of b s^4 + c0 = 0 (b ∝ θ^2) go to infinity as |s| ∝ a^(-1/2)."""
    mods = []
    for a in (0.01, 0.1, 1.0):
        md, q = _accelerated(a)
        zd = zero_dynamics(md, None, q)
        z = zd.eigenvalues
        assert zd.classification == "non-minimum phase" and zd.relative_degrees == (2,)
        assert z.size == 4 and np.sum(z.real > 0) == 2
        assert np.sort_complex(-z) == pytest.approx(np.sort_complex(z), rel=1e-6)
        assert np.sort_complex(z.conj()) == pytest.approx(np.sort_complex(z), rel=1e-6)
        mods.append(float(np.abs(z).mean()) * math.sqrt(a))
    assert mods == pytest.approx([mods[0]] * 3, rel=0.01)  # 15.95 (m/s^2)^(1/2) / s
    assert mods[0] == pytest.approx(15.95, rel=0.01)


def test_double_pendulum_crane_forward_step_and_its_message():
    """The scenario's 2 m move runs at its h = 0.04 s (Backward Euler damps the internal
    dynamics of the moving crane) and fails at 0.02 s; the message says why and that a
    smaller h makes it worse."""
    sc = load_scenario(CRANE)
    res = sc.run()
    assert res.success and sc.h == 0.04
    err = np.abs(res.q[:, 3] - sc.reference(res.t)[:, 0]).max()
    assert 0.04 < err < 0.05  # m: 45 mm in closed loop at h = 0.04 s
    zero = np.zeros((5, 5))
    with pytest.raises(ConvergenceError) as info:
        ideal_inputs(sc.replace(h=0.02, KP=zero, KD=zero))
    msg = str(info.value)
    assert "internal dynamics are unstable at the desired state" in msg
    assert "a smaller h makes it worse" in msg and "reduce the step h" not in msg
    assert info.value.t == pytest.approx(3.08, abs=0.05)


def test_task_hint_on_a_flat_high_index_task():
    md = mass_spring_chain.chain_model(4)
    z = np.zeros(2 * 4 + 1)
    z[:4] = np.arange(4.0)
    hint = task_hint(md, z)
    assert hint.startswith("the task has index 9:") and "min_iter = 1" in hint
    assert task_hint(md, np.full(9, np.nan)) is None
    arm = load_builtin("two_link_arm")  # index 3: the default hints stand
    assert task_hint(arm, np.zeros(2 * arm.n + arm.l + arm.m)) is None
