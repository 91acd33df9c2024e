r"""The coincidence of two points: a joint that closes a kinematic loop.

In natural coordinates a revolute joint between two bodies of a tree is a basic point they
share; a joint that closes a loop (a four-bar linkage's last joint) joins a point fixed on
one body to a point fixed on another (or on the ground)::

    phi = r_first(q) - r_second(q)        (dim rows, m)

Both points are declared points, body-local points or centres of mass, so ``phi`` is affine
in ``q`` and its Jacobian constant. MuJoCo's ``<equality><connect>`` is this constraint
(:mod:`servoctc.plants.mjcf_equality` imports it; the MJCF export writes it back as a
``connect`` between the two points' sites, which MuJoCo enforces softly).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca

from .._core import validate as v
from .._core.errors import ModelError
from .base import ConstraintElement, Kinematics
from .drawing import Drawable, Joint
from .schema import FileContext, FileEntry

__all__ = ["PointCoincidence"]


@dataclass(frozen=True, slots=True)
class PointCoincidence(ConstraintElement):
    """The points ``first`` and ``second`` coincide: ``phi = r_first - r_second`` (one row
    per axis, m). ``name`` defaults to ``"first=second"``."""

    first: str
    second: str
    name: str = ""

    def __post_init__(self) -> None:
        owner = f"PointCoincidence({self.first!r}, {self.second!r})"
        v.name(owner, "first", self.first)
        v.name(owner, "second", self.second)
        if self.first == self.second:
            raise ModelError(f"{owner}: the two points are the same; expected two distinct points")
        if not self.name:
            object.__setattr__(self, "name", f"{self.first}={self.second}")

    def expression(self, kin: Kinematics) -> ca.SX:
        return kin.position(self.first) - kin.position(self.second)

    def violation_m(self, kin: Kinematics) -> tuple[tuple[str, ca.SX], ...]:
        """The distance ``|r_first - r_second|`` (m), labelled with the constraint's name."""
        return ((self.name, ca.norm_2(kin.position(self.first) - kin.position(self.second))),)

    def describe(self) -> dict:
        return {
            "type": "PointCoincidence",
            "name": self.name,
            "first": self.first,
            "second": self.second,
        }

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """A joint's marker at ``first`` (``second`` coincides with it)."""
        d = description
        return (Joint(d["name"], "coincidence", d["first"], d["second"]),)

    def mjcf(self, ctx: Any) -> None:
        """MJCF export (:mod:`servoctc.plants.mjcf`): a ``connect`` equality between the
        sites of the two points (MuJoCo enforces it softly, with its ``solref`` and
        ``solimp``); two points of one MuJoCo body are refused (a rigid body's points
        coincide only where they are one point)."""
        body_a, body_b = ctx.body_of(self.first), ctx.body_of(self.second)
        if body_a == body_b:
            where = "the world" if body_a is None else f"body {body_a!r}"
            raise ctx.error(
                f"PointCoincidence {self.name!r}: {self.first!r} and {self.second!r} are "
                f"both fixed in {where}; a coincidence joins two bodies"
            )
        ctx.connect(self.name, self.first, self.second)

    class File(FileEntry):
        """``[constraints.NAME] type = "coincidence"``: ``first``, ``second`` (point
        references: declared points, ``<body>.<local point>``, ``<body>.C``)."""

        first: str
        second: str

        def element(self, ctx: FileContext) -> PointCoincidence:
            a, b = ctx.point("first", self.first), ctx.point("second", self.second)
            return ctx.make(PointCoincidence, a, b, name=ctx.name)

    #: model-file ``type`` tags (:mod:`servoctc.elements.schema`)
    file_types: ClassVar[dict[str, type[FileEntry]]] = {"coincidence": File}
