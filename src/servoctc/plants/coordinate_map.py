r"""The map between servoctc's natural coordinates and MuJoCo's joint coordinates.

The MJCF export (:func:`servoctc.plants.mjcf.to_mjcf`) writes a tree of MuJoCo bodies and,
for each, a :class:`Frame`: how its joints' positions follow from ``q`` and back.
:class:`CoordinateMap` walks the frames at run time (:class:`~servoctc.plants.MujocoPlant`
converts every state it sets or reads):

* a **slide joint** is a coordinate (a point's component);
* a **hinge** (planar models, axis ``-y``) is the counter-clockwise angle in the (x, z)
  plane of a segment of two points, less its parent body's angle and ``theta0`` (a
  pendulum's bob hangs straight down at zero)::

          z                                 phi = atan2(z_j - z_i, x_j - x_i)
          ^        o P_j                    x_j = x_i + L cos(phi)
          |      /                          z_j = z_i + L sin(phi)
          |    / phi
          |  o P_i --------> x

  and the dependent coordinates (the second point of a planar body, a bob) follow from
  the bodies' poses;
* a **free joint** is the pose of a spatial rigid body in basic natural coordinates
  (basic points ``P0, P1, P2`` and unit vector ``u``; ``B = [x1 - x0, x2 - x0, ub]`` from
  their local positions)::

        R = [r_1 - r_0, r_2 - r_0, u] B^-1
        qpos = (o, quat(R))                    o = r_k - R x_k: the local origin, world
        qvel = (o_dot, R^T omega)              o_dot in world axes, omega (world) from
                                               Rdot R^T; MuJoCo's free-joint convention:
                                               linear velocity in the world frame,
                                               angular velocity in the body frame
        back: r_k = o + R x_k, u = R ub, v_k = o_dot + omega x R x_k, udot = omega x u

  (``quat`` is ``w, x, y, z``). Off the constraints, ``R`` is the nearest rotation (polar
  factor) and ``o`` fits the mean of the three basic points (:func:`spatial_pose`).

The map is written once, over an arithmetic ``ops`` (:data:`FLOATS`: Python floats;
:class:`Symbols`: CasADi SX), so that :meth:`CoordinateMap.functions` generates both
directions as CasADi functions from the same code: the MuJoCo plant evaluates those (in
its Python loop through bound buffers, in its C loop as generated C), and the float form
serves the rest (:meth:`CoordinateMap.to_mujoco`, ``from_mujoco``). A branch on the state
is ``ops.where(c, then, else_)`` (lazy for floats, CasADi's ``if_else`` for SX), a
maximum ``ops.fmax``; the symbolic form cannot take the SVD of :func:`nearest_rotation`,
it says where that would be needed (the ``ok`` output, 0 there).

A new kind of frame plugs in by writing its part of :meth:`CoordinateMap.mujoco_state`
and :meth:`CoordinateMap.natural_state` with ``ops``' functions (``ops.atan2``,
``ops.sin``, ``ops.cos``, ``ops.sqrt``, ``ops.fmax``, ``ops.where``, ``ops.both``,
``ops.either``, ``ops.negate``, ``ops.nearest_rotation``) and the generic helpers below
(``_mul``, ``_apply``, ``_cross``, :func:`quaternion`, :func:`rotation`), and branching in
Python only on the frame's structure (its fields), never on the state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ModelError

__all__ = [
    "FLOATS",
    "CoordinateMap",
    "Frame",
    "Symbols",
    "Term",
    "nearest_rotation",
    "quaternion",
    "rotation",
    "spatial_coordinates",
    "spatial_pose",
]

#: a point's component in natural coordinates: (q index, 0.0) or (-1, fixed value)
Term = tuple[int, float]


class _Floats:
    """The map's arithmetic on Python floats (:data:`FLOATS`): ``math``'s functions, a
    branch evaluated only where it is taken."""

    symbolic = False
    atan2 = staticmethod(math.atan2)
    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    sqrt = staticmethod(math.sqrt)

    @staticmethod
    def fmax(*xs: Any) -> Any:
        return max(xs)

    @staticmethod
    def where(c: Any, then: Any, else_: Any) -> Any:
        """``then()`` if ``c`` else ``else_()`` (callables: only the branch taken runs)."""
        return then() if c else else_()

    @staticmethod
    def both(a: Any, b: Any) -> Any:
        return a and b

    @staticmethod
    def either(a: Any, b: Any) -> Any:
        return a or b

    @staticmethod
    def negate(a: Any) -> Any:
        return not a

    @staticmethod
    def nearest_rotation(A: Any) -> Mat3:
        return nearest_rotation(A)


#: the float arithmetic of the map (its default)
FLOATS = _Floats()


class Symbols:
    """The map's arithmetic on CasADi SX scalars, for :meth:`CoordinateMap.functions`: a
    branch is ``if_else`` of both sides (``(c ? a : 0) + (!c ? b : 0)``, the value of the
    side taken), and :meth:`nearest_rotation` records in :attr:`flags` where the float form
    would take the SVD (there the symbolic rotation is not the nearest one)."""

    symbolic = True
    atan2 = staticmethod(ca.atan2)
    sin = staticmethod(ca.sin)
    cos = staticmethod(ca.cos)
    sqrt = staticmethod(ca.sqrt)

    def __init__(self) -> None:
        #: SX conditions, each 1 where the symbolic form equals the float one
        self.flags: list[Any] = []

    @staticmethod
    def fmax(*xs: Any) -> Any:
        out = xs[0]
        for x in xs[1:]:
            out = ca.fmax(out, x)
        return out

    @staticmethod
    def where(c: Any, then: Any, else_: Any) -> Any:
        a, b = then(), else_()
        if isinstance(a, (list, tuple)):
            pairs = zip(a, b, strict=True)
            return type(a)(Symbols.where(c, lambda x=x: x, lambda y=y: y) for x, y in pairs)
        return ca.if_else(c, a, b)

    @staticmethod
    def both(a: Any, b: Any) -> Any:
        return ca.logic_and(a, b)

    @staticmethod
    def either(a: Any, b: Any) -> Any:
        return ca.logic_or(a, b)

    @staticmethod
    def negate(a: Any) -> Any:
        return ca.logic_not(a)

    def nearest_rotation(self, A: Any) -> Mat3:
        R, ok = _polar(A, self)
        self.flags.append(ok)
        return R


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


#: CoordinateMap.functions() by map (its frames and MuJoCo addresses)
_FUNCTIONS: dict[tuple, tuple[ca.Function, ca.Function]] = {}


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
        x = np.asarray(q, dtype=float).tolist()
        xd = np.asarray(qdot, dtype=float).tolist()
        qpos, qvel = self.mujoco_state(x, xd)
        return np.array(qpos), np.array(qvel)

    def mujoco_state(self, x: list[Any], xd: list[Any], ops: Any = FLOATS) -> tuple[list, list]:
        """:meth:`to_mujoco` on lists of scalars (floats, or SX with ``ops`` a
        :class:`Symbols`): ``(qpos, qvel)`` as lists."""
        adr, vadr, nq, nv = self._layout()
        qpos: list[Any] = [0.0] * nq
        qvel: list[Any] = [0.0] * nv
        theta: list[Any] = [0.0] * len(self.frames)
        omega: list[Any] = [0.0] * len(self.frames)
        for i, f in enumerate(self.frames):
            if f.free:
                o, quat, od, w_local = spatial_pose(f, x, xd, ops)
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
                rel = ops.atan2(dz, dx) - f.theta0 - tp
                rel = ops.atan2(ops.sin(rel), ops.cos(rel))
                w = (dx * vz - dz * vx) / (dx * dx + dz * dz)
                qpos[adr[f.hinge]], qvel[vadr[f.hinge]] = rel, w - wp
                theta[i], omega[i] = tp + rel, w
        return qpos, qvel

    def from_mujoco(self, qpos: Any, qvel: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qdot)`` of MuJoCo's state: on the geometric constraints by construction."""
        qp = np.asarray(qpos, dtype=float).tolist()
        qv = np.asarray(qvel, dtype=float).tolist()
        q, qd = self.natural_state(qp, qv)
        return np.array(q), np.array(qd)

    def natural_state(self, qp: list[Any], qv: list[Any], ops: Any = FLOATS) -> tuple[list, list]:
        """:meth:`from_mujoco` on lists of scalars (floats, or SX with ``ops`` a
        :class:`Symbols`): ``(q, qdot)`` as lists."""
        adr, vadr, _, _ = self._layout()
        q: list[Any] = [0.0] * self.n
        qd: list[Any] = [0.0] * self.n
        nf = len(self.frames)
        theta: list[Any] = [0.0] * nf
        omega: list[Any] = [0.0] * nf
        origin: list[list[Any]] = [[]] * nf
        vel: list[list[Any]] = [[]] * nf
        for i, f in enumerate(self.frames):
            if f.free:
                a, b = adr[f.free], vadr[f.free]
                spatial_coordinates(f, qp[a : a + 7], qv[b : b + 6], q, qd, ops)
                continue
            if f.parent < 0:
                o, v, tp, wp = list(f.pos), [0.0] * len(f.pos), 0.0, 0.0
            else:  # planar: the origin is a point of the parent
                p = f.parent
                tp, wp = theta[p], omega[p]
                c, s = ops.cos(tp), ops.sin(tp)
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
                c, s = ops.cos(th), ops.sin(th)
                for k, axis, (lx, lz) in f.dependent:
                    rx, rz = c * lx - s * lz, s * lx + c * lz
                    if axis == 0:
                        q[k], qd[k] = o[0] + rx, v[0] - w * rz
                    else:
                        q[k], qd[k] = o[1] + rz, v[1] + w * rx
        return q, qd

    def functions(self) -> tuple[ca.Function, ca.Function]:
        """Both directions as CasADi functions, generated from the same code as the float
        map (:class:`Symbols`): ``to_mujoco(q, qdot, near) -> (qpos, qvel, ok)`` and
        ``to_natural(qpos, qvel) -> (q, qdot)``, in MuJoCo's layout (:meth:`bind`).
        ``near`` (``nq``) is not read (the hinge angles are the principal ones); ``ok`` is
        1 where they equal the float map, 0 where its :func:`nearest_rotation` would take
        the SVD (a spatial body's frame far off a rotation, or a mirror: a state far off
        the constraints), where the caller maps with the float form instead. The same
        operations as the float map in the same order: they agree with it bit for bit but
        for the sign of a zero (CasADi folds ``0 * x`` to ``0``, and ``if_else`` adds a
        ``+0``). Built once per map (frames and addresses) in a process."""
        key = (
            self.n,
            self.frames,
            tuple(sorted(self._adr.items())),
            tuple(sorted(self._vadr.items())),
        )
        hit = _FUNCTIONS.get(key)
        if hit is None:
            if len(_FUNCTIONS) > 64:
                _FUNCTIONS.clear()
            hit = _FUNCTIONS[key] = self._build_functions()
        return hit

    def _build_functions(self) -> tuple[ca.Function, ca.Function]:
        _, _, nq, nv = self._layout()
        q, qd = ca.SX.sym("q", self.n), ca.SX.sym("qdot", self.n)
        near = ca.SX.sym("near", nq)
        ops = Symbols()
        qpos, qvel = self.mujoco_state(
            [q[i] for i in range(self.n)], [qd[i] for i in range(self.n)], ops
        )
        ok = ca.SX(1.0)
        for flag in ops.flags:
            ok = ca.logic_and(ok, flag)
        to_mj = ca.Function(
            "to_mujoco",
            [q, qd, near],
            [ca.vertcat(*qpos), ca.vertcat(*qvel), ok],
            ["q", "qdot", "near"],
            ["qpos", "qvel", "ok"],
        )
        qp, qv = ca.SX.sym("qpos", nq), ca.SX.sym("qvel", nv)
        qn, qdn = self.natural_state([qp[i] for i in range(nq)], [qv[i] for i in range(nv)], ops)
        to_nat = ca.Function(
            "to_natural",
            [qp, qv],
            [ca.vertcat(*qn), ca.vertcat(*qdn)],
            ["qpos", "qvel"],
            ["q", "qdot"],
        )
        return to_mj, to_nat


