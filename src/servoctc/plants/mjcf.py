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
* **spatial rigid body** (:class:`~servoctc.elements.RigidBody3D`, basic points ``P0, P1,
  P2`` and unit vector ``u``): a root MuJoCo body on a free joint ``"<body>.free"`` whose
  frame is the element's local frame (origin and axes ``e1, e2, e3``, in which
  ``points_local``, ``vector_local``, ``com``, ``inertia`` and ``local_points`` are
  given); ``<inertial>`` has the body's mass, its CoG and ``fullinertia`` = the tensor
  about the CoG in those axes (point masses on its points merged by the parallel-axis
  theorem). Its six constraints disappear into the body; its twelve coordinates are all
  dependent ones. The map::

        R = [r_1 - r_0, r_2 - r_0, u] B^-1     (B = [x1 - x0, x2 - x0, ub])
        qpos = (o, quat(R))                    o = r_k - R x_k: the local origin, world
        qvel = (o_dot, R^T omega)              o_dot in world axes, omega (world) from
                                               Rdot R^T; MuJoCo's free-joint convention:
                                               linear velocity in the world frame,
                                               angular velocity in the body frame
        back: r_k = o + R x_k, u = R ub, v_k = o_dot + omega x R x_k, udot = omega x u

  (``quat`` is ``w, x, y, z``). Off the constraints, ``R`` is the nearest rotation (polar
  factor) and ``o`` fits the mean of the three basic points (:func:`spatial_pose`).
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
  direction in the site's frame (the body's frame: ``(d_x, 0, +-d_z)`` on a planar body,
  ``(d_1, d_2, d_3)`` in ``e1, e2, e3`` on a spatial one).
* **gravity**: ``<option gravity>``.

