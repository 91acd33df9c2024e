"""Geometric constraint elements ``phi(q) = 0``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import casadi as ca

from .._core import validate as v
from .._core.errors import ModelError
from .base import ConstraintElement, Kinematics
from .schema import FileContext, FileEntry, Number


@dataclass(frozen=True, slots=True)
class RigidDistance(ConstraintElement):
    """Constant distance ``L`` between two points::

        phi = (x_i - x_j)^2 + (z_i - z_j)^2 - L^2      (m^2)

    the form of the paper's eq. (11). ``name`` defaults to ``"|Pi-Pj|"``.
    """

    first: str
    second: str
    length: float
    name: str = ""

    def __post_init__(self) -> None:
        owner = f"RigidDistance({self.first!r}, {self.second!r})"
        v.name(owner, "first", self.first)
        v.name(owner, "second", self.second)
        if self.first == self.second:
            raise ModelError(f"{owner}: the two points are the same; expected two distinct points")
        object.__setattr__(self, "length", v.positive(owner, "length", self.length))
        if not self.name:
            object.__setattr__(self, "name", f"|{self.first}-{self.second}|")

    def expression(self, kin: Kinematics) -> ca.SX:
        d = kin.position(self.first) - kin.position(self.second)
        return ca.dot(d, d) - self.length**2

    def describe(self) -> dict:
        return {
            "type": "RigidDistance",
            "name": self.name,
            "first": self.first,
            "second": self.second,
            "length": self.length,
        }

    class File(FileEntry):
        """``[constraints.NAME] type = "distance"``: ``first``, ``second``, ``length``."""

        first: str
        second: str
        length: Number

        def element(self, ctx: FileContext) -> RigidDistance:
            a, b = ctx.point("first", self.first), ctx.point("second", self.second)
            length = ctx.positive("length", self.length, "a length > 0 (m)")
            return ctx.make(RigidDistance, a, b, length, name=ctx.name)

    #: model-file ``type`` tags (:mod:`servoctc.elements.schema`)
    file_types: ClassVar[dict[str, type[FileEntry]]] = {"distance": File}


@dataclass(frozen=True, slots=True)
class NaturalConstraints3D(ConstraintElement):
    """The six quadratic rigid-body constraints of three basic points and a unit vector
    (:class:`~servoctc.elements.RigidBody3D` adds them itself)::

        phi = [ |r1-r0|^2 - d01,  |r2-r0|^2 - d02,  |r2-r1|^2 - d12,     (m^2)
                u.u - 1,  u.(r1-r0) - c1,  u.(r2-r0) - c2 ]               (1, m)

    ``values = (d01, d02, d12, 1, c1, c2)``; ``vector`` names the three coordinates of ``u``.
    """

    name: str
    points: tuple[str, str, str]
    vector: tuple[str, str, str]
    values: tuple[float, ...]

    def expression(self, kin: Kinematics) -> ca.SX:
        r0, r1, r2 = (kin.position(p) for p in self.points)
        u = ca.vertcat(*(kin.coordinate(c) for c in self.vector))
        d1, d2, d3 = r1 - r0, r2 - r0, r2 - r1
        rows = (
            ca.dot(d1, d1),
            ca.dot(d2, d2),
            ca.dot(d3, d3),
            ca.dot(u, u),
            ca.dot(u, d1),
            ca.dot(u, d2),
        )
        return ca.vertcat(*(r - c for r, c in zip(rows, self.values, strict=True)))

    def describe(self) -> dict:
        return {
            "type": "NaturalConstraints3D",
            "name": self.name,
            "points": list(self.points),
            "vector": list(self.vector),
            "values": list(self.values),
        }
