"""Point masses: mass at a point of the model (see :mod:`servoctc.elements.rigid_body_2d`
and :mod:`servoctc.elements.rigid_body_3d` for rigid bodies in natural coordinates)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._core import validate as v
from .base import InertialElement, Kinematics
from .drawing import Drawable, Marker
from .schema import FileContext, FileEntry, Number

__all__ = ["PointMass"]


@dataclass(frozen=True, slots=True)
class PointMass(InertialElement):
    """A particle of mass ``mass`` (kg) located at point ``point``.

    Only the point's coordinate components carry its inertia and weight: a
    point ``("x1", 0.0)`` gives ``M[x1, x1] += m`` and no gravity force (its
    vertical position is fixed, the ceiling takes the weight).
    """

    name: str
    point: str
    mass: float

    def __post_init__(self) -> None:
        v.name("PointMass", "name", self.name)
        v.name(f"PointMass {self.name!r}", "point", self.point)
        object.__setattr__(self, "mass", v.positive(f"PointMass {self.name!r}", "mass", self.mass))

    def _E(self, kin: Kinematics) -> np.ndarray:
        return kin.selection(self.point)

    def mass_matrix(self, kin: Kinematics) -> np.ndarray:
        E = self._E(kin)
        return self.mass * E.T @ E

    def gravity_force(self, kin: Kinematics, g_vec: np.ndarray) -> np.ndarray:
        return self._E(kin).T @ (self.mass * g_vec)

    def mass_pattern(self, kin: Kinematics) -> np.ndarray:
        """``m E^T E``: each axis on its own."""
        E = self._E(kin)
        return (np.abs(E.T) @ np.abs(E)) != 0

    def describe(self) -> dict:
        return {"type": "PointMass", "name": self.name, "point": self.point, "mass": self.mass}

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """A marker at its point, sized by its mass."""
        d = description
        return (Marker(d["name"], "mass", d["point"], size=float(d["mass"])),)

    #: MJCF export (:mod:`servoctc.plants.mjcf`): placed after the rigid bodies
    mjcf_stage: ClassVar[int] = 2

    def mjcf_place(self, ctx: Any, *, root: bool) -> bool:
        """MJCF export: join the MuJoCo body that carries its point (a fixed point: no
        dynamics), else hang as a pendulum's bob at the end of a rod from a placed point;
        as a new ``root``, a body on one slide joint per coordinate of its point."""
        owner = f"PointMass {self.name!r}"
        if root:
            ctx.point_body(owner, self.name, self.point, self.mass)
            return True
        return ctx.merge_mass(self.point, self.mass) or ctx.bob(
            owner, self.name, self.point, self.mass
        )

    def mjcf_root_cost(self, ctx: Any) -> int:
        """MJCF export: as a new root, the one with the fewest slide joints first."""
        return ctx.free_coordinates(self.point)

    class File(FileEntry):
        """``[point_masses.NAME]``: ``point`` (a declared point), ``mass``."""

        point: str
        mass: Number

        def element(self, ctx: FileContext) -> PointMass:
            pt = ctx.point("point", self.point, declared=True)
            return ctx.make(
                PointMass, ctx.name, pt, ctx.positive("mass", self.mass, "a mass > 0 (kg)")
            )

    #: the model-file table of its entries (:mod:`servoctc.elements.schema`)
    file_section: ClassVar[str] = "point_masses"
