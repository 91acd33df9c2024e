r"""Step solvers: the iteration on one control step's residual ``F(z) = 0``.

A step solver is an object with ``solve(problem, z0) -> StepReport`` (the
:class:`StepSolver` protocol). The *problem* (:class:`StepProblem`) evaluates the
residual of eq. (8) and its Jacobian for the current measurement and reference; the
solver owns everything else: the iteration, the stopping rule and the counters. The
controller is given a solver (``ServoConstraintCTC(..., solver=Newton(...))``); a backend
may run a solver natively (the compiled backend runs :class:`Newton` in C with the same
iteration and stopping rule).

Contract for a solver author:

1. ``solve`` starts from ``z0`` (the warm start, the previous step's solution) and
   returns a :class:`StepReport` whose ``status`` is :attr:`Status.OK` only when the
   solver's own tolerance was met at the returned ``z``;
2. it never raises for a numerical failure: it returns the report with the status
   (``MAX_ITER``, ``SINGULAR``, ``NONFINITE``), the last residual norm and the counts;
3. it counts residual and Jacobian evaluations and iterations (updates of ``z``);
4. it is immutable and hashable (a frozen dataclass), with ``to_dict()`` for result files.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, ClassVar, Literal, NamedTuple, Protocol

import numpy as np

from .._core import validate as v
from .._core.errors import ConfigError
from .._core.status import Status

__all__ = [
    "LINEAR_SOLVERS",
    "MAX_NEWTON_ITER",
    "MAX_NEWTON_TOL",
    "SPARSE_MIN_UNKNOWNS",
    "Newton",
    "NewtonOptions",
    "StepLayout",
    "StepProblem",
    "StepReport",
    "StepSolver",
]

#: the loosest Newton tolerance accepted: the residual rows are positions (m), velocities
#: (m/s) and constraints; a step "converged" to a looser tolerance says nothing (with
#: ``tol = 1e10`` every step would pass with 0 iterations)
MAX_NEWTON_TOL = 1e-3
#: the most Newton updates per step accepted (the paper's 20 converge in 2-3)
MAX_NEWTON_ITER = 1000

JacobianKind = Literal["exact", "finite-difference"]
LinearSolverKind = Literal["auto", "dense", "sparse"]
#: the accepted values of ``Newton.linear_solver``
LINEAR_SOLVERS = ("auto", "dense", "sparse")
#: ``linear_solver="auto"`` takes the structured (sparse) Newton direction from this many
#: unknowns per step on. Below it the dense LU is about as fast (the compiled step's
#: crossing is at 40-45 unknowns, benchmarks/bench_scaling.py, docs/performance.md) and
#: keeps the results of the earlier releases bit for bit: the paper's planar model has
#: 20 unknowns, the spatial one 49.
SPARSE_MIN_UNKNOWNS = 50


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

    # optional: ``residual_and_direction(z) -> (F(z), J(z)^-1 F(z))``, the Newton
    # direction from a structured (sparse) factorisation; a problem that has it (not
    # None) is asked for it by Newton(linear_solver="sparse" or "auto" on a large model)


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


class StepSolver(Protocol):
    """The protocol every step solver satisfies (see the module docstring)."""

    def solve(self, problem: StepProblem, z0: np.ndarray) -> StepReport: ...

    def to_dict(self) -> dict[str, Any]: ...


@dataclass(frozen=True, slots=True)
class Newton:
    """Newton-Raphson on the Backward-Euler residual, eq. (10): ``z <- z - J(z)^-1 F(z)``.

    Parameters
    ----------
    tol : float
        Convergence when the infinity norm of the residual ``F(z)`` is ``<= tol``.
        The residual rows are, in order: desired positions (m), desired
        velocities (m/s), servo-constraints (their output units) and geometric
        constraints (m^2 for distance constraints).
    max_iter : int
        Maximum number of Newton updates per control step; reaching it without
        convergence is status ``MAX_ITER`` (the controller raises
        :class:`~servoctc.ConvergenceError`).
    jacobian : {"exact", "finite-difference"}
        ``"exact"`` evaluates ``dF/dz`` by CasADi's algorithmic differentiation
        of the symbolic model; ``"finite-difference"`` uses forward differences
        of ``F`` as in the paper.
    fd_step : float
        Relative step of the forward differences: ``dz_j = fd_step * max(1, |z_j|)``.
    linear_solver : {"auto", "dense", "sparse"}
        How the Newton system ``J dz = F`` is solved (exact Jacobian only; the
        finite-difference Jacobian is always dense). ``"dense"``: a dense LU, as the
        earlier releases; ``"sparse"``: the structured step, the Newton direction
        generated from the model with the gains' pattern built in and CasADi's sparse
        QR on the Jacobian's structural pattern (the same residual, tolerance and
        iterates up to round-off; much cheaper to generate, compile and run for large
        models, see docs/performance.md); ``"auto"`` (default): ``"sparse"`` from
        :data:`SPARSE_MIN_UNKNOWNS` unknowns per step on, else ``"dense"``.

    ``NewtonOptions`` is the same class under its earlier name.
    """

    c_method: ClassVar[int] = 0
    label: ClassVar[str] = "Newton-Raphson"

    tol: float = 1e-10
    max_iter: int = 20
    jacobian: JacobianKind = "exact"
    fd_step: float = 1e-7
    linear_solver: LinearSolverKind = "auto"

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "tol", v.positive("NewtonOptions", "tol", self.tol, error=ConfigError)
        )
        if self.tol > MAX_NEWTON_TOL:
            raise ConfigError(
                f"NewtonOptions: tol={self.tol!r} is invalid; expected a number > 0 and "
                f"<= {MAX_NEWTON_TOL:g} (a looser tolerance makes convergence meaningless)"
            )
        object.__setattr__(
            self, "fd_step", v.positive("NewtonOptions", "fd_step", self.fd_step, error=ConfigError)
        )
        if self.fd_step > 1e-2:
            raise ConfigError(
                f"NewtonOptions: fd_step={self.fd_step!r} is invalid; expected a number > 0 "
                "and <= 0.01"
            )
        if (
            not isinstance(self.max_iter, int)
            or isinstance(self.max_iter, bool)
            or not 1 <= self.max_iter <= MAX_NEWTON_ITER
        ):
            raise ConfigError(
                f"NewtonOptions: max_iter={self.max_iter!r} is invalid; expected an integer "
                f"from 1 to {MAX_NEWTON_ITER}"
            )
        if self.jacobian not in ("exact", "finite-difference"):
            raise ConfigError(
                f"NewtonOptions: jacobian={self.jacobian!r} is invalid; "
                "expected 'exact' or 'finite-difference'"
            )
        if self.linear_solver not in LINEAR_SOLVERS:
            raise ConfigError(
                f"NewtonOptions: linear_solver={self.linear_solver!r} is invalid; "
                "expected 'auto', 'dense' or 'sparse'"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def exact(self) -> bool:
        return self.jacobian == "exact"

    def structured(self, nz: int) -> bool:
        """Whether a step of ``nz`` unknowns takes the structured (sparse) Newton
        direction: exact Jacobian and ``linear_solver`` "sparse", or "auto" with
        ``nz >= SPARSE_MIN_UNKNOWNS``."""
        if not self.exact or self.linear_solver == "dense":
            return False
        return self.linear_solver == "sparse" or nz >= SPARSE_MIN_UNKNOWNS

    def evaluations(self, iterations: Any, nz: int) -> tuple[Any, Any]:
        """Jacobian and residual evaluations of a solve that took ``iterations`` updates
        (elementwise for an array of iteration counts)."""
        if self.structured(nz):  # F at every iterate, the direction where not converged
            return iterations, iterations + 1
        if self.jacobian == "exact":
            return iterations + 1, iterations + 1
        return iterations, iterations + 1 + iterations * nz

    def fd_jacobian(self, problem: StepProblem, z: np.ndarray, F0: np.ndarray) -> np.ndarray:
        """Forward differences of ``F`` at ``z``, all ``nz`` columns in one evaluation."""
        dz = self.fd_step * np.maximum(1.0, np.abs(z))
        Fs = problem.residual_columns(z[:, None] + np.diag(dz))
        return (Fs - F0[:, None]) / dz

    def solve(self, problem: StepProblem, z0: np.ndarray) -> StepReport:
        z = np.asarray(z0, dtype=float)
        nres = njac = 0
        exact = self.exact
        direction = getattr(problem, "residual_and_direction", None)
        if direction is not None and not self.structured(z.size):
            direction = None
        res = res0 = float("nan")
        for it in range(self.max_iter + 1):
            if direction is not None:  # the direction only when it is needed
                F, J = problem.residual(z), None
            elif exact:
                F, J = problem.residual_and_jacobian(z)
                njac += 1
            else:
                F, J = problem.residual(z), None
            nres += 1
            res = float(np.max(np.abs(F))) if F.size else 0.0
            if it == 0:
                res0 = res
            if not np.isfinite(res):
                return StepReport(z, Status.NONFINITE, it, res, res0, njac, nres)
            if res <= self.tol:
                return StepReport(z, Status.OK, it, res, res0, njac, nres)
            if it == self.max_iter:
                break
            if direction is not None:
                _, dz = direction(z)
                njac += 1
                if not np.all(np.isfinite(dz)):  # the sparse QR met a zero pivot
                    return StepReport(z, Status.SINGULAR, it, res, res0, njac, nres)
                z = z - dz
                continue
            if J is None:
                J = self.fd_jacobian(problem, z, F.copy())
                njac += 1
                nres += z.size
            try:
                z = z - np.linalg.solve(J, F)
            except np.linalg.LinAlgError:
                return StepReport(z, Status.SINGULAR, it, res, res0, njac, nres)
        return StepReport(z, Status.MAX_ITER, self.max_iter, res, res0, njac, nres)


#: the earlier name of :class:`Newton` (same class; scenario files and results say "newton")
NewtonOptions = Newton
