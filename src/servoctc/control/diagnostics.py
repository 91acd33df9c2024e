"""What a failed step means: the error, with a hint at its likely cause.

One table (:class:`~servoctc._core.status.Status`: message, verb and default hint per
code) serves every backend; this module adds what only the state can tell: whether the
measured state had already left the geometric constraints (the loop diverged before the
step), whether the iteration's residual grew, and whether the task at the desired state
is one where a smaller step makes things worse (:func:`task_hint`: a high index, or
internal dynamics that are unstable there).
"""

from __future__ import annotations

import numpy as np

from .._core.errors import ConvergenceError, SimulationError
from .._core.status import Status
from ..model import Model
from ..model.linear import linearize_at_rest
from ..solvers import StepProblem, StepSolver

__all__ = [
    "OFF_CONSTRAINTS",
    "RESIDUAL_GROWTH",
    "bounded_failure",
    "infeasible_cause",
    "plant_failure",
    "step_failure",
    "task_hint",
]

#: max ``|phi(q)|`` (m, m^2) beyond which the measured state counts as off its constraints
OFF_CONSTRAINTS = 1e-2
#: residual growth (over the warm start's, or the tolerance) that counts as divergence
RESIDUAL_GROWTH = 1e3
#: the index from which :func:`task_hint` speaks of the residual's amplification: a
#: residual delta of the step reaches the inputs as about ``2^r delta / h^r`` (index r + 1)
HIGH_INDEX = 5


def task_hint(model: Model, z: np.ndarray | None) -> str | None:
    """What helps when a forward step fails on a task where a smaller ``h`` does not, from
    the task linearised at the desired state ``z = [q^d, y^d, u, lambda^d]`` of the last
    solved step (:func:`servoctc.model.linear.linearize_at_rest` with its ``u`` and
    ``lambda``, the frozen linearisation along the motion); ``None`` for another task.

    * internal dynamics unstable there (an invariant zero with ``Re s > 0``): the forward
      step integrates them, and Backward Euler's ``1/(1 - h s)`` damps them only for
      ``h >= 2 Re s / |s|^2``; a smaller ``h`` resolves them and the desired motion
      diverges (the double pendulum crane in motion, docs/inversion.md);
    * index ``r + 1 >=`` :data:`HIGH_INDEX`: a residual ``delta`` of the step reaches the
      inputs as about ``2^r delta / h^r``, and the residual cannot go below round-off."""
    if z is None or not np.all(np.isfinite(z)):
        return None
    n, l = model.n, model.l
    z = np.asarray(z, dtype=float)
    try:
        lin = linearize_at_rest(model, z[:n], z[2 * n : 2 * n + l], z[2 * n + l :])
        degrees = lin.infinite_zero_orders()
        zeros = lin.zeros() if degrees is not None else np.zeros(0)
    except (np.linalg.LinAlgError, ValueError):
        return None
    scale = max(1.0, float(np.max(np.abs(zeros), initial=0.0)))
    unstable = zeros[zeros.real > 1e-7 * scale]
    if unstable.size:
        h_damp = float(np.max(2.0 * unstable.real / np.abs(unstable) ** 2))
        return (
            f"the task's internal dynamics are unstable at the desired state (a zero at Re s = "
            f"+{float(np.max(unstable.real)):.3g} 1/s there): the forward step integrates them "
            f"and Backward Euler damps them only for h above about {h_damp:.2g} s (2 Re s/|s|^2), "
            "so a smaller h makes it worse; try a slower or smaller move, a larger h, or an "
            "output without unstable internal dynamics (servoctc analyze --zero-dynamics; "
            '[inversion] method = "stable" where they are unstable at rest, "optimal" where '
            "only in motion)"
        )
    if degrees and max(degrees) + 1 >= HIGH_INDEX:
        r = max(degrees)
        return (
            f"the task has index {r + 1}: a residual delta of the step reaches the inputs as "
            f"about 2^{r} delta/h^{r}, so a smaller h makes it worse; try [newton] min_iter = 1 "
            "with tol >= 1e-10, a larger h, or a slower, smoother reference"
        )
    return None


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
    desired: np.ndarray | None = None,
) -> ConvergenceError:
    """The :class:`~servoctc.ConvergenceError` of a failed controller step at ``t_next``;
    ``solver`` names the step solver in the message (``"Newton-Raphson"``, the paper's, or
    ``"the bounded step solver"``); ``desired`` the desired state ``z_i`` the step started
    from, for :func:`task_hint` (where a smaller h does not help, the hint says so)."""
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
    elif (
        settle_hint is None
        and status is not Status.SINGULAR
        and (task := task_hint(model, desired))
    ):
        hint = task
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
