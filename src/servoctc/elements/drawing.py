r"""How elements are drawn: drawables, computed from an element's description alone.

Figures, animations and the HTML report's player draw a run from its model
*description* (``Model.describe()``, as ``result.json`` records it), not from element
instances. Each element class says what it looks like with a classmethod
``drawables(description) -> tuple[Drawable, ...]`` of its own ``describe()`` dict; the
renderers (:mod:`servoctc.output.plotting`, :mod:`servoctc.output.scene` and the
animation, the report's player) iterate :func:`model_drawables` and draw each drawable
by its kind and role, never by element type. Nothing here imports a plotting library.

Kinds (points are point references by name, as the model's, see
:mod:`servoctc.elements.base`)::

    Segment(a, b)          a o-----------o b      a straight line between two points
    Polygon(points)         o-----o               the closed outline of several points
                             \   /
                              \ /
                               o
    Marker(point, size)         o                 a symbol at a point
    Arrow(input, direction)     o---->            the force of an input (N) at a point
    Joint(point | bodies)       (o)               a joint's marker (declared by an element)
    JointSite(point, parent)  p ----(o)           where a joint is drawn (model_drawables)

Roles (how it looks; every renderer styles every role of :data:`ROLES`):

* segments: ``"cable"`` (a tension input: coloured by the value of its ``input``),
  ``"rope"`` (a rope of fixed or driven length, not an input), ``"spring"`` (a
  spring-damper), ``"rod"`` (a rigid distance between two points), ``"body"`` (a planar
  rigid body's bar);
* polygons: ``"body"`` (a spatial rigid body's outline of its basic points);
* markers: ``"com"`` (a rigid body's centre of mass; ``size`` its mass, kg), ``"mass"`` (a
  point mass; ``size`` its mass, kg);
* arrows: ``"thrust"`` (along a body-fixed direction, :class:`BodyDirection`),
  ``"drive"`` (along a coordinate's axis, :class:`CoordinateDirection`), ``"force"``
  (along a fixed world direction, :class:`WorldDirection`).

* joints (:class:`Joint`, what an element declares): ``"revolute"``, ``"ball"``,
  ``"coincidence"`` (a joint itself, at its ``point``), ``"torque"``, ``"spring"``,
  ``"damper"`` (what acts on the joint of ``body_a`` on ``body_b``: it is found by the
  bodies).

Every drawable names the ``element`` it belongs to (the element's name): the renderers
group a body's bar and its centre of mass by it.

**Joints.** :func:`model_drawables` turns the declared joints into one :class:`JointSite`
per joint point, what the renderers draw: a small circle (planar, or a revolute joint) or a
sphere (a ball joint) at the point, filled in the torque's colour where a
:class:`~servoctc.elements.JointTorque` drives it, with a spiral around it for a torsion
spring (a ring for a damper alone), and the **parent's link** to it: a line from the
parent body's first basic point (its frame origin) to the joint, where the joint sits at a
body-local point ``"<body>.<point>"`` that the body's own bar or outline does not reach (a
second branch of a tree). In natural coordinates a point that two rigid bodies share, or
a fixed point of a rigid body, is a joint without an element of its own: it is drawn as
one (revolute in the plane, a ball in space), and an element's torque or spring is found
at it by the bodies. A joint is found without asking any element's type: by the bodies'
drawn points and the points' description (a point all of whose components are numbers is
fixed).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from .._core.errors import ModelError
from .registry import ELEMENT_TYPES

__all__ = [
    "ROLES",
    "Arrow",
    "BodyDirection",
    "CoordinateDirection",
    "Drawable",
    "Joint",
    "JointSite",
    "Marker",
    "Polygon",
    "Segment",
    "WorldDirection",
    "model_drawables",
]

#: the roles of each kind of drawable (the renderers style each one)
ROLES: dict[str, tuple[str, ...]] = {
    "segment": ("cable", "rope", "spring", "rod", "body"),
    "polygon": ("body",),
    "marker": ("com", "mass"),
    "arrow": ("thrust", "drive", "force"),
    "joint": ("revolute", "ball", "coincidence", "torque", "spring", "damper"),
}
#: the roles of :class:`Joint` that are joints themselves (the others act on a joint)
JOINT_KINDS = ("revolute", "ball", "coincidence")

#: the sections of a model description that hold element descriptions, in drawing order
#: (what is drawn later is drawn over what is drawn earlier)
SECTIONS = ("points", "actuators", "forces", "constraints", "bodies", "outputs")


def _check_role(kind: str, element: str, role: str) -> None:
    if role not in ROLES[kind]:
        raise ModelError(
            f"{kind} of element {element!r}: role={role!r} is not a {kind} role; expected "
            f"one of {', '.join(ROLES[kind])}"
        )


@dataclass(frozen=True, slots=True)
class Segment:
    """A straight line between the points ``a`` and ``b``; a ``"cable"`` segment is
    coloured by the value of its ``input`` (the cable's tension, N)."""

    kind: ClassVar[str] = "segment"

    element: str
    role: str
    a: str
    b: str
    input: str | None = None

    def __post_init__(self) -> None:
        _check_role(self.kind, self.element, self.role)
        if self.role == "cable" and not self.input:
            raise ModelError(
                f"segment of element {self.element!r}: a 'cable' segment needs the input "
                "whose value (the tension) colours it"
            )


@dataclass(frozen=True, slots=True)
class Polygon:
    """The closed outline of ``points`` (three or more point references)."""

    kind: ClassVar[str] = "polygon"

    element: str
    role: str
    points: tuple[str, ...]

    def __post_init__(self) -> None:
        _check_role(self.kind, self.element, self.role)
        object.__setattr__(self, "points", tuple(self.points))


@dataclass(frozen=True, slots=True)
class Marker:
    """A symbol at ``point``; ``size`` is the mass it stands for (kg), or None."""

    kind: ClassVar[str] = "marker"

    element: str
    role: str
    point: str
    size: float | None = None

    def __post_init__(self) -> None:
        _check_role(self.kind, self.element, self.role)


@dataclass(frozen=True, slots=True)
class BodyDirection:
    """A body-fixed direction: the unit vector ``local`` in the local axes of the rigid
    body ``body``. The body's element class turns it into world components per frame
    (its classmethod ``drawn_direction(description, local, points, rotation)``)."""

    body: str
    local: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class CoordinateDirection:
    """The positive direction of a coordinate: the world axis along which the first
    declared point that has ``coordinate`` among its components moves with it."""

    coordinate: str


@dataclass(frozen=True, slots=True)
class WorldDirection:
    """A direction fixed in the world frame: ``components``, one per model axis (made a
    unit vector when drawn), e.g. a force of fixed direction on a point."""

    components: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class Arrow:
    """The force of the input ``input`` (its value in N times the unit ``direction``),
    drawn at ``point`` (``None``: at the point whose component the
    :class:`CoordinateDirection` is)."""

    kind: ClassVar[str] = "arrow"

    element: str
    role: str
    input: str
    direction: BodyDirection | CoordinateDirection | WorldDirection
    point: str | None = None

    def __post_init__(self) -> None:
        _check_role(self.kind, self.element, self.role)


@dataclass(frozen=True, slots=True)
class Joint:
    """A joint as an element declares it: a joint itself (roles ``"revolute"``,
    ``"ball"``, ``"coincidence"``) at ``point``, which coincides with ``anchor`` (the
    parent's point; ``None``: ``point``), between ``body_a`` (the child) and ``body_b``
    (the parent; None: the ground); or what acts on the joint of ``body_a`` on ``body_b``
    (``"torque"``: its ``input``; ``"spring"``, ``"damper"``), found by the two bodies.
    :func:`model_drawables` merges them into :class:`JointSite`."""

    kind: ClassVar[str] = "joint"

    element: str
    role: str
    point: str | None = None
    anchor: str | None = None
    body_a: str | None = None
    body_b: str | None = None
    input: str | None = None

    def __post_init__(self) -> None:
        _check_role(self.kind, self.element, self.role)
        if self.role in JOINT_KINDS and not self.point:
            raise ModelError(
                f"joint of element {self.element!r}: a {self.role} joint needs a point"
            )
        if self.role == "torque" and not self.input:
            raise ModelError(f"joint of element {self.element!r}: a 'torque' needs its input")


@dataclass(frozen=True, slots=True)
class JointSite:
    """Where a joint is drawn: its marker at ``point`` in the style of ``role``
    (``"revolute"``, ``"ball"``, ``"coincidence"``), filled in the torque's colour when
    ``torque`` (the input) drives it, with a spiral when ``spring`` is ``"spring"`` (a
    ring when ``"damper"``); ``parent``: the point from which the parent's link to it is
    drawn (or None). ``element`` names the joint (the joint element, or the point)."""

    kind: ClassVar[str] = "joint"

    element: str
    role: str
    point: str
    parent: str | None = None
    torque: str | None = None
    spring: str | None = None


Drawable = Segment | Polygon | Marker | Arrow | Joint | JointSite


def element_drawables(description: Mapping[str, Any]) -> tuple[Drawable, ...]:
    """The drawables of one element description (``describe()``): its registered class's
    ``drawables``; none for a class that has no ``drawables`` (points, outputs, a
    coordinate's force or inertia) or a type that is not registered in this process (a
    custom element class of a stored run, whose module is not imported)."""
    cls = ELEMENT_TYPES.get(description.get("type"))  # type: ignore[arg-type]
    draw = getattr(cls, "drawables", None)
    return () if draw is None else tuple(draw(dict(description)))


def model_drawables(description: Mapping[str, Any], *, owners: bool = False) -> tuple[Any, ...]:
    """Every drawable of a model description (``Model.describe()``), section by section
    in :data:`SECTIONS` order and in each section in element order (``owners``: pairs of
    the element's description and the drawable). A ``"rod"`` segment between two points
    that another segment already joins is left out (a planar rigid body's own length
    constraint is drawn by the body's bar). The declared :class:`Joint` drawables are
    merged into one :class:`JointSite` per joint point, after everything else (module
    docstring)."""
    out: list[tuple[dict[str, Any], Drawable]] = []
    for section in SECTIONS:
        items = description.get(section) or ()
        if isinstance(items, Iterable) and not isinstance(items, str | Mapping):
            for d in items:
                if isinstance(d, Mapping):
                    out.extend((dict(d), x) for x in element_drawables(d))
    joined = {frozenset((x.a, x.b)) for _, x in out if isinstance(x, Segment) and x.role != "rod"}
    kept = [
        (d, x)
        for d, x in out
        if not isinstance(x, Joint)
        and not (isinstance(x, Segment) and x.role == "rod" and frozenset((x.a, x.b)) in joined)
    ]
    kept.extend(_joint_sites(description, out))
    return tuple(kept) if owners else tuple(x for _, x in kept)


def _fixed_points(description: Mapping[str, Any]) -> set[str]:
    """The declared points all of whose components are numbers (fixed in the world)."""
    return {
        p["name"]
        for p in description.get("points") or ()
        if isinstance(p, Mapping)
        and all(isinstance(c, int | float) and not isinstance(c, bool) for c in p["components"])
    }


def _joint_sites(
    description: Mapping[str, Any], out: list[tuple[dict[str, Any], Drawable]]
) -> list[tuple[dict[str, Any], JointSite]]:
    """The :class:`JointSite` of every joint (module docstring), in the order of first
    mention: the joints the elements declare, the points two bodies share or a body has
    fixed, then the torques and springs placed at the joint of their bodies."""
    plane = len(description.get("axes") or ("x", "z")) == 2
    body_pts: dict[str, list[str]] = {}
    for _, x in out:
        if isinstance(x, Segment) and x.role == "body":
            body_pts.setdefault(x.element, []).extend((x.a, x.b))
        elif isinstance(x, Polygon) and x.role == "body":
            body_pts.setdefault(x.element, []).extend(x.points)
    sites: dict[str, dict[str, Any]] = {}
    at: dict[tuple[str | None, str | None], str] = {}  # (body_a, body_b) -> joint point

    def site(point: str, role: str, element: str, owner: dict[str, Any]) -> dict[str, Any]:
        return sites.setdefault(
            point,
            {"element": element, "role": role, "point": point, "parent": None, "owner": owner},
        )

    def parent_of(ref: str | None) -> str | None:
        """The first basic point of the body whose local point ``ref`` is, when the
        body's own drawing does not reach it."""
        body, dot, _ = (ref or "").rpartition(".")
        pts = body_pts.get(body) if dot else None
        return pts[0] if pts and ref not in pts else None

    joints = [(d, x) for d, x in out if isinstance(x, Joint)]
    for d, x in joints:
        if x.role in JOINT_KINDS and x.point:
            s = site(x.point, x.role, x.element, d)
            s["parent"] = s["parent"] or parent_of(x.anchor) or parent_of(x.point)
            if x.body_a is not None:
                at.setdefault((x.body_a, x.body_b), x.point)
    implicit = "revolute" if plane else "ball"
    fixed = _fixed_points(description)
    owners: dict[str, list[str]] = {}
    for body, pts in body_pts.items():
        for p in dict.fromkeys(pts):
            owners.setdefault(p, []).append(body)
    for p, bodies in owners.items():
        if len(bodies) >= 2 or p in fixed:
            site(p, implicit, p, {})
            pairs = [(b, None) for b in bodies] if p in fixed else []
            pairs += [(a, b) for a in bodies for b in bodies if a != b]
            for pair in pairs:
                at.setdefault(pair, p)
    for d, x in joints:
        if x.role in JOINT_KINDS or x.body_a is None:
            continue
        p = at.get((x.body_a, x.body_b)) or at.get((x.body_b, x.body_a))  # type: ignore[arg-type]
        if p is None:  # a hinge on a body that only translates: the child's first point
            p = (body_pts.get(x.body_a) or [None])[0]
        if p is None:
            continue
        s = site(p, implicit, x.element, d)
        if x.role == "torque":
            s["torque"] = s.get("torque") or x.input
        elif x.role == "spring" or not s.get("spring"):
            s["spring"] = x.role
    return [
        (
            s.pop("owner"),
            JointSite(
                s["element"], s["role"], s["point"], s["parent"], s.get("torque"), s.get("spring")
            ),
        )
        for s in sites.values()
    ]
