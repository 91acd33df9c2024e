r"""MJCF import: a MuJoCo model file (MJCF or URDF) as a servoctc model in natural coordinates.

:func:`from_mjcf` reads the file with MuJoCo itself (``mujoco.MjSpec.from_file`` and the
compiled ``MjModel``), so that includes, defaults, ``inertiafromgeom`` and URDF behave
exactly as in MuJoCo, and maps a **planar kinematic tree** (every hinge about the world's
``y`` axis, every slide along ``x`` or ``z``) to a planar model in ``(x, z)``:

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
  as the input's limits (:attr:`ImportedMjcf.ctrl_range`; MuJoCo clamps ``ctrl`` to it).

Sign conventions: servoctc's angles are counter-clockwise in the x-right, z-up view, a
rotation about ``-y``; a hinge of axis ``+y`` turns the other way, ``s = -a_y`` with ``a``
the hinge's world axis, and ``qpos = qpos0 + s (theta - theta0)`` with ``theta`` the
relative angle of the bodies' x-bar axes (:mod:`servoctc.elements.joints`) and ``theta0``
its value at MuJoCo's ``qpos0``.

What cannot be represented exactly is refused by name, in one line
(:class:`MjcfImportError`, exit code 2): equality constraints other than a ``connect``
between two bodies of a planar tree (which closes a loop: :mod:`.mjcf_equality`), contacts
that can happen
(contact and constraint flags on, and two geoms of different bodies whose ``contype`` and
``conaffinity`` match, or an explicit contact pair), actuators other than motors
(position and velocity servos, actuator dynamics) or not on a joint, tendons, ball and free
joints (spatial trees), joints out of the plane, a slide on a body that is not a root,
a hinge away from its body's origin, a branch (a second hinged child away from both basic
points of its parent), friction loss, fluid forces, gravity compensation, an armature
between two turning bodies. A limited joint is warned about: servoctc does not model joint
limits (MuJoCo applies them where the motion reaches them).

The maps between natural coordinates and MuJoCo's ``qpos, qvel`` are CasADi functions
generated from the planar kinematics (``to_natural``: the points' positions as functions
of ``qpos``, their rates through the Jacobian; ``to_mujoco``: slides from the origins'
coordinates, hinge angles from ``atan2`` of the bodies' x-bar axes, rates through the
Jacobian), called through :class:`~servoctc._core.fastcall.FastFunction`: no per-element
Python on the real-time path.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ConfigError, ModelError
from .._core.fastcall import FastFunction
from ..model import Model
from .mjcf_equality import check_equalities, connect_constraints
from .mujoco_plant import BoundFunction as _Bound
from .mujoco_plant import MujocoPlant, import_mujoco

__all__ = ["ImportMap", "ImportedMjcf", "MjcfImportError", "MujocoFilePlant", "from_mjcf"]

_EPS = 1e-9


def _off(mujoco: Any, m: Any, flag: str) -> bool:
    """Whether MuJoCo's ``<flag {flag}="disable"/>`` is set in ``m``."""
    return bool(m.opt.disableflags & int(getattr(mujoco.mjtDisableBit, f"mjDSBL_{flag}")))


class MjcfImportError(ModelError):
    """An element of an MJCF file that servoctc cannot represent exactly."""


def _ident(name: str, fallback: str, taken: set[str]) -> str:
    """``name`` made an identifier (other characters become ``_``), unique in ``taken``."""
    s = re.sub(r"\W", "_", name or "") or fallback
    if s[0].isdigit():
        s = f"_{s}"
    out, k = s, 2
    while out in taken:
        out, k = f"{s}_{k}", k + 1
    taken.add(out)
    return out


@dataclass(eq=False)
class _Group:
    """A weld group: the bodies that move as one, rooted at the MuJoCo body ``root``."""

    root: int
    bodies: list[int]
    parent: _Group | None
    name: str  # the root body's point name
    slides: list[tuple[int, int, float]] = field(default_factory=list)  # joint, axis, sign
    hinge: tuple[int, float] | None = None  # joint, sign s
    origin0: np.ndarray = field(default_factory=lambda: np.zeros(2))
    first: str = ""  # the point names of the basic points (turning groups)
    second: str = ""
    second0: np.ndarray = field(default_factory=lambda: np.zeros(2))
    element: str = ""  # the inertial element's name
    theta0: float = 0.0  # the relative angle of its x-bar axis at qpos0

    @property
    def turns(self) -> bool:
        return self.hinge is not None or (self.parent is not None and self.parent.turns)