A ``pose`` given to :func:`to_mjcf` (the CLI gives the model file's ``reference_pose``) is
the keyframe ``"reference_pose"``. The bodies are written depth first (MuJoCo's order),
so the map's joint order is that of MuJoCo's ``qpos``.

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
does not know, a spatial body whose basic points are not its own (fixed, partly fixed or
shared with another body: that would be a joint between bodies, which the export does not
map). Spatial models (axes x, y, z) export point masses (up to three slides), spatial
rigid bodies (free joints), cables between any of their points and thrusters.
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
    RigidBody3D,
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
#: the name of the keyframe of the pose given to :func:`to_mjcf`
_POSE_KEY = "reference_pose"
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

    A spatial rigid body (:class:`~servoctc.elements.RigidBody3D`) is a root with a free
    joint ``free``: ``basic`` are the indices in ``q`` of its twelve basic coordinates
    ``[r_0; r_1; r_2; u]``, ``local`` the local positions ``x0, x1, x2`` and components
    ``ub`` (the MuJoCo body frame is the element's local frame), ``binv`` the rows of
    ``B^-1`` (``R = [r_1 - r_0, r_2 - r_0, u] B^-1``).
    """

    name: str
    parent: int
    pos: tuple[float, ...]
    slides: tuple[tuple[str, int, int], ...] = ()
    hinge: str | None = None
    segment: tuple[tuple[Term, ...], tuple[Term, ...]] | None = None
    theta0: float = 0.0
    dependent: tuple[tuple[int, int, tuple[float, float]], ...] = ()
    free: str | None = None
    basic: tuple[int, ...] = ()
    local: tuple[tuple[float, float, float], ...] = ()
    binv: tuple[tuple[float, float, float], ...] = ()


@dataclass(frozen=True)
class CoordinateMap:
    """Natural coordinates ``q, qdot`` <-> MuJoCo's ``qpos, qvel``.

    The map walks the exported tree of bodies (:class:`Frame`): slide joints are
    coordinates; a hinge angle is the angle of a segment of two points (less the
    parent's); a free joint is the pose of a spatial body (its frame from the basic
    points and vector, see :func:`spatial_pose`); the dependent coordinates follow from
    the bodies' poses. The joints' addresses in ``qpos`` and ``qvel`` are MuJoCo's
    (:meth:`bind`); a slide or hinge has one of each, a free joint 7 in ``qpos``
    (position, unit quaternion ``w, x, y, z``) and 6 in ``qvel`` (MuJoCo's convention:
    the linear velocity of the body's origin in the world frame, then the angular
    velocity in the body's own frame).
    """

    n: int
    frames: tuple[Frame, ...]
    _adr: dict[str, int] = field(default_factory=dict, compare=False)
    _vadr: dict[str, int] = field(default_factory=dict, compare=False)

    @property
    def joints(self) -> tuple[str, ...]:
        """The names of the exported joints, in tree order."""
        out: list[str] = []
        for f in self.frames:
            out += [j for j, _, _ in f.slides] + ([f.hinge] if f.hinge else [])
            out += [f.free] if f.free else []
        return tuple(out)

    @property
    def slides(self) -> dict[str, int]:
        """Slide joint -> index of its coordinate in ``q``."""
        return {j: k for f in self.frames for j, _, k in f.slides}

    @property
    def hinges(self) -> tuple[str, ...]:
        return tuple(f.hinge for f in self.frames if f.hinge)

    @property
    def free_joints(self) -> tuple[str, ...]:
        """The free joints (one per spatial rigid body)."""
        return tuple(f.free for f in self.frames if f.free)

    def bind(
        self, qpos_address: dict[str, int], qvel_address: dict[str, int] | None = None
    ) -> CoordinateMap:
        """A copy that knows each joint's address in ``qpos`` and in ``qvel`` (MuJoCo's
        ``jnt_qposadr``, ``jnt_dofadr``; ``qvel_address`` may be left out when the model
        has no free joint: then the two agree)."""
        vel = dict(qpos_address) if qvel_address is None else dict(qvel_address)
        if qvel_address is None and self.free_joints:
            raise ModelError(
                "CoordinateMap.bind: the model has free joints, whose qpos and qvel "
                "addresses differ; give qvel_address too"
            )
        missing = [j for j in self.joints if j not in qpos_address or j not in vel]
        if missing:
            raise ModelError(f"CoordinateMap: the MuJoCo model has no joints {missing}")
        return CoordinateMap(self.n, self.frames, dict(qpos_address), vel)

    def _layout(self) -> tuple[dict[str, int], dict[str, int], int, int]:
        """Addresses in ``qpos`` and ``qvel`` and their lengths (MuJoCo's once bound, else
        the joints one after the other)."""
        free = set(self.free_joints)
        if self._adr:
            qa, va = self._adr, self._vadr
        else:
            qa, va, nq, nv = {}, {}, 0, 0
            for j in self.joints:
                qa[j], va[j] = nq, nv
                nq, nv = nq + (7 if j in free else 1), nv + (6 if j in free else 1)
        nq = max((a + (7 if j in free else 1) for j, a in qa.items()), default=0)
        nv = max((a + (6 if j in free else 1) for j, a in va.items()), default=0)
        return qa, va, nq, nv

    def to_mujoco(self, q: Any, qdot: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(qpos, qvel)`` of ``(q, qdot)``; only the hinges' segments set the angles, and
        a spatial body's pose is the rigid motion nearest its basic coordinates (a state
        off the constraints is projected onto them)."""
        # plain floats: this runs every plant step, on a few numbers
        x = np.asarray(q, dtype=float).tolist()
        xd = np.asarray(qdot, dtype=float).tolist()
        adr, vadr, nq, nv = self._layout()
        qpos, qvel = [0.0] * nq, [0.0] * nv
        theta, omega = [0.0] * len(self.frames), [0.0] * len(self.frames)
        for i, f in enumerate(self.frames):
            if f.free:
                o, quat, od, w_local = spatial_pose(f, x, xd)
                a, b = adr[f.free], vadr[f.free]
                qpos[a : a + 7] = [*o, *quat]
                qvel[b : b + 6] = [*od, *w_local]
                continue
            tp, wp = (theta[f.parent], omega[f.parent]) if f.parent >= 0 else (0.0, 0.0)
            for joint, _, k in f.slides:
                qpos[adr[joint]], qvel[vadr[joint]] = x[k], xd[k]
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
                qpos[adr[f.hinge]], qvel[vadr[f.hinge]] = rel, w - wp
                theta[i], omega[i] = tp + rel, w
        return np.array(qpos), np.array(qvel)

    def from_mujoco(self, qpos: Any, qvel: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qdot)`` of MuJoCo's state: on the geometric constraints by construction."""
        adr, vadr, _, _ = self._layout()
        qp = np.asarray(qpos, dtype=float).tolist()
        qv = np.asarray(qvel, dtype=float).tolist()
        q, qd = [0.0] * self.n, [0.0] * self.n
        nf = len(self.frames)
        theta, omega = [0.0] * nf, [0.0] * nf
        origin: list[list[float]] = [[]] * nf
        vel: list[list[float]] = [[]] * nf
        for i, f in enumerate(self.frames):
            if f.free:
                a, b = adr[f.free], vadr[f.free]
                spatial_coordinates(f, qp[a : a + 7], qv[b : b + 6], q, qd)
                continue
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
                o[axis], v[axis] = qp[adr[joint]], qv[vadr[joint]]
                q[k], qd[k] = qp[adr[joint]], qv[vadr[joint]]
            th, w = tp, wp
            if f.hinge:
                th, w = tp + qp[adr[f.hinge]], wp + qv[vadr[f.hinge]]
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


# -- spatial bodies: natural coordinates <-> pose and twist --------------------------------
# plain floats and nested lists: these run every plant step, on a few numbers (numpy's
# per-call overhead would be most of a MuJoCo step)
Mat3 = list[list[float]]
Vec3 = list[float]


def _mul(A: Mat3, B: Mat3) -> Mat3:
    return [
        [A[i][0] * B[0][j] + A[i][1] * B[1][j] + A[i][2] * B[2][j] for j in range(3)]
        for i in range(3)
    ]


def _mul_t(A: Mat3, B: Mat3) -> Mat3:
    """``A B^T``."""
    return [
        [A[i][0] * B[j][0] + A[i][1] * B[j][1] + A[i][2] * B[j][2] for j in range(3)]
        for i in range(3)
    ]


def _apply(A: Mat3, v: Any) -> Vec3:
    return [A[i][0] * v[0] + A[i][1] * v[1] + A[i][2] * v[2] for i in range(3)]


def _apply_t(A: Mat3, v: Any) -> Vec3:
    """``A^T v``."""
    return [A[0][i] * v[0] + A[1][i] * v[1] + A[2][i] * v[2] for i in range(3)]


def _cross(a: Any, b: Any) -> Vec3:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def nearest_rotation(A: Any) -> Mat3:
    """The rotation matrix nearest ``A`` (3 x 3) in the Frobenius norm: its polar factor
    ``U V^T`` (``A = U S V^T``; ``U diag(1, 1, -1) V^T`` if ``det A < 0``). Near a rotation
    (``|A^T A - 1| < 0.1``) by Newton-Schulz steps ``R <- R (3 - R^T R) / 2``, which converge
    quadratically to the polar factor (none on the constraints: ``A`` is a rotation there
    to round-off); farther off, or near a mirror (``det A <= 0``), by the SVD."""
    R = [[float(a) for a in row] for row in A]
    det = (
        R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1])
        - R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0])
        + R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0])
    )
    if det > 0:  # near a mirror (det <= 0): the SVD
        for _ in range(8):
            E = _mul(_transpose(R), R)
            err = max(abs(E[i][j] - (i == j)) for i in range(3) for j in range(3))
            if err <= 1e-15:
                return R
            if err > 0.1:
                break
            I3E = [[0.5 * ((3.0 if i == j else 0.0) - E[i][j]) for j in range(3)] for i in range(3)]
            R = _mul(R, I3E)
        else:
            return R
    U, _, Vt = np.linalg.svd(np.array(A, dtype=float))
    if np.linalg.det(U @ Vt) < 0:
        U[:, -1] = -U[:, -1]
    return (U @ Vt).tolist()


