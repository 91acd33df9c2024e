r"""Servo-constraint computed-torque control by Backward-Euler discretisation.

The control law of Zelei & Stepan (paper eqs. 3-5) computes a *desired*
motion ``q^d(t)`` that satisfies the servo-constraints and the geometric
constraints, driven by the model with PD feedback towards the measured state::

    M qdd^d + Phi_q(q^d)^T lambda^d = Q_g + H(q^d) u - K_P (q^d - q) - K_D (qdot^d - qdot)
    g(q^d) - p(t) = 0
    phi(q^d) = 0

and the input ``u`` that realises it. Backward Euler with step ``h`` turns it
into ``F(z_{i+1}) = 0`` (eq. 8) for ``z = [q^d, y^d, u, lambda^d]``::

    F = [ q^d_{i+1} - q^d_i - h y^d_{i+1}
          y^d_{i+1} - y^d_i - h M^-1 ( -Phi_q^T(q^d_{i+1}) lambda^d_{i+1} + Q_g
                                      + H(q^d_{i+1}) u_{i+1} - K e )
          g(q^d_{i+1}) - p(t_{i+1})
          phi(q^d_{i+1}) ]

with ``K = [K_P K_D]`` and ``e`` of eq. (9), solved by Newton-Raphson
``z <- z - J(z)^-1 F(z)`` (eq. 10; the paper prints ``J`` for ``J^-1``).

Timing convention (causal)
--------------------------
At ``t_i`` the *measured* state ``(q_i, qdot_i)`` enters the error::

    e = [ q^d_{i+1} - q_i ;  y^d_{i+1} - qdot_i ]

The solve gives ``z_{i+1}``, whose desired state meets ``p(t_{i+1})``, and
``u_{i+1}`` is held constant on ``[t_i, t_{i+1}]`` for the plant (zero-order
hold)::

          t_i                                    t_{i+1}
    ------+--------------------------------------+------> t
          | measure (q_i, qdot_i)                |
          | solve F(z_{i+1}) = 0, g(q^d_{i+1}) = p(t_{i+1})
          |<========== u_{i+1} held ============>|
                                                 | measure (q_{i+1}, qdot_{i+1}) ...

In a real loop (:mod:`servoctc.control.realism`) the measured ``(q_i, qdot_i)`` is the
sensor's reading of ``t_{i-K}`` (``delay_steps = K``; noise, quantisation, an estimated
velocity) and the plant gets the actuators' output of ``u`` (dead time, lag, rate limit,
saturation) held on the same interval; that module's docstring draws the sketch with them.

The Newton iteration starts from the previous solution ``z_i``
(warm start). The desired start ``q^d_0, y^d_0`` must satisfy the servo- and
geometric constraints; the initial guess of ``u, lambda`` comes from static
equilibrium ``H u - Phi_q^T lambda = -Q_g`` at ``q^d_0`` by least squares.

Strategies
----------
The equations are :mod:`servoctc.equations.servo_step`'s; the iteration is the step
solver's (``solver=``, default :class:`~servoctc.solvers.Newton`, whose
``jacobian="exact"`` evaluates ``J = dF/dz`` by CasADi's algorithmic differentiation and
``"finite-difference"`` by forward differences of ``F``, the paper's numerical Jacobian);
the evaluation is the backend's (``backend=``, see :mod:`servoctc.backends`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._core.errors import ConfigError, ConvergenceError, ModelError
from .._core.status import Status
from .._core.validate import positive
from ..backends import Backend, ControllerSpec, StepRunner, resolve_backend
from ..backends.base import step_layout
from ..backends.vm import VMStepProblem
from ..equations import parametric_servo_step, servo_step, unknowns
from ..model import Model
from ..model.linear import static_multipliers
from ..model.structure import redundant_inputs, redundant_problem
from ..solvers import STEP_SOLVERS, FunctionProblem, Newton, StepSolver
from ..solvers.base import check_solver
from ..trajectories import Reference
from .diagnostics import bounded_failure, step_failure
from .gains import describe_gains, gain_matrix

_OK = Status.OK

__all__ = [
    "ControlLoop",
    "DesiredState",
    "ServoConstraintCTC",
    "StepSolution",
    "describe_gains",
    "gain_matrix",
    "project_on_task",
]


def _for_controller(solver: Any, h: float, model: Model) -> Any:
    """The solver made ready for the controller (:meth:`StepSolver.for_controller`: the
    step ``h``, the model's names checked now), after its capabilities are checked
    against the model."""
    if model.redundant and solver.needs_square_step:
        use = " or ".join(
            f"solver={c.name!r} (servoctc.solvers.{c.__name__}, which settles the redundant inputs)"
            for c in STEP_SOLVERS.values()
            if c.supports_redundant
        )
        raise ConfigError(
            f"ServoConstraintCTC: model {model.name!r} has {model.l} inputs for "
            f"{model.l_g} servo-constraints (a redundant input set); the step is not square, "
            f"so {type(solver).__name__} cannot solve it; use {use}"
        )
    hint = redundant_inputs(model) if model.redundant and solver.supports_redundant else ()
    solver = solver.for_controller(h, step_layout(model), hint)
    redundant = model.redundant and solver.supports_redundant
    chosen = tuple(getattr(solver, "redundant", ()) or ()) if redundant else ()
    why = redundant_problem(model, chosen) if chosen else ""
    if why:
        raise ConfigError(f"{type(solver).__name__}: redundant={list(chosen)} {why}")
    return solver


def project_on_task(
    model: Model, q: np.ndarray, p: Any, *, tol: float = 1e-12, max_iter: int = 50
) -> Any:
    """Gauss-Newton from ``q`` (minimum-norm corrections) onto ``g(q) = p``,
    ``phi(q) = 0``: :class:`~servoctc.solvers.Newton` on the underdetermined system, whose
    direction is the least squares ``[g_q; Phi_q]^+ r``. A
    :class:`~servoctc.solvers.StepReport` (``z`` is the last iterate whatever the status)."""
    model.require_position_outputs("project_on_task (g(q) = p)")
    p = np.asarray(p, dtype=float)

    def residual(x: np.ndarray) -> np.ndarray:
        return np.concatenate([model.g(x) - p, model.phi(x)])

    def direction(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = residual(x)
        A = np.vstack([model.g_q(x), model.Phi_q(x)])
        return r, np.linalg.lstsq(A, r, rcond=None)[0]

    problem = FunctionProblem(residual=residual, residual_and_direction=direction)
    newton = Newton(tol=tol, max_iter=max_iter, linear_solver="sparse")
    return newton.solve(problem, q)


@dataclass(frozen=True, slots=True)
class DesiredState:
    """The controller's state ``z_i = [q^d_i, y^d_i, u_i, lambda^d_i]`` (SI units)."""

    qd: np.ndarray
    yd: np.ndarray
    u: np.ndarray
    lam: np.ndarray

    @property
    def z(self) -> np.ndarray:
        return np.concatenate([self.qd, self.yd, self.u, self.lam])


@dataclass(frozen=True, slots=True)
class StepSolution:
    """Result of one control step at ``t_i`` for ``t_{i+1} = t``.

    ``desired`` is ``z_{i+1}``; ``u`` is the input to hold on ``[t_i, t_{i+1}]``.
    ``iterations`` counts Newton updates; ``residual`` is ``||F||_inf`` at the
    returned point; ``time_s`` is the wall time of the solve.
    """

    t: float
    desired: DesiredState
    iterations: int
    residual: float
    time_s: float
    jacobian_evaluations: int
    residual_evaluations: int
    active_set_changes: int = 0

    @property
    def u(self) -> np.ndarray:
        return self.desired.u


class ServoConstraintCTC:
    """The servo-constraint computed-torque controller (paper eqs. 3-10).

    Parameters
    ----------
    model : Model
        With as many task outputs as inputs, or fewer (a redundant input set, which
        only ``solver=Bounded(...)`` solves: its regularisation settles the redundant
        inputs; the model's ``redundant`` inputs are found from ``H(q)`` unless the
        solver names them).
    KP, KD : array_like
        Gains acting on ``q^d - q`` (N/m) and ``qdot^d - qdot`` (N s/m): a
        scalar, a diagonal (one entry per coordinate) or an ``n x n`` matrix.
        Note where they act (eq. 3): the PD force ``-K_P (q^d - q) - K_D (qdot^d -
        qdot)`` enters the *desired* dynamics, pulling the computed desired motion
        towards the measured state; the input ``u`` that realises that motion is
        what feeds the error back to the robot.
    h : float
        Control step, s.
    solver : step solver, optional
        The iteration on the step's residual (:mod:`servoctc.solvers`): default
        :class:`~servoctc.solvers.Newton` (tolerance, iteration cap, Jacobian kind).
    backend : {"compiled", "vm"} or a backend object
        ``"compiled"`` (default): the step runs in C generated from the model and
        compiled on first use (cached on disk; see :mod:`servoctc.backends.compiled`);
        without a C compiler, or for a solver with no C implementation, it falls back to
        ``"vm"`` with one warning. ``"vm"``: CasADi's virtual machine with the iteration in
        Python. Both solve the same equations with the same iteration and stopping rule.
    """

    def __init__(
        self,
        model: Model,
        KP: Any,
        KD: Any,
        h: float,
        *,
        solver: StepSolver | None = None,
        backend: str | Backend = "compiled",
    ) -> None:
        owner = "ServoConstraintCTC"
        if not isinstance(model, Model):
            raise ConfigError(f"{owner}: model must be a Model, got {type(model).__name__}")
        if not model.outputs:
            raise ModelError(
                f"{owner}: model {model.name!r} has no task outputs; define one output per input"
            )
        self.model = model
        self.KP = gain_matrix(KP, model.n, "KP")
        self.KD = gain_matrix(KD, model.n, "KD")
        self.h = float(positive(owner, "h", h, error=ConfigError))
        #: the step solver (:mod:`servoctc.solvers`)
        solver = Newton() if solver is None else check_solver(owner, solver)
        self.solver = _for_controller(solver, self.h, model)
        #: the numbers the backend runs: model, gains, h, solver
        self.spec = ControllerSpec(model, self.KP, self.KD, self.h, self.solver)
        #: the backend in use (the VM when "compiled" was asked for without a compiler)
        self.backend: Backend = resolve_backend(backend, owner, self.spec)
        self._runner: StepRunner | None = None
        n, l = model.n, model.l
        self.nz = unknowns(model)
        self._slices = (
            slice(0, n),
            slice(n, 2 * n),
            slice(2 * n, 2 * n + l),
            slice(2 * n + l, self.nz),
        )
        fns, par = servo_step(model), parametric_servo_step(model)
        #: ``F(z, qd_i, yd_i, q_i, qdot_i, p_{i+1}, KP, KD, h)``, eq. (8)
        self.residual_function = fns.F
        #: ``(F, dF/dz)`` with the exact Jacobian
        self.residual_jacobian_function = fns.FJ
        #: ``F`` of eq. (8) with ``M^-1`` and ``Q_g`` as the last two inputs
        self.parametric_residual_function = par.F
        #: ``(F, dF/dz)`` (dense) with ``M^-1`` and ``Q_g`` as the last two inputs
        self.parametric_residual_jacobian_function = par.FJ
        self._problem = VMStepProblem(self.spec)

    # -- numeric pieces -------------------------------------------------------------
    def residual(self, z: Any, desired: DesiredState, q: Any, qdot: Any, p_next: Any) -> np.ndarray:
        """``F(z)`` of eq. (8) for the given previous desired state and measurement."""
        pb = self._problem.bind(desired.qd, desired.yd, q, qdot, p_next)
        return pb.residual(np.asarray(z, dtype=float)).copy()

    def jacobian(
        self, z: Any, desired: DesiredState, q: Any, qdot: Any, p_next: Any, kind: str | None = None
    ) -> np.ndarray:
        """``dF/dz``: ``kind="exact"`` (AD) or ``"finite-difference"`` (default: the
        solver's ``jacobian``, exact for solvers without one; the finite differences use
        the solver's ``fd_step``, or Newton's default)."""
        pb = self._problem.bind(desired.qd, desired.yd, q, qdot, p_next)
        z = np.asarray(z, dtype=float)
        kind = kind or getattr(self.solver, "jacobian", "exact")
        if kind == "exact":
            return pb.residual_and_jacobian(z)[1].copy()
        fd = Newton(fd_step=getattr(self.solver, "fd_step", Newton().fd_step))
        return fd.fd_jacobian(pb, z, pb.residual(z).copy())

    # -- initialisation -----------------------------------------------------------
    def initial_state(
        self,
        qd0: Any,
        yd0: Any | None = None,
        *,
        p0: Any | None = None,
        tol: float = 1e-8,
        label: str = "desired start qd0",
        model: Model | None = None,
    ) -> DesiredState:
        """The desired start ``z_0``.

        ``qd0`` must satisfy the geometric constraints and, when ``p0`` is given,
        the servo-constraints ``g(qd0) = p0`` within ``tol``. ``u_0`` and
        ``lambda_0`` come from static equilibrium at ``qd0`` by least squares, on
        ``model`` (default the controller's; a batch passes each case's model, which may
        differ in inertia).
        """
        md = self.model if model is None else model
        qd0, yd0, A = self._start_system(md, qd0, yd0, p0, tol, label)
        return self._start_solve(md, qd0, yd0, A)

    def initial_states(
        self,
        qd0: Any,
        yd0: Any | None,
        models: Sequence[Model],
        *,
        p0: Any | None = None,
        tol: float = 1e-8,
        label: str = "desired start qd0",
    ) -> list[DesiredState]:
        """:meth:`initial_state` of one desired start on several ``models`` of the
        controller's geometry (they may differ in inertia: a batch's cases): the checks
        and the Jacobians ``H``, ``Phi_q`` at ``qd0`` once, the least squares per model.
        Each result equals ``initial_state(qd0, yd0, p0=p0, model=models[k])``."""
        qd0, yd0, A = self._start_system(models[0], qd0, yd0, p0, tol, label)
        return [self._start_solve(md, qd0, yd0, A) for md in models]

    @staticmethod
    def _start_system(
        md: Model, qd0: Any, yd0: Any, p0: Any, tol: float, label: str
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The checks of a desired start (geometric, so shared by models of one
        geometry) and the matrix ``[H, -Phi_q^T]`` at ``qd0``."""
        qd0 = md.coordinate_vector(qd0, label)
        yd0 = np.zeros(md.n) if yd0 is None else md.coordinate_vector(yd0, "desired start yd0")
        md.check_state(qd0, yd0, tol=tol, label=label)
        if p0 is not None:
            g0 = md.servo(qd0, yd0) if md.rate_outputs else md.g(qd0)
            err = g0 - np.asarray(p0, dtype=float)
            bad = [nm for nm, e in zip(md.output_names, err, strict=True) if not np.isfinite(e)]
            if bad:
                raise ModelError(f"reference p(0) is not finite for output(s) {bad}")
            k = int(np.argmax(np.abs(err)))
            if abs(err[k]) > tol:
                hint = (
                    "give the desired start velocity yd0 on it (a velocity-level output: "
                    "J(qd0) yd0 = p(0))"
                    if md.output_levels[k]
                    else "choose qd0 on the task or use ServoConstraintCTC.project_desired_start"
                )
                raise ModelError(
                    f"{label} violates servo-constraint {md.output_names[k]!r}: "
                    f"g - p(0) = {err[k]:.6g} (tolerance {tol:g}); {hint}"
                )
        return qd0, yd0, np.hstack([md.H(qd0), -md.Phi_q(qd0).T])

    @staticmethod
    def _start_solve(md: Model, qd0: np.ndarray, yd0: np.ndarray, A: np.ndarray) -> DesiredState:
        """``u_0`` and ``lambda_0`` from static equilibrium at ``qd0`` on ``md``."""
        u, lam = static_multipliers(md, qd0, yd0, matrix=A)
        return DesiredState(qd0, yd0, u, lam)

    def project_desired_start(
        self, q_guess: Any, p0: Any, *, tol: float = 1e-12, max_iter: int = 50
    ) -> np.ndarray:
        """The configuration nearest to ``q_guess`` (Gauss-Newton, minimum-norm
        corrections) that satisfies ``g(q) = p0`` and ``phi(q) = 0``."""
        md = self.model
        q = md.coordinate_vector(q_guess, "q_guess").copy()
        rep = project_on_task(md, q, p0, tol=tol, max_iter=max_iter)
        if rep.status is not _OK:
            raise ModelError(
                "project_desired_start: no configuration meets the servo and geometric "
                f"constraints near q_guess (residual {rep.residual:.3g} after "
                f"{rep.iterations} iterations)"
            )
        return rep.z

    # -- one control step -----------------------------------------------------------
    def step(
        self, desired: DesiredState, q: Any, qdot: Any, p_next: Any, t_next: float = float("nan")
    ) -> StepSolution:
        """Solve eq. (8) for ``z_{i+1}`` from ``z_i = desired`` and the measured
        ``(q_i, qdot_i)``; ``p_next = p(t_{i+1})``.

        Raises
        ------
        ConvergenceError
            If the solver does not reach its tolerance (for Newton: ``||F||_inf > tol``
            after ``max_iter`` updates), or the iterate becomes non-finite.
        ModelError
            If the measurement or the reference is not finite (naming the entries).
        """
        t0 = time.perf_counter()
        md = self.model
        q = md.coordinate_vector(q, "measured q")
        qdot = md.coordinate_vector(qdot, "measured qdot")
        p_next = np.asarray(p_next, dtype=float)
        if p_next.shape != (md.l_g,):
            raise ModelError(
                f"p_next has shape {p_next.shape}; expected ({md.l_g},) for outputs "
                f"{list(md.output_names)}"
            )
        if self._runner is None:
            self._runner = self.backend.step_runner(self.spec)
        z, status, it, res, res0, njac, nres, nchg = self._runner.solve(
            desired.qd, desired.yd, desired.u, desired.lam, q, qdot, p_next
        )
        if status is not _OK:
            if status is Status.BAD_INPUT:
                self._reject_nonfinite(q, qdot, p_next, t_next)
            raise self.failure(status, t_next, it, res, res0, q, context=(desired.z, qdot, p_next))
        s = self._slices  # the new state's parts are views of one copy
        sol = DesiredState(z[s[0]], z[s[1]], z[s[2]], z[s[3]])
        return StepSolution(t_next, sol, it, res, time.perf_counter() - t0, njac, nres, nchg)

    def _reject_nonfinite(
        self, q: np.ndarray, qdot: np.ndarray, p_next: np.ndarray, t_next: float
    ) -> None:
        md = self.model
        for label, vec, names in (
            ("measured q", q, md.coordinates),
            ("measured qdot", qdot, md.coordinates),
            (f"reference p(t = {t_next:.6g} s)", p_next, md.output_names),
        ):
            if not np.all(np.isfinite(vec)):
                bad = [nm for nm, x in zip(names, vec, strict=True) if not np.isfinite(x)]
                raise ModelError(
                    f"{label} is not finite for {bad}; check the measurement or the reference"
                )

    def evaluations(self, iterations: Any) -> tuple[Any, Any]:
        """Jacobian and residual evaluations of a step that took ``iterations`` updates."""
        return self.solver.evaluations(iterations, self.nz)

    def failure(
        self,
        status: Status | int,
        t_next: float,
        it: int,
        res: float,
        res0: float,
        q: Any,
        *,
        context: tuple[Any, Any, Any] | None = None,
    ) -> ConvergenceError:
        """The error of a failed step, by its status (shared by every backend).

        ``context = (z_i, qdot_i, p_next)`` lets an ``INFEASIBLE`` bounded step name the
        bound and the hard servo-constraint that cannot hold together."""
        if Status(status) is Status.INFEASIBLE and self.solver.supports_bounds:
            cause = None
            if context is not None:
                z_i, qdot, p_next = context
                pb = self._problem.bind(
                    z_i[: self.model.n], z_i[self.model.n : 2 * self.model.n], q, qdot, p_next
                )
                cause = self.solver.infeasible_cause(pb, np.asarray(z_i, dtype=float))
            return bounded_failure(self.model, t_next, it, cause)
        tol = float(getattr(self.solver, "tol", float("nan")))
        desired = None if context is None else context[0]
        return step_failure(
            status, self.model, tol, t_next, it, res, res0, q, self.solver.label, desired
        )

    def loop(
        self,
        reference: Reference,
        qd0: Any,
        yd0: Any | None = None,
        *,
        t0: float = 0.0,
        tol: float = 1e-8,
        label: str = "desired start qd0",
    ) -> ControlLoop:
        """A stateful control loop for use with a real plant or another simulator.

        ``reference`` is checked against the model's outputs and ``qd0`` against
        ``p(t0)``; each :meth:`ControlLoop.step` then takes the measured state at the
        current time ``t_i`` and returns the input to hold until ``t_{i+1} = t_i + h``.
        """
        if not isinstance(reference, Reference):
            raise ConfigError(
                f"loop: reference must be a Reference, got {type(reference).__name__}"
            )
        reference = reference.ordered_for(self.model.output_names)
        desired = self.initial_state(qd0, yd0, p0=reference(t0), tol=tol, label=label)
        return ControlLoop(self, reference, desired, float(t0))

    def describe(self) -> dict[str, Any]:
        return {
            "type": "ServoConstraintCTC",
            "h": self.h,
            "gains": describe_gains(self.KP, self.KD, self.model.coordinates),
            "newton": self.solver.to_dict(),
            "backend": self.backend.name,
        }


class ControlLoop:
    """The controller with its state: the time ``t_i`` and the desired state ``z_i``.

    Built by :meth:`ServoConstraintCTC.loop`. Typical real-time use::

        loop = ctrl.loop(reference, qd0)
        while running:
            q, qdot = measure()                  # at t_i = loop.t
            u = loop.step(q, qdot).u             # hold u on [t_i, t_i + h]
            apply(u)

    Not thread-safe: the call buffers belong to the controller, so use one controller (and
    its loops) per thread.
    """

    def __init__(
        self, controller: ServoConstraintCTC, reference: Reference, desired: DesiredState, t0: float
    ) -> None:
        self.controller = controller
        self.reference = reference
        self.desired = desired
        self.t0 = t0
        self.steps = 0
        self.newton_iterations = 0

    @property
    def t(self) -> float:
        """Current time ``t_i = t0 + i h`` (no accumulated round-off)."""
        return self.t0 + self.steps * self.controller.h

    def step(self, q: Any, qdot: Any, p_next: Any | None = None) -> StepSolution:
        """One control step with the state measured at ``self.t``.

        ``p_next`` defaults to ``reference(t + h)``; on success the loop advances to
        ``t + h``. A :class:`~servoctc._core.errors.ConvergenceError` leaves it unchanged.
        """
        t_next = self.t0 + (self.steps + 1) * self.controller.h
        if p_next is None:
            p_next = self.reference(t_next)
        sol = self.controller.step(self.desired, q, qdot, p_next, t_next=t_next)
        self.desired = sol.desired
        self.steps += 1
        self.newton_iterations += sol.iterations
        return sol
