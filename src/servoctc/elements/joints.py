r"""Joint elements of planar rigid bodies: a joint's torque, angle, spring-damper and armature.

A revolute joint between two planar rigid bodies (:class:`~servoctc.elements.RigidBody2D`)
is, in natural coordinates, a basic point the two bodies share; it needs no element of its
own. What acts *on the joint* does: the elements here are functions of the **relative
angle** of two bodies, the angle of ``body_a``'s x-bar axis from ``body_b``'s (or from the
world's first axis when ``body_b`` is None, the ground), counter-clockwise positive in the
usual x-right, z-up view of the vertical plane::

        z                           e_a = (r_j - r_i) / |r_j - r_i|   of body_a
        ^      e_a                  e_b = the same of body_b, or (1, 0) for the ground
        |     /
        |    /  theta               theta = atan2(e_b x e_a, e_b . e_a) - offset
        |   /                             (wrapped to (-pi, pi] about ``offset``)
        |  o------> e_b

``theta`` is smooth in ``q`` (the ``atan2`` of a cross and a dot product, not a difference
of two angles), so its Jacobian ``d theta / d q`` comes from algorithmic differentiation; it
jumps only where the relative angle passes ``offset + pi``. On the geometric constraints
``theta_dot = (d theta / d q) qdot``. The order of the arguments follows the tree: ``body_a``
is the child, ``body_b`` the parent (None: the ground), as in MuJoCo, where a hinge's angle
is the child body's rotation in its parent's frame.

* :class:`JointTorque` -- an input: the torque ``gear * u`` (N m) on ``body_a`` about the
  joint, its reaction on ``body_b``; the column of ``H`` is ``gear (d theta / d q)^T``
  (virtual work: a couple ``tau`` does the work ``tau d theta``);
* :class:`JointAngle` -- an output: ``g = theta`` (rad);
* :class:`JointSpringDamper` -- a force element: ``tau = -stiffness theta - damping
  theta_dot`` with ``theta`` measured from the rest angle (``offset = rest``): MuJoCo's
  joint ``stiffness``, ``springref`` and ``damping``;
* :class:`JointArmature` -- an inertial element: a rotor of inertia ``J`` (kg m^2) turning
  with the joint, ``T = J theta_dot^2 / 2`` (MuJoCo's ``armature``). For a joint to the
  ground the mass matrix stays constant: on the body's length constraint ``|d| = L``
  (``d = r_j - r_i``) ``theta_dot = (d x d_dot) / L^2`` with ``d_dot`` normal to ``d``, so
  ``T = (J / L^2) |d_dot|^2 / 2`` exactly, ``M += (J / L^2) E^T [[1, -1], [-1, 1]] E``
  (kron the 2 x 2 identity). Between two moving bodies ``theta_dot^2`` has the cross term
  ``theta_dot_a theta_dot_b``, which no constant mass matrix of natural coordinates
  represents: that is refused, naming the element.

Each element exports itself to MJCF (:mod:`servoctc.plants.mjcf`) as an attribute or a
motor of the hinge of ``body_a``, which must be hinged on ``body_b`` (or, for the ground,
on the world or on a body that only translates).

**Spatial models.** Between two :class:`~servoctc.elements.RigidBody3D` (or one and the
ground) the same four elements act about the axis of the revolute joint of ``body_a`` on
``body_b``, a :class:`~servoctc.elements.RevoluteJoint3D` of the model
(:mod:`servoctc.elements.joints_3d`, which draws the angle): ``theta`` is its angle,
right-handed about the joint axis ``w``, zero where the two bodies' reference vectors
agree, and the torque, the spring-damper and the column of ``H`` follow from it as above
(a couple ``tau w`` does the work ``tau d theta``). The armature of a joint to the ground:
the reference vector ``e = R_a reference_a`` of ``body_a`` is normal to the fixed axis and
``e_dot = theta_dot w x e``, so ``T = J |e_dot|^2 / 2`` exactly and ``M += J (de/dq)^T
(de/dq)``, constant (``e`` is linear in ``q``); between two moving bodies it is refused
as in the plane. The MJCF export writes them on the hinge of the child body
(``qpos = theta``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from .._core import validate as v
from .._core.errors import ModelError
from .base import ActuatorElement, InertialElement, Kinematics, OutputElement
from .drawing import Drawable, Joint
from .forces import ForceElement
from .joints_3d import check_bodies as _bodies  # a joint's two bodies, or one and the ground
from .joints_3d import spatial_joint
from .outputs import BodyYaw  # noqa: F401 - the older output types register first (file tags)
from .schema import FileContext, FileEntry, Number

__all__ = [
    "JointAngle",
    "JointAngleRate",
    "JointArmature",
    "JointEntry",
    "JointSpringDamper",
    "JointTorque",
    "joint_angle",
]


def _axis(kin: Kinematics, owner: str, body: str) -> ca.SX:
    """The unit x-bar axis (2 x 1 SX) of the planar rigid body ``body``."""
    el = kin.bodies.get(body)
    if el is None or kin.dim != 2 or not callable(getattr(el, "direction", None)):
        raise ModelError(
            f"{owner}: body={body!r} is not a planar rigid body of the model (a joint element "
            f"needs RigidBody2D bodies in a planar model); bodies: {sorted(kin.bodies)}"
        )
    return el.direction(kin, (1.0, 0.0))


def joint_angle(
    kin: Kinematics, owner: str, body_a: str, body_b: str | None, offset: float = 0.0
) -> ca.SX:
    """The relative angle (rad, 1 x 1 SX) of ``body_a`` from ``body_b`` (None: the ground)
    less ``offset``, wrapped to ``(-pi, pi]`` (the module docstring); in a spatial model
    the angle about the axis of their revolute joint
    (:meth:`~servoctc.elements.RevoluteJoint3D.angle`)."""
    if kin.dim == 3:
        return spatial_joint(kin, owner, body_a, body_b).angle(kin, offset)
    ea = _axis(kin, owner, body_a)
    eb = ca.DM([1.0, 0.0]) if body_b is None else _axis(kin, owner, body_b)
    s = eb[0] * ea[1] - eb[1] * ea[0]
    c = eb[0] * ea[0] + eb[1] * ea[1]
    co, so = math.cos(offset), math.sin(offset)
    return ca.atan2(s * co - c * so, c * co + s * so)


def _describe(el: Any, kind: str, **extra: Any) -> dict:
    return {"type": kind, "name": el.name, "body_a": el.body_a, "body_b": el.body_b, **extra}


class JointEntry(FileEntry):
    """The keys every joint entry has: ``body_a`` (the child), ``body_b`` (the parent;
    absent: the ground); planar bodies, or spatial ones joined by a ``revolute_joint``."""

    body_a: str
    body_b: str | None = None

    def joint_bodies(self, ctx: FileContext) -> tuple[str, str | None]:
        if len(ctx.axes) != 2 and tuple(ctx.axes) != ("x", "y", "z"):
            raise ctx.fail(
                "a joint element needs a planar model or axes ['x', 'y', 'z'], the model has "
                f"{list(ctx.axes)}"
            )
        ctx.body("body_a", self.body_a)
        if self.body_b is not None:
            ctx.body("body_b", self.body_b)
        return self.body_a, self.body_b


@dataclass(frozen=True, slots=True)
class JointTorque(ActuatorElement):
    """The torque ``gear * u`` (N m; ``u`` in the input's own unit) of a revolute joint on
    ``body_a``, with its reaction on ``body_b`` (None: the ground): counter-clockwise
    positive, ``H[:, k] = gear (d theta / d q)^T`` with ``theta`` the relative angle
    (module docstring). A couple acts the same wherever it is applied, so the joint's
    position enters only through the bodies' motion. ``gear`` is MuJoCo's: an imported
    ``motor`` keeps its ``ctrl`` as the input."""

    #: the torque may take either sign
    unilateral: ClassVar[bool] = False

    body_a: str
    body_b: str | None = None
    name: str = ""
    gear: float = 1.0

    def __post_init__(self) -> None:
        _bodies("JointTorque", self.body_a, self.body_b)
        object.__setattr__(self, "gear", v.finite("JointTorque", "gear", self.gear))
        if self.gear == 0:
            raise ModelError("JointTorque: gear=0 is invalid; expected a non-zero gear")
        if not self.name:
            object.__setattr__(self, "name", f"tau_{self.body_a}")

    def column(self, kin: Kinematics) -> ca.SX:
        theta = joint_angle(kin, f"JointTorque {self.name!r}", self.body_a, self.body_b)
        return self.gear * ca.jacobian(theta, kin.q).T

    def describe(self) -> dict:
        return _describe(self, "JointTorque", gear=self.gear)

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """Its joint drawn as actuated (found by the two bodies)."""
        d = description
        name = d["name"]
        return (Joint(name, "torque", body_a=d["body_a"], body_b=d["body_b"], input=name),)

    def mjcf(self, ctx: Any) -> None:
        """MJCF export (:mod:`servoctc.plants.mjcf`): a ``motor`` of gear ``gear`` on the
        hinge of ``body_a`` (axis ``-y``: counter-clockwise positive, as here)."""
        joint = ctx.hinge_joint(f"JointTorque {self.name!r}", self.body_a, self.body_b)
        ctx.motor(self.name, joint=joint, gear=repr(float(self.gear)))

    class File(JointEntry):
        """``[actuators.NAME] type = "joint_torque"``: ``body_a``, ``body_b`` (absent: the
        ground), ``gear`` (default 1)."""

        gear: Number = 1.0

        def element(self, ctx: FileContext) -> JointTorque:
            a, b = self.joint_bodies(ctx)
            return ctx.make(JointTorque, a, b, name=ctx.name, gear=ctx.number("gear", self.gear))

    #: model-file ``type`` tags (:mod:`servoctc.elements.schema`)
    file_types: ClassVar[dict[str, type[FileEntry]]] = {"joint_torque": File}


@dataclass(frozen=True, slots=True)
class JointAngle(OutputElement):
    """The relative angle ``theta`` (rad) of ``body_a`` from ``body_b`` (None: the ground)
    less ``offset``, wrapped to ``(-pi, pi]`` (module docstring): a joint-space task."""

    name: str
    body_a: str
    body_b: str | None = None
    offset: float = 0.0
    unit: str = "rad"

    def __post_init__(self) -> None:
        v.name("JointAngle", "name", self.name)
        _bodies(f"JointAngle {self.name!r}", self.body_a, self.body_b)
        object.__setattr__(self, "offset", v.finite("JointAngle", "offset", self.offset))

    def expression(self, kin: Kinematics) -> ca.SX:
        owner = f"JointAngle {self.name!r}"
        return joint_angle(kin, owner, self.body_a, self.body_b, self.offset)

    def describe(self) -> dict:
        return _describe(self, "JointAngle", offset=self.offset, unit=self.unit)

    class File(JointEntry):
        """``[outputs.NAME] type = "joint_angle"``: ``body_a``, ``body_b``, ``offset`` (rad,
        default 0)."""

        offset: Number = 0.0

        def element(self, ctx: FileContext) -> JointAngle:
            a, b = self.joint_bodies(ctx)
            return ctx.make(JointAngle, ctx.name, a, b, offset=ctx.number("offset", self.offset))

    file_types: ClassVar[dict[str, type[FileEntry]]] = {"joint_angle": File}


@dataclass(frozen=True, slots=True)
class JointSpringDamper(ForceElement):
    """A torsion spring and a viscous damper on a joint: the torque on ``body_a`` (reaction
    on ``body_b``) ``tau = -stiffness theta - damping theta_dot`` (N m; N m/rad, N m s/rad)
    with ``theta`` the relative angle measured from ``rest`` (rad), ``Q_f = tau (d theta /
    d q)^T``. MuJoCo's joint ``stiffness``, ``damping`` and ``springref`` (the deflection
    is wrapped to ``(-pi, pi]``; MuJoCo's is not: they differ once a joint turns more than
    half a turn from its rest angle)."""

    name: str
    body_a: str
    body_b: str | None = None
    stiffness: float = 0.0
    damping: float = 0.0
    rest: float = 0.0

    def __post_init__(self) -> None:
        v.name("JointSpringDamper", "name", self.name)
        owner = f"JointSpringDamper {self.name!r}"
        _bodies(owner, self.body_a, self.body_b)
        for key in ("stiffness", "damping"):
            object.__setattr__(self, key, v.non_negative(owner, key, getattr(self, key)))
        object.__setattr__(self, "rest", v.finite(owner, "rest", self.rest))

    def generalized_force(self, kin: Kinematics, qdot: ca.SX) -> ca.SX:
        owner = f"JointSpringDamper {self.name!r}"
        theta = joint_angle(kin, owner, self.body_a, self.body_b, self.rest)
        J = ca.jacobian(theta, kin.q)
        tau = -self.stiffness * theta - self.damping * ca.mtimes(J, qdot)
        return tau * J.T

    def describe(self) -> dict:
        return _describe(
            self,
            "JointSpringDamper",
            stiffness=self.stiffness,
            damping=self.damping,
            rest=self.rest,
        )

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """A spiral at its joint (a ring when it only damps; nothing when both are 0)."""
        d = description
        role = "spring" if d["stiffness"] > 0 else "damper" if d["damping"] > 0 else None
        if role is None:
            return ()
        return (Joint(d["name"], role, body_a=d["body_a"], body_b=d["body_b"]),)

    def mjcf(self, ctx: Any) -> None:
        """MJCF export: the hinge's ``stiffness``, ``springref`` (= ``rest``) and
        ``damping``."""
        joint = ctx.hinge_joint(f"JointSpringDamper {self.name!r}", self.body_a, self.body_b)
        ctx.joint_option(joint, stiffness=self.stiffness, damping=self.damping, springref=self.rest)

    class File(JointEntry):
        """``[forces.NAME] type = "joint_spring_damper"``: ``body_a``, ``body_b``,
        ``stiffness``, ``damping``, ``rest`` (each default 0)."""

        stiffness: Number = 0.0
        damping: Number = 0.0
        rest: Number = 0.0

        def element(self, ctx: FileContext) -> JointSpringDamper:
            a, b = self.joint_bodies(ctx)
            return ctx.make(
                JointSpringDamper,
                ctx.name,
                a,
                b,
                stiffness=ctx.nonnegative("stiffness", self.stiffness, "a stiffness >= 0"),
                damping=ctx.nonnegative("damping", self.damping, "a damping >= 0"),
                rest=ctx.number("rest", self.rest),
            )

    file_types: ClassVar[dict[str, type[FileEntry]]] = {"joint_spring_damper": File}


@dataclass(frozen=True, slots=True)
class JointArmature(InertialElement):
    """A rotor of inertia ``inertia`` (kg m^2) turning with the joint of ``body_a`` to the
    ground (MuJoCo's ``armature``): ``T = inertia theta_dot^2 / 2``, the constant ``M +=
    (J / L^2) E^T [[1, -1], [-1, 1]] E`` on the body's basic points (module docstring), no
    weight (spatial: ``M += J (de/dq)^T (de/dq)``, ``e`` the reference vector of the
    revolute joint of ``body_a`` to the ground). ``body_b`` (a joint between two moving
    bodies) is refused when the model is built: its ``theta_dot^2`` has no constant mass
    matrix in natural coordinates."""

    name: str
    body_a: str
    body_b: str | None = None
    inertia: float = 0.0

    def __post_init__(self) -> None:
        v.name("JointArmature", "name", self.name)
        owner = f"JointArmature {self.name!r}"
        _bodies(owner, self.body_a, self.body_b)
        object.__setattr__(self, "inertia", v.positive(owner, "inertia", self.inertia))

    def _basic(self, kin: Kinematics) -> tuple[np.ndarray, float]:
        owner = f"JointArmature {self.name!r}"
        if kin.dim == 3:
            return self._spatial(kin, owner), 1.0
        _axis(kin, owner, self.body_a)  # a planar rigid body, or a ModelError
        if self.body_b is not None:
            raise ModelError(
                f"{owner}: an armature between two moving bodies ({self.body_a!r} on "
                f"{self.body_b!r}) has a configuration-dependent mass matrix in natural "
                "coordinates; only an armature on a joint to the ground (body_b=None, or a "
                "parent that only translates) is supported"
            )
        body = kin.bodies[self.body_a]
        E = kin.selection(body.first, body.second)
        return E[2:] - E[:2], float(body.length)

    def _spatial(self, kin: Kinematics, owner: str) -> np.ndarray:
        """``d e / d q`` (3 x n, constant) of the reference vector ``e = R_a reference_a``
        of the joint to the ground: on a fixed axis ``w``, ``e`` is normal to it and
        ``e_dot = omega x e`` with ``omega = theta_dot w``, so ``T = J theta_dot^2 / 2 =
        J |e_dot|^2 / 2`` exactly (module docstring)."""
        joint = spatial_joint(kin, owner, self.body_a, self.body_b)
        if self.body_b is not None:
            raise ModelError(
                f"{owner}: an armature between two moving bodies ({self.body_a!r} on "
                f"{self.body_b!r}) has a configuration-dependent mass matrix in natural "
                "coordinates; only an armature on a joint to the ground (body_b=None) is "
                "supported"
            )
        e = kin.bodies[self.body_a].direction(kin, joint.reference_a)
        return kin.constant_matrix(ca.jacobian(e, kin.q))

    def mass_matrix(self, kin: Kinematics) -> np.ndarray:
        D, L = self._basic(kin)
        return (self.inertia / L**2) * D.T @ D

    def gravity_force(self, kin: Kinematics, g_vec: np.ndarray) -> np.ndarray:
        return np.zeros(len(kin.coordinates))

    def describe(self) -> dict:
        return _describe(self, "JointArmature", inertia=self.inertia)

    #: MJCF export (:mod:`servoctc.plants.mjcf`): placed after the bodies it turns with
    mjcf_stage: ClassVar[int] = 3

    def mjcf_place(self, ctx: Any, *, root: bool) -> bool:
        """MJCF export: the ``armature`` of the hinge of ``body_a`` once that is placed."""
        if root or not ctx.is_placed(self.body_a):
            return False
        joint = ctx.hinge_joint(f"JointArmature {self.name!r}", self.body_a, self.body_b)
        ctx.joint_option(joint, armature=self.inertia)
        return True

    def mjcf_root_cost(self, ctx: Any) -> int:
        return 0

    def mjcf_unplaceable(self) -> str:
        return f"JointArmature {self.name!r}: body {self.body_a!r} is not an exported body"

    class File(JointEntry):
        """``[joint_armatures.NAME]``: ``body_a``, ``body_b`` (absent: the ground),
        ``inertia`` (kg m^2)."""

        inertia: Number

        def element(self, ctx: FileContext) -> JointArmature:
            a, b = self.joint_bodies(ctx)
            J = ctx.positive("inertia", self.inertia, "an armature inertia > 0 (kg m^2)")
            return ctx.make(JointArmature, ctx.name, a, b, inertia=J)

    #: the model-file table of its entries (:mod:`servoctc.elements.schema`)
    file_section: ClassVar[str] = "joint_armatures"


@dataclass(frozen=True, slots=True)
class JointAngleRate(OutputElement):
    r"""The relative angular rate ``omega`` (rad/s) of the revolute joint of ``body_a`` on
    ``body_b`` (None: the ground), counter-clockwise positive (module docstring): a
    **velocity-level** servo-constraint::

        g_v(q, qdot) = J(q) qdot - p(t) = 0,        J(q) = d theta / d q  (1 x n)

    with ``theta`` the relative angle of :class:`JointAngle` (offset 0) and ``p`` a rate
    profile (rad/s). ``servo_level = 1`` is the capability the model asks
    (``Model.output_levels``): in the Backward-Euler step of eq. (8) its row
    is ``J(q^d_{i+1}) y^d_{i+1} - p(t_{i+1})`` instead of ``g(q^d_{i+1}) - p(t_{i+1})``,
    generated from the same SX. The row of ``Model.g(q)`` it occupies is ``theta`` itself
    (the quantity whose rate is constrained, not the servo-constraint), and its row of
    ``g_q`` is ``J`` (= ``d g_v / d qdot``, what the structural condition needs: ``d g_v
    / dt = J qdd + ...``, the inputs appear after one differentiation). The angle is not
    constrained: it follows the integral of the rate."""

    name: str
    body_a: str
    body_b: str | None = None
    unit: str = "rad/s"

    #: a velocity-level servo-constraint: its row is :meth:`rate_expression` of ``(q, qdot)``
    servo_level: ClassVar[int] = 1

    def __post_init__(self) -> None:
        v.name("JointAngleRate", "name", self.name)
        _bodies(f"JointAngleRate {self.name!r}", self.body_a, self.body_b)

    def expression(self, kin: Kinematics) -> ca.SX:
        """``theta`` (rad), the angle whose rate this output is (the class docstring)."""
        return joint_angle(kin, f"JointAngleRate {self.name!r}", self.body_a, self.body_b)

    def rate_expression(self, kin: Kinematics, qdot: ca.SX) -> ca.SX:
        """``omega = (d theta / d q) qdot`` (rad/s, 1 x 1 SX of ``q`` and ``qdot``)."""
        return ca.mtimes(ca.jacobian(self.expression(kin), kin.q), qdot)

    def describe(self) -> dict:
        return _describe(self, "JointAngleRate", unit=self.unit)

    class File(JointEntry):
        """``[outputs.NAME] type = "joint_angle_rate"``: ``body_a``, ``body_b`` (absent:
        the ground); the task's reference is a rate (rad/s)."""

        def element(self, ctx: FileContext) -> JointAngleRate:
            a, b = self.joint_bodies(ctx)
            return ctx.make(JointAngleRate, ctx.name, a, b)

    file_types: ClassVar[dict[str, type[FileEntry]]] = {"joint_angle_rate": File}