def _transpose(A: Mat3) -> Mat3:
    return [[A[j][i] for j in range(3)] for i in range(3)]


def quaternion(R: Any) -> tuple[float, float, float, float]:
    """The unit quaternion ``(w, x, y, z)`` of the rotation matrix ``R`` (MuJoCo's order and
    sense: ``R`` takes body-frame components to world components), ``w >= 0``
    (Shepperd's method: the largest of the four squares first)."""
    (a, b, c), (d, e, f), (g, h, k) = (tuple(float(x) for x in row) for row in R)
    tr = a + e + k
    if tr >= max(a, e, k):
        s = 2.0 * math.sqrt(1.0 + tr)
        out = (0.25 * s, (h - f) / s, (c - g) / s, (d - b) / s)
    elif a >= e and a >= k:
        s = 2.0 * math.sqrt(1.0 + a - e - k)
        out = ((h - f) / s, 0.25 * s, (b + d) / s, (c + g) / s)
    elif e >= k:
        s = 2.0 * math.sqrt(1.0 + e - a - k)
        out = ((c - g) / s, (b + d) / s, 0.25 * s, (f + h) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + k - a - e)
        out = ((d - b) / s, (c + g) / s, (f + h) / s, 0.25 * s)
    sign = -1.0 if out[0] < 0 else 1.0
    return (sign * out[0], sign * out[1], sign * out[2], sign * out[3])


