r"""The static problem of a constant task ``p``.

Configuration, inputs and multipliers with::

    R(w, p) = [ g(q) - p ;  phi(q) ;  Q_g + Q_f(q, 0) + H(q) u - Phi_q(q)^T lambda ] = 0,
    w = [q, u, lambda]
"""

from __future__ import annotations

import casadi as ca

from ..model import Model
from .cache import of_model

__all__ = ["static_balance"]


def static_balance(model: Model) -> ca.Function:
    """``static_balance: (w, p) -> (R, dR/dw)`` (built once per model)."""
    return of_model(model).get("static_balance", lambda: _build(model))


def _build(model: Model) -> ca.Function:
    n, l, m = model.n, model.l, model.m
    w = ca.SX.sym("w", n + l + m)
    model.require_square("the static problem of a constant task")
    model.require_position_outputs("the static problem of a constant task")
    p = ca.SX.sym("p", l)
    q, u, lam = w[:n], w[n : n + l], w[n + l :]
    f = model.functions
    force = ca.DM(model.Q_g)
    if model.has_forces:
        force = force + f["Q_f"](q, ca.DM.zeros(n))
    R = ca.vertcat(
        f["g"](q) - p,
        f["phi"](q),
        force + ca.mtimes(f["H"](q), u) - ca.mtimes(f["Phi_q"](q).T, lam),
    )
    return ca.Function("static_balance", [w, p], [R, ca.jacobian(R, w)], ["w", "p"], ["R", "J"])
