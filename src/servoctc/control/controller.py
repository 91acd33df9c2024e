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

The Newton iteration starts from the previous solution ``z_i``
(warm start). The desired start ``q^d_0, y^d_0`` must satisfy the servo- and
geometric constraints; the initial guess of ``u, lambda`` comes from static
equilibrium ``H u - Phi_q^T lambda = -Q_g`` at ``q^d_0`` by least squares.

Jacobian
--------
``jacobian="exact"`` evaluates ``J = dF/dz`` from CasADi's algorithmic
differentiation of the symbolic model; ``"finite-difference"`` uses forward
differences of ``F`` (the paper's numerical Jacobian). Both converge to the
same root within the tolerance.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ConvergenceError, ModelError
from .._core.fastcall import FastFunction
from .._core.validate import positive
from ..backends.compiled._library import resolve_backend
from ..model.model import Model
from ..trajectories import Reference
from .options import NewtonOptions

__all__ = [
    "ControlLoop",
    "DesiredState",
    "ServoConstraintCTC",
    "StepSolution",
    "describe_gains",
    "gain_matrix",
]


def gain_matrix(value: Any, n: int, key: str) -> np.ndarray:
    """A gain as an ``n x n`` matrix: a scalar, a diagonal of ``n`` entries or a matrix."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(
            f"{key}={value!r} is invalid; expected a number, {n} numbers or a {n}x{n} matrix"
        ) from None
    if a.ndim == 0:
        a = a * np.eye(n)
    elif a.shape == (n,):
        a = np.diag(a)
    elif a.shape != (n, n):
        raise ModelError(
            f"{key} has shape {a.shape}; expected a scalar, a diagonal of length {n} or a "
            f"{n}x{n} matrix (one entry per coordinate)"
        )
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{key} contains non-finite entries")
    return a


def describe_gains(KP: np.ndarray, KD: np.ndarray, coordinates: tuple[str, ...]) -> dict:
    """Gains for result files: the diagonals when both matrices are exactly diagonal,
    else the full matrices (rows and columns in ``coordinates`` order)."""

    def diagonal(a: np.ndarray) -> bool:
        return not np.count_nonzero(a - np.diag(np.diag(a)))

    diag = diagonal(KP) and diagonal(KD)
    return {
        "KP": np.diag(KP).tolist() if diag else KP.tolist(),
        "KD": np.diag(KD).tolist() if diag else KD.tolist(),
        "form": "diagonal" if diag else "matrix",
        "coordinates": list(coordinates),
    }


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

    @property
    def u(self) -> np.ndarray:
        return self.desired.u


#: step status codes, as in the compiled runtime (servoctc_rt.h)
STATUS_OK, STATUS_MAX_ITER, STATUS_SINGULAR, STATUS_NONFINITE = 0, 1, 2, 3
STATUS_BAD_INPUT = 7


class ServoConstraintCTC:
    """The servo-constraint computed-torque controller (paper eqs. 3-10).

    Parameters
    ----------
    model : Model
        With as many task outputs as inputs.
    KP, KD : array_like
        Gains acting on ``q^d - q`` (N/m) and ``qdot^d - qdot`` (N s/m): a
        scalar, a diagonal (one entry per coordinate) or an ``n x n`` matrix.
        Note where they act (eq. 3): the PD force ``-K_P (q^d - q) - K_D (qdot^d -
        qdot)`` enters the *desired* dynamics, pulling the computed desired motion
        towards the measured state; the input ``u`` that realises that motion is
        what feeds the error back to the robot.
    h : float
        Control step, s.
    newton : NewtonOptions
        Tolerance, iteration cap and Jacobian kind.
    backend : {"compiled", "vm"}
        ``"compiled"`` (default): the Newton loop runs in C generated from the model and
        compiled on first use (cached on disk; see :mod:`servoctc.backends.compiled`); without a C
        compiler it falls back to ``"vm"`` with one warning. ``"vm"``: CasADi's virtual
        machine with the loop in Python. Both solve the same equations with the same
        iteration and stopping rule.
    """

    def __init__(
        self,
        model: Model,
        KP: Any,
        KD: Any,
        h: float,
        *,
        newton: NewtonOptions | None = None,
        backend: str = "compiled",
    ) -> None:
        if not isinstance(model, Model):
            raise ModelError(
                f"ServoConstraintCTC: model must be a Model, got {type(model).__name__}"
            )
        if not model.outputs:
            raise ModelError(
                f"ServoConstraintCTC: model {model.name!r} has no task outputs; "
                "define one output per input"
            )
        newton = NewtonOptions() if newton is None else newton
        if not isinstance(newton, NewtonOptions):
            raise ModelError(f"ServoConstraintCTC: newton must be NewtonOptions, got {newton!r}")
        h = positive("ServoConstraintCTC", "h", h)
        self.model = model
        self.KP = gain_matrix(KP, model.n, "KP")
        self.KD = gain_matrix(KD, model.n, "KD")
        self.h = float(h)
        self.newton = newton
        #: the backend in use (``"vm"`` when ``"compiled"`` was asked for without a compiler)
        self.backend = resolve_backend(backend, "ServoConstraintCTC")
        self._binding: Any = None
        n, l, m = model.n, model.l, model.m
        self.nz = 2 * n + l + m
        self._slices = (
            slice(0, n),
            slice(n, 2 * n),
            slice(2 * n, 2 * n + l),
            slice(2 * n + l, self.nz),
        )
        self._build()

    # -- symbolic residual --------------------------------------------------------
    def _build(self) -> None:
        fns = _symbolic_step(self.model)
        #: ``F(z, qd_i, yd_i, q_i, qdot_i, p_{i+1}, KP, KD, h)``, eq. (8)
        self.residual_function = fns["F"]
        #: ``(F, dF/dz)`` with the exact Jacobian
        self.residual_jacobian_function = fns["FJ"]
        #: ``F`` of eq. (8) with ``M^-1`` and ``Q_g`` as the last two inputs
        self.parametric_residual_function = fns["sv_ctrl_F"]
        #: ``(F, dF/dz)`` (dense) with ``M^-1`` and ``Q_g`` as the last two inputs
        self.parametric_residual_jacobian_function = fns["sv_ctrl_FJ"]
        # buffers are per controller (the functions are shared by all on this model)
        self._fd_map = FastFunction(fns["F_map"])
        self._fast_F = FastFunction(fns["F"])
        self._fast_FJ = FastFunction(fns["FJ_dense"])
        self._h_arr = np.array([self.h])

    # -- numeric pieces -------------------------------------------------------------
    def _args(self, desired: DesiredState, q: Any, qdot: Any, p_next: Any) -> tuple:
        """The arguments after ``z`` of the residual functions."""
        return (desired.qd, desired.yd, q, qdot, p_next, self.KP, self.KD, self._h_arr)

    def residual(self, z: Any, desired: DesiredState, q: Any, qdot: Any, p_next: Any) -> np.ndarray:
        """``F(z)`` of eq. (8) for the given previous desired state and measurement."""
        return self._fast_F(z, *self._args(desired, q, qdot, p_next))[0].copy()

    def jacobian(
        self, z: Any, desired: DesiredState, q: Any, qdot: Any, p_next: Any, kind: str | None = None
    ) -> np.ndarray:
        """``dF/dz``: ``kind="exact"`` (AD) or ``"finite-difference"`` (default: the
        controller's ``newton.jacobian``)."""
        args = self._args(desired, q, qdot, p_next)
        z = np.asarray(z, dtype=float)
        if (kind or self.newton.jacobian) == "exact":
            return self._fast_FJ(z, *args)[1].copy()
        return self._fd_jacobian(z, args, self._fast_F(z, *args)[0].copy())

    def _fd_jacobian(self, z: np.ndarray, args: tuple, F0: np.ndarray) -> np.ndarray:
        """Forward differences, all ``nz`` perturbed residuals in one mapped call."""
        dz = self.newton.fd_step * np.maximum(1.0, np.abs(z))
        Fs = self._fd_map(z[:, None] + np.diag(dz), *args)[0]
        return (Fs - F0[:, None]) / dz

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
        qd0 = md.coordinate_vector(qd0, label)
        yd0 = np.zeros(md.n) if yd0 is None else md.coordinate_vector(yd0, "desired start yd0")
        md.check_state(qd0, yd0, tol=tol, label=label)
        if p0 is not None:
            err = md.g(qd0) - np.asarray(p0, dtype=float)
            bad = [nm for nm, e in zip(md.output_names, err, strict=True) if not np.isfinite(e)]
            if bad:
                raise ModelError(f"reference p(0) is not finite for output(s) {bad}")
            k = int(np.argmax(np.abs(err)))
            if abs(err[k]) > tol:
                raise ModelError(
                    f"{label} violates servo-constraint {md.output_names[k]!r}: "
                    f"g - p(0) = {err[k]:.6g} (tolerance {tol:g}); choose qd0 on the task or use "
                    "ServoConstraintCTC.project_desired_start"
                )
        A = np.hstack([md.H(qd0), -md.Phi_q(qd0).T])
        sol, *_ = np.linalg.lstsq(A, -md.Q_g, rcond=None)
        return DesiredState(qd0, yd0, sol[: md.l].copy(), sol[md.l :].copy())

    def project_desired_start(
        self, q_guess: Any, p0: Any, *, tol: float = 1e-12, max_iter: int = 50
    ) -> np.ndarray:
        """The configuration nearest to ``q_guess`` (Gauss-Newton, minimum-norm
        corrections) that satisfies ``g(q) = p0`` and ``phi(q) = 0``."""
        md = self.model
        q = md.coordinate_vector(q_guess, "q_guess").copy()
        p0 = np.asarray(p0, dtype=float)
        for _ in range(max_iter):
            r = np.concatenate([md.g(q) - p0, md.phi(q)])
            if np.max(np.abs(r)) <= tol:
                return q
            A = np.vstack([md.g_q(q), md.Phi_q(q)])
            q = q - np.linalg.lstsq(A, r, rcond=None)[0]
        raise ModelError(
            f"project_desired_start: no configuration meets the servo and geometric constraints "
            f"near q_guess (residual {np.max(np.abs(r)):.3g} after {max_iter} iterations)"
        )

    # -- one control step -----------------------------------------------------------
    def step(
        self, desired: DesiredState, q: Any, qdot: Any, p_next: Any, t_next: float = float("nan")
    ) -> StepSolution:
        """Solve eq. (8) for ``z_{i+1}`` from ``z_i = desired`` and the measured
        ``(q_i, qdot_i)``; ``p_next = p(t_{i+1})``.

        Raises
        ------
        ConvergenceError
            If ``||F||_inf > tol`` after ``max_iter`` Newton updates, or the
            iterate becomes non-finite.
        """
        t0 = time.perf_counter()
        md = self.model
        q = md.coordinate_vector(q, "measured q")
        qdot = md.coordinate_vector(qdot, "measured qdot")
        p_next = np.asarray(p_next, dtype=float)
        if p_next.shape != (md.l,):
            raise ModelError(
                f"p_next has shape {p_next.shape}; expected ({md.l},) for outputs "
                f"{list(md.output_names)}"
            )
        if self.backend == "compiled":  # the generated code checks finiteness
            return self._step_compiled(desired, q, qdot, p_next, t_next, t0)
        if not (np.isfinite(q).all() and np.isfinite(qdot).all() and np.isfinite(p_next).all()):
            self._reject_nonfinite(q, qdot, p_next, t_next)
        z = desired.z
        opts = self.newton
        nres = njac = 0
        exact = opts.jacobian == "exact"
        args = self._args(desired, q, qdot, p_next)
        res0 = float("nan")
        for it in range(opts.max_iter + 1):
            if exact:
                F, J = self._fast_FJ(z, *args)
                njac += 1
            else:
                F, J = self._fast_F(z, *args)[0], None
            nres += 1
            res = float(np.max(np.abs(F))) if F.size else 0.0
            if it == 0:
                res0 = res
            if not np.isfinite(res):
                raise self.status_error(STATUS_NONFINITE, t_next, it, res, res0, q)
            if res <= opts.tol:
                s = self._slices
                sol = DesiredState(z[s[0]].copy(), z[s[1]].copy(), z[s[2]].copy(), z[s[3]].copy())
                return StepSolution(t_next, sol, it, res, time.perf_counter() - t0, njac, nres)
            if it == opts.max_iter:
                break
            if J is None:
                J = self._fd_jacobian(z, args, F)
                njac += 1
                nres += self.nz
            try:
                z = z - np.linalg.solve(J, F)
            except np.linalg.LinAlgError:
                raise self.status_error(STATUS_SINGULAR, t_next, it, res, res0, q) from None
        raise self.status_error(STATUS_MAX_ITER, t_next, opts.max_iter, res, res0, q)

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

    def _step_compiled(
        self,
        desired: DesiredState,
        q: np.ndarray,
        qdot: np.ndarray,
        p_next: np.ndarray,
        t_next: float,
        t0: float,
    ) -> StepSolution:
        if self._binding is None:
            from ..backends.compiled._bind import ControllerBinding

            self._binding = ControllerBinding(self)
        b = self._binding
        info = b.solve(desired.qd, desired.yd, desired.u, desired.lam, q, qdot, p_next)
        it, res = info.iterations, info.residual
        if info.status:
            if info.status == STATUS_BAD_INPUT:
                self._reject_nonfinite(q, qdot, p_next, t_next)
            raise self.status_error(info.status, t_next, it, res, info.residual0, q)
        z, s = b.z.copy(), self._slices  # the new state's parts are views of one copy
        sol = DesiredState(z[s[0]], z[s[1]], z[s[2]], z[s[3]])
        njac, nres = self.evaluations(it)
        return StepSolution(t_next, sol, it, res, time.perf_counter() - t0, njac, nres)

    def evaluations(self, iterations: Any) -> tuple[Any, Any]:
        """Jacobian and residual evaluations of a step that took ``iterations`` updates."""
        if self.newton.jacobian == "exact":
            return iterations + 1, iterations + 1
        return iterations, iterations + 1 + iterations * self.nz

    def status_error(
        self, status: int, t_next: float, it: int, res: float, res0: float, q: np.ndarray
    ) -> ConvergenceError:
        """The error for a failed step, by the runtime's status code (shared by backends)."""
        if status == STATUS_NONFINITE:
            return self._failure(
                "diverged",
                "the residual became non-finite",
                t_next,
                it,
                res,
                res0,
                q,
                "reduce the step h or check the gains",
            )
        if status == STATUS_SINGULAR:
            return self._failure(
                "failed",
                "the Jacobian of eq. (8) is singular",
                t_next,
                it,
                res,
                res0,
                q,
                "the servo-constraints may be dependent, inconsistent or of higher index "
                "at this configuration",
            )
        if status == STATUS_MAX_ITER:
            return self._failure(
                "did not converge",
                f"residual {res:.3g} > tol {self.newton.tol:g}",
                t_next,
                it,
                res,
                res0,
                q,
                "increase max_iter, relax tol or reduce the step h",
            )
        if status == STATUS_BAD_INPUT:
            return self._failure(
                "was not started",
                "the measured state or the reference is not finite",
                t_next,
                it,
                res,
                res0,
                q,
                "check the measurement and the reference",
            )
        return ConvergenceError(
            f"Newton-Raphson failed at t = {t_next:.6g} s: the generated code reported "
            f"status {status}; rerun with backend='vm' and report the case",
            t=t_next,
            residual=res,
            iterations=it,
        )

    def _failure(
        self,
        verb: str,
        what: str,
        t_next: float,
        it: int,
        res: float,
        res0: float,
        q: np.ndarray,
        default_hint: str,
    ) -> ConvergenceError:
        """A ConvergenceError whose hint names the likely cause: a measured state already far
        off the geometric constraints (the loop diverged before this step), an iteration
        whose residual grew, or the default for the kind of failure."""
        phi = self.model.phi(q)
        off = float(np.max(np.abs(phi))) if phi.size else 0.0
        if off > 1e-2:
            hint = (
                f"the measured state is already far off the geometric constraints (max |phi| = "
                f"{off:.3g}): the closed loop diverged before this step; check the gains, the "
                "step h, the model, and whether the outputs have stable internal dynamics"
            )
        elif np.isfinite(res) and res > 1e3 * max(res0, self.newton.tol):
            hint = (
                f"the iteration diverged (residual grew from {res0:.3g}); reduce the step h "
                "or check the gains"
            )
        else:
            hint = default_hint
        return ConvergenceError(
            f"Newton-Raphson {verb} at t = {t_next:.6g} s after {it} iterations: {what}; {hint}",
            t=t_next,
            residual=res,
            iterations=it,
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
            raise ModelError(f"loop: reference must be a Reference, got {type(reference).__name__}")
        reference = reference.ordered_for(self.model.output_names)
        desired = self.initial_state(qd0, yd0, p0=reference(t0), tol=tol, label=label)
        return ControlLoop(self, reference, desired, float(t0))

    def describe(self) -> dict[str, Any]:
        return {
            "type": "ServoConstraintCTC",
            "h": self.h,
            "gains": describe_gains(self.KP, self.KD, self.model.coordinates),
            "newton": self.newton.to_dict(),
            "backend": self.backend,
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


def _symbolic_step(md: Model) -> dict[str, ca.Function]:
    """The CasADi functions of eq. (8) for ``md``, built once per model: gains, ``h`` and
    the states are inputs, so every controller on the model shares them."""
    cache = md.__dict__.setdefault("_servoctc_derived", {})
    if "controller" in cache:
        return cache["controller"]
    n, l, m = md.n, md.l, md.m
    nz = 2 * n + l + m
    z = ca.SX.sym("z", nz)
    qd1, yd1, u1, lam1 = z[:n], z[n : 2 * n], z[2 * n : 2 * n + l], z[2 * n + l :]
    qd0, yd0 = ca.SX.sym("qd_i", n), ca.SX.sym("yd_i", n)
    q, qdot = ca.SX.sym("q_i", n), ca.SX.sym("qdot_i", n)
    p = ca.SX.sym("p", l)
    KP, KD = ca.SX.sym("KP", n, n), ca.SX.sym("KD", n, n)
    h = ca.SX.sym("h")
    f = md.functions
    Phi_q = f["Phi_q"](qd1)
    H = f["H"](qd1)
    Ke = ca.mtimes(KP, qd1 - q) + ca.mtimes(KD, yd1 - qdot)

    def residual(Minv: Any, Qg: Any) -> ca.SX:
        force = -ca.mtimes(Phi_q.T, lam1) + Qg + ca.mtimes(H, u1) - Ke
        return ca.vertcat(
            qd1 - qd0 - h * yd1,
            yd1 - yd0 - h * ca.mtimes(Minv, force),
            f["g"](qd1) - p,
            f["phi"](qd1),
        )

    # the model's constant M^-1 and Q_g: for the VM functions
    F = residual(ca.DM(md.M_inv), ca.DM(md.Q_g))
    J = ca.jacobian(F, z)
    # M^-1 and Q_g as inputs: for generated code, which then serves every model that
    # differs from this one in its inertial parameters only
    Minv_s, Qg_s = ca.SX.sym("Minv", n, n), ca.SX.sym("Qg", n)
    Fp = residual(Minv_s, Qg_s)
    args = [z, qd0, yd0, q, qdot, p, KP, KD, h]
    names = ["z", "qd_i", "yd_i", "q_i", "qdot_i", "p", "KP", "KD", "h"]
    fns: dict[str, ca.Function] = {}
    fns["F"] = ca.Function("servo_residual", args, [F], names, ["F"])
    fns["FJ"] = ca.Function("servo_residual_jac", args, [F, J], names, ["F", "J"])
    fns["FJ_dense"] = ca.Function("servo_residual_jac", args, [F, ca.densify(J)], names, ["F", "J"])
    # all perturbed residuals in one call; inputs other than z are shared
    fns["F_map"] = fns["F"].map("servo_residual_fd", "serial", nz, list(range(1, len(args))), [])
    pnames, pargs = [*names, "Minv", "Qg"], [*args, Minv_s, Qg_s]
    fns["sv_ctrl_F"] = ca.Function("sv_ctrl_F", pargs, [Fp], pnames, ["F"])
    fns["sv_ctrl_FJ"] = ca.Function(
        "sv_ctrl_FJ", pargs, [Fp, ca.densify(ca.jacobian(Fp, z))], pnames, ["F", "J"]
    )
    cache["controller"] = fns
    return fns