def rotation(quat: Any) -> Mat3:
    """The rotation matrix (rows) of a quaternion ``(w, x, y, z)`` (normalised here)."""
    w, x, y, z = (float(c) for c in quat)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]


def spatial_pose(
    f: Frame, x: list[float], xd: list[float]
) -> tuple[Vec3, tuple[float, ...], Vec3, Vec3]:
    """A spatial body's free-joint state from its natural coordinates ``[r_0; r_1; r_2;
    u]`` and their rates: ``(o, quat, o_dot, omega_local)``.

    ``R`` is the rotation nearest ``[r_1 - r_0, r_2 - r_0, u] B^-1`` (exactly that matrix on
    the constraints), ``o = mean(r_k) - R mean(x_k)`` the world position of the local
    origin (the rigid placement nearest the three basic points, for that ``R``); the
    angular velocity ``omega`` (world) is the axial vector of the skew part of ``Rdot
    R^T`` with ``Rdot = [v_1 - v_0, v_2 - v_0, udot] B^-1``; ``o_dot = mean(v_k) - omega x
    R mean(x_k)`` (world frame) and ``omega_local = R^T omega``: MuJoCo's free-joint
    ``qvel`` convention.
    """
    X = [[x[k] for k in f.basic[3 * i : 3 * i + 3]] for i in range(4)]
    V = [[xd[k] for k in f.basic[3 * i : 3 * i + 3]] for i in range(4)]
    # D: columns r_1 - r_0, r_2 - r_0, u (rows are world components)
    D = [[X[1][i] - X[0][i], X[2][i] - X[0][i], X[3][i]] for i in range(3)]
    Dd = [[V[1][i] - V[0][i], V[2][i] - V[0][i], V[3][i]] for i in range(3)]
    Binv = [list(r) for r in f.binv]
    R = nearest_rotation(_mul(D, Binv))
    W = _mul_t(_mul(Dd, Binv), R)
    omega = [0.5 * (W[2][1] - W[1][2]), 0.5 * (W[0][2] - W[2][0]), 0.5 * (W[1][0] - W[0][1])]
    xbar = [(f.local[0][i] + f.local[1][i] + f.local[2][i]) / 3.0 for i in range(3)]
    m = _apply(R, xbar)
    wm = _cross(omega, m)
    o = [(X[0][i] + X[1][i] + X[2][i]) / 3.0 - m[i] for i in range(3)]
    od = [(V[0][i] + V[1][i] + V[2][i]) / 3.0 - wm[i] for i in range(3)]
    return o, quaternion(R), od, _apply_t(R, omega)


