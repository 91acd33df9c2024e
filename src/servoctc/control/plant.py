"""The simulated robot: Baumgarte-stabilised equations of motion, integrated by RK4.

At every evaluation the plant solves the paper's eq. (15)::

    [ M      Phi_q^T ] [ qdd    ]   [ Q_g + H(q) u                                        ]
    [ Phi_q  0       ] [ lambda ] = [ -dPhi_q/dt qdot - 2 alpha Phi_q qdot - beta^2 phi(q) ]

for the accelerations and multipliers (scleronomic constraints), and advances
``(q, qdot)`` by the classical fourth-order Runge-Kutta method with step ``h``
and the input ``u`` held constant over the step (zero-order hold).

The right-hand side and the RK4 step are CasADi functions generated from the
model's symbolic expressions; the KKT system is solved numerically inside
them by a dense linear solver (not symbolically), so that the same functions
can be code-generated.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ModelError, SimulationError
from .._core.fastcall import FastFunction
from .._core.validate import integer
from ..backends.compiled._library import resolve_backend
from ..model.model import Model
from .options import Baumgarte

__all__ = ["BaumgartePlant"]


class BaumgartePlant:
    """RK4 integration of the Baumgarte-stabilised constrained dynamics.

    Parameters
    ----------
    model : Model
    baumgarte : Baumgarte
        Stabilisation parameters ``alpha``, ``beta`` (1/s); default the paper's 40, 60.
    substeps : int
        RK4 steps per control step (default 1, the paper's choice): the plant
        advances ``h`` in ``substeps`` equal RK4 steps with the same held input.
    linear_solver : str
        CasADi linear solver plugin for the KKT system of the ``"vm"`` backend (default
        ``"qr"``); the compiled backend uses LU with partial pivoting.
    backend : {"compiled", "vm"}
        ``"compiled"`` (default): the RK4 step runs in C generated from the model (see
        :mod:`servoctc.backends.compiled`); without a C compiler it falls back to ``"vm"`` with one
        warning. ``"vm"``: CasADi's virtual machine.
    """

    def __init__(
        self,
        model: Model,
        baumgarte: Baumgarte | None = None,
        *,
        substeps: int = 1,
        linear_solver: str = "qr",
        backend: str = "compiled",
    ) -> None:
        if not isinstance(model, Model):
            raise ModelError(f"BaumgartePlant: model must be a Model, got {type(model).__name__}")
        baumgarte = Baumgarte() if baumgarte is None else baumgarte
        if not isinstance(baumgarte, Baumgarte):
            raise ModelError(f"BaumgartePlant: baumgarte must be Baumgarte, got {baumgarte!r}")
        substeps = integer("BaumgartePlant", "substeps", substeps, 1)
        if not ca.Linsol.has_plugin(linear_solver):
            raise ModelError(
                f"BaumgartePlant: linear_solver={linear_solver!r} is not a CasADi "
                "linear solver plugin (try 'qr' or 'ldl')"
            )
        self.model = model
        self.baumgarte = baumgarte
        self.substeps = substeps
        self.linear_solver = linear_solver
        #: the backend in use (``"vm"`` when ``"compiled"`` was asked for without a compiler)
        self.backend = resolve_backend(backend, "BaumgartePlant")
        self._binding: Any = None
        self._build()

    def _build(self) -> None:
        bg = self.baumgarte
        fns = _symbolic_plant(self.model, bg.alpha, bg.beta, self.substeps, self.linear_solver)
        #: ``(q, qdot, u, M, Qg, alpha, beta) -> (A, b)`` of eq. (15), A dense: for generated
        #: code, which then serves every model differing from this one in inertia only
        self.parametric_kkt_function = fns["kkt_parametric"]
        #: ``(q, qdot, u) -> (qdd, lambda)``, eq. (15)
        self.acceleration_function = fns["acc"]
        #: ``(q, qdot, u, h) -> (q_next, qdot_next)``, one RK4 step (or ``substeps``)
        self.step_function = fns["step"]
        self._fast_step = FastFunction(self.step_function)

    def acceleration(self, q: Any, qdot: Any, u: Any) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations ``qdd`` (m/s^2) and multipliers ``lambda`` of eq. (15)."""
        qdd, lam = self.acceleration_function(q, qdot, u)
        return np.array(qdd, dtype=float).ravel(), np.array(lam, dtype=float).ravel()

    def step(self, q: Any, qdot: Any, u: Any, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``(q, qdot)`` by ``h`` with ``u`` held constant.

        Raises :class:`~servoctc._core.errors.SimulationError` if the new state is not finite.
        """
        if self.backend == "compiled":
            if self._binding is None:
                from ..backends.compiled._bind import PlantBinding

                self._binding = PlantBinding(self)
            b = self._binding
            status = b.step(q, qdot, u, h)
            if status:
                raise SimulationError(self.status_message(status), t=float("nan"))
            return b.q1.copy(), b.qdot1.copy()
        q1, v1 = self._fast_step(q, qdot, u, h)
        if not (np.all(np.isfinite(q1)) and np.all(np.isfinite(v1))):
            raise SimulationError(self.status_message(5), t=float("nan"))
        return q1.copy(), v1.copy()

    @staticmethod
    def status_message(status: int) -> str:
        """What a failed plant step means, by the runtime's status code."""
        if status == 6:
            return "the KKT matrix of eq. (15) became singular in an RK4 step"
        return "the plant state became non-finite in an RK4 step"

    def describe(self) -> dict[str, Any]:
        return {
            "type": "BaumgartePlant",
            "integrator": "RK4",
            "baumgarte": self.baumgarte.to_dict(),
            "substeps": self.substeps,
            "linear_solver": self.linear_solver if self.backend == "vm" else "lu",
            "backend": self.backend,
        }


def _symbolic_plant(
    md: Model, al: float, be: float, substeps: int, linear_solver: str
) -> dict[str, ca.Function]:
    """The CasADi functions of eq. (15) and the RK4 step, built once per model and options
    (the plant's buffers stay per plant)."""
    cache = md.__dict__.setdefault("_servoctc_derived", {})
    key = ("plant", float(al), float(be), int(substeps), linear_solver)
    if key in cache:
        return cache[key]
    fns: dict[str, ca.Function] = {}
    n, m, l = md.n, md.m, md.l
    q, qdot, u = ca.SX.sym("q", n), ca.SX.sym("qdot", n), ca.SX.sym("u", l)
    f = md.functions
    Phi_q = f["Phi_q"](q)
    al_s, be_s = ca.SX.sym("alpha"), ca.SX.sym("beta")
    M_s, Qg_s = ca.SX.sym("M", n, n), ca.SX.sym("Qg", n)

    def kkt_system(M: Any, Qg: Any, al: Any, be: Any) -> tuple[ca.SX, ca.SX]:
        rhs_c = -f["gamma"](q, qdot) - 2 * al * ca.mtimes(Phi_q, qdot) - be**2 * f["phi"](q)
        A = ca.blockcat([[M, Phi_q.T], [Phi_q, ca.SX(m, m)]])
        return A, ca.vertcat(Qg + ca.mtimes(f["H"](q), u), rhs_c)

    A, b = kkt_system(ca.DM(md.M), ca.DM(md.Q_g), al, be)
    Ap, bp = kkt_system(M_s, Qg_s, al_s, be_s)
    # ``(q, qdot, u, M, Qg, alpha, beta) -> (A, b)`` of eq. (15), A dense: for generated
    # code, which then serves every model differing from this one in inertia only
    fns["kkt_parametric"] = ca.Function(
        "sv_kkt",
        [q, qdot, u, M_s, Qg_s, al_s, be_s],
        [ca.densify(Ap), bp],
        ["q", "qdot", "u", "M", "Qg", "alpha", "beta"],
        ["A", "b"],
    )
    kkt = ca.Function("kkt", [q, qdot, u], [A, b], ["q", "qdot", "u"], ["A", "b"])

    Q, Qd, U, Hs = ca.MX.sym("q", n), ca.MX.sym("qdot", n), ca.MX.sym("u", l), ca.MX.sym("h")
    A_mx, b_mx = kkt(Q, Qd, U)
    sol = ca.solve(A_mx, b_mx, linear_solver)
    # ``(q, qdot, u) -> (qdd, lambda)``, eq. (15)
    fns["acc"] = ca.Function(
        "baumgarte_acc", [Q, Qd, U], [sol[:n], sol[n:]], ["q", "qdot", "u"], ["qdd", "lam"]
    )
    acc = fns["acc"]

    def deriv(qq: ca.MX, vv: ca.MX) -> tuple[ca.MX, ca.MX]:
        return vv, acc(qq, vv, U)[0]

    qq, vv = Q, Qd
    hs = Hs / substeps
    for _ in range(substeps):
        k1q, k1v = deriv(qq, vv)
        k2q, k2v = deriv(qq + hs / 2 * k1q, vv + hs / 2 * k1v)
        k3q, k3v = deriv(qq + hs / 2 * k2q, vv + hs / 2 * k2v)
        k4q, k4v = deriv(qq + hs * k3q, vv + hs * k3v)
        qq = qq + hs / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        vv = vv + hs / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    # ``(q, qdot, u, h) -> (q_next, qdot_next)``, one RK4 step (or ``substeps``)
    fns["step"] = ca.Function(
        "rk4_step", [Q, Qd, U, Hs], [qq, vv], ["q", "qdot", "u", "h"], ["q_next", "qdot_next"]
    )
    # independent of the options: one object per model, so one library lookup
    fns["kkt_parametric"] = cache.setdefault("kkt_parametric", fns["kkt_parametric"])
    cache[key] = fns
    return fns
