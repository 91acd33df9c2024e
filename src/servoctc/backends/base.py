r"""What a backend is given and what it offers.

A backend evaluates the equations layer's functions for one model and runs the numerical
methods on them. It is given *values*, never controller or plant objects::

    ControllerSpec(model, KP, KD, h, solver)            -> backend.step_runner(spec)
    PlantSpec(model, alpha, beta, integrator, solver)   -> backend.plant_runner(spec)

and offers, by capability (``getattr(backend, "closed_loop", None)``), whole closed loops
and batches of them. :func:`servoctc.backends.resolve_backend` turns ``"compiled"``,
``"vm"`` or a backend object into a backend, in one place (as scipy's
``solve_ivp(method=...)`` takes a name or a class).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .._core.status import Status
from ..equations import gain_structure, unknowns
from ..model import Model
from ..solvers import RK4, StepLayout, StepReport

__all__ = [
    "Backend",
    "ControllerSpec",
    "MujocoLoopSpec",
    "PlantRunner",
    "PlantSpec",
    "RealLoopSpec",
    "StepRunner",
    "cm",
    "step_layout",
    "step_structure",
]


@dataclass(frozen=True, eq=False)
class ControllerSpec:
    """The numbers of one controller: model, gains (``n x n``), step ``h`` (s), solver."""

    model: Model
    KP: np.ndarray
    KD: np.ndarray
    h: float
    solver: Any  # a step solver (servoctc.solvers.StepSolver)

    @property
    def nz(self) -> int:
        return unknowns(self.model)

    def for_case(self, model: Model, KP: np.ndarray, KD: np.ndarray) -> ControllerSpec:
        """The same controller with another model of this geometry and other gains."""
        return ControllerSpec(model, KP, KD, self.h, self.solver)


@dataclass(frozen=True, eq=False)
class PlantSpec:
    """The numbers of one Baumgarte plant: model, ``alpha``, ``beta`` (1/s), integrator and
    the CasADi linear solver of the VM's KKT solve."""

    model: Model
    alpha: float
    beta: float
    integrator: Any  # servoctc.solvers.Integrator
    linear_solver: str = "qr"

    def for_case(self, model: Model) -> PlantSpec:
        return PlantSpec(model, self.alpha, self.beta, self.integrator, self.linear_solver)


@dataclass(frozen=True, eq=False)
class RealLoopSpec:
    """The numbers of one run's real loop (:mod:`servoctc.control.realism`) for a backend's
    whole-loop call: what each wrapper does, per coordinate (n) or input (l), and the
    disturbances per row (``N + 1`` rows). A part that is absent is ``None``.

    ``sensor``: ``delay`` (samples), ``velocity`` (0 measured, 1 the filtered difference of
    the readings), ``tau_f`` (s), ``key`` (the noise stream's 64-bit key), ``sq``, ``sv``
    (noise std, m and m/s), ``quantum`` (m). ``actuators``: ``dead`` (samples), ``lag``
    (``exp(-h / tau)``, 0 for none), ``rate`` (N/s, inf for none), ``lo``, ``hi`` (N).
    ``disturbances``: ``qext`` (``(N + 1) x n``, the generalised force of each row's
    forces), ``stage`` (``N + 1``, the payload stage of each row) and ``stages`` (the
    model of each stage: its ``M``, ``M^-1``, ``Q_g``)."""

    sensor: dict[str, Any] | None = None
    actuators: dict[str, Any] | None = None
    disturbances: dict[str, Any] | None = None