def spatial_coordinates(
    f: Frame, qpos: list[float], qvel: list[float], q: list[float], qd: list[float]
) -> None:
    """Write a spatial body's natural coordinates and rates into ``q``, ``qd`` from its
    free joint's ``qpos`` (7) and ``qvel`` (6): ``r_k = o + R x_k``, ``u = R ub``,
    ``v_k = o_dot + omega x R x_k``, ``udot = omega x u`` (``omega = R omega_local``)."""
    R = rotation(qpos[3:7])
    omega = _apply(R, qvel[3:6])
    for i, xb in enumerate(f.local):  # x0, x1, x2, then ub
        r = _apply(R, xb)
        w = _cross(omega, r)
        idx = f.basic[3 * i : 3 * i + 3]
        for j in range(3):
            if i < 3:
                q[idx[j]], qd[idx[j]] = qpos[j] + r[j], qvel[j] + w[j]
            else:
                q[idx[j]], qd[idx[j]] = r[j], w[j]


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
    #: m, c, inertia about c: I_y (planar) or the 3 x 3 tensor in the body axes (spatial)
    masses: list[tuple[float, np.ndarray, Any]] = field(default_factory=list)
    sites: dict[str, np.ndarray] = field(default_factory=dict)  # local positions (3-D)
    slides: list[tuple[str, int, int]] = field(default_factory=list)
    hinge: str | None = None
    segment: tuple[tuple[Term, ...], tuple[Term, ...]] | None = None
    theta0: float = 0.0
    dependent: list[tuple[int, int, tuple[float, float]]] = field(default_factory=list)
    spatial: RigidBody3D | None = None  # a spatial rigid body on a free joint
    basic: list[int] = field(default_factory=list)  # its basic coordinates' indices


def _fmt(x: Any) -> str:
    return " ".join(repr(float(v) + 0.0) for v in np.atleast_1d(x))


_Y_HINGE = np.array([0.0, -1.0, 0.0])


