r"""Models as data: a declarative TOML model format, validated and built into a Model.

A model file describes the elements of :mod:`servoctc.elements` by name; this
module only validates it (pydantic, unknown keys rejected) and builds the
:class:`~servoctc.Model` from the existing element classes, so a file and
the equivalent Python constructor give the same symbolic model. The format is
documented with a full example in ``docs/models.md``; in short::

    [model]                          # required
    name = "pendulum_on_a_drive"
    coordinates = ["x", "z"]         # descriptor coordinates q, m, in order
    axes = ["x", "z"]                # optional, the vertical plane (z up) by default
    description = "..."              # optional

    [parameters]                     # optional named numbers; any numeric field may
    m = 1.5                          # name one instead of giving a number, and
    L = 1.0                          # load_model(..., parameters={"m": 2}) overrides it

    [gravity]                        # optional, default g = 9.81 m/s^2 along -z
    g = 9.81

    [points]                         # name = one component per axis: a coordinate
    A = [0.0, 0.0]                   # name, a number (m) or a parameter name
    P = ["x", "z"]

    [point_masses.bob]               # PointMass
    point = "P"
    mass = "m"

    [bodies.SU]                      # RigidBody2D (adds its constraint "SU.length")
    first = "P3"
    second = "P4"
    length = 0.4
    mass = 9.3
    com = [0.2, 0.05]
    inertia = 0.4
    inertia_about = "com"            # or "first_point"; required
    zbar_side = "right"              # or "left" (default)
    local_points = { T = [0.2, -0.05] }   # referred to as "SU.T"; "SU.C" is the CoG

    [spatial_bodies.SU]              # RigidBody3D (axes x, y, z; adds "SU.rigid", 6 rows)
    points = ["A1", "A2", "A3"]      # three declared points (the basic points)
    vector = ["e3x", "e3y", "e3z"]   # the coordinates of a body-fixed unit vector
    points_local = [[0.2, 0, 0], [-0.1, 0.1732, 0], [-0.1, -0.1732, 0]]
    vector_local = [0, 0, 1]
    mass = 9.3
    com = [0, 0, -0.05]              # local frame, m
    inertia = [0.4, 0.4, 0.7]        # about the CoG, local axes: 3 moments or a 3 x 3 tensor
    local_points = { O = [0, 0, 0] }

    [constraints.rod]                # geometric constraints
    type = "distance"
    first = "A"
    second = "P"
    length = "L"

    [actuators.F]                    # the inputs u, in file order
    type = "linear_drive"            # also "cable" (a, b) and "thruster"
    coordinate = "x"                 #   (body, point, direction: 2 or 3 local components)

    [outputs.x]                      # the servo-constraint outputs g(q), in file order
    type = "coordinate"              # also "component" (point, axis), "difference"
    coordinate = "x"                 #   (first, second, axis), "linear" (terms, offset)
                                     #   and "angle" (first, second); spatial: "axis_component"
                                     #   (body, direction, axis) and "yaw" (body)
    [forces.spring]                  # force elements Q_f(q, qdot), optional
    type = "spring_damper"           # a, b, stiffness, rest_length, damping (default 0)
    a = "A"                          # also "coordinate_force": coordinate, stiffness,
    b = "P"                          #   damping, force, rest (each default 0)
    stiffness = 100.0
    rest_length = 1.0

    [coordinate_inertias.rotor]      # CoordinateInertia: M[k, k] += inertia, optional
    coordinate = "x"
    inertia = 0.1

    [winches.hoist]                  # Winch: drum angle coordinate, rope a -> b of
    drum = "beta"                    #   length radius * beta (constraint "hoist.rope"),
    a = "C"                          #   drum inertia; its torque is a linear_drive on
    b = "L"                          #   the drum coordinate
    radius = 0.1
    inertia = 0.1

    [reference_pose]                 # optional: a pose q (one number per coordinate)
    x = 0.0                          #   used by `servoctc model show`
    z = -1.0

Element names are the table keys. Points are referred to by name, body points
as ``"<body>.<local point>"`` and a body's centre of mass as ``"<body>.C"``.
Every error names the file, the key path, the value and what was expected
(:class:`~servoctc._core.errors.ModelError`).
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any, Literal

import casadi as ca
import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictFloat,
    StrictInt,
    StrictStr,
    ValidationError,
)

from .._core import tomlsafe as _toml
from .._core.errors import ModelError
from ..elements import (
    BodyAxisComponent,
    BodyYaw,
    Cable,
    CoordinateForce,
    CoordinateInertia,
    FunctionOutput,
    Gravity,
    LinearDrive,
    LinearOutput,
    Point,
    PointMass,
    RigidBody2D,
    RigidBody3D,
    RigidDistance,
    SpringDamper,
    Thruster,
    Winch,
)
from .model import Model

__all__ = [
    "ModelFile",
    "load_model",
    "model_file_from_dict",
    "model_from_dict",
    "read_model_file",
]

# -- schema (pydantic v2): shapes and types; references are checked afterwards -------------

Number = StrictFloat | StrictInt | StrictStr  # a number, or the name of a [parameters] entry
Real = StrictFloat | StrictInt


#: the names a model file may give (model, coordinates, parameters, points, bodies, ...)
IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=False, frozen=True)


class _Header(_Strict):
    name: str = Field(min_length=1)
    coordinates: list[str] = Field(min_length=1)
    axes: list[str] = Field(default_factory=lambda: ["x", "z"], min_length=1)
    description: str = ""


class _Gravity(_Strict):
    g: Number = 9.81
    axis: str = "z"


class _PointMass(_Strict):
    point: str
    mass: Number


class _Body(_Strict):
    first: str
    second: str
    length: Number
    mass: Number
    com: list[Number]
    inertia: Number
    inertia_about: Literal["com", "first_point"]
    zbar_side: Literal["left", "right"] = "left"
    local_points: dict[str, list[Number]] = Field(default_factory=dict)


class _Body3D(_Strict):
    points: list[str] = Field(min_length=3, max_length=3)
    vector: list[str] = Field(min_length=3, max_length=3)
    points_local: list[list[Number]] = Field(min_length=3, max_length=3)
    vector_local: list[Number]
    mass: Number
    com: list[Number]
    inertia: list[Number] | list[list[Number]]
    local_points: dict[str, list[Number]] = Field(default_factory=dict)


class _Distance(_Strict):
    type: Literal["distance"]
    first: str
    second: str
    length: Number


class _SpringDamper(_Strict):
    type: Literal["spring_damper"]
    a: str
    b: str
    stiffness: Number
    rest_length: Number
    damping: Number = 0.0


class _CoordinateForce(_Strict):
    type: Literal["coordinate_force"]
    coordinate: str
    stiffness: Number = 0.0
    damping: Number = 0.0
    force: Number = 0.0
    rest: Number = 0.0


class _CoordinateInertia(_Strict):
    coordinate: str
    inertia: Number


class _Winch(_Strict):
    drum: str
    a: str
    b: str
    radius: Number
    inertia: Number


class _LinearDrive(_Strict):
    type: Literal["linear_drive"]
    coordinate: str


class _Cable(_Strict):
    type: Literal["cable"]
    a: str
    b: str


class _Thruster(_Strict):
    type: Literal["thruster"]
    body: str
    point: str
    direction: list[Number] = Field(default_factory=lambda: [1.0, 0.0])


class _OutCoordinate(_Strict):
    type: Literal["coordinate"]
    coordinate: str


class _OutComponent(_Strict):
    type: Literal["component"]
    point: str
    axis: str


class _OutDifference(_Strict):
    type: Literal["difference"]
    first: str
    second: str
    axis: str


class _OutLinear(_Strict):
    type: Literal["linear"]
    terms: dict[str, Number] = Field(min_length=1)
    offset: Number = 0.0


class _OutAngle(_Strict):
    type: Literal["angle"]
    first: str
    second: str


class _OutAxisComponent(_Strict):
    type: Literal["axis_component"]
    body: str
    direction: list[Number]
    axis: str


class _OutYaw(_Strict):
    type: Literal["yaw"]
    body: str


_Force = Annotated[_SpringDamper | _CoordinateForce, Field(discriminator="type")]
_Actuator = Annotated[_LinearDrive | _Cable | _Thruster, Field(discriminator="type")]
_Output = Annotated[
    _OutCoordinate
    | _OutComponent
    | _OutDifference
    | _OutLinear
    | _OutAngle
    | _OutAxisComponent
    | _OutYaw,
    Field(discriminator="type"),
]


class _File(_Strict):
    model: _Header
    parameters: dict[str, Real] = Field(default_factory=dict)
    gravity: _Gravity = Field(default_factory=_Gravity)
    points: dict[str, list[Number]] = Field(default_factory=dict)
    point_masses: dict[str, _PointMass] = Field(default_factory=dict)
    bodies: dict[str, _Body] = Field(default_factory=dict)
    spatial_bodies: dict[str, _Body3D] = Field(default_factory=dict)
    constraints: dict[str, Annotated[_Distance, Field(discriminator="type")]] = Field(
        default_factory=dict
    )
    actuators: dict[str, _Actuator] = Field(default_factory=dict)
    outputs: dict[str, _Output] = Field(default_factory=dict)
    forces: dict[str, _Force] = Field(default_factory=dict)
    coordinate_inertias: dict[str, _CoordinateInertia] = Field(default_factory=dict)
    winches: dict[str, _Winch] = Field(default_factory=dict)
    reference_pose: dict[str, Real] | None = None


# -- the loaded file ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ModelFile:
    """A model read from a file (or a dict), with what the file says besides the model.

    Attributes
    ----------
    model : Model
        The assembled model.
    parameters : mapping of str to float
        The resolved ``[parameters]`` (file values with the overrides applied).
    reference_pose : numpy.ndarray or None
        The ``[reference_pose]`` as a coordinate vector (m); ``None`` if the file gives
        none. Without parameter overrides it is checked against the geometric
        constraints (within 1e-9); with overrides it is the file's pose unchanged and
        may violate them (``servoctc model show`` reports ``phi`` there).
    description : str
        ``model.description``.
    source : str
        The file path, or ``"<dict>"``.
    """

    model: Model
    parameters: Mapping[str, float] = field(default_factory=dict)
    reference_pose: np.ndarray | None = None
    description: str = ""
    source: str = "<dict>"

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))
        if self.reference_pose is not None:
            pose = np.array(self.reference_pose, dtype=float)
            pose.setflags(write=False)
            object.__setattr__(self, "reference_pose", pose)


def read_model_file(path: str | Path, parameters: Mapping[str, float] | None = None) -> ModelFile:
    """Read, validate and build a TOML model file.

    Parameters
    ----------
    path : str or Path
        The ``.toml`` file.
    parameters : mapping, optional
        Overrides of the file's ``[parameters]`` (each key must be declared there).

    Raises
    ------
    ModelError
        For a missing or unreadable file, invalid TOML, or any invalid entry; the
        message names the file, the key path, the value and what was expected.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelError(f"model file {str(p)!r} does not exist") from None
    except IsADirectoryError:
        raise ModelError(f"model file {str(p)!r} is a folder; expected a TOML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"model file {str(p)!r} cannot be read: {exc}") from None
    try:
        data = _toml.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"model file {str(p)!r} is not valid TOML: {exc}") from None
    return model_file_from_dict(data, parameters, source=str(p))


