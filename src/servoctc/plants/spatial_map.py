r"""The generated map between natural coordinates and MuJoCo's joint coordinates of a
spatial tree: bodies on ``free``, ``ball`` and ``hinge`` joints, each MuJoCo body the
local frame of a :class:`~servoctc.elements.RigidBody3D`.

Both directions are CasADi SX expressions (:func:`tree_map`), called as an
:class:`~servoctc.plants.import_map.ImportMap`; the spatial MJCF import
(:mod:`servoctc.plants.mjcf_spatial`) and the MJCF export of spatial chains
(:mod:`servoctc.plants.mjcf_tree`) build theirs here.

MuJoCo's kinematics (each body ``i`` with parent ``p``; ``pos``, ``rot``: its frame in the
parent's at the reference configuration ``qpos0``; a joint at ``jpos`` in its frame)::

    hinge:  R_i = R_p rot Rot(axis, qpos - qpos0)      ball:  R_i = R_p rot R(quat)
            o_i = o_p + R_p pos + R_p rot jpos - R_i jpos   (the joint point stays put)
    free:   o_i = qpos[0:3],  R_i = R(qpos[3:7])            (quaternions w, x, y, z)

and its velocities ``qvel``: a hinge's angle rate; a ball's angular velocity of the child
relative to its parent in the child's frame; a free joint's linear velocity of the body's
origin in the world frame, then its angular velocity in the body's frame.

* ``natural(qpos, qvel)``: the natural coordinates are the world components of the basic
  points ``o_i + R_i x_k`` and vectors ``R_i u_b`` of each body's element; their rates are
  their derivatives along ``qvel``: each joint's rotation is perturbed by ``I + [delta]x``
  in its own frame (a free joint's position by ``delta`` in the world's), and ``qdot = (d
  q / d delta) qvel`` at ``delta = 0``;
* ``mujoco(q, qdot, near)``: each body's ``R_i = [r_1 - r_0, r_2 - r_0, u] B^-1`` and
  origin ``o_i = r_0 - R_i x_0`` from its element; a free joint's ``(o_i, quat(R_i))`` and
  ``(o_i_dot, vee(R_i^T R_i_dot))``; a ball's ``quat(R_j)`` with ``R_j = (R_p rot)^T R_i``
  and ``vee(R_j^T R_j_dot)``; a hinge's ``qpos0 + atan2(w . (e_p x e_i), e_p . e_i)`` with
  ``w = R_i axis``, ``e_i = R_i e``, ``e_p = R_p rot e`` (``e`` normal to the axis), next to
  ``near``'s angle, and its rate along ``qdot``. ``quat`` is Shepperd's (the largest of the
  four squares first, ``w >= 0``), ``vee`` the axial vector of the skew part.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ModelError
from ..elements.joints_3d import perpendicular
from ..model import Model
from .import_map import ImportMap

__all__ = [
    "TreeBody",
    "TreeJoint",
    "TreeMap",
    "export_map",
    "quat_of",
    "rotation_of",
    "tree_map",
]


@dataclass(frozen=True)
class TreeJoint:
    """A MuJoCo joint of a :class:`TreeBody`: ``kind`` ``"free"``, ``"ball"`` or
    ``"hinge"``, its name, its addresses in ``qpos`` and ``qvel``, its position ``pos`` and
    (hinge) ``axis`` in the body frame, and (hinge) its reference angle ``qpos0``."""

    kind: str
    name: str
    qadr: int
    vadr: int
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    qpos0: float = 0.0


@dataclass(frozen=True)
class TreeBody:
    """A MuJoCo body of the tree, parents first: ``parent`` its parent's index (-1: the
    world), ``pos`` and ``rot`` (3 x 3) its frame in the parent's at ``qpos0``, ``joint``
    (None: welded to its parent), ``element`` the RigidBody3D whose local frame it is."""

    name: str
    parent: int
    pos: tuple[float, ...]
    rot: tuple[tuple[float, ...], ...]
    joint: TreeJoint | None
    element: Any


def rotation_of(quat: Any) -> ca.SX:
    """The rotation matrix (3 x 3 SX) of a quaternion ``(w, x, y, z)``, normalised."""
    w, x, y, z = (quat[k] for k in range(4))
    n2 = w * w + x * x + y * y + z * z
    s = 2 / n2
    return ca.vertcat(
        ca.horzcat(1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)),
        ca.horzcat(s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)),
        ca.horzcat(s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)),
    )


def quat_of(R: ca.SX) -> ca.SX:
    """The unit quaternion ``(w, x, y, z)`` (4 x 1 SX) of the rotation matrix ``R``:
    Shepperd's method, the largest of the four squares first (``if_else``), ``w >= 0``,
    normalised (``R`` off a rotation by round-off)."""
    a, b, c = R[0, 0], R[0, 1], R[0, 2]
    d, e, f = R[1, 0], R[1, 1], R[1, 2]
    g, h, k = R[2, 0], R[2, 1], R[2, 2]
    tr = a + e + k
    cands = []
    for sq, build in (
        (1 + tr, lambda s: (0.25 * s, (h - f) / s, (c - g) / s, (d - b) / s)),
        (1 + a - e - k, lambda s: ((h - f) / s, 0.25 * s, (b + d) / s, (c + g) / s)),
        (1 + e - a - k, lambda s: ((c - g) / s, (b + d) / s, 0.25 * s, (f + h) / s)),
        (1 + k - a - e, lambda s: ((d - b) / s, (c + g) / s, (f + h) / s, 0.25 * s)),
    ):
        s = 2 * ca.sqrt(ca.fmax(sq, 1e-300))
        cands.append(ca.vertcat(*build(s)))
    big_a = ca.logic_and(a >= e, a >= k)
    q = ca.if_else(
        tr >= ca.fmax(a, ca.fmax(e, k)),
        cands[0],
        ca.if_else(big_a, cands[1], ca.if_else(e >= k, cands[2], cands[3])),
    )
    q = ca.if_else(q[0] < 0, -q, q)
    return q / ca.norm_2(q)


def _skew(v: Any) -> ca.SX:
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0)
    )


def _vee(A: ca.SX) -> ca.SX:
    """The axial vector of the skew part of ``A``."""
    return 0.5 * ca.vertcat(A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1])


def _axis_angle(axis: tuple[float, ...], angle: ca.SX) -> ca.SX:
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = ca.DM(_np_skew(a))
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * ca.mtimes(K, K)


def _np_skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]], dtype=float)


def _element_pose(kin: Any, el: Any) -> tuple[ca.SX, ca.SX]:
    """``(R, o)`` of a RigidBody3D from the natural coordinates: its local frame."""
    R = el.rotation(kin)
    o = kin.position(el.points[0]) - ca.mtimes(R, ca.DM(list(el.points_local[0])))
    return R, o


def _coordinate_sources(model: Model, bodies: list[TreeBody]) -> dict[str, tuple[int, Any, bool]]:
    """Each coordinate -> (body index, local position or vector, is a point): the first
    body (parents first) whose element has it among its basic points' or vector's
    components."""
    out: dict[str, tuple[int, Any, bool]] = {}
    points = {p.name: p for p in model.points}
    for i, b in enumerate(bodies):
        el = b.element
        if el is None:
            continue
        for ref, x in zip(el.points, el.points_local, strict=True):
            for axis, c in enumerate(points[ref].components):
                if isinstance(c, str):
                    out.setdefault(c, (i, (tuple(x), axis), True))
        for axis, c in enumerate(el.vector):
            out.setdefault(c, (i, (tuple(el.vector_local), axis), False))
    missing = [c for c in model.coordinates if c not in out]
    if missing:
        raise ModelError(
            f"spatial map of model {model.name!r}: coordinates {missing} are not components "
            "of a spatial body's basic points or vector"
        )
    return out


def tree_map(
    model: Model, bodies: list[TreeBody], nq: int, nv: int, qpos0: Any = None
) -> ImportMap:
    """The map of ``model``'s natural coordinates and MuJoCo's ``qpos`` (``nq``), ``qvel``
    (``nv``) of the tree ``bodies`` (module docstring); ``qpos0``: the reference (hinges at
    their ``qpos0``, balls at the unit quaternion, free joints at their body's pose
    there; MuJoCo's own ``qpos0`` when given)."""
    kin = model.kinematics
    qpos = ca.SX.sym("qpos", nq)
    qvel = ca.SX.sym("qvel", nv)
    delta = ca.SX.sym("delta", nv)
    eye = ca.DM.eye(3)
    poses: list[tuple[ca.SX, ca.SX]] = []
    qpos0_of = None if qpos0 is None else np.array(qpos0, dtype=float)
    qpos0 = np.zeros(nq)
    for b in bodies:
        Rp, op = (ca.SX(eye), ca.SX.zeros(3)) if b.parent < 0 else poses[b.parent]
        rot, pos = ca.DM(np.array(b.rot)), ca.DM(list(b.pos))
        j = b.joint
        if j is None:
            R, o = ca.mtimes(Rp, rot), op + ca.mtimes(Rp, pos)
        elif j.kind == "free":
            o = qpos[j.qadr : j.qadr + 3] + delta[j.vadr : j.vadr + 3]
            d = delta[j.vadr + 3 : j.vadr + 6]
            R = ca.mtimes(rotation_of(qpos[j.qadr + 3 : j.qadr + 7]), eye + _skew(d))
            qpos0[j.qadr : j.qadr + 3] = b.pos
            qpos0[j.qadr + 3 : j.qadr + 7] = _np_quat(np.array(b.rot))
        else:
            if j.kind == "ball":
                d = delta[j.vadr : j.vadr + 3]
                Rj = ca.mtimes(rotation_of(qpos[j.qadr : j.qadr + 4]), eye + _skew(d))
                qpos0[j.qadr] = 1.0
            else:
                Rj = _axis_angle(j.axis, qpos[j.qadr] - j.qpos0 + delta[j.vadr])
                qpos0[j.qadr] = j.qpos0
            R0 = ca.mtimes(Rp, rot)
            R = ca.mtimes(R0, Rj)
            jp = ca.DM(list(j.pos))
            o = op + ca.mtimes(Rp, pos) + ca.mtimes(R0, jp) - ca.mtimes(R, jp)
        poses.append((R, o))
    sources = _coordinate_sources(model, bodies)
    rows = []
    for c in model.coordinates:
        i, (x, axis), is_point = sources[c]
        R, o = poses[i]
        w = ca.mtimes(R, ca.DM(list(x)))
        rows.append((o + w)[axis] if is_point else w[axis])
    q_d = ca.vertcat(*rows)
    zero = ca.DM.zeros(nv)
    q = ca.substitute(q_d, delta, zero)
    J = ca.substitute(ca.jacobian(q_d, delta), delta, zero)
    natural = ca.Function("to_natural", [qpos, qvel], [q, ca.mtimes(J, qvel)])
    # back: the poses from the natural coordinates
    qs, qds = kin.q, ca.SX.sym("qdot", model.n)
    near = ca.SX.sym("near", nq)
    own = [_element_pose(kin, b.element) if b.element is not None else None for b in bodies]
    out: list[Any] = [ca.SX(float(x)) for x in (qpos0 if qpos0_of is None else qpos0_of)]
    vel: list[Any] = [ca.SX(0.0)] * nv
    hinges = []

    def rate(expr: ca.SX) -> ca.SX:
        return ca.jtimes(expr, qs, qds)

    for i, b in enumerate(bodies):
        j = b.joint
        if j is None:
            continue
        pose = own[i]
        if pose is None:
            raise ModelError(f"spatial map: body {b.name!r} on a joint has no spatial element")
        R, o = pose
        if j.kind == "free":
            Rd = ca.reshape(rate(ca.reshape(R, 9, 1)), 3, 3)
            vals = [o, quat_of(R)]
            rates = [rate(o), _vee(ca.mtimes(R.T, Rd))]
            for k, x in enumerate(ca.vertsplit(ca.vertcat(*vals))):
                out[j.qadr + k] = x
            for k, x in enumerate(ca.vertsplit(ca.vertcat(*rates))):
                vel[j.vadr + k] = x
            continue
        if b.parent < 0:
            Rp = ca.SX(eye)
        else:
            parent = own[b.parent]
            if parent is None:
                raise ModelError(f"spatial map: the parent of {b.name!r} has no spatial element")
            Rp = parent[0]
        R0 = ca.mtimes(Rp, ca.DM(np.array(b.rot)))
        if j.kind == "ball":
            Rj = ca.mtimes(R0.T, R)
            Rjd = ca.reshape(rate(ca.reshape(Rj, 9, 1)), 3, 3)
            for k, x in enumerate(ca.vertsplit(quat_of(Rj))):
                out[j.qadr + k] = x
            for k, x in enumerate(ca.vertsplit(_vee(ca.mtimes(Rj.T, Rjd)))):
                vel[j.vadr + k] = x
            continue
        e = ca.DM(list(perpendicular(j.axis)))
        w = ca.mtimes(R, ca.DM(list(j.axis)))
        ei, ep = ca.mtimes(R, e), ca.mtimes(R0, e)
        theta = ca.atan2(ca.dot(w, ca.cross(ep, ei)), ca.dot(ep, ei))
        vel[j.vadr] = rate(theta)
        dth = j.qpos0 + theta - near[j.qadr]
        out[j.qadr] = near[j.qadr] + ca.atan2(ca.sin(dth), ca.cos(dth))
        hinges.append(j.qadr)
    mujoco = ca.Function("to_mujoco", [qs, qds, near], [ca.vertcat(*out), ca.vertcat(*vel)])
    ref = qpos0_of if qpos0_of is not None else qpos0
    return ImportMap(model.n, nq, ref, np.array(sorted(hinges), dtype=int), natural, mujoco)


def _np_quat(R: np.ndarray) -> np.ndarray:
    """:func:`quat_of` of a numeric rotation matrix."""
    x = ca.SX.sym("r", 3, 3)
    return np.array(ca.Function("quat", [x], [quat_of(x)])(R)).ravel()


@dataclass(frozen=True)
class TreeMap:
    """The :class:`~servoctc.plants.coordinate_map.CoordinateMap` interface of
    :class:`~servoctc.plants.MujocoPlant` for an exported spatial tree: ``to_mujoco(q,
    qdot)``, ``from_mujoco(qpos, qvel)`` (the generated :class:`ImportMap`; hinges wrapped
    to ``(-pi, pi]``), ``bind(qpos_address, qvel_address)`` (MuJoCo's addresses, which must
    be the export's)."""

    n: int
    map: ImportMap
    qpos_address: dict[str, int]
    qvel_address: dict[str, int]
    kinds: dict[str, str] = field(default_factory=dict)

    @property
    def joints(self) -> tuple[str, ...]:
        return tuple(self.qpos_address)

    @property
    def hinges(self) -> tuple[str, ...]:
        return tuple(j for j, k in self.kinds.items() if k == "hinge")

    @property
    def free_joints(self) -> tuple[str, ...]:
        return tuple(j for j, k in self.kinds.items() if k == "free")

    @property
    def slides(self) -> dict[str, int]:
        return {}

    def bind(
        self, qpos_address: dict[str, int], qvel_address: dict[str, int] | None = None
    ) -> TreeMap:
        vel = qpos_address if qvel_address is None else qvel_address
        for j in self.joints:
            if qpos_address.get(j) != self.qpos_address[j] or vel.get(j) != self.qvel_address[j]:
                raise ModelError(
                    f"TreeMap: joint {j!r} is at qpos {qpos_address.get(j)}, qvel "
                    f"{vel.get(j)} in the MuJoCo model; the export put it at "
                    f"{self.qpos_address[j]}, {self.qvel_address[j]}"
                )
        return self

    def to_mujoco(self, q: Any, qdot: Any) -> tuple[np.ndarray, np.ndarray]:
        return self.map.to_mujoco(q, qdot)

    def functions(self) -> tuple[ca.Function, ca.Function]:
        """The maps as CasADi functions for the MuJoCo plant's bound step and C loop:
        ``to_mujoco(q, qdot, near) -> (qpos, qvel, ok)`` (``ok`` = 1: the generated map
        takes every state) and ``to_natural(qpos, qvel) -> (q, qdot)``."""
        f = self.map.mujoco
        args = f.sx_in()
        qpos, qvel = f.call(args)
        to_mj = ca.Function("to_mujoco", args, [qpos, qvel, ca.SX(1.0)])
        return to_mj, self.map.natural

    def from_mujoco(self, qpos: Any, qvel: Any) -> tuple[np.ndarray, np.ndarray]:
        return self.map.to_natural(qpos, qvel)


def export_map(model: Model, bodies: list[Any], error: Any) -> TreeMap:
    """The :class:`TreeMap` of the MJCF export's tree of ``bodies``
    (:class:`servoctc.plants.mjcf_tree.Body`, parents first: each a spatial rigid body on
    one free, ball or hinge joint); their addresses in ``qpos`` and ``qvel`` follow the tree
    order, as MuJoCo's do. ``error(message)``: the exception to raise for another tree."""
    size = {"free": (7, 6), "ball": (4, 3), "hinge": (1, 1), "slide": (1, 1)}
    index = {id(b): k for k, b in enumerate(bodies)}
    qadr: dict[str, int] = {}
    vadr: dict[str, int] = {}
    kinds: dict[str, str] = {}
    tree = []
    nq = nv = 0
    for b in bodies:
        joints = [(j, k) for j, k, _ in b.joints] + ([(f"{b.name}.free", "free")] if b.free else [])
        if b.element is None or len(joints) != 1 or joints[0][1] == "slide":
            raise error(
                f"body {b.name!r}: a model with spatial joints is exported with spatial "
                "rigid bodies only, each on one free, ball or hinge joint"
            )
        (jn, kind), axis = joints[0], (b.joints[0][2] if b.joints else np.zeros(3))
        qadr[jn], vadr[jn], kinds[jn] = nq, nv, kind
        tj = TreeJoint(
            kind,
            jn,
            nq,
            nv,
            tuple(float(x) for x in b.joint_pos.get(jn, np.zeros(3))),  # type: ignore[arg-type]
            tuple(float(x) for x in axis),  # type: ignore[arg-type]
        )
        nq, nv = nq + size[kind][0], nv + size[kind][1]
        rot = np.eye(3) if b.rot is None else b.rot
        parent = -1 if b.parent is None else index[id(b.parent)]
        tree.append(
            TreeBody(
                b.name,
                parent,
                tuple(float(x) for x in b.pos),
                tuple(tuple(float(x) for x in r) for r in rot),
                tj,
                b.element,
            )
        )
    return TreeMap(model.n, tree_map(model, tree, nq, nv), qadr, vadr, kinds)
