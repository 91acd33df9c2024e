"""Task outputs ``g(q)``: the left sides of the servo-constraints ``g(q) - p(t) = 0``."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca
from pydantic import Field

from .._core import validate as v
from .._core.errors import ModelError
from .base import Kinematics, OutputElement
from .schema import FileContext, FileEntry, Number


@dataclass(frozen=True, slots=True)
class LinearOutput(OutputElement):
    """``g = offset + sum_k c_k * quantity_k``.

    Each key of ``terms`` is a coordinate (``"x1"``) or a point component
    (``"P2.z"``, ``"SU.O.x"``); the values are the coefficients. The paper's
    outputs eq. (12) are all of this form, e.g. the connector elevation
    ``z2 - (z3 + z4)/2`` is ``LinearOutput("h_CC", {"z2": 1, "SU.O.z": -1})``
    because ``O`` lies midway between P3 and P4.
    """

    name: str
    terms: Mapping[str, float]
    offset: float = 0.0
    #: natural coordinates and point components are lengths
    unit: str = "m"

    def __post_init__(self) -> None:
        v.name("LinearOutput", "name", self.name)
        owner = f"LinearOutput {self.name!r}"
        if not isinstance(self.terms, Mapping) or not self.terms:
            raise ModelError(
                f"{owner}: terms={self.terms!r} is invalid; expected a non-empty mapping "
                "quantity -> coefficient"
            )
        terms = {
            v.name(owner, "terms key", k): v.finite(owner, f"terms[{k!r}]", c)
            for k, c in self.terms.items()
        }
        object.__setattr__(self, "terms", tuple(terms.items()))
        object.__setattr__(self, "offset", v.finite(owner, "offset", self.offset))

    def expression(self, kin: Kinematics) -> ca.SX:
        expr = ca.SX(self.offset)
        for ref, c in self.terms:  # type: ignore[misc]
            expr = expr + c * kin.quantity(ref)
        return expr

    def describe(self) -> dict:
        return {
            "type": "LinearOutput",
            "name": self.name,
            "terms": dict(self.terms),  # type: ignore[arg-type]
            "offset": self.offset,
            "unit": self.unit,
        }

    class TermsFile(FileEntry):
        """Model files: the four tags below, each a ``terms`` mapping and an ``offset``."""

        def element(self, ctx: FileContext) -> LinearOutput:
            terms, offset = self.terms_of(ctx)
            return ctx.make(LinearOutput, ctx.name, terms, offset=offset)

        def terms_of(self, ctx: FileContext) -> tuple[dict[str, float], float]:
            raise NotImplementedError

    class CoordinateFile(TermsFile):
        """``type = "coordinate"``: ``g = coordinate``."""

        coordinate: str

        def terms_of(self, ctx: FileContext) -> tuple[dict[str, float], float]:
            return {ctx.coordinate("coordinate", self.coordinate): 1.0}, 0.0

    class ComponentFile(TermsFile):
        """``type = "component"``: ``g = point.axis``."""

        point: str
        axis: str

        def terms_of(self, ctx: FileContext) -> tuple[dict[str, float], float]:
            pt = ctx.point("point", self.point)
            return {f"{pt}.{ctx.axis('axis', self.axis)}": 1.0}, 0.0

    class DifferenceFile(TermsFile):
        """``type = "difference"``: ``g = first.axis - second.axis``."""

        first: str
        second: str
        axis: str

        def terms_of(self, ctx: FileContext) -> tuple[dict[str, float], float]:
            a, b = ctx.point("first", self.first), ctx.point("second", self.second)
            ax = ctx.axis("axis", self.axis)
            if a == b:
                raise ctx.fail(f"first = second = {a!r}; the difference is identically 0")
            return {f"{a}.{ax}": 1.0, f"{b}.{ax}": -1.0}, 0.0

    class LinearFile(TermsFile):
        """``type = "linear"``: ``terms = { quantity = coefficient }``, ``offset``."""

        terms: dict[str, Number] = Field(min_length=1)
        offset: Number = 0.0

        def terms_of(self, ctx: FileContext) -> tuple[dict[str, float], float]:
            terms = {
                ctx.quantity(f"terms.{q}", q): ctx.number(f"terms.{q}", c)
                for q, c in self.terms.items()
            }
            return terms, ctx.number("offset", self.offset)

    #: model-file ``type`` tags (:mod:`servoctc.elements.schema`)
    file_types: ClassVar[dict[str, type[FileEntry]]] = {
        "coordinate": CoordinateFile,
        "component": ComponentFile,
        "difference": DifferenceFile,
        "linear": LinearFile,
    }


def Coordinate(coordinate: str, name: str = "") -> LinearOutput:
    """The output ``g = q_coordinate``."""
    return LinearOutput(name or coordinate, {coordinate: 1.0})


@dataclass(frozen=True, slots=True)
class FunctionOutput(OutputElement):
    """A general output given by a function of the kinematic context.

    ``function(kin)`` must return a scalar CasADi SX built from
    ``kin.coordinate(name)``, ``kin.position(point)`` or ``kin.quantity(ref)``.
    For example the angle of the line A -> B from the x axis, in rad::

        def angle(kin):
            d = kin.position("B") - kin.position("A")
            return ca.atan2(d[1], d[0])

        FunctionOutput("theta", angle, "angle of A->B", unit="rad")
    """

    name: str
    function: Callable[[Kinematics], ca.SX] = field(compare=False)
    description: str = ""
    unit: str = ""

    def __post_init__(self) -> None:
        v.name("FunctionOutput", "name", self.name)
        if not callable(self.function):
            raise ModelError(f"FunctionOutput {self.name!r}: function must be callable")

    def expression(self, kin: Kinematics) -> ca.SX:
        expr = self.function(kin)
        if not isinstance(expr, ca.SX) or expr.numel() != 1:
            raise ModelError(
                f"FunctionOutput {self.name!r}: function returned {type(expr).__name__}; "
                "expected a scalar casadi.SX expression"
            )
        return expr

    def describe(self) -> dict:
        return {
            "type": "FunctionOutput",
            "name": self.name,
            "description": self.description or repr(self.function),
            "unit": self.unit,
        }

    class File(FileEntry):
        """``[outputs.NAME] type = "angle"``: the angle of the line ``first -> second`` from
        the first axis, rad (a planar model): a FunctionOutput of :class:`LineAngle`."""

        first: str
        second: str

        def element(self, ctx: FileContext) -> FunctionOutput:
            if len(ctx.axes) != 2:
                raise ctx.fail("an angle output needs a planar model (two axes)")
            a, b = ctx.point("first", self.first), ctx.point("second", self.second)
            if a == b:
                raise ctx.fail(f"first = second = {a!r}; the angle is undefined")
            what = f"angle of {a} -> {b} from the {ctx.axes[0]} axis (atan2)"
            return ctx.make(FunctionOutput, ctx.name, LineAngle(a, b), what, unit="rad")

    #: model-file ``type`` tags (:mod:`servoctc.elements.schema`)
    file_types: ClassVar[dict[str, type[FileEntry]]] = {"angle": File}


@dataclass(frozen=True)
class LineAngle:
    """``atan2`` of the line ``first -> second`` (rad, from the first axis towards the
    second), the function of a model file's ``angle`` output."""

    first: str
    second: str

    def __call__(self, kin: Kinematics) -> ca.SX:
        d = kin.position(self.second) - kin.position(self.first)
        return ca.atan2(d[1], d[0])


