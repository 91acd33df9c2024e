"""Exceptions raised by servoctc.

Every error names the element, key or value that is wrong and says what was
expected, so that it can be shown to a user as one line.

* :class:`ModelError` -- a model, element or option is ill-defined (raised at
  construction). It is a :class:`ValueError`.
* :class:`ConvergenceError` -- the controller's Newton-Raphson iteration did
  not converge. Carries the time, the residual norm, the iteration count and,
  when raised from :func:`servoctc.simulate`, the partial result up to the
  failing step.
* :class:`SimulationError` -- the plant produced a non-finite state.
"""

from __future__ import annotations

from typing import Any


class ServoctcError(Exception):
    """Base class of all servoctc errors."""


class ModelError(ServoctcError, ValueError):
    """An ill-defined model, element, option or initial state."""


class ConvergenceError(ServoctcError, RuntimeError):
    """Newton-Raphson did not reach the tolerance within ``max_iter`` iterations.

    Attributes
    ----------
    t : float
        Time ``t_{i+1}`` whose desired state was being solved for, s.
    residual : float
        Infinity norm of the residual eq. (8) at the last iterate.
    iterations : int
        Newton iterations performed.
    result : SimulationResult or None
        The result up to the last converged step (set by ``simulate``).
    """

    def __init__(self, message: str, *, t: float, residual: float, iterations: int) -> None:
        super().__init__(message)
        self.t = t
        self.residual = residual
        self.iterations = iterations
        self.result: Any = None


class SimulationError(ServoctcError, RuntimeError):
    """The plant integration produced a non-finite state."""

    def __init__(self, message: str, *, t: float) -> None:
        super().__init__(message)
        self.t = t
        self.result: Any = None
