r"""MJCF export: a servoctc model as a MuJoCo model, and the map between their coordinates.

servoctc describes a robot in *natural coordinates* ``q`` (point positions) with geometric
constraints ``phi(q) = 0``; MuJoCo describes it in *joint coordinates* ``qpos`` with the
constraints built into its joints. :func:`to_mjcf` writes the MJCF of a model and the
:class:`~servoctc.plants.coordinate_map.CoordinateMap` between the two.

Each element type exports itself, in its own module, through the :class:`MjcfContext`
passed to it (MuJoCo bodies, joints, sites, tendons and motors; the elements import
nothing of this module):

* an inertial element places itself in MuJoCo's tree of bodies with
  ``mjcf_place(ctx, root=...)`` (:mod:`servoctc.plants.mjcf_tree`: a point mass joins
  the body that carries its point, or hangs as a pendulum's bob, or is a root on slide
  joints; a planar rigid body hangs on a hinge at its first point, or is a root free in
  the plane; a spatial rigid body is a root on a free joint, or the child of its spatial
  joint's parent on a hinge or ball joint: spatial chains, offset hinges, branches);
* a constraint that a body does not imply, and that did not become a hinge, checks itself
  with ``mjcf(ctx)`` (a distance is exact only inside one MuJoCo body; a
  :class:`~servoctc.elements.PointCoincidence` that closes a loop writes a ``connect``
  between its points' sites with :meth:`MjcfContext.connect`, as stiff as MuJoCo allows);
  a constraint that can become a pendulum's hinge says so with ``mjcf_rod()``;
* an actuator writes its motor (and tendon) with ``mjcf(ctx)``: a linear drive a
  ``motor`` on its slide joint (gear 1); a cable a spatial tendon through the sites of its
  ends with a ``motor`` of gear -1 (MuJoCo's tendon force is positive when it lengthens
  the tendon, a cable's tension pulls its ends together) and ``ctrlrange = [0, inf]``
  (MuJoCo clamps a negative tension to zero, as a slack cable would;
  ``unilateral_cables=False`` leaves the range open: a cable that can push, like
  servoctc's own plant's); a thruster a ``motor`` on the site of its local point, gear =
  the body-fixed direction in the site's frame (the body's ``mjcf_frame_vector``:
  ``(d_x, 0, +-d_z)`` on a planar body, ``(d_1, d_2, d_3)`` in ``e1, e2, e3`` on a
  spatial one);
* gravity is ``<option gravity>``.

An element type with no exporter is refused by name (``"MJCF export: Winch 'hoist' is not
supported; the export knows PointMass, RigidBody2D and RigidBody3D"``); so is a force
element (a spring, a damper, a coordinate force) without one: MuJoCo would simulate the
model without it.

A ``pose`` given to :func:`to_mjcf` (the CLI gives the model file's ``reference_pose``) is
the keyframe ``"reference_pose"``. Every point of the model (declared points, body points,
centres of mass) is a site of the same name, so that MuJoCo's ``site_xpos`` gives the world
positions to compare with :meth:`servoctc.Model.positions`. Planar models map ``(x, z)`` to
MuJoCo's ``(x, 0, z)``; spatial models use ``(x, y, z)``. A spatial rigid body's
``<inertial>`` has the body's mass, its CoG and ``fullinertia`` = the tensor about the CoG
in its local axes (point masses on its points merged by the parallel-axis theorem).

What MuJoCo cannot represent exactly, with this export, is refused with
:class:`MjcfExportError` (a :class:`~servoctc.ModelError`) naming the element and why: a
distance constraint between two bodies that do not form a tree joint (a closed chain such
as a four-bar: MuJoCo could only approximate it by a soft equality constraint), a rigid
body that is neither free nor hinged at its first point, a coordinate shared by two
bodies, a drive on a dependent coordinate, a point that no mass carries, element types it
does not know, a spatial body whose basic points are not its own (fixed, partly fixed or
shared with another body: that would be a joint between bodies, which the export does not
map).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import numpy as np

from ..model import Model
from .coordinate_map import (  # noqa: F401 - the map's names, importable from here as before
    CoordinateMap,
    Frame,
    Term,
    nearest_rotation,
    quaternion,
    rotation,
    spatial_coordinates,
    spatial_pose,
)
from .mjcf_tree import BodyTree, MjcfExportError, known_types

__all__ = [
    "CoordinateMap",
    "MjcfContext",
    "MjcfExport",
    "MjcfExportError",
    "to_mjcf",
    "write_mjcf",
]

#: rotational inertia (kg m^2) of a point mass's body, which MuJoCo requires positive: with
#: slide joints only it enters no equation of motion; on a hinge (a pendulum's bob) it adds
#: 1e-12 kg m^2 to the bob's m L^2
_POINT_INERTIA = 1e-12
_SITE_SIZE = 0.01
#: the name of the keyframe of the pose given to :func:`to_mjcf`
_POSE_KEY = "reference_pose"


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
#: the impedance of an exported connect: MuJoCo's largest (mjMAXIMP), at every violation
_CONNECT_SOLIMP = "0.9999 0.9999 0.001 0.5 2"


def _fmt(x: Any) -> str:
    return " ".join(repr(float(v) + 0.0) for v in np.atleast_1d(x))


class MjcfContext(BodyTree):
    """The MJCF under construction, as the elements' exporters see it: the tree of bodies
    (:class:`~servoctc.plants.mjcf_tree.BodyTree`: what ``mjcf_place`` calls, and the
    queries ``is_slide``, ``body_of``, ``distance``, ``rigid_body``), and for the
    actuators' ``mjcf`` :meth:`spatial_tendon`, :meth:`motor` and the option
    ``unilateral_cables``; ``error(message)`` is the :class:`MjcfExportError` to raise."""

    def __init__(
        self, model: Model, timestep: float, unilateral_cables: bool, pose: Any = None
    ) -> None:
        super().__init__(model)
        self.timestep = timestep
        self.unilateral_cables = unilateral_cables
        self.pose = None if pose is None else model.coordinate_vector(pose, "pose")
        self.actuator = ET.Element("actuator")
        self.tendon = ET.Element("tendon")
        self.equality = ET.Element("equality")

    # -- actuators --
    def spatial_tendon(self, name: str, sites: tuple[str, ...]) -> str:
        """A spatial tendon ``name`` through the sites of the points ``sites``."""
        sp = ET.SubElement(self.tendon, "spatial", name=name, width="0.003")
        for ref in sites:
            ET.SubElement(sp, "site", site=ref)
        return name

    def motor(self, name: str, *, gear: Any, one_sided: bool = False, **target: str) -> None:
        """A ``motor`` named ``name`` on its ``target`` (``joint=``, ``tendon=`` or
        ``site=``) with ``gear`` (text, or numbers); ``one_sided``: its control is limited
        to ``>= 0`` when the export's ``unilateral_cables`` is set."""
        attrib = {"name": name, **target, "gear": gear if isinstance(gear, str) else _fmt(gear)}
        if one_sided and self.unilateral_cables:
            attrib.update(ctrllimited="true", ctrlrange="0 inf")
        ET.SubElement(self.actuator, "motor", attrib)

    def connect(self, name: str, first: str, second: str) -> None:
        """A ``connect`` equality ``name`` between the sites of the points ``first`` and
        ``second`` (a loop-closing joint). MuJoCo enforces it softly; servoctc's constraint
        is exact, so it is written as stiff as MuJoCo allows: ``solref`` time constant
        ``2 timestep`` (the smallest MuJoCo accepts), ``solimp`` 0.9999 (its largest
        impedance)."""
        ET.SubElement(
            self.equality,
            "connect",
            name=name,
            site1=first,
            site2=second,
            solref=f"{2 * self.timestep!r} 1",
            solimp=_CONNECT_SOLIMP,
        )

    def constraints(self) -> None:
        """Each constraint that no body implies and that did not become a hinge checks
        itself (``mjcf``); one with no exporter is refused."""
        for c in self.model.constraints:
            if c.name in self.implied or c.name in self.consumed:
                continue
            export = getattr(c, "mjcf", None)
            if not callable(export):
                raise self.error(f"constraint {c.name!r} ({type(c).__name__}) is not supported")
            export(self)

    def forces(self) -> None:
        """Each force element exports itself (``mjcf``); one with no exporter is refused:
        MuJoCo would simulate the model without it (a spring left out is a wrong plant, not
        an approximation)."""
        for f in getattr(self.model, "forces", ()):
            export = getattr(f, "mjcf", None)
            if not callable(export):
                raise self.error(
                    f"force element {f.name!r} ({type(f).__name__}) is not supported; MuJoCo "
                    "would simulate the model without it (use the Baumgarte plant)"
                )
            export(self)

    def actuators(self) -> list[str]:
        """Each actuator's motor (``mjcf``), in input order; one with no exporter is
        refused."""
        names = []
        for a in self.model.actuators:
            export = getattr(a, "mjcf", None)
            if not callable(export):
                raise self.error(
                    f"actuator {a.name!r} ({type(a).__name__}) is not supported; the export "
                    f"knows {known_types('actuator', 'mjcf')}"
                )
            export(self)
            names.append(a.name)
        return names

    # -- XML --
    def build(self) -> MjcfExport:
        self.tree()
        self.other_points()
        self.constraints()
        self.forces()
        md = self.model
        root = ET.Element("mujoco", model=md.name)
        ET.SubElement(root, "compiler", angle="radian", autolimits="true")
        opt = ET.SubElement(
            root,
            "option",
            timestep=repr(float(self.timestep)),
            integrator="RK4",
            gravity=_fmt(self.to_world(md.gravity.vector(self.axes))),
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
            if body.rot is not None:
                el.set("quat", _fmt(quaternion(body.rot)))
            elements[id(body)] = el
            for name, kind, axis in body.joints:
                extra = {k: repr(float(x)) for k, x in self.joint_attrib.get(name, {}).items()}
                at = {"pos": _fmt(body.joint_pos[name])} if name in body.joint_pos else {}
                if kind != "ball":
                    at["axis"] = _fmt(axis)
                ET.SubElement(el, "joint", name=name, type=kind, **at, **extra)
            if body.free:
                ET.SubElement(el, "freejoint", name=f"{body.name}.free")
            if body.free or body.spatial:
                m, c, tensor = _combine_spatial(body.masses)
                full = tensor[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]  # xx yy zz xy xz yz
                ET.SubElement(el, "inertial", pos=_fmt(c), mass=repr(m), fullinertia=_fmt(full))
            else:
                m, c, inertia = _combine(body.masses)
                diag = (
                    np.full(3, _POINT_INERTIA)
                    if inertia <= 0
                    else np.array([inertia / 2, inertia, inertia / 2])
                )
                ET.SubElement(el, "inertial", pos=_fmt(c), mass=repr(m), diaginertia=_fmt(diag))
            for ref, pos in body.sites.items():
                ET.SubElement(el, "site", name=ref, pos=_fmt(pos), size=repr(_SITE_SIZE))
        names = self.actuators()
        if len(self.equality):
            root.append(self.equality)
        if len(self.tendon):
            root.append(self.tendon)
        if len(self.actuator):
            root.append(self.actuator)
        head = (
            f"<!-- MJCF of servoctc model {md.name!r}, written by servoctc.plants.to_mjcf. "
            f"Coordinates: {', '.join(md.coordinates)}. -->\n"
        )
        cmap = self.coordinate_map()
        missing = [c for c in md.coordinates if c not in self.owner]
        if missing:
            raise self.error(
                f"coordinates {missing} of model {md.name!r} are not the "
                "coordinates of a point mass or a rigid body's basic point"
            )
        if self.pose is not None:
            qpos, _ = cmap.to_mujoco(self.pose, np.zeros(md.n))
            keys = ET.SubElement(root, "keyframe")
            ET.SubElement(keys, "key", name=_POSE_KEY, qpos=_fmt(qpos))
        ET.indent(root)
        xml = head + ET.tostring(root, encoding="unicode") + "\n"
        return MjcfExport(xml, cmap, tuple(md.point_names), tuple(names))


def _combine(masses: list[tuple[float, np.ndarray, float]]) -> tuple[float, np.ndarray, float]:
    """Total mass, centre of mass and moment of inertia about the y axis through it of
    point masses and planar bodies (``(m, c, I_y about c)``) in one body frame."""
    m = sum(mi for mi, _, _ in masses)
    c = sum((mi * ci for mi, ci, _ in masses), np.zeros(3)) / m
    inertia = sum(Ii + mi * ((ci[0] - c[0]) ** 2 + (ci[2] - c[2]) ** 2) for mi, ci, Ii in masses)
    rigid = any(Ii > 0 for _, _, Ii in masses)
    return m, c, float(inertia) if rigid else 0.0


def _combine_spatial(
    masses: list[tuple[float, np.ndarray, Any]],
) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass, centre of mass and inertia tensor about it (body axes) of a spatial body
    and the point masses merged into it (parallel axes: ``I + m (|d|^2 1 - d d^T)``)."""
    m = sum(mi for mi, _, _ in masses)
    c = sum((mi * ci for mi, ci, _ in masses), np.zeros(3)) / m
    tensor = np.zeros((3, 3))
    for mi, ci, Ii in masses:
        d = ci - c
        tensor += np.asarray(Ii, dtype=float) + mi * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return m, c, 0.5 * (tensor + tensor.T)


def to_mjcf(
    model: Model, *, timestep: float = 0.01, unilateral_cables: bool = True, pose: Any = None
) -> MjcfExport:
    """The MJCF of ``model`` and the map between its coordinates and MuJoCo's.

    ``timestep`` (s) is written into ``<option>`` (:class:`~servoctc.plants.MujocoPlant`
    sets its own, ``h / substeps``). ``unilateral_cables``: a cable's tension is limited
    to ``>= 0`` (default; MuJoCo clamps a negative one to zero). ``pose``: natural
    coordinates ``q`` (e.g. a model file's ``reference_pose``) written as the keyframe
    ``"reference_pose"`` (its ``qpos``; MuJoCo's own default pose has every slide and
    hinge at zero and every free body at the world origin). Raises
    :class:`MjcfExportError` for an element that MuJoCo cannot represent exactly (see the
    module docstring).
    """
    if not isinstance(model, Model):
        raise MjcfExportError(f"to_mjcf: expected a servoctc Model, got {type(model).__name__}")
    return MjcfContext(model, timestep, bool(unilateral_cables), pose).build()


def write_mjcf(
    model: Model,
    path: str | Path,
    *,
    timestep: float = 0.01,
    unilateral_cables: bool = True,
    pose: Any = None,
) -> Path:
    """Write the MJCF of ``model`` to ``path`` (see :func:`to_mjcf`)."""
    return to_mjcf(model, timestep=timestep, unilateral_cables=unilateral_cables, pose=pose).write(
        path
    )