def load_model(path: str | Path, parameters: Mapping[str, float] | None = None) -> Model:
    """The :class:`~servoctc.Model` of a TOML model file (see :func:`read_model_file`)."""
    return read_model_file(path, parameters).model


def model_from_dict(
    data: Mapping[str, Any], parameters: Mapping[str, float] | None = None
) -> Model:
    """The :class:`~servoctc.Model` of a model description already parsed into a dict
    (the same layout as the TOML file)."""
    return model_file_from_dict(data, parameters).model


def model_file_from_dict(
    data: Mapping[str, Any],
    parameters: Mapping[str, float] | None = None,
    *,
    source: str = "<dict>",
) -> ModelFile:
    """Validate a model description (the TOML layout as a dict) and build it."""
    if not isinstance(data, Mapping):
        raise ModelError(f"{source}: expected a table of model sections, got {type(data).__name__}")
    try:
        spec = _File.model_validate(dict(data))
    except ValidationError as exc:
        raise ModelError(f"{source}: {_pydantic_message(exc)}") from None
    return _Builder(spec, source, parameters).build()


def _clean_loc(err: Any) -> tuple[list[str], bool]:
    """The key path of a pydantic error without the labels pydantic inserts: the
    discriminator tag after an element name (``actuators.T.cable.a``) and the member type
    of a number-or-parameter union at the end (``bodies.rod.mass.float``)."""
    loc = [str(x) for x in err["loc"]]
    if len(loc) >= 3 and loc[0] in _TAGGED and loc[2] in _TAGGED[loc[0]]:
        del loc[2]
    union = False
    if loc and loc[-1] in _NUMBER_MEMBERS and err["type"] in _MEMBER_ERRORS:
        loc.pop()
        union = True
    return loc, union


