r"""The planar ACROBOTER of Zelei & Stepan (paper Sec. 4, Fig. 1 right) as a model.

The model is defined once, by the built-in model file ``acroboter_planar.toml`` next to
this module; :class:`AcroboterParameters` takes its defaults from that file and
:func:`build_model` builds the file with the parameters substituted.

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

import copy
import functools
import itertools
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Annotated, Any, Literal

from pydantic import Field

from ..._core.errors import ConfigError, ModelError
from ...elements import Gravity, PointMass, RigidBody2D
from ..file import model_file_from_dict
from ..model import Model
from . import builtin_model_path

__all__ = [
    "COORDINATES",
    "INERTIAL_PARAMETERS",
    "INPUTS",
    "OUTPUTS",
    "AcroboterParameters",
    "build_lumped_cable_model",
    "build_model",
    "definition",
    "lumped_cable_definition",
]

NAME = "acroboter_planar"
#: the rigid body whose frame ``r_C``, ``r_T``, ``r_O`` and ``inertia_about`` refer to
BODY = "SU"


@functools.cache
def _file() -> dict[str, Any]:
    return tomllib.loads(builtin_model_path(NAME).read_text(encoding="utf-8"))


def definition() -> dict[str, Any]:
    """The model file ``acroboter_planar.toml`` as a dict (a fresh copy)."""
    return copy.deepcopy(_file())


_PARAMS, _BODY = _file()["parameters"], _file()["bodies"][BODY]
COORDINATES: tuple[str, ...] = tuple(_file()["model"]["coordinates"])
INPUTS: tuple[str, ...] = tuple(_file()["actuators"])
OUTPUTS: tuple[str, ...] = tuple(_file()["outputs"])

#: the constraints of the parameters (the scenario files' schema is derived from them)
Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


@dataclass(frozen=True, slots=True)
class AcroboterParameters:
    """Physical parameters of the planar ACROBOTER (SI units). The defaults are the
    paper's, as written in ``acroboter_planar.toml``: its ``[parameters]`` and the
    swinging unit's ``com``, ``local_points`` T and O and ``inertia_about``."""

    m_cu: Positive = _PARAMS["m_cu"]
    m_cc: Positive = _PARAMS["m_cc"]
    m_su: Positive = _PARAMS["m_su"]
    L34: Positive = _PARAMS["L34"]
    I_su: Positive = _PARAMS["I_su"]
    inertia_about: Literal["com", "first_point"] = _BODY["inertia_about"]
    r_C: tuple[float, float] = tuple(_BODY["com"])
    r_T: tuple[float, float] = tuple(_BODY["local_points"]["T"])
    r_O: tuple[float, float] = tuple(_BODY["local_points"]["O"])
    g: NonNegative = _PARAMS["g"]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["r_C"], d["r_T"], d["r_O"] = list(self.r_C), list(self.r_T), list(self.r_O)
        return d


def _numbers(p: AcroboterParameters) -> dict[str, float]:
    """The values of the file's ``[parameters]`` (``m_cu`` ... ``g``) in ``p``."""
    return {k: getattr(p, k) for k in _PARAMS}


def model_definition(p: AcroboterParameters) -> dict[str, Any]:
    """The model file as a dict with the swinging unit's entries of ``p`` (``r_C``,
    ``r_T``, ``r_O``, ``inertia_about``) written in; its ``[parameters]`` stay the
    file's (:func:`build_model` passes those of ``p`` as overrides)."""
    data = definition()
    body = data["bodies"][BODY]
    body["com"] = list(p.r_C)
    body["inertia_about"] = p.inertia_about
    body["local_points"].update(T=list(p.r_T), O=list(p.r_O))
    return data


def _referenced(kind: str, key: str) -> list[str]:
    return [t[key] for t in _file().get(kind, {}).values() if isinstance(t[key], str)]


#: the inertial parameters (Model.with_inertia changes them without a rebuild): those the
#: file's masses and moments of inertia name, and ``inertia_about``
INERTIAL_PARAMETERS: tuple[str, ...] = (
    *_referenced("point_masses", "mass"),
    *_referenced("bodies", "mass"),
    *_referenced("bodies", "inertia"),
    "inertia_about",
)