# -- spatial bodies: natural coordinates <-> pose and twist --------------------------------
# nested lists of scalars (floats, or CasADi SX for the generated form): the same code
# gives both; the helpers use only + and *, the rest goes through ``ops``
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
    R, ok = _polar([[float(a) for a in row] for row in A], FLOATS)
    if ok:
        return R
    U, _, Vt = np.linalg.svd(np.array(A, dtype=float))
    if np.linalg.det(U @ Vt) < 0:
        U[:, -1] = -U[:, -1]
    return (U @ Vt).tolist()


def _polar(A: Mat3, ops: Any) -> tuple[Mat3, Any]:
    """The Newton-Schulz part of :func:`nearest_rotation` on ``ops``' scalars: ``(R, ok)``,
    ``ok`` false where the SVD is needed (``det A <= 0``, or ``|R^T R - 1| > 0.1`` before
    convergence). The float form stops at convergence (``|R^T R - 1| <= 1e-15``), the
    symbolic one runs its eight steps, each past that point leaving ``R`` as it is: the
    same ``R``."""
    R = A
    det = (
        R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1])
        - R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0])
        + R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0])
    )
    running, ok = det > 0, False
    for _ in range(8):
        if not ops.symbolic and not running:
            break
        E = _mul(_transpose(R), R)
        err = ops.fmax(
            *(abs(E[i][j] - (1.0 if i == j else 0.0)) for i in range(3) for j in range(3))
        )
        done = err <= 1e-15
        ok = ops.either(ok, ops.both(running, done))
        running = ops.both(running, ops.both(ops.negate(done), ops.negate(err > 0.1)))
        R = ops.where(running, lambda R=R, E=E: _mul(R, _halved(E)), lambda R=R: R)
    return R, ops.either(ok, running)


