r"""The Backward-Euler servo-constraint step of the paper, eq. (8), as CasADi functions.

For the unknowns ``z = [q^d, y^d, u, lambda^d]`` of step ``i -> i+1``::

    F(z) = [ q^d_{i+1} - q^d_i - h y^d_{i+1}
             y^d_{i+1} - y^d_i - h M^-1 ( -Phi_q^T(q^d_{i+1}) lambda^d_{i+1} + Q_g
                                         + Q_f(q^d_{i+1}, y^d_{i+1})
                                         + H(q^d_{i+1}) u_{i+1} - K e )
             g(q^d_{i+1}) - p(t_{i+1})
             phi(q^d_{i+1}) ]

(a velocity-level output, :class:`~servoctc.elements.JointAngleRate`, has the row
``g_v(q^d_{i+1}, y^d_{i+1}) - p(t_{i+1})``, ``g_v = J(q) qdot``, instead of its
``g(q^d_{i+1}) - p(t_{i+1})``; ``Model.output_levels``)
with ``K e = K_P (q^d_{i+1} - q_i) + K_D (y^d_{i+1} - qdot_i)`` (eq. 9) and the exact
Jacobian ``dF/dz`` by algorithmic differentiation. ``Q_f`` (force elements) is present
only in models that have force elements (``Model.has_forces``); it is a function of the
geometry, so the parametric family carries it too. Gains, ``h`` and the states are
inputs, so every controller on a model shares the functions.

Two families:

* :func:`servo_step` -- ``M^-1`` and ``Q_g`` of the model as constants (for the VM);
* :func:`parametric_servo_step` -- ``M^-1`` and ``Q_g`` as the last two inputs (for
  generated code, which then serves every model of the same geometry).

Both come in two structures (``Newton(linear_solver=...)`` chooses, see
docs/performance.md):

* **dense** (:func:`servo_step`, :func:`parametric_servo_step`): the gains are full
  ``n x n`` inputs and the Newton system ``J dz = F`` is solved with a dense LU (numpy in
  the VM; in C an LU of order ``nz - n`` after the ``q^d`` rows are eliminated);
* **structured** (:func:`structured_servo_step`, :func:`parametric_structured_servo_step`):
  the same residual ``F``, but the gains enter with their pattern (``"diagonal"``, as
  the paper's, or ``"full"``; :func:`gain_structure`) and the Newton direction
  ``J^-1 F`` is one generated function, CasADi's sparse QR on the structural pattern of
  ``J``. ``M^-1`` is sparse in natural coordinates (points carry diagonal mass blocks),
  so with diagonal gains ``J`` has O(nz) nonzeros instead of the ``2 n^2`` the full gains
  bring, and both the generated code and the factorisation grow about linearly with the
  model instead of as ``nz^2``-``nz^3``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..model import Model
from .cache import of_geometry, of_model

__all__ = [
    "ARGUMENTS",
    "GAIN_STRUCTURES",
    "ParametricServoStep",
    "ServoStepFunctions",
    "StructuredServoStep",
    "gain_structure",
    "parametric_servo_step",
    "parametric_structured_servo_step",
    "residual_rows",
    "servo_step",
    "structured_servo_step",
    "unknowns",
]

#: the structural patterns of the gains ``K_P``, ``K_D`` in the structured family
GAIN_STRUCTURES = ("diagonal", "full")

#: input names of the residual functions after ``z`` (then ``Minv``, ``Qg`` when parametric)
ARGUMENTS = ("qd_i", "yd_i", "q_i", "qdot_i", "p", "KP", "KD", "h")


def unknowns(model: Model) -> int:
    """``nz = 2 n + l + m``, the number of unknowns of one step."""
    return 2 * model.n + model.l + model.m


def residual_rows(model: Model) -> int:
    """``2 n + l_g + m``, the rows of ``F``: ``nz`` unless the model has a redundant input
    set (``l > l_g``), whose step is not square (``dF/dz`` is ``(nz - l + l_g) x nz``)."""
    return 2 * model.n + model.l_g + model.m


def gain_structure(KP: Any, KD: Any) -> str:
    """``"diagonal"`` when both gain matrices (``n x n``) are diagonal (zeros on the
    diagonal allowed), else ``"full"``: the pattern the structured family builds in."""
    for K in (KP, KD):
        K = np.asarray(K, dtype=float)
        if K.ndim != 2 or np.count_nonzero(K - np.diag(np.diag(K))):
            return "full"
    return "diagonal"


@dataclass(frozen=True)
class ServoStepFunctions:
    """eq. (8) with the model's constant ``M^-1``, ``Q_g``: inputs ``(z, *ARGUMENTS)``."""

    F: ca.Function  #: ``F``
    FJ: ca.Function  #: ``(F, dF/dz)``, J sparse
    FJ_dense: ca.Function  #: ``(F, dF/dz)``, J dense
    F_map: ca.Function  #: ``F`` at ``nz`` columns of ``z`` at once (finite differences)


