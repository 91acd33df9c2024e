r"""MJCF export: a servoctc model as a MuJoCo model, and the map between their coordinates.

servoctc describes a robot in *natural coordinates* ``q`` (point positions) with geometric
constraints ``phi(q) = 0``; MuJoCo describes it in *joint coordinates* ``qpos`` with the
constraints built into its joints. :func:`to_mjcf` writes the MJCF of a model and the
:class:`CoordinateMap` between the two:

* **point mass** on a point: a MuJoCo body with one slide joint per coordinate component
  of the point (named after the coordinate, axis along that component); the point's fixed
  components are the body's position. Several point masses on one point are one body;
  a point mass on a rigid body's basic point is merged into that body.
* **planar rigid body** (:class:`~servoctc.elements.RigidBody2D`) ``P_i -> P_j``: a
  MuJoCo body whose frame has its origin at ``P_i`` and its x axis along x-bar, with
  joints slide-x and slide-z (named after ``P_i``'s coordinates) and hinge-y
  (``"<body>.angle"``). The hinge axis is ``-y`` so that its angle is the usual
  counter-clockwise angle of x-bar in the (x, z) plane::

          z                                 phi = atan2(z_j - z_i, x_j - x_i)
          ^        o P_j                    x_j = x_i + L cos(phi)
          |      /                          z_j = z_i + L sin(phi)
          |    / phi                        local point (a, b):  MuJoCo body pos
          |  o P_i --------> x                (a, 0, +b) for zbar_side "left",
                                              (a, 0, -b) for "right" (z-bar = -z at phi=0)

  The body's base length, and every distance constraint between two points of the same
  MuJoCo body, disappear into the body; ``P_j``'s coordinates are dependent ones.
* **tree joints** (planar models): a rigid body whose first point is a fixed point, or a
  point of a body already placed, hangs there on a hinge alone (the two-link arm: link1
  on the fixed shoulder, link2 a child body of link1 at the elbow); a point mass at the
  end of a distance constraint from such a point is a pendulum's bob on a hinge there
  (``"<constraint>.angle"``, zero hanging straight down; the cart-pole's rod). The
  distance constraint then disappears into the joint. A bob's body needs a rotational
  inertia > 0 in MuJoCo: 1e-12 kg m^2, beside its ``m L^2``.
* **linear drive** on a coordinate that is a slide joint: a ``motor`` on the joint, gear 1.
* **cable** ``a``-``b``: a spatial tendon through the sites of ``a`` and ``b`` with a
  ``motor`` of gear -1 (MuJoCo's tendon force is positive when it lengthens the tendon, a
  cable's tension pulls its ends together) and ``ctrlrange = [0, inf]``: MuJoCo clamps a
  negative tension to zero, as a slack cable would (``unilateral_cables=False`` leaves
  the range open: a cable that can push, like servoctc's own plant's).
* **thruster**: a ``motor`` on the site of its local point, gear = the body-fixed
  direction in the site's frame.
* **gravity**: ``<option gravity>``.

Every point of the model (declared points, body points, centres of mass) is a site of the
same name, so that MuJoCo's ``site_xpos`` gives the world positions to compare with
:meth:`servoctc.Model.positions`. Planar models map ``(x, z)`` to MuJoCo's ``(x, 0, z)``;
spatial models use ``(x, y, z)``.

What MuJoCo cannot represent exactly, with this export, is refused with
:class:`MjcfExportError` (a :class:`~servoctc.ModelError`) naming the element and why: a
distance constraint between two bodies that do not form a tree joint (a closed chain such
as a four-bar: MuJoCo could only approximate it by a soft equality constraint), a rigid
body that is neither free nor hinged at its first point, a coordinate shared by two
bodies, a drive on a dependent coordinate, a point that no mass carries, element types it
does not know. Spatial models (axes x, y, z) export point masses (three slides) and
cables; spatial rigid bodies would get free joints, but servoctc has no spatial body
element yet, so the export refuses any inertial element other than ``PointMass`` and
``RigidBody2D``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import numpy as np

from .._core.errors import ModelError
from ..elements import (
    Cable,
    LinearDrive,
    Point,
    PointMass,
    RigidBody2D,
    RigidDistance,
    Thruster,
)
from ..model import Model

__all__ = ["CoordinateMap", "MjcfExport", "MjcfExportError", "to_mjcf", "write_mjcf"]

#: rotational inertia (kg m^2) of a point mass's body, which MuJoCo requires positive: with
#: slide joints only it enters no equation of motion; on a hinge (a pendulum's bob) it adds
#: 1e-12 kg m^2 to the bob's m L^2
_POINT_INERTIA = 1e-12
_SITE_SIZE = 0.01
#: a pendulum's bob hangs straight down at zero hinge angle
_BOB_ANGLE = -math.pi / 2

#: a point's component in natural coordinates: (q index, 0.0) or (-1, fixed value)
Term = tuple[int, float]


class MjcfExportError(ModelError):
    """A model element that the MJCF export cannot represent exactly."""


@dataclass(frozen=True, slots=True)
class Frame:
    """One MuJoCo body in the coordinate map (bodies in tree order, parents first).

    ``pos``: its origin in the parent's frame (the world for a root) at zero joint angles,
    in the model's axes. ``slides``: ``(joint, axis, k)``, the joint's position is
    ``q[k]`` (roots only). ``hinge``: its angle is the absolute angle of ``segment`` (two
    points, their components as :data:`Term`) less ``theta0``, relative to the parent's.
    ``dependent``: ``(k, axis, local)``, ``q[k]`` is component ``axis`` of the body point
    at ``local`` (planar, in the body frame).
    """

    name: str
    parent: int
    pos: tuple[float, ...]
    slides: tuple[tuple[str, int, int], ...] = ()
    hinge: str | None = None
    segment: tuple[tuple[Term, ...], tuple[Term, ...]] | None = None
    theta0: float = 0.0
    dependent: tuple[tuple[int, int, tuple[float, float]], ...] = ()


@dataclass(frozen=True)
class CoordinateMap:
    """Natural coordinates ``q, qdot`` <-> MuJoCo's ``qpos, qvel``.

    The map walks the exported tree of bodies (:class:`Frame`): slide joints are
    coordinates; a hinge angle is the angle of a segment of two points (less the
    parent's); the dependent coordinates follow from the bodies' poses. The joints'
    addresses in ``qpos`` (= in ``qvel``, each joint has one degree of freedom) are
    MuJoCo's (:meth:`bind`).
    """

    n: int
    frames: tuple[Frame, ...]
    _adr: dict[str, int] = field(default_factory=dict, compare=False)

    @property
    def joints(self) -> tuple[str, ...]:
        """The names of the exported joints (one degree of freedom each), in tree order."""
        out: list[str] = []
        for f in self.frames:
            out += [j for j, _, _ in f.slides] + ([f.hinge] if f.hinge else [])
        return tuple(out)

    @property
    def slides(self) -> dict[str, int]:
        """Slide joint -> index of its coordinate in ``q``."""
        return {j: k for f in self.frames for j, _, k in f.slides}

    @property
    def hinges(self) -> tuple[str, ...]:
        return tuple(f.hinge for f in self.frames if f.hinge)

    def bind(self, qpos_address: dict[str, int]) -> CoordinateMap:
        """A copy that knows each joint's address in ``qpos``."""
        missing = [j for j in self.joints if j not in qpos_address]
        if missing:
            raise ModelError(f"CoordinateMap: the MuJoCo model has no joints {missing}")
        return CoordinateMap(self.n, self.frames, dict(qpos_address))

    def _addresses(self) -> dict[str, int]:
        return self._adr or {j: k for k, j in enumerate(self.joints)}

    def to_mujoco(self, q: Any, qdot: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(qpos, qvel)`` of ``(q, qdot)``; only the hinges' segments set the angles (a
        state off the constraints is projected onto them)."""
        # plain floats: this runs every plant step, on a few numbers
        x = np.asarray(q, dtype=float).tolist()
        xd = np.asarray(qdot, dtype=float).tolist()
        adr = self._addresses()
        qpos, qvel = [0.0] * len(adr), [0.0] * len(adr)
        theta, omega = [0.0] * len(self.frames), [0.0] * len(self.frames)
        for i, f in enumerate(self.frames):
            tp, wp = (theta[f.parent], omega[f.parent]) if f.parent >= 0 else (0.0, 0.0)
            for joint, _, k in f.slides:
                qpos[adr[joint]], qvel[adr[joint]] = x[k], xd[k]
            theta[i], omega[i] = tp, wp
            if f.hinge and f.segment:
                (ax, ac), (az, azc) = f.segment[0]
                (bx, bc), (bz, bzc) = f.segment[1]
                dx = (x[bx] if bx >= 0 else bc) - (x[ax] if ax >= 0 else ac)
                dz = (x[bz] if bz >= 0 else bzc) - (x[az] if az >= 0 else azc)
                vx = (xd[bx] if bx >= 0 else 0.0) - (xd[ax] if ax >= 0 else 0.0)
                vz = (xd[bz] if bz >= 0 else 0.0) - (xd[az] if az >= 0 else 0.0)
                rel = math.atan2(dz, dx) - f.theta0 - tp
                rel = math.atan2(math.sin(rel), math.cos(rel))
                w = (dx * vz - dz * vx) / (dx * dx + dz * dz)
                qpos[adr[f.hinge]], qvel[adr[f.hinge]] = rel, w - wp
                theta[i], omega[i] = tp + rel, w
        return np.array(qpos), np.array(qvel)

    def from_mujoco(self, qpos: Any, qvel: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qdot)`` of MuJoCo's state: on the geometric constraints by construction."""
        adr = self._addresses()
        qp = np.asarray(qpos, dtype=float).tolist()
        qv = np.asarray(qvel, dtype=float).tolist()
        q, qd = [0.0] * self.n, [0.0] * self.n
        nf = len(self.frames)
        theta, omega = [0.0] * nf, [0.0] * nf
        origin: list[list[float]] = [[]] * nf
        vel: list[list[float]] = [[]] * nf
        for i, f in enumerate(self.frames):
            if f.parent < 0:
                o, v, tp, wp = list(f.pos), [0.0] * len(f.pos), 0.0, 0.0
            else:  # planar: the origin is a point of the parent
                p = f.parent
                tp, wp = theta[p], omega[p]
                c, s = math.cos(tp), math.sin(tp)
                rx, rz = c * f.pos[0] - s * f.pos[1], s * f.pos[0] + c * f.pos[1]
                o = [origin[p][0] + rx, origin[p][1] + rz]
                v = [vel[p][0] - wp * rz, vel[p][1] + wp * rx]
            for joint, axis, k in f.slides:
                a = adr[joint]
                o[axis], v[axis] = qp[a], qv[a]
                q[k], qd[k] = qp[a], qv[a]
            th, w = tp, wp
            if f.hinge:
                th, w = tp + qp[adr[f.hinge]], wp + qv[adr[f.hinge]]
            theta[i], omega[i], origin[i], vel[i] = th, w, o, v
            if f.dependent:
                c, s = math.cos(th), math.sin(th)
                for k, axis, (lx, lz) in f.dependent:
                    rx, rz = c * lx - s * lz, s * lx + c * lz
                    if axis == 0:
                        q[k], qd[k] = o[0] + rx, v[0] - w * rz
                    else:
                        q[k], qd[k] = o[1] + rz, v[1] + w * rx
        return np.array(q), np.array(qd)


@dataclass(frozen=True)
class MjcfExport:
    """What :func:`to_mjcf` returns: the MJCF text and the coordinate map."""

    xml: str
    coordinates: CoordinateMap
    #: the MuJoCo name of each servoctc point's site (the point's own name)
    sites: tuple[str, ...]
    #: the actuators in MuJoCo's order = the model's input order
    actuators: tuple[str, ...]

    def write(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(self.xml, encoding="utf-8")
        return path


# -- the export -----------------------------------------------------------------------------
@dataclass(eq=False)
class _Body:
    """One MuJoCo body under construction."""

    name: str
    parent: _Body | None
    pos: np.ndarray  # origin in the parent's frame (3-D), at zero joint angles
    joints: list[tuple[str, str, np.ndarray]] = field(default_factory=list)  # name, type, axis
    masses: list[tuple[float, np.ndarray, float]] = field(default_factory=list)  # m, c, I_y
    sites: dict[str, np.ndarray] = field(default_factory=dict)  # local positions (3-D)
    slides: list[tuple[str, int, int]] = field(default_factory=list)
    hinge: str | None = None
    segment: tuple[tuple[Term, ...], tuple[Term, ...]] | None = None
    theta0: float = 0.0
    dependent: list[tuple[int, int, tuple[float, float]]] = field(default_factory=list)


def _fmt(x: Any) -> str:
    return " ".join(repr(float(v) + 0.0) for v in np.atleast_1d(x))


_Y_HINGE = np.array([0.0, -1.0, 0.0])


class _Exporter:
    def __init__(self, model: Model, timestep: float, unilateral_cables: bool) -> None:
        self.model, self.timestep = model, timestep
        self.unilateral_cables = unilateral_cables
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
        self.points: dict[str, Point] = {p.name: p for p in model.points}
        self.bodies: list[_Body] = []  # tree order: parents first
        #: point reference -> (MuJoCo body or None for the world, local position)
        self.site_of: dict[str, tuple[_Body | None, np.ndarray]] = {}
        self.owner: dict[str, str] = {}  # coordinate -> the element whose joint it is
        self.body_of_rigid: dict[str, _Body] = {}
        self.consumed: set[str] = set()  # distance constraints that became hinges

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

    def _w(self, v: Any) -> np.ndarray:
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

    def _anchor(self, ref: str) -> tuple[_Body | None, np.ndarray] | None:
        """Where a hinge at the declared point ``ref`` can sit: a placed body's site, or a
        fixed point (the world, position in world coordinates); None if neither (yet)."""
        if ref not in self.points:
            return None
        if ref in self.site_of and self.site_of[ref][0] is not None:
            return self.site_of[ref]
        if self._fixed(ref):
            return None, self._w([float(c) for c in self.points[ref].components])
        return None

    def _add_body(self, body: _Body) -> None:
        self.bodies.append(body)
        for ref, pos in body.sites.items():
            self.site_of[ref] = (body, pos)

    def _dependent(self, ref: str, local: tuple[float, float], element: str) -> list:
        out = []
        for axis, c in enumerate(self.points[ref].components):
            self._own(str(c), element)
            out.append((self.index[str(c)], axis, (float(local[0]), float(local[1]))))
        return out

    def _slides(self, body: _Body, ref: str, element: str) -> None:
        for axis, c in enumerate(self.points[ref].components):
            if isinstance(c, str):
                self._own(c, element)
                body.joints.append((c, "slide", self._w(np.eye(len(self.axes))[axis])))
                body.slides.append((c, axis, self.index[c]))

    # -- rigid bodies --
    @staticmethod
    def _local(b: RigidBody2D, a: float, bb: float) -> np.ndarray:
        sign = 1.0 if b.zbar_side == "left" else -1.0
        return np.array([a, 0.0, sign * bb])

    def _try_rigid(self, b: RigidBody2D, root: bool) -> bool:
        """Place ``b`` hinged at its first point on a placed body or a fixed point, or
        (``root``) free in the plane (slide-x, slide-z, hinge). False if it cannot be
        placed (yet)."""
        owner = f"RigidBody2D {b.name!r}"
        if not self._free(b.second):
            return False
        anchor = self._anchor(b.first)
        if anchor is not None:
            body = _Body(b.name, anchor[0], anchor[1])
        elif root and self._free(b.first):
            body = _Body(b.name, None, np.zeros(3))
            self._slides(body, b.first, owner)
        else:
            return False
        body.hinge = f"{b.name}.angle"
        body.joints.append((body.hinge, "hinge", _Y_HINGE))
        body.segment = (self._terms(b.first), self._terms(b.second))
        body.dependent = self._dependent(b.second, (b.length, 0.0), owner)
        body.masses.append((b.mass, self._local(b, *b.com), b.inertia_com))
        if b.first not in self.site_of:  # not already a site of the body it hangs on
            body.sites[b.first] = np.zeros(3)
        body.sites[b.second] = np.array([b.length, 0.0, 0.0])
        for key, (a, bb) in {"C": b.com, **b.local_points}.items():
            body.sites[f"{b.name}.{key}"] = self._local(b, a, bb)
        self._add_body(body)
        self.body_of_rigid[b.name] = body
        return True

    # -- point masses --
    def _merge(self, pm: PointMass) -> bool:
        """A point mass on a point of a placed body (or a fixed point) joins it."""
        if pm.point in self.site_of:
            body, pos = self.site_of[pm.point]
            if body is not None:
                body.masses.append((pm.mass, pos, 0.0))
            return True
        if self._fixed(pm.point):  # moves with no coordinate: no dynamics
            self.site_of[pm.point] = (
                None,
                self._w([float(c) for c in self.points[pm.point].components]),
            )
            return True
        return False

    def _try_bob(self, pm: PointMass, distances: list[RigidDistance]) -> bool:
        """A point mass at the end of a distance constraint from a placed body's point or a
        fixed point: a pendulum, hinged there (planar models)."""
        if not self.planar or not self._free(pm.point):
            return False
        for c in distances:
            if c.name in self.consumed or pm.point not in (c.first, c.second):
                continue
            other = c.second if c.first == pm.point else c.first
            anchor = self._anchor(other)
            if anchor is None:
                continue
            body = _Body(pm.name, anchor[0], anchor[1])
            body.hinge = f"{c.name}.angle"
            body.joints.append((body.hinge, "hinge", _Y_HINGE))
            body.segment = (self._terms(other), self._terms(pm.point))
            body.theta0 = _BOB_ANGLE
            local = (c.length * math.cos(_BOB_ANGLE), c.length * math.sin(_BOB_ANGLE))
            body.dependent = self._dependent(pm.point, local, f"PointMass {pm.name!r}")
            site = self._w(local)
            body.masses.append((pm.mass, site, 0.0))
            body.sites[pm.point] = site
            self._add_body(body)
            self.consumed.add(c.name)
            return True
        return False

    def _root_point_mass(self, pm: PointMass) -> None:
        p = self.points.get(pm.point)
        if p is None:
            raise MjcfExportError(
                f"MJCF export: PointMass {pm.name!r}: point {pm.point!r} is neither a "
                "declared point nor a point of an exported rigid body"
            )
        fixed = [0.0 if isinstance(c, str) else float(c) for c in p.components]
        body = _Body(pm.name, None, self._w(fixed))
        self._slides(body, pm.point, f"PointMass {pm.name!r}")
        body.masses.append((pm.mass, np.zeros(3), 0.0))
        body.sites[pm.point] = np.zeros(3)
        self._add_body(body)

    # -- the tree --
    def tree(self) -> None:
        """Place the bodies: hinged ones (on a placed body or a fixed point) first, then a
        new root (a free rigid body, else the point mass with the fewest coordinates), and
        again, until all are placed."""
        for b in self.model.bodies:
            if not isinstance(b, RigidBody2D | PointMass):
                raise MjcfExportError(
                    f"MJCF export: {type(b).__name__} {b.name!r} is not supported; the export "
                    "knows PointMass and RigidBody2D"
                )
        implied = {c.name for b in self.model.bodies for c in b.constraints()}
        distances = [
            c
            for c in self.model.constraints
            if isinstance(c, RigidDistance) and c.name not in implied
        ]
        rigid = [b for b in self.model.bodies if isinstance(b, RigidBody2D)]
        masses = [b for b in self.model.bodies if isinstance(b, PointMass)]
        while rigid or masses:
            placed = [b for b in rigid if self._try_rigid(b, root=False)]
            placed += [pm for pm in masses if self._merge(pm) or self._try_bob(pm, distances)]
            if not placed:
                root = next((b for b in rigid if self._try_rigid(b, root=True)), None)
                if root is not None:
                    placed = [root]
                elif masses:
                    pm = min(masses, key=lambda m: self._n_free(m.point))
                    self._root_point_mass(pm)
                    placed = [pm]
                else:
                    raise self._unplaceable(rigid[0])
            rigid = [b for b in rigid if b not in placed]
            masses = [m for m in masses if m not in placed]

    def _n_free(self, ref: str) -> int:
        p = self.points.get(ref)
        return 0 if p is None else sum(isinstance(c, str) for c in p.components)

    def _unplaceable(self, b: RigidBody2D) -> MjcfExportError:
        return MjcfExportError(
            f"MJCF export: RigidBody2D {b.name!r} ({b.first!r} -> {b.second!r}) cannot be "
            "placed: the export builds planar bodies free in the plane (slide-x, slide-z, "
            "hinge-y) or hinged at their first point (on a fixed point or another body), "
            "with a second point whose coordinates are the body's own"
        )

    def other_points(self) -> None:
        """Sites of the remaining points: fixed ones in the world; a coordinate-valued
        point that no body carries is refused (MuJoCo has no massless freedoms)."""
        for ref in self.model.point_names:
            if ref in self.site_of:
                continue
            if self._fixed(ref):
                self.site_of[ref] = (None, self._w([float(c) for c in self.points[ref].components]))
                continue
            raise MjcfExportError(
                f"MJCF export: point {ref!r} is not carried by a point mass or a rigid body "
                "(MuJoCo has no massless degrees of freedom)"
            )

    # -- constraints, actuators --
    def constraints(self) -> None:
        implied = {c.name for b in self.model.bodies for c in b.constraints()}
        for c in self.model.constraints:
            if c.name in implied or c.name in self.consumed:
                continue
            if not isinstance(c, RigidDistance):
                raise MjcfExportError(
                    f"MJCF export: constraint {c.name!r} ({type(c).__name__}) is not supported"
                )
            ba, pa = self.site_of[c.first]
            bb, pb = self.site_of[c.second]
            if ba is not None and ba is bb:
                if abs(float(np.linalg.norm(pa - pb)) - c.length) > 1e-9 * max(1.0, c.length):
                    raise MjcfExportError(
                        f"MJCF export: RigidDistance {c.name!r}: length {c.length} m differs "
                        f"from the distance {np.linalg.norm(pa - pb):.12g} m of the two points "
                        f"in body {ba.name!r}"
                    )
                continue  # internal to one rigid body
            names = [("the world" if b is None else repr(b.name)) for b in (ba, bb)]
            raise MjcfExportError(
                f"MJCF export: RigidDistance {c.name!r} between {c.first!r} and {c.second!r} "
                f"joins two separate bodies ({names[0]}, {names[1]}) that do not form a tree "
                "joint; MuJoCo could only approximate it by a soft equality constraint"
            )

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
            )
            for b in self.bodies
        )

    def actuator_xml(self, actuator: ET.Element, tendon: ET.Element) -> list[str]:
        names = []
        slides = {j for b in self.bodies for j, _, _ in b.slides}
        for a in self.model.actuators:
            if isinstance(a, LinearDrive):
                if a.coordinate not in slides:
                    raise MjcfExportError(
                        f"MJCF export: LinearDrive {a.name!r}: coordinate {a.coordinate!r} is "
                        "not a slide joint in MuJoCo (a dependent coordinate of a rigid body's "
                        "second point); a force on it is no joint motor"
                    )
                ET.SubElement(actuator, "motor", name=a.name, joint=a.coordinate, gear="1")
            elif isinstance(a, Cable):
                tname = f"{a.name}.cable"
                sp = ET.SubElement(tendon, "spatial", name=tname, width="0.003")
                ET.SubElement(sp, "site", site=a.a)
                ET.SubElement(sp, "site", site=a.b)
                limits = (
                    {"ctrllimited": "true", "ctrlrange": "0 inf"} if self.unilateral_cables else {}
                )
                ET.SubElement(actuator, "motor", name=a.name, tendon=tname, gear="-1", **limits)
            elif isinstance(a, Thruster):
                body = self.body_of_rigid.get(a.body)
                if body is None:
                    raise MjcfExportError(
                        f"MJCF export: Thruster {a.name!r}: body {a.body!r} is not an exported "
                        "rigid body"
                    )
                sign = 1.0 if self._rigid_element(a.body).zbar_side == "left" else -1.0
                dx, dz = a.local_direction
                gear = np.array([dx, 0.0, sign * dz, 0.0, 0.0, 0.0])
                ET.SubElement(
                    actuator,
                    "motor",
                    name=a.name,
                    site=f"{a.body}.{a.local_point}",
                    gear=_fmt(gear),
                )
            else:
                raise MjcfExportError(
                    f"MJCF export: actuator {a.name!r} ({type(a).__name__}) is not supported; "
                    "the export knows LinearDrive, Cable and Thruster"
                )
            names.append(a.name)
        return names

    def _rigid_element(self, name: str) -> RigidBody2D:
        return next(b for b in self.model.bodies if b.name == name)  # type: ignore[return-value]

    # -- XML --
    def build(self) -> MjcfExport:
        self.tree()
        self.other_points()
        self.constraints()
        md = self.model
        root = ET.Element("mujoco", model=md.name)
        ET.SubElement(root, "compiler", angle="radian", autolimits="true")
        opt = ET.SubElement(
            root,
            "option",
            timestep=repr(float(self.timestep)),
            integrator="RK4",
            gravity=_fmt(self._w(md.gravity.vector(self.axes))),
        )
        ET.SubElement(opt, "flag", contact="disable")
        world = ET.SubElement(root, "worldbody")
        for ref, (body, pos) in self.site_of.items():
            if body is None:
                ET.SubElement(world, "site", name=ref, pos=_fmt(pos), size=repr(_SITE_SIZE))
        elements: dict[int, ET.Element] = {}
        for body in self.bodies:
            up = world if body.parent is None else elements[id(body.parent)]
            el = ET.SubElement(up, "body", name=body.name, pos=_fmt(body.pos))
            elements[id(body)] = el
            for name, kind, axis in body.joints:
                ET.SubElement(el, "joint", name=name, type=kind, axis=_fmt(axis))
            m, c, inertia = _combine(body.masses)
            diag = (
                np.full(3, _POINT_INERTIA)
                if inertia <= 0
                else np.array([inertia / 2, inertia, inertia / 2])
            )
            ET.SubElement(el, "inertial", pos=_fmt(c), mass=repr(m), diaginertia=_fmt(diag))
            for ref, pos in body.sites.items():
                ET.SubElement(el, "site", name=ref, pos=_fmt(pos), size=repr(_SITE_SIZE))
        actuator = ET.Element("actuator")
        tendon = ET.Element("tendon")
        names = self.actuator_xml(actuator, tendon)
        if len(tendon):
            root.append(tendon)
        if len(actuator):
            root.append(actuator)
        ET.indent(root)
        head = (
            f"<!-- MJCF of servoctc model {md.name!r}, written by servoctc.plants.to_mjcf. "
            f"Coordinates: {', '.join(md.coordinates)}. -->\n"
        )
        xml = head + ET.tostring(root, encoding="unicode") + "\n"
        cmap = CoordinateMap(md.n, self.frames())
        missing = [c for c in md.coordinates if c not in self.owner]
        if missing:
            raise MjcfExportError(
                f"MJCF export: coordinates {missing} of model {md.name!r} are not the "
                "coordinates of a point mass or a rigid body's basic point"
            )
        return MjcfExport(xml, cmap, tuple(md.point_names), tuple(names))