def _halved(E: Mat3) -> Mat3:
    """``(3 - E) / 2``, the Newton-Schulz factor."""
    return [[0.5 * ((3.0 if i == j else 0.0) - E[i][j]) for j in range(3)] for i in range(3)]


def _transpose(A: Mat3) -> Mat3:
    return [[A[j][i] for j in range(3)] for i in range(3)]


def quaternion(R: Any, ops: Any = FLOATS) -> tuple[Any, Any, Any, Any]:
    """The unit quaternion ``(w, x, y, z)`` of the rotation matrix ``R`` (MuJoCo's order and
    sense: ``R`` takes body-frame components to world components), ``w >= 0``
    (Shepperd's method: the largest of the four squares first)."""
    rows = R if ops.symbolic else [[float(x) for x in row] for row in R]
    (a, b, c), (d, e, f), (g, h, k) = (tuple(row) for row in rows)
    tr = a + e + k

    def w_first() -> tuple[Any, ...]:
        s = 2.0 * ops.sqrt(1.0 + tr)
        return (0.25 * s, (h - f) / s, (c - g) / s, (d - b) / s)

    def x_first() -> tuple[Any, ...]:
        s = 2.0 * ops.sqrt(1.0 + a - e - k)
        return ((h - f) / s, 0.25 * s, (b + d) / s, (c + g) / s)

    def y_first() -> tuple[Any, ...]:
        s = 2.0 * ops.sqrt(1.0 + e - a - k)
        return ((c - g) / s, (b + d) / s, 0.25 * s, (f + h) / s)

    def z_first() -> tuple[Any, ...]:
        s = 2.0 * ops.sqrt(1.0 + k - a - e)
        return ((d - b) / s, (c + g) / s, (f + h) / s, 0.25 * s)

    out = ops.where(
        tr >= ops.fmax(a, e, k),
        w_first,
        lambda: ops.where(
            ops.both(a >= e, a >= k), x_first, lambda: ops.where(e >= k, y_first, z_first)
        ),
    )
    sign = ops.where(out[0] < 0, lambda: -1.0, lambda: 1.0)
    return (sign * out[0], sign * out[1], sign * out[2], sign * out[3])


