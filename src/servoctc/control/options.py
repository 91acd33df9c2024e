"""Immutable option objects shared by the controller and the plant.

All options are frozen dataclasses: they are hashable, carry no mutable
defaults, reject unknown keywords (``TypeError`` from the generated
``__init__``) and validate their values at construction (``ModelError``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

from .._core import validate as v
from .._core.errors import ModelError

__all__ = ["Baumgarte", "NewtonOptions"]

JacobianKind = Literal["exact", "finite-difference"]


@dataclass(frozen=True, slots=True)
class NewtonOptions:
    """Options of the Newton-Raphson solve of the Backward-Euler residual, eq. (8).

    Parameters
    ----------
    tol : float
        Convergence when the infinity norm of the residual ``F(z)`` is ``<= tol``.
        The residual rows are, in order: desired positions (m), desired
        velocities (m/s), servo-constraints (their output units) and geometric
        constraints (m^2 for distance constraints).
    max_iter : int
        Maximum number of Newton updates per control step; reaching it without
        convergence raises :class:`~servoctc._core.errors.ConvergenceError`.
    jacobian : {"exact", "finite-difference"}
        ``"exact"`` evaluates ``dF/dz`` by CasADi's algorithmic differentiation
        of the symbolic model; ``"finite-difference"`` uses forward differences
        of ``F`` as in the paper.
    fd_step : float
        Relative step of the forward differences: ``dz_j = fd_step * max(1, |z_j|)``.
    """

    tol: float = 1e-10
    max_iter: int = 20
    jacobian: JacobianKind = "exact"
    fd_step: float = 1e-7

    def __post_init__(self) -> None:
        object.__setattr__(self, "tol", v.positive("NewtonOptions", "tol", self.tol))
        object.__setattr__(self, "fd_step", v.positive("NewtonOptions", "fd_step", self.fd_step))
        if (
            not isinstance(self.max_iter, int)
            or isinstance(self.max_iter, bool)
            or self.max_iter < 1
        ):
            raise ModelError(
                f"NewtonOptions: max_iter={self.max_iter!r} is invalid; expected an integer >= 1"
            )
        if self.jacobian not in ("exact", "finite-difference"):
            raise ModelError(
                f"NewtonOptions: jacobian={self.jacobian!r} is invalid; "
                "expected 'exact' or 'finite-difference'"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class Baumgarte:
    """Baumgarte stabilisation of the geometric constraints, eq. (15).

    The constraint row of the plant's KKT system is
    ``Phi_q qdd = -dPhi_q qdot - 2 alpha Phi_q qdot - beta**2 phi``,
    so that the violation obeys ``phi'' + 2 alpha phi' + beta**2 phi = 0``.
    Units: 1/s for both. The defaults are the paper's values.
    """

    alpha: float = 40.0
    beta: float = 60.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "alpha", v.non_negative("Baumgarte", "alpha", self.alpha))
        object.__setattr__(self, "beta", v.non_negative("Baumgarte", "beta", self.beta))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