def _combine(masses: list[tuple[float, np.ndarray, float]]) -> tuple[float, np.ndarray, float]:
    """Total mass, centre of mass and moment of inertia about the y axis through it of
    point masses and planar bodies (``(m, c, I_y about c)``) in one body frame."""
    m = sum(mi for mi, _, _ in masses)
    c = sum((mi * ci for mi, ci, _ in masses), np.zeros(3)) / m
    inertia = sum(Ii + mi * ((ci[0] - c[0]) ** 2 + (ci[2] - c[2]) ** 2) for mi, ci, Ii in masses)
    rigid = any(Ii > 0 for _, _, Ii in masses)
    return m, c, float(inertia) if rigid else 0.0


def to_mjcf(model: Model, *, timestep: float = 0.01, unilateral_cables: bool = True) -> MjcfExport:
    """The MJCF of ``model`` and the map between its coordinates and MuJoCo's.

    ``timestep`` (s) is written into ``<option>`` (:class:`~servoctc.plants.MujocoPlant`
    sets its own, ``h / substeps``). ``unilateral_cables``: a cable's tension is limited
    to ``>= 0`` (default; MuJoCo clamps a negative one to zero). Raises
    :class:`MjcfExportError` for an element that MuJoCo cannot represent exactly (see the
    module docstring).
    """
    if not isinstance(model, Model):
        raise MjcfExportError(f"to_mjcf: expected a servoctc Model, got {type(model).__name__}")
    return _Exporter(model, timestep, bool(unilateral_cables)).build()


def write_mjcf(
    model: Model, path: str | Path, *, timestep: float = 0.01, unilateral_cables: bool = True
) -> Path:
    """Write the MJCF of ``model`` to ``path`` (see :func:`to_mjcf`)."""
    return to_mjcf(model, timestep=timestep, unilateral_cables=unilateral_cables).write(path)
