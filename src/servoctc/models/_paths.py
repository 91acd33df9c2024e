"""Smooth rest-to-rest profiles for the benchmark scenarios (from ``trajectories.profile``)."""

from __future__ import annotations

import casadi as ca

from ..trajectories import Profile, profile


def smoothstep9(t1: float, t2: float) -> Profile:
    r"""``s(t)`` rising from 0 (``t <= t1``) to 1 (``t >= t2``), the degree-9 polynomial
    ``s = 126 tau^5 - 420 tau^6 + 540 tau^7 - 315 tau^8 + 70 tau^9``,
    ``tau = (t - t1)/(t2 - t1)``, whose derivatives up to the 4th vanish at both ends:
    the profile is C4, as smooth as the overhead crane's exact inverse dynamics needs."""
    T = float(t2) - float(t1)

    def fn(t: ca.SX) -> ca.SX:
        tau = ca.fmin(ca.fmax((t - t1) / T, 0.0), 1.0)
        return tau**5 * (126 + tau * (-420 + tau * (540 + tau * (-315 + 70 * tau))))

    return profile(fn, f"s9({t1:g}, {t2:g})")
