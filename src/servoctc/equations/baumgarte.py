r"""The plant's equations: the Baumgarte-stabilised KKT system of the paper's eq. (15)::

    [ M      Phi_q^T ] [ qdd    ]   [ Q_g + Q_f(q, qdot) + H(q) u                         ]
    [ Phi_q  0       ] [ lambda ] = [ -dPhi_q/dt qdot - 2 alpha Phi_q qdot - beta^2 phi(q) ]

as CasADi functions: the parametric system for generated code (``M``, ``Q_g``, ``alpha``,
``beta`` as inputs, built once per geometry), the accelerations with the model's constants
(solved numerically by a CasADi linear solver, never symbolically), and one step of an
integrator (an object with ``symbolic_step``, e.g. :class:`servoctc.solvers.RK4`).
"""

from __future__ import annotations

from typing import Any, Protocol

import casadi as ca
import numpy as np

from ..model import Model
from .cache import of_geometry, of_model

__all__ = [
    "SymbolicIntegrator",
    "acceleration",
    "kkt_parametric",
    "kkt_parametric_sparse",
    "plant_step",
    "plant_step_forced",
]


class SymbolicIntegrator(Protocol):
    """What the equations need of an integrator: one step, built symbolically."""

    def symbolic_step(self, rhs: Any, q: ca.MX, v: ca.MX, h: ca.MX) -> tuple[ca.MX, ca.MX]:
        """``(q, v)`` after ``h`` of ``(q', v') = rhs(q, v)``."""
        ...


def _kkt_system(md: Model, q: Any, qdot: Any, u: Any, M: Any, Qg: Any, al: Any, be: Any):
    f = md.functions
    Phi_q = f["Phi_q"](q)
    rhs_c = -f["gamma"](q, qdot) - 2 * al * ca.mtimes(Phi_q, qdot) - be**2 * f["phi"](q)
    A = ca.blockcat([[M, Phi_q.T], [Phi_q, ca.SX(md.m, md.m)]])
    force = Qg + f["Q_f"](q, qdot) if md.has_forces else Qg
    return A, ca.vertcat(force + ca.mtimes(f["H"](q), u), rhs_c)


def kkt_parametric(model: Model) -> ca.Function:
    """``sv_kkt: (q, qdot, u, M, Qg, alpha, beta) -> (A, b)`` of eq. (15), ``A`` dense:
    for generated code, which then serves every model of this geometry."""
    return of_geometry(model).get("kkt_parametric", lambda: _build_kkt(model, sparse=False))


def _build_kkt(md: Model, sparse: bool) -> ca.Function:
    """``sv_kkt`` (``A`` dense) or, ``sparse``, ``sv_kkt_s`` (``A`` sparse, ``M`` masked by
    its structural pattern)."""
    n, l = md.n, md.l
    q, qdot, u = ca.SX.sym("q", n), ca.SX.sym("qdot", n), ca.SX.sym("u", l)
    al_s, be_s = ca.SX.sym("alpha"), ca.SX.sym("beta")
    M_s, Qg_s = ca.SX.sym("M", n, n), ca.SX.sym("Qg", n)
    M_in = M_s
    if sparse:
        rows, cols = np.nonzero(np.asarray(md.mass_pattern))
        M_in = ca.times(M_s, ca.DM(ca.Sparsity.triplet(n, n, rows.tolist(), cols.tolist()), 1.0))
    Ap, bp = _kkt_system(md, q, qdot, u, M_in, Qg_s, al_s, be_s)
    return ca.Function(
        "sv_kkt_s" if sparse else "sv_kkt",
        [q, qdot, u, M_s, Qg_s, al_s, be_s],
        [Ap if sparse else ca.densify(Ap), bp],
        ["q", "qdot", "u", "M", "Qg", "alpha", "beta"],
        ["A", "b"],
    )


def kkt_parametric_sparse(model: Model) -> ca.Function:
    """``sv_kkt_s``: :func:`kkt_parametric` with ``A`` sparse and only the structural
    nonzeros of ``M`` (``Model.mass_pattern``, the same for every inertia of the geometry)
    in it: the generated code of a large model without its ``(n + m)^2`` dense entries
    (the compiled backend scatters it into ``sv_kkt``'s dense ``A``)."""
    return of_geometry(model).get("kkt_parametric_sparse", lambda: _build_kkt(model, sparse=True))


def acceleration(model: Model, alpha: float, beta: float, linear_solver: str) -> ca.Function:
    """``baumgarte_acc: (q, qdot, u) -> (qdd, lambda)`` of eq. (15) with the model's ``M``,
    ``Q_g`` and the given Baumgarte parameters (1/s); the KKT system is solved by the CasADi
    linear solver plugin ``linear_solver``."""
    key = ("acceleration", float(alpha), float(beta), linear_solver)
    return of_model(model).get(key, lambda: _build_acceleration(model, alpha, beta, linear_solver))