def _pydantic_message(exc: ValidationError) -> str:
    """The first validation error as one line: key path, value, expectation."""
    errs = exc.errors()
    err = errs[0]
    loc, union = _clean_loc(err)
    where = ".".join(loc) or "(top level)"
    kind = err["type"]
    if union:
        numbers_only = loc[0] in ("parameters", "reference_pose")
        expected = "a number" if numbers_only else "a number or the name of a parameter"
        msg = f"{where}={err['input']!r} is invalid; expected {expected}"
    elif kind == "extra_forbidden":
        msg = f"{where}: unknown key; remove it or check its spelling"
    elif kind == "missing":
        msg = f"{where}: required key is missing"
    elif kind == "union_tag_invalid":
        tags = err.get("ctx", {}).get("expected_tags", "")
        msg = f"{where}.type={err['input'].get('type')!r} is invalid; expected one of {tags}"
    elif kind == "union_tag_not_found":
        msg = f"{where}: key 'type' is missing; expected one of {_tags_for(loc)}"
    else:
        msg = f"{where}={err['input']!r} is invalid; {err['msg'][:1].lower()}{err['msg'][1:]}"
    # one problem per key path (a union reports one error per member)
    n_more = len({tuple(_clean_loc(e)[0]) for e in errs}) - 1
    more = f" (and {n_more} more problem(s))" if n_more > 0 else ""
    return msg + more


