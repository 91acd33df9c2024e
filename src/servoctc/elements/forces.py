r"""Force elements (applied forces of ``q`` and ``qdot``), coordinate inertia and the winch.

The equations of motion with force elements read::

    M qdd + Phi_q^T lambda = Q_g + Q_f(q, qdot) + H(q) u

``Q_f`` is the sum of the generalised forces of the model's force elements, a CasADi
expression of ``q`` and ``qdot`` built by each element from the kinematic context (the
model's ``symbols["Q_f"]``); it enters the controller's residual (eq. 8, at the desired
``q^d_{i+1}, y^d_{i+1}``), the plant (eq. 15) and the static balance (at ``qdot = 0``).

Elements here:

* :class:`SpringDamper` -- a linear spring-damper between two points;
* :class:`CoordinateForce` -- a linear spring, damper and constant force on one
  coordinate (a torsion spring on a joint angle, a bearing's viscous friction);
* :class:`CoordinateInertia` -- an inertia on one coordinate (a drum's ``J`` on its
  angle): a constant entry of ``M``, no weight;
* :class:`Winch` -- a drum of radius ``r`` and inertia ``J`` whose rope between two
  points has the length ``r beta`` (``beta`` the drum angle, a coordinate). Its torque
  input is a :class:`~servoctc.elements.LinearDrive` on ``beta`` (N m): :meth:`Winch.torque`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from .._core import validate as v
from .._core.errors import ModelError
from .actuators import LinearDrive
from .base import ConstraintElement, InertialElement, Kinematics
from .drawing import Drawable, Segment
from .registry import RegisteredElement
from .schema import FileContext, FileEntry, Number

__all__ = [
    "CoordinateForce",
    "CoordinateInertia",
    "ForceElement",
    "SpringDamper",
    "Winch",
    "WinchRope",
]


class ForceElement(RegisteredElement, ABC):
    """Contract for applied forces that depend on the state: one term of ``Q_f(q, qdot)``.

    A subclass implements ``name`` and :meth:`generalized_force`, the generalised force
    (n x 1 SX) of the context's ``q`` and the given ``qdot`` symbol. A force ``f`` at a
    point ``P`` contributes ``(d r_P/d q)^T f`` (virtual work). Its derivatives (the
    Newton Jacobian, linearisations) come from algorithmic differentiation.
    """

    name: str
    family: ClassVar[str] = "force"

    @abstractmethod
    def generalized_force(self, kin: Kinematics, qdot: ca.SX) -> ca.SX: ...

    @abstractmethod
    def describe(self) -> dict: ...


def _nonnegative(owner: str, key: str, value: float) -> float:
    x = v.finite(owner, key, value)
    if x < 0:
        raise ModelError(f"{owner}: {key}={value!r} is invalid; expected a number >= 0")
    return x


def _coordinate_index(owner: str, kin: Kinematics, coordinate: str) -> int:
    if coordinate not in kin.index:
        raise ModelError(
            f"{owner}: coordinate={coordinate!r} is not a coordinate; the model's coordinates "
            f"are {list(kin.coordinates)}"
        )
    return kin.index[coordinate]


@dataclass(frozen=True, slots=True)
class SpringDamper(ForceElement):
    """A linear spring-damper between points ``a`` and ``b``.

    With ``L = |r_b - r_a|`` and ``n = (r_b - r_a)/L``, the tension is::

        T = stiffness (L - rest_length) + damping dL/dt        (N, positive pulling)

            a o--/\\/\\/--[ damper ]--o b
              T n -->            <-- -T n

    so ``Q = T (J_a - J_b)^T n``. ``stiffness`` N/m, ``rest_length`` m (> 0: the
    direction ``n`` is undefined at ``L = 0``), ``damping`` N s/m.
    """

    name: str
    a: str
    b: str
    stiffness: float
    rest_length: float
    damping: float = 0.0
    #: where :meth:`generalized_force` is undefined (``Model.check_pose``'s message)
    undefined_where: ClassVar[str] = "its ends {a} and {b} coincide: no direction"

    def __post_init__(self) -> None:
        v.name("SpringDamper", "name", self.name)
        owner = f"SpringDamper {self.name!r}"
        v.name(owner, "a", self.a)
        v.name(owner, "b", self.b)
        if self.a == self.b:
            raise ModelError(f"{owner}: a = b = {self.a!r}; expected two distinct points")
        object.__setattr__(self, "stiffness", _nonnegative(owner, "stiffness", self.stiffness))
        object.__setattr__(self, "rest_length", v.positive(owner, "rest_length", self.rest_length))
        object.__setattr__(self, "damping", _nonnegative(owner, "damping", self.damping))

    def generalized_force(self, kin: Kinematics, qdot: ca.SX) -> ca.SX:
        d = kin.position(self.b) - kin.position(self.a)
        L = ca.norm_2(d)
        n = d / L
        Jd = kin.point_jacobian(self.b) - kin.point_jacobian(self.a)
        Ldot = ca.dot(n, ca.mtimes(Jd, qdot))
        T = self.stiffness * (L - self.rest_length) + self.damping * Ldot
        return -T * ca.mtimes(Jd.T, n)

    def describe(self) -> dict:
        return {
            "type": "SpringDamper",
            "name": self.name,
            "a": self.a,
            "b": self.b,
            "stiffness": self.stiffness,
            "rest_length": self.rest_length,
            "damping": self.damping,
        }

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """A spring segment between its ends."""
        d = description
        return (Segment(d["name"], "spring", d["a"], d["b"]),)

    class File(FileEntry):
        """``[forces.NAME] type = "spring_damper"``: ``a``, ``b``, ``stiffness``,
        ``rest_length``, ``damping`` (default 0)."""

        a: str
        b: str
        stiffness: Number
        rest_length: Number
        damping: Number = 0.0

        def element(self, ctx: FileContext) -> SpringDamper:
            return ctx.make(
                SpringDamper,
                ctx.name,
                ctx.point("a", self.a),
                ctx.point("b", self.b),
                stiffness=ctx.nonnegative("stiffness", self.stiffness, "a stiffness >= 0 (N/m)"),
                rest_length=ctx.positive("rest_length", self.rest_length, "a length > 0 (m)"),
                damping=ctx.nonnegative("damping", self.damping, "a damping >= 0 (N s/m)"),
            )

    #: model-file ``type`` tags (:mod:`servoctc.elements.schema`)
    file_types: ClassVar[dict[str, type[FileEntry]]] = {"spring_damper": File}


@dataclass(frozen=True, slots=True)
class CoordinateForce(ForceElement):
    """A generalised force on one coordinate ``q_k``::

        Q_k = force - stiffness (q_k - rest) - damping dq_k/dt

    In the coordinate's units: N, N/m, N s/m for a length; N m, N m/rad, N m s/rad for
    an angle. ``rest`` is the spring's unstretched value of ``q_k``.
    """

    name: str
    coordinate: str
    stiffness: float = 0.0
    damping: float = 0.0
    force: float = 0.0
    rest: float = 0.0

    def __post_init__(self) -> None:
        v.name("CoordinateForce", "name", self.name)
        owner = f"CoordinateForce {self.name!r}"
        v.name(owner, "coordinate", self.coordinate)
        object.__setattr__(self, "stiffness", _nonnegative(owner, "stiffness", self.stiffness))
        object.__setattr__(self, "damping", _nonnegative(owner, "damping", self.damping))
        object.__setattr__(self, "force", v.finite(owner, "force", self.force))
        object.__setattr__(self, "rest", v.finite(owner, "rest", self.rest))

    def generalized_force(self, kin: Kinematics, qdot: ca.SX) -> ca.SX:
        k = _coordinate_index(f"CoordinateForce {self.name!r}", kin, self.coordinate)
        col = ca.SX.zeros(kin.q.shape[0])
        col[k] = self.force - self.stiffness * (kin.q[k] - self.rest) - self.damping * qdot[k]
        return col

    def describe(self) -> dict:
        return {
            "type": "CoordinateForce",
            "name": self.name,
            "coordinate": self.coordinate,
            "stiffness": self.stiffness,
            "damping": self.damping,
            "force": self.force,
            "rest": self.rest,
        }

    def mjcf(self, ctx: Any) -> None:
        """MJCF export (:mod:`servoctc.plants.mjcf`): the ``stiffness``, ``springref``
        (= ``rest``) and ``damping`` of the slide joint of its coordinate; a constant
        ``force`` has no joint attribute and is refused."""
        owner = f"CoordinateForce {self.name!r}"
        if not ctx.is_slide(self.coordinate):
            raise ctx.error(f"{owner}: coordinate {self.coordinate!r} is not a slide joint")
        if self.force != 0:
            raise ctx.error(f"{owner}: a constant force={self.force} has no MJCF joint attribute")
        ctx.joint_option(
            self.coordinate, stiffness=self.stiffness, damping=self.damping, springref=self.rest
        )

    class File(FileEntry):
        """``[forces.NAME] type = "coordinate_force"``: ``coordinate``, ``stiffness``,
        ``damping``, ``force``, ``rest`` (each default 0)."""

        coordinate: str
        stiffness: Number = 0.0
        damping: Number = 0.0
        force: Number = 0.0
        rest: Number = 0.0

        def element(self, ctx: FileContext) -> CoordinateForce:
            return ctx.make(
                CoordinateForce,
                ctx.name,
                ctx.coordinate("coordinate", self.coordinate),
                stiffness=ctx.nonnegative("stiffness", self.stiffness, "a stiffness >= 0"),
                damping=ctx.nonnegative("damping", self.damping, "a damping >= 0"),
                force=ctx.number("force", self.force),
                rest=ctx.number("rest", self.rest),
            )

    file_types: ClassVar[dict[str, type[FileEntry]]] = {"coordinate_force": File}


@dataclass(frozen=True, slots=True)
class CoordinateInertia(InertialElement):
    """An inertia on one coordinate: ``M[k, k] += inertia`` (kg m^2 for an angle, kg for a
    length), no weight. A drum, a rotor or a motor's reflected inertia."""

    name: str
    coordinate: str
    inertia: float

    def __post_init__(self) -> None:
        v.name("CoordinateInertia", "name", self.name)
        owner = f"CoordinateInertia {self.name!r}"
        v.name(owner, "coordinate", self.coordinate)
        object.__setattr__(self, "inertia", v.positive(owner, "inertia", self.inertia))

    def mass_matrix(self, kin: Kinematics) -> np.ndarray:
        n = len(kin.coordinates)
        k = _coordinate_index(f"CoordinateInertia {self.name!r}", kin, self.coordinate)
        M = np.zeros((n, n))
        M[k, k] = self.inertia
        return M

    def gravity_force(self, kin: Kinematics, g_vec: np.ndarray) -> np.ndarray:
        return np.zeros(len(kin.coordinates))

    def describe(self) -> dict:
        return {
            "type": "CoordinateInertia",
            "name": self.name,
            "coordinate": self.coordinate,
            "inertia": self.inertia,
        }

    #: MJCF export (:mod:`servoctc.plants.mjcf`): placed after the bodies
    mjcf_stage: ClassVar[int] = 3

    def mjcf_place(self, ctx: Any, *, root: bool) -> bool:
        """MJCF export: the ``armature`` of the slide joint of its coordinate, once that is
        placed."""
        if root or not ctx.is_slide(self.coordinate):
            return False
        ctx.joint_option(self.coordinate, armature=self.inertia)
        return True

    def mjcf_root_cost(self, ctx: Any) -> int:
        return 0

    def mjcf_unplaceable(self) -> str:
        return (
            f"CoordinateInertia {self.name!r}: coordinate {self.coordinate!r} is not a slide "
            "joint of the export (MuJoCo's armature is a joint's)"
        )

    class File(FileEntry):
        """``[coordinate_inertias.NAME]``: ``coordinate``, ``inertia``."""

        coordinate: str
        inertia: Number

        def element(self, ctx: FileContext) -> CoordinateInertia:
            c = ctx.coordinate("coordinate", self.coordinate)
            J = ctx.positive("inertia", self.inertia, "an inertia > 0 (kg m^2 or kg)")
            return ctx.make(CoordinateInertia, ctx.name, c, J)

    #: the model-file table of its entries (:mod:`servoctc.elements.schema`)
    file_section: ClassVar[str] = "coordinate_inertias"


