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

__all__ = ["Baumgarte", "Newton", "TrackingOptions"]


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


@dataclass(frozen=True, slots=True)
class TrackingOptions:
    """Weights of the time-varying LQR of the two-degree-of-freedom loop
    (:func:`servoctc.inversion.track`, docs/inversion.md): the stage cost
    ``xi^T Q xi + du^T R du`` with ``Q = diag(q_weight I, v_weight I)`` on the position
    and velocity deviations on the constraint manifold and ``R = r I`` on the inputs'
    deviations from the feedforward. A scenario file's ``[inversion]`` keys
    ``tracking_q_weight``, ``tracking_v_weight``, ``tracking_r``; defined here, below the
    scenario layer, so that a :class:`~servoctc.Scenario` carries them.

    Parameters
    ----------
    q_weight : float
        On the position deviations, in the coordinates' units^-2 (1/m^2, 1/rad^2).
    v_weight : float
        On the velocity deviations, in (s / the coordinates' units)^2 (s^2/m^2).
    r : float
        On each input, in the inputs' own units^-2 (1/N^2, 1/(N m)^2).
    """

    q_weight: float = 1.0
    v_weight: float = 1.0
    r: float = 1e-3

    def __post_init__(self) -> None:
        for key in ("q_weight", "v_weight", "r"):
            value = v.positive("TrackingOptions", key, getattr(self, key), error=ConfigError)
            object.__setattr__(self, key, value)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
