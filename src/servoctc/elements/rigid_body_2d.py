"""A planar rigid body in natural coordinates: two points and a fixed geometry."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import casadi as ca
import numpy as np
from pydantic import Field

from .._core import validate as v
from .._core.errors import ModelError
from .base import InertialElement, Kinematics
from .constraints import RigidDistance
from .drawing import Drawable, Marker, Segment
from .local_points import body_eigenvalues, local_points_of
from .schema import FileContext, FileEntry, Number

__all__ = ["RigidBody2D"]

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
        object.__setattr__(self, "local_points", local_points_of(owner, self.local_points, 2))
        if self.inertia_com <= 0:
            steiner = self.mass * float(np.dot(self.com, self.com))
            raise ModelError(
                f"{owner}: mass matrix is not positive definite: inertia={self.inertia} kg m^2 "
                f"about the first point leaves I_C = {self.inertia_com:.6g} kg m^2 <= 0 about "
                f"the centre of mass (m |r_C|^2 = {steiner:.6g}); give a larger inertia or "
                "inertia_about='com'"
            )
        ev = body_eigenvalues(owner, self.body_mass_matrix, self.com)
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
