"""Uniform gravity field."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._core import validate as v
from .._core.errors import ModelError
from .registry import register_element


@register_element
@dataclass(frozen=True, slots=True)
class Gravity:
    """Uniform gravity of magnitude ``g`` (m/s^2) along ``-axis``.

    The default is 9.81 m/s^2 along ``-z`` (z up). ``Gravity(0.0)`` switches
    gravity off.
    """

    family: ClassVar[str] = "gravity"

    g: float = 9.81
    axis: str = "z"

    def __post_init__(self) -> None:
        g = v.finite("Gravity", "g", self.g)
        if g < 0:
            raise ModelError(
                f"Gravity: g={self.g!r} is invalid; expected >= 0 (it acts along -axis)"
            )
        object.__setattr__(self, "g", g)
        v.name("Gravity", "axis", self.axis)

    def vector(self, axes: tuple[str, ...]) -> np.ndarray:
        if self.axis not in axes:
            raise ModelError(f"Gravity: axis={self.axis!r} is not one of the model's axes {axes}")
        gv = np.zeros(len(axes))
        gv[axes.index(self.axis)] = -self.g
        return gv

    def describe(self) -> dict:
        return {"g": self.g, "axis": self.axis}