def _build_acceleration(md: Model, al: float, be: float, linear_solver: str) -> ca.Function:
    n, l = md.n, md.l
    q, qdot, u = ca.SX.sym("q", n), ca.SX.sym("qdot", n), ca.SX.sym("u", l)
    A, b = _kkt_system(md, q, qdot, u, ca.DM(md.M), ca.DM(md.Q_g), al, be)
    kkt = ca.Function("kkt", [q, qdot, u], [A, b], ["q", "qdot", "u"], ["A", "b"])
    Q, Qd, U = ca.MX.sym("q", n), ca.MX.sym("qdot", n), ca.MX.sym("u", l)
    A_mx, b_mx = kkt(Q, Qd, U)
    sol = ca.solve(A_mx, b_mx, linear_solver)
    return ca.Function(
        "baumgarte_acc", [Q, Qd, U], [sol[:n], sol[n:]], ["q", "qdot", "u"], ["qdd", "lam"]
    )


def plant_step(
    model: Model, alpha: float, beta: float, integrator: SymbolicIntegrator, linear_solver: str
) -> ca.Function:
    """``rk4_step: (q, qdot, u, h) -> (q_next, qdot_next)``: one step of ``integrator`` on
    eq. (15) with ``u`` held (the name is kept for every integrator: result files and
    callers know it by it)."""
    key = ("plant_step", float(alpha), float(beta), integrator, linear_solver)
    return of_model(model).get(
        key, lambda: _build_step(model, alpha, beta, integrator, linear_solver)
    )


def _build_step(
    md: Model, al: float, be: float, integrator: SymbolicIntegrator, linear_solver: str
) -> ca.Function:
    acc = acceleration(md, al, be, linear_solver)
    n, l = md.n, md.l
    Q, Qd, U, Hs = ca.MX.sym("q", n), ca.MX.sym("qdot", n), ca.MX.sym("u", l), ca.MX.sym("h")

    def rhs(qq: ca.MX, vv: ca.MX) -> tuple[ca.MX, ca.MX]:
        return vv, acc(qq, vv, U)[0]

    qq, vv = integrator.symbolic_step(rhs, Q, Qd, Hs)
    return ca.Function(
        "rk4_step", [Q, Qd, U, Hs], [qq, vv], ["q", "qdot", "u", "h"], ["q_next", "qdot_next"]
    )


def plant_step_forced(
    model: Model, alpha: float, beta: float, integrator: SymbolicIntegrator, linear_solver: str
) -> ca.Function:
    """``rk4_step_forced: (q, qdot, u, Q_ext, h) -> (q_next, qdot_next)``: :func:`plant_step`
    with an external generalised force ``Q_ext`` (n, held over the step) added to ``Q_g``
    (the generalised force of disturbances, :mod:`servoctc.control.realism`)."""
    key = ("plant_step_forced", float(alpha), float(beta), integrator, linear_solver)
    return of_model(model).get(
        key, lambda: _build_step_forced(model, alpha, beta, integrator, linear_solver)
    )


def _build_step_forced(
    md: Model, al: float, be: float, integrator: SymbolicIntegrator, linear_solver: str
) -> ca.Function:
    n, l = md.n, md.l
    q, qdot, u, qe = (ca.SX.sym(s, k) for s, k in (("q", n), ("qdot", n), ("u", l), ("Qe", n)))
    A, b = _kkt_system(md, q, qdot, u, ca.DM(md.M), ca.DM(md.Q_g) + qe, al, be)
    kkt = ca.Function("kkt_forced", [q, qdot, u, qe], [A, b])
    Q, Qd, U, QE = ca.MX.sym("q", n), ca.MX.sym("qdot", n), ca.MX.sym("u", l), ca.MX.sym("Qe", n)
    Hs = ca.MX.sym("h")

    def rhs(qq: ca.MX, vv: ca.MX) -> tuple[ca.MX, ca.MX]:
        A_mx, b_mx = kkt(qq, vv, U, QE)
        return vv, ca.solve(A_mx, b_mx, linear_solver)[:n]

    qq, vv = integrator.symbolic_step(rhs, Q, Qd, Hs)
    return ca.Function(
        "rk4_step_forced",
        [Q, Qd, U, QE, Hs],
        [qq, vv],
        ["q", "qdot", "u", "Q_ext", "h"],
        ["q_next", "qdot_next"],
    )
