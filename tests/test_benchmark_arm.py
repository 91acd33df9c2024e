"""Fully actuated two-link arm: the servo-constraint controller is computed-torque control.

Independent solution: the arm in joint angles (theta1 of link1 from the x axis, theta2 of
link2 relative to link1), the textbook equations ``M(theta) theta'' + C(theta, theta')
theta' + G(theta) = tau`` written here from the link parameters, analytic inverse
kinematics of the tip path, and the map ``tau = B(theta) [F1, F2]`` of the two
perpendicular end forces (virtual work: F1 at P1 moves by L1 dtheta1, F2 at P2 by
(L1 cos theta2 + L2) dtheta1 + L2 dtheta2 along its line).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from servoctc import Newton, ServoConstraintCTC
from servoctc.cases.two_link_arm import END, START, T1, T2, reference, scenario
from servoctc.model.library import read_builtin

L1, L2, M1, M2, C1, C2, I1, I2, G = 1.0, 0.8, 2.0, 1.5, 0.5, 0.4, 0.17, 0.08, 9.81
S9 = Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])


def tip_path(t):
    tau = np.clip((t - T1) / (T2 - T1), 0.0, 1.0)
    inside = (t > T1) & (t < T2)
    s = [S9(tau)] + [S9.deriv(k)(tau) * inside / (T2 - T1) ** k for k in range(1, 3)]
    d = np.subtract(END, START)
    p = [np.stack([d[0] * sk, d[1] * sk], -1) for sk in s]
    p[0] = p[0] + np.asarray(START)
    return p  # position, velocity, acceleration, each (len(t), 2)


def inverse_kinematics(p):
    """Elbow branch of the reference pose (theta1 = -90 deg, theta2 = +90 deg)."""
    x, z = p[..., 0], p[..., 1]
    th2 = np.arccos((x**2 + z**2 - L1**2 - L2**2) / (2 * L1 * L2))
    th1 = np.arctan2(z, x) - np.arctan2(L2 * np.sin(th2), L1 + L2 * np.cos(th2))
    return np.stack([th1, th2], -1)


def joint_motion(t):
    p, v, a = tip_path(t)
    th = inverse_kinematics(p)
    s1, c1 = np.sin(th[:, 0]), np.cos(th[:, 0])
    s12, c12 = np.sin(th.sum(1)), np.cos(th.sum(1))
    J = np.empty((len(t), 2, 2))
    J[:, 0, 0], J[:, 0, 1] = -L1 * s1 - L2 * s12, -L2 * s12
    J[:, 1, 0], J[:, 1, 1] = L1 * c1 + L2 * c12, L2 * c12
    thd = np.linalg.solve(J, v[..., None])[..., 0]
    w1, w12 = thd[:, 0], thd.sum(1)
    Jdot_thd = np.stack(
        [-L1 * c1 * w1**2 - L2 * c12 * w12**2, -L1 * s1 * w1**2 - L2 * s12 * w12**2], -1
    )
    thdd = np.linalg.solve(J, (a - Jdot_thd)[..., None])[..., 0]
    return th, thd, thdd


def joint_torques(th, thd, thdd):
    """Minimal-coordinate inverse dynamics of the two-link arm (z up, gravity -z)."""
    c2, s2 = np.cos(th[:, 1]), np.sin(th[:, 1])
    m11 = M1 * C1**2 + I1 + M2 * (L1**2 + C2**2 + 2 * L1 * C2 * c2) + I2
    m12 = M2 * (C2**2 + L1 * C2 * c2) + I2
    m22 = M2 * C2**2 + I2
    hh = M2 * L1 * C2 * s2
    w1, w2 = thd[:, 0], thd[:, 1]
    cor = np.stack([-hh * (2 * w1 * w2 + w2**2), hh * w1**2], -1)
    g1 = (M1 * C1 + M2 * L1) * G * np.cos(th[:, 0]) + M2 * C2 * G * np.cos(th.sum(1))
    g2 = M2 * C2 * G * np.cos(th.sum(1))
    Mth = np.stack(
        [np.stack([m11, m12], -1), np.stack([m12, np.broadcast_to(m22, m12.shape)], -1)], -2
    )
    return (Mth @ thdd[..., None])[..., 0] + cor + np.stack([g1, g2], -1)


def forces_from_torques(th, tau):
    """[F1, F2] from tau = B [F1, F2], B = [[L1, L1 cos th2 + L2], [0, L2]]."""
    F2 = tau[:, 1] / L2
    F1 = (tau[:, 0] - (L1 * np.cos(th[:, 1]) + L2) * F2) / L1
    return np.stack([F1, F2], -1)


def natural(th):
    p1 = L1 * np.stack([np.cos(th[:, 0]), np.sin(th[:, 0])], -1)
    p2 = p1 + L2 * np.stack([np.cos(th.sum(1)), np.sin(th.sum(1))], -1)
    return np.hstack([p1, p2])


def run_loop(h, KP=0.0, KD=0.0, t_end=3.0, measure=None):
    md = read_builtin("two_link_arm").model
    ctrl = ServoConstraintCTC(md, KP, KD, h, solver=Newton(tol=1e-12))
    q = read_builtin("two_link_arm").reference_pose
    loop = ctrl.loop(reference(), q)
    ts, us, qds = [], [], []
    for i in range(round(t_end / h)):
        qm, qdm = (q, np.zeros(4)) if measure is None else measure(i)
        sol = loop.step(qm, qdm)
        ts.append(sol.t)
        us.append(sol.u)
        qds.append(sol.desired.qd)
    return np.array(ts), np.array(us), np.array(qds)


def test_oracle_is_consistent_at_rest():
    """At rest at the reference pose the oracle's forces hold the arm against gravity:
    the moments about O and about P1 of the weights balance F1 L1 and F2 L2."""
    th = np.array([[-np.pi / 2, np.pi / 2]])
    tau = joint_torques(th, np.zeros((1, 2)), np.zeros((1, 2)))
    # link1 hangs (no moment), link2 horizontal: M2 G C2 about P1 and about O alike
    np.testing.assert_allclose(tau, [[M2 * G * C2, M2 * G * C2]], atol=1e-12)
    np.testing.assert_allclose(natural(th), [[0.0, -1.0, 0.8, -1.0]], atol=1e-15)


def test_desired_configuration_is_the_inverse_kinematics():
    """Fully actuated: servo- and geometric constraints fix q^d at every step, whatever the
    gains and the measured state (here gains and a wrong measurement)."""
    rng = np.random.default_rng(1)
    t, _, qd = run_loop(
        0.01,
        KP=300.0,
        KD=30.0,
        measure=lambda i: (rng.normal(size=4) * 0.01 + [0, -1, 0.8, -1], rng.normal(size=4)),
    )
    th = inverse_kinematics(tip_path(t)[0])
    np.testing.assert_allclose(qd, natural(th), atol=1e-11)


def test_feedforward_converges_to_minimal_coordinate_inverse_dynamics():
    hs = np.array([0.01, 0.005, 0.0025])
    err = []
    for h in hs:
        t, u, _ = run_loop(h)
        th, thd, thdd = joint_motion(t)
        err.append(np.abs(u - forces_from_torques(th, joint_torques(th, thd, thdd))).max(axis=0))
    err = np.array(err)
    slopes = [np.polyfit(np.log(hs), np.log(err[:, k]), 1)[0] for k in range(2)]
    assert slopes == pytest.approx([1.0, 1.0], abs=0.1), (slopes, err)
    assert err[-1].max() < 0.05  # N (measured 0.024 N), against |F| up to 8.1 N


def test_static_holding_is_exact():
    """Holding a pose, the inputs are the static torques of the oracle to round-off."""
    t, u, _ = run_loop(0.01, t_end=0.4)
    th = np.tile([[-np.pi / 2, np.pi / 2]], (len(t), 1))
    F = forces_from_torques(th, joint_torques(th, 0 * th, 0 * th))
    np.testing.assert_allclose(u, F, atol=1e-9)


@pytest.mark.slow
def test_arm_scenario_tracks_and_plots():
    res = scenario().run()
    assert res.success
    s = res.summary()
    assert max(abs(v) for v in s["servo_error_final"].values()) < 1e-4  # m, after 1 s at rest
    assert res.plot().axes and res.plot("figure3").axes