class _Exporter:
    def __init__(
        self, model: Model, timestep: float, unilateral_cables: bool, pose: Any = None
    ) -> None:
        self.model, self.timestep = model, timestep
        self.unilateral_cables = unilateral_cables
        self.pose = None if pose is None else model.coordinate_vector(pose, "pose")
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

    def _place_spatial(self, b: RigidBody3D) -> None:
        """A spatial rigid body: a root body on a free joint, its frame the element's local
        frame; its basic points and vector must be its own coordinates."""
        owner = f"RigidBody3D {b.name!r}"
        for ref in b.points:
            if not self._free(ref) or len(self.points[ref].components) != 3:
                raise MjcfExportError(
                    f"MJCF export: {owner}: basic point {ref!r} must have three coordinates "
                    "of its own (the export gives a spatial body a free joint; a basic point "
                    "that is fixed, partly fixed or shares coordinates with another body "
                    "would be a joint between bodies, which it does not map)"
                )
        body = _Body(b.name, None, np.zeros(3), spatial=b)
        for ref in b.points:
            for c in self.points[ref].components:
                self._own(str(c), owner)
                body.basic.append(self.index[str(c)])
        for c in b.vector:
            self._own(c, owner)
            body.basic.append(self.index[c])
        body.masses.append((b.mass, np.array(b.com), b.inertia_tensor))
        for ref, xl in zip(b.points, b.points_local, strict=True):
            body.sites[ref] = np.array(xl)
        for key, xb in {"C": b.com, **b.local_points}.items():
            body.sites[f"{b.name}.{key}"] = np.array(xb)
        self._add_body(body)
        self.body_of_rigid[b.name] = body

    # -- point masses --
    def _merge(self, pm: PointMass) -> bool:
        """A point mass on a point of a placed body (or a fixed point) joins it."""
        if pm.point in self.site_of:
            body, pos = self.site_of[pm.point]
            if body is not None:
                body.masses.append((pm.mass, pos, np.zeros((3, 3)) if body.spatial else 0.0))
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
        """Place the bodies: spatial rigid bodies (free joints) first; then hinged ones (on a
        placed body or a fixed point), then a new root (a free planar rigid body, else the
        point mass with the fewest coordinates), and again, until all are placed."""
        for b in self.model.bodies:
            if not isinstance(b, RigidBody2D | RigidBody3D | PointMass):
                raise MjcfExportError(
                    f"MJCF export: {type(b).__name__} {b.name!r} is not supported; the export "
                    "knows PointMass, RigidBody2D and RigidBody3D"
                )
        for b in self.model.bodies:  # spatial bodies: roots on free joints, placed first
            if isinstance(b, RigidBody3D):
                self._place_spatial(b)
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
        self.bodies = _depth_first(self.bodies)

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
                **_free_frame(b),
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
                        "not a slide joint in MuJoCo (a dependent coordinate: of a planar body's "
                        "second point, a pendulum's bob, a spatial body's basic points or "
                        "vector); a force on it is no joint motor"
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
                rb = self._rigid_element(a.body)
                if isinstance(rb, RigidBody3D):  # the site's frame is the body's local frame
                    gear = np.array([*a.local_direction, 0.0, 0.0, 0.0])
                else:
                    sign = 1.0 if rb.zbar_side == "left" else -1.0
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

    def _rigid_element(self, name: str) -> RigidBody2D | RigidBody3D:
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
            if body.spatial is not None:
                ET.SubElement(el, "freejoint", name=f"{body.name}.free")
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
        actuator = ET.Element("actuator")
        tendon = ET.Element("tendon")
        names = self.actuator_xml(actuator, tendon)
        if len(tendon):
            root.append(tendon)
        if len(actuator):
            root.append(actuator)
        head = (
            f"<!-- MJCF of servoctc model {md.name!r}, written by servoctc.plants.to_mjcf. "
            f"Coordinates: {', '.join(md.coordinates)}. -->\n"
        )
        cmap = CoordinateMap(md.n, self.frames())
        missing = [c for c in md.coordinates if c not in self.owner]
        if missing:
            raise MjcfExportError(
                f"MJCF export: coordinates {missing} of model {md.name!r} are not the "
                "coordinates of a point mass or a rigid body's basic point"
            )
        if self.pose is not None:
            qpos, _ = cmap.to_mujoco(self.pose, np.zeros(md.n))
            keys = ET.SubElement(root, "keyframe")
            ET.SubElement(keys, "key", name=_POSE_KEY, qpos=_fmt(qpos))
        ET.indent(root)
        xml = head + ET.tostring(root, encoding="unicode") + "\n"
        return MjcfExport(xml, cmap, tuple(md.point_names), tuple(names))


def _depth_first(bodies: list[_Body]) -> list[_Body]:
    """The bodies in MuJoCo's order, depth first through the tree (each body's subtree
    right after it), so that the map's joint order is the order of MuJoCo's ``qpos``."""
    out: list[_Body] = []

    def visit(parent: _Body | None) -> None:
        for b in bodies:
            if b.parent is parent:
                out.append(b)
                visit(b)

    visit(None)
    return out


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


def _free_frame(b: _Body) -> dict[str, Any]:
    """A spatial body's entries of its :class:`Frame` (none for other bodies)."""
    if b.spatial is None:
        return {}
    rb = b.spatial
    return {
        "free": f"{b.name}.free",
        "basic": tuple(b.basic),
        "local": (*rb.points_local, rb.vector_local),
        "binv": tuple(tuple(r) for r in np.linalg.inv(rb.basis_matrix()).tolist()),
    }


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
    return _Exporter(model, timestep, bool(unilateral_cables), pose).build()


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
