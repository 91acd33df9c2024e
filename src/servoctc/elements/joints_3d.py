r"""Joints between spatial rigid bodies: a revolute joint and a ball joint, in natural
coordinates.

A joint between two :class:`~servoctc.elements.RigidBody3D` (or a body and the ground) is,
the natural-coordinate way, a point and, for a revolute joint, an axis unit vector that the
two bodies share: geometric constraints generated in CasADi SX from the bodies' basic
coordinates (every body-fixed point and vector is linear in them, the constraints are
quadratic):

* the shared point: ``point`` (a point of ``body_a``) coincides with ``anchor`` (a point
  of ``body_b``, or a fixed point for the ground): three rows ``r_point - r_anchor``, none
  when the two are one point (a basic point both bodies share, or a fixed basic point of
  ``body_a`` on the ground: the coordinates are shared, no constraint is needed);
* the shared axis (:class:`RevoluteJoint3D`): the world axis of ``body_a``, ``w = R_a
  axis_a``, stays normal to two unit vectors ``n_1 = R_b reference_b`` and ``n_2 = R_b
  (axis_b x reference_b)`` of ``body_b`` (fixed ones for the ground): two rows ``w . n_1``,
  ``w . n_2``, so that ``w = R_b axis_b``.

A revolute joint leaves one relative freedom, its angle about the axis; a ball joint three.
The **joint angle** (:meth:`RevoluteJoint3D.angle`, what :class:`~servoctc.elements.JointAngle`,
:class:`~servoctc.elements.JointTorque`, :class:`~servoctc.elements.JointSpringDamper` and
:class:`~servoctc.elements.JointArmature` act on in a spatial model) is measured from the
bodies' reference vectors, normal to the axis::

                 w = R_a axis_a  (the joint axis; = R_b axis_b on the joint)
                 ^
                 |       e_a = R_a reference_a   (body_a's reference vector)
                 |      /
                 |     /   theta: right-handed about w (counter-clockwise seen
                 |    /           from the tip of w), zero where e_a = e_b
                 |   /
                 |  o-----------> e_b = R_b reference_b   (body_b's; fixed for the ground)
                 joint

        theta = atan2(w . (e_b x e_a), e_b . e_a) - offset      (wrapped to (-pi, pi])

smooth in ``q`` (an ``atan2`` of a triple and a dot product of vectors linear in ``q``),
its Jacobian from algorithmic differentiation. ``body_a`` is the child, ``body_b`` the
parent (None: the ground), as in MuJoCo, where a hinge's angle is positive about its axis
in the child's frame: the export writes the hinge with axis ``axis_a`` in ``body_a``'s
frame, ``qpos = theta``.

Each joint registers in the kinematic context (:attr:`~servoctc.elements.Kinematics.joints`)
so that the joint elements of ``(body_a, body_b)`` find it. The MJCF export
(:mod:`servoctc.plants.mjcf_tree`) makes ``body_a`` a child of ``body_b``'s MuJoCo body
(or of the world) on a ``hinge`` or ``ball`` joint at ``point`` (the joint's constraints
disappear into MuJoCo's joint).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from pydantic import Field

from .._core import validate as v
from .._core.errors import ModelError
from .base import ConstraintElement, Kinematics
from .drawing import Drawable, Joint
from .schema import FileContext, FileEntry, Number

__all__ = ["BallJoint3D", "PointJoint3D", "RevoluteJoint3D", "perpendicular", "spatial_joint"]


def perpendicular(axis: Any) -> tuple[float, float, float]:
    """A unit vector normal to ``axis``: the world axis least aligned with it, its
    component along ``axis`` removed (the default reference vector of a joint)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    p = e - (e @ a) * a
    return tuple(float(x) for x in p / np.linalg.norm(p))  # type: ignore[return-value]


def _unit(owner: str, key: str, value: Any) -> tuple[float, float, float]:
    x = np.array(v.vector(owner, key, value, 3))
    n = float(np.linalg.norm(x))
    if n == 0:
        raise ModelError(f"{owner}: {key}=(0, 0, 0) is invalid; expected a direction")
    return tuple(float(c) for c in x / n)  # type: ignore[return-value]


def _normal(owner: str, key: str, value: Any, axis: tuple[float, ...]) -> tuple[float, ...]:
    """``value`` with its component along ``axis`` removed, made a unit vector."""
    if value is None:
        return perpendicular(axis)
    r = np.array(_unit(owner, key, value))
    a = np.array(axis)
    p = r - (r @ a) * a
    if np.linalg.norm(p) < 1e-9:
        raise ModelError(
            f"{owner}: {key}={tuple(value)} is along the axis {tuple(axis)}; expected a "
            "direction normal to it"
        )
    return tuple(float(c) for c in p / np.linalg.norm(p))


