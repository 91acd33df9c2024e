r"""Newton-Raphson, the paper's step solver (eq. 10), and its scenario-file table ``[newton]``.

``z <- z - J(z)^-1 F(z)`` on the Backward-Euler residual of eq. (8), with the exact (AD)
or the finite-difference Jacobian, and a dense LU or the structured (sparse) Newton
direction of a large model. The step solver protocol and its contract are in
:mod:`servoctc.solvers.base`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from .._core import validate as v
from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError
from .._core.schema import Positive, StrictSpec
from .._core.status import Status
from .base import FileTable, StepLayout, StepProblem, StepReport, TableContext

__all__ = [
    "LINEAR_SOLVERS",
    "MAX_NEWTON_ITER",
    "MAX_NEWTON_TOL",
    "SPARSE_MIN_UNKNOWNS",
    "Newton",
    "NewtonSpec",
]

#: the loosest Newton tolerance accepted: the residual rows are positions (m), velocities
#: (m/s) and constraints; a step "converged" to a looser tolerance says nothing (with
#: ``tol = 1e10`` every step would pass with 0 iterations)
MAX_NEWTON_TOL = 1e-3
#: the most Newton updates per step accepted (the paper's 20 converge in 2-3)
MAX_NEWTON_ITER = int(WORK_BOUNDS["newton.max_iter"].high)
#: the file schema of ``max_iter`` (``[newton]``)
_MaxIter = WORK_BOUNDS["newton.max_iter"].schema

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


class NewtonSpec(StrictSpec):
    """``[newton]``: see :class:`~servoctc.solvers.Newton` (the bounded solver reads its
    ``tol`` and ``max_iter`` too)."""

    tol: Positive = 1e-10
    max_iter: _MaxIter = 20
    jacobian: Literal["exact", "finite-difference"] = "exact"
    fd_step: Positive = 1e-7
    linear_solver: Literal["auto", "dense", "sparse"] = "auto"
    #: left out (None) means 0, and a file written back leaves it out too
    min_iter: Annotated[int, Field(ge=0)] | None = None


@dataclass(frozen=True, slots=True)
class Newton:
    """Newton-Raphson on the Backward-Euler residual, eq. (10): ``z <- z - J(z)^-1 F(z)``.

    A scenario file gives these options in its ``[newton]`` table (:class:`NewtonSpec`).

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
    min_iter : int
        The fewest Newton updates per control step (``0 <= min_iter <= max_iter``). With
        ``0`` (default, the paper's) a warm start that meets ``tol`` is returned as it is.
        On a task of high index (``r + 1 >= 7``: a residual ``delta`` of the step reaches
        the inputs as about ``2^r delta / h^r``) that acceptance costs the inputs up to
        ``2^r tol / h^r``: 6 N at ``tol = 1e-10``, ``h = 0.01`` s and index 7. With ``1``
        every step takes a Newton update, which brings the residual to round-off, so that
        the default tolerance serves any index (docs/inversion.md, "High-index tasks").
    """

    name: ClassVar[str] = "newton"
    label: ClassVar[str] = "Newton-Raphson"
    options_table: ClassVar[str] = "newton"
    needs_square_step: ClassVar[bool] = True
    supports_redundant: ClassVar[bool] = False
    supports_bounds: ClassVar[bool] = False
    reports_active_set: ClassVar[bool] = False
    c_method: ClassVar[int] = 0
    file_tables: ClassVar[Mapping[str, FileTable]] = {"newton": FileTable(NewtonSpec, NewtonSpec)}

    tol: float = 1e-10
    max_iter: int = 20
    jacobian: JacobianKind = "exact"
    fd_step: float = 1e-7
    linear_solver: LinearSolverKind = "auto"
    min_iter: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "tol", v.positive("Newton", "tol", self.tol, error=ConfigError))
        if self.tol > MAX_NEWTON_TOL:
            raise ConfigError(
                f"Newton: tol={self.tol!r} is invalid; expected a number > 0 and "
                f"<= {MAX_NEWTON_TOL:g} (a looser tolerance makes convergence meaningless)"
            )
        object.__setattr__(
            self, "fd_step", v.positive("Newton", "fd_step", self.fd_step, error=ConfigError)
        )
        if self.fd_step > 1e-2:
            raise ConfigError(
                f"Newton: fd_step={self.fd_step!r} is invalid; expected a number > 0 and <= 0.01"
            )
        if (
            not isinstance(self.max_iter, int)
            or isinstance(self.max_iter, bool)
            or not 1 <= self.max_iter <= MAX_NEWTON_ITER
        ):
            raise ConfigError(
                f"Newton: max_iter={self.max_iter!r} is invalid; expected an integer "
                f"from 1 to {MAX_NEWTON_ITER}"
            )
        if (
            not isinstance(self.min_iter, int)
            or isinstance(self.min_iter, bool)
            or not 0 <= self.min_iter <= self.max_iter
        ):
            raise ConfigError(
                f"Newton: min_iter={self.min_iter!r} is invalid; expected an integer from 0 "
                f"to max_iter = {self.max_iter}"
            )
        if self.jacobian not in ("exact", "finite-difference"):
            raise ConfigError(
                f"Newton: jacobian={self.jacobian!r} is invalid; "
                "expected 'exact' or 'finite-difference'"
            )
        if self.linear_solver not in LINEAR_SOLVERS:
            raise ConfigError(
                f"Newton: linear_solver={self.linear_solver!r} is invalid; "
                "expected 'auto', 'dense' or 'sparse'"
            )

    def to_dict(self) -> dict[str, Any]:
        """The options; ``min_iter`` only when it is not 0 (the records of the earlier
        releases stay as they were)."""
        d = asdict(self)
        if not self.min_iter:
            del d["min_iter"]
        return d

    def record(self) -> dict[str, dict[str, Any]]:
        """``{"newton": to_dict()}``: a scenario's record names Newton's options by its
        table."""
        return {"newton": self.to_dict()}

    @classmethod
    def from_tables(cls, tables: Mapping[str, Any], context: TableContext) -> Newton:
        """The Newton of a scenario file's ``[newton]`` table (validated here:
        :class:`~servoctc.ConfigError` for a value the schema lets through, such as a
        ``tol`` above :data:`MAX_NEWTON_TOL`)."""
        return cls(**tables[cls.options_table].model_dump(exclude_none=True))

    def for_controller(
        self, h: float, layout: StepLayout, redundant: tuple[str, ...] = ()
    ) -> Newton:
        """Itself: Newton needs nothing of the controller."""
        return self

    def report_spec(self) -> None:
        """Nothing beyond the counters."""
        return None

    def infeasible_cause(self, problem: StepProblem, z0: np.ndarray) -> None:
        """Never: Newton has no bounds (no step is ``INFEASIBLE``)."""
        return None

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
            if res <= self.tol and it >= self.min_iter:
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