@dataclass(frozen=True, slots=True)
class BodyAxisComponent(OutputElement):
    """A world component of a body-fixed unit vector: ``g = (R d)_axis`` (dimensionless).

    ``d`` is ``local_direction`` (normalised here) in the body's local axes and ``R`` the
    body's rotation (linear in the natural coordinates of a
    :class:`~servoctc.elements.RigidBody3D`; the planar body's ``direction``). The level
    plate of the spatial ACROBOTER is ``BodyAxisComponent("tilt_x", "SU", (0, 0, 1), "x")
    = 0`` and the same about ``y``: ``e3 . x = e3 . y = 0``.
    """

    name: str
    body: str
    local_direction: tuple[float, ...]
    axis: str
    unit: str = "1"

    def __post_init__(self) -> None:
        v.name("BodyAxisComponent", "name", self.name)
        owner = f"BodyAxisComponent {self.name!r}"
        v.name(owner, "body", self.body)
        v.name(owner, "axis", self.axis)
        d = self.local_direction
        n = len(d) if isinstance(d, list | tuple) else 3
        vec = v.vector(owner, "local_direction", d, 2 if n == 2 else 3)
        norm = sum(x * x for x in vec) ** 0.5
        if norm == 0:
            raise ModelError(f"{owner}: local_direction={vec} is invalid; expected a direction")
        object.__setattr__(self, "local_direction", tuple(x / norm for x in vec))

    def expression(self, kin: Kinematics) -> ca.SX:
        if self.body not in kin.bodies:
            raise ModelError(
                f"BodyAxisComponent {self.name!r}: body={self.body!r} is not a rigid body of the "
                f"model; bodies: {sorted(kin.bodies)}"
            )
        if self.axis not in kin.axes:
            raise ModelError(
                f"BodyAxisComponent {self.name!r}: axis={self.axis!r} is not one of the model's "
                f"axes {list(kin.axes)}"
            )
        d = kin.bodies[self.body].direction(kin, self.local_direction)
        return d[kin.axes.index(self.axis)]

    def describe(self) -> dict:
        return {
            "type": "BodyAxisComponent",
            "name": self.name,
            "body": self.body,
            "local_direction": list(self.local_direction),
            "axis": self.axis,
            "unit": self.unit,
        }

    class File(FileEntry):
        """``[outputs.NAME] type = "axis_component"``: ``body``, ``direction`` (local),
        ``axis``."""

        body: str
        direction: list[Number]
        axis: str

        def element(self, ctx: FileContext) -> BodyAxisComponent:
            ctx.body("body", self.body)
            d = ctx.vector("direction", self.direction, len(ctx.axes))
            return ctx.make(BodyAxisComponent, ctx.name, self.body, d, ctx.axis("axis", self.axis))

    #: model-file ``type`` tags (:mod:`servoctc.elements.schema`)
    file_types: ClassVar[dict[str, type[FileEntry]]] = {"axis_component": File}


