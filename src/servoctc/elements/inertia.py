"""Elements that carry mass: point masses, planar and spatial rigid bodies in natural
coordinates."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import casadi as ca
import numpy as np
from pydantic import Field

from .._core import validate as v
from .._core.errors import ModelError
from .base import InertialElement, Kinematics
from .constraints import NaturalConstraints3D, RigidDistance
from .drawing import Drawable, Marker, Polygon, Segment
from .schema import FileContext, FileEntry, Number


@dataclass(frozen=True, slots=True)
class PointMass(InertialElement):
    """A particle of mass ``mass`` (kg) located at point ``point``.

    Only the point's coordinate components carry its inertia and weight: a
    point ``("x1", 0.0)`` gives ``M[x1, x1] += m`` and no gravity force (its
    vertical position is fixed, the ceiling takes the weight).
    """

    name: str
    point: str
    mass: float

    def __post_init__(self) -> None:
        v.name("PointMass", "name", self.name)
        v.name(f"PointMass {self.name!r}", "point", self.point)
        object.__setattr__(self, "mass", v.positive(f"PointMass {self.name!r}", "mass", self.mass))

    def _E(self, kin: Kinematics) -> np.ndarray:
        return kin.selection(self.point)

    def mass_matrix(self, kin: Kinematics) -> np.ndarray:
        E = self._E(kin)
        return self.mass * E.T @ E

    def gravity_force(self, kin: Kinematics, g_vec: np.ndarray) -> np.ndarray:
        return self._E(kin).T @ (self.mass * g_vec)

    def mass_pattern(self, kin: Kinematics) -> np.ndarray:
        """``m E^T E``: each axis on its own."""
        E = self._E(kin)
        return (np.abs(E.T) @ np.abs(E)) != 0

    def describe(self) -> dict:
        return {"type": "PointMass", "name": self.name, "point": self.point, "mass": self.mass}

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """A marker at its point, sized by its mass."""
        d = description
        return (Marker(d["name"], "mass", d["point"], size=float(d["mass"])),)

    #: MJCF export (:mod:`servoctc.plants.mjcf`): placed after the rigid bodies
    mjcf_stage: ClassVar[int] = 2

    def mjcf_place(self, ctx: Any, *, root: bool) -> bool:
        """MJCF export: join the MuJoCo body that carries its point (a fixed point: no
        dynamics), else hang as a pendulum's bob at the end of a rod from a placed point;
        as a new ``root``, a body on one slide joint per coordinate of its point."""
        owner = f"PointMass {self.name!r}"
        if root:
            ctx.point_body(owner, self.name, self.point, self.mass)
            return True
        return ctx.merge_mass(self.point, self.mass) or ctx.bob(
            owner, self.name, self.point, self.mass
        )

    def mjcf_root_cost(self, ctx: Any) -> int:
        """MJCF export: as a new root, the one with the fewest slide joints first."""
        return ctx.free_coordinates(self.point)

    class File(FileEntry):
        """``[point_masses.NAME]``: ``point`` (a declared point), ``mass``."""

        point: str
        mass: Number

        def element(self, ctx: FileContext) -> PointMass:
            pt = ctx.point("point", self.point, declared=True)
            return ctx.make(
                PointMass, ctx.name, pt, ctx.positive("mass", self.mass, "a mass > 0 (kg)")
            )

    #: the model-file table of its entries (:mod:`servoctc.elements.schema`)
    file_section: ClassVar[str] = "point_masses"


_S = {
    # z-bar = S @ x-bar: +90 deg (left of P_i -> P_j) or -90 deg (right of it)
    "left": np.array([[0.0, -1.0], [1.0, 0.0]]),
    "right": np.array([[0.0, 1.0], [-1.0, 0.0]]),
}


@dataclass(frozen=True, slots=True)
class RigidBody2D(InertialElement):
    r"""A planar rigid body described by two basic points (natural coordinates).

    Local frame and conventions (vertical plane, x to the right, z up)::

                      z-bar ("left")
                        ^
                        |      C = (a_C, b_C)
                        |         *
            P_i  o------+---------------o  P_j   ---> x-bar
            (origin)    |<----- L ----->|
                        v
                      z-bar ("right")

    * origin at the first basic point ``P_i``; ``x-bar`` points from ``P_i``
      to ``P_j``; the base length is ``L = |P_j - P_i|``;
    * ``z-bar`` is ``x-bar`` turned by +90 deg (``zbar_side="left"``, to the
      left of the directed line P_i -> P_j; the body frame coincides with the
      world frame when x-bar is along +x) or by -90 deg (``"right"``). The
      planar ACROBOTER uses ``"right"``: with the swinging unit level, z-bar
      points down, away from the cable connector;
    * a local point ``(a, b)`` is at ``r = r_i + a e_x + b e_z`` with
      ``e_x = (r_j - r_i)/L``, ``e_z = S e_x``; this is linear in the
      natural coordinates: ``r = C(a, b) [r_i; r_j]`` with
      ``C(a, b) = [(1 - a/L) I - (b/L) S,  (a/L) I + (b/L) S]``.

    Mass matrix (de Jalon & Bayo 1994, ch. 3), constant, on ``[r_i; r_j]``::

        M_b = [[ (m - 2 m a_C/L + I_i/L^2) I,   (m a_C/L - I_i/L^2) I + (m b_C/L) S ],
               [ sym.,                           (I_i/L^2) I                          ]]

    with ``I_i = I_C + m (a_C^2 + b_C^2)`` the moment of inertia about ``P_i``.
    It follows from ``T = 1/2 int |dr/dt|^2 dm`` with ``r = C(a, b) q_b``.
    The body's base length is a geometric constraint that the body adds to the
    model itself, as ``RigidDistance(P_i, P_j, L)`` named ``"<name>.length"``.

    Parameters
    ----------
    name : str
        Body name; its local points are referred to as ``"<name>.<point>"`` and
        its centre of mass as ``"<name>.C"``.
    first, second : str
        The basic points ``P_i`` (origin) and ``P_j``.
    length : float
        ``L``, m.
    mass : float
        kg.
    com : (float, float)
        Centre of mass ``(a_C, b_C)`` in the local frame, m.
    inertia : float
        Moment of inertia about the axis normal to the plane, kg m^2, about the
        point named by ``inertia_about``.
    inertia_about : {"com", "first_point"}
        Which point ``inertia`` refers to. Required: the two readings differ by
        ``m |r_C|^2``.
    zbar_side : {"left", "right"}
        Orientation of the local z-bar axis, see the sketch.
    local_points : mapping of str to (float, float)
        Further named points in the local frame, m (e.g. a thrust point).
    """

    name: str
    first: str
    second: str
    length: float
    mass: float
    com: tuple[float, float]
    inertia: float
    inertia_about: Literal["com", "first_point"]
    zbar_side: Literal["left", "right"] = "left"
    local_points: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        v.name("RigidBody2D", "name", self.name)
        owner = f"RigidBody2D {self.name!r}"
        if "." in self.name:
            raise ModelError(f"{owner}: name must not contain '.'")
        v.name(owner, "first", self.first)
        v.name(owner, "second", self.second)
        if self.first == self.second:
            raise ModelError(
                f"{owner}: first={self.first!r} and second={self.second!r} are the same point; "
                "a body needs two distinct basic points"
            )
        object.__setattr__(self, "length", v.positive(owner, "length", self.length))
        object.__setattr__(self, "mass", v.positive(owner, "mass", self.mass))
        object.__setattr__(self, "com", v.vector(owner, "com", self.com, 2))
        object.__setattr__(self, "inertia", v.positive(owner, "inertia", self.inertia))
        v.choice(owner, "inertia_about", self.inertia_about, ("com", "first_point"))
        v.choice(owner, "zbar_side", self.zbar_side, ("left", "right"))
        # read-only copy: the dataclass stays immutable
        object.__setattr__(self, "local_points", _local_points(owner, self.local_points, 2))
        if self.inertia_com <= 0:
            steiner = self.mass * float(np.dot(self.com, self.com))
            raise ModelError(
                f"{owner}: mass matrix is not positive definite: inertia={self.inertia} kg m^2 "
                f"about the first point leaves I_C = {self.inertia_com:.6g} kg m^2 <= 0 about "
                f"the centre of mass (m |r_C|^2 = {steiner:.6g}); give a larger inertia or "
                "inertia_about='com'"
            )
        ev = _eigenvalues(owner, self.body_mass_matrix, self.com)
        if ev[0] <= 1e-12 * ev[-1]:
            raise ModelError(
                f"{owner}: mass matrix is not positive definite (eigenvalues {ev[0]:.3g} .. "
                f"{ev[-1]:.3g}); I_C = {self.inertia_com:.3g} kg m^2 is too small for a body of "
                f"length {self.length} m and mass {self.mass} kg"
            )

    # -- inertia --------------------------------------------------------------
    @property
    def inertia_com(self) -> float:
        """Moment of inertia about the centre of mass, kg m^2."""
        if self.inertia_about == "com":
            return self.inertia
        return self.inertia - self.mass * float(np.dot(self.com, self.com))

    @property
    def inertia_first_point(self) -> float:
        """Moment of inertia about the first basic point, kg m^2."""
        return self.inertia_com + self.mass * float(np.dot(self.com, self.com))

    @property
    def S(self) -> np.ndarray:
        """Constant rotation with ``e_z = S e_x``."""
        return _S[self.zbar_side]

    def local_matrix(self, a: float, b: float) -> np.ndarray:
        """``C(a, b)`` (2 x 4) with ``r = C(a, b) [r_i; r_j]``."""
        L, S, I2 = self.length, self.S, np.eye(2)
        return np.hstack([(1 - a / L) * I2 - (b / L) * S, (a / L) * I2 + (b / L) * S])

    def body_mass_matrix(self) -> np.ndarray:
        """``M_b`` (4 x 4) on ``[r_i; r_j]``, the closed form in the class docstring."""
        m, L, S, I2 = self.mass, self.length, self.S, np.eye(2)
        a, b = self.com
        Ii = self.inertia_first_point
        Mii = (m - 2 * m * a / L + Ii / L**2) * I2
        Mij = (m * a / L - Ii / L**2) * I2 + (m * b / L) * S
        Mjj = (Ii / L**2) * I2
        return np.block([[Mii, Mij], [Mij.T, Mjj]])

    # -- element contract -----------------------------------------------------
    def register(self, kin: Kinematics) -> None:
        if kin.dim != 2:
            raise ModelError(
                f"RigidBody2D {self.name!r}: needs a planar model, got axes {kin.axes}"
            )
        qb = ca.vertcat(kin.position(self.first), kin.position(self.second))
        for key, (a, b) in {"C": self.com, **self.local_points}.items():
            kin.add_point(f"{self.name}.{key}", ca.mtimes(ca.DM(self.local_matrix(a, b)), qb))
        kin.bodies[self.name] = self

    def _E(self, kin: Kinematics) -> np.ndarray:
        return kin.selection(self.first, self.second)

    def mass_matrix(self, kin: Kinematics) -> np.ndarray:
        E = self._E(kin)
        return E.T @ self.body_mass_matrix() @ E

    def gravity_force(self, kin: Kinematics, g_vec: np.ndarray) -> np.ndarray:
        Cc = self.local_matrix(*self.com)
        return self._E(kin).T @ (Cc.T @ (self.mass * g_vec))

    def constraints(self) -> tuple[RigidDistance, ...]:
        return (RigidDistance(self.first, self.second, self.length, name=f"{self.name}.length"),)

    def direction(self, kin: Kinematics, local_direction: tuple[float, ...]) -> ca.SX:
        """World direction of a body-fixed unit vector, normalised by the actual
        length ``|r_j - r_i|`` (so it stays a unit vector when the base length
        drifts numerically)."""
        if len(local_direction) != 2:
            raise ModelError(
                f"RigidBody2D {self.name!r}: local_direction={tuple(local_direction)} has "
                f"{len(local_direction)} components; expected 2 (a, b) on a planar body"
            )
        d = kin.position(self.second) - kin.position(self.first)
        dx, dz = local_direction
        w = dx * d + dz * ca.mtimes(ca.DM(self.S), d)
        return w / ca.norm_2(d)

    def orientation(self, kin: Kinematics) -> ca.SX:
        """The body's angle (rad, 1 x 1): of x-bar (``P_i -> P_j``) from the world's first
        axis, positive from the first axis towards the second (counter-clockwise in the
        usual x-right, z-up view of the vertical plane): ``atan2(d_z, d_x)``."""
        d = kin.position(self.second) - kin.position(self.first)
        return ca.atan2(d[1], d[0])

    def describe(self) -> dict:
        return {
            "type": "RigidBody2D",
            "name": self.name,
            "first": self.first,
            "second": self.second,
            "length": self.length,
            "mass": self.mass,
            "com": list(self.com),
            "inertia": self.inertia,
            "inertia_about": self.inertia_about,
            "inertia_com": self.inertia_com,
            "zbar_side": self.zbar_side,
            "local_points": {k: list(p) for k, p in self.local_points.items()},
        }

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """A bar between its basic points and its centre of mass ``"<name>.C"``."""
        d = description
        return (
            Segment(d["name"], "body", d["first"], d["second"]),
            Marker(d["name"], "com", f"{d['name']}.C", size=d.get("mass")),
        )

    @classmethod
    def drawn_direction(
        cls,
        description: dict,
        local: tuple[float, ...],
        points: Mapping[str, np.ndarray],
        rotation: np.ndarray | None = None,
    ) -> np.ndarray:
        """World components ``(frames, 2)`` of the body-fixed unit vector ``local = (a, b)``
        per frame, from the recorded positions ``points`` of the basic points: ``a e_x +
        b e_z`` with ``e_x = (r_j - r_i)/|r_j - r_i|``, ``e_z = S e_x`` (the class
        docstring); ``rotation`` is not needed."""
        r1, r2 = points[description["first"]], points[description["second"]]
        ex = (r2 - r1) / np.linalg.norm(r2 - r1, axis=1, keepdims=True)
        ez = ex @ _S[description.get("zbar_side", "left")].T
        dx, dz = local
        return dx * ex + dz * ez

    #: MJCF export (:mod:`servoctc.plants.mjcf`): placed before the point masses
    mjcf_stage: ClassVar[int] = 1

    def mjcf_frame_vector(self, local: tuple[float, ...]) -> tuple[float, float, float]:
        """MJCF export: a local point or direction ``(a, b)`` in the MuJoCo body's frame
        (origin ``P_i``, x along x-bar, z-bar along ``+z`` ("left") or ``-z`` ("right")):
        ``(a, 0, +-b)``."""
        sign = 1.0 if self.zbar_side == "left" else -1.0
        a, b = local
        return (a, 0.0, sign * b)

    def mjcf_place(self, ctx: Any, *, root: bool) -> bool:
        """MJCF export: a body hinged (``"<name>.angle"``, axis ``-y``) at its first point
        on a placed body or a fixed point, or as a new ``root`` free in the plane
        (slide-x, slide-z and the hinge); its second point's coordinates are dependent
        ones, its base length disappears into the body."""
        fv = self.mjcf_frame_vector
        sites = {f"{self.name}.{k}": fv(p) for k, p in {"C": self.com, **self.local_points}.items()}
        return ctx.planar_body(
            f"RigidBody2D {self.name!r}",
            self.name,
            self.first,
            self.second,
            self.length,
            mass=(self.mass, fv(self.com), self.inertia_com),
            sites=sites,
            root=root,
        )

    def mjcf_root_cost(self, ctx: Any) -> int:
        """MJCF export: any planar body is as good a root as another."""
        return 0

    def mjcf_unplaceable(self) -> str:
        """MJCF export: why the body could be placed neither hinged nor as a root."""
        return (
            f"RigidBody2D {self.name!r} ({self.first!r} -> {self.second!r}) cannot be "
            "placed: the export builds planar bodies free in the plane (slide-x, slide-z, "
            "hinge-y) or hinged at their first point (on a fixed point or another body), "
            "with a second point whose coordinates are the body's own"
        )

    class File(FileEntry):
        """``[bodies.NAME]``: the keys of the constructor; ``first``, ``second`` are declared
        points, ``local_points`` a table ``name = [a, b]``."""

        first: str
        second: str
        length: Number
        mass: Number
        com: list[Number]
        inertia: Number
        inertia_about: Literal["com", "first_point"]
        zbar_side: Literal["left", "right"] = "left"
        local_points: dict[str, list[Number]] = Field(default_factory=dict)

        def element(self, ctx: FileContext) -> RigidBody2D:
            if len(ctx.axes) != 2:
                raise ctx.fail(
                    f"a planar rigid body needs two axes, the model has {list(ctx.axes)}"
                )
            first = ctx.point("first", self.first, declared=True)
            second = ctx.point("second", self.second, declared=True)
            length = ctx.positive("length", self.length, "a base length > 0 (m)")
            mass = ctx.positive("mass", self.mass, "a mass > 0 (kg)")
            inertia = ctx.positive("inertia", self.inertia, "a moment of inertia > 0 (kg m^2)")
            com = ctx.vector("com", self.com, 2)
            local = {
                ctx.ident(f"local_points.{k}", k): ctx.vector(f"local_points.{k}", p, 2)
                for k, p in self.local_points.items()
            }
            return ctx.make(
                RigidBody2D,
                ctx.name,
                first,
                second,
                length=length,
                mass=mass,
                com=com,
                inertia=inertia,
                inertia_about=self.inertia_about,
                zbar_side=self.zbar_side,
                local_points=local,
            )

    file_section: ClassVar[str] = "bodies"


class _FrozenDict(dict):
    """A read-only, hashable dict for immutable element fields."""

    def _ro(self, *args, **kwargs):
        raise TypeError("element fields are read-only; build a new element instead")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _ro  # type: ignore[assignment]

    def __hash__(self) -> int:  # type: ignore[override]
        return hash(tuple(sorted(self.items())))


def _local_points(owner: str, value: Any, dim: int) -> Mapping[str, tuple[float, ...]]:
    """A body's ``local_points`` checked (names, not the reserved ``C``; ``dim`` numbers
    each) as a read-only mapping."""
    if not isinstance(value, Mapping):
        shape = "(a, b)" if dim == 2 else "(x, y, z)"
        raise ModelError(
            f"{owner}: local_points={value!r} is invalid; expected a mapping name -> {shape}"
        )
    pts = {}
    for key, val in value.items():
        v.name(owner, "local_points key", key)
        if key == "C":
            raise ModelError(f"{owner}: local point name 'C' is reserved for the centre of mass")
        pts[key] = v.vector(owner, f"local_points[{key!r}]", val, dim)
    return _FrozenDict(pts)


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
        object.__setattr__(self, "local_points", _local_points(owner, self.local_points, 3))
        ev = _eigenvalues(owner, self.body_mass_matrix, self.com)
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
        constraints disappear into the body)."""
        sites = dict(zip(self.points, self.points_local, strict=True))
        for key, xb in {"C": self.com, **self.local_points}.items():
            sites[f"{self.name}.{key}"] = xb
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


def _eigenvalues(
    owner: str, mass_matrix: Callable[[], np.ndarray], com: tuple[float, ...]
) -> np.ndarray:
    """The eigenvalues of a body's mass matrix (ascending), or a ModelError when it is
    not a finite matrix whose eigenvalues can be computed: its entries (``m |x_C|^2`` and
    the like) overflow for a centre of mass or local points far outside a float's
    square root."""
    with np.errstate(over="ignore", invalid="ignore"):
        M = mass_matrix()
    if np.all(np.isfinite(M)):
        try:
            return np.linalg.eigvalsh(M)
        except np.linalg.LinAlgError:
            pass
    raise ModelError(
        f"{owner}: the mass matrix overflows (com = {[float(x) for x in com]} m: m |x_C|^2 "
        "and the like are not finite numbers); expected a centre of mass and local points "
        "near the body (m)"
    )


def _numeric(value: object) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True
