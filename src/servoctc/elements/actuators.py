"""Actuators: each is one scalar input and one column of ``H(q)``.

An actuator whose input can act in one direction only is *unilateral*: a
:class:`Cable` can pull but not push (its tension must stay >= 0). The class
attribute ``unilateral`` says so (False for drives and thrusters);
:attr:`servoctc.Model.unilateral_inputs` and ``SimulationResult.unilateral_inputs``
(from a recorded model description: :func:`unilateral_names`) are the one way the
package asks.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from pydantic import Field

from .._core import validate as v
from .._core.errors import ModelError
from .base import ActuatorElement, Kinematics
from .drawing import Arrow, BodyDirection, CoordinateDirection, Drawable, Segment
from .registry import ELEMENT_TYPES
from .schema import FileContext, FileEntry, Number

__all__ = [
    "UNILATERAL_TYPES",
    "Cable",
    "LinearDrive",
    "Thruster",
    "unilateral_names",
]


@dataclass(frozen=True, slots=True)
class LinearDrive(ActuatorElement):
    """A generalised force acting directly on one coordinate (N for a length).

    ``H[:, k] = gear e_coordinate``: a positive input pushes the coordinate in its
    positive direction. The climbing unit's drive ``F_L`` on ``x1`` is one. ``gear``
    (default 1) is the force per unit input, MuJoCo's: an imported ``motor`` on a slide
    keeps its ``ctrl`` as the input.
    """

    #: the input may take either sign
    unilateral: ClassVar[bool] = False

    coordinate: str
    name: str = ""
    gear: float = 1.0

    def __post_init__(self) -> None:
        v.name("LinearDrive", "coordinate", self.coordinate)
        object.__setattr__(self, "gear", v.finite("LinearDrive", "gear", self.gear))
        if self.gear == 0:
            raise ModelError("LinearDrive: gear=0 is invalid; expected a non-zero gear")
        if not self.name:
            object.__setattr__(self, "name", f"F_{self.coordinate}")

    def column(self, kin: Kinematics) -> ca.SX:
        if self.coordinate not in kin.index:
            raise ModelError(
                f"LinearDrive {self.name!r}: coordinate={self.coordinate!r} is not a coordinate; "
                f"the model's coordinates are {list(kin.coordinates)}"
            )
        col = ca.SX.zeros(kin.q.shape[0])
        col[kin.index[self.coordinate]] = self.gear
        return col

    def describe(self) -> dict:
        extra = {} if self.gear == 1.0 else {"gear": self.gear}
        return {"type": "LinearDrive", "name": self.name, "coordinate": self.coordinate, **extra}

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """An arrow of the drive's force along its coordinate's axis."""
        name = description["name"]
        return (Arrow(name, "drive", name, CoordinateDirection(description["coordinate"])),)

    def mjcf(self, ctx: Any) -> None:
        """MJCF export (:mod:`servoctc.plants.mjcf`): a ``motor`` of gear 1 on the slide
        joint of its coordinate."""
        if not ctx.is_slide(self.coordinate):
            raise ctx.error(
                f"LinearDrive {self.name!r}: coordinate {self.coordinate!r} is "
                "not a slide joint in MuJoCo (a dependent coordinate: of a planar body's "
                "second point, a pendulum's bob, a spatial body's basic points or "
                "vector); a force on it is no joint motor"
            )
        ctx.motor(
            self.name, joint=self.coordinate, gear="1" if self.gear == 1.0 else repr(self.gear)
        )

    class File(FileEntry):
        """``[actuators.NAME] type = "linear_drive"``: ``coordinate``, ``gear`` (default 1)."""

        coordinate: str
        gear: Number = 1.0

        def element(self, ctx: FileContext) -> LinearDrive:
            return ctx.make(
                LinearDrive,
                ctx.coordinate("coordinate", self.coordinate),
                name=ctx.name,
                gear=ctx.number("gear", self.gear),
            )

    #: model-file ``type`` tags (:mod:`servoctc.elements.schema`)
    file_types: ClassVar[dict[str, type[FileEntry]]] = {"linear_drive": File}


class _PositiveGear:
    """``Cable.unilateral``: True on the class (a cable's tension cannot be negative); on
    a cable, whether its input has its tension's sign (``gear > 0``)."""

    def __get__(self, obj: Any, cls: Any = None) -> bool:
        return True if obj is None else obj.gear > 0


@dataclass(frozen=True, slots=True)
class Cable(ActuatorElement):
    """A cable (or any tension element) between points ``a`` and ``b``.

    Sign convention: the input is the tension ``T`` (N), positive when the
    cable pulls its two ends together::

            a o-->  - - - - - - - - -  <--o b
              T n                     -T n        n = (r_b - r_a) / |r_b - r_a|

    The unit vector ``n`` is taken from the *actual* attachment positions, so
    ``H[:, k] = gear (J_a^T n - J_b^T n)`` with ``J_P = d r_P / d q``. A cable cannot
    push: a negative computed tension means the motion is not feasible with a
    real cable (the controller does not forbid it).

    ``gear`` (default 1: the input is the tension) is the tension per unit input,
    ``T = gear u``. An imported MuJoCo ``motor`` on a two-site tendon
    (:mod:`servoctc.plants.mjcf_tendon`) has ``gear = -gain * gear_MuJoCo`` so that its
    input stays MuJoCo's ``ctrl`` (a tendon's force is positive lengthening it): it pulls
    under a negative input. Only a cable of positive gear is ``unilateral`` (the
    package's cables are inputs that must stay ``>= 0``); one of negative gear may take
    either sign, as MuJoCo's tendon motor, unless its input limits (MuJoCo's
    ``ctrlrange``, ``[-F, 0]``) say it cannot push.
    """

    #: the tension cannot be negative (a cable cannot push); per cable: its gear > 0
    unilateral = _PositiveGear()
    #: where :meth:`column` is undefined (``Model.check_pose``'s message)
    undefined_where: ClassVar[str] = (
        "its ends {a} and {b} coincide: a cable of zero length has no direction"
    )

    a: str
    b: str
    name: str = ""
    gear: float = 1.0

    def __post_init__(self) -> None:
        v.name("Cable", "a", self.a)
        v.name("Cable", "b", self.b)
        object.__setattr__(self, "gear", v.finite("Cable", "gear", self.gear))
        if self.gear == 0:
            raise ModelError(
                f"Cable {self.name or ''!s}({self.a!r}, {self.b!r}): gear=0 is invalid; "
                "expected a non-zero gear"
            )
        if self.a == self.b:
            raise ModelError(
                f"Cable {self.name or ''!s}({self.a!r}, {self.b!r}): both ends are the same point; "
                "expected two distinct points"
            )
        if not self.name:
            object.__setattr__(self, "name", f"T_{self.a}_{self.b}")

    def column(self, kin: Kinematics) -> ca.SX:
        ra, rb = kin.position(self.a), kin.position(self.b)
        d = rb - ra
        n = d / ca.norm_2(d)
        col = ca.mtimes(kin.point_jacobian(self.a).T, n) - ca.mtimes(
            kin.point_jacobian(self.b).T, n
        )
        return col if self.gear == 1.0 else self.gear * col

    def describe(self) -> dict:
        extra = {} if self.gear == 1.0 else {"gear": self.gear}
        return {"type": "Cable", "name": self.name, "a": self.a, "b": self.b, **extra}

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """A segment between its ends, coloured by its tension."""
        name = description["name"]
        return (Segment(name, "cable", description["a"], description["b"], input=name),)

    def mjcf(self, ctx: Any) -> None:
        """MJCF export (:mod:`servoctc.plants.mjcf`): a spatial tendon ``"<name>.cable"``
        through the sites of its ends and a ``motor`` of gear -1 on it (a tendon's force
        is positive lengthening it, the tension pulls the ends together), its control
        limited to ``>= 0`` (a slack cable) unless the export's ``unilateral_cables`` is
        off. A cable of gear ``g`` other than 1 has a motor of gear ``-g`` (its control
        unlimited when ``g < 0``: an imported tendon motor, whose input is ``ctrl``)."""
        tendon = ctx.spatial_tendon(f"{self.name}.cable", (self.a, self.b))
        gear = "-1" if self.gear == 1.0 else repr(-self.gear)
        ctx.motor(self.name, tendon=tendon, gear=gear, one_sided=self.unilateral)

    class File(FileEntry):
        """``[actuators.NAME] type = "cable"``: the ends ``a``, ``b`` (point references),
        ``gear`` (default 1: the input is the tension; ``T = gear u``)."""

        a: str
        b: str
        gear: Number = 1.0

        def element(self, ctx: FileContext) -> Cable:
            return ctx.make(
                Cable,
                ctx.point("a", self.a),
                ctx.point("b", self.b),
                name=ctx.name,
                gear=ctx.number("gear", self.gear),
            )

    file_types: ClassVar[dict[str, type[FileEntry]]] = {"cable": File}


@dataclass(frozen=True, slots=True)
class Thruster(ActuatorElement):
    """A body-fixed thrust of magnitude ``F`` (N) along a local direction.

    The force ``F d`` acts at the local point ``local_point`` of ``body``
    (``"<body>.<local_point>"``); ``d`` is the body-fixed unit vector
    ``local_direction`` (normalised here) expressed in the world frame as
    ``d = (d_x (r_j - r_i) + d_z S (r_j - r_i)) / |r_j - r_i|``, i.e. divided
    by the *actual* base length. For the ACROBOTER's thruster,
    ``local_direction = (1, 0)``: along x-bar, from P3 towards P4.

    On a spatial body (:class:`~servoctc.elements.RigidBody3D`) ``local_direction`` has
    three components in the body's local axes and ``d = R d_local`` with the body's
    rotation matrix ``R`` (linear in the natural coordinates).
    """

    #: the thrust may take either sign
    unilateral: ClassVar[bool] = False

    body: str
    local_point: str
    local_direction: tuple[float, float] = (1.0, 0.0)
    name: str = ""

    def __post_init__(self) -> None:
        v.name("Thruster", "body", self.body)
        v.name("Thruster", "local_point", self.local_point)
        n = len(self.local_direction) if isinstance(self.local_direction, list | tuple) else 2
        d = np.array(
            v.vector("Thruster", "local_direction", self.local_direction, 3 if n == 3 else 2)
        )
        if np.linalg.norm(d) == 0:
            raise ModelError(
                f"Thruster: local_direction=({', '.join(['0'] * d.size)}) is invalid; expected "
                "a non-zero direction"
            )
        object.__setattr__(self, "local_direction", tuple(float(x) for x in d / np.linalg.norm(d)))
        if not self.name:
            object.__setattr__(self, "name", f"F_{self.body}")

    def column(self, kin: Kinematics) -> ca.SX:
        if self.body not in kin.bodies:
            raise ModelError(
                f"Thruster {self.name!r}: body={self.body!r} is not a rigid body of the model; "
                f"bodies: {sorted(kin.bodies)}"
            )
        ref = f"{self.body}.{self.local_point}"
        if not kin.has_point(ref):
            raise ModelError(
                f"Thruster {self.name!r}: local_point={self.local_point!r} is not a local point "
                f"of body {self.body!r}; add it to the body's local_points"
            )
        d = kin.bodies[self.body].direction(kin, self.local_direction)
        return ca.mtimes(kin.point_jacobian(ref).T, d)

    def describe(self) -> dict:
        return {
            "type": "Thruster",
            "name": self.name,
            "body": self.body,
            "local_point": self.local_point,
            "local_direction": list(self.local_direction),
        }

    @classmethod
    def drawables(cls, description: dict) -> tuple[Drawable, ...]:
        """An arrow of the thrust at its point, along its body-fixed direction."""
        name, body = description["name"], description["body"]
        direction = BodyDirection(body, tuple(float(x) for x in description["local_direction"]))
        point = f"{body}.{description['local_point']}"
        return (Arrow(name, "thrust", name, direction, point=point),)

    class File(FileEntry):
        """``[actuators.NAME] type = "thruster"``: ``body``, ``point`` (a local point of the
        body), ``direction`` (local components, one per axis; default ``[1, 0]``)."""

        body: str
        point: str
        direction: list[Number] = Field(default_factory=lambda: [1.0, 0.0])

        def element(self, ctx: FileContext) -> Thruster:
            local = ctx.body("body", self.body)
            if self.point not in local:
                raise ctx.fail(
                    f"{self.point!r} is not a local point of body {self.body!r} (its local "
                    f"points: {sorted(local) or 'none'}); declare it in "
                    f"bodies.{self.body}.local_points",
                    "point",
                )
            d = ctx.vector("direction", self.direction, len(ctx.axes))
            return ctx.make(Thruster, self.body, self.point, d, name=ctx.name)

    file_types: ClassVar[dict[str, type[FileEntry]]] = {"thruster": File}

    def mjcf(self, ctx: Any) -> None:
        """MJCF export (:mod:`servoctc.plants.mjcf`): a ``motor`` on the site of its local
        point, gear = its direction in the body's MuJoCo frame (the body's
        ``mjcf_frame_vector``)."""
        body = ctx.rigid_body(self.body, f"Thruster {self.name!r}")
        gear = np.array([*body.mjcf_frame_vector(self.local_direction), 0.0, 0.0, 0.0])
        ctx.motor(self.name, site=f"{self.body}.{self.local_point}", gear=gear)


#: the ``"type"`` of the built-in actuator descriptions (``describe()``) whose input is
#: unilateral (:func:`unilateral_names` asks the registry, which knows every type defined)
UNILATERAL_TYPES: frozenset[str] = frozenset(
    cls.__name__ for cls in (LinearDrive, Cable, Thruster) if cls.unilateral
)


def unilateral_names(descriptions: Iterable[Mapping[str, Any]]) -> tuple[str, ...]:
    """The names of the unilateral inputs among recorded actuator descriptions (the
    ``"actuators"`` list of ``Model.describe()``, as a result file records it), in
    their order: those whose registered type (:mod:`servoctc.elements.registry`) has
    ``unilateral = True`` (a type not registered in this process is not)."""
    return tuple(
        str(d["name"])
        for d in descriptions
        if getattr(ELEMENT_TYPES.get(d.get("type")), "unilateral", False)  # type: ignore[arg-type]
        and float(d.get("gear", 1.0)) > 0  # a cable of negative gear is not (Cable)
        and d.get("name") is not None
    )
