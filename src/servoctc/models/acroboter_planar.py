r"""The planar ACROBOTER of Zelei & Stepan (paper Sec. 4, Fig. 1 right).

Coordinates ``q = [x1 x2 z2 x3 z3 x4 z4]`` (m), vertical plane, z up, the
ceiling at ``z = 0``::

    ceiling z = 0  ===========[CU]P1=(x1, 0)======================  F_L -> (on x1)
                                 |
                                 |  main cable, tension F_1
                                 |
                                 o P2 = (x2, z2)   cable connector (CC), 0.5 kg
                               /   \
                  F_2 cable  /       \  F_3 cable
                           /           \
                         /   T * --> F_T \         (T 5 cm above the line P3-P4)
                   P3  o========O==========o  P4    swinging unit (SU), 9.3 kg, L34 = 0.4 m
                       |  x-bar ->  * C    |        (C 5 cm below the line)
                       v z-bar (down, away from the connector)

* climbing unit (CU): 20 kg on ``x1`` only, driven by ``F_L``;
* cable connector (CC): point mass 0.5 kg on ``(x2, z2)``;
* swinging unit (SU): rigid body through P3, P4, local frame with origin P3,
  x-bar towards P4 and z-bar perpendicular pointing *down* (``zbar_side =
  "right"``), so ``r_C = (0.2, 0.05)`` puts the CoG 5 cm below the cable line
  (pendulum-like), ``r_T = (0.2, -0.05)`` is the thrust point and
  ``r_O = (0.2, 0)`` the tracked point;
* inputs ``u = [F_L F_1 F_2 F_3 F_T]``: the drive on x1, cable tensions
  P1-P2, P2-P3, P2-P4 (positive pulling) and the thrust along x-bar at T;
* servo-constraints eq. (12): ``g = [x1, z2 - (z3+z4)/2, (x3+x4)/2, (z3+z4)/2,
  z3 - z4]``.

Moment of inertia: the paper gives ``I_SU = 0.4 kg m^2`` "with respect to the
axis at P3". Read literally this leaves ``0.4 - 9.3 * (0.2^2 + 0.05^2) =
0.00475 kg m^2`` about the CoG, implausible for a 9.3 kg, 0.4 m body, and the
closed loop at the paper's ``h = 0.01 s`` does not survive it. The default
(``inertia_about="com"``) therefore uses 0.4 kg m^2 about the centre of mass;
``inertia_about="first_point"`` gives the literal reading.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, Literal

from .._core.errors import ModelError
from ..control.options import Baumgarte, NewtonOptions
from ..elements import (
    Cable,
    Gravity,
    LinearDrive,
    LinearOutput,
    Point,
    PointMass,
    RigidBody2D,
    Thruster,
)
from ..model.model import Model
from ..scenario.scenario import Scenario
from ..trajectories import Profile, Reference, ramp

__all__ = [
    "COORDINATES",
    "INPUTS",
    "AcroboterParameters",
    "build_model",
    "paper_reference",
    "paper_scenario",
]

COORDINATES = ("x1", "x2", "z2", "x3", "z3", "x4", "z4")
INPUTS = ("F_L", "F_1", "F_2", "F_3", "F_T")
OUTPUTS = ("x_CU", "h_CC", "x_SU", "z_SU", "dz_SU")


@dataclass(frozen=True, slots=True)
class AcroboterParameters:
    """Physical parameters of the planar ACROBOTER (SI units); defaults from the paper."""

    m_cu: float = 20.0
    m_cc: float = 0.5
    m_su: float = 9.3
    L34: float = 0.4
    I_su: float = 0.4
    inertia_about: Literal["com", "first_point"] = "com"
    r_C: tuple[float, float] = (0.2, 0.05)
    r_T: tuple[float, float] = (0.2, -0.05)
    r_O: tuple[float, float] = (0.2, 0.0)
    g: float = 9.81

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["r_C"], d["r_T"], d["r_O"] = list(self.r_C), list(self.r_T), list(self.r_O)
        return d


def _bodies(p: AcroboterParameters) -> tuple:
    return (
        PointMass("CU", "P1", p.m_cu),
        PointMass("CC", "P2", p.m_cc),
        RigidBody2D(
            "SU",
            "P3",
            "P4",
            length=p.L34,
            mass=p.m_su,
            com=p.r_C,
            inertia=p.I_su,
            inertia_about=p.inertia_about,
            zbar_side="right",
            local_points={"T": p.r_T, "O": p.r_O},
        ),
    )


#: the inertial parameters (Model.with_inertia changes them without a rebuild)
INERTIAL_PARAMETERS = ("m_cu", "m_cc", "m_su", "I_su", "inertia_about")


def build_model(params: AcroboterParameters | None = None, *, like: Model | None = None) -> Model:
    """The planar ACROBOTER model of the paper.

    ``like``: a model built by this function with the same geometric parameters (``L34``,
    ``r_C``, ``r_T``, ``r_O``, ``g``); the new model then shares its symbolic functions
    (:meth:`Model.with_inertia`) and is built about a thousand times faster.
    """
    p = AcroboterParameters() if params is None else params
    if not isinstance(p, AcroboterParameters):
        raise ModelError(f"build_model: params must be AcroboterParameters, got {p!r}")
    if like is not None:
        if like.gravity.describe() != Gravity(p.g).describe():
            raise ModelError("build_model: like= has another gravity; build a new model")
        return like.with_inertia(_bodies(p))
    return Model(
        name="acroboter_planar",
        coordinates=COORDINATES,
        points=(
            Point("P1", ("x1", 0.0)),
            Point("P2", ("x2", "z2")),
            Point("P3", ("x3", "z3")),
            Point("P4", ("x4", "z4")),
        ),
        bodies=_bodies(p),
        actuators=(
            LinearDrive("x1", name="F_L"),
            Cable("P1", "P2", name="F_1"),
            Cable("P2", "P3", name="F_2"),
            Cable("P2", "P4", name="F_3"),
            Thruster("SU", "T", (1.0, 0.0), name="F_T"),
        ),
        outputs=(
            LinearOutput("x_CU", {"x1": 1.0}),
            LinearOutput("h_CC", {"z2": 1.0, "z3": -0.5, "z4": -0.5}),
            LinearOutput("x_SU", {"x3": 0.5, "x4": 0.5}),
            LinearOutput("z_SU", {"z3": 0.5, "z4": 0.5}),
            LinearOutput("dz_SU", {"z3": 1.0, "z4": -1.0}),
        ),
        gravity=Gravity(p.g),
    )


def paper_reference(shape: Callable[[float, float], Profile] = ramp) -> Reference:
    """``p(t)`` of eq. (13): x_CU = 0.4 w(3,4), h_CC = 0.8 - 0.2 w(2,4),
    x_SU = 0.2 w(2,4), z_SU = -1.5 + 0.4 w(2,4), and level SU (0).

    ``w(t1, t2)`` is the paper's ramp by default; any transition from 0 to 1 on
    ``[t1, t2]`` may replace it, e.g. :func:`~servoctc.trajectories.quintic`."""
    w24, w34 = shape(2, 4), shape(3, 4)
    return Reference(
        {
            "x_CU": 0.4 * w34,
            "h_CC": 0.8 - 0.2 * w24,
            "x_SU": 0.2 * w24,
            "z_SU": -1.5 + 0.4 * w24,
            "dz_SU": 0.0,
        }
    )


#: the paper's experimentally tuned gains and settings
PAPER_KP = (150.0, 0.0, 10.0, 1.0, 3.0, 1.0, 3.0)
PAPER_KD = (1000.0, 0.5, 10.0, 15.0, 20.0, 15.0, 20.0)
PAPER_QD0 = (0.0, 0.0, -0.7, -0.2, -1.5, 0.2, -1.5)
#: actual start: the whole robot 3 cm below the desired start, at rest
PAPER_Q0 = (0.0, 0.0, -0.73, -0.2, -1.53, 0.2, -1.53)


def paper_scenario(
    *,
    t_final: float = 6.0,
    h: float = 0.01,
    newton: NewtonOptions | None = None,
    baumgarte: Baumgarte | None = None,
    params: AcroboterParameters | None = None,
    KP: Any = PAPER_KP,
    KD: Any = PAPER_KD,
    q0: Any = PAPER_Q0,
    qd0: Any = PAPER_QD0,
) -> Scenario:
    """The paper's simulation case (Sec. 4, Fig. 3), with optional overrides.

    Defaults: the paper's gains ``K_P = diag(150, 0, 10, 1, 3, 1, 3)``,
    ``K_D = diag(1000, 0.5, 10, 15, 20, 15, 20)``, Baumgarte ``alpha = 40``,
    ``beta = 60``, ``h = 0.01 s``, ``t_final = 6 s``, desired start
    ``q^d_0 = [0, 0, -0.7, -0.2, -1.5, 0.2, -1.5]``, ``y^d_0 = 0``, and the
    actual start 3 cm below it (``z2 = -0.73``, ``z3 = z4 = -1.53``) at rest.
    """
    params = AcroboterParameters() if params is None else params
    return Scenario(
        name="paper",
        model=build_model(params),
        reference=paper_reference(),
        KP=KP,
        KD=KD,
        h=h,
        t_final=t_final,
        q0=q0,
        qd0=qd0,
        newton=NewtonOptions() if newton is None else newton,
        baumgarte=Baumgarte() if baumgarte is None else baumgarte,
        parameters=params.to_dict(),
        phases=(0.0, 2.0, 4.0),
        plot_hints={"trace_point": "SU.O", "phase_times": [2.0, 3.0, 4.0], "ceiling_z": 0.0},
    )
