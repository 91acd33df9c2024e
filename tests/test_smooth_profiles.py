"""C2-smooth profiles: exact values and derivatives, continuity at the knots."""

from __future__ import annotations

import numpy as np
import pytest

from servoctc._core.errors import ModelError
from servoctc.trajectories import blended_ramp, quintic, ramp

EPS = 1e-9


def _jumps(p, knots, order):
    d = p.derivative(order)
    return [abs(d(k + EPS) - d(k - EPS)) for k in knots]


@pytest.mark.parametrize(
    ("prof", "knots"),
    [
        (quintic(2, 4), (2, 4)),
        (quintic(0.5, 3.25), (0.5, 3.25)),
        (blended_ramp(2, 4, 0.5), (1.75, 2.25, 3.75, 4.25)),
        (blended_ramp(2, 4, 2.0), (1.0, 3.0, 5.0)),  # blends meet in the middle
    ],
)
def test_c2_at_the_knots(prof, knots):
    for order in (0, 1, 2):
        assert max(_jumps(prof, knots, order)) < 1e-6, order
    # and genuinely not C3 at the ends (jerk jumps), so the test can tell
    assert max(_jumps(prof, knots, 3)) > 1e-3


def test_ramp_is_only_c0():
    w = ramp(2, 4)
    assert max(_jumps(w, (2, 4), 0)) < 1e-6
    assert min(_jumps(w, (2, 4), 1)) == pytest.approx(0.5)


def test_quintic_closed_form(rng):
    t1, t2 = 2.0, 4.0
    w = quintic(t1, t2)
    t = rng.uniform(t1, t2, 20)
    s = (t - t1) / (t2 - t1)
    np.testing.assert_allclose(w(t), 10 * s**3 - 15 * s**4 + 6 * s**5, atol=1e-14)
    np.testing.assert_allclose(
        w.derivative()(t), (30 * s**2 - 60 * s**3 + 30 * s**4) / (t2 - t1), atol=1e-13
    )
    np.testing.assert_allclose(
        w.derivative(2)(t), (60 * s - 180 * s**2 + 120 * s**3) / (t2 - t1) ** 2, atol=1e-12
    )
    assert w.derivative()(3.0) == pytest.approx(1.875 / (t2 - t1))
    assert (w(0.0), w(10.0)) == (0.0, 1.0)


def test_blended_ramp_equals_the_ramp_outside_the_blends(rng):
    w, r = blended_ramp(2, 4, 0.6), ramp(2, 4)
    t = np.concatenate(
        [rng.uniform(0, 1.7, 10), rng.uniform(2.3, 3.7, 10), rng.uniform(4.3, 9, 10)]
    )
    np.testing.assert_allclose(w(t), r(t), atol=1e-14)
    # velocity by the smoothstep inside the first blend; peak acceleration 1.5/((t2-t1) tb)
    v = w.derivative()
    s = 0.3
    assert v(1.7 + s * 0.6) == pytest.approx(0.5 * (3 * s**2 - 2 * s**3))
    assert w.derivative(2)(2.0) == pytest.approx(1.5 / (2 * 0.6))


def test_integral_of_velocity_is_the_step():
    w = blended_ramp(1, 2, 0.4)
    t = np.linspace(0, 3, 30001)
    v = w.derivative()(t)
    assert np.sum((v[1:] + v[:-1]) / 2 * np.diff(t)) == pytest.approx(1.0, abs=1e-8)


def test_profiles_compose_and_record_text():
    p = 0.8 - 0.2 * quintic(2, 4)
    assert p(5.0) == pytest.approx(0.6) and p.text == "0.8 - 0.2*quintic(2, 4)"
    assert blended_ramp(2, 4, 0.5).text == "wb(2, 4, 0.5)"


@pytest.mark.parametrize(
    ("call", "msg"),
    [
        (lambda: quintic(4, 2), "greater"),
        (lambda: blended_ramp(2, 4, 0.0), "blend"),
        (lambda: blended_ramp(2, 4, 2.5), "blend"),
        (lambda: blended_ramp(2, 4, float("nan")), "finite"),
    ],
)
def test_invalid(call, msg):
    with pytest.raises(ModelError, match=msg):
        call()


# -- smoothstep(t1, t2, order): C^order, degree 2 order + 1 -----------------------------
def _oracle(order):
    """The smoothstep polynomial from its end conditions alone (independent of the
    closed-form coefficients): degree 2k+1, s(0) = 0, s(1) = 1, s^(j)(0) = s^(j)(1) = 0
    for j = 1..k, solved as a linear system."""
    from numpy.polynomial import Polynomial

    deg = 2 * order + 1
    rows, rhs = [], []
    for x, val in ((0.0, 0.0), (1.0, 1.0)):
        for j in range(order + 1):
            basis = [Polynomial.basis(p).deriv(j)(x) for p in range(deg + 1)]
            rows.append(basis)
            rhs.append(val if j == 0 else 0.0)
    return Polynomial(np.linalg.solve(np.array(rows), np.array(rhs)))


