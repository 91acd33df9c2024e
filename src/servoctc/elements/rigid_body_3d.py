"""A spatial rigid body in basic natural coordinates: three points and one unit vector."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from pydantic import Field

from .._core import validate as v
from .._core.errors import ModelError
from .base import InertialElement, Kinematics
from .constraints import NaturalConstraints3D
from .drawing import Drawable, Marker, Polygon
from .local_points import body_eigenvalues, local_points_of
from .schema import FileContext, FileEntry, Number

__all__ = ["RigidBody3D"]


@dataclass(frozen=True, slots=True)
class RigidBody3D(InertialElement):
    r"""A spatial rigid body in basic natural coordinates: three points and one unit vector.

    The coordinate set (García de Jalón & Bayo 1994, ch. 3) is the world positions of three
    non-collinear basic points ``P0, P1, P2`` of the body and one body-fixed unit vector
    ``u``, not in their plane::

                       u (unit vector, 3 coordinates of its own)
                       ^
                       |
              P2 o-----+---------.         12 natural coordinates
                  \    |          .        q_b = [r_0; r_1; r_2; u]
                   \   |           .
                    \  |  C *       .      6 quadratic constraints
                     \ |             .       |r_1-r_0|^2, |r_2-r_0|^2, |r_2-r_1|^2 = const
                       o-------------o       u.u = 1
                      P0             P1      u.(r_1-r_0), u.(r_2-r_0) = const

    12 coordinates - 6 constraints = 6 degrees of freedom. Why this set: the basic points
    are the body's own attachment points (for the ACROBOTER the three orienting-cable
    anchors A1, A2, A3, and the unit vector the plate normal), so cables act on
    coordinates directly, every body point is *linear* in ``q_b`` and the mass matrix is
    constant; the constraints are quadratic, as for the planar body.

    Local frame. The body has its own frame (origin and axes ``e1, e2, e3``, orthonormal
    and right-handed); ``points_local`` are the local positions ``x0, x1, x2`` of the
    basic points and ``vector_local`` the local components ``ub`` of ``u``. With
    ``B = [x1 - x0, x2 - x0, ub]`` (3 x 3, invertible) the rotation matrix is
    ``R = [r_1 - r_0, r_2 - r_0, u] B^-1``, linear in ``q_b``, and a local point ``xb`` is at

        r(xb) = r_0 + R (xb - x0) = sum_i w_i(xb) X_i,   X = (r_0, r_1, r_2, u),
        w(xb) = [1 - c_1 - c_2, c_1, c_2, c_3],  c = B^-1 (xb - x0),

    i.e. ``r = (w^T kron I3) q_b``; ``w = W [1; xb]`` is affine in ``xb``.

    Mass matrix. ``T = 1/2 int |dr/dt|^2 dm = 1/2 qdot_b^T M_b qdot_b`` with

        M_b = (W J W^T) kron I3,     J = int [1; xb][1; xb]^T dm
                                       = [[m,      m xC^T              ],
                                          [m xC,   m xC xC^T + Sigma_C ]],

    where ``xC`` is the centre of mass in the local frame and ``Sigma_C = int (xb-xC)(xb-xC)^T
    dm = 1/2 tr(I_C) I3 - I_C`` the second-moment tensor, from the inertia tensor ``I_C``
    about the centre of mass (``I_C = tr(Sigma_C) I3 - Sigma_C``). ``M_b`` is constant; the
    gravity force is ``Q_g = (w(xC)^T kron I3)^T m g``. The angular momentum about the
    world origin is ``L = sum_ij (W J W^T)_ij X_i x dX_j/dt`` (used by the tests).

    Parameters
    ----------
    name : str
        Body name; local points are ``"<name>.<point>"``, the centre of mass ``"<name>.C"``.
    points : (str, str, str)
        The model points that are the basic points ``P0, P1, P2`` (each with three
        coordinates of its own).
    vector : (str, str, str)
        Names of the three coordinates of the unit vector ``u`` (x, y, z components).
    points_local : three (float, float, float)
        Local positions of ``P0, P1, P2``, m.
    vector_local : (float, float, float)
        Local components of ``u`` (normalised here).
    mass : float
        kg.
    com : (float, float, float)
        Centre of mass in the local frame, m.
    inertia : 3 x 3 or (I11, I22, I33)
        Inertia tensor about the centre of mass in the local axes, kg m^2 (a diagonal may
        be given as three numbers). Must be symmetric positive definite and satisfy the
        triangle inequalities (``Sigma_C`` positive semidefinite).
    local_points : mapping of str to (float, float, float)
        Further named points in the local frame (``O``, thrust points, ...), m.
    """

    name: str
    points: tuple[str, str, str]
    vector: tuple[str, str, str]
    points_local: tuple[tuple[float, float, float], ...]
    vector_local: tuple[float, float, float]
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]
    local_points: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        v.name("RigidBody3D", "name", self.name)
        owner = f"RigidBody3D {self.name!r}"
        if "." in self.name:
            raise ModelError(f"{owner}: name must not contain '.'")
        for key in ("points", "vector"):
            val = getattr(self, key)
            if isinstance(val, str) or not isinstance(val, list | tuple) or len(val) != 3:
                raise ModelError(f"{owner}: {key}={val!r} is invalid; expected three names")
            names = tuple(v.name(owner, f"{key}[{k}]", x) for k, x in enumerate(val))
            if len(set(names)) != 3:
                raise ModelError(f"{owner}: {key}={val!r} repeats a name; expected three distinct")
            object.__setattr__(self, key, names)
        pl = self.points_local
        if isinstance(pl, str) or not isinstance(pl, list | tuple) or len(pl) != 3:
            raise ModelError(
                f"{owner}: points_local={pl!r} is invalid; expected three local positions (x, y, z)"
            )
        object.__setattr__(
            self,
            "points_local",
            tuple(v.vector(owner, f"points_local[{k}]", p, 3) for k, p in enumerate(pl)),
        )
        ub = np.array(v.vector(owner, "vector_local", self.vector_local, 3))
        if np.linalg.norm(ub) == 0:
            raise ModelError(f"{owner}: vector_local=(0, 0, 0) is invalid; expected a direction")
        object.__setattr__(self, "vector_local", tuple(float(x) for x in ub / np.linalg.norm(ub)))
        object.__setattr__(self, "mass", v.positive(owner, "mass", self.mass))
        object.__setattr__(self, "com", v.vector(owner, "com", self.com, 3))
        I = np.asarray(self.inertia, dtype=float) if _numeric(self.inertia) else None
        if I is not None and I.shape == (3,):
            I = np.diag(I)
        if I is None or I.shape != (3, 3) or not np.all(np.isfinite(I)):
            raise ModelError(
                f"{owner}: inertia={self.inertia!r} is invalid; expected a 3 x 3 tensor or "
                "three principal moments (kg m^2)"
            )
        if not np.allclose(I, I.T, rtol=0, atol=1e-12 * max(1.0, np.abs(I).max())):
            raise ModelError(f"{owner}: inertia={I.tolist()} is not symmetric")
        sig = np.linalg.eigvalsh(0.5 * np.trace(I) * np.eye(3) - I)
        if np.linalg.eigvalsh(I)[0] <= 0 or sig[0] < -1e-12 * np.trace(I):
            raise ModelError(
                f"{owner}: inertia={I.tolist()} kg m^2 is not a physical inertia tensor "
                "(expected positive definite with principal moments satisfying the triangle "
                "inequality I_a + I_b >= I_c)"
            )
        object.__setattr__(self, "inertia", tuple(tuple(float(x) for x in row) for row in I))
        B = self.basis_matrix()
        if abs(np.linalg.det(B)) < 1e-9 * max(1.0, np.abs(B).max()) ** 3:
            raise ModelError(
                f"{owner}: the basic points are collinear or the vector lies in their plane "
                f"(det B = {np.linalg.det(B):.3g}); expected three non-collinear points and a "
                "vector out of their plane"
            )
        object.__setattr__(self, "local_points", local_points_of(owner, self.local_points, 3))
        ev = body_eigenvalues(owner, self.body_mass_matrix, self.com)
        if ev[0] <= 1e-12 * ev[-1]:
            raise ModelError(
                f"{owner}: mass matrix is not positive definite (eigenvalues {ev[0]:.3g} .. "
                f"{ev[-1]:.3g}); the inertia tensor is degenerate"
            )

    # -- kinematics and inertia --------------------------------------------------------
    def basis_matrix(self) -> np.ndarray:
        """``B = [x1 - x0, x2 - x0, ub]`` (3 x 3), with ``R = [r_1-r_0, r_2-r_0, u] B^-1``."""
        x0, x1, x2 = (np.array(p) for p in self.points_local)
        return np.column_stack([x1 - x0, x2 - x0, np.array(self.vector_local)])

    def weights(self, local: tuple[float, float, float]) -> np.ndarray:
        """``w(xb)`` (4,): ``r(xb) = w_0 r_0 + w_1 r_1 + w_2 r_2 + w_3 u``."""
        c = np.linalg.solve(self.basis_matrix(), np.asarray(local, float) - self.points_local[0])
        return np.array([1.0 - c[0] - c[1], c[0], c[1], c[2]])

    @property
    def inertia_tensor(self) -> np.ndarray:
        """The inertia tensor about the centre of mass in the local axes, kg m^2."""
        return np.array(self.inertia)

    def inertia_moments(self) -> np.ndarray:
        """``W J W^T`` (4 x 4): ``M_b = (W J W^T) kron I3`` (class docstring)."""
        m, xc = self.mass, np.array(self.com)
        I = self.inertia_tensor
        sigma = 0.5 * np.trace(I) * np.eye(3) - I
        J = np.block(
            [[np.array([[m]]), m * xc[None, :]], [m * xc[:, None], m * np.outer(xc, xc) + sigma]]
        )
        Binv = np.linalg.inv(self.basis_matrix())
        x0 = np.array(self.points_local[0])
        # w = W [1; xb]: c = Binv (xb - x0)
        Wc = np.hstack([-(Binv @ x0)[:, None], Binv])  # c = Wc [1; xb]
        W = np.vstack([np.array([1.0, 0, 0, 0]) - Wc[0] - Wc[1], Wc[0], Wc[1], Wc[2]])
        A = W @ J @ W.T
        return 0.5 * (A + A.T)

    def body_mass_matrix(self) -> np.ndarray:
        """``M_b`` (12 x 12) on ``[r_0; r_1; r_2; u]``."""
        return np.kron(self.inertia_moments(), np.eye(3))

    def local_matrix(self, local: tuple[float, float, float]) -> np.ndarray:
        """``C(xb)`` (3 x 12) with ``r(xb) = C(xb) q_b``."""
        return np.kron(self.weights(local)[None, :], np.eye(3))

    def basic(self, kin: Kinematics) -> ca.SX:
        """``q_b = [r_0; r_1; r_2; u]`` (12 x 1 SX)."""
        u = ca.vertcat(*(kin.coordinate(c) for c in self.vector))
        return ca.vertcat(*(kin.position(p) for p in self.points), u)

    def rotation(self, kin: Kinematics) -> ca.SX:
        """The rotation matrix ``R = [e1 e2 e3]`` (3 x 3 SX, columns: the local axes in
        world components), linear in ``q``."""
        r0, r1, r2 = (kin.position(p) for p in self.points)
        u = ca.vertcat(*(kin.coordinate(c) for c in self.vector))
        D = ca.horzcat(r1 - r0, r2 - r0, u)
        return ca.mtimes(D, ca.DM(np.linalg.inv(self.basis_matrix())))

    def direction(self, kin: Kinematics, local_direction: tuple[float, ...]) -> ca.SX:
        """World components of the body-fixed vector ``local_direction``: ``R d``."""
        d = np.asarray(local_direction, dtype=float)
        if d.shape != (3,):
            raise ModelError(
                f"RigidBody3D {self.name!r}: local_direction={tuple(d)} has {d.size} components;"
                " expected 3"
            )
        return ca.mtimes(self.rotation(kin), ca.DM(d))

    def local_position(self, ref: str) -> tuple[float, float, float] | None:
        """The local position (m) of the point reference ``ref`` if it is a point of this
        body (a basic point, ``"<name>.C"`` or ``"<name>.<local point>"``), else None."""
        if ref in self.points:
            return tuple(self.points_local[self.points.index(ref)])  # type: ignore[return-value]
        body, _, key = ref.partition(".")
        if body != self.name:
            return None
        if key == "C":
            return tuple(self.com)  # type: ignore[return-value]
        got = self.local_points.get(key)
        return None if got is None else tuple(got)  # type: ignore[return-value]

    def orientation(self, kin: Kinematics) -> ca.SX:
        """``R`` flattened row by row (9 x 1): ``R_11, R_12, R_13, R_21, ...``."""
        return ca.reshape(self.rotation(kin).T, 9, 1)

    # -- element contract --------------------------------------------------------------
    def register(self, kin: Kinematics) -> None:
        if kin.axes != ("x", "y", "z"):
            raise ModelError(
                f"RigidBody3D {self.name!r}: needs a spatial model with axes ('x', 'y', 'z'), "
                f"got axes {kin.axes}"
            )
        for c in self.vector:
            kin.coordinate(c)  # a ModelError naming the coordinate if unknown
        qb = self.basic(kin)
        for key, xb in {"C": self.com, **self.local_points}.items():
            kin.add_point(f"{self.name}.{key}", ca.mtimes(ca.DM(self.local_matrix(xb)), qb))
        kin.bodies[self.name] = self

    def _E(self, kin: Kinematics) -> np.ndarray:
        return kin.constant_matrix(ca.jacobian(self.basic(kin), kin.q))

    def mass_matrix(self, kin: Kinematics) -> np.ndarray:
        E = self._E(kin)
        return E.T @ self.body_mass_matrix() @ E

    def gravity_force(self, kin: Kinematics, g_vec: np.ndarray) -> np.ndarray:
        return self._E(kin).T @ (self.local_matrix(self.com).T @ (self.mass * g_vec))

    def mass_pattern(self, kin: Kinematics) -> np.ndarray:
        """``M_b = (W J W^T) kron I3`` for every mass and inertia: the x, y and z
        components of the basic points and the vector couple only among themselves."""
        E = np.abs(self._E(kin))
        return (E.T @ np.kron(np.ones((4, 4)), np.eye(3)) @ E) != 0

    def constraints(self) -> tuple[NaturalConstraints3D, ...]:
        x0, x1, x2 = (np.array(p) for p in self.points_local)
        ub = np.array(self.vector_local)
        values = (
            float((x1 - x0) @ (x1 - x0)),
            float((x2 - x0) @ (x2 - x0)),
            float((x2 - x1) @ (x2 - x1)),
            1.0,
            float(ub @ (x1 - x0)),
            float(ub @ (x2 - x0)),
        )
        return (NaturalConstraints3D(f"{self.name}.rigid", self.points, self.vector, values),)

    def describe(self) -> dict:
        return {
            "type": "RigidBody3D",
            "name": self.name,
            "points": list(self.points),
            "vector": list(self.vector),
            "points_local": [list(p) for p in self.points_local],
            "vector_local": list(self.vector_local),
            "mass": self.mass,
            "com": list(self.com),
            "inertia": [list(r) for r in self.inertia],
            "local_points": {k: list(p) for k, p in self.local_points.items()},
        }

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """The outline of its basic points (a plate) and its centre of mass."""
        d = description
        return (
            Polygon(d["name"], "body", tuple(d["points"])),
            Marker(d["name"], "com", f"{d['name']}.C", size=d.get("mass")),
        )

    @classmethod
    def drawn_direction(
        cls,
        description: dict,
        local: tuple[float, ...],
        points: Mapping[str, np.ndarray],
        rotation: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """World components ``(frames, 3)`` of the body-fixed vector ``local`` per frame:
        ``R d`` with the recorded rotation matrices ``rotation`` ``(frames, 3, 3)``
        (``result.orientations``); ``None`` when the run recorded none."""
        if rotation is None:
            return None
        return rotation @ np.asarray(local, dtype=float)

    #: MJCF export (:mod:`servoctc.plants.mjcf`): placed first (a root on a free joint)
    mjcf_stage: ClassVar[int] = 0

    def mjcf_frame_vector(self, local: tuple[float, ...]) -> tuple[float, ...]:
        """MJCF export: the MuJoCo body's frame is the local frame."""
        return tuple(local)

    def mjcf_place(self, ctx: Any, *, root: bool) -> bool:
        """MJCF export: a root body on a free joint ``"<name>.free"`` whose frame is the
        local frame; its basic points and vector must be coordinates of its own (its six
        constraints disappear into the body). The child of a spatial joint
        (:class:`~servoctc.elements.RevoluteJoint3D`, :class:`~servoctc.elements.BallJoint3D`)
        is a body on that hinge or ball joint once its parent is placed
        (:meth:`~servoctc.plants.mjcf_tree.BodyTree.spatial_child`)."""
        sites = dict(zip(self.points, self.points_local, strict=True))
        for key, xb in {"C": self.com, **self.local_points}.items():
            sites[f"{self.name}.{key}"] = xb
        joint = ctx.tree_joint(self.name)
        if joint is not None:  # a child on its hinge or ball joint, once its parent is placed
            return bool(
                ctx.spatial_child(
                    f"RigidBody3D {self.name!r}",
                    self,
                    joint,
                    mass=(self.mass, self.com, self.inertia_tensor),
                    sites=sites,
                )
            )
        ctx.free_body(
            f"RigidBody3D {self.name!r}",
            self.name,
            self.points,
            self.vector,
            mass=(self.mass, self.com, self.inertia_tensor),
            sites=sites,
            local=(*self.points_local, self.vector_local),
            binv=np.linalg.inv(self.basis_matrix()),
        )
        return True

    def mjcf_root_cost(self, ctx: Any) -> int:
        """MJCF export: placed as a root in any case."""
        return 0

    def mjcf_unplaceable(self) -> str:
        """MJCF export: why the child of a spatial joint could not be placed."""
        return (
            f"RigidBody3D {self.name!r} cannot be placed: it is the child (body_a) of a "
            "spatial joint whose parent is not an exported spatial body"
        )

    class File(FileEntry):
        """``[spatial_bodies.NAME]``: ``points`` (three declared points), ``vector`` (three
        coordinates), ``points_local``, ``vector_local``, ``mass``, ``com``, ``inertia`` (three
        moments or a 3 x 3 tensor), ``local_points`` (a table ``name = [x, y, z]``)."""

        points: list[str] = Field(min_length=3, max_length=3)
        vector: list[str] = Field(min_length=3, max_length=3)
        points_local: list[list[Number]] = Field(min_length=3, max_length=3)
        vector_local: list[Number]
        mass: Number
        com: list[Number]
        inertia: list[Number] | list[list[Number]]
        local_points: dict[str, list[Number]] = Field(default_factory=dict)

        def element(self, ctx: FileContext) -> RigidBody3D:
            if tuple(ctx.axes) != ("x", "y", "z"):
                raise ctx.fail(
                    "a spatial rigid body needs axes ['x', 'y', 'z'], the model has "
                    f"{list(ctx.axes)}"
                )
            pts = tuple(
                ctx.point(f"points[{k}]", p, declared=True) for k, p in enumerate(self.points)
            )
            vec = tuple(ctx.coordinate(f"vector[{k}]", c) for k, c in enumerate(self.vector))
            xs = tuple(
                ctx.vector(f"points_local[{k}]", p, 3) for k, p in enumerate(self.points_local)
            )
            mass = ctx.positive("mass", self.mass, "a mass > 0 (kg)")
            com = ctx.vector("com", self.com, 3)
            ub = ctx.vector("vector_local", self.vector_local, 3)
            inertia: Any = self.inertia  # three moments, or three rows
            if inertia and isinstance(inertia[0], list):
                inertia = [ctx.vector(f"inertia[{k}]", r, 3) for k, r in enumerate(inertia)]
            else:
                inertia = ctx.vector("inertia", inertia, 3)
            local = {  # identifiers, as a planar body's (names reach generated code)
                ctx.ident(f"local_points.{k}", k): ctx.vector(f"local_points.{k}", p, 3)
                for k, p in self.local_points.items()
            }
            return ctx.make(
                RigidBody3D, ctx.name, pts, vec, xs, ub, mass, com, inertia, local_points=local
            )

    file_section: ClassVar[str] = "spatial_bodies"


def _numeric(value: object) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True