def rotation(quat: Any, ops: Any = FLOATS) -> Mat3:
    """The rotation matrix (rows) of a quaternion ``(w, x, y, z)`` (normalised here)."""
    w, x, y, z = quat if ops.symbolic else (float(c) for c in quat)
    n = ops.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]


def spatial_pose(
    f: Frame, x: list[Any], xd: list[Any], ops: Any = FLOATS
) -> tuple[Vec3, tuple[Any, ...], Vec3, Vec3]:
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
    R = ops.nearest_rotation(_mul(D, Binv))
    W = _mul_t(_mul(Dd, Binv), R)
    omega = [0.5 * (W[2][1] - W[1][2]), 0.5 * (W[0][2] - W[2][0]), 0.5 * (W[1][0] - W[0][1])]
    xbar = [(f.local[0][i] + f.local[1][i] + f.local[2][i]) / 3.0 for i in range(3)]
    m = _apply(R, xbar)
    wm = _cross(omega, m)
    o = [(X[0][i] + X[1][i] + X[2][i]) / 3.0 - m[i] for i in range(3)]
    od = [(V[0][i] + V[1][i] + V[2][i]) / 3.0 - wm[i] for i in range(3)]
    return o, quaternion(R, ops), od, _apply_t(R, omega)


def spatial_coordinates(
    f: Frame, qpos: list[Any], qvel: list[Any], q: list[Any], qd: list[Any], ops: Any = FLOATS
) -> None:
    """Write a spatial body's natural coordinates and rates into ``q``, ``qd`` from its
    free joint's ``qpos`` (7) and ``qvel`` (6): ``r_k = o + R x_k``, ``u = R ub``,
    ``v_k = o_dot + omega x R x_k``, ``udot = omega x u`` (``omega = R omega_local``)."""
    R = rotation(qpos[3:7], ops)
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