_NUMBER_MEMBERS = {"float", "int", "str"}
_MEMBER_ERRORS = {"float_type", "int_type", "string_type", "finite_number"}
_TAGGED = {
    "constraints": {"distance"},
    "actuators": {"linear_drive", "cable", "thruster"},
    "outputs": {
        "coordinate",
        "component",
        "difference",
        "linear",
        "angle",
        "axis_component",
        "yaw",
    },
    "forces": {"spring_damper", "coordinate_force"},
}


def _tags_for(loc: list[str]) -> str:
    section = loc[0] if loc else ""
    return {
        "actuators": "'linear_drive', 'cable', 'thruster'",
        "outputs": "'coordinate', 'component', 'difference', 'linear', 'angle', "
        "'axis_component', 'yaw'",
        "constraints": "'distance'",
        "forces": "'spring_damper', 'coordinate_force'",
    }.get(section, "")


# -- references, parameters and the elements -------------------------------------------


class _Builder:
    """Resolves parameters and references, then builds the elements and the Model."""

    def __init__(self, spec: _File, source: str, overrides: Mapping[str, float] | None) -> None:
        self.spec = spec
        self.source = source
        hdr = spec.model
        self.coords = list(hdr.coordinates)
        self.axes = list(hdr.axes)
        self.params = {k: float(v) for k, v in spec.parameters.items()}
        for k, v in self.params.items():
            if not math.isfinite(v):
                raise self.fail(f"parameters.{k}", f"{v!r} is invalid; expected a finite number")
        self._check_overrides(overrides)
        self.overridden = bool(overrides)
        self.points = dict(spec.points)
        self.bodies: dict[str, Any] = {**spec.bodies, **spec.spatial_bodies}

    def fail(self, key: str, message: str) -> ModelError:
        return ModelError(f"{self.source}: {key}: {message}")

    # -- names -------------------------------------------------------------------------
    def _check_overrides(self, overrides: Mapping[str, float] | None) -> None:
        if overrides is None:
            return
        if not isinstance(overrides, Mapping):
            raise ModelError(
                f"{self.source}: parameters={overrides!r} is invalid; expected a mapping "
                "name -> number"
            )
        for k, val in overrides.items():
            if k not in self.params:
                known = ", ".join(sorted(self.params)) or "none"
                raise ModelError(
                    f"{self.source}: parameter override {k!r} is not declared in [parameters] "
                    f"(declared: {known})"
                )
            if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
                raise ModelError(
                    f"{self.source}: parameter override {k}={val!r} is invalid; expected a "
                    "finite number"
                )
            self.params[k] = float(val)

    def ident(self, where: str, name: str) -> str:
        """``name`` must be an identifier: names reach generated C code and file names."""
        if not IDENTIFIER.fullmatch(name):
            raise self.fail(
                where,
                f"name {name!r} is invalid; expected an identifier (a letter or '_', then "
                "letters, digits or '_'): names reach the generated C code",
            )
        return name

    def _check_names(self) -> None:
        seen: dict[str, str] = {}

        def claim(name: str, where: str) -> None:
            self.ident(where, name)
            if name in seen:
                raise self.fail(
                    where,
                    f"duplicate name {name!r} (already used in {seen[name]}); names of "
                    "coordinates, parameters, points, point masses and bodies must be unique",
                )
            seen[name] = where

        self.ident("model.name", self.spec.model.name)
        for k, c in enumerate(self.coords):
            claim(c, f"model.coordinates[{k}]")
        for nm in self.params:
            claim(nm, f"parameters.{nm}")
        for key, sec in (("points", self.points), ("point_masses", self.spec.point_masses)):
            for nm in sec:
                claim(nm, f"{key}.{nm}")
        for nm in self.bodies:
            sec = "spatial_bodies" if nm in self.spec.spatial_bodies else "bodies"
            claim(nm, f"{sec}.{nm}")
        for key in ("coordinate_inertias", "winches"):
            for nm in getattr(self.spec, key):
                claim(nm, f"{key}.{nm}")
        for key in ("actuators", "outputs", "constraints", "forces"):
            for nm in getattr(self.spec, key):
                self.ident(f"{key}.{nm}", nm)
        for k, a in enumerate(self.axes):
            self.ident(f"model.axes[{k}]", a)
            if a in self.axes[:k]:
                raise self.fail(f"model.axes[{k}]", f"duplicate axis {a!r}")

    # -- values ------------------------------------------------------------------------
    def num(self, key: str, value: Number) -> float:
        if isinstance(value, str):
            if value not in self.params:
                known = ", ".join(sorted(self.params)) or "none declared"
                raise self.fail(
                    key,
                    f"{value!r} is neither a number nor a parameter; [parameters]: {known}",
                )
            return self.params[value]
        if not math.isfinite(value):
            raise self.fail(key, f"{value!r} is invalid; expected a finite number")
        return float(value)

    def positive(self, key: str, value: Number, what: str = "a number > 0") -> float:
        x = self.num(key, value)
        if x <= 0:
            shown = f"{value!r}" + (f" = {x:g}" if isinstance(value, str) else "")
            raise self.fail(key, f"{shown} is invalid; expected {what}")
        return x

    def vector(self, key: str, value: list[Number], length: int) -> tuple[float, ...]:
        if len(value) != length:
            raise self.fail(key, f"{value!r} has {len(value)} entries; expected {length} numbers")
        return tuple(self.num(f"{key}[{k}]", x) for k, x in enumerate(value))

    # -- references --------------------------------------------------------------------
    def coordinate(self, key: str, name: str) -> str:
        if name not in self.coords:
            raise self.fail(
                key, f"{name!r} is not a coordinate; the model's coordinates are {self.coords}"
            )
        return name

    def point_ref(self, key: str, ref: str, *, top_level: bool = False) -> str:
        """A point reference: a declared point, or ``<body>.<local point>`` / ``<body>.C``."""
        if ref in self.points:
            return ref
        body, _, local = ref.partition(".")
        if not top_level and local and body in self.bodies:
            known = {"C", *self.bodies[body].local_points}
            if local in known:
                return ref
            raise self.fail(
                key,
                f"{ref!r}: body {body!r} has no local point {local!r}; its points are "
                f"{sorted(known)} (declare it in bodies.{body}.local_points)",
            )
        names = sorted(self.points)
        if not top_level:
            names += [f"{b}.{p}" for b, sp in self.bodies.items() for p in ("C", *sp.local_points)]
        hint = "declare it under [points]" if "." not in ref else "check the body name"
        raise self.fail(
            key,
            f"point {ref!r} is used but never defined ({hint}); defined points: "
            f"{', '.join(names) or 'none'}",
        )

    def axis(self, key: str, axis: str) -> str:
        if axis not in self.axes:
            raise self.fail(key, f"{axis!r} is not an axis; expected one of {self.axes}")
        return axis

    def quantity(self, key: str, ref: str) -> str:
        """A scalar quantity of a linear output: a coordinate or ``<point>.<axis>``."""
        if ref in self.coords:
            return ref
        point, _, axis = ref.rpartition(".")
        if point and axis in self.axes:
            self.point_ref(key, point)
            return ref
        raise self.fail(
            key,
            f"{ref!r} is neither a coordinate ({', '.join(self.coords)}) nor "
            f"'<point>.<axis>' with axis in {self.axes}",
        )

    # -- elements ----------------------------------------------------------------------
    def build(self) -> ModelFile:
        self._check_names()
        spec = self.spec
        points = []
        for nm, comps in self.points.items():
            key = f"points.{nm}"
            if len(comps) != len(self.axes):
                raise self.fail(
                    key,
                    f"{comps!r} has {len(comps)} components; expected {len(self.axes)} "
                    f"(one per axis {self.axes})",
                )
            out: list[str | float] = []
            for k, c in enumerate(comps):
                if isinstance(c, str) and c in self.coords:
                    out.append(c)
                elif isinstance(c, str) and c not in self.params:
                    raise self.fail(
                        f"{key}[{k}]",
                        f"{c!r} is neither a coordinate ({', '.join(self.coords)}) nor a "
                        "parameter nor a number",
                    )
                else:
                    out.append(self.num(f"{key}[{k}]", c))
            points.append(Point(nm, tuple(out)))

        inertial: list[Any] = []
        for nm, pm in spec.point_masses.items():
            key = f"point_masses.{nm}"
            pt = self.point_ref(f"{key}.point", pm.point, top_level=True)
            mass = self.positive(f"{key}.mass", pm.mass, "a mass > 0 (kg)")
            inertial.append(PointMass(nm, pt, mass))
        for nm, b in self.bodies.items():
            inertial.append(self._body3d(nm, b) if isinstance(b, _Body3D) else self._body(nm, b))
        inertial += self._coordinate_inertias_and_winches()
        forces = [self._force(nm, f) for nm, f in spec.forces.items()]

        constraints = []
        for nm, c in spec.constraints.items():
            key = f"constraints.{nm}"
            a = self.point_ref(f"{key}.first", c.first)
            bb = self.point_ref(f"{key}.second", c.second)
            if a == bb:
                raise self.fail(key, f"first = second = {a!r}; expected two distinct points")
            length = self.positive(f"{key}.length", c.length, "a length > 0 (m)")
            constraints.append(RigidDistance(a, bb, length, name=nm))

        actuators = [self._actuator(nm, a) for nm, a in spec.actuators.items()]
        outputs = [self._output(nm, o) for nm, o in spec.outputs.items()]

        g = spec.gravity
        gval = self.num("gravity.g", g.g)
        if gval < 0:
            raise self.fail("gravity.g", f"{g.g!r} is invalid; expected >= 0 (it acts along -axis)")
        gravity = Gravity(gval, self.axis("gravity.axis", g.axis))

        try:
            model = Model(
                name=spec.model.name,
                coordinates=tuple(self.coords),
                points=tuple(points),
                bodies=tuple(inertial),
                constraints=tuple(constraints),
                actuators=tuple(actuators),
                outputs=tuple(outputs),
                gravity=gravity,
                axes=tuple(self.axes),
                **({"forces": tuple(forces)} if forces else {}),
            )
        except ModelError as exc:
            raise ModelError(f"{self.source}: {exc}") from None
        pose = self._pose(model)
        return ModelFile(model, self.params, pose, spec.model.description, self.source)

    def _body(self, nm: str, b: _Body) -> RigidBody2D:
        key = f"bodies.{nm}"
        if len(self.axes) != 2:
            raise self.fail(key, f"a planar rigid body needs two axes, the model has {self.axes}")
        first = self.point_ref(f"{key}.first", b.first, top_level=True)
        second = self.point_ref(f"{key}.second", b.second, top_level=True)
        if first == second:
            raise self.fail(
                key,
                f"first = second = {first!r}: a zero-length base; a body needs two distinct "
                "basic points",
            )
        length = self.positive(f"{key}.length", b.length, "a base length > 0 (m)")
        mass = self.positive(f"{key}.mass", b.mass, "a mass > 0 (kg)")
        inertia = self.positive(f"{key}.inertia", b.inertia, "a moment of inertia > 0 (kg m^2)")
        com = self.vector(f"{key}.com", b.com, 2)
        local = {}
        for pn, val in b.local_points.items():
            pk = f"{key}.local_points.{pn}"
            if pn == "C":
                raise self.fail(pk, "the name 'C' is reserved for the centre of mass")
            self.ident(pk, pn)
            local[pn] = self.vector(pk, val, 2)
        try:
            return RigidBody2D(
                nm,
                first,
                second,
                length=length,
                mass=mass,
                com=com,
                inertia=inertia,
                inertia_about=b.inertia_about,
                zbar_side=b.zbar_side,
                local_points=local,
            )
        except ModelError as exc:
            raise self.fail(key, str(exc)) from None

    def _body3d(self, nm: str, b: _Body3D) -> RigidBody3D:
        key = f"spatial_bodies.{nm}"
        if self.axes != ["x", "y", "z"]:
            raise self.fail(
                key, f"a spatial rigid body needs axes ['x', 'y', 'z'], the model has {self.axes}"
            )
        pts = tuple(
            self.point_ref(f"{key}.points[{k}]", p, top_level=True) for k, p in enumerate(b.points)
        )
        if len(set(pts)) != 3:
            raise self.fail(f"{key}.points", f"{list(pts)} repeats a point; expected three")
        vec = tuple(self.coordinate(f"{key}.vector[{k}]", c) for k, c in enumerate(b.vector))
        if len(set(vec)) != 3:
            raise self.fail(f"{key}.vector", f"{list(vec)} repeats a coordinate; expected three")
        local_pts = tuple(
            self.vector(f"{key}.points_local[{k}]", p, 3) for k, p in enumerate(b.points_local)
        )
        mass = self.positive(f"{key}.mass", b.mass, "a mass > 0 (kg)")
        com = self.vector(f"{key}.com", b.com, 3)
        ub = self.vector(f"{key}.vector_local", b.vector_local, 3)
        if b.inertia and isinstance(b.inertia[0], list):
            if len(b.inertia) != 3:
                raise self.fail(
                    f"{key}.inertia", f"{b.inertia!r} has {len(b.inertia)} rows; expected 3"
                )
            inertia: Any = tuple(
                self.vector(f"{key}.inertia[{k}]", row, 3) for k, row in enumerate(b.inertia)
            )
        else:
            inertia = self.vector(f"{key}.inertia", b.inertia, 3)
        local = {}
        for pn, val in b.local_points.items():
            pk = f"{key}.local_points.{pn}"
            if pn == "C":
                raise self.fail(pk, "the name 'C' is reserved for the centre of mass")
            if "." in pn or not pn.strip():
                raise self.fail(pk, "local point names must be non-empty and contain no '.'")
            local[pn] = self.vector(pk, val, 3)
        try:
            return RigidBody3D(
                nm,
                pts,  # type: ignore[arg-type]
                vec,  # type: ignore[arg-type]
                local_pts,
                ub,  # type: ignore[arg-type]
                mass,
                com,  # type: ignore[arg-type]
                inertia,
                local_points=local,
            )
        except ModelError as exc:
            raise self.fail(key, str(exc)) from None

    def _coordinate_inertias_and_winches(self) -> list[Any]:
        out: list[Any] = []
        for nm, ci in self.spec.coordinate_inertias.items():
            key = f"coordinate_inertias.{nm}"
            c = self.coordinate(f"{key}.coordinate", ci.coordinate)
            J = self.positive(f"{key}.inertia", ci.inertia, "an inertia > 0 (kg m^2 or kg)")
            out.append(CoordinateInertia(nm, c, J))
        for nm, w in self.spec.winches.items():
            key = f"winches.{nm}"
            drum = self.coordinate(f"{key}.drum", w.drum)
            a = self.point_ref(f"{key}.a", w.a)
            b = self.point_ref(f"{key}.b", w.b)
            if a == b:
                raise self.fail(key, f"a = b = {a!r}: a rope between the same point")
            r = self.positive(f"{key}.radius", w.radius, "a drum radius > 0 (m)")
            J = self.positive(f"{key}.inertia", w.inertia, "a drum inertia > 0 (kg m^2)")
            out.append(Winch(nm, drum, a, b, radius=r, inertia=J))
        return out

    def nonnegative(self, key: str, value: Number, what: str) -> float:
        x = self.num(key, value)
        if x < 0:
            shown = f"{value!r}" + (f" = {x:g}" if isinstance(value, str) else "")
            raise self.fail(key, f"{shown} is invalid; expected {what}")
        return x

    def _force(self, nm: str, f: Any) -> Any:
        key = f"forces.{nm}"
        if isinstance(f, _SpringDamper):
            a = self.point_ref(f"{key}.a", f.a)
            b = self.point_ref(f"{key}.b", f.b)
            if a == b:
                raise self.fail(key, f"a = b = {a!r}: a spring between the same point")
            return SpringDamper(
                nm,
                a,
                b,
                stiffness=self.nonnegative(
                    f"{key}.stiffness", f.stiffness, "a stiffness >= 0 (N/m)"
                ),
                rest_length=self.positive(f"{key}.rest_length", f.rest_length, "a length > 0 (m)"),
                damping=self.nonnegative(f"{key}.damping", f.damping, "a damping >= 0 (N s/m)"),
            )
        return CoordinateForce(
            nm,
            self.coordinate(f"{key}.coordinate", f.coordinate),
            stiffness=self.nonnegative(f"{key}.stiffness", f.stiffness, "a stiffness >= 0"),
            damping=self.nonnegative(f"{key}.damping", f.damping, "a damping >= 0"),
            force=self.num(f"{key}.force", f.force),
            rest=self.num(f"{key}.rest", f.rest),
        )

    def _actuator(self, nm: str, a: Any) -> Any:
        key = f"actuators.{nm}"
        if isinstance(a, _LinearDrive):
            return LinearDrive(self.coordinate(f"{key}.coordinate", a.coordinate), name=nm)
        if isinstance(a, _Cable):
            pa = self.point_ref(f"{key}.a", a.a)
            pb = self.point_ref(f"{key}.b", a.b)
            if pa == pb:
                raise self.fail(
                    key, f"a = b = {pa!r}: a cable between the same point; expected two points"
                )
            return Cable(pa, pb, name=nm)
        # thruster
        if a.body not in self.bodies:
            raise self.fail(
                f"{key}.body",
                f"{a.body!r} is not a rigid body; bodies: {sorted(self.bodies) or 'none'}",
            )
        locals_ = self.bodies[a.body].local_points
        if a.point not in locals_:
            raise self.fail(
                f"{key}.point",
                f"{a.point!r} is not a local point of body {a.body!r} (its local points: "
                f"{sorted(locals_) or 'none'}); declare it in bodies.{a.body}.local_points",
            )
        dim = 3 if a.body in self.spec.spatial_bodies else 2
        d = self.vector(f"{key}.direction", a.direction, dim)
        if not any(d):
            raise self.fail(f"{key}.direction", f"{d} is invalid; expected a non-zero direction")
        return Thruster(a.body, a.point, d, name=nm)

    def _output(self, nm: str, o: Any) -> Any:
        key = f"outputs.{nm}"
        if isinstance(o, _OutCoordinate):
            return LinearOutput(nm, {self.coordinate(f"{key}.coordinate", o.coordinate): 1.0})
        if isinstance(o, _OutComponent):
            pt = self.point_ref(f"{key}.point", o.point)
            return LinearOutput(nm, {f"{pt}.{self.axis(f'{key}.axis', o.axis)}": 1.0})
        if isinstance(o, _OutDifference):
            a = self.point_ref(f"{key}.first", o.first)
            b = self.point_ref(f"{key}.second", o.second)
            ax = self.axis(f"{key}.axis", o.axis)
            if a == b:
                raise self.fail(key, f"first = second = {a!r}; the difference is identically 0")
            return LinearOutput(nm, {f"{a}.{ax}": 1.0, f"{b}.{ax}": -1.0})
        if isinstance(o, _OutLinear):
            terms = {
                self.quantity(f"{key}.terms.{q}", q): self.num(f"{key}.terms.{q}", c)
                for q, c in o.terms.items()
            }
            return LinearOutput(nm, terms, offset=self.num(f"{key}.offset", o.offset))
        if isinstance(o, _OutAxisComponent | _OutYaw):
            if o.body not in self.bodies:
                raise self.fail(
                    f"{key}.body",
                    f"{o.body!r} is not a rigid body; bodies: {sorted(self.bodies) or 'none'}",
                )
            if isinstance(o, _OutYaw):
                if o.body not in self.spec.spatial_bodies:
                    raise self.fail(f"{key}.body", f"{o.body!r}: a yaw needs a spatial body")
                return BodyYaw(nm, o.body)
            dim = 3 if o.body in self.spec.spatial_bodies else 2
            d = self.vector(f"{key}.direction", o.direction, dim)
            if not any(d):
                raise self.fail(f"{key}.direction", f"{d} is invalid; expected a direction")
            return BodyAxisComponent(nm, o.body, d, self.axis(f"{key}.axis", o.axis))
        # angle of the line first -> second from the first axis, rad
        if len(self.axes) != 2:
            raise self.fail(key, "an angle output needs a planar model (two axes)")
        a = self.point_ref(f"{key}.first", o.first)
        b = self.point_ref(f"{key}.second", o.second)
        if a == b:
            raise self.fail(key, f"first = second = {a!r}; the angle is undefined")
        return FunctionOutput(
            nm,
            _LineAngle(a, b),
            f"angle of {a} -> {b} from the {self.axes[0]} axis (atan2)",
            unit="rad",
        )

    def _pose(self, model: Model) -> np.ndarray | None:
        pose = self.spec.reference_pose
        if pose is None:
            return None
        for k in pose:
            if k not in self.coords:
                raise self.fail(
                    f"reference_pose.{k}",
                    f"{k!r} is not a coordinate; the model's coordinates are {self.coords}",
                )
        missing = [c for c in self.coords if c not in pose]
        if missing:
            raise self.fail("reference_pose", f"no value for coordinate(s) {missing}")
        q = np.array([pose[c] for c in self.coords], dtype=float)
        if not np.all(np.isfinite(q)):
            raise self.fail("reference_pose", f"values must be finite, got {dict(pose)}")
        if not self.overridden:
            # the file as written must be consistent; overrides may move a pose written
            # for the file's own parameters off the constraints (not checked then)
            try:
                model.check_state(q, tol=1e-9, label="reference_pose")
            except ModelError as exc:
                raise ModelError(f"{self.source}: {exc}") from None
        return q


@dataclass(frozen=True)
class _LineAngle:
    """``atan2`` of the line ``first -> second`` (rad), for an ``angle`` output."""

    first: str
    second: str

    def __call__(self, kin: Any) -> ca.SX:
        d = kin.position(self.second) - kin.position(self.first)
        return ca.atan2(d[1], d[0])
