"""Profiles: scalar reference signals ``p_k(t)`` for the servo-constraints
``g(q) - p(t) = 0``.

A :class:`Profile` is a scalar function of time held as a CasADi ``SX``
expression of one time symbol, so that it can be evaluated, differentiated
exactly and, later, code-generated together with the model. Profiles combine
with ``+``, ``-``, ``*`` and ``/`` by numbers and by other profiles::

    >>> h_cc = 0.8 - 0.2 * ramp(2, 4)
    >>> round(h_cc(3.0), 12)
    0.7
    >>> h_cc.text
    '0.8 - 0.2*w(2, 4)'

Rest-to-rest steps from 0 to 1: :func:`ramp` (C0, the paper's), :func:`quintic` and
:func:`blended_ramp` (C2), :func:`smoothstep` (C^k for an order ``k`` from 1 to 10;
the overhead crane needs C4).

They combine into the :class:`~servoctc.trajectories.reference.Reference` of a task.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .._core.bounds import WORK_BOUNDS
from .._core.errors import ModelError

__all__ = [
    "Profile",
    "blended_ramp",
    "constant",
    "profile",
    "quintic",
    "ramp",
    "smoothstep",
    "smoothstep_coefficients",
]

#: the time symbol shared by all profiles
T = ca.SX.sym("t")


def _num(x: Any, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(x):
        hint = "; build time functions with servoctc.profile(fn, text)" if callable(x) else ""
        raise ModelError(f"{what}={x!r} is invalid; expected a finite number{hint}")
    return float(x)


def _fmt(c: float) -> str:
    return f"{c:g}"


@dataclass(frozen=True, eq=False)
class Profile:
    """A scalar function of time ``t`` (s), as a CasADi expression.

    Build profiles with :func:`ramp` and :func:`constant` and arithmetic.
    ``text`` is a readable formula recorded in result files.
    """

    expr: ca.SX = field(repr=False)
    text: str
    _fn: ca.Function = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.expr, ca.SX) or self.expr.numel() != 1:
            raise ModelError(
                "Profile: expr must be a scalar casadi.SX expression of trajectories.T"
            )
        object.__setattr__(self, "_fn", ca.Function("profile", [T], [self.expr]))

    def __call__(self, t: Any) -> Any:
        """Value at time(s) ``t``: a float for a scalar, an array for an array."""
        ta = np.asarray(t, dtype=float)
        if ta.ndim == 0:
            return float(self._fn(float(ta)))
        out = np.array(self._fn.map(ta.size)(ta.reshape(1, -1)), dtype=float)
        return out.reshape(ta.shape)

    def derivative(self, order: int = 1) -> Profile:
        """Exact time derivative (algorithmic differentiation)."""
        expr, text = self.expr, self.text
        for _ in range(order):
            expr = ca.jacobian(expr, T)
            text = f"d/dt[{text}]"
        return Profile(expr, text)

    # -- arithmetic ------------------------------------------------------------
    @staticmethod
    def _wrap(other: Any) -> Profile:
        if isinstance(other, Profile):
            return other
        c = _num(other, "Profile operand")
        return Profile(ca.SX(c), _fmt(c))

    def __add__(self, other: Any) -> Profile:
        o = self._wrap(other)
        return Profile(self.expr + o.expr, f"{self.text} + {o.text}")

    def __radd__(self, other: Any) -> Profile:
        return self._wrap(other) + self

    def __sub__(self, other: Any) -> Profile:
        o = self._wrap(other)
        return Profile(self.expr - o.expr, f"{self.text} - {_paren_sum(o.text)}")

    def __rsub__(self, other: Any) -> Profile:
        return self._wrap(other) - self

    def __mul__(self, other: Any) -> Profile:
        o = self._wrap(other)
        return Profile(self.expr * o.expr, f"{_paren_sum(self.text)}*{_paren_sum(o.text)}")

    def __rmul__(self, other: Any) -> Profile:
        return self._wrap(other) * self

    def __truediv__(self, other: Any) -> Profile:
        o = self._wrap(other)
        return Profile(self.expr / o.expr, f"{_paren_sum(self.text)}/{_paren_atom(o.text)}")

    def __rtruediv__(self, other: Any) -> Profile:
        return self._wrap(other) / self

    def __neg__(self) -> Profile:
        return Profile(-self.expr, f"-{_paren_sum(self.text)}")


def _top_level(text: str, chars: str) -> bool:
    """Whether ``text`` has one of ``chars`` outside parentheses (a leading sign excepted)."""
    depth = 0
    for k, ch in enumerate(text):
        depth += (ch == "(") - (ch == ")")
        if depth == 0 and k > 0 and ch in chars:
            return True
    return False


def _paren_sum(text: str) -> str:
    """Parenthesise a sum or difference (for use beside * / or after -)."""
    return f"({text})" if _top_level(text, "+-") else text


def _paren_atom(text: str) -> str:
    """Parenthesise anything but a single factor (for use as a divisor)."""
    return f"({text})" if _top_level(text, "+-*/") else text


def constant(value: float) -> Profile:
    """``p(t) = value``."""
    c = _num(value, "constant value")
    return Profile(ca.SX(c), _fmt(c))


def profile(function: Callable[[ca.SX], ca.SX], text: str) -> Profile:
    """A profile from any CasADi expression of time, e.g.
    ``profile(lambda t: 0.3 * ca.sin(1.5 * t), "0.3 sin(1.5 t)")``."""
    if not callable(function):
        raise ModelError("profile: function must be callable t -> casadi.SX")
    expr = function(T)
    if not isinstance(expr, ca.SX):
        expr = ca.SX(expr)
    return Profile(expr, str(text))


def ramp(t1: float, t2: float) -> Profile:
    """The paper's modified ramp ``w(t1, t2)`` (Fig. 2)::

        w = 0                    for t <= t1
        w = (t - t1)/(t2 - t1)   for t1 < t < t2
        w = 1                    for t >= t2

    Continuous, with jumps of the first derivative at ``t1`` and ``t2``.
    """
    a, b = _num(t1, "ramp t1"), _num(t2, "ramp t2")
    if b <= a:
        raise ModelError(f"ramp: t2={t2!r} must be greater than t1={t1!r}")
    expr = ca.fmin(ca.fmax((T - a) / (b - a), 0.0), 1.0)
    return Profile(expr, f"w({_fmt(a)}, {_fmt(b)})")


def _clip01(x: ca.SX) -> ca.SX:
    return ca.fmin(ca.fmax(x, 0.0), 1.0)


def quintic(t1: float, t2: float) -> Profile:
    """Minimum-jerk step from 0 at ``t1`` to 1 at ``t2``, C2-smooth::

        s = (t - t1)/(t2 - t1) clipped to [0, 1],   w = 10 s^3 - 15 s^4 + 6 s^5

    Velocity and acceleration are zero at both ends; the peak velocity is
    ``1.875/(t2 - t1)`` at the midpoint (the ramp's is ``1/(t2 - t1)``).

    >>> w = quintic(2, 4)
    >>> w(1.0), w(3.0), w(5.0)
    (0.0, 0.5, 1.0)
    >>> round(w.derivative()(3.0), 12), round(w.derivative(2)(2.0), 12)
    (0.9375, 0.0)
    """
    a, b = _num(t1, "quintic t1"), _num(t2, "quintic t2")
    if b <= a:
        raise ModelError(f"quintic: t2={t2!r} must be greater than t1={t1!r}")
    s = _clip01((T - a) / (b - a))
    expr = s**3 * (10 - 15 * s + 6 * s**2)
    return Profile(expr, f"quintic({_fmt(a)}, {_fmt(b)})")


def blended_ramp(t1: float, t2: float, blend: float) -> Profile:
    """The ramp ``w(t1, t2)`` with both corners blended over ``blend`` seconds, C2-smooth.

    Each corner is replaced, on ``[t_k - blend/2, t_k + blend/2]``, by a piece whose
    velocity rises (falls) by the cubic smoothstep, so velocity and acceleration are
    continuous and zero outside the motion. Outside the blend windows the profile
    equals the ramp exactly (the blends are centred on the corners, so the motion
    starts ``blend/2`` before ``t1``). ``0 < blend <= t2 - t1``. The peak velocity is
    the ramp's ``1/(t2 - t1)``; the peak acceleration is ``1.5/((t2 - t1) blend)``.

    >>> w = blended_ramp(2, 4, 0.5)
    >>> w(1.75), w(3.0), w(4.25)
    (0.0, 0.5, 1.0)
    >>> round(w.derivative()(3.0), 12), round(w.derivative(2)(2.0), 12)
    (0.5, 1.5)
    """
    a, b = _num(t1, "blended_ramp t1"), _num(t2, "blended_ramp t2")
    tb = _num(blend, "blended_ramp blend")
    if b <= a:
        raise ModelError(f"blended_ramp: t2={t2!r} must be greater than t1={t1!r}")
    if not 0 < tb <= b - a:
        raise ModelError(
            f"blended_ramp: blend={blend!r} is invalid; expected 0 < blend <= t2 - t1 = {b - a:g}"
        )

    def corner(tau: ca.SX) -> ca.SX:
        # smoothed max(tau, 0): tb (s^3 - s^4/2) on |tau| < tb/2, s = (tau + tb/2)/tb
        s = _clip01((tau + tb / 2) / tb)
        return ca.if_else(tau >= tb / 2, tau, tb * (s**3 - s**4 / 2))

    expr = (corner(T - a) - corner(T - b)) / (b - a)
    return Profile(expr, f"wb({_fmt(a)}, {_fmt(b)}, {_fmt(tb)})")


#: highest order accepted by :func:`smoothstep` (degree 2*order + 1)
SMOOTHSTEP_MAX_ORDER = int(WORK_BOUNDS["smoothstep.order"].high)
#: from this order on :func:`smoothstep` is evaluated in its Bernstein form (its terms all
#: positive, accurate to a few ulps); below it by Horner's rule on its coefficients, whose
#: rounding (at most 5e-14 for order 4) the index-5 tasks do not feel
SMOOTHSTEP_BERNSTEIN_ORDER = 5


def smoothstep_coefficients(order: int) -> tuple[int, ...]:
    """Integer coefficients ``c_j`` of the smoothstep of ``order`` ``k``,
    ``s = tau^(k+1) * sum_j c_j tau^j`` (``j = 0..k``), with
    ``c_j = (-1)^j C(k+j, j) C(2k+1, k-j)``.

    >>> smoothstep_coefficients(2)  # 10 tau^3 - 15 tau^4 + 6 tau^5, the quintic
    (10, -15, 6)
    >>> smoothstep_coefficients(4)  # degree 9, C4
    (126, -420, 540, -315, 70)
    """
    k = _order(order)
    return tuple(
        (-1) ** j * math.comb(k + j, j) * math.comb(2 * k + 1, k - j) for j in range(k + 1)
    )


def _order(order: Any) -> int:
    if (
        isinstance(order, bool)
        or not isinstance(order, numbers.Integral)
        or not 1 <= order <= SMOOTHSTEP_MAX_ORDER
    ):
        raise ModelError(
            f"smoothstep: order={order!r} is invalid; expected an integer from 1 to "
            f"{SMOOTHSTEP_MAX_ORDER} (the number of derivatives that vanish at both ends)"
        )
    return int(order)


def smoothstep(t1: float, t2: float, *, order: int) -> Profile:
    """Rest-to-rest step from 0 at ``t1`` to 1 at ``t2`` whose first ``order``
    derivatives vanish at both ends: C^order, a polynomial of degree
    ``2 order + 1`` in between::

        tau = (t - t1)/(t2 - t1) clipped to [0, 1]
        s   = tau^(k+1) * sum_{j=0..k} (-1)^j C(k+j, j) C(2k+1, k-j) tau^j,   k = order

        order 1: 3 tau^2 - 2 tau^3                (cubic, C1)
        order 2: 10 tau^3 - 15 tau^4 + 6 tau^5   (the polynomial of quintic(), C2)
        order 4: 126 tau^5 - 420 tau^6 + 540 tau^7 - 315 tau^8 + 70 tau^9   (C4)

    It is the unique polynomial of that degree with these end conditions; it is
    antisymmetric about the midpoint (``s(1/2) = 1/2``) and its derivative of order
    ``order + 1`` jumps at the ends. Derivatives are exact (algorithmic
    differentiation of the expression). Orders up to 4 are evaluated by Horner's rule;
    from order 5 on (:data:`SMOOTHSTEP_BERNSTEIN_ORDER`) by the Bernstein form
    ``sum_{j > k} C(2k+1, j) tau^j (1 - tau)^(2k+1-j)``, whose terms are all positive, so
    that the value is accurate to a few ulps (Horner's rule on the alternating
    coefficients, up to 1.2e6 for order 8, would lose 1e-10, which the index-9 task of
    order 8 amplifies by 2^8/h^8 in its inputs). Use order 4 where
    the inverse dynamics needs the 4th derivative of the path, as the overhead crane's
    does (:mod:`servoctc.cases.crane`); ``quintic(t1, t2)`` is order 2 with the
    polynomial written out.

    >>> s = smoothstep(0.5, 4.5, order=4)
    >>> s(0.0), s(2.5), s(9.0)
    (0.0, 0.5, 1.0)
    >>> round(s.derivative()(2.5), 12)  # 315/128 / (t2 - t1)
    0.615234375
    >>> s.text
    'smoothstep4(0.5, 4.5)'
    """
    k = _order(order)
    a, b = _num(t1, "smoothstep t1"), _num(t2, "smoothstep t2")
    if b <= a:
        raise ModelError(f"smoothstep: t2={t2!r} must be greater than t1={t1!r}")
    tau = _clip01((T - a) / (b - a))
    if k >= SMOOTHSTEP_BERNSTEIN_ORDER:
        return Profile(_binomial_tail(tau, k), f"smoothstep{k}({_fmt(a)}, {_fmt(b)})")
    coef = smoothstep_coefficients(k)
    poly = coef[-2] + coef[-1] * tau  # Horner's rule, innermost first
    for c in reversed(coef[:-2]):
        poly = c + tau * poly
    expr = tau ** (k + 1) * poly
    return Profile(expr, f"smoothstep{k}({_fmt(a)}, {_fmt(b)})")


def _binomial_tail(tau: ca.SX, k: int) -> ca.SX:
    """The smoothstep of order ``k`` in its Bernstein form, the binomial tail::

        s = sum_{j=k+1..2k+1} C(2k+1, j) tau^j (1 - tau)^(2k+1-j)

    (the regularised incomplete beta function ``I_tau(k+1, k+1)``, the same polynomial).
    Every term is ``>= 0`` on ``[0, 1]``, so ``s`` is evaluated to a few units in the last
    place, where Horner's rule on the alternating coefficients loses their size: up to
    1.5e-12 for order 6 and 1.2e-10 for order 8, which a task of index ``r + 1`` amplifies
    by about ``2^r / h^r`` in its inputs (docs/inversion.md)."""
    n = 2 * k + 1
    up, down = [ca.SX(1.0)], [ca.SX(1.0)]
    for _ in range(n):
        up.append(up[-1] * tau)
        down.append(down[-1] * (1.0 - tau))
    expr = ca.SX(0.0)
    for j in range(k + 1, n + 1):
        expr = expr + math.comb(n, j) * up[j] * down[n - j]
    return expr
