"""Geometric constraint elements ``phi(q) = 0``."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca

from .._core import validate as v
from .._core.errors import ModelError
from .base import ConstraintElement, Kinematics
from .drawing import Drawable, Segment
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

    def violation_m(self, kin: Kinematics) -> tuple[tuple[str, ca.SX], ...]:
        """The distance error ``|r_i - r_j| - L`` (m), labelled with the constraint's name."""
        d = kin.position(self.first) - kin.position(self.second)
        return ((self.name, ca.norm_2(d) - self.length),)

    def describe(self) -> dict:
        return {
            "type": "RigidDistance",
            "name": self.name,
            "first": self.first,
            "second": self.second,
            "length": self.length,
        }

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """A rod between the two points (left out where another segment joins them:
        :func:`~servoctc.elements.drawing.model_drawables`)."""
        d = description
        return (Segment(d["name"], "rod", d["first"], d["second"]),)

    def mjcf_rod(self) -> tuple[str, str, float]:
        """MJCF export (:mod:`servoctc.plants.mjcf`): the two points and the length of this
        distance, a rod that may become a pendulum's hinge (a point mass at one end)."""
        return self.first, self.second, self.length

    def mjcf(self, ctx: Any) -> None:
        """MJCF export: a distance between two points of one MuJoCo body is the body's own
        (checked against its geometry); between two bodies (a closed chain) it is
        refused."""
        body_a, body_b = ctx.body_of(self.first), ctx.body_of(self.second)
        if body_a is not None and body_a == body_b:
            d = ctx.distance(self.first, self.second)
            if abs(d - self.length) > 1e-9 * max(1.0, self.length):
                raise ctx.error(
                    f"RigidDistance {self.name!r}: length {self.length} m differs "
                    f"from the distance {d:.12g} m of the two points in body {body_a!r}"
                )
            return  # internal to one rigid body
        names = [("the world" if b is None else repr(b)) for b in (body_a, body_b)]
        raise ctx.error(
            f"RigidDistance {self.name!r} between {self.first!r} and {self.second!r} "
            f"joins two separate bodies ({names[0]}, {names[1]}) that do not form a tree "
            "joint; MuJoCo could only approximate it by a soft equality constraint"
        )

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

    The violation in metres (:meth:`violation_m`), one quantity per row: the three edge
    errors ``|r_b - r_a| - sqrt(d_ab)``; the unit vector's length error at the body's
    size, ``(|u| - 1) L`` with ``L`` the longest edge (how far a point at distance ``L``
    along ``u`` would be off); and the errors of the edges' components along ``u``,
    ``u.(r_k - r_0)/|u| - c_k``.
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

    def violation_m(self, kin: Kinematics) -> tuple[tuple[str, ca.SX], ...]:
        """Edge lengths, the unit vector's length and the edges' components along it, in
        metres (class docstring); labels like ``"SU.rigid |A2-A1|"``, ``"SU.rigid |e3|"``,
        ``"SU.rigid e3.(A2-A1)"``."""
        p0, p1, p2 = self.points
        r0, r1, r2 = (kin.position(p) for p in self.points)
        u = ca.vertcat(*(kin.coordinate(c) for c in self.vector))
        # the vector's name: its coordinates' common prefix ("e3" of e3x, e3y, e3z)
        same = itertools.takewhile(lambda cs: len(set(cs)) == 1, zip(*self.vector, strict=False))
        vec = "".join(cs[0] for cs in same).rstrip("_") or "u"
        d01, d02, d12, _, c1, c2 = self.values
        size = math.sqrt(max(d01, d02, d12))
        norm_u = ca.norm_2(u)
        return (
            (f"{self.name} |{p1}-{p0}|", ca.norm_2(r1 - r0) - math.sqrt(d01)),
            (f"{self.name} |{p2}-{p0}|", ca.norm_2(r2 - r0) - math.sqrt(d02)),
            (f"{self.name} |{p2}-{p1}|", ca.norm_2(r2 - r1) - math.sqrt(d12)),
            (f"{self.name} |{vec}|", (norm_u - 1.0) * size),
            (f"{self.name} {vec}.({p1}-{p0})", ca.dot(u, r1 - r0) / norm_u - c1),
            (f"{self.name} {vec}.({p2}-{p0})", ca.dot(u, r2 - r0) / norm_u - c2),
        )

    def describe(self) -> dict:
        return {
            "type": "NaturalConstraints3D",
            "name": self.name,
            "points": list(self.points),
            "vector": list(self.vector),
            "values": list(self.values),
        }
