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
    gravity off. ``Gravity.from_vector((g_x, g_z))`` is any direction: the acceleration's
    components, one per model axis (m/s^2; an imported MJCF's ``<option gravity>``, e.g.
    gymnasium's ``1e-5 0 -9.81``); then ``g`` is its magnitude and ``axis`` the axis of
    its largest component.
    """

    family: ClassVar[str] = "gravity"

    g: float = 9.81
    axis: str = "z"
    #: the acceleration vector (m/s^2, one component per model axis), or None: ``-g axis``
    components: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        g = v.finite("Gravity", "g", self.g)
        if g < 0:
            raise ModelError(
                f"Gravity: g={self.g!r} is invalid; expected >= 0 (it acts along -axis)"
            )
        object.__setattr__(self, "g", g)
        v.name("Gravity", "axis", self.axis)
        if self.components is not None:
            comps = self.components
            n = len(comps) if isinstance(comps, list | tuple) else 0
            vec = v.vector("Gravity", "components", comps, n if n in (2, 3) else 3)
            object.__setattr__(self, "components", tuple(vec))

    @classmethod
    def from_vector(cls, components: tuple[float, ...], axes: tuple[str, ...]) -> Gravity:
        """Gravity of the acceleration ``components`` (m/s^2) in the model's ``axes``."""
        vec = np.asarray(v.vector("Gravity", "components", components, len(axes)))
        k = int(np.argmax(np.abs(vec)))
        return cls(float(np.linalg.norm(vec)), axes[k], tuple(float(x) for x in vec))

    def vector(self, axes: tuple[str, ...]) -> np.ndarray:
        if self.components is not None:
            if len(self.components) != len(axes):
                raise ModelError(
                    f"Gravity: components={list(self.components)} has {len(self.components)} "
                    f"entries; expected one per model axis {axes}"
                )
            return np.array(self.components, dtype=float)
        if self.axis not in axes:
            raise ModelError(f"Gravity: axis={self.axis!r} is not one of the model's axes {axes}")
        gv = np.zeros(len(axes))
        gv[axes.index(self.axis)] = -self.g
        return gv

    def describe(self) -> dict:
        extra = {} if self.components is None else {"vector": list(self.components)}
        return {"g": self.g, "axis": self.axis, **extra}