@dataclass(frozen=True, eq=False)
class MujocoLoopSpec:
    """MuJoCo as the plant of a backend's whole loop (:class:`servoctc.plants.MujocoPlant`,
    ``backend.mujoco_loop(cspec, spec)``).

    ``to_mujoco(q, qdot, near) -> (qpos, qvel[, ok])`` and ``to_natural(qpos, qvel) ->
    (q, qdot)``: the plant's coordinate maps as CasADi functions (``ok`` 0 where the plant
    maps that state in Python instead); ``model``, ``data``: the addresses of MuJoCo's
    ``mjModel`` and ``mjData``; ``qpos``, ``qvel``, ``ctrl``: MjData's arrays (numpy views
    of its memory); ``near`` (``nq``): the ``qpos`` the hinge angles are unwrapped next to,
    set to ``qpos`` after each step; ``mj_step``: the address of libmujoco's ``mj_step``,
    called ``substeps`` times per control step (``opt.timestep`` set by the plant);
    ``python_step(q, qdot, u, h)``: the plant's own step, for a row whose ``ok`` is 0;
    ``applied(U)``: the inputs MuJoCo applies for the commands ``U`` (rows)."""

    to_mujoco: Any
    to_natural: Any
    model: int
    data: int
    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    near: np.ndarray
    mj_step: int
    substeps: int
    python_step: Any
    applied: Any


class StepRunner(Protocol):
    """One controller step on a backend."""

    def solve(
        self,
        qd: np.ndarray,
        yd: np.ndarray,
        u: np.ndarray,
        lam: np.ndarray,
        q: np.ndarray,
        qdot: np.ndarray,
        p: np.ndarray,
    ) -> StepReport:
        """Solve eq. (8) from the warm start ``[qd, yd, u, lam]`` for the measurement
        ``(q, qdot)`` and ``p = p(t_{i+1})``; status ``BAD_INPUT`` for non-finite inputs."""
        ...


class PlantRunner(Protocol):
    """One plant step on a backend: ``(status, q_next, qdot_next)``."""

    def step(
        self, q: np.ndarray, qdot: np.ndarray, u: np.ndarray, h: float
    ) -> tuple[Status, np.ndarray, np.ndarray]: ...


@runtime_checkable
class Backend(Protocol):
    """A numeric backend (see the module docstring)."""

    name: str

    def unsupported(self, spec: ControllerSpec | PlantSpec) -> str | None:
        """Why this backend cannot run ``spec`` (``None`` when it can)."""
        ...

    def step_runner(self, spec: ControllerSpec) -> StepRunner: ...

    def plant_runner(self, spec: PlantSpec) -> PlantRunner: ...


def native_methods(spec: ControllerSpec | PlantSpec) -> str | None:
    """Why the generated C (the step solvers with a ``c_method``, and RK4) cannot run
    ``spec``, or ``None``."""
    if isinstance(spec, ControllerSpec) and spec.solver.c_method is None:
        return f"the step solver {type(spec.solver).__name__} has no C implementation"
    if isinstance(spec, PlantSpec) and not isinstance(spec.integrator, RK4):
        return f"the integrator {type(spec.integrator).__name__} has no C implementation"
    return None


def step_structure(spec: ControllerSpec) -> str | None:
    """How the backends solve ``spec``'s Newton systems: ``None`` for the dense LU, else the
    gains' pattern (``"diagonal"`` or ``"full"``) of the structured step
    (:func:`servoctc.equations.structured_servo_step`), which a solver asks for
    (:meth:`~servoctc.solvers.StepSolver.structured`: a :class:`~servoctc.solvers.Newton`
    with ``linear_solver="sparse"``, or ``"auto"`` on a large model)."""
    if spec.solver.structured(spec.nz):
        return gain_structure(spec.KP, spec.KD)
    return None


def step_layout(model: Model) -> StepLayout:
    """Where ``u`` and the servo-constraint rows sit in one step of ``model``."""
    return StepLayout(
        model.n, model.l, model.m, tuple(model.output_names), tuple(model.input_names)
    )


def cm(a: Any) -> np.ndarray:
    """A matrix as a contiguous column-major buffer (the C runtime's storage)."""
    return np.ascontiguousarray(np.asarray(a, dtype=float).T).copy()
