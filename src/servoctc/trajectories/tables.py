r"""A tabulated profile: values (and derivatives) at knots, interpolated by Hermite pieces.

``table(t, value, rate=None, accel=None)`` is the profile through the knots
``(t_k, value_k)``, ``k = 0 .. K``, as one CasADi ``SX`` expression of the time symbol
``servoctc.trajectories.T`` (so that it is evaluated, differentiated and
sampled like every other profile, on every backend). On the segment
``[t_k, t_{k+1}]`` of width ``H_k``, with ``s = (t - t_k) / H_k``:

* ``value`` only: **linear** (C0, the paper's ramps are C0 too);
* ``value`` and ``rate`` (``dp/dt`` at the knots): the **cubic Hermite** piece, C1;
* ``value``, ``rate`` and ``accel`` (``d2p/dt2``): the **quintic Hermite** piece, C2,
  the default of a plan (:mod:`servoctc.planning`)::

      p(s) = p_k H0 + H_k v_k H1 + H_k^2 a_k H2 + p_{k+1} H3 + H_k v_{k+1} H4
             + H_k^2 a_{k+1} H5

      H0 = 1 - 10 s^3 + 15 s^4 - 6 s^5     H3 = 10 s^3 - 15 s^4 + 6 s^5
      H1 = s - 6 s^3 + 8 s^4 - 3 s^5       H4 = -4 s^3 + 7 s^4 - 3 s^5
      H2 = (s^2 - 3 s^3 + 3 s^4 - s^5)/2   H5 = (s^3 - 2 s^4 + s^5)/2

  which takes the value, the rate and the acceleration of both knots, so value, first
  and second derivative are continuous at every knot.

Each piece is stored as the coefficients of a polynomial in ``s`` (Horner's rule); the
piece of ``t`` is selected by a chain of ``if_else`` on the knots, which picks the
coefficients exactly (no rounding), so that at every knot the profile is ``value_k`` to
the last bit of the polynomial's evaluation. The cost is about ``8 K`` operations per
evaluation (a few microseconds for a few hundred knots). Outside ``[t_0, t_K]`` the profile
holds the end values (``t`` is clamped): with zero rate and acceleration at both ends (a
rest-to-rest table) it is as smooth there as inside.

Derivatives are exact (CasADi's AD of the pieces: the comparisons have zero derivative),
so ``profile.derivative()`` of a quintic table is the C1 quartic-piece derivative.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ModelError
from .profiles import Profile, T

__all__ = ["TABLE_ORDERS", "table", "table_coefficients"]

#: the smoothness of a table by the columns given: the continuity class (C^k)
TABLE_ORDERS = {("value",): 0, ("value", "rate"): 1, ("value", "rate", "accel"): 2}

# the Hermite bases in the monomials s^0 .. s^5: rows p0, H v0, H^2 a0, p1, H v1, H^2 a1
_QUINTIC = np.array(
    [
        [1, 0, 0, -10, 15, -6],
        [0, 1, 0, -6, 8, -3],
        [0, 0, 0.5, -1.5, 1.5, -0.5],
        [0, 0, 0, 10, -15, 6],
        [0, 0, 0, -4, 7, -3],
        [0, 0, 0, 0.5, -1, 0.5],
    ]
)
# cubic: rows p0, H v0, p1, H v1 in s^0 .. s^3
_CUBIC = np.array([[1, 0, -3, 2], [0, 1, -2, 1], [0, 0, 3, -2], [0, 0, -1, 1]], dtype=float)


def _column(name: str, x: Any, size: int | None) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"table: {name} must be a list of numbers, got {x!r}") from None
    if a.ndim != 1 or (size is not None and a.size != size):
        want = "a list" if size is None else f"a list of {size} numbers (one per knot)"
        raise ModelError(f"table: {name} is invalid; expected {want}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        k = int(np.argmax(~np.isfinite(a)))
        raise ModelError(f"table: {name}[{k}]={float(a[k])!r} is invalid; expected a finite number")
    return a


def table_coefficients(
    t: Sequence[float],
    value: Sequence[float],
    rate: Sequence[float] | None = None,
    accel: Sequence[float] | None = None,
) -> np.ndarray:
    """The polynomial coefficients of the pieces: ``K x (d + 1)`` for ``K`` segments and
    degree ``d`` (1, 3 or 5 as the columns given), row ``k`` the coefficients of
    ``s^0 .. s^d`` on ``[t_k, t_{k+1}]`` with ``s = (t - t_k) / H_k`` (module docstring).
    Raises ModelError for knots that do not increase strictly, columns of other lengths,
    non-finite entries, or ``accel`` without ``rate``."""
    tk = _column("t", t, None)
    if tk.size < 2:
        raise ModelError(f"table: t needs at least 2 knots, got {tk.size}")
    dt = np.diff(tk)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise ModelError(
            f"table: t must increase strictly; t[{k}]={tk[k]!r} and t[{k + 1}]={tk[k + 1]!r}"
        )
    p = _column("value", value, tk.size)
    if rate is None:
        if accel is not None:
            raise ModelError("table: accel needs rate (the quintic piece takes both)")
        return np.column_stack([p[:-1], np.diff(p)])
    H, vr = dt, _column("rate", rate, tk.size)
    if accel is None:
        return np.column_stack([p[:-1], H * vr[:-1], p[1:], H * vr[1:]]) @ _CUBIC
    a = _column("accel", accel, tk.size)
    data = np.column_stack([p[:-1], H * vr[:-1], H**2 * a[:-1], p[1:], H * vr[1:], H**2 * a[1:]])
    return data @ _QUINTIC


def _select(tc: ca.SX, knots: np.ndarray, rows: np.ndarray) -> list[ca.SX]:
    """The entries of ``rows[k]`` for the segment ``k`` that holds ``tc`` (a chain of
    ``if_else``: exact selection), one SX per column."""
    out = []
    for j in range(rows.shape[1]):
        e = ca.SX(float(rows[0, j]))
        for k in range(1, rows.shape[0]):
            e = ca.if_else(tc >= float(knots[k]), float(rows[k, j]), e)
        out.append(e)
    return out


def table(
    t: Sequence[float],
    value: Sequence[float],
    rate: Sequence[float] | None = None,
    accel: Sequence[float] | None = None,
) -> Profile:
    """The profile through the knots (module docstring): linear with ``value`` alone,
    cubic Hermite (C1) with ``rate``, quintic Hermite (C2) with ``rate`` and ``accel``;
    the end values held outside ``[t_0, t_K]``.

    >>> p = table([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, -6.0, 0.0])
    >>> p(0.5), p(1.0), round(p.derivative(2)(1.0), 12), p(3.0)
    (0.40625, 1.0, -6.0, 0.0)
    >>> p.text
    'table(C2, 3 knots, 0..2 s)'
    """
    coef = table_coefficients(t, value, rate, accel)
    tk = np.asarray(t, dtype=float)
    order = 0 if rate is None else (1 if accel is None else 2)
    # clamped by if_else, not fmin/fmax (whose derivative at a tie is 1/2)
    tc = ca.if_else(T < float(tk[0]), float(tk[0]), ca.if_else(T > float(tk[-1]), float(tk[-1]), T))
    rows = np.column_stack([tk[:-1], 1.0 / np.diff(tk), coef])
    start, inv_h, *c = _select(tc, tk, rows)
    s = (tc - start) * inv_h
    poly = c[-1]
    for cj in reversed(c[:-1]):  # Horner's rule
        poly = cj + s * poly
    return Profile(poly, f"table(C{order}, {tk.size} knots, {tk[0]:g}..{tk[-1]:g} s)")
