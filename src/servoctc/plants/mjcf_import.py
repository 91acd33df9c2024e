r"""MJCF import: a MuJoCo model file (MJCF or URDF) as a servoctc model in natural coordinates.

:func:`from_mjcf` reads the file with MuJoCo itself (``mujoco.MjSpec.from_file`` and the
compiled ``MjModel``), so that includes, defaults, ``inertiafromgeom`` and URDF behave
exactly as in MuJoCo, and maps a **planar kinematic tree** (every hinge about the world's
``y`` axis, every slide along ``x`` or ``z``; :mod:`servoctc.plants.mjcf_planar`) to a
planar model in ``(x, z)`` as below, and any other tree (hinges that are not all about
``y``, ball and free joints) to a spatial model in ``(x, y, z)``
(:mod:`servoctc.plants.mjcf_spatial`: each weld group a
:class:`~servoctc.elements.RigidBody3D`, hinges and ball joints
:class:`~servoctc.elements.RevoluteJoint3D` and :class:`~servoctc.elements.BallJoint3D`).
The planar mapping:

* each MuJoCo body is a point at its frame origin, named after the body; bodies welded
  together (no joint between them) are one rigid body, and bodies welded to the world are
  fixed points;
* a body (its weld group) that only translates -- a root body on slide joints, the cart of
  a cart-pole -- is a :class:`~servoctc.elements.PointMass` (``<body>_mass``) at its
  origin: its origin's coordinates are ``x_<body>``, ``z_<body>`` along its slides, its
  other component the fixed number;
* a body that turns is a :class:`~servoctc.elements.RigidBody2D` (``<body>_body``) whose
  first basic point is its origin (its hinge's anchor: the parent's point there) and whose
  second basic point, with coordinates ``x_<point>``, ``z_<point>`` of its own, is the
  origin of its first hinged child body (the next joint of a chain), else its first site,
  else its centre of mass (``<body>_com``); its other sites and welded bodies are its local
  points (``"<body>_body.<site>"``); mass, centre of mass and the moment of inertia about
  the ``y`` axis through it come from the compiled model (``body_mass``, ``body_ipos``,
  ``body_inertia``, ``body_iquat``), summed over the weld group;
* gravity is MuJoCo's full vector ``<option gravity>`` (its ``x`` and ``z`` components;
  its ``y`` component acts along the hinges and does no work);
* a hinge's ``damping``, ``stiffness`` and ``springref`` are a
  :class:`~servoctc.elements.JointSpringDamper` (named after the joint), its ``armature`` a
  :class:`~servoctc.elements.JointArmature` (``<joint>_armature``) when its parent does
  not turn; a slide's are a :class:`~servoctc.elements.CoordinateForce` and a
  :class:`~servoctc.elements.CoordinateInertia`;
* a ``motor`` (a fixed-gain actuator without dynamics or bias) on a joint is an input named
  after the actuator whose value is MuJoCo's ``ctrl``: a
  :class:`~servoctc.elements.JointTorque` of gear ``gain * gear`` on a hinge, a
  :class:`~servoctc.elements.LinearDrive` of that gear on a slide; ``ctrlrange`` is kept
  as the input's limits (:attr:`ImportedMjcf.ctrl_range`; MuJoCo clamps ``ctrl`` to it);
* a ``motor`` on a spatial tendon through exactly two sites is a
  :class:`~servoctc.elements.Cable` named after the actuator between the two sites' points,
  of gear ``-gain * gear`` so that its input is ``ctrl`` (MuJoCo's tendon force lengthens
  the tendon: a pulling cable is a negative ``ctrl``); the tendon's stiffness,
  ``springlength`` and damping a :class:`~servoctc.elements.SpringDamper` named after it;
  in planar and spatial trees alike (:mod:`.mjcf_tendon`, which says what it refuses).

Sign conventions: servoctc's angles are counter-clockwise in the x-right, z-up view, a
rotation about ``-y``; a hinge of axis ``+y`` turns the other way, ``s = -a_y`` with ``a``
the hinge's world axis, and ``qpos = qpos0 + s (theta - theta0)`` with ``theta`` the
relative angle of the bodies' x-bar axes (:mod:`servoctc.elements.joints`) and ``theta0``
its value at MuJoCo's ``qpos0``.

What cannot be represented exactly is refused by name, in one line
(:class:`MjcfImportError`, exit code 2): equality constraints other than a ``connect``
between two bodies of a planar tree (which closes a loop: :mod:`.mjcf_equality`), contacts
that can happen (contact and constraint flags on, and two geoms of different bodies whose
``contype`` and ``conaffinity`` match, or an explicit contact pair), actuators other than
motors (position and velocity servos, actuator dynamics) or not on a joint or a tendon,
tendons other than two-site spatial ones (fixed tendons, wrapping, pulleys, limits,
friction: :mod:`.mjcf_tendon`), a slide on a body that is not a root (planar) or in a
spatial tree, a hinge away from its body's origin (planar), a branch (planar: a second
hinged child away from both basic points of its parent), friction loss, fluid forces,
gravity compensation, an armature between two turning bodies. A limited joint is warned
about: servoctc does not model joint limits (MuJoCo applies them where the motion reaches
them).

The maps between natural coordinates and MuJoCo's ``qpos, qvel`` are CasADi functions
generated from the planar kinematics (``to_natural``: the points' positions as functions
of ``qpos``, their rates through the Jacobian; ``to_mujoco``: slides from the origins'
coordinates, hinge angles from ``atan2`` of the bodies' x-bar axes, rates through the
Jacobian), called through :class:`~servoctc._core.fastcall.FastFunction`: no per-element
Python on the real-time path.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .._core.errors import ConfigError
from ..model import Model
from .import_map import ImportMap
from .mjcf_common import ImportedMjcf, MjcfImportError, disabled, import_error
from .mjcf_equality import check_equalities, is_spatial
from .mjcf_planar import PlanarImporter
from .mjcf_spatial import SpatialImporter
from .mjcf_tendon import check_tendons, is_tendon_actuator
from .mujoco_plant import MujocoPlant, import_mujoco

__all__ = ["ImportMap", "ImportedMjcf", "MjcfImportError", "MujocoFilePlant", "from_mjcf"]


def _compile(path: Path) -> tuple[Any, Any, str]:
    mujoco = import_mujoco("servoctc.from_mjcf (model import)")
    if not path.is_file():
        raise ConfigError(f"MJCF import: {str(path)!r} is not a file")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        m = spec.compile()
    except Exception as exc:  # MuJoCo's own message, in one line
        msg = " ".join(str(exc).split())
        raise import_error(path, f"MuJoCo cannot load it: {msg}") from None
    return mujoco, m, str(spec.modelname or "")


def _check_unsupported(path: Path, mujoco: Any, m: Any, name: Any, spatial: bool) -> None:
    """Refuse by name what the import cannot represent exactly (module docstring)."""
    fail = lambda msg: import_error(path, msg)  # noqa: E731
    check_equalities(mujoco, m, name, fail, spatial=spatial)  # mjcf_equality
    check_tendons(mujoco, m, name, fail)  # mjcf_tendon: two-site spatial tendons only
    contacts_on = not (disabled(mujoco, m, "CONSTRAINT") or disabled(mujoco, m, "CONTACT"))
    if contacts_on and m.npair:
        raise import_error(
            path, f"contact pair {name('pair', 0)!r} is enabled; servoctc has no contacts"
        )
    if contacts_on:
        weld, parent = m.body_weldid, m.body_parentid
        excluded = {int(s) for s in m.exclude_signature} if m.nexclude else set()
        for i in range(m.ngeom):
            for j in range(i + 1, m.ngeom):
                bi, bj = int(m.geom_bodyid[i]), int(m.geom_bodyid[j])
                wi, wj = int(weld[bi]), int(weld[bj])
                if wi == wj:
                    continue
                pi, pj = int(weld[parent[wi]]), int(weld[parent[wj]])
                filtered = not disabled(mujoco, m, "FILTERPARENT")
                if filtered and ((pi == wj and wj) or (pj == wi and wi)):
                    continue
                if ((min(bi, bj) << 16) + max(bi, bj)) in excluded:
                    continue
                if (m.geom_contype[i] & m.geom_conaffinity[j]) or (
                    m.geom_contype[j] & m.geom_conaffinity[i]
                ):
                    raise import_error(
                        path,
                        f"contacts are enabled between geoms {name('geom', i)!r} and "
                        f"{name('geom', j)!r}; servoctc has no contacts (disable them: "
                        '<flag contact="disable"/>, or contype/conaffinity 0)',
                    )
    for j in range(m.njnt):
        dof = int(m.jnt_dofadr[j])
        if m.dof_frictionloss[dof] > 0:
            raise import_error(path, f"joint {name('joint', j)!r} has frictionloss; not supported")
    if m.opt.density > 0 or m.opt.viscosity > 0 or np.any(m.opt.wind != 0):
        raise import_error(path, "fluid forces (density, viscosity, wind) are not supported")
    if np.any(m.body_gravcomp != 0):
        k = int(np.flatnonzero(m.body_gravcomp)[0])
        raise import_error(path, f"body {name('body', k)!r} has gravcomp; not supported")
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT) and not (
            is_tendon_actuator(mujoco, m, a)
        ):
            raise import_error(
                path, f"actuator {name('actuator', a)!r} does not act on a joint or a tendon"
            )
        motor = (
            int(m.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
            and int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
            and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
        )
        if not motor:
            raise import_error(
                path,
                f"actuator {name('actuator', a)!r} is not a motor (a position or velocity "
                "servo, or actuator dynamics); servoctc's inputs are forces and torques",
            )


def from_mjcf(path: str | Path) -> ImportedMjcf:
    """The servoctc model of the MuJoCo file ``path`` and the maps between its natural
    coordinates and MuJoCo's (module docstring). Raises :class:`MjcfImportError` naming
    what cannot be represented exactly."""
    path = Path(path)
    mujoco, m, model_name = _compile(path)
    obj = {k: getattr(mujoco.mjtObj, f"mjOBJ_{k.upper()}") for k in ("body", "joint", "site")}
    obj.update(
        equality=mujoco.mjtObj.mjOBJ_EQUALITY,
        tendon=mujoco.mjtObj.mjOBJ_TENDON,
        pair=mujoco.mjtObj.mjOBJ_PAIR,
        geom=mujoco.mjtObj.mjOBJ_GEOM,
        actuator=mujoco.mjtObj.mjOBJ_ACTUATOR,
    )

    def name(kind: str, k: int) -> str:
        return mujoco.mj_id2name(m, obj[kind], k) or f"{kind} #{k}"

    spatial = is_spatial(mujoco, m)
    _check_unsupported(path, mujoco, m, name, spatial)
    if spatial:
        return SpatialImporter(path, mujoco, m, name).build(model_name)
    return PlanarImporter(path, mujoco, m, name).build(model_name)


class MujocoFilePlant(MujocoPlant):
    """MuJoCo simulating the user's own MJCF file (not the re-export) as the plant of the
    model imported from it (:func:`from_mjcf`; ``[plant] kind = "mujoco"`` with ``mjcf =
    "ROBOT.xml"``): each step maps ``(q, qdot)`` to ``(qpos, qvel)`` with the import's map
    (hinge angles unwrapped next to the previous step's), sets ``ctrl = u`` (MuJoCo clamps it
    to ``ctrlrange``), takes ``substeps`` RK4 steps of ``h / substeps`` and maps back.

    ``model`` must be the import of the file, or that model with outputs added (the same
    coordinates, inputs and mass matrix); otherwise a :class:`~servoctc.ConfigError`."""

    def __init__(self, model: Model, mjcf: str | Path, *, substeps: int = 1) -> None:
        from .._core.validate import integer

        owner = "MujocoFilePlant"
        if not isinstance(model, Model):
            raise ConfigError(f"{owner}: model must be a Model, got {type(model).__name__}")
        self.substeps = integer(owner, "substeps", substeps, 1, error=ConfigError)
        mujoco = import_mujoco(f"{owner} (plant.mjcf)")
        self._mujoco = mujoco
        self.model = model
        self.unilateral_cables = True
        self.source = from_mjcf(mjcf)
        imp = self.source.model
        same = (
            imp.coordinates == model.coordinates
            and imp.input_names == model.input_names
            and np.allclose(imp.M, model.M, rtol=1e-12, atol=0)
        )
        if not same:
            raise ConfigError(
                f"{owner}: model {model.name!r} is not the import of {Path(mjcf).name} "
                f"(coordinates {list(imp.coordinates)}, inputs {list(imp.input_names)}); "
                f"start from `servoctc model import {Path(mjcf).name}`"
            )
        self.mj_model = mujoco.MjModel.from_xml_path(str(self.source.path))
        self.mj_model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        self.mj_data = mujoco.MjData(self.mj_model)
        self.coordinates = self.source.map
        self.export = None
        self._h: float | None = None
        d = self.mj_data
        self._views = (d.qpos, d.qvel, d.ctrl)
        self._mj_step = mujoco.mj_step
        self._to_mj, self._to_nat, arrays = self.coordinates.bind(d.qpos, d.qvel)
        self._q, self._qd, self._last, self._qo, self._qdo = arrays
        self._last[:] = self.mj_model.qpos0
        self._near = self._last  # the C loop unwraps next to it too

    def step(self, q: Any, qdot: Any, u: Any, h: float) -> tuple[np.ndarray, np.ndarray]:
        from .._core.errors import SimulationError

        m = self.mj_model
        if h != self._h:
            m.opt.timestep = h / self.substeps
            self._h = h
        qpos, qvel, ctrl = self._views
        self._q[:], self._qd[:] = q, qdot
        self._to_mj.trigger()  # qpos, qvel of q, qdot (the hinges next to the last step's)
        ctrl[:] = u
        self._mj_step(m, self.mj_data, self.substeps)
        if not math.isfinite(float(qpos.sum() + qvel.sum())):
            raise SimulationError("the MuJoCo plant's state is not finite", t=float("nan"))
        self._last[:] = qpos
        self._to_nat.trigger()
        return self._qo.copy(), self._qdo.copy()

    def site_positions(self, q: Any, qdot: Any | None = None) -> dict[str, np.ndarray]:
        """World positions (x, z) of the file's bodies and sites as MuJoCo computes them at
        ``q``, by the point reference of each (:attr:`ImportedMjcf.body_points`,
        ``site_points``)."""
        m, d = self.mj_model, self.mj_data
        qd = np.zeros(self.model.n) if qdot is None else qdot
        d.qpos[:], d.qvel[:] = self.coordinates.to_mujoco(q, qd, near=self._last)
        self._mujoco.mj_kinematics(m, d)
        out = {}
        for kind, table, arr in (
            (self._mujoco.mjtObj.mjOBJ_BODY, self.source.body_points, d.xpos),
            (self._mujoco.mjtObj.mjOBJ_SITE, self.source.site_points, d.site_xpos),
        ):
            for nm, ref in table.items():
                k = self._mujoco.mj_name2id(m, kind, nm)
                out[ref] = np.array([arr[k][0], arr[k][2]])
        return out

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "mjcf": str(self.source.path)}
