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

__all__ = ["OFF_CONSTRAINTS", "RESIDUAL_GROWTH", "plant_failure", "step_failure"]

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
) -> ConvergenceError:
    """The :class:`~servoctc.ConvergenceError` of a failed controller step at ``t_next``."""
    status = Status(status)
    if status in (Status.EVAL_ERROR,) or status.is_plant or status is Status.OK:
        return ConvergenceError(
            f"Newton-Raphson failed at t = {t_next:.6g} s: the generated code reported "
            f"status {int(status)}; rerun with backend='vm' and report the case",
            t=t_next,
            residual=residual,
            iterations=iterations,
        )
    what = status.message
    if status is Status.MAX_ITER:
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
        hint = status.hint
    return ConvergenceError(
        f"Newton-Raphson {status.verb} at t = {t_next:.6g} s after {iterations} iterations: "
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