@pytest.mark.parametrize("order", [1, 2, 3, 4, 6])
def test_smoothstep_is_the_polynomial_of_its_end_conditions(order, rng):
    from servoctc.trajectories import smoothstep, smoothstep_coefficients

    t1, t2 = 0.5, 3.0
    T = t2 - t1
    s, P = smoothstep(t1, t2, order=order), _oracle(order)
    coef = np.zeros(2 * order + 2)
    coef[order + 1 :] = smoothstep_coefficients(order)
    np.testing.assert_allclose(coef, P.coef, atol=1e-7 * np.abs(coef).max())
    t = rng.uniform(t1, t2, 25)
    tau = (t - t1) / T
    for k in range(order + 2):  # exact derivatives, through the first non-zero jump
        scale = np.abs(P.deriv(k)(np.linspace(0, 1, 101))).max() / T**k
        np.testing.assert_allclose(
            s.derivative(k)(t), P.deriv(k)(tau) / T**k, rtol=0, atol=1e-9 * scale
        )
    assert (s(t1 - 1.0), s(t1), s((t1 + t2) / 2), s(t2), s(t2 + 1.0)) == pytest.approx(
        (0.0, 0.0, 0.5, 1.0, 1.0), abs=1e-15
    )
    # C^order at the knots, and genuinely not C^(order+1) (jumps relative to the size
    # of that derivative)
    grid = np.linspace(t1, t2, 201)
    for k in range(order + 2):
        rel = max(_jumps(s, (t1, t2), k)) / np.abs(s.derivative(k)(grid)).max()
        assert (rel < 1e-6) if k <= order else (rel > 1e-2), (k, rel)


def test_smoothstep_order_2_is_the_quintic_and_order_4_the_crane_polynomial():
    from numpy.polynomial import Polynomial

    from servoctc.trajectories import smoothstep

    t = np.linspace(0, 5, 5001)
    np.testing.assert_allclose(smoothstep(1, 4, order=2)(t), quintic(1, 4)(t), atol=1e-15)
    s9 = Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
    tau = np.clip((t - 0.5) / 4.0, 0, 1)
    np.testing.assert_allclose(smoothstep(0.5, 4.5, order=4)(t), s9(tau), atol=1e-14)
    assert smoothstep(0.5, 4.5, order=4).text == "smoothstep4(0.5, 4.5)"
    assert (2 * smoothstep(0.5, 4.5, order=4)).text == "2*smoothstep4(0.5, 4.5)"


@pytest.mark.parametrize(
    ("kwargs", "msg"),
    [
        ({"t1": 2, "t2": 1, "order": 4}, "t2=1 must be greater than t1=2"),
        ({"t1": 0, "t2": 1, "order": 0}, "order=0 is invalid; expected an integer from 1 to 10"),
        ({"t1": 0, "t2": 1, "order": 11}, "order=11 is invalid"),
        ({"t1": 0, "t2": 1, "order": 4.0}, "order=4.0 is invalid"),
        ({"t1": 0, "t2": 1, "order": True}, "order=True is invalid"),
        ({"t1": 0, "t2": float("inf"), "order": 2}, "finite"),
    ],
)
def test_smoothstep_invalid(kwargs, msg):
    from servoctc.trajectories import smoothstep

    with pytest.raises(ModelError, match=msg):
        smoothstep(**kwargs)
    with pytest.raises(TypeError):
        smoothstep(0, 1, 4)  # order is keyword-only: smoothstep(0, 1, order=4)


@pytest.mark.parametrize(
    ("table", "expected"),
    [
        ({"kind": "quintic", "t1": 2.0, "t2": 4.0, "start": 0.8, "rise": -0.2}, "q"),
        ({"kind": "quintic", "t1": 2.0, "t2": 4.0, "rise": 0.4}, "q0"),
        (
            {
                "kind": "blended_ramp",
                "t1": 2.0,
                "t2": 4.0,
                "blend": 0.5,
                "start": -1.5,
                "end": -1.1,
            },
            "b",
        ),
        ({"kind": "smoothstep", "t1": 0.5, "t2": 4.5, "order": 4, "start": -2.0, "rise": 0.5}, "s"),
    ],
)
def test_scenario_profile_kinds_are_the_trajectory_functions(table, expected):
    """The scenario file's smooth kinds are ``start + rise * w`` with the functions of
    servoctc.trajectories, bit for bit (``end`` gives ``rise = end - start``)."""
    from servoctc.scenario.files import build_profile
    from servoctc.trajectories import smoothstep

    p = build_profile(table)
    w = {
        "q": 0.8 - 0.2 * quintic(2, 4),
        "q0": 0.4 * quintic(2, 4),
        "b": -1.5 + (-1.1 - -1.5) * blended_ramp(2, 4, 0.5),
        "s": -2.0 + 0.5 * smoothstep(0.5, 4.5, order=4),
    }[expected]
    t = np.linspace(0, 6, 6001)
    for k in range(3):
        np.testing.assert_array_equal(p.derivative(k)(t), w.derivative(k)(t))
    assert p(0.0) == table.get("start", 0.0)
