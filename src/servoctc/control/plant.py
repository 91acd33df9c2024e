"""The simulated robot: Baumgarte-stabilised equations of motion, integrated by RK4.

At every evaluation the plant solves the paper's eq. (15)::

    [ M      Phi_q^T ] [ qdd    ]   [ Q_g + H(q) u                                        ]
    [ Phi_q  0       ] [ lambda ] = [ -dPhi_q/dt qdot - 2 alpha Phi_q qdot - beta^2 phi(q) ]

for the accelerations and multipliers (scleronomic constraints), and advances
``(q, qdot)`` by an integrator (default the classical fourth-order Runge-Kutta method,
:class:`~servoctc.solvers.RK4`) with step ``h`` and the input ``u`` held constant over
the step (zero-order hold).

The equations are :mod:`servoctc.equations.baumgarte`'s: CasADi functions generated from
the model's symbolic expressions, in which the KKT system is solved numerically by a
dense linear solver (not symbolically), so that the same functions can be code-generated.

Any object with ``model`` and ``step(q, qdot, u, h) -> (q, qdot)`` is a plant
(:class:`Plant`): :func:`servoctc.simulate` accepts it in place of a
:class:`BaumgartePlant`, e.g. another simulator of the same robot.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import casadi as ca
import numpy as np

from .._core.errors import ConfigError, SimulationError
from .._core.status import Status
from .._core.validate import integer
from ..backends import Backend, PlantRunner, PlantSpec, resolve_backend
from ..equations import acceleration, kkt_parametric, plant_step
from ..model import Model
from ..solvers import RK4
from .options import Baumgarte

__all__ = ["BaumgartePlant", "Plant"]

_OK = Status.OK


@runtime_checkable
class Plant(Protocol):
    """What :func:`servoctc.simulate` needs of a plant.

    ``model`` is the :class:`~servoctc.Model` whose coordinates ``q`` the plant reports
    (same coordinates, inputs and points as the controller's model); ``step`` advances
    the measured state by ``h`` (s) with ``u`` held and returns the new ``(q, qdot)``,
    raising :class:`~servoctc.SimulationError` if it cannot. ``describe()`` (optional)
    gives a JSON-serialisable description for result files. A plant whose equations a
    backend runs has ``spec`` (the values it gives the backend, a
    :class:`~servoctc.backends.PlantSpec`) and ``backend`` (optional too): on the
    controller's backend, :func:`native_closed_loop` runs the whole loop there.
    """

    model: Model

    def step(self, q: Any, qdot: Any, u: Any, h: float) -> tuple[np.ndarray, np.ndarray]: ...


class BaumgartePlant:
    """Integration of the Baumgarte-stabilised constrained dynamics, eq. (15).

    Parameters
    ----------
    model : Model
    baumgarte : Baumgarte
        Stabilisation parameters ``alpha``, ``beta`` (1/s); default the paper's 40, 60.
    integrator : Integrator, optional
        Default :class:`~servoctc.solvers.RK4` with ``substeps`` steps (the paper's RK4);
        :class:`~servoctc.solvers.Heun` runs on the VM backend only.
    substeps : int
        RK4 steps per control step (default 1, the paper's choice): the plant
        advances ``h`` in ``substeps`` equal RK4 steps with the same held input. Give
        either this or ``integrator``.
    linear_solver : str
        CasADi linear solver plugin for the KKT system of the ``"vm"`` backend (default
        ``"qr"``); the compiled backend uses LU with partial pivoting.
    backend : {"compiled", "vm"} or a backend object
        ``"compiled"`` (default): the step runs in C generated from the model (see
        :mod:`servoctc.backends.compiled`); without a C compiler, or for an integrator with
        no C implementation, it falls back to ``"vm"`` with one warning. ``"vm"``: CasADi's
        virtual machine.
    """

    def __init__(
        self,
        model: Model,
        baumgarte: Baumgarte | None = None,
        *,
        integrator: Any = None,
        substeps: int | None = None,
        linear_solver: str = "qr",
        backend: str | Backend = "compiled",
    ) -> None:
        owner = "BaumgartePlant"
        if not isinstance(model, Model):
            raise ConfigError(f"{owner}: model must be a Model, got {type(model).__name__}")
        baumgarte = Baumgarte() if baumgarte is None else baumgarte
        if not isinstance(baumgarte, Baumgarte):
            raise ConfigError(f"{owner}: baumgarte must be Baumgarte, got {baumgarte!r}")
        if integrator is not None and substeps is not None:
            raise ConfigError(f"{owner}: give integrator= or substeps= (RK4's), not both")
        if integrator is None:
            substeps = 1 if substeps is None else substeps
            integrator = RK4(integer(owner, "substeps", substeps, 1, error=ConfigError))
        elif not callable(getattr(integrator, "symbolic_step", None)):
            raise ConfigError(
                f"{owner}: integrator={integrator!r} is invalid; expected an integrator such as "
                "servoctc.solvers.RK4(substeps=...)"
            )
        if not ca.Linsol.has_plugin(linear_solver):
            raise ConfigError(
                f"{owner}: linear_solver={linear_solver!r} is not a CasADi "
                "linear solver plugin (try 'qr' or 'ldl')"
            )
        self.model = model
        self.baumgarte = baumgarte
        self.integrator = integrator
        self.linear_solver = linear_solver
        #: the numbers the backend runs
        self.spec = PlantSpec(model, baumgarte.alpha, baumgarte.beta, integrator, linear_solver)
        #: the backend in use (the VM when "compiled" was asked for without a compiler)
        self.backend: Backend = resolve_backend(backend, owner, self.spec)
        self._runner: PlantRunner | None = None
        al, be = baumgarte.alpha, baumgarte.beta
        #: ``(q, qdot, u, M, Qg, alpha, beta) -> (A, b)`` of eq. (15), A dense: for generated
        #: code, which then serves every model differing from this one in inertia only
        self.parametric_kkt_function = kkt_parametric(model)
        #: ``(q, qdot, u) -> (qdd, lambda)``, eq. (15)
        self.acceleration_function = acceleration(model, al, be, linear_solver)
        #: ``(q, qdot, u, h) -> (q_next, qdot_next)``, one step of the integrator
        self.step_function = plant_step(model, al, be, integrator, linear_solver)

    @property
    def substeps(self) -> int:
        """Integrator steps per control step."""
        return int(self.integrator.substeps)

    def acceleration(self, q: Any, qdot: Any, u: Any) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations ``qdd`` (m/s^2) and multipliers ``lambda`` of eq. (15)."""
        qdd, lam = self.acceleration_function(q, qdot, u)
        return np.array(qdd, dtype=float).ravel(), np.array(lam, dtype=float).ravel()

    def step(self, q: Any, qdot: Any, u: Any, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``(q, qdot)`` by ``h`` with ``u`` held constant.

        Raises :class:`~servoctc.SimulationError` if the new state is not finite or the
        KKT matrix is singular.
        """
        if self._runner is None:
            self._runner = self.backend.plant_runner(self.spec)
        status, q1, v1 = self._runner.step(q, qdot, u, h)
        if status is not _OK:
            raise SimulationError(status.message, t=float("nan"))
        return q1.copy(), v1.copy()

    def describe(self) -> dict[str, Any]:
        return {
            "type": "BaumgartePlant",
            "integrator": self.integrator.name,
            "baumgarte": self.baumgarte.to_dict(),
            "substeps": self.substeps,
            "linear_solver": self.linear_solver if self.backend.name == "vm" else "lu",
            "backend": self.backend.name,
        }


def native_closed_loop(controller: Any, plant: Any) -> Any:
    """The backend's whole-loop runner for ``controller`` and ``plant`` when both run on one
    backend that offers it (the compiled one), else ``None`` (then the loop is stepped
    from Python, which works with any :class:`Plant`). The plant runs on a backend when it
    has a ``spec`` (:class:`~servoctc.backends.PlantSpec`) and that ``backend``; a plant
    that runs its own whole loop has ``closed_loop(controller)``, which gives its runner or
    ``None`` (the MuJoCo plant)."""
    own = getattr(plant, "closed_loop", None)
    if callable(own):
        return own(controller)
    spec = getattr(plant, "spec", None)
    if not isinstance(spec, PlantSpec) or getattr(plant, "backend", None) is not controller.backend:
        return None
    closed_loop = getattr(controller.backend, "closed_loop", None)
    return None if closed_loop is None else closed_loop(controller.spec, spec)


def native_tracking_loop(plant: Any) -> Any:
    """The backend's whole tracking loop of the stable inverse for ``plant``
    (:func:`servoctc.inversion.track`: the feedforward and the gains as tables the
    backend's loop reads) when the plant runs on a backend that offers it (the compiled
    one: ``tracking_loop``), else ``None`` (then the loop is stepped from Python, which
    works with any :class:`Plant`)."""
    spec = getattr(plant, "spec", None)
    backend = getattr(plant, "backend", None)
    if not isinstance(spec, PlantSpec) or backend is None:
        return None
    tracking_loop = getattr(backend, "tracking_loop", None)
    return None if tracking_loop is None else tracking_loop(spec)
