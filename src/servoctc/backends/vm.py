"""The CasADi virtual-machine backend: the equations' functions evaluated through
preallocated buffers (:class:`~servoctc._core.fastcall.FastFunction`), the step solver's
iteration in Python."""

from __future__ import annotations

import functools

import numpy as np

from .._core.fastcall import FastFunction
from .._core.status import Status
from ..equations import plant_step, plant_step_forced, servo_step, structured_servo_step
from ..solvers import StepReport
from .base import ControllerSpec, PlantSpec, step_layout, step_structure

__all__ = ["VMBackend", "VMStepProblem"]


class VMStepProblem:
    """Eq. (8) for one controller, bound to one step's measurement and reference (the
    :class:`~servoctc.solvers.StepProblem` a step solver iterates on)."""

    def __init__(self, spec: ControllerSpec) -> None:
        self._spec = spec
        self._fixed = (spec.KP, spec.KD, np.array([spec.h]))
        self._args: tuple = ()
        #: where u and the servo-constraint rows sit (for solvers that need it)
        self.layout = step_layout(spec.model)
        #: ``(F, J^-1 F)`` of the structured step, or None (dense Newton systems only)
        self.residual_and_direction = None
        # buffers are per problem (the functions are shared by all on this model)
        gains = step_structure(spec)
        if gains is None:
            self._F = FastFunction(servo_step(spec.model).F)
        else:
            st = structured_servo_step(spec.model, gains)
            self._F, self._Fdz = FastFunction(st.F), FastFunction(st.Fdz)
            self.residual_and_direction = self._residual_and_direction

    @functools.cached_property
    def _dense(self) -> tuple[FastFunction, FastFunction]:
        """``(F, dF/dz)`` dense and ``F`` at many columns, built on first use (a
        structured problem needs them only for a finite-difference or bounded solve,
        and their Jacobian costs ~nz^2 to build)."""
        fns = servo_step(self._spec.model)
        return FastFunction(fns.FJ_dense), FastFunction(fns.F_map)

    def bind(self, qd, yd, q, qdot, p) -> VMStepProblem:
        """The arguments after ``z``: previous desired state, measurement, ``p(t_{i+1})``."""
        self._args = (qd, yd, q, qdot, p, *self._fixed)
        return self

    def residual(self, z: np.ndarray) -> np.ndarray:
        return self._F(z, *self._args)[0]

    def residual_and_jacobian(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        F, J = self._dense[0](z, *self._args)
        return F, J

    def _residual_and_direction(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        F, dz = self._Fdz(z, *self._args)
        return F, dz

    def residual_columns(self, Z: np.ndarray) -> np.ndarray:
        return self._dense[1](Z, *self._args)[0]


class _VMStepRunner:
    def __init__(self, spec: ControllerSpec) -> None:
        self.spec = spec
        self.problem = VMStepProblem(spec)

    def solve(self, qd, yd, u, lam, q, qdot, p) -> StepReport:
        z0 = np.concatenate([qd, yd, u, lam])
        if not (np.isfinite(q).all() and np.isfinite(qdot).all() and np.isfinite(p).all()):
            nan = float("nan")
            return StepReport(z0, Status.BAD_INPUT, 0, nan, nan, 0, 0, 0)
        return self.spec.solver.solve(self.problem.bind(qd, yd, q, qdot, p), z0)


class _VMPlantRunner:
    def __init__(self, spec: PlantSpec) -> None:
        self.spec = spec
        self._step = FastFunction(
            plant_step(spec.model, spec.alpha, spec.beta, spec.integrator, spec.linear_solver)
        )
        self._forced: FastFunction | None = None

    def step(self, q, qdot, u, h) -> tuple[Status, np.ndarray, np.ndarray]:
        q1, v1 = self._step(q, qdot, u, h)
        if not (np.all(np.isfinite(q1)) and np.all(np.isfinite(v1))):
            return Status.PLANT_NONFINITE, q1, v1
        return Status.OK, q1, v1

    def step_forced(self, q, qdot, u, Q_ext, h) -> tuple[Status, np.ndarray, np.ndarray]:
        """:meth:`step` with the external generalised force ``Q_ext`` (n) added to ``Q_g``."""
        if self._forced is None:
            sp = self.spec
            f = plant_step_forced(sp.model, sp.alpha, sp.beta, sp.integrator, sp.linear_solver)
            self._forced = FastFunction(f)
        q1, v1 = self._forced(q, qdot, u, Q_ext, h)
        if not (np.all(np.isfinite(q1)) and np.all(np.isfinite(v1))):
            return Status.PLANT_NONFINITE, q1, v1
        return Status.OK, q1, v1


class VMBackend:
    """CasADi's virtual machine; runs every step solver and integrator."""

    name = "vm"

    def unsupported(self, spec: ControllerSpec | PlantSpec) -> str | None:
        return None

    def step_runner(self, spec: ControllerSpec) -> _VMStepRunner:
        return _VMStepRunner(spec)

    def plant_runner(self, spec: PlantSpec) -> _VMPlantRunner:
        return _VMPlantRunner(spec)

    def __repr__(self) -> str:
        return "VMBackend()"
