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

Every drawable names the ``element`` it belongs to (the element's name): the renderers
group a body's bar and its centre of mass by it.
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
}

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


Drawable = Segment | Polygon | Marker | Arrow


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
    constraint is drawn by the body's bar)."""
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
        if not (isinstance(x, Segment) and x.role == "rod" and frozenset((x.a, x.b)) in joined)
    ]
    return tuple(kept) if owners else tuple(x for _, x in kept)
