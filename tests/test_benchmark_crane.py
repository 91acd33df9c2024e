"""Overhead crane with hoist: the controller's feedforward inputs against the exact,
algebraic inverse dynamics of the differentially flat crane, as h -> 0.

Independent solution (written here from the free-body diagrams, not from the model):
the load moves only under the cable force and its weight,
``m_L r''_L = T (r_C - r_L)/|r_C - r_L| + m_L (0, -g)``, so the cable is parallel to
``a = (x''_L, z''_L + g)``, ``T = m_L |a|``, the cart (on z = 0) is where that line meets
the rail, ``x_c = x_L - z_L x''_L / (z''_L + g)``, and the cart's equation
``m_c x''_c = F - T (x_c - x_L)/|r_C - r_L|`` gives ``F = m_c x''_c + m_L x''_L``.
``x''_c`` needs the load path's 4th derivatives: the reference is the C4 smoothstep.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from servoctc import Newton, ServoConstraintCTC
from servoctc.cases.crane import DX, DZ, T1, T2, Z0, reference, scenario
from servoctc.model.library import read_builtin

M_CART, M_LOAD, G = 10.0, 5.0, 9.81
S9 = Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])


def load_path(t: np.ndarray) -> tuple[list, list]:
    """x_L, z_L and their first four time derivatives."""
    tau = np.clip((t - T1) / (T2 - T1), 0.0, 1.0)
    inside = (t > T1) & (t < T2)
    s = [S9(tau)] + [S9.deriv(k)(tau) * inside / (T2 - T1) ** k for k in range(1, 5)]
    x = [DX * sk for sk in s]
    z = [DZ * sk for sk in s]
    z[0] = z[0] + Z0
    return x, z


def exact_inputs(t: np.ndarray) -> np.ndarray:
    """[F, T] of the flat crane along the load path (N)."""
    x, z = load_path(t)
    ax, az = x[2], z[2] + G
    T = M_LOAD * np.hypot(ax, az)
    # x_c = x - z r with r = ax/az; x_c'' = x'' - (z'' r + 2 z' r' + z r'')
    r = ax / az
    r1 = (x[3] * az - ax * z[3]) / az**2
    r2 = ((x[4] * az - ax * z[4]) * az - 2 * (x[3] * az - ax * z[3]) * z[3]) / az**3
    xc2 = x[2] - (z[2] * r + 2 * z[1] * r1 + z[0] * r2)
    return np.stack([M_CART * xc2 + M_LOAD * x[2], T], axis=-1)


def feedforward(h: float, t_end: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """The controller's inputs with K_P = K_D = 0 (pure feedforward: the measured state
    does not enter), from the consistent start (at rest, the load 2 m below the cart).
    Row i is u_{i+1}, which meets p(t_{i+1})."""
    md = read_builtin("crane").model
    # tol 1e-13: in this index-5 DAE a residual error delta shows in F as about
    # delta / h^4, so the default 1e-10 would spoil F at h = 2.5 ms
    ctrl = ServoConstraintCTC(md, 0.0, 0.0, h, solver=Newton(tol=1e-13))
    loop = ctrl.loop(reference(), (0.0, 0.0, Z0))
    q, qdot = np.array([0.0, 0.0, Z0]), np.zeros(3)
    ts, us = [], []
    for _ in range(round(t_end / h)):
        sol = loop.step(q, qdot)
        ts.append(sol.t)
        us.append(sol.u)
    return np.array(ts), np.array(us)


def test_exact_solution_is_static_at_rest():
    u = exact_inputs(np.array([0.0, 5.0]))
    np.testing.assert_allclose(u, [[0.0, M_LOAD * G], [0.0, M_LOAD * G]], atol=1e-12)


def test_feedforward_converges_to_flat_inverse_dynamics_first_order():
    hs = np.array([0.02, 0.01, 0.005, 0.0025])
    err = []
    for h in hs:
        t, u = feedforward(h)
        err.append(np.abs(u - exact_inputs(t)).max(axis=0))
    err = np.array(err)  # rows: h, columns: F, T (max over 0 < t <= 5 s), N
    slopes = [np.polyfit(np.log(hs), np.log(err[:, k]), 1)[0] for k in range(2)]
    # measured: F 3.44 .. 0.30 N (h = 20 .. 2.5 ms), slope 0.92; T 0.067 .. 0.0084 N, 1.00
    assert slopes[0] == pytest.approx(1.0, abs=0.15), (slopes, err)
    assert slopes[1] == pytest.approx(1.0, abs=0.05), (slopes, err)
    assert err[-1, 0] < 0.5 and err[-1, 1] < 0.01  # against |F| <= 10.5 N, T ~ 49 N
    # the last halving is closest to first order
    assert np.log2(err[-2, 0] / err[-1, 0]) == pytest.approx(1.0, abs=0.1)


def test_feedforward_inputs_are_the_exact_ones_in_magnitude():
    t, u = feedforward(0.005)
    ex = exact_inputs(t)
    assert np.abs(ex[:, 0]).max() > 10.0  # |F| peaks at 10.5 N: not a trivial comparison
    assert np.abs(u - ex)[:, 0].max() < 0.06 * np.abs(ex[:, 0]).max()  # measured 5.4 %
    assert np.abs(u - ex)[:, 1].max() < 0.001 * ex[:, 1].max()


@pytest.mark.slow
def test_crane_scenario_runs_and_plots():
    res = scenario().run()
    assert res.success
    s = res.summary()
    # the load ends within 1 cm of the target, hoisted up
    assert max(abs(v) for v in s["servo_error_final"].values()) < 0.01
    fig = res.plot()
    assert fig.axes
    fig3 = res.plot("figure3")
    assert fig3.axes