@dataclass(frozen=True, slots=True)
class WinchRope(ConstraintElement):
    """The rope of a :class:`Winch`: ``phi = |r_a - r_b|^2 - (radius beta)^2`` (m^2)."""

    name: str
    drum: str
    a: str
    b: str
    radius: float

    def expression(self, kin: Kinematics) -> ca.SX:
        _coordinate_index(f"Winch rope {self.name!r}", kin, self.drum)
        d = kin.position(self.a) - kin.position(self.b)
        length = self.radius * kin.coordinate(self.drum)
        return ca.dot(d, d) - length**2

    def violation_m(self, kin: Kinematics) -> tuple[tuple[str, ca.SX], ...]:
        """The rope's length error ``|r_a - r_b| - radius beta`` (m)."""
        d = kin.position(self.a) - kin.position(self.b)
        return ((self.name, ca.norm_2(d) - self.radius * kin.coordinate(self.drum)),)

    def describe(self) -> dict:
        return {
            "type": "WinchRope",
            "name": self.name,
            "drum": self.drum,
            "a": self.a,
            "b": self.b,
            "radius": self.radius,
        }


@dataclass(frozen=True, slots=True)
class Winch(InertialElement):
    """A winch: a drum of inertia ``inertia`` (kg m^2) and radius ``radius`` (m) on the
    drum-angle coordinate ``drum`` (rad), whose rope from ``a`` (where it leaves the drum)
    to ``b`` has the length ``radius * beta``::

            a  (drum, angle beta; paying out as beta grows)
            |
            |   |r_a - r_b| = radius * beta       (constraint "<name>.rope")
            |
            o b

    The rope is kept straight (a bilateral distance constraint; its multiplier is the
    tension). The drum adds ``M[beta, beta] = inertia``; its torque input is
    :meth:`torque`, a :class:`LinearDrive` on ``beta`` (N m, positive paying out). At
    rest the torque that holds a hanging load of weight ``W`` is ``-W radius``.
    """

    name: str
    drum: str
    a: str
    b: str
    radius: float
    inertia: float

    def __post_init__(self) -> None:
        v.name("Winch", "name", self.name)
        owner = f"Winch {self.name!r}"
        v.name(owner, "drum", self.drum)
        v.name(owner, "a", self.a)
        v.name(owner, "b", self.b)
        if self.a == self.b:
            raise ModelError(f"{owner}: a = b = {self.a!r}; expected two distinct points")
        object.__setattr__(self, "radius", v.positive(owner, "radius", self.radius))
        object.__setattr__(self, "inertia", v.positive(owner, "inertia", self.inertia))

    #: why :meth:`coordinate_signs` holds (``Model.check_pose``'s message)
    sign_reason: ClassVar[str] = (
        "the rope from {a} to {b} is radius * {drum} = {radius} m * {drum} long; its "
        "squared constraint would also hold for a negative length"
    )

    def coordinate_signs(self) -> dict[str, int]:
        """The drum angle is positive: the rope's length ``radius * beta`` (m)."""
        return {self.drum: 1}

    def mass_matrix(self, kin: Kinematics) -> np.ndarray:
        return CoordinateInertia(self.name, self.drum, self.inertia).mass_matrix(kin)

    def gravity_force(self, kin: Kinematics, g_vec: np.ndarray) -> np.ndarray:
        return np.zeros(len(kin.coordinates))

    def constraints(self) -> tuple[ConstraintElement, ...]:
        return (WinchRope(f"{self.name}.rope", self.drum, self.a, self.b, self.radius),)

    def torque(self, name: str = "") -> LinearDrive:
        """The drum torque input (N m on ``beta``), named ``name`` (default ``tau_<name>``)."""
        return LinearDrive(self.drum, name=name or f"tau_{self.name}")

    def describe(self) -> dict:
        return {
            "type": "Winch",
            "name": self.name,
            "drum": self.drum,
            "a": self.a,
            "b": self.b,
            "radius": self.radius,
            "inertia": self.inertia,
        }

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """Its rope, from the drum (``a``) to its end (``b``); the rope's constraint
        (:class:`WinchRope`) draws nothing of its own."""
        d = description
        return (Segment(d["name"], "rope", d["a"], d["b"]),)

    class File(FileEntry):
        """``[winches.NAME]``: ``drum`` (a coordinate), ``a``, ``b``, ``radius``, ``inertia``."""

        drum: str
        a: str
        b: str
        radius: Number
        inertia: Number

        def element(self, ctx: FileContext) -> Winch:
            drum = ctx.coordinate("drum", self.drum)
            a, b = ctx.point("a", self.a), ctx.point("b", self.b)
            r = ctx.positive("radius", self.radius, "a drum radius > 0 (m)")
            J = ctx.positive("inertia", self.inertia, "a drum inertia > 0 (kg m^2)")
            return ctx.make(Winch, ctx.name, drum, a, b, radius=r, inertia=J)

    file_section: ClassVar[str] = "winches"