@dataclass(frozen=True)
class ImportMap:
    """Natural coordinates ``q, qdot`` <-> MuJoCo's ``qpos, qvel`` of an imported file,
    generated from CasADi expressions (module docstring): ``natural(qpos, qvel) -> (q,
    qdot)`` and ``mujoco(q, qdot, near) -> (qpos, qvel)``, whose hinge angles are the ones
    next to those of ``near`` (a previous ``qpos``: a joint that has turned more than half
    a turn keeps its count of turns; MuJoCo's ``qpos0`` when not given). ``hinges``: the
    indices of the hinge joints in ``qpos``."""

    n: int
    nq: int
    qpos0: np.ndarray
    hinges: np.ndarray
    natural: ca.Function
    mujoco: ca.Function
    _fast: dict[str, FastFunction] = field(default_factory=dict, compare=False)

    def _call(self, key: str, *args: Any) -> tuple[np.ndarray, np.ndarray]:
        f = self._fast.get(key)
        if f is None:
            f = self._fast[key] = FastFunction(self.natural if key == "n" else self.mujoco)
        x, y = f(*(np.asarray(a, dtype=float) for a in args))
        return x.copy(), y.copy()

    def to_natural(self, qpos: Any, qvel: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qdot)`` of MuJoCo's ``(qpos, qvel)``: on the geometric constraints."""
        return self._call("n", qpos, qvel)

    def to_mujoco(
        self, q: Any, qdot: Any, near: Any | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(qpos, qvel)`` of ``(q, qdot)``; the hinge angles next to ``near``'s."""
        return self._call("m", q, qdot, self.qpos0 if near is None else near)

    def bind(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[Any, Any, tuple[np.ndarray, ...]]:
        """Both maps bound to MuJoCo's own ``qpos``, ``qvel`` (MjData's arrays): ``(to_mj,
        to_nat, (q, qdot, near, q_out, qdot_out))``; ``to_mj.trigger()`` maps the arrays
        ``q``, ``qdot`` (hinges next to ``near``) into ``qpos``, ``qvel``,
        ``to_nat.trigger()`` maps those back into ``q_out``, ``qdot_out`` (the plant's step,
        with no allocation)."""
        arrays = tuple(np.zeros(k) for k in (self.n, self.n, self.nq, self.n, self.n))
        q, qd, near, qo, qdo = arrays
        to_mj = _Bound(self.mujoco, [q, qd, near], [qpos, qvel])
        to_nat = _Bound(self.natural, [qpos, qvel], [qo, qdo])
        return to_mj, to_nat, arrays

    def functions(self) -> tuple[ca.Function, ca.Function]:
        """The maps as CasADi functions, ``(mujoco, natural)`` (the MuJoCo plant's C loop)."""
        return self.mujoco, self.natural

    # the CoordinateMap interface of MujocoPlant
    from_mujoco = to_natural


@dataclass(frozen=True)
class ImportedMjcf:
    """What :func:`from_mjcf` returns.

    ``model`` is the :class:`~servoctc.Model` (no outputs), ``data`` its model file as a
    dict (``text`` the TOML written by ``servoctc model import``), ``reference_pose`` the
    natural coordinates of MuJoCo's ``qpos0``, ``body_points`` and ``site_points`` the
    point reference of each MuJoCo body and site (by MuJoCo name), ``ctrl_range`` the
    ``ctrlrange`` of each limited input, ``warnings`` what the import warns about."""

    path: Path
    model: Model
    data: dict[str, Any]
    reference_pose: np.ndarray
    body_points: dict[str, str]
    site_points: dict[str, str]
    ctrl_range: dict[str, tuple[float, float]]
    warnings: tuple[str, ...]
    map: ImportMap

    def to_natural(self, qpos: Any, qvel: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qdot)`` of MuJoCo's ``(qpos, qvel)``."""
        return self.map.to_natural(qpos, qvel)

    def to_mujoco(self, q: Any, qdot: Any) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's ``(qpos, qvel)`` of ``(q, qdot)``."""
        return self.map.to_mujoco(q, qdot)

    @property
    def text(self) -> str:
        """The model file (TOML): a header naming the source, the warnings and the input
        limits, then the model."""
        import tomli_w

        head = [
            f"# servoctc model imported from {self.path.name} (servoctc model import);",
            '# MuJoCo\'s own file runs as the plant with [plant] kind = "mujoco", '
            f'mjcf = "{self.path.name}".',
            "# Add the task as [outputs.NAME] entries.",
            *(f"# warning: {w}" for w in self.warnings),
        ]
        if self.ctrl_range:
            lo = ", ".join(f"{k} = {v[0]!r}" for k, v in self.ctrl_range.items())
            hi = ", ".join(f"{k} = {v[1]!r}" for k, v in self.ctrl_range.items())
            head += [
                "# MuJoCo clamps ctrl to ctrlrange; as a scenario's input limits:",
                f"#   [input_limits]  lower = {{ {lo} }}  upper = {{ {hi} }}",
            ]
        return "\n".join(head) + "\n\n" + tomli_w.dumps(self.data)

    def write(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(self.text, encoding="utf-8")
        return path


def _fail(path: Path, message: str) -> MjcfImportError:
    return MjcfImportError(f"MJCF import: {path.name}: {message}")


def _compile(path: Path) -> tuple[Any, Any, str]:
    mujoco = import_mujoco("servoctc.from_mjcf (model import)")
    if not path.is_file():
        raise ConfigError(f"MJCF import: {str(path)!r} is not a file")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        m = spec.compile()
    except Exception as exc:  # MuJoCo's own message, in one line
        msg = " ".join(str(exc).split())
        raise _fail(path, f"MuJoCo cannot load it: {msg}") from None
    return mujoco, m, str(spec.modelname or "")


def _check_unsupported(path: Path, mujoco: Any, m: Any, name: Any) -> None:
    """Refuse by name what the planar import cannot represent exactly (module docstring)."""
    check_equalities(mujoco, m, name, lambda msg: _fail(path, msg))  # mjcf_equality
    if m.ntendon:
        raise _fail(path, f"tendon {name('tendon', 0)!r} is not supported")
    contacts_on = not (_off(mujoco, m, "CONSTRAINT") or _off(mujoco, m, "CONTACT"))
    if contacts_on and m.npair:
        raise _fail(path, f"contact pair {name('pair', 0)!r} is enabled; servoctc has no contacts")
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
                filtered = not _off(mujoco, m, "FILTERPARENT")
                if filtered and ((pi == wj and wj) or (pj == wi and wi)):
                    continue
                if ((min(bi, bj) << 16) + max(bi, bj)) in excluded:
                    continue
                if (m.geom_contype[i] & m.geom_conaffinity[j]) or (
                    m.geom_contype[j] & m.geom_conaffinity[i]
                ):
                    raise _fail(
                        path,
                        f"contacts are enabled between geoms {name('geom', i)!r} and "
                        f"{name('geom', j)!r}; servoctc has no contacts (disable them: "
                        '<flag contact="disable"/>, or contype/conaffinity 0)',
                    )
    for j in range(m.njnt):
        jt = int(m.jnt_type[j])
        if jt in (int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)):
            kind = "free" if jt == int(mujoco.mjtJoint.mjJNT_FREE) else "ball"
            raise _fail(
                path,
                f"{kind} joint {name('joint', j)!r}: spatial trees are not supported yet (the "
                "import maps planar trees: hinges about y, slides along x or z)",
            )
        dof = int(m.jnt_dofadr[j])
        if m.dof_frictionloss[dof] > 0:
            raise _fail(path, f"joint {name('joint', j)!r} has frictionloss; not supported")
    if m.opt.density > 0 or m.opt.viscosity > 0 or np.any(m.opt.wind != 0):
        raise _fail(path, "fluid forces (density, viscosity, wind) are not supported")
    if np.any(m.body_gravcomp != 0):
        k = int(np.flatnonzero(m.body_gravcomp)[0])
        raise _fail(path, f"body {name('body', k)!r} has gravcomp; not supported")
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            raise _fail(path, f"actuator {name('actuator', a)!r} does not act on a joint")
        motor = (
            int(m.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
            and int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
            and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
        )
        if not motor:
            raise _fail(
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

    _check_unsupported(path, mujoco, m, name)
    return _Importer(path, mujoco, m, name).build(model_name)


class _Importer:
    """One import (module docstring): the weld groups, the points and elements, the maps."""

    def __init__(self, path: Path, mujoco: Any, m: Any, name: Any) -> None:
        self.path, self.mujoco, self.m, self.name = path, mujoco, m, name
        self.d = mujoco.MjData(m)
        self.d.qpos[:] = m.qpos0
        mujoco.mj_kinematics(m, self.d)
        #: the names taken in each namespace of a model file (points and inertial elements,
        #: coordinates, inputs, forces, local points)
        self.taken: set[str] = set()
        self.coords_taken: set[str] = set()
        self.inputs_taken: set[str] = set()
        self.forces_taken: set[str] = set()
        self.warnings: list[str] = []
        self.points: dict[str, list[Any]] = {}
        self.coords: list[str] = []
        self.body_points: dict[str, str] = {}
        self.site_points: dict[str, str] = {}

    def fail(self, message: str) -> MjcfImportError:
        return _fail(self.path, message)

    def xz(self, v: Any) -> np.ndarray:
        return np.array([float(v[0]), float(v[2])])

    # -- the tree ---------------------------------------------------------------------
    def groups(self) -> list[_Group]:
        m, mj = self.m, self.mujoco
        by_root: dict[int, _Group] = {}
        out: list[_Group] = []
        for b in range(1, m.nbody):
            w = int(m.body_weldid[b])
            if w == 0:
                continue
            if w in by_root:
                by_root[w].bodies.append(b)
                continue
            pw = int(m.body_weldid[m.body_parentid[w]])
            g = _Group(w, [b], by_root.get(pw), _ident(self.name("body", w), "body", self.taken))
            g.origin0 = self.xz(self.d.xpos[w])
            for j in range(m.body_jntadr[w], m.body_jntadr[w] + m.body_jntnum[w]):
                axis = np.asarray(self.d.xaxis[j], dtype=float)
                jn = self.name("joint", j)
                if int(m.jnt_type[j]) == int(mj.mjtJoint.mjJNT_HINGE):
                    if abs(abs(axis[1]) - 1) > _EPS:
                        raise self.fail(f"hinge {jn!r} has the world axis {axis.tolist()}, not y")
                    if np.linalg.norm(m.jnt_pos[j]) > _EPS:
                        raise self.fail(f"hinge {jn!r} is not at its body's origin (pos != 0)")
                    if g.hinge is not None:
                        raise self.fail(f"body {g.name!r} has two hinges")
                    g.hinge = (j, -float(np.sign(axis[1])))
                else:  # a slide
                    k = int(np.argmax(np.abs(axis)))
                    if k == 1 or abs(abs(axis[k]) - 1) > _EPS:
                        raise self.fail(
                            f"slide {jn!r} has the world axis {axis.tolist()}; the import maps "
                            "slides along x or z"
                        )
                    if g.hinge is not None:
                        raise self.fail(f"slide {jn!r} comes after a hinge of its body")
                    if g.parent is not None or pw != 0:
                        raise self.fail(f"slide {jn!r}: only a root body may slide")
                    axis_k = 0 if k == 0 else 1
                    if any(a == axis_k for _, a, _ in g.slides):
                        raise self.fail(f"body {g.name!r} has two slides along one axis")
                    g.slides.append((j, axis_k, float(np.sign(axis[k]))))
                if m.jnt_limited[j]:
                    lo, hi = (float(x) for x in m.jnt_range[j])
                    self.warnings.append(
                        f"joint {jn!r} is limited to [{lo:g}, {hi:g}]; servoctc does not "
                        "model joint limits (MuJoCo applies them where the motion reaches them)"
                    )
            if pw != 0 and g.parent is None:  # pragma: no cover - MuJoCo orders parents first
                raise self.fail(f"body {g.name!r}: its parent is not imported")
            by_root[w] = g
            out.append(g)
        self.by_root = by_root
        return out

    def place(self, groups: list[_Group]) -> None:
        """The points of the bodies (module docstring)."""
        m = self.m
        for g in groups:
            p = g.parent
            if p is None:  # a root: its origin's own coordinates along its slides
                comps: list[Any] = [float(g.origin0[0]), float(g.origin0[1])]
                for _, axis, _ in g.slides:
                    comps[axis] = self.coordinate(("x", "z")[axis], g.name)
                self.points[g.name] = comps
            else:
                anchor = self.anchor(g, p)
                self.points[g.name] = list(self.points[anchor])
            self.body_points[self.name("body", g.root)] = g.name
            if g.turns:
                g.first = g.name
                self.second_point(g)
        for b in range(1, m.nbody):  # welded bodies: fixed points, or local points
            nm = self.name("body", b)
            if nm in self.body_points:
                continue
            w = int(m.body_weldid[b])
            if w == 0:
                self.points[_ident(nm, "body", self.taken)] = [*map(float, self.xz(self.d.xpos[b]))]
                self.body_points[nm] = next(reversed(self.points))

    def anchor(self, g: _Group, p: _Group) -> str:
        """The parent's point where ``g`` is hinged: its origin, or its second point."""
        here = g.origin0
        if np.linalg.norm(here - p.origin0) <= _EPS:
            return p.name
        if p.turns and p.second and np.linalg.norm(here - p.second0) <= _EPS:
            return p.second
        raise self.fail(
            f"body {g.name!r} is hinged away from both basic points of its parent "
            f"{p.name!r} (a branch of the tree); not supported yet"
        )

    def coordinate(self, axis: str, point: str) -> str:
        c = _ident(f"{axis}_{point}", "q", self.coords_taken)
        self.coords.append(c)
        return c

    def second_point(self, g: _Group) -> None:
        """Its second basic point: the first hinged child's origin away from the first,
        else its first site, else its centre of mass (module docstring)."""
        m = self.m
        for c in self.by_root.values():
            if c.parent is g and np.linalg.norm(c.origin0 - g.origin0) > _EPS:
                g.second, g.second0 = c.name, c.origin0
                break
        else:
            for s in range(m.nsite):
                if int(m.site_bodyid[s]) in g.bodies:
                    pos = self.xz(self.d.site_xpos[s])
                    if np.linalg.norm(pos - g.origin0) > _EPS:
                        g.second = _ident(self.name("site", s), "site", self.taken)
                        g.second0 = pos
                        self.site_points[self.name("site", s)] = g.second
                        break
            else:
                _, com, _ = self.inertia(g)
                if np.linalg.norm(com - g.origin0) <= _EPS:
                    raise self.fail(
                        f"body {g.name!r} turns but has no child, site or centre of mass away "
                        "from its origin to be its second basic point; add a site"
                    )
                g.second = _ident(f"{g.name}_com", "com", self.taken)
                g.second0 = com
        self.points[g.second] = [
            self.coordinate("x", g.second),
            self.coordinate("z", g.second),
        ]

    def inertia(self, g: _Group) -> tuple[float, np.ndarray, float]:
        """Mass, centre of mass (x, z) and moment of inertia about the y axis through it of
        a weld group at ``qpos0``."""
        m, d = self.m, self.d
        mass = sum(float(m.body_mass[b]) for b in g.bodies)
        if mass <= 0:
            raise self.fail(f"body {g.name!r} has no mass; servoctc needs mass on every freedom")
        com = sum(float(m.body_mass[b]) * self.xz(d.xipos[b]) for b in g.bodies) / mass
        iy = 0.0
        for b in g.bodies:
            R = np.asarray(d.ximat[b], dtype=float).reshape(3, 3)
            Iw = R @ np.diag(m.body_inertia[b]) @ R.T
            r = self.xz(d.xipos[b]) - com
            iy += float(Iw[1, 1]) + float(m.body_mass[b]) * float(r @ r)
        return mass, com, iy

    # -- the model file ---------------------------------------------------------------
    def bodies(self, groups: list[_Group], data: dict[str, Any]) -> None:
        m, d = self.m, self.d
        for g in groups:
            mass, com, iy = self.inertia(g)
            if not g.turns:
                g.element = _ident(f"{g.name}_mass", "mass", self.taken)
                data.setdefault("point_masses", {})[g.element] = {"point": g.name, "mass": mass}
                for s in range(m.nsite):
                    if int(m.site_bodyid[s]) in g.bodies:
                        pos = self.xz(d.site_xpos[s])
                        if np.linalg.norm(pos - g.origin0) <= _EPS:
                            self.site_points[self.name("site", s)] = g.name
                        else:
                            self.warnings.append(
                                f"site {self.name('site', s)!r} on body {g.name!r}, which only "
                                "translates, is not imported (away from its origin)"
                            )
                continue
            g.element = _ident(f"{g.name}_body", "body", self.taken)
            r1, r2 = g.origin0, g.second0
            L = float(np.linalg.norm(r2 - r1))
            ex = (r2 - r1) / L
            ez = np.array([-ex[1], ex[0]])  # zbar_side "left"

            def local(p: np.ndarray) -> list[float]:
                return [float((p - r1) @ ex), float((p - r1) @ ez)]  # noqa: B023

            local_points: dict[str, list[float]] = {}
            keys: set[str] = {"C"}
            for b in g.bodies[1:]:
                key = _ident(self.name("body", b), "body", keys)
                local_points[key] = local(self.xz(d.xpos[b]))
                self.body_points[self.name("body", b)] = f"{g.element}.{key}"
            for s in range(m.nsite):
                sn = self.name("site", s)
                if int(m.site_bodyid[s]) in g.bodies and sn not in self.site_points:
                    key = _ident(sn, "site", keys)
                    local_points[key] = local(self.xz(d.site_xpos[s]))
                    self.site_points[sn] = f"{g.element}.{key}"
            entry: dict[str, Any] = {
                "first": g.first,
                "second": g.second,
                "length": L,
                "mass": mass,
                "com": local(com),
                "inertia": iy,
                "inertia_about": "com",
                "zbar_side": "left",
            }
            if local_points:
                entry["local_points"] = local_points
            data.setdefault("bodies", {})[g.element] = entry
            p = g.parent
            ep = np.array([1.0, 0.0]) if p is None or not p.turns else _unit(p.second0 - p.origin0)
            g.theta0 = math.atan2(ep[0] * ex[1] - ep[1] * ex[0], ep @ ex)

    def parent_element(self, g: _Group) -> str | None:
        p = g.parent
        return p.element if p is not None and p.turns else None

    def joints(self, groups: list[_Group], data: dict[str, Any]) -> None:
        m = self.m
        no_spring = _off(self.mujoco, m, "SPRING")
        no_damper = _off(self.mujoco, m, "DAMPER")
        for g in groups:
            for j, axis, sign in g.slides:
                dof, jn = int(m.jnt_dofadr[j]), self.name("joint", j)
                coord = self.points[g.name][axis]
                k = 0.0 if no_spring else float(m.jnt_stiffness[j])
                c = 0.0 if no_damper else float(m.dof_damping[dof])
                if k or c:
                    ref = float(m.qpos_spring[m.jnt_qposadr[j]]) - float(m.qpos0[m.jnt_qposadr[j]])
                    rest = float(g.origin0[axis]) + sign * ref if k else 0.0
                    data.setdefault("forces", {})[_ident(jn, "joint", self.forces_taken)] = {
                        "type": "coordinate_force",
                        "coordinate": coord,
                        "stiffness": k,
                        "damping": c,
                        "rest": rest,
                    }
                if m.dof_armature[dof] > 0:
                    data.setdefault("coordinate_inertias", {})[
                        _ident(f"{jn}_armature", "armature", self.taken)
                    ] = {"coordinate": coord, "inertia": float(m.dof_armature[dof])}
            if g.hinge is None:
                continue
            j, s = g.hinge
            dof, jn = int(m.jnt_dofadr[j]), self.name("joint", j)
            pair = {"body_a": g.element, **self._body_b(g)}
            k = 0.0 if no_spring else float(m.jnt_stiffness[j])
            c = 0.0 if no_damper else float(m.dof_damping[dof])
            if k or c:
                ref = float(m.qpos_spring[m.jnt_qposadr[j]]) - float(m.qpos0[m.jnt_qposadr[j]])
                data.setdefault("forces", {})[_ident(jn, "joint", self.forces_taken)] = {
                    "type": "joint_spring_damper",
                    **pair,
                    "stiffness": k,
                    "damping": c,
                    "rest": g.theta0 + s * ref if k else 0.0,
                }
            if m.dof_armature[dof] > 0:
                if self.parent_element(g) is not None:
                    raise self.fail(
                        f"joint {jn!r} has an armature between two turning bodies, which has "
                        "no constant mass matrix in natural coordinates; not supported"
                    )
                data.setdefault("joint_armatures", {})[
                    _ident(f"{jn}_armature", "armature", self.taken)
                ] = {**pair, "inertia": float(m.dof_armature[dof])}

    def _body_b(self, g: _Group) -> dict[str, str]:
        b = self.parent_element(g)
        return {} if b is None else {"body_b": b}

    def actuators(self, groups: list[_Group], data: dict[str, Any]) -> dict:
        m = self.m
        owner = {}
        for g in groups:
            for j, axis, sign in g.slides:
                owner[j] = ("slide", g, axis, sign)
            if g.hinge is not None:
                owner[g.hinge[0]] = ("hinge", g, 0, g.hinge[1])
        ranges: dict[str, tuple[float, float]] = {}
        for a in range(m.nu):
            an = self.name("actuator", a)
            j = int(m.actuator_trnid[a][0])
            kind, g, axis, sign = owner[j]
            gear = float(m.actuator_gainprm[a][0]) * float(m.actuator_gear[a][0]) * sign
            nm = _ident(an, "u", self.inputs_taken)
            if kind == "slide":
                entry = {"type": "linear_drive", "coordinate": self.points[g.name][axis]}
            else:
                entry = {"type": "joint_torque", "body_a": g.element, **self._body_b(g)}
            data.setdefault("actuators", {})[nm] = {**entry, "gear": gear}
            if m.actuator_ctrllimited[a] and not _off(self.mujoco, m, "CLAMPCTRL"):
                ranges[nm] = tuple(float(x) for x in m.actuator_ctrlrange[a])  # type: ignore[assignment]
            if m.actuator_forcelimited[a]:
                self.warnings.append(
                    f"actuator {an!r} has a forcerange, which MuJoCo applies and servoctc "
                    "does not model"
                )
        return ranges

    # -- the maps ---------------------------------------------------------------------
    def maps(self, groups: list[_Group], model: Model) -> ImportMap:
        m = self.m
        nq = int(m.nq)
        qpos = ca.SX.sym("qpos", nq)
        qvel = ca.SX.sym("qvel", nq)
        qpos0 = np.asarray(m.qpos0, dtype=float)
        pose: dict[int, tuple[ca.SX, ca.SX]] = {}  # group -> (anchor, rotation angle)
        where: dict[str, tuple[_Group, np.ndarray]] = {}  # point -> (group, position at qpos0)

        def at(g: _Group, p0: np.ndarray) -> ca.SX:
            A, phi = pose[id(g)]
            r = p0 - g.origin0
            c, s = ca.cos(phi), ca.sin(phi)
            return ca.vertcat(A[0] + c * r[0] - s * r[1], A[1] + s * r[0] + c * r[1])

        for g in groups:
            if g.parent is None:
                A = ca.SX(ca.DM(g.origin0))
                for j, axis, sign in g.slides:
                    adr = int(m.jnt_qposadr[j])
                    A[axis] = A[axis] + sign * (qpos[adr] - qpos0[adr])
                phi = ca.SX(0.0)
            else:
                A = at(g.parent, g.origin0)
                phi = pose[id(g.parent)][1]
            if g.hinge is not None:
                j, s = g.hinge
                adr = int(m.jnt_qposadr[j])
                phi = phi + s * (qpos[adr] - qpos0[adr])
            pose[id(g)] = (A, phi)
            where.setdefault(g.name, (g, g.origin0))
            if g.second:
                where[g.second] = (g, g.second0)
        q_of = []
        index = {c: k for k, c in enumerate(model.coordinates)}
        comp: dict[str, tuple[str, int]] = {}
        for pt, comps in self.points.items():
            for axis, c in enumerate(comps):
                if isinstance(c, str):
                    comp.setdefault(c, (pt, axis))
        for c in model.coordinates:
            pt, axis = comp[c]
            g, p0 = where[pt]
            q_of.append(at(g, p0)[axis])
        q = ca.vertcat(*q_of)
        natural = ca.Function(
            "to_natural", [qpos, qvel], [q, ca.mtimes(ca.jacobian(q, qpos), qvel)]
        )
        # back: slides from the origins' coordinates, hinges from the x-bar axes
        qs, qds = ca.SX.sym("q", model.n), ca.SX.sym("qdot", model.n)

        def point(name: str) -> ca.SX:
            return ca.vertcat(
                *(qs[index[c]] if isinstance(c, str) else ca.SX(c) for c in self.points[name])
            )

        out = [ca.SX(float(x)) for x in qpos0]
        near = ca.SX.sym("near", nq)
        hinges = []
        for g in groups:
            for j, axis, sign in g.slides:
                adr = int(m.jnt_qposadr[j])
                out[adr] = qpos0[adr] + sign * (point(g.name)[axis] - g.origin0[axis])
            if g.hinge is None:
                continue
            j, s = g.hinge
            adr = int(m.jnt_qposadr[j])
            eg = point(g.second) - point(g.first)
            p = g.parent
            if p is not None and p.turns:
                ep = point(p.second) - point(p.first)
            else:
                ep = ca.SX(ca.DM([1.0, 0.0]))
            sn = ep[0] * eg[1] - ep[1] * eg[0]
            cs = ep[0] * eg[0] + ep[1] * eg[1]
            c0, s0 = math.cos(g.theta0), math.sin(g.theta0)
            out[adr] = qpos0[adr] + s * ca.atan2(sn * c0 - cs * s0, cs * c0 + sn * s0)
            hinges.append(adr)
        qp = ca.vertcat(*out)
        qv = ca.mtimes(ca.jacobian(qp, qs), qds)
        for adr in hinges:  # the angle next to near's: qpos_h = near + wrap(qpos_h - near)
            d = qp[adr] - near[adr]
            qp[adr] = near[adr] + ca.atan2(ca.sin(d), ca.cos(d))
        mujoco_f = ca.Function("to_mujoco", [qs, qds, near], [qp, qv])
        return ImportMap(
            model.n, nq, qpos0.copy(), np.array(sorted(hinges), dtype=int), natural, mujoco_f
        )

    def build(self, model_name: str) -> ImportedMjcf:
        from ..model.file import model_file_from_dict

        m = self.m
        groups = self.groups()
        self.place(groups)
        if not self.coords:
            raise self.fail("the model has no degree of freedom to import")
        data: dict[str, Any] = {}
        self.bodies(groups, data)
        self.joints(groups, data)
        ranges = self.actuators(groups, data)
        connect_constraints(self, data, _ident)  # loops closed by connects (mjcf_equality)
        for s in range(m.nsite):  # sites welded to the world
            sn = self.name("site", s)
            if int(m.body_weldid[m.site_bodyid[s]]) == 0 and sn not in self.site_points:
                key = _ident(sn, "site", self.taken)
                self.points[key] = [*map(float, self.xz(self.d.site_xpos[s]))]
                self.site_points[sn] = key
        gvec = (
            [0.0, 0.0]
            if _off(self.mujoco, m, "GRAVITY")
            else [float(m.opt.gravity[0]), float(m.opt.gravity[2])]
        )
        model_name = _ident(model_name or self.path.stem, "model", set())
        header = {
            "name": model_name,
            "description": f"imported from {self.path.name} by servoctc model import",
            "coordinates": list(self.coords),
            "axes": ["x", "z"],
        }
        ordered = {"model": header, "gravity": {"vector": gvec}, "points": self.points}
        for key in (
            "point_masses",
            "bodies",
            "joint_armatures",
            "coordinate_inertias",
            "actuators",
            "forces",
            "constraints",
        ):
            if key in data:
                ordered[key] = data[key]
        probe = model_file_from_dict(dict(ordered), source=self.path.name).model
        cmap = self.maps(groups, probe)
        q0, _ = cmap.to_natural(m.qpos0, np.zeros(m.nv))
        ordered["reference_pose"] = {
            c: float(x) for c, x in zip(probe.coordinates, q0, strict=True)
        }
        mf = model_file_from_dict(ordered, source=self.path.name)
        return ImportedMjcf(
            self.path.resolve(),
            mf.model,
            ordered,
            q0,
            dict(self.body_points),
            dict(self.site_points),
            ranges,
            tuple(self.warnings),
            cmap,
        )


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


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