def _spatial_body(kin: Kinematics, owner: str, body: str) -> Any:
    el = kin.bodies.get(body)
    if el is None or kin.dim != 3 or not callable(getattr(el, "rotation", None)):
        raise ModelError(
            f"{owner}: body={body!r} is not a spatial rigid body of the model (a spatial "
            f"joint needs RigidBody3D bodies); bodies: {sorted(kin.bodies)}"
        )
    return el


def _world(kin: Kinematics, owner: str, body: str | None, local: tuple[float, ...]) -> ca.SX:
    """World components of the body-fixed unit vector ``local`` (fixed for the ground)."""
    if body is None:
        return ca.SX(ca.DM(list(local)))
    return _spatial_body(kin, owner, body).direction(kin, local)


def check_bodies(owner: str, body_a: Any, body_b: Any) -> None:
    """``body_a`` and ``body_b`` (None: the ground) name two different bodies."""
    v.name(owner, "body_a", body_a)
    if body_b is not None:
        v.name(owner, "body_b", body_b)
        if body_b == body_a:
            raise ModelError(
                f"{owner}: body_a = body_b = {body_a!r}; expected two bodies (body_b=None: "
                "the ground)"
            )


@dataclass(frozen=True, slots=True)
class PointJoint3D:
    """What both spatial joints have (an abstract base, no element type of its own): the
    bodies ``body_a`` (child) and ``body_b`` (parent; None: the ground), the shared point
    (``point`` of ``body_a`` = ``anchor`` of ``body_b``), its registration in the
    kinematics, its rows, violation and drawing (module docstring). A mixin of the joints'
    dataclasses, before :class:`~servoctc.elements.ConstraintElement` in their bases."""

    name: str
    body_a: str
    body_b: str | None = None
    point: str = ""
    anchor: str = ""

    def _check(self) -> str:
        owner = f"{type(self).__name__} {self.name!r}"
        v.name(type(self).__name__, "name", self.name)
        check_bodies(owner, self.body_a, self.body_b)
        v.name(owner, "point", self.point)
        if not self.anchor:
            object.__setattr__(self, "anchor", self.point)
        v.name(owner, "anchor", self.anchor)
        return owner

    def register(self, kin: Kinematics) -> None:
        owner = f"{type(self).__name__} {self.name!r}"
        a = _spatial_body(kin, owner, self.body_a)
        if a.local_position(self.point) is None:
            raise ModelError(
                f"{owner}: point={self.point!r} is not a point of body {self.body_a!r}"
            )
        if self.body_b is not None:
            b = _spatial_body(kin, owner, self.body_b)
            if b.local_position(self.anchor) is None:
                raise ModelError(
                    f"{owner}: anchor={self.anchor!r} is not a point of body {self.body_b!r}"
                )
        elif kin.constant_matrix(kin.point_jacobian(self.anchor)).any():
            raise ModelError(
                f"{owner}: anchor={self.anchor!r} moves; a joint to the ground needs a fixed point"
            )
        key = (self.body_a, self.body_b)
        if key in kin.joints:
            raise ModelError(
                f"{owner}: bodies {key} are joined by {kin.joints[key].name!r} already"
            )
        kin.joints[key] = self

    def _point_rows(self, kin: Kinematics) -> list[ca.SX]:
        if self.point == self.anchor:
            return []
        return [kin.position(self.point) - kin.position(self.anchor)]

    def violation_m(self, kin: Kinematics) -> tuple[tuple[str, ca.SX], ...]:
        """The distance (m) of ``point`` from ``anchor`` (none when they are one point)."""
        if self.point == self.anchor:
            return ()
        d = kin.position(self.point) - kin.position(self.anchor)
        return ((f"{self.name}.point", ca.norm_2(d)),)

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """The joint's marker at its point (the anchor coincides with it), with the
        parent's link to it where the anchor is a local point of the parent
        (:func:`~servoctc.elements.drawing.model_drawables`)."""
        d = description
        role = "ball" if d["type"] == "BallJoint3D" else "revolute"
        return (Joint(d["name"], role, d["point"], d["anchor"], d["body_a"], d.get("body_b")),)


