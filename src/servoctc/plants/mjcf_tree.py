r"""The tree of MuJoCo bodies of the MJCF export, and how elements place themselves in it.

:class:`BodyTree` is the part of the export's context (:class:`servoctc.plants.mjcf.MjcfContext`)
that builds MuJoCo's bodies, joints and sites from a model's inertial elements; each element
type places itself with ``mjcf_place(ctx, root=...)`` through the primitives here:

* :meth:`BodyTree.point_body`: a root body on one slide joint per coordinate component of
  a point (named after the coordinate, axis along that component); the point's fixed
  components are the body's position. :meth:`BodyTree.merge_mass`: a mass on a point of a
  placed body joins that body (several point masses on one point are one body);
* :meth:`BodyTree.planar_body`: a planar body ``P_i -> P_j`` whose frame has its origin at
  ``P_i`` and its x axis along x-bar, hinged (``"<body>.angle"``, axis ``-y``: the usual
  counter-clockwise angle of x-bar in the (x, z) plane) at ``P_i`` on a placed body or a
  fixed point, or free in the plane (slide-x, slide-z named after ``P_i``'s coordinates,
  and the hinge); ``P_j``'s coordinates are dependent ones and the base length, with every
  distance constraint between two points of one body, disappears into the body;
* :meth:`BodyTree.bob`: a point mass at the end of a rod (a distance constraint that offers
  itself with ``mjcf_rod()``) from a placed point: a pendulum's bob on a hinge
  ``"<constraint>.angle"`` there, zero hanging straight down (the cart-pole's rod); the
  constraint disappears into the joint. A bob's body needs a rotational inertia > 0 in
  MuJoCo: 1e-12 kg m^2, beside its ``m L^2``;
* :meth:`BodyTree.free_body`: a spatial rigid body as a root on a free joint
  ``"<body>.free"`` whose frame is the element's local frame; its twelve basic coordinates
  are dependent ones (:mod:`servoctc.plants.coordinate_map`);
* :meth:`BodyTree.spatial_child`: a spatial rigid body that is the child of a spatial joint
  (:class:`~servoctc.elements.RevoluteJoint3D`, :class:`~servoctc.elements.BallJoint3D`:
  ``mjcf_joint()``) on its parent's body or the world, on a ``hinge`` (named after the
  joint, ``qpos`` the joint angle) or a ``ball``; the joint's constraints disappear into
  MuJoCo's joint. A tree with such bodies has the generated map of
  :mod:`servoctc.plants.spatial_map` (:meth:`BodyTree.coordinate_map`).

:meth:`BodyTree.tree` places the bodies round by round: each round, stage by stage
(``mjcf_stage``: spatial bodies, planar bodies, point masses), every body that can hang on
what is placed (or on a fixed point); when none can, the one of the lowest stage and root
cost (``mjcf_root_cost``: a point mass's number of coordinates) that can be a root starts
a new tree. The bodies are then ordered depth first (MuJoCo's order), so that the map's
joint order is that of MuJoCo's ``qpos``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._core.errors import ModelError
from ..elements.registry import element_types
from ..model import Model
from .coordinate_map import CoordinateMap, Frame, Term
from .spatial_map import export_map

__all__ = ["Body", "BodyTree", "MjcfExportError", "depth_first", "known_types"]

#: a pendulum's bob hangs straight down at zero hinge angle
_BOB_ANGLE = -math.pi / 2
_Y_HINGE = np.array([0.0, -1.0, 0.0])


class MjcfExportError(ModelError):
    """A model element that the MJCF export cannot represent exactly."""


@dataclass(eq=False)
class Body:
    """One MuJoCo body under construction."""

    name: str
    parent: Body | None
    pos: np.ndarray  # origin in the parent's frame (3-D), at zero joint angles
    joints: list[tuple[str, str, np.ndarray]] = field(default_factory=list)  # name, type, axis
    #: ``(m, c, inertia about c)``: ``I_y`` (planar) or the 3 x 3 tensor in the body axes
    #: (spatial)
    masses: list[tuple[float, np.ndarray, Any]] = field(default_factory=list)
    sites: dict[str, np.ndarray] = field(default_factory=dict)  # local positions (3-D)
    slides: list[tuple[str, int, int]] = field(default_factory=list)
    hinge: str | None = None
    segment: tuple[tuple[Term, ...], tuple[Term, ...]] | None = None
    theta0: float = 0.0
    dependent: list[tuple[int, int, tuple[float, float]]] = field(default_factory=list)
    #: a spatial rigid body on a free joint: its basic coordinates' indices, the local
    #: positions of its basic points and vector, the rows of B^-1 (:class:`Frame`)
    free: bool = False
    basic: list[int] = field(default_factory=list)
    local: tuple[tuple[float, ...], ...] = ()
    binv: tuple[tuple[float, ...], ...] = ()
    #: a spatial rigid body hinged or balled on its parent (:meth:`BodyTree.spatial_child`):
    #: its frame's rotation in the parent's at zero joint angle, its joint's position in its
    #: frame; ``element`` the RigidBody3D (spatial bodies)
    spatial: bool = False
    rot: np.ndarray | None = None
    joint_pos: dict[str, np.ndarray] = field(default_factory=dict)
    element: Any = None


def known_types(family: str, method: str) -> str:
    """``"A, B and C"``: the registered element types of ``family`` that have ``method``."""
    names = [n for n, c in element_types(family).items() if callable(getattr(c, method, None))]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


class BodyTree:
    """MuJoCo's bodies, joints and sites under construction (module docstring).

    The elements' ``mjcf_place`` methods call the queries :meth:`free_coordinates`,
    :meth:`body_of`, :meth:`distance`, :meth:`rigid_body`, :meth:`is_slide` and the
    primitives :meth:`planar_body`, :meth:`free_body`, :meth:`merge_mass`, :meth:`bob`,
    :meth:`point_body`; :meth:`error` is the :class:`MjcfExportError` to raise. ``owner``
    arguments name the element in messages (``"PointMass 'cart'"``); positions are in the
    MuJoCo body's frame (3 components), masses ``(m, centre of mass, inertia about it)``
    (planar: about y; spatial: the 3 x 3 tensor in the body's axes).
    """

    def __init__(self, model: Model) -> None:
        self.model = model
        axes = tuple(model.axes)
        if axes == ("x", "z"):
            self.world = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
        elif axes == ("x", "y", "z"):
            self.world = np.eye(3)
        else:
            raise MjcfExportError(
                f"MJCF export of model {model.name!r}: axes {axes} are not supported; "
                "expected ('x', 'z') (planar, z up) or ('x', 'y', 'z')"
            )
        self.axes = axes
        self.planar = len(axes) == 2
        self.index = {c: k for k, c in enumerate(model.coordinates)}
        self.points: dict[str, Any] = {p.name: p for p in model.points}
        self.bodies: list[Body] = []  # tree order: parents first
        #: point reference -> (MuJoCo body or None for the world, local position)
        self.site_of: dict[str, tuple[Body | None, np.ndarray]] = {}
        self.owner: dict[str, str] = {}  # coordinate -> the element whose joint it is
        self.body_of_rigid: dict[str, Body] = {}
        self.implied = {c.name for b in model.bodies for c in b.constraints()}
        #: the constraints that may become a pendulum's hinge: (name, first, second, length)
        self.rods = [
            (c.name, *c.mjcf_rod())
            for c in model.constraints
            if c.name not in self.implied and callable(getattr(c, "mjcf_rod", None))
        ]
        self.consumed: set[str] = set()  # distance constraints that became hinges
        #: joint -> attributes the joint elements set (:meth:`joint_option`)
        self.joint_attrib: dict[str, dict[str, float]] = {}

    def error(self, message: str) -> MjcfExportError:
        """The :class:`MjcfExportError` to raise: ``"MJCF export: <message>"``."""
        return MjcfExportError(f"MJCF export: {message}")

    # -- helpers --
    def _own(self, coordinate: str, element: str) -> None:
        if coordinate in self.owner:
            raise MjcfExportError(
                f"MJCF export: {element} and {self.owner[coordinate]} share the coordinate "
                f"{coordinate!r}; MuJoCo gives each degree of freedom to one joint of one body "
                "(the export joins bodies only by hinges at shared points and at distance "
                "constraints)"
            )
        self.owner[coordinate] = element

    def to_world(self, v: Any) -> np.ndarray:
        """A model-axes vector in MuJoCo's 3-D world frame."""
        return self.world @ np.asarray(v, dtype=float)

    def _terms(self, ref: str) -> tuple[Term, ...]:
        return tuple(
            (self.index[c], 0.0) if isinstance(c, str) else (-1, float(c))
            for c in self.points[ref].components
        )

    def _free(self, ref: str) -> bool:
        """A declared point whose components are distinct coordinates no joint owns yet."""
        p = self.points.get(ref)
        if p is None or not all(isinstance(c, str) for c in p.components):
            return False
        cs = [str(c) for c in p.components]
        return len(set(cs)) == len(cs) and not any(c in self.owner for c in cs)

    def _fixed(self, ref: str) -> bool:
        p = self.points.get(ref)
        return p is not None and all(not isinstance(c, str) for c in p.components)

    def _fixed_position(self, ref: str) -> np.ndarray:
        return self.to_world([float(c) for c in self.points[ref].components])

    def _anchor(self, ref: str) -> tuple[Body | None, np.ndarray] | None:
        """Where a hinge at the declared point ``ref`` can sit: a placed body's site, or a
        fixed point (the world, position in world coordinates); None if neither (yet)."""
        if ref not in self.points:
            return None
        self._twin_site(ref)
        if ref in self.site_of and self.site_of[ref][0] is not None:
            return self.site_of[ref]
        if self._fixed(ref):
            return None, self._fixed_position(ref)
        return None

    def _hangs_on_other(self, name: str, first: str) -> bool:
        """Whether ``first`` is the second point of another planar body not placed yet
        (then this body hangs on that one, a chain's next link, and is no root)."""
        return any(
            getattr(b, "second", None) == first and b.name != name
            for b in self.model.bodies
            if b.name not in self.body_of_rigid
        )

    def _twin_site(self, ref: str) -> bool:
        """A declared point whose components are those of a point already a site of a
        placed body is the same point: a site there too (an imported body's origin on its
        parent's, :mod:`servoctc.plants.mjcf_import`). False if there is none."""
        if ref in self.site_of or ref not in self.points:
            return ref in self.site_of
        comps = self.points[ref].components
        for other, (body, pos) in list(self.site_of.items()):
            p = self.points.get(other)
            if body is not None and p is not None and p.components == comps:
                body.sites[ref] = pos
                self.site_of[ref] = (body, pos)
                return True
        return False

    def _add_body(self, body: Body) -> None:
        self.bodies.append(body)
        for ref, pos in body.sites.items():
            self.site_of[ref] = (body, pos)

    def _dependent(self, ref: str, local: tuple[float, float], element: str) -> list:
        out = []
        for axis, c in enumerate(self.points[ref].components):
            self._own(str(c), element)
            out.append((self.index[str(c)], axis, (float(local[0]), float(local[1]))))
        return out

    def _slides(self, body: Body, ref: str, element: str) -> None:
        for axis, c in enumerate(self.points[ref].components):
            if isinstance(c, str):
                self._own(c, element)
                body.joints.append((c, "slide", self.to_world(np.eye(len(self.axes))[axis])))
                body.slides.append((c, axis, self.index[c]))

    # -- queries --
    def free_coordinates(self, ref: str) -> int:
        """The number of coordinate components of the declared point ``ref`` (0 if none)."""
        p = self.points.get(ref)
        return 0 if p is None else sum(isinstance(c, str) for c in p.components)

    def is_slide(self, coordinate: str) -> bool:
        """Whether ``coordinate`` is a slide joint of a placed body."""
        return any(j == coordinate for b in self.bodies for j, _, _ in b.slides)

    def body_of(self, ref: str) -> str | None:
        """The MuJoCo body whose site the point ``ref`` is (None: the world)."""
        body = self.site_of[ref][0]
        return None if body is None else body.name

    def distance(self, a: str, b: str) -> float:
        """The distance (m) of the sites of ``a`` and ``b`` (of one body)."""
        return float(np.linalg.norm(self.site_of[a][1] - self.site_of[b][1]))

    def is_placed(self, name: str) -> bool:
        """Whether the rigid body ``name`` is an exported MuJoCo body yet."""
        return name in self.body_of_rigid

    def hinge_joint(self, owner: str, body_a: str, body_b: str | None) -> str:
        """The hinge of the exported rigid body ``body_a`` on ``body_b`` (None: on the world
        or on a body that only translates), for a joint element
        (:mod:`servoctc.elements.joints`); refused when ``body_a`` hangs elsewhere."""
        child = self.body_of_rigid.get(body_a)
        if child is None or child.hinge is None:
            raise self.error(f"{owner}: body {body_a!r} is not an exported hinged body")
        parent = child.parent
        if body_b is not None:
            ok = parent is not None and parent is self.body_of_rigid.get(body_b)
        else:
            ok = True
            while parent is not None:
                ok = ok and parent.hinge is None and not parent.free
                parent = parent.parent
        if not ok:
            where = "the ground" if body_b is None else f"body {body_b!r}"
            raise self.error(
                f"{owner}: body {body_a!r} is not hinged on {where} in the export (its hinge "
                f"{child.hinge!r} is on {child.parent.name if child.parent else 'the world'!r})"
            )
        return child.hinge

    def joint_option(self, joint: str, **attrib: float) -> None:
        """Attributes (``stiffness``, ``damping``, ``springref``, ``armature``) of the
        exported joint ``joint``, written with it."""
        self.joint_attrib.setdefault(joint, {}).update(attrib)

    def rigid_body(self, name: str, owner: str) -> Any:
        """The model's rigid body element ``name``, exported as a MuJoCo body."""
        if name not in self.body_of_rigid:
            raise self.error(f"{owner}: body {name!r} is not an exported rigid body")
        return next(b for b in self.model.bodies if b.name == name)

    # -- bodies --
    def planar_body(
        self,
        owner: str,
        name: str,
        first: str,
        second: str,
        length: float,
        *,
        mass: tuple[float, Any, float],
        sites: dict[str, Any],
        root: bool,
    ) -> bool:
        """A planar body ``first -> second`` (origin at ``first``, x along the segment)
        hinged at ``first`` on a placed body or a fixed point, or (``root``) free in the
        plane (slide-x, slide-z, hinge); ``second`` must be free, its coordinates become
        dependent ones. False if it cannot be placed (yet)."""
        if not self._free(second):
            return False
        anchor = self._anchor(first)
        if anchor is not None:
            body = Body(name, anchor[0], anchor[1])
        elif root and self._free(first) and not self._hangs_on_other(name, first):
            body = Body(name, None, np.zeros(3))
            self._slides(body, first, owner)
        else:
            return False
        body.hinge = f"{name}.angle"
        body.joints.append((body.hinge, "hinge", _Y_HINGE))
        body.segment = (self._terms(first), self._terms(second))
        body.dependent = self._dependent(second, (length, 0.0), owner)
        body.masses.append((mass[0], np.asarray(mass[1], dtype=float), mass[2]))
        if first not in self.site_of:  # not already a site of the body it hangs on
            body.sites[first] = np.zeros(3)
        body.sites[second] = np.array([length, 0.0, 0.0])
        for ref, pos in sites.items():
            body.sites[ref] = np.asarray(pos, dtype=float)
        self._add_body(body)
        self.body_of_rigid[name] = body
        return True

    def free_body(
        self,
        owner: str,
        name: str,
        points: tuple[str, ...],
        vector: tuple[str, ...],
        *,
        mass: tuple[float, Any, Any],
        sites: dict[str, Any],
        local: tuple[tuple[float, ...], ...],
        binv: Any,
    ) -> None:
        """A root body on a free joint ``"<name>.free"`` whose basic points ``points`` and
        vector coordinates ``vector`` are its own coordinates (twelve dependent ones)."""
        for ref in points:
            if not self._free(ref) or len(self.points[ref].components) != 3:
                raise self.error(
                    f"{owner}: basic point {ref!r} must have three coordinates "
                    "of its own (the export gives a spatial body a free joint; a basic point "
                    "that is fixed, partly fixed or shares coordinates with another body "
                    "would be a joint between bodies, which it does not map)"
                )
        binv_rows = tuple(tuple(r) for r in np.asarray(binv, dtype=float).tolist())
        body = Body(name, None, np.zeros(3), free=True, local=tuple(local), binv=binv_rows)
        for ref in points:
            for c in self.points[ref].components:
                self._own(str(c), owner)
                body.basic.append(self.index[str(c)])
        for c in vector:
            self._own(c, owner)
            body.basic.append(self.index[c])
        body.masses.append((mass[0], np.array(mass[1]), mass[2]))
        for ref, pos in sites.items():
            body.sites[ref] = np.array(pos)
        body.element = self.rigid_element(name)
        self._add_body(body)
        self.body_of_rigid[name] = body

    def rigid_element(self, name: str) -> Any:
        return next(b for b in self.model.bodies if b.name == name)

    def tree_joint(self, body: str) -> Any:
        """The spatial joint (a constraint that offers ``mjcf_joint()``) whose child is the
        rigid body ``body``, or None."""
        for c in self.model.constraints:
            joint = getattr(c, "mjcf_joint", None)
            if callable(joint) and joint()["body_a"] == body:
                return c
        return None

    def spatial_child(
        self,
        owner: str,
        element: Any,
        joint: Any,
        *,
        mass: tuple[float, Any, Any],
        sites: dict[str, Any],
    ) -> bool:
        """A spatial rigid body ``element`` (its frame its local frame) on the hinge or ball
        ``joint`` (``joint.mjcf_joint()``: kind, bodies, point, anchor, axes, references) on
        its parent's placed body or on the world: ``pos`` and ``quat`` its frame in the
        parent's at zero angle (a hinge's axes and references agree there, a ball's frame is
        the parent's), the joint at the point's local position; its basic coordinates but
        those of a point it shares with the parent are dependent ones, the joint's
        constraints disappear into MuJoCo's joint. False while the parent is not placed."""
        spec = joint.mjcf_joint()
        parent: Body | None = None
        if spec["body_b"] is None:
            if not self._fixed(spec["anchor"]):
                raise self.error(f"{owner}: the anchor {spec['anchor']!r} of {joint.name!r} moves")
            anchor = self._fixed_position(spec["anchor"])
        else:
            parent = self.body_of_rigid.get(spec["body_b"])
            if parent is None:
                return False
            if not (parent.free or parent.spatial):
                raise self.error(f"{owner}: its parent {spec['body_b']!r} is no spatial body")
            anchor = np.array(parent.element.local_position(spec["anchor"]))
        point = np.array(element.local_position(spec["point"]))
        if spec["kind"] == "hinge":
            fa = _frame(spec["axis_a"], spec["reference_a"])
            fb = _frame(spec["axis_b"], spec["reference_b"])
            rot = fb @ fa.T
        else:
            rot = np.eye(3)
        body = Body(element.name, parent, anchor - rot @ point, spatial=True, rot=rot)
        body.element = element
        jn = joint.name
        body.joints.append((jn, spec["kind"], np.array(spec["axis_a"])))
        body.joint_pos[jn] = point
        if spec["kind"] == "hinge":
            body.hinge = jn
        shared = spec["point"] if spec["point"] == spec["anchor"] else None
        for ref in element.points:
            if ref == shared:
                continue
            for c in self.points[ref].components:
                if isinstance(c, str):
                    self._own(c, owner)
        for c in element.vector:
            self._own(c, owner)
        body.masses.append((mass[0], np.array(mass[1]), mass[2]))
        for ref, pos in sites.items():
            if ref not in self.site_of:
                body.sites[ref] = np.array(pos)
        self._add_body(body)
        self.body_of_rigid[element.name] = body
        self.consumed.add(jn)
        return True

    def merge_mass(self, point: str, mass: float) -> bool:
        """A mass on a point of a placed body joins it; on a fixed point it has no
        dynamics. False if neither (yet)."""
        if point in self.site_of:
            body, pos = self.site_of[point]
            if body is not None:
                spatial = body.free or body.spatial
                body.masses.append((mass, pos, np.zeros((3, 3)) if spatial else 0.0))
            return True
        if self._fixed(point):  # moves with no coordinate: no dynamics
            self.site_of[point] = (None, self._fixed_position(point))
            return True
        return False

    def bob(self, owner: str, name: str, point: str, mass: float) -> bool:
        """A mass at the end of a rod (:attr:`rods`) from a placed body's point or a fixed
        point: a pendulum's bob on a hinge ``"<rod>.angle"`` there (planar models)."""
        if not self.planar or not self._free(point):
            return False
        for rod, first, second, length in self.rods:
            if rod in self.consumed or point not in (first, second):
                continue
            other = second if first == point else first
            anchor = self._anchor(other)
            if anchor is None:
                continue
            body = Body(name, anchor[0], anchor[1])
            body.hinge = f"{rod}.angle"
            body.joints.append((body.hinge, "hinge", _Y_HINGE))
            body.segment = (self._terms(other), self._terms(point))
            body.theta0 = _BOB_ANGLE
            local = (length * math.cos(_BOB_ANGLE), length * math.sin(_BOB_ANGLE))
            body.dependent = self._dependent(point, local, owner)
            site = self.to_world(local)
            body.masses.append((mass, site, 0.0))
            body.sites[point] = site
            self._add_body(body)
            self.consumed.add(rod)
            return True
        return False

    def point_body(self, owner: str, name: str, point: str, mass: float) -> None:
        """A root body at ``point`` with one slide joint per coordinate of it."""
        p = self.points.get(point)
        if p is None:
            raise self.error(
                f"{owner}: point {point!r} is neither a "
                "declared point nor a point of an exported rigid body"
            )
        fixed = [0.0 if isinstance(c, str) else float(c) for c in p.components]
        body = Body(name, None, self.to_world(fixed))
        self._slides(body, point, owner)
        body.masses.append((mass, np.zeros(3), 0.0))
        body.sites[point] = np.zeros(3)
        self._add_body(body)

    # -- the steps of the export --
    def tree(self) -> None:
        """Place the bodies (module docstring): round by round, stage by stage, what hangs
        on the bodies placed (or on fixed points); when nothing does, a new root."""
        for b in self.model.bodies:
            if not callable(getattr(b, "mjcf_place", None)):
                raise self.error(
                    f"{type(b).__name__} {b.name!r} is not supported; the export "
                    f"knows {known_types('inertial', 'mjcf_place')}"
                )
        pending = sorted(self.model.bodies, key=lambda b: b.mjcf_stage)
        while pending:
            placed = [b for b in pending if b.mjcf_place(self, root=False)]
            if not placed:
                roots = sorted(pending, key=lambda b: (b.mjcf_stage, b.mjcf_root_cost(self)))
                placed = next(([b] for b in roots if b.mjcf_place(self, root=True)), [])
                if not placed:
                    why = getattr(roots[0], "mjcf_unplaceable", None)
                    raise self.error(
                        why()
                        if why
                        else f"{type(roots[0]).__name__} {roots[0].name!r} cannot be placed"
                    )
            pending = [b for b in pending if b not in placed]
        self.bodies = depth_first(self.bodies)

    def other_points(self) -> None:
        """Sites of the remaining points: fixed ones in the world; a coordinate-valued
        point that no body carries is refused (MuJoCo has no massless freedoms)."""
        for ref in self.model.point_names:
            if ref in self.site_of:
                continue
            if self._fixed(ref):
                self.site_of[ref] = (None, self._fixed_position(ref))
                continue
            if self._twin_site(ref):
                continue
            raise self.error(
                f"point {ref!r} is not carried by a point mass or a rigid body "
                "(MuJoCo has no massless degrees of freedom)"
            )

    def coordinate_map(self) -> Any:
        """The map of the exported tree: a :class:`CoordinateMap` of its frames, or, for a
        tree with spatial bodies on hinges or balls, the generated
        :class:`~servoctc.plants.spatial_map.TreeMap` (:func:`export_map`)."""
        if not any(b.spatial for b in self.bodies):
            return CoordinateMap(self.model.n, self.frames())
        return export_map(self.model, self.bodies, self.error)

    def frames(self) -> tuple[Frame, ...]:
        order = {id(b): k for k, b in enumerate(self.bodies)}
        dims = [0, 2] if self.planar else [0, 1, 2]
        return tuple(
            Frame(
                name=b.name,
                parent=-1 if b.parent is None else order[id(b.parent)],
                pos=tuple(float(x) for x in b.pos[dims]),
                slides=tuple(b.slides),
                hinge=b.hinge,
                segment=b.segment,
                theta0=b.theta0,
                dependent=tuple(b.dependent),
                **free_frame(b),
            )
            for b in self.bodies
        )


def _frame(axis: Any, reference: Any) -> np.ndarray:
    """The orthonormal columns ``[axis, reference, axis x reference]``."""
    a, r = np.asarray(axis, dtype=float), np.asarray(reference, dtype=float)
    return np.column_stack([a, r, np.cross(a, r)])


def depth_first(bodies: list[Body]) -> list[Body]:
    """The bodies in MuJoCo's order, depth first through the tree (each body's subtree
    right after it), so that the map's joint order is the order of MuJoCo's ``qpos``."""
    out: list[Body] = []

    def visit(parent: Body | None) -> None:
        for b in bodies:
            if b.parent is parent:
                out.append(b)
                visit(b)

    visit(None)
    return out


def free_frame(b: Body) -> dict[str, Any]:
    """A spatial body's entries of its :class:`Frame` (none for other bodies)."""
    if not b.free:
        return {}
    return {"free": f"{b.name}.free", "basic": tuple(b.basic), "local": b.local, "binv": b.binv}