def _inertial_elements(data: Mapping[str, Any], numbers: Mapping[str, float]) -> tuple:
    """The point masses and rigid bodies of a model-file dict, parameter names replaced by
    ``numbers``, without building a Model (the tables' keys are the classes' arguments)."""

    def num(x: Any) -> float:
        return float(numbers[x]) if isinstance(x, str) else float(x)

    def vec(xs: Any) -> tuple[float, ...]:
        return tuple(num(x) for x in xs)

    out: list[Any] = [
        PointMass(nm, t["point"], num(t["mass"])) for nm, t in data.get("point_masses", {}).items()
    ]
    for nm, t in data.get("bodies", {}).items():
        kw = dict(t)
        kw.update({key: num(kw[key]) for key in ("length", "mass", "inertia")})
        kw["com"] = vec(kw["com"])
        kw["local_points"] = {k: vec(v) for k, v in kw.get("local_points", {}).items()}
        out.append(RigidBody2D(nm, **kw))
    return tuple(out)


def build_model(params: AcroboterParameters | None = None, *, like: Model | None = None) -> Model:
    """The planar ACROBOTER model of the paper: ``acroboter_planar.toml`` with ``params``.

    ``like``: a model built by this function with the same geometric parameters (``L34``,
    ``r_C``, ``r_T``, ``r_O``, ``g``); the new model then shares its symbolic functions
    (:meth:`Model.with_inertia`) and is built about a thousand times faster.
    """
    p = AcroboterParameters() if params is None else params
    if not isinstance(p, AcroboterParameters):
        raise ConfigError(f"build_model: params must be AcroboterParameters, got {p!r}")
    data, numbers = model_definition(p), _numbers(p)
    if like is not None:
        if like.gravity.describe() != Gravity(p.g).describe():
            raise ModelError("build_model: like= has another gravity; build a new model")
        return like.with_inertia(_inertial_elements(data, numbers))
    source = str(builtin_model_path(NAME))
    return model_file_from_dict(data, numbers, source=source).model


def lumped_cable_definition(segments: int, mass_per_length: float = 0.1) -> dict[str, Any]:
    r"""The model file of the planar ACROBOTER whose main cable has mass: ``segments``
    segments, ``segments - 1`` point masses between the climbing unit and the connector.

    The paper's cable (``segments = 1``) is massless. Here the lower ``segments - 1``
    segments are rigid distances of equal length sharing the lower half of the cable's
    starting length (0.35 m of 0.7 m), and the top segment P1 - M1 is the wound cable
    whose tension is still ``F_1`` (its length changes as the climbing unit winds)::

        P1 =====  F_1 (winch, length varies)
         |
         o M1     point masses m = mass_per_length * 0.35 m / (segments - 1), kg
         |        rigid distances, 0.35 m / (segments - 1) each
         o M2
         :
         o P2     cable connector

    The cable's own mass sits in the point masses; the model is otherwise the paper's
    (same inputs, outputs and parameters). ``mass_per_length`` in kg/m.
    """
    segments = int(segments)
    if segments < 1:
        raise ConfigError(f"lumped_cable_definition: segments={segments!r}; expected >= 1")
    if not mass_per_length > 0:
        raise ConfigError(
            f"lumped_cable_definition: mass_per_length={mass_per_length!r}; expected > 0"
        )
    data = definition()
    if segments == 1:
        return data
    pose = data["reference_pose"]
    z_top, z_cc = 0.0, float(pose["z2"])
    lower = 0.5 * (z_top - z_cc)  # the rigid part: the lower half of the starting length
    k = segments - 1
    length, mass = lower / k, mass_per_length * lower / k
    coords = data["model"]["coordinates"]
    chain = [f"M{i}" for i in range(1, k + 1)] + ["P2"]
    for i in range(1, k + 1):
        x, z = f"xm{i}", f"zm{i}"
        coords.extend([x, z])
        data["points"][f"M{i}"] = [x, z]
        data["point_masses"][f"CM{i}"] = {"point": f"M{i}", "mass": mass}
        pose[x], pose[z] = float(pose["x2"]), z_cc + lower - (i - 1) * length
    data.setdefault("constraints", {})
    for a, b in itertools.pairwise(chain):
        data["constraints"][f"cable_{a}_{b}"] = {
            "type": "distance",
            "first": a,
            "second": b,
            "length": length,
        }
    data["actuators"]["F_1"]["b"] = "M1"
    data["model"]["name"] = f"acroboter_planar_cable{segments}"
    return data


def build_lumped_cable_model(segments: int, mass_per_length: float = 0.1) -> Model:
    """The model of :func:`lumped_cable_definition` (the paper's for ``segments = 1``)."""
    source = f"{builtin_model_path(NAME)} (lumped cable, {segments} segments)"
    return model_file_from_dict(
        lumped_cable_definition(segments, mass_per_length), None, source=source
    ).model
