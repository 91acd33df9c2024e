r"""What a step solver is: the protocol, the problem it iterates on and its report.

A step solver owns the iteration on one control step's residual ``F(z) = 0`` of eq. (8).
The *problem* (:class:`StepProblem`) evaluates the residual and its Jacobian for the current
measurement and reference; the solver owns everything else: the iteration, the stopping
rule and the counters. The controller is given a solver
(``ServoConstraintCTC(..., solver=Newton(...))``); a backend may run a solver natively (the
compiled backend runs the solvers with a :attr:`~StepSolver.c_method` in C, with the same
iteration and stopping rule). The solvers servoctc ships are found by name in
``servoctc.solvers.STEP_SOLVERS`` (a scenario file's ``solver = "..."``).

Contract for a solver author
----------------------------
1. ``solve(problem, z0)`` starts from ``z0`` (the warm start, the previous step's
   solution) and returns a :class:`StepReport` whose ``status`` is :attr:`Status.OK` only
   when the solver's own tolerance was met at the returned ``z``;
2. it never raises for a numerical failure: it returns the report with the status
   (``MAX_ITER``, ``SINGULAR``, ``NONFINITE``, ``INFEASIBLE``), the last residual norm and
   the counts;
3. it counts residual and Jacobian evaluations and iterations (updates of ``z``), and
   ``evaluations(iterations, nz)`` gives those counts from the iterations alone (the
   compiled loop records only the iterations);
4. it is immutable and hashable (a frozen dataclass), with ``to_dict()`` for result files;
5. it declares its capabilities as class attributes (:class:`StepSolver`), which every
   caller reads instead of asking for the class: whether it needs a square step, settles
   a redundant input set, enforces input bounds, reports an active set, and which C
   method runs it (``None``: the VM only);
6. ``for_controller(h, layout, redundant)`` returns the solver made ready for one
   controller (the step ``h``, the model's names checked): a solver that needs nothing
   returns itself.

A solver selectable from scenario files also declares the tables it defines
(``file_tables``: each a pydantic schema, :class:`FileTable`) and builds itself from the
validated tables (``from_tables``, reporting problems with their key paths); the scenario
layer iterates the registry, so a new solver touches its module and the registry only.

Subclassing :class:`StepSolver` explicitly inherits the defaults below (a square-step,
unbounded solver without C that reports no active set); servoctc's own solvers declare
every member.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, ClassVar, NamedTuple, Protocol

import numpy as np

from .._core.errors import ConfigError
from .._core.status import Status

__all__ = [
    "FileTable",
    "FunctionProblem",
    "StepLayout",
    "StepProblem",
    "StepReport",
    "StepSolver",
    "TableContext",
    "check_solver",
    "missing_members",
]


class StepLayout(NamedTuple):
    """Where things sit in ``z`` and ``F`` of one step (for solvers that need the
    structure, such as :class:`~servoctc.solvers.Bounded`)::

        z = [ q^d (n) | y^d (n) | u (l)            | lambda^d (m) ]
        F = [ pos (n) | vel (n) | servo rows (l_g) | geometric (m) ]

    ``outputs`` names the servo-constraint rows (the model's outputs, in order) and
    ``inputs`` the entries of ``u``. ``l_g = l`` (a square step) unless the model has a
    redundant input set (``l_g < l``: ``F`` has ``nf = nz - (l - l_g)`` rows)."""

    n: int
    l: int
    m: int
    outputs: tuple[str, ...]
    inputs: tuple[str, ...]

    @property
    def nz(self) -> int:
        return 2 * self.n + self.l + self.m

    @property
    def lg(self) -> int:
        """Servo-constraint rows (``<= l``)."""
        return len(self.outputs)

    @property
    def nf(self) -> int:
        """Rows of ``F`` (``nz`` for a square step)."""
        return 2 * self.n + self.lg + self.m

    @property
    def u_slice(self) -> slice:
        return slice(2 * self.n, 2 * self.n + self.l)

    @property
    def servo_rows(self) -> slice:
        return slice(2 * self.n, 2 * self.n + self.lg)


class StepProblem(Protocol):
    """One step's residual, bound to the measurement and the reference by the backend.

    ``layout`` (a :class:`StepLayout`) tells a solver which rows are servo-constraints
    and where ``u`` sits in ``z``; Newton does not need it."""

    layout: StepLayout

    def residual(self, z: np.ndarray) -> np.ndarray:
        """``F(z)`` (a reused buffer: copy it to keep it)."""
        ...

    def residual_and_jacobian(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F(z), dF/dz)`` with the exact (AD) Jacobian, dense."""
        ...

    def residual_columns(self, Z: np.ndarray) -> np.ndarray:
        """``F`` at every column of ``Z`` (``nz x k``), as the columns of the result."""
        ...

    # optional: ``residual_and_direction(z) -> (F(z), dz)``, the problem's own solve of the
    # Newton system ``J dz = F`` (a structured, sparse factorisation; or the minimum-norm
    # least squares of an underdetermined system); a problem that has it (not None) is
    # asked for it by Newton(linear_solver="sparse", or "auto" on a large model)


class StepReport(NamedTuple):
    """What a step solve did: the returned ``z`` and how it got there (a named tuple: it
    is made once per control step, on the real-time path)."""

    z: np.ndarray
    status: Status
    iterations: int  #: updates of z
    residual: float  #: ``||F||_inf`` at the returned z
    residual0: float  #: ``||F||_inf`` at the warm start
    jacobian_evaluations: int
    residual_evaluations: int
    active_set_changes: int = 0  #: changes of the inner QP's active set (bounded solvers)

    @property
    def converged(self) -> bool:
        return self.status is Status.OK


#: ``report(loc, message, value=...)``: records one problem of a scenario file at the key
#: path ``loc`` (a tuple of names), with the value given when there is one
Report = Callable[..., None]


class TableContext(NamedTuple):
    """What a solver built from a scenario file reads besides its tables
    (:meth:`StepSolver.from_tables`)."""

    layout: StepLayout  #: the model's outputs and inputs (names are checked against them)
    h: float  #: the control step, s
    #: per input (``layout.inputs`` order) the lower and upper bounds of ``[input_limits]``,
    #: N (``-inf``/``inf`` where unbounded); ``None`` without the table, or for a solver
    #: that does not ``supports_bounds``
    bounds: tuple[np.ndarray, np.ndarray] | None
    report: Report  #: records one problem of the file (see :data:`Report`)


class FileTable(NamedTuple):
    """A table (or top-level key) of the scenario file that a solver defines."""

    #: its pydantic type: a :class:`~servoctc._core.schema.StrictSpec` (a table with fixed
    #: keys) or a mapping type such as ``dict[str, float]``
    annotation: Any
    #: its value when the file leaves it out (the schema class, ``dict``, ...). A new
    #: solver's own table should default to ``lambda: None``: a default value is written
    #: into every resolved ``scenario.toml``, so with any other default the resolved files
    #: of every existing scenario (and their sweeps' definitions) would change
    default: Callable[[], Any]
    #: what the table holds, in a message (``"priorities"``), when giving it means nothing
    #: to another solver: a file that gives it and selects another solver is then an error
    #: naming this solver; ``None``: other solvers ignore it
    needs_solver: str | None = None


class StepSolver(Protocol):
    """The protocol every step solver satisfies (the contract: see the module docstring).

    Capabilities are class attributes, read by every caller instead of the class."""

    #: the registry key (a scenario file's ``solver = "..."``)
    name: ClassVar[str] = "custom"
    #: the solver in messages ("Newton-Raphson", "the bounded step solver")
    label: ClassVar[str] = "the step solver"
    #: the scenario-file table of its options (``"newton"``); ``None``: none
    options_table: ClassVar[str | None] = None
    #: it factors a square step (as many residual rows as unknowns), so the controller
    #: refuses a model with a redundant input set (more inputs than servo-constraints)
    needs_square_step: ClassVar[bool] = True
    #: it settles a redundant input set's extra inputs itself, and takes the controller's
    #: hint of the inputs that parametrise the redundant directions (``for_controller``)
    supports_redundant: ClassVar[bool] = False
    #: it enforces input bounds (a step may be ``INFEASIBLE``: ``infeasible_cause``)
    supports_bounds: ClassVar[bool] = False
    #: its reports count active-set changes, and ``report_spec()`` says what a run
    #: records per step (active bounds, released soft servo-constraints)
    reports_active_set: ClassVar[bool] = False
    #: the C runtime's method code (``P->method``) running it; ``None``: no C (the
    #: compiled backend falls back to the VM)
    c_method: ClassVar[int | None] = None
    #: the tables of the scenario file it defines (name -> :class:`FileTable`), for a solver
    #: in ``servoctc.solvers.STEP_SOLVERS``
    file_tables: ClassVar[Mapping[str, FileTable]] = {}

    def solve(self, problem: StepProblem, z0: np.ndarray) -> StepReport:
        """One step: iterate on ``problem`` from the warm start ``z0``."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """The solver's options, JSON-ready (the ``"newton"`` or ``"solver"`` entry of a
        result file)."""
        ...

    def evaluations(self, iterations: Any, nz: int) -> tuple[Any, Any]:
        """Jacobian and residual evaluations of a solve that took ``iterations`` updates
        of ``nz`` unknowns (elementwise for an array of iteration counts)."""
        return iterations + 1, iterations + 1

    def structured(self, nz: int) -> bool:
        """Whether a step of ``nz`` unknowns asks the problem for its structured (sparse)
        direction (``residual_and_direction``): the backends then generate it."""
        return False

    def for_controller(
        self, h: float, layout: StepLayout, redundant: tuple[str, ...] = ()
    ) -> StepSolver:
        """The solver ready for a controller of step ``h`` (s) on a model of ``layout``;
        ``redundant`` names the inputs that parametrise a redundant input set's directions
        (the controller's hint, for a solver that ``supports_redundant``). Raises
        :class:`~servoctc.ConfigError` naming what does not fit the model."""
        return self

    def report_spec(self) -> dict[str, Any] | None:
        """What a run records per step beyond the counters (``reports_active_set``), or
        ``None``."""
        return None

    def infeasible_cause(self, problem: StepProblem, z0: np.ndarray) -> dict[str, Any] | None:
        """Why an ``INFEASIBLE`` step from ``z0`` had no solution (for a solver that
        ``supports_bounds``): ``{"constraint", "miss", "bounds"}`` or ``None``."""
        return None

    def record(self) -> dict[str, dict[str, Any]]:
        """The solver's entries in a scenario's record (``Scenario.to_dict()``, written to
        result files): ``{"solver": to_dict()}`` unless the solver says otherwise."""
        return {"solver": self.to_dict()}

    @classmethod
    def from_tables(cls, tables: Mapping[str, Any], context: TableContext) -> StepSolver | None:
        """The solver of a scenario file's validated tables (every registered solver's
        ``file_tables``, by name). Problems are reported through ``context.report`` (then
        ``None`` is returned) or raised as :class:`~servoctc.ConfigError`."""
        raise NotImplementedError(f"{cls.__name__} is not selectable from scenario files")


#: what a step solver object must have to be given to the controller
_MEMBERS = (
    "name",
    "label",
    "needs_square_step",
    "supports_redundant",
    "supports_bounds",
    "reports_active_set",
    "c_method",
    "solve",
    "to_dict",
    "evaluations",
    "structured",
    "for_controller",
    "report_spec",
    "infeasible_cause",
    "record",
)


def missing_members(solver: Any) -> list[str]:
    """The members of :class:`StepSolver` that ``solver`` lacks (empty: it is one)."""
    return [m for m in _MEMBERS if not hasattr(solver, m)]


def check_solver(owner: str, solver: Any) -> Any:
    """``solver`` if it is a step solver, else a ConfigError naming what it lacks."""
    missing = missing_members(solver)
    if missing:
        raise ConfigError(
            f"{owner}: solver={solver!r} is invalid; expected a step solver such as "
            "servoctc.solvers.Newton(...) (servoctc.solvers.StepSolver; it lacks "
            f"{', '.join(missing)}: declare them, or subclass StepSolver for the defaults)"
        )
    return solver


class FunctionProblem:
    """A :class:`StepProblem` of a system given as functions of ``z``: other systems of
    equations solved by the step solvers (the analysis' static balance, the closed-loop
    map's root, the projection of a desired start on its task).

    ``fj(z) -> (F, dF/dz)`` (dense); or ``residual(z) -> F`` with
    ``residual_and_direction(z) -> (F, dz)``, the problem's own solve of ``J dz = F``, which
    ``Newton(linear_solver="sparse")`` takes (for an underdetermined system the
    minimum-norm least squares: Newton's iteration is then Gauss-Newton's)."""

    layout = None

    def __init__(
        self,
        fj: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
        *,
        residual: Callable[[np.ndarray], np.ndarray] | None = None,
        residual_and_direction: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    ) -> None:
        if fj is None and residual is None:
            raise TypeError("FunctionProblem: give fj (residual and Jacobian) or residual")
        self._fj, self._residual = fj, residual
        #: ``(F, dz)`` of the problem's own solve, or None (see the class docstring)
        self.residual_and_direction = residual_and_direction

    def residual(self, z: np.ndarray) -> np.ndarray:
        return self._residual(z) if self._residual is not None else self._fj(z)[0]

    def residual_and_jacobian(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._fj is None:
            raise TypeError("FunctionProblem: built without a Jacobian (fj)")
        return self._fj(z)

    def residual_columns(self, Z: np.ndarray) -> np.ndarray:
        return np.column_stack([np.array(self.residual(Z[:, k])) for k in range(Z.shape[1])])
