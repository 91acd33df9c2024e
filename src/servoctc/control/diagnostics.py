"""What a failed step means: the error, with a hint at its likely cause.

One table (:class:`~servoctc._core.status.Status`: message, verb and default hint per
code) serves every backend; this module adds what only the state can tell: whether the
measured state had already left the geometric constraints (the loop diverged before the
step) or the iteration's residual grew.
"""

from __future__ import annotations

import numpy as np

from .._core.errors import ConvergenceError, SimulationError
from .._core.status import Status
from ..model import Model
from ..solvers import StepProblem, StepSolver

__all__ = [
    "OFF_CONSTRAINTS",
    "RESIDUAL_GROWTH",
    "bounded_failure",
    "infeasible_cause",
    "plant_failure",
    "step_failure",
]

#: max ``|phi(q)|`` (m, m^2) beyond which the measured state counts as off its constraints
OFF_CONSTRAINTS = 1e-2
#: residual growth (over the warm start's, or the tolerance) that counts as divergence
RESIDUAL_GROWTH = 1e3


def step_failure(
    status: Status | int,
    model: Model,
    tol: float,
    t_next: float,
    iterations: int,
    residual: float,
    residual0: float,
    q: np.ndarray,
    solver: str = "Newton-Raphson",
) -> ConvergenceError:
    """The :class:`~servoctc.ConvergenceError` of a failed controller step at ``t_next``;
    ``solver`` names the step solver in the message (``"Newton-Raphson"``, the paper's, or
    ``"the bounded step solver"``)."""
    status = Status(status)
    if status in (Status.EVAL_ERROR,) or status.is_plant or status is Status.OK:
        return ConvergenceError(
            f"{solver} failed at t = {t_next:.6g} s: the generated code reported "
            f"status {int(status)}; rerun with backend='vm' and report the case",
            t=t_next,
            residual=residual,
            iterations=iterations,
        )
    what = status.message
    settle_hint = None
    if status is Status.MAX_ITER and np.isfinite(residual) and residual <= tol:
        # a solver with a stopping rule beyond the residual (the bounded solver's step
        # size): the residual is met, the iterate still moved after max_iter updates
        what = (
            f"residual {residual:.3g} is within tol {tol:g}, but the iterate still moved "
            "after max_iter updates"
        )
        settle_hint = (
            "a released soft servo-constraint converges slowly: increase max_iter or relax "
            "the solver's step_tol"
        )
    elif status is Status.MAX_ITER:
        what = f"residual {residual:.3g} > tol {tol:g}"
    phi = model.phi(q)
    off = float(np.max(np.abs(phi))) if phi.size else 0.0
    if off > OFF_CONSTRAINTS:
        hint = (
            f"the measured state is already far off the geometric constraints (max |phi| = "
            f"{off:.3g}): the closed loop diverged before this step; check the gains, the "
            "step h, the model, and whether the outputs have stable internal dynamics"
        )
    elif np.isfinite(residual) and residual > RESIDUAL_GROWTH * max(residual0, tol):
        hint = (
            f"the iteration diverged (residual grew from {residual0:.3g}); reduce the step h "
            "or check the gains"
        )
    else:
        hint = settle_hint or status.hint
    return ConvergenceError(
        f"{solver} {status.verb} at t = {t_next:.6g} s after {iterations} iterations: "
        f"{what}; {hint}",
        t=t_next,
        residual=residual,
        iterations=iterations,
    )


def plant_failure(cause: Status | int | str, t: float) -> SimulationError:
    """The :class:`~servoctc.SimulationError` of a failed plant step ending at ``t``;
    ``cause`` is the backend's status or the plant's own message (any plant may fail)."""
    if isinstance(cause, str):
        message = cause
    else:
        status = Status(cause)
        message = status.message if status.is_plant else Status.PLANT_NONFINITE.message
    return SimulationError(
        f"at t = {t:.6g} s: {message}; the closed loop is unstable (check the gains, the step "
        "h and the Baumgarte parameters)",
        t=t,
    )


def infeasible_cause(solver: StepSolver, problem: StepProblem, z0: np.ndarray) -> dict | None:
    """Why a bounded step had no solution: the solver's own diagnosis
    (:meth:`~servoctc.solvers.StepSolver.infeasible_cause`; for
    :class:`~servoctc.solvers.Bounded` the nearest bounded solution with every hard
    servo-constraint made soft, naming the bounds it sits on and the hard servo-constraint
    it misses most). ``None`` when there is none."""
    return solver.infeasible_cause(problem, z0)


def bounded_failure(
    model: Model, t_next: float, iterations: int, cause: dict | None
) -> ConvergenceError:
    """The :class:`~servoctc.ConvergenceError` of an infeasible step of a solver with
    bounds (``cause``: :func:`infeasible_cause`)."""
    head = (
        f"bounded step found no solution at t = {t_next:.6g} s (iteration {iterations}): "
        f"{Status.INFEASIBLE.message}"
    )
    if cause and cause.get("constraint") and cause.get("bounds"):
        sides = {"lower": ">=", "upper": "<="}
        bounds = ", ".join(f"{nm} {sides[s]} {b:g} N" for nm, s, b in cause["bounds"])
        c = cause["constraint"]
        head += (
            f"; bound {bounds} cannot hold with hard servo-constraint {c!r} (the nearest "
            f"bounded solution misses it by {cause['miss']:.3g}); widen the bound or make "
            f"{c!r} soft in [servo_constraints]"
        )
    else:
        head += f"; {Status.INFEASIBLE.hint}"
    return ConvergenceError(head, t=t_next, residual=float("nan"), iterations=iterations)