@dataclass(frozen=True)
class ParametricServoStep:
    """eq. (8) with ``M^-1`` and ``Q_g`` as the last two inputs; ``J`` dense."""

    F: ca.Function  #: ``sv_ctrl_F``
    FJ: ca.Function  #: ``sv_ctrl_FJ``


@dataclass(frozen=True)
class StructuredServoStep:
    """eq. (8) with the gains' pattern built in and the Newton direction generated:
    inputs ``(z, *ARGUMENTS)`` (then ``Minv``, ``Qg`` when parametric)."""

    F: ca.Function  #: ``F`` (``sv_ctrl_F``)
    FJ: ca.Function  #: ``(F, dF/dz)``, J sparse (``sv_ctrl_FJs``)
    Fdz: ca.Function  #: ``(F, (dF/dz)^-1 F)`` by CasADi's sparse QR (``sv_ctrl_Fdz``)


class _Symbols:
    """The symbols and the model terms of eq. (8) that both families share."""

    def __init__(self, md: Model, gains: str = "full") -> None:
        n, l = md.n, md.l
        nz = unknowns(md)
        self.z = z = ca.SX.sym("z", nz)
        self.qd1, self.yd1 = z[:n], z[n : 2 * n]
        self.u1, self.lam1 = z[2 * n : 2 * n + l], z[2 * n + l :]
        self.qd0, self.yd0 = ca.SX.sym("qd_i", n), ca.SX.sym("yd_i", n)
        self.q, self.qdot = ca.SX.sym("q_i", n), ca.SX.sym("qdot_i", n)
        self.p = ca.SX.sym("p", md.l_g)
        self.KP, self.KD = ca.SX.sym("KP", n, n), ca.SX.sym("KD", n, n)
        self.h = ca.SX.sym("h")
        f = md.functions
        self.f, self.md = f, md
        self.Phi_q = f["Phi_q"](self.qd1)
        self.H = f["H"](self.qd1)
        self.Q_f = f["Q_f"](self.qd1, self.yd1) if md.has_forces else None
        KP, KD = self.KP, self.KD
        if gains == "diagonal":  # the inputs stay n x n; only their diagonals enter
            eye = ca.DM(ca.Sparsity.diag(n), 1.0)
            KP, KD = ca.times(KP, eye), ca.times(KD, eye)
        elif gains != "full":
            raise ValueError(f"gains={gains!r}; expected one of {GAIN_STRUCTURES}")
        self.Ke = ca.mtimes(KP, self.qd1 - self.q) + ca.mtimes(KD, self.yd1 - self.qdot)

    @property
    def args(self) -> list[ca.SX]:
        return [self.z, self.qd0, self.yd0, self.q, self.qdot, self.p, self.KP, self.KD, self.h]

    def residual(self, Minv: Any, Qg: Any) -> ca.SX:
        force = -ca.mtimes(self.Phi_q.T, self.lam1) + Qg + ca.mtimes(self.H, self.u1) - self.Ke
        if self.Q_f is not None:
            # force elements at the desired state of step i+1 (implicit, like the rest)
            force = force + self.Q_f
        return ca.vertcat(
            self.qd1 - self.qd0 - self.h * self.yd1,
            self.yd1 - self.yd0 - self.h * ca.mtimes(Minv, force),
            self.servo() - self.p,
            self.f["phi"](self.qd1),
        )

    def servo(self) -> ca.SX:
        """The servo-constraints' left sides at step ``i+1``: ``g(q^d_{i+1})``, and for
        velocity-level outputs (``Model.rate_outputs``) ``g_v(q^d_{i+1}, y^d_{i+1})``."""
        if not self.md.rate_outputs:  # the position-level step, as it always was
            return self.f["g"](self.qd1)
        return self.f["servo"](self.qd1, self.yd1)


def servo_step(model: Model) -> ServoStepFunctions:
    """The functions of eq. (8) for ``model`` (built once per model)."""
    return of_model(model).get("servo_step", lambda: _build(model))


def _build(md: Model) -> ServoStepFunctions:
    s = _Symbols(md)
    F = s.residual(ca.DM(md.M_inv), ca.DM(md.Q_g))
    J = ca.jacobian(F, s.z)
    args, names = s.args, ["z", *ARGUMENTS]
    fF = ca.Function("servo_residual", args, [F], names, ["F"])
    return ServoStepFunctions(
        F=fF,
        FJ=ca.Function("servo_residual_jac", args, [F, J], names, ["F", "J"]),
        FJ_dense=ca.Function("servo_residual_jac", args, [F, ca.densify(J)], names, ["F", "J"]),
        # all perturbed residuals in one call; inputs other than z are shared
        F_map=fF.map("servo_residual_fd", "serial", unknowns(md), list(range(1, len(args))), []),
    )


