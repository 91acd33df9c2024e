"""C2-smooth profiles: exact values and derivatives, continuity at the knots."""

from __future__ import annotations

import numpy as np
import pytest

from servoctc.errors import ModelError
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
