"""Exceptions raised by servoctc.

Every error names the element, key or value that is wrong and says what was
expected, so that it can be shown to a user as one line.

* :class:`ModelError` -- a model or one of its elements is ill-defined (raised at
  construction), or a state does not fit the model. It is a :class:`ValueError`.
* :class:`ConfigError` -- an option, argument, scenario, sweep or gains file, result
  folder or command-line input is invalid. It is a :class:`ValueError`.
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
    """An ill-defined model or element, or a state or task inconsistent with the model."""


class ConfigError(ServoctcError, ValueError):
    """An invalid option, argument, file (scenario, sweep, gains, result folder) or
    command-line input: what to run, rather than what is modelled."""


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