def parametric_servo_step(model: Model) -> ParametricServoStep:
    """The functions of eq. (8) with ``M^-1``, ``Q_g`` as inputs (built once per geometry)."""
    return of_geometry(model).get("parametric_servo_step", lambda: _build_parametric(model))


def _parametric_residual(md: Model, s: _Symbols) -> tuple[ca.SX, list[str], list[ca.SX]]:
    n = md.n
    Minv_s, Qg_s = ca.SX.sym("Minv", n, n), ca.SX.sym("Qg", n)
    # M^-1 is a dense input, but only its structural nonzeros (Model.M_inv_pattern, the same
    # for every inertia of the geometry) enter: the spatial ACROBOTER's 289 entries are 53
    rows, cols = np.nonzero(np.asarray(md.M_inv_pattern))
    mask = ca.DM(ca.Sparsity.triplet(n, n, rows.tolist(), cols.tolist()), 1.0)
    Fp = s.residual(ca.times(Minv_s, mask), Qg_s)
    return Fp, ["z", *ARGUMENTS, "Minv", "Qg"], [*s.args, Minv_s, Qg_s]


def _build_parametric(md: Model) -> ParametricServoStep:
    s = _Symbols(md)
    Fp, pnames, pargs = _parametric_residual(md, s)
    return ParametricServoStep(
        F=ca.Function("sv_ctrl_F", pargs, [Fp], pnames, ["F"]),
        FJ=ca.Function(
            "sv_ctrl_FJ", pargs, [Fp, ca.densify(ca.jacobian(Fp, s.z))], pnames, ["F", "J"]
        ),
    )


def _direction(FJ: ca.Function, name: str, names: list[str], n: int) -> ca.Function:
    """``(F, J^-1 F)`` from ``FJ``, by the structure of eq. (8): its first ``n`` rows
    ``q^d - q^d_i - h y^d`` give ``J = [[I, -h I, 0], [D, E]]``, so ``dq = F_1 + h dy``
    and, with ``x = [dy, du, dlambda]``, ``(E + h [D 0]) x = F_2 - D F_1``: a system of
    order ``nz - n`` (the dense C runtime eliminates the same block numerically), solved
    by CasADi's sparse QR ("qr", which code-generates) on its structural pattern, the
    column order chosen once symbolically."""
    args = [ca.MX.sym(nm, FJ.sparsity_in(i)) for i, nm in enumerate(names)]
    F, J = FJ(*args)
    h = args[names.index("h")]
    nz = J.size1()
    D, E = J[n:, :n], J[n:, n:]
    R = E + ca.horzcat(h * D, ca.MX(nz - n, nz - 2 * n))
    x = ca.solve(R, F[n:] - ca.mtimes(D, F[:n]), "qr")
    dz = ca.vertcat(F[:n] + h * x[:n], x)
    return ca.Function(name, args, [F, dz], names, ["F", "dz"])


def structured_servo_step(model: Model, gains: str) -> StructuredServoStep:
    """The structured functions of eq. (8) for ``model`` with gains of pattern ``gains``
    (``"diagonal"`` or ``"full"``; built once per model and pattern)."""
    return of_model(model).get(("structured_servo_step", gains), lambda: _build_s(model, gains))


def _build_s(md: Model, gains: str) -> StructuredServoStep:
    s = _Symbols(md, gains)
    F = s.residual(ca.DM(md.M_inv), ca.DM(md.Q_g))
    args, names = s.args, ["z", *ARGUMENTS]
    FJ = ca.Function("servo_residual_jac", args, [F, ca.jacobian(F, s.z)], names, ["F", "J"])
    return StructuredServoStep(
        F=ca.Function("servo_residual", args, [F], names, ["F"]),
        FJ=FJ,
        Fdz=_direction(FJ, "servo_direction", names, md.n),
    )


def parametric_structured_servo_step(model: Model, gains: str) -> StructuredServoStep:
    """The structured functions with ``M^-1``, ``Q_g`` as inputs (once per geometry and
    gain pattern): ``sv_ctrl_F``, ``sv_ctrl_FJs`` (J sparse), ``sv_ctrl_Fdz``."""
    key = ("parametric_structured_servo_step", gains)
    return of_geometry(model).get(key, lambda: _build_parametric_s(model, gains))


def _build_parametric_s(md: Model, gains: str) -> StructuredServoStep:
    s = _Symbols(md, gains)
    Fp, pnames, pargs = _parametric_residual(md, s)
    FJ = ca.Function("sv_ctrl_FJs", pargs, [Fp, ca.jacobian(Fp, s.z)], pnames, ["F", "J"])
    return StructuredServoStep(
        F=ca.Function("sv_ctrl_F", pargs, [Fp], pnames, ["F"]),
        FJ=FJ,
        Fdz=_direction(FJ, "sv_ctrl_Fdz", pnames, md.n),
    )
