"""Cart-pole with the cart position as the output: the pendulum is the zero dynamics.

Analytic properties checked:

* the controller's *desired* pendulum, with no gains, is the Backward-Euler
  discretisation of the zero dynamics: once the cart stands still, a small swing obeys
  ``x_{i+1} = a x_i + b x_{i-1}`` with ``a = 2/(1 + (omega h)^2)`` and
  ``b = -1/(1 + (omega h)^2)``, ``omega = sqrt(g/L)`` -- a numerically damped
  oscillation (amplitude factor ``1/sqrt(1 + (omega h)^2)`` per step);
* the *plant's* pendulum in closed loop swings at the pendulum's own period
  ``2 pi sqrt(L/g) (1 + theta0^2/16)``, undamped, while the cart holds its position.
"""

from __future__ import annotations

import numpy as np
import pytest

from servoctc import Newton, ServoConstraintCTC
from servoctc.cases.cart_pole import T2, reference, scenario
from servoctc.model.library import read_builtin

G, L = 9.81, 0.5
OMEGA = np.sqrt(G / L)


def test_desired_zero_dynamics_is_backward_euler_of_the_pendulum():
    md = read_builtin("cart_pole").model
    h = 0.01
    ctrl = ServoConstraintCTC(md, 0.0, 0.0, h, solver=Newton(tol=1e-13))
    loop = ctrl.loop(reference(dx=0.02), (0.0, 0.0, -L))
    q, qdot = np.array([0.0, 0.0, -L]), np.zeros(3)
    rows = []
    while loop.t < 6.0 - 1e-9:
        sol = loop.step(q, qdot)
        rows.append((sol.t, *sol.desired.qd))
    t, xc, xb, _zb = np.array(rows).T
    after = t > T2 + 1e-9
    assert np.ptp(xc[after]) == 0.0  # the cart stands exactly still in q^d
    x = (xb - xc)[after]
    amp = np.abs(x).max() / L
    assert 0.005 < amp < 0.05  # a small swing (rad), excited by the cart's move
    A = np.column_stack([x[1:-1], x[:-2]])
    (a, b), *_ = np.linalg.lstsq(A, x[2:], rcond=None)
    wh2 = (OMEGA * h) ** 2
    assert a == pytest.approx(2 / (1 + wh2), rel=1e-5)
    assert b == pytest.approx(-1 / (1 + wh2), rel=1e-5)
    # the consequence: the desired swing decays like (1 + (omega h)^2)^(-t/(2h))
    peaks = [np.abs(x[(t[after] > s) & (t[after] <= s + 1.0)]).max() for s in (2.5, 4.5)]
    assert peaks[1] / peaks[0] == pytest.approx((1 + wh2) ** (-1.0 / h), rel=0.02)


@pytest.mark.slow
def test_plant_pendulum_swings_at_its_own_period_while_the_cart_holds():
    res = scenario(t_final=10.0).run()
    assert res.success
    df = res.to_pandas()
    t = df["t"].to_numpy()
    xc, xb, zb = (df[f"q_{c}"].to_numpy() for c in ("xc", "xb", "zb"))
    theta = np.arctan2(xb - xc, -zb)
    after = t > T2 + 0.5
    # the cart holds to within a millimetre once stopped
    assert np.abs(xc[after] - 0.5).max() < 1e-3
    th, ta = theta[after], t[after]
    k = np.nonzero(np.sign(th[1:]) != np.sign(th[:-1]))[0]
    tz = ta[k] - th[k] * (ta[k + 1] - ta[k]) / (th[k + 1] - th[k])  # linear interpolation
    period = 2 * np.mean(np.diff(tz))
    theta0 = np.abs(th).max()
    expected = 2 * np.pi / OMEGA * (1 + theta0**2 / 16)
    assert len(tz) >= 8
    assert period == pytest.approx(expected, rel=5e-3)
    # undamped: the swing keeps its amplitude over the last 7 s (within 5 %)
    first = np.abs(th[ta < ta[0] + 1.5]).max()
    last = np.abs(th[ta > ta[-1] - 1.5]).max()
    assert last == pytest.approx(first, rel=0.05)
    assert res.plot().axes and res.plot("figure3").axes
