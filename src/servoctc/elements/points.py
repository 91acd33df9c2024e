"""Points of the model, located by descriptor coordinates or fixed numbers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .._core import validate as v
from .._core.errors import ModelError
from .registry import register_element


@register_element
@dataclass(frozen=True, slots=True)
class Point:
    """A point whose position components are coordinates or fixed numbers.

    Each component is either the name of a descriptor coordinate or a fixed
    number (m). In the vertical plane (axes ``x``, ``z``, z up)::

        Point("P1", ("x1", 0.0))   # moves along the ceiling z = 0; only x1 is a coordinate
        Point("P2", ("x2", "z2"))  # free in the plane
        Point("A",  (0.0, 0.0))    # fixed (a pivot)

    A point carries no mass by itself; see :class:`~servoctc.elements.PointMass`.
    """

    family: ClassVar[str] = "point"

    name: str
    components: tuple[str | float, ...]

    def __post_init__(self) -> None:
        v.name("Point", "name", self.name)
        if "." in self.name:
            raise ModelError(
                f"Point {self.name!r}: name must not contain '.', which separates body "
                "and local point names"
            )
        comps = tuple(self.components) if isinstance(self.components, list | tuple) else None
        if comps is None or not comps:
            raise ModelError(
                f"Point {self.name!r}: components={self.components!r} is invalid; expected a "
                "tuple of coordinate names or numbers, one per axis"
            )
        out: list[str | float] = []
        for k, c in enumerate(comps):
            if isinstance(c, str):
                out.append(v.name(f"Point {self.name!r}", f"components[{k}]", c))
            else:
                out.append(v.finite(f"Point {self.name!r}", f"components[{k}]", c))
        object.__setattr__(self, "components", tuple(out))

    def describe(self) -> dict:
        return {"type": "Point", "name": self.name, "components": list(self.components)}