@dataclass(frozen=True, slots=True)
class BodyYaw(OutputElement):
    """The yaw of a spatial body (rad): the angle of its first local axis ``e1`` about the
    world ``z`` axis, measured from ``x``, ``g = atan2(e1 . y, e1 . x)`` (positive
    counter-clockwise seen from above)::

              y
              ^    e1 (projected on the x-y plane)
              |   /
              |  /  psi
              | /
              +------> x

    Defined while ``e1`` is not vertical; the value lies in (-pi, pi].
    """

    name: str
    body: str
    unit: str = "rad"

    def __post_init__(self) -> None:
        v.name("BodyYaw", "name", self.name)
        v.name(f"BodyYaw {self.name!r}", "body", self.body)

    def expression(self, kin: Kinematics) -> ca.SX:
        body = kin.bodies.get(self.body)
        if body is None or kin.axes != ("x", "y", "z"):
            raise ModelError(
                f"BodyYaw {self.name!r}: body={self.body!r} must be a spatial rigid body of a "
                f"model with axes ('x', 'y', 'z'); bodies: {sorted(kin.bodies)}, axes "
                f"{list(kin.axes)}"
            )
        e1 = body.direction(kin, (1.0, 0.0, 0.0))
        return ca.atan2(e1[1], e1[0])

    def describe(self) -> dict:
        return {"type": "BodyYaw", "name": self.name, "body": self.body, "unit": self.unit}

    class File(FileEntry):
        """``[outputs.NAME] type = "yaw"``: ``body`` (a spatial body)."""

        body: str

        def element(self, ctx: FileContext) -> BodyYaw:
            ctx.body("body", self.body)
            if len(ctx.axes) != 3:
                raise ctx.fail(f"{self.body!r}: a yaw needs a spatial body", "body")
            return ctx.make(BodyYaw, ctx.name, self.body)

    #: model-file ``type`` tags (:mod:`servoctc.elements.schema`)
    file_types: ClassVar[dict[str, type[FileEntry]]] = {"yaw": File}
