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
distance constraint between two separate bodies (MuJoCo would need a tree joint, which
this export does not build, or a soft equality constraint, which is not exact), pinned
or jointed rigid bodies (the cart-pole's rod, the two-link arm's links), a coordinate
shared by two bodies, a drive on a dependent coordinate, element types it does not know.
Spatial rigid bodies would get free joints; servoctc has no spatial body element yet.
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

#: rotational inertia (kg m^2) given to the bodies of point masses, which MuJoCo requires
#: positive; with slide joints only it enters no equation of motion
_POINT_INERTIA = 1e-9
_SITE_SIZE = 0.01


class MjcfExportError(ModelError):
    """A model element that the MJCF export cannot represent exactly."""


@dataclass(frozen=True, slots=True)
class _Hinge:
    """A planar body's angle: ``phi = atan2(z_j - z_i, x_j - x_i)`` (rad)."""

    joint: str
    i: tuple[int, int]  # q indices of (x_i, z_i)
    j: tuple[int, int]  # q indices of (x_j, z_j)
    length: float


@dataclass(frozen=True)
class CoordinateMap:
    """Natural coordinates ``q, qdot`` <-> MuJoCo's ``qpos, qvel``.

    ``slides[joint] = k``: the slide joint's position is ``q[k]`` (every exported body's
    reference position puts the joint's zero at the coordinate's zero). ``hinges``: the
    planar bodies' angles and the dependent coordinates of their second points. The
    joints' addresses in ``qpos`` are MuJoCo's (:meth:`bind`).
    """

    n: int
    slides: dict[str, int]
    hinges: tuple[_Hinge, ...]
    _adr: dict[str, int] = field(default_factory=dict, compare=False)

    @property
    def joints(self) -> tuple[str, ...]:
        """The names of the exported joints (one degree of freedom each)."""
        return (*self.slides, *(h.joint for h in self.hinges))

    def bind(self, qpos_address: dict[str, int]) -> CoordinateMap:
        """A copy that knows each joint's address in ``qpos`` (= in ``qvel``: every joint
        has one degree of freedom)."""
        missing = [j for j in self.joints if j not in qpos_address]
        if missing:
            raise ModelError(f"CoordinateMap: the MuJoCo model has no joints {missing}")
        return CoordinateMap(self.n, self.slides, self.hinges, dict(qpos_address))

    def _addresses(self) -> dict[str, int]:
        if self._adr:
            return self._adr
        return {j: k for k, j in enumerate(self.joints)}

    def to_mujoco(self, q: Any, qdot: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(qpos, qvel)`` of ``(q, qdot)``; the dependent coordinates only set the angle
        (a state off the constraints is projected onto them)."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        adr = self._addresses()
        qpos, qvel = np.zeros(len(adr)), np.zeros(len(adr))
        for joint, k in self.slides.items():
            qpos[adr[joint]], qvel[adr[joint]] = q[k], qd[k]
        for h in self.hinges:
            dx, dz = q[h.j[0]] - q[h.i[0]], q[h.j[1]] - q[h.i[1]]
            vx, vz = qd[h.j[0]] - qd[h.i[0]], qd[h.j[1]] - qd[h.i[1]]
            qpos[adr[h.joint]] = math.atan2(dz, dx)
            qvel[adr[h.joint]] = (dx * vz - dz * vx) / (dx * dx + dz * dz)
        return qpos, qvel

    def from_mujoco(self, qpos: Any, qvel: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qdot)`` of MuJoCo's state: on the geometric constraints by construction."""
        adr = self._addresses()
        q, qd = np.zeros(self.n), np.zeros(self.n)
        for joint, k in self.slides.items():
            q[k], qd[k] = qpos[adr[joint]], qvel[adr[joint]]
        for h in self.hinges:
            phi, w = qpos[adr[h.joint]], qvel[adr[h.joint]]
            c, s = math.cos(phi), math.sin(phi)
            q[h.j[0]], q[h.j[1]] = q[h.i[0]] + h.length * c, q[h.i[1]] + h.length * s
            qd[h.j[0]] = qd[h.i[0]] - h.length * s * w
            qd[h.j[1]] = qd[h.i[1]] + h.length * c * w
        return q, qd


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
@dataclass
class _Body:
    """One MuJoCo body under construction."""

    name: str
    pos: np.ndarray  # world position of the frame origin at qpos = 0
    joints: list[tuple[str, str, np.ndarray]] = field(default_factory=list)  # name, type, axis
    masses: list[tuple[float, np.ndarray, float]] = field(default_factory=list)  # m, c, I_y
    sites: dict[str, np.ndarray] = field(default_factory=dict)  # local positions


def _fmt(x: Any) -> str:
    return " ".join(repr(float(v) + 0.0) for v in np.atleast_1d(x))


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
        self.index = {c: k for k, c in enumerate(model.coordinates)}
        self.points: dict[str, Point] = {p.name: p for p in model.points}
        self.bodies: list[_Body] = []
        #: point reference -> (MuJoCo body or None for the world, local position)
        self.site_of: dict[str, tuple[_Body | None, np.ndarray]] = {}
        self.owner: dict[str, str] = {}  # coordinate -> the element whose joint it is
        self.slides: dict[str, int] = {}
        self.hinges: list[_Hinge] = []
        self.body_of_rigid: dict[str, _Body] = {}

    # -- helpers --
    def _own(self, coordinate: str, element: str) -> None:
        if coordinate in self.owner:
            raise MjcfExportError(
                f"MJCF export: {element} and {self.owner[coordinate]} share the coordinate "
                f"{coordinate!r}; MuJoCo gives each degree of freedom to one joint of one body "
                "(a coupling of two bodies needs a tree joint, which the export does not build)"
            )
        self.owner[coordinate] = element

    def _w(self, v: Any) -> np.ndarray:
        """A model-axes vector in MuJoCo's 3-D world frame."""
        return self.world @ np.asarray(v, dtype=float)

    # -- inertial elements --
    def rigid_bodies(self) -> None:
        for b in self.model.bodies:
            if isinstance(b, RigidBody2D):
                self._rigid(b)
            elif not isinstance(b, PointMass):
                raise MjcfExportError(
                    f"MJCF export: {type(b).__name__} {b.name!r} is not supported; the export "
                    "knows PointMass and RigidBody2D"
                )

    def _free_planar_point(self, b: RigidBody2D, ref: str, role: str) -> tuple[int, int]:
        p = self.points.get(ref)
        comps = () if p is None else p.components
        if p is None or not all(isinstance(c, str) for c in comps) or comps[0] == comps[1]:
            what = "is not a declared point" if p is None else f"has components {comps}"
            raise MjcfExportError(
                f"MJCF export: RigidBody2D {b.name!r}: its {role} point {ref!r} {what}; the "
                "export builds free planar bodies only (slide-x, slide-z, hinge-y), whose "
                "basic points move freely in the plane (a pinned or jointed body needs a "
                "hinge on the world or a tree joint, which the export does not build)"
            )
        return self.index[comps[0]], self.index[comps[1]]

    def _rigid(self, b: RigidBody2D) -> None:
        i = self._free_planar_point(b, b.first, "first")
        j = self._free_planar_point(b, b.second, "second")
        xi, zi = self.points[b.first].components
        xj, zj = self.points[b.second].components
        for c in (xi, zi, xj, zj):
            self._own(str(c), f"RigidBody2D {b.name!r}")
        body = _Body(b.name, np.zeros(3))
        body.joints += [
            (str(xi), "slide", np.array([1.0, 0, 0])),
            (str(zi), "slide", np.array([0, 0, 1.0])),
            (f"{b.name}.angle", "hinge", np.array([0, -1.0, 0])),
        ]
        self.slides[str(xi)], self.slides[str(zi)] = i
        self.hinges.append(_Hinge(f"{b.name}.angle", i, j, b.length))
        sign = 1.0 if b.zbar_side == "left" else -1.0

        def local(a: float, bb: float) -> np.ndarray:
            return np.array([a, 0.0, sign * bb])

        body.masses.append((b.mass, local(*b.com), b.inertia_com))
        body.sites[b.first] = np.zeros(3)
        body.sites[b.second] = np.array([b.length, 0.0, 0.0])
        for key, (a, bb) in {"C": b.com, **b.local_points}.items():
            body.sites[f"{b.name}.{key}"] = local(a, bb)
        for ref, pos in body.sites.items():
            self.site_of[ref] = (body, pos)
        self.bodies.append(body)
        self.body_of_rigid[b.name] = body

    def point_masses(self) -> None:
        for pm in self.model.bodies:
            if not isinstance(pm, PointMass):
                continue
            if pm.point in self.site_of:  # on a rigid body (or an earlier point mass)
                body, pos = self.site_of[pm.point]
                if body is not None:
                    body.masses.append((pm.mass, pos, 0.0))
                continue
            p = self.points.get(pm.point)
            if p is None:
                raise MjcfExportError(
                    f"MJCF export: PointMass {pm.name!r}: point {pm.point!r} is neither a "
                    "declared point nor a point of a rigid body"
                )
            coords = [(a, c) for a, c in zip(self.axes, p.components, strict=True)]
            free = [(a, c) for a, c in coords if isinstance(c, str)]
            if not free:  # a fixed point: its mass moves with no coordinate
                self.site_of[pm.point] = (None, self._w([float(c) for _, c in coords]))
                continue
            fixed = [0.0 if isinstance(c, str) else float(c) for _, c in coords]
            body = _Body(pm.name, self._w(fixed))
            for a, c in free:
                self._own(str(c), f"PointMass {pm.name!r}")
                axis = self._w([1.0 if b == a else 0.0 for b in self.axes])
                body.joints.append((str(c), "slide", axis))
                self.slides[str(c)] = self.index[str(c)]
            body.masses.append((pm.mass, np.zeros(3), 0.0))
            body.sites[pm.point] = np.zeros(3)
            self.site_of[pm.point] = (body, np.zeros(3))
            self.bodies.append(body)

    def other_points(self) -> None:
        """Sites of the remaining points: fixed ones in the world; a coordinate-valued
        point that no body carries is refused (MuJoCo has no massless freedoms)."""
        for ref in self.model.point_names:
            if ref in self.site_of:
                continue
            p = self.points.get(ref)
            if p is not None and all(not isinstance(c, str) for c in p.components):
                self.site_of[ref] = (None, self._w([float(c) for c in p.components]))
                continue
            raise MjcfExportError(
                f"MJCF export: point {ref!r} is not carried by a point mass or a rigid body "
                "(MuJoCo has no massless degrees of freedom)"
            )

    # -- constraints, actuators --
    def constraints(self) -> None:
        implied = {c.name for b in self.model.bodies for c in b.constraints()}
        for c in self.model.constraints:
            if c.name in implied:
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
                f"joins two separate bodies ({names[0]}, {names[1]}) that the export does "
                "not join by a tree joint; MuJoCo could only approximate it by a soft "
                "equality constraint"
            )

    def actuator_xml(self, actuator: ET.Element, tendon: ET.Element) -> list[str]:
        names = []
        for a in self.model.actuators:
            if isinstance(a, LinearDrive):
                if a.coordinate not in self.slides:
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
        self.rigid_bodies()
        self.point_masses()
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
        for body in self.bodies:
            el = ET.SubElement(world, "body", name=body.name, pos=_fmt(body.pos))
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
        cmap = CoordinateMap(md.n, dict(self.slides), tuple(self.hinges))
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