@dataclass(frozen=True, slots=True)
class RevoluteJoint3D(PointJoint3D, ConstraintElement):
    """A revolute joint (a hinge) of the spatial rigid body ``body_a`` on ``body_b`` (None:
    the ground) at ``point`` (a point of ``body_a``) = ``anchor`` (a point of ``body_b``
    or a fixed point; default ``point``: one shared point), about ``axis_a`` (components
    in ``body_a``'s local axes) = ``axis_b`` (in ``body_b``'s, or world components;
    default ``axis_a``). ``reference_a``, ``reference_b``: the vectors the angle is
    measured from (made normal to the axes; default :func:`perpendicular` of each axis);
    the angle is zero where their world directions agree (module docstring).

    Rows: ``r_point - r_anchor`` (3, none for a shared point), ``w . n_1``, ``w . n_2``.
    """

    axis_a: tuple[float, float, float] = (0.0, 0.0, 1.0)
    axis_b: tuple[float, float, float] | None = None
    reference_a: tuple[float, float, float] | None = None
    reference_b: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        owner = self._check()
        a = _unit(owner, "axis_a", self.axis_a)
        b = a if self.axis_b is None else _unit(owner, "axis_b", self.axis_b)
        object.__setattr__(self, "axis_a", a)
        object.__setattr__(self, "axis_b", b)
        object.__setattr__(self, "reference_a", _normal(owner, "reference_a", self.reference_a, a))
        object.__setattr__(self, "reference_b", _normal(owner, "reference_b", self.reference_b, b))

    def axis(self, kin: Kinematics) -> ca.SX:
        """The joint axis ``w = R_a axis_a`` (3 x 1 SX, world components)."""
        return _world(kin, f"RevoluteJoint3D {self.name!r}", self.body_a, self.axis_a)

    def expression(self, kin: Kinematics) -> ca.SX:
        owner = f"RevoluteJoint3D {self.name!r}"
        w = self.axis(kin)
        b = np.array(self.axis_b)
        n1 = np.array(self.reference_b)
        n2 = np.cross(b, n1)
        rows = self._point_rows(kin)
        rows += [ca.dot(w, _world(kin, owner, self.body_b, tuple(n))) for n in (n1, n2)]
        return ca.vertcat(*rows)

    def angle(self, kin: Kinematics, offset: float = 0.0) -> ca.SX:
        """``theta - offset`` (rad, 1 x 1 SX), wrapped to ``(-pi, pi]`` (module docstring)."""
        owner = f"RevoluteJoint3D {self.name!r}"
        w = self.axis(kin)
        ea = _world(kin, owner, self.body_a, self.reference_a)  # type: ignore[arg-type]
        eb = _world(kin, owner, self.body_b, self.reference_b)  # type: ignore[arg-type]
        s = ca.dot(w, ca.cross(eb, ea))
        c = ca.dot(eb, ea)
        co, so = float(np.cos(offset)), float(np.sin(offset))
        return ca.atan2(s * co - c * so, c * co + s * so)

    def describe(self) -> dict:
        return {
            "type": "RevoluteJoint3D",
            "name": self.name,
            "body_a": self.body_a,
            "body_b": self.body_b,
            "point": self.point,
            "anchor": self.anchor,
            "axis_a": list(self.axis_a),
            "axis_b": list(self.axis_b or ()),
            "reference_a": list(self.reference_a or ()),
            "reference_b": list(self.reference_b or ()),
        }

    def mjcf_joint(self) -> dict[str, Any]:
        """MJCF export: what :meth:`~servoctc.plants.mjcf_tree.BodyTree.spatial_child` needs
        (a ``hinge`` of axis ``axis_a`` at ``point``)."""
        return {**self.describe(), "kind": "hinge"}

    def mjcf(self, ctx: Any) -> None:
        """MJCF export: the joint became ``body_a``'s hinge in the tree of bodies
        (:meth:`servoctc.plants.mjcf_tree.BodyTree.spatial_child`), or it closes a loop,
        which is refused."""
        raise ctx.error(
            f"RevoluteJoint3D {self.name!r} of {self.body_a!r} on "
            f"{self.body_b or 'the ground'!r} is not a joint of the exported tree (a closed "
            "chain); MuJoCo could only approximate it by a soft equality constraint"
        )

    class File(FileEntry):
        """``[constraints.NAME] type = "revolute_joint"``: ``body_a``, ``body_b`` (absent:
        the ground), ``point``, ``anchor`` (default ``point``), ``axis_a``, ``axis_b``
        (default ``axis_a``), ``reference_a``, ``reference_b`` (default: normal to the
        axes)."""

        body_a: str
        body_b: str | None = None
        point: str
        anchor: str | None = None
        axis_a: list[Number] = Field(min_length=3, max_length=3)
        axis_b: list[Number] | None = None
        reference_a: list[Number] | None = None
        reference_b: list[Number] | None = None

        def element(self, ctx: FileContext) -> RevoluteJoint3D:
            def vec(key: str) -> tuple[float, ...] | None:
                val = getattr(self, key)
                return None if val is None else ctx.vector(key, val, 3)

            return ctx.make(
                RevoluteJoint3D,
                ctx.name,
                *_file_bodies(ctx, self.body_a, self.body_b),
                point=ctx.point("point", self.point),
                anchor="" if self.anchor is None else ctx.point("anchor", self.anchor),
                axis_a=vec("axis_a"),
                axis_b=vec("axis_b"),
                reference_a=vec("reference_a"),
                reference_b=vec("reference_b"),
            )

    file_types: ClassVar[dict[str, type[FileEntry]]] = {"revolute_joint": File}


