"""Layer 3 (beside equations): numerical methods that know nothing of models.

* step solvers, which own the iteration on one control step's residual ``F(z) = 0``
  (:class:`Newton`, the paper's Newton-Raphson, is the default; :class:`Bounded` adds
  input bounds and soft servo-constraints in priority levels);
* integrators of ``(q', v') = f(q, v)`` over one plant step (:class:`RK4`, the paper's,
  and :class:`Heun`).

Imports _core only. The backends evaluate the equations and run these methods (the
compiled backend has a C implementation of :class:`Newton` and :class:`RK4`).
"""

from .._core.status import Status
from .bounded import Bounded
from .integrators import RK4, Heun, Integrator
from .qp import dual_active_set
from .step import (
    LINEAR_SOLVERS,
    SPARSE_MIN_UNKNOWNS,
    Newton,
    NewtonOptions,
    StepLayout,
    StepProblem,
    StepReport,
    StepSolver,
)

__all__ = [
    "LINEAR_SOLVERS",
    "RK4",
    "SPARSE_MIN_UNKNOWNS",
    "Bounded",
    "Heun",
    "Integrator",
    "Newton",
    "NewtonOptions",
    "Status",
    "StepLayout",
    "StepProblem",
    "StepReport",
    "StepSolver",
    "dual_active_set",
]
