"""Immutable option objects of the controller and the plant.

All options are frozen dataclasses: they are hashable, carry no mutable defaults, reject
unknown keywords (``TypeError`` from the generated ``__init__``) and validate their values
at construction (:class:`~servoctc.ConfigError`). The controller's options are its step
solver's (:class:`servoctc.solvers.Newton`, here too).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from .._core import validate as v
from .._core.errors import ConfigError
from ..solvers import Newton

__all__ = ["Baumgarte", "Newton"]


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
        a = v.non_negative("Baumgarte", "alpha", self.alpha, error=ConfigError)
        b = v.non_negative("Baumgarte", "beta", self.beta, error=ConfigError)
        object.__setattr__(self, "alpha", a)
        object.__setattr__(self, "beta", b)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