@dataclass(frozen=True, slots=True)
class BallJoint3D(PointJoint3D, ConstraintElement):
    """A ball joint of the spatial rigid body ``body_a`` on ``body_b`` (None: the ground):
    ``point`` (of ``body_a``) = ``anchor`` (of ``body_b``, or a fixed point; default
    ``point``). Rows: ``r_point - r_anchor`` (3; none for one shared point, when the
    element only says that the bodies are joined there, for the MJCF export)."""

    def __post_init__(self) -> None:
        self._check()

    def expression(self, kin: Kinematics) -> ca.SX:
        rows = self._point_rows(kin)
        return ca.vertcat(*rows) if rows else ca.SX(0, 1)

    def describe(self) -> dict:
        return {
            "type": "BallJoint3D",
            "name": self.name,
            "body_a": self.body_a,
            "body_b": self.body_b,
            "point": self.point,
            "anchor": self.anchor,
        }

    def mjcf_joint(self) -> dict[str, Any]:
        """MJCF export: a ``ball`` joint at ``point`` (the child's frame is the parent's at
        the unit quaternion)."""
        return {**self.describe(), "kind": "ball", "axis_a": [0.0, 0.0, 1.0]}

    def mjcf(self, ctx: Any) -> None:
        """MJCF export: as :meth:`RevoluteJoint3D.mjcf` (a ``ball`` joint)."""
        raise ctx.error(
            f"BallJoint3D {self.name!r} of {self.body_a!r} on {self.body_b or 'the ground'!r} "
            "is not a joint of the exported tree (a closed chain)"
        )

    class File(FileEntry):
        """``[constraints.NAME] type = "ball_joint"``: ``body_a``, ``body_b`` (absent: the
        ground), ``point``, ``anchor`` (default ``point``)."""

        body_a: str
        body_b: str | None = None
        point: str
        anchor: str | None = None

        def element(self, ctx: FileContext) -> BallJoint3D:
            return ctx.make(
                BallJoint3D,
                ctx.name,
                *_file_bodies(ctx, self.body_a, self.body_b),
                point=ctx.point("point", self.point),
                anchor="" if self.anchor is None else ctx.point("anchor", self.anchor),
            )

    file_types: ClassVar[dict[str, type[FileEntry]]] = {"ball_joint": File}


def _file_bodies(ctx: FileContext, body_a: str, body_b: str | None) -> tuple[str, str | None]:
    if tuple(ctx.axes) != ("x", "y", "z"):
        raise ctx.fail(
            f"a spatial joint needs axes ['x', 'y', 'z'], the model has {list(ctx.axes)}"
        )
    ctx.body("body_a", body_a)
    if body_b is not None:
        ctx.body("body_b", body_b)
    return body_a, body_b


def spatial_joint(kin: Kinematics, owner: str, body_a: str, body_b: str | None) -> Any:
    """The revolute joint of ``body_a`` on ``body_b`` (None: the ground) registered in
    ``kin``, for the joint elements of a spatial model; a ModelError naming the joints
    there are otherwise."""
    j = kin.joints.get((body_a, body_b))
    if j is None or not callable(getattr(j, "angle", None)):
        where = "the ground" if body_b is None else repr(body_b)
        known = [
            f"{k[0]} on {k[1] or 'ground'}" for k, x in kin.joints.items() if hasattr(x, "angle")
        ]
        raise ModelError(
            f"{owner}: no revolute joint (RevoluteJoint3D) of body {body_a!r} on {where}; "
            f"the model's revolute joints: {known or 'none'} (body_a is the child)"
        )
    return j
