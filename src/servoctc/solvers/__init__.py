"""Layer 3 (beside equations): numerical methods that know nothing of models.

* step solvers, which own the iteration on one control step's residual ``F(z) = 0``
  (:class:`Newton`, the paper's Newton-Raphson, is the default; :class:`Bounded` adds
  input bounds and soft servo-constraints in priority levels), behind the
  :class:`StepSolver` protocol (:mod:`~servoctc.solvers.base`, with the contract for a
  solver author) and found by name in ``STEP_SOLVERS``
  (:mod:`~servoctc.solvers.registry`);
* integrators of ``(q', v') = f(q, v)`` over one plant step (:class:`RK4`, the paper's,
  and :class:`Heun`).

Imports _core only. The backends evaluate the equations and run these methods (the
compiled backend has a C implementation of :class:`Newton`, :class:`Bounded` and
:class:`RK4`).
"""

from .._core.status import Status
from .base import (
    FileTable,
    FunctionProblem,
    StepLayout,
    StepProblem,
    StepReport,
    StepSolver,
    TableContext,
)
from .bounded import Bounded
from .integrators import RK4, Heun, Integrator
from .newton import LINEAR_SOLVERS, SPARSE_MIN_UNKNOWNS, Newton
from .qp import dual_active_set
from .registry import STEP_SOLVERS, step_solver

__all__ = [
    "LINEAR_SOLVERS",
    "RK4",
    "SPARSE_MIN_UNKNOWNS",
    "STEP_SOLVERS",
    "Bounded",
    "FileTable",
    "FunctionProblem",
    "Heun",
    "Integrator",
    "Newton",
    "Status",
    "StepLayout",
    "StepProblem",
    "StepReport",
    "StepSolver",
    "TableContext",
    "dual_active_set",
    "step_solver",
]
