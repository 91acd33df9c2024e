r"""Scenario files: a closed-loop run described in TOML, validated at the boundary.

A scenario file holds everything :class:`~servoctc.scenario.Scenario` needs::

    name = "paper"
    h = 0.01                      # control and plant step, s
    t_final = 6.0                 # s, a whole number of steps
    phases = [0.0, 2.0, 4.0]      # boundaries of the summary's phases, s

    [model]
    name = "acroboter_planar"     # a built-in model: acroboter_planar, crane,
                                  # two_link_arm, cart_pole; or instead
    # file = "robot.toml"         # a model file (docs/models.md), relative to this file
    [model.parameters]            # overrides of the model's physical parameters (SI);
    m_su = 9.3                    # for a model file: entries of its [parameters]

    [gains]                       # K_P, K_D: a number, a diagonal (list or
    KP = { x1 = 150.0, ... }      # {coordinate = value}), a matrix (list of rows),
    KD = [1000.0, 0.5, ...]       # or file = "gains.toml" holding KP and KD

    [trajectory]                  # one profile p_k(t) per model output
    dz_SU = 0.0                                        # a number: constant
    x_CU = { kind = "ramp", t1 = 3.0, t2 = 4.0, start = 0.0, rise = 0.4 }
    # kinds: constant, ramp, quintic, blended_ramp, smoothstep, sum

    [initial_state]               # q0 (required), qdot0, qd0, yd0: lists or tables
    q0 = { x1 = 0.0, ... }

    [newton]                      # tol, max_iter, jacobian, fd_step
    [plant]                       # substeps, baumgarte = { alpha, beta }
    [input_limits]                # min_tension, max_abs/lower/upper = { input = N },
                                  # on_violation = "record" | "raise" (InputLimits)
    [plot_hints]                  # trace_point, phase_times, ceiling_z

Unknown keys are errors; so are wrong types, wrong vector lengths, non-finite
numbers and physically meaningless values. All problems of a file are reported
together, one line each, naming the key path, the value and what is expected
(:class:`ScenarioFileError`, a :class:`~servoctc._core.errors.ModelError` whose
``errors`` list holds the lines).

Overrides ``"key.path=value"`` (the CLI's ``--set``) change any field before
validation; the value is read as a TOML value (``0.02``, ``[1, 2]``, ``true``,
``"text"``) and, if that fails, taken as a bare string (``first_point``). List
entries are addressed as ``gains.KD[2]``.

Three functions are the seams where other backends plug in:

* :func:`build_model` -- the model of a ``[model]`` section (Python-built models
  :data:`BUILTIN_MODELS`, the built-in model files of :mod:`servoctc.models`, or a
  model file read by :func:`servoctc.model.file.read_model_file`);
* :func:`build_profile` -- one trajectory profile (registry :data:`PROFILE_KINDS`;
  add a kind with :func:`register_profile`);
* :func:`build_scenario` -- the :class:`Scenario` of a validated spec.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
import tomllib
import weakref
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .._core.errors import ModelError
from ..control.options import Baumgarte, NewtonOptions
from ..model.model import Model
from ..trajectories import (
    SMOOTHSTEP_MAX_ORDER,
    Profile,
    blended_ramp,
    constant,
    quintic,
    ramp,
    smoothstep,
)
from .scenario import Scenario

__all__ = [
    "BUILTIN_MODELS",
    "PROFILE_KINDS",
    "ScenarioFileError",
    "ScenarioSpec",
    "apply_overrides",
    "build_model",
    "build_profile",
    "build_scenario",
    "file_builtin_models",
    "load_scenario",
    "load_spec",
    "model_names",
    "paper_spec",
    "parse_override",
    "register_profile",
    "scenario_to_toml",
    "source_of",
]


class ScenarioFileError(ModelError):
    """One or more problems in a scenario (or sweep) file.

    ``errors`` holds one line per problem; ``str(exc)`` joins them with newlines.
    The CLI prints each line as ``servoctc: error: ...`` and exits with code 2.
    """

    def __init__(self, errors: Sequence[str]) -> None:
        self.errors = list(errors)
        super().__init__("\n".join(self.errors))


# -- error collection ------------------------------------------------------------------
Loc = tuple[str | int, ...]


def loc_text(loc: Iterable[str | int]) -> str:
    """``("gains", "KP", 2)`` -> ``"gains.KP[2]"``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class _Errors:
    """Collects problems as ``source: key.path = value is invalid; expected ...``."""

    def __init__(self, source: str) -> None:
        self.source, self.lines = source, []

    def add(self, loc: Loc, message: str, value: Any = ..., prefix: Loc = ()) -> None:
        where = loc_text((*prefix, *loc))
        if value is ...:
            self.lines.append(f"{self.source}: {where}: {message}")
        else:
            self.lines.append(f"{self.source}: {where} = {_short(value)} is invalid; {message}")

    def pydantic(self, exc: ValidationError, prefix: Loc = (), model: Any = None) -> None:
        """Record pydantic's errors in their order; a union fails once per member type,
        so errors at one key are merged into one line."""
        order: list[tuple[str, Any]] = []
        merged: dict[Loc, tuple[Any, list[str]]] = {}
        model_level: set[Loc] = set()
        for err in exc.errors(include_url=False):
            loc = tuple(p for p in err["loc"] if not _is_union_tag(p))
            kind, msg = err["type"], err["msg"]
            if kind == "extra_forbidden":
                allowed = _allowed_keys(model, loc[:-1])
                hint = f"; expected one of {', '.join(allowed)}" if allowed else ""
                order.append(("line", ((*prefix, *loc), f"unknown key{hint}")))
            elif kind == "missing":
                order.append(("line", ((*prefix, *loc), "missing; this key is required")))
            elif kind == "value_error":  # a model-level check: the message says it all
                model_level.add(loc)
                order.append(("line", ((*prefix, *loc), msg.removeprefix("Value error, "))))
            else:
                text = msg[0].lower() + msg[1:] if msg else kind
                text = _expectation(text.replace(" after validation", ""))
                if loc not in merged:
                    merged[loc] = (err.get("input"), [])
                    order.append(("merged", loc))
                if text not in merged[loc][1]:
                    merged[loc][1].append(text)
        for what, item in order:
            if what == "line":
                self.add(*item)
            elif item not in model_level:  # a table was given: its own check says more
                value, texts = merged[item]
                self.add(item, "expected " + " or ".join(texts), value, prefix)

    def raise_if_any(self) -> None:
        if self.lines:
            raise ScenarioFileError(self.lines)


def _is_union_tag(p: Any) -> bool:
    """pydantic puts the tried member type of a union into the location."""

    def spec_names(cls: type) -> set[str]:
        return {c.__name__ for c in cls.__subclasses__()}.union(
            *(spec_names(c) for c in cls.__subclasses__())
        )

    return isinstance(p, str) and (
        p in ("float", "int", "str", "bool")
        or p.startswith(("list[", "dict[", "function-", "constrained-", "literal["))
        or p in spec_names(_Strict)
    )


_WORDING = (
    (r"a valid dictionary or instance of \w+", "a table"),
    (r"a valid dictionary", "a table"),
    (r"a valid list", "a list"),
    (r"a valid number", "a number"),
    (r"a valid string", "a string"),
    (r"a valid integer", "an integer"),
    (r"a valid boolean", "true or false"),
    (r"list should have at least (\d+) items?, not (\d+)", r"at least \1 entries, got \2"),
    (r"list should have at most (\d+) items?, not (\d+)", r"at most \1 entries, got \2"),
)


def _expectation(text: str) -> str:
    """pydantic's 'input should be X' -> 'X', in the words of a TOML file."""
    for lead in ("input should be ", "value should be "):
        if text.startswith(lead):
            text = text[len(lead) :]
            break
    for pat, rep in _WORDING:
        text = re.sub(pat, rep, text)
    if text.startswith(("greater than", "less than")):
        return "a number " + text
    return text


def _allowed_keys(model: Any, loc: Loc) -> list[str]:
    """The keys a nested pydantic model accepts, found by walking ``loc``."""
    cls = model
    for part in loc:
        if not (isinstance(cls, type) and issubclass(cls, BaseModel)):
            return []
        field = cls.model_fields.get(str(part))
        if field is None:
            return []
        cls = field.annotation
    if isinstance(cls, type) and issubclass(cls, BaseModel):
        return list(cls.model_fields)
    return []


# -- pydantic schema ------------------------------------------------------------------
class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
#: a vector: a list in coordinate order or a table ``{coordinate = value}``
Vector = list[float] | dict[str, float]
#: a gain: a number, a diagonal (list or table) or a matrix (list of rows)
Gain = float | list[float] | list[list[float]] | dict[str, float]


class ModelSpec(_Strict):
    """``[model]``: a built-in model ``name`` (:func:`model_names`) or a model ``file``
    (relative to the scenario file), with ``parameters`` overriding the model's
    physical parameters (see :func:`build_model`)."""

    name: str | None = None
    file: str | None = None
    parameters: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _one_source(self) -> ModelSpec:
        if (self.name is None) == (self.file is None):
            raise ValueError("expected exactly one of 'name' (a built-in model) and 'file'")
        return self


class GainsSpec(_Strict):
    """``[gains]``: ``KP`` and ``KD``, or ``file`` naming a TOML file with them."""

    KP: Gain | None = None
    KD: Gain | None = None
    file: str | None = None

    @model_validator(mode="after")
    def _complete(self) -> GainsSpec:
        if self.file is not None and (self.KP is not None or self.KD is not None):
            raise ValueError("expected either 'file' or 'KP' and 'KD', not both")
        if self.file is None and (self.KP is None or self.KD is None):
            raise ValueError("expected both 'KP' and 'KD' (or 'file')")
        return self


class InitialStateSpec(_Strict):
    """``[initial_state]``: actual ``q0`` (m) and ``qdot0`` (m/s, default 0), desired
    start ``qd0`` (default ``q0``) and ``yd0`` (default 0)."""

    q0: Vector
    qdot0: Vector | None = None
    qd0: Vector | None = None
    yd0: Vector | None = None


class NewtonSpec(_Strict):
    """``[newton]``: see :class:`~servoctc.control.options.NewtonOptions`."""

    tol: Positive = 1e-10
    max_iter: Annotated[int, Field(ge=1)] = 20
    jacobian: Literal["exact", "finite-difference"] = "exact"
    fd_step: Positive = 1e-7


class BaumgarteSpec(_Strict):
    """``[plant.baumgarte]``: ``alpha``, ``beta`` in 1/s (paper: 40, 60)."""

    alpha: NonNegative = 40.0
    beta: NonNegative = 60.0


class PlantSpec(_Strict):
    """``[plant]``: RK4 ``substeps`` per control step and the Baumgarte parameters."""

    substeps: Annotated[int, Field(ge=1)] = 1
    baumgarte: BaumgarteSpec = Field(default_factory=BaumgarteSpec)


class InputLimitsSpec(_Strict):
    """``[input_limits]``: :class:`~servoctc.InputLimits` (N). Absent: no limits."""

    min_tension: float | None = 0.0
    max_abs: dict[str, Positive] = Field(default_factory=dict)
    lower: dict[str, float] = Field(default_factory=dict)
    upper: dict[str, float] = Field(default_factory=dict)
    on_violation: Literal["record", "raise"] = "record"


class PlotHintsSpec(_Strict):
    """``[plot_hints]``: optional figure hints (see :class:`Scenario`)."""

    trace_point: str | None = None
    phase_times: list[float] | None = None
    ceiling_z: float | None = None


class ScenarioSpec(_Strict):
    """A whole scenario file (validated; cross-checks against the model happen in
    :func:`build_scenario`)."""

    name: str = "scenario"
    model: ModelSpec
    gains: GainsSpec
    trajectory: dict[str, float | dict[str, Any]]
    initial_state: InitialStateSpec
    h: Positive
    t_final: Positive
    phases: list[float] = Field(default_factory=lambda: [0.0])
    newton: NewtonSpec = Field(default_factory=NewtonSpec)
    plant: PlantSpec = Field(default_factory=PlantSpec)
    input_limits: InputLimitsSpec | None = None
    plot_hints: PlotHintsSpec = Field(default_factory=PlotHintsSpec)


# -- built-in models --------------------------------------------------------------------
class AcroboterParametersSpec(_Strict):
    """Validated overrides of :class:`~servoctc.models.acroboter_planar.AcroboterParameters`
    (kg, m, kg m^2, m/s^2)."""

    m_cu: Positive = 20.0
    m_cc: Positive = 0.5
    m_su: Positive = 9.3
    L34: Positive = 0.4
    I_su: Positive = 0.4
    inertia_about: Literal["com", "first_point"] = "com"
    r_C: Annotated[list[float], Field(min_length=2, max_length=2)] = [0.2, 0.05]
    r_T: Annotated[list[float], Field(min_length=2, max_length=2)] = [0.2, -0.05]
    r_O: Annotated[list[float], Field(min_length=2, max_length=2)] = [0.2, 0.0]
    g: NonNegative = 9.81


def _acroboter(params: dict[str, Any]) -> tuple[Model, dict[str, Any]]:
    from ..models.acroboter_planar import INERTIAL_PARAMETERS, AcroboterParameters
    from ..models.acroboter_planar import build_model as build

    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}
    p = AcroboterParameters(**kw)
    # models that differ in inertia only share one geometry (Model.with_inertia)
    geo = json.dumps(
        {k: v for k, v in params.items() if k not in INERTIAL_PARAMETERS}, sort_keys=True
    )
    base = _GEOMETRY_CACHE.get(geo)
    model = build(p, like=base)
    if base is None:
        _GEOMETRY_CACHE[geo] = model
    return model, p.to_dict()


_GEOMETRY_CACHE: dict[str, Model] = {}


@dataclass(frozen=True)
class BuiltinModel:
    """A built-in model: its parameter schema and a builder ``params -> (Model, dict)``."""

    parameters: type[BaseModel]
    build: Callable[[dict[str, Any]], tuple[Model, dict[str, Any]]]


#: built-in models by name
BUILTIN_MODELS: dict[str, BuiltinModel] = {
    "acroboter_planar": BuiltinModel(AcroboterParametersSpec, _acroboter),
}

_MODEL_CACHE: dict[str, tuple[Model, dict[str, Any]]] = {}


def file_builtin_models() -> tuple[str, ...]:
    """The built-in model files :data:`BUILTIN_MODELS` does not build in Python (``crane``,
    ``two_link_arm``, ``cart_pole``): ``name = "crane"`` loads the file shipped in
    :mod:`servoctc.models` (:func:`servoctc.models.read_builtin`)."""
    from ..model.library import builtin_models

    return tuple(n for n in builtin_models() if n not in BUILTIN_MODELS)


def model_names() -> tuple[str, ...]:
    """Every name ``[model] name`` accepts: :data:`BUILTIN_MODELS`, then the built-in
    model files."""
    return (*BUILTIN_MODELS, *file_builtin_models())


def build_model(
    spec: ModelSpec, base_dir: Path | None = None, *, source: str = "scenario"
) -> tuple[Model, dict[str, Any]]:
    """The model of a ``[model]`` section and its resolved parameters.

    * ``name`` in :data:`BUILTIN_MODELS` (``acroboter_planar``): the Python
      constructor, with its parameter schema
      (:class:`AcroboterParametersSpec`: the masses, ``L34``, ``I_su``,
      ``inertia_about``, ``r_C``, ``r_T``, ``r_O``, ``g``). The shipped file
      ``acroboter_planar.toml`` describes the same model (a test checks M, Q_g, phi,
      H, g and their Jacobians agree) but fixes ``r_C``, ``r_T``, ``r_O`` and
      ``inertia_about``; load it with ``file = ...`` to edit the model itself.
    * any other built-in name (:func:`file_builtin_models`: ``crane``,
      ``two_link_arm``, ``cart_pole``): the model file shipped in
      :mod:`servoctc.models`;
    * ``file``: a model file (:mod:`servoctc.model.file`, ``docs/models.md``),
      relative to ``base_dir`` (the scenario file's folder).

    For a model file, ``parameters`` override entries of its ``[parameters]``
    table (each must be declared there and be a finite number); the resolved
    parameters are all of the file's, overrides applied.

    Models are cached per process by source and parameters (they are immutable), so
    that a sweep builds (and, with a compiled backend, compiles) each distinct
    model once per worker.
    """
    errs = _Errors(source)
    if spec.file is not None:
        path = Path(spec.file) if base_dir is None else base_dir / spec.file
        if not path.is_file():
            errs.add(
                ("model", "file"),
                f"expected a model file (TOML, see docs/models.md); {path} does not exist",
                spec.file,
            )
            errs.raise_if_any()
        return _file_model(path, spec, ("model", "file"), spec.file, errs)
    entry = BUILTIN_MODELS.get(str(spec.name))
    if entry is None:
        if spec.name in file_builtin_models():
            from ..model.library import builtin_model_path

            path = builtin_model_path(str(spec.name))
            label = f"the built-in model {spec.name!r}"
            return _file_model(path, spec, ("model", "name"), spec.name, errs, label)
        errs.add(
            ("model", "name"),
            f"expected one of {', '.join(map(repr, model_names()))} "
            '(or file = "<model file>.toml" instead of name)',
            spec.name,
        )
        errs.raise_if_any()
    assert entry is not None
    try:
        params = entry.parameters.model_validate(spec.parameters).model_dump()
    except ValidationError as exc:
        errs.pydantic(exc, ("model", "parameters"), entry.parameters)
        errs.raise_if_any()
    key = json.dumps([spec.name, params], sort_keys=True)
    if key not in _MODEL_CACHE:
        try:
            _MODEL_CACHE[key] = entry.build(params)
        except ModelError as exc:
            raise ScenarioFileError([f"{source}: model: {exc}"]) from None
    return _MODEL_CACHE[key]


def _file_model(
    path: Path, spec: ModelSpec, loc: Loc, value: Any, errs: _Errors, label: str = ""
) -> tuple[Model, dict[str, Any]]:
    """A model file with the ``[model.parameters]`` overrides checked against its
    ``[parameters]`` (names declared, values finite numbers) before it is built."""
    from ..model.file import read_model_file

    try:
        text = path.read_text(encoding="utf-8")
        declared = tomllib.loads(text).get("parameters", {})
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        text, declared = "", None  # read_model_file says what is wrong with the file
    overrides: dict[str, float] = {}
    if isinstance(declared, dict):
        known = ", ".join(declared) or "none (the file declares no [parameters])"
        for k, v in spec.parameters.items():
            if k not in declared:
                errs.add(
                    ("model", "parameters", k),
                    f"unknown parameter; expected one of {known} "
                    f"(the [parameters] of {label or path})",
                )
            elif isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                errs.add(("model", "parameters", k), "expected a finite number", v)
            else:
                overrides[k] = float(v)
        errs.raise_if_any()
    digest = hashlib.sha256(text.encode()).hexdigest()  # an edited file is another model
    key = json.dumps(["file", str(path.resolve()), digest, sorted(overrides.items())])
    if key not in _MODEL_CACHE:
        try:
            mf = read_model_file(path, overrides or None)
        except ModelError as exc:
            if overrides:
                errs.add(
                    ("model", "parameters"),
                    f"expected parameters giving a valid model; {exc}",
                    overrides,
                )
            else:
                errs.add(loc, f"expected a valid model file; {exc}", value)
            errs.raise_if_any()
        _MODEL_CACHE[key] = (mf.model, dict(mf.parameters))
    model, params = _MODEL_CACHE[key]
    return model, dict(params)


# -- trajectory profiles ------------------------------------------------------------------
@dataclass(frozen=True)
class ProfileKind:
    """A profile kind: its parameter schema (a pydantic model with a ``kind`` field)
    and a builder ``spec -> Profile``."""

    spec: type[BaseModel]
    build: Callable[[Any], Profile]


#: profile kinds by name; add one with :func:`register_profile`
PROFILE_KINDS: dict[str, ProfileKind] = {}
_PROFILE_CACHE: dict[str, Profile] = {}  # built profiles by their normalised table


def register_profile(kind: str, spec: type[BaseModel]) -> Callable:
    """Decorator registering ``build(spec) -> Profile`` for ``kind = "<kind>"`` tables.

    ``spec`` is a pydantic model (use ``extra="forbid"``) with a field
    ``kind: Literal["<kind>"]``; its other fields are the table's keys. Example
    (issue 4 adds its smooth profiles this way)::

        class QuinticSpec(ProfileSpecBase):
            kind: Literal["quintic"]
            t1: float
            t2: float

        @register_profile("quintic", QuinticSpec)
        def _quintic(s):
            return trajectories.quintic(s.t1, s.t2)
    """

    def deco(build: Callable[[Any], Profile]) -> Callable[[Any], Profile]:
        PROFILE_KINDS[kind] = ProfileKind(spec, build)
        _PROFILE_CACHE.clear()  # a kind may be registered anew
        return build

    return deco


class ProfileSpecBase(_Strict):
    """Base of the profile tables (strict, unknown keys rejected)."""


class ConstantSpec(ProfileSpecBase):
    """``{ kind = "constant", value = v }`` (or just the number ``v``)."""

    kind: Literal["constant"]
    value: float


class StepSpec(ProfileSpecBase):
    """The fields of the steps ``start + rise * w(t1, t2)``: ``start`` before ``t1``,
    ``start + rise`` from ``t2`` on. Give ``rise`` or ``end`` (then ``rise = end -
    start``, rounded in floating point)."""

    kind: str  # each kind narrows it to its Literal (declared first: messages list it first)
    t1: float
    t2: float
    start: float = 0.0
    rise: float | None = None
    end: float | None = None

    @model_validator(mode="after")
    def _check_step(self) -> StepSpec:
        if (self.rise is None) == (self.end is None):
            raise ValueError("expected exactly one of 'rise' and 'end'")
        if self.t2 <= self.t1:
            raise ValueError(f"expected t2 > t1, got t1={self.t1!r}, t2={self.t2!r}")
        return self


class RampSpec(StepSpec):
    """``start + rise * w(t1, t2)`` with the paper's ramp ``w`` (Fig. 2): a straight line
    from ``start`` at ``t1`` to ``start + rise`` at ``t2``."""

    kind: Literal["ramp"]


class QuinticSpec(StepSpec):
    """``start + rise * quintic(t1, t2)``: the minimum-jerk step (C2,
    :func:`~servoctc.trajectories.quintic`)."""

    kind: Literal["quintic"]


class BlendedRampSpec(StepSpec):
    """``start + rise * blended_ramp(t1, t2, blend)``: the ramp with its corners blended
    over ``blend`` s (C2, :func:`~servoctc.trajectories.blended_ramp`),
    ``0 < blend <= t2 - t1``."""

    kind: Literal["blended_ramp"]
    blend: Positive

    @model_validator(mode="after")
    def _check_blend(self) -> BlendedRampSpec:
        if self.blend > self.t2 - self.t1:
            raise ValueError(
                f"expected 0 < blend <= t2 - t1 = {self.t2 - self.t1:g}, got blend={self.blend!r}"
            )
        return self


class SmoothstepSpec(StepSpec):
    """``start + rise * smoothstep(t1, t2, order)``: the polynomial step whose first
    ``order`` derivatives vanish at both ends (C^order, degree ``2 order + 1``,
    :func:`~servoctc.trajectories.smoothstep`); ``order = 4`` for the crane."""

    kind: Literal["smoothstep"]
    order: Annotated[int, Field(ge=1, le=SMOOTHSTEP_MAX_ORDER)]


class SumSpec(ProfileSpecBase):
    """``{ kind = "sum", terms = [profile, ...] }``: the sum of profiles."""

    kind: Literal["sum"]
    terms: list[float | dict[str, Any]] = Field(min_length=1)


@register_profile("constant", ConstantSpec)
def _constant(s: ConstantSpec) -> Profile:
    return constant(s.value)


def _step(s: Any, w: Profile) -> Profile:
    """``start + rise * w`` of a step spec (``rise = end - start`` if ``end`` is given)."""
    rise = s.rise if s.rise is not None else float(s.end) - s.start
    # written as the paper writes eq. (13): 0.4 w, 0.8 - 0.2 w, -1.5 + 0.4 w
    body = (-rise) * w if rise < 0 else rise * w
    if s.start == 0.0:
        return -body if rise < 0 else body
    return s.start - body if rise < 0 else s.start + body


@register_profile("ramp", RampSpec)
def _ramp(s: RampSpec) -> Profile:
    return _step(s, ramp(s.t1, s.t2))


@register_profile("quintic", QuinticSpec)
def _quintic(s: QuinticSpec) -> Profile:
    return _step(s, quintic(s.t1, s.t2))


@register_profile("blended_ramp", BlendedRampSpec)
def _blended_ramp(s: BlendedRampSpec) -> Profile:
    return _step(s, blended_ramp(s.t1, s.t2, s.blend))


@register_profile("smoothstep", SmoothstepSpec)
def _smoothstep(s: SmoothstepSpec) -> Profile:
    return _step(s, smoothstep(s.t1, s.t2, order=s.order))


@register_profile("sum", SumSpec)
def _sum(s: SumSpec) -> Profile:
    out = build_profile(s.terms[0])
    for term in s.terms[1:]:
        out = out + build_profile(term)
    return out


def _validate_profile(raw: Any, loc: Loc, errs: _Errors) -> dict[str, Any] | None:
    """The normalised profile table (defaults filled in), or None after recording errors."""
    if isinstance(raw, bool) or not isinstance(raw, int | float | dict):
        errs.add(loc, "expected a number or a profile table { kind = ... }", raw)
        return None
    if not isinstance(raw, dict):
        if not math.isfinite(raw):
            errs.add(loc, "expected a finite number", raw)
            return None
        return {"kind": "constant", "value": float(raw)}
    kind = raw.get("kind")
    entry = PROFILE_KINDS.get(kind) if isinstance(kind, str) else None
    if entry is None:
        errs.add((*loc, "kind"), f"expected one of {', '.join(map(repr, PROFILE_KINDS))}", kind)
        return None
    try:
        spec = entry.spec.model_validate(raw)
    except ValidationError as exc:
        errs.pydantic(exc, loc, entry.spec)
        return None
    out = spec.model_dump(exclude_none=True)
    if "terms" in out:  # nested profiles
        terms = [_validate_profile(t, (*loc, "terms", k), errs) for k, t in enumerate(out["terms"])]
        if any(t is None for t in terms):
            return None
        out["terms"] = terms
    return out


def build_profile(raw: float | Mapping[str, Any]) -> Profile:
    """The :class:`~servoctc.trajectories.Profile` of one trajectory entry (a number or
    a ``{ kind = ... }`` table). Raises :class:`ScenarioFileError` for a bad table."""
    errs = _Errors("profile")
    norm = _validate_profile(dict(raw) if isinstance(raw, Mapping) else raw, (), errs)
    errs.raise_if_any()
    assert norm is not None
    # profiles are immutable: one per distinct table and process (a sweep builds each
    # case's reference from the same few tables)
    key = json.dumps(norm, sort_keys=True, default=str)
    hit = _PROFILE_CACHE.get(key)
    if hit is None:
        entry = PROFILE_KINDS[norm["kind"]]
        if len(_PROFILE_CACHE) > 4096:
            _PROFILE_CACHE.clear()
        hit = _PROFILE_CACHE[key] = entry.build(entry.spec.model_validate(norm))
    return hit


# -- overrides ------------------------------------------------------------------------------
_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_path(path: str) -> Loc:
    """``"gains.KD[2]"`` -> ``("gains", "KD", 2)``; raises ModelError if malformed."""
    text = path.strip()
    parts: list[str | int] = []
    pos = 0
    while pos < len(text):
        if text[pos] == "." and parts and pos + 1 < len(text):
            pos += 1
        m = _TOKEN.match(text, pos)
        if not m:
            break
        parts.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
        pos = m.end()
    if pos != len(text) or not parts or isinstance(parts[0], int):
        raise ModelError(
            f"key path {path!r} is invalid; expected names separated by dots, list entries "
            "as [index], e.g. 'gains.KD[2]' or 'model.parameters.m_su'"
        )
    return tuple(parts)


def parse_override(text: str) -> tuple[Loc, Any]:
    """``"h=0.02"`` -> ``(("h",), 0.02)``: the value is read as TOML, else a string."""
    if "=" not in text:
        raise ModelError(f"--set {text!r} is invalid; expected key.path=value, e.g. h=0.02")
    key, _, value = text.partition("=")
    value = value.strip()
    if not value:
        raise ModelError(f"--set {text!r} is invalid; expected a value after '='")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value
    return parse_path(key), parsed


def get_path(raw: Any, loc: Loc) -> Any:
    """The value at ``loc`` in a nested dict/list; raises KeyError/IndexError."""
    node = raw
    for part in loc:
        node = node[part]
    return node


def set_path(raw: dict[str, Any], loc: Loc, value: Any, *, what: str = "--set") -> None:
    """Set ``loc`` in the raw (nested dict) scenario, creating tables as needed."""
    node: Any = raw
    for k, part in enumerate(loc):
        last = k == len(loc) - 1
        here = loc_text(loc[:k]) if k else "the scenario"
        if isinstance(part, int):
            if not isinstance(node, list) or not -len(node) <= part < len(node):
                size = f"a list of {len(node)} entries" if isinstance(node, list) else "no list"
                raise ModelError(
                    f"{what} {loc_text(loc)}: index [{part}] is invalid; {here} is {size}"
                )
        elif not isinstance(node, dict):
            raise ModelError(
                f"{what} {loc_text(loc)}: {here} is {_short(node)}, not a table; "
                "expected a key path into tables (list entries as [index])"
            )
        if last:
            node[part] = copy.deepcopy(value)
        else:
            if isinstance(part, str) and part not in node:
                node[part] = {}
            node = node[part]


def apply_overrides(
    raw: Mapping[str, Any], overrides: Iterable[str | tuple[Loc | str, Any]]
) -> dict[str, Any]:
    """A deep copy of ``raw`` with overrides applied (strings ``"a.b=v"`` or pairs)."""
    out = copy.deepcopy(dict(raw))
    for ov in overrides:
        if isinstance(ov, str):
            loc, value = parse_override(ov)
        else:
            key, value = ov
            loc = parse_path(key) if isinstance(key, str) else tuple(key)
        set_path(out, loc, value)
    return out


# -- loading and building ------------------------------------------------------------------
def read_toml(path: str | Path, what: str = "scenario") -> dict[str, Any]:
    """A TOML file as a dict; syntax errors as one-line :class:`ScenarioFileError`."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioFileError([f"{path}: no such {what} file"])
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioFileError([f"{path}: not valid TOML: {exc}"]) from None
    except UnicodeDecodeError:
        raise ScenarioFileError([f"{path}: not a text (UTF-8) file"]) from None


def _limits(spec: InputLimitsSpec | None, model: Model, errs: _Errors) -> Any:
    """The :class:`~servoctc.simulation.limits.InputLimits` of ``[input_limits]``, its input names
    checked against the model (errors name the key)."""
    if spec is None:
        return None
    from ..simulation.limits import InputLimits

    for key in ("max_abs", "lower", "upper"):
        for name in getattr(spec, key):
            if name not in model.input_names:
                errs.add(
                    ("input_limits", key, name),
                    f"unknown input; the model's inputs are {list(model.input_names)}",
                )
    try:
        return InputLimits(**spec.model_dump())
    except ModelError as exc:
        errs.add(("input_limits",), str(exc))
        return None


def validate_spec(raw: Mapping[str, Any], source: str = "scenario") -> ScenarioSpec:
    """Validate a raw scenario dict; all problems at once as :class:`ScenarioFileError`."""
    errs = _Errors(source)
    try:
        spec = ScenarioSpec.model_validate(dict(raw))
    except ValidationError as exc:
        errs.pydantic(exc, (), ScenarioSpec)
        errs.raise_if_any()
    for out, prof in spec.trajectory.items():
        _validate_profile(prof, ("trajectory", out), errs)
    errs.raise_if_any()
    return spec


@dataclass(frozen=True)
class LoadedSpec:
    """A validated scenario spec with where it came from (for relative paths)."""

    spec: ScenarioSpec
    base_dir: Path | None
    source: str


def load_spec(
    path: str | Path | None, overrides: Iterable[str | tuple[Loc | str, Any]] = ()
) -> LoadedSpec:
    """Read, override and validate a scenario file (``None``: the paper scenario)."""
    if path is None:
        raw, base_dir, source = paper_spec(), None, "paper scenario"
    else:
        path = Path(path)
        raw, base_dir, source = read_toml(path), path.parent, str(path)
    raw = apply_overrides(raw, overrides)
    return LoadedSpec(validate_spec(raw, source), base_dir, source)


def _vector(value: Any, names: tuple[str, ...], loc: Loc, errs: _Errors) -> Any:
    if isinstance(value, dict):
        unknown = [k for k in value if k not in names]
        missing = [k for k in names if k not in value]
        if unknown or missing:
            parts = [f"unknown {unknown}"] if unknown else []
            parts += [f"missing {missing}"] if missing else []
            errs.add(
                loc, f"expected one entry per coordinate {list(names)} ({'; '.join(parts)})", value
            )
            return None
        return [float(value[k]) for k in names]
    if len(value) != len(names):
        errs.add(
            loc,
            f"expected {len(names)} numbers (one per coordinate {list(names)}), got {len(value)}",
            value,
        )
        return None
    return value


def _gain(value: Any, names: tuple[str, ...], loc: Loc, errs: _Errors) -> Any:
    from ..control.controller import gain_matrix

    n = len(names)
    if isinstance(value, dict):
        value = _vector(value, names, loc, errs)
        if value is None:
            return None
    try:
        return gain_matrix(value, n, loc_text(loc))
    except ModelError:
        shape = (
            np.shape(value)
            if not isinstance(value, list) or not value
            else ((len(value), *(len(r) for r in value[:1] if isinstance(r, list))))
        )
        errs.add(
            loc,
            f"expected a number, {n} numbers (diagonal), a {{coordinate = value}} table or "
            f"a {n}x{n} matrix; got shape {tuple(shape)}",
            value,
        )
        return None


def resolve_gains(
    loaded: LoadedSpec, coordinates: tuple[str, ...] | None = None
) -> tuple[Any, Any]:
    """``(KP, KD)`` as given in the file or read from the gains file.

    A gains file is either a table of ``KP`` and ``KD`` in any of the scenario's forms,
    or a file written by ``servoctc tune`` (a ``[gains]`` table with ``coordinates``, the
    matrices and ``[provenance]``; :func:`servoctc.analysis.tuning.read_gains`), whose matrices are
    reordered to ``coordinates``."""
    g = loaded.spec.gains
    if g.file is None:
        return g.KP, g.KD
    path = Path(g.file) if loaded.base_dir is None else loaded.base_dir / g.file
    if not path.is_file():
        raise ScenarioFileError(
            [
                f"{loaded.source}: gains.file = {g.file!r} is invalid; expected a TOML file "
                f"with KP and KD ({path} does not exist)"
            ]
        )
    raw = read_toml(path, "gains")
    if "gains" in raw:  # a tuned gains file (servoctc tune)
        from ..analysis.tuning import read_gains

        gs = read_gains(path)
        if coordinates is None:
            return gs.KP, gs.KD
        if set(gs.coordinates) != set(coordinates):
            raise ScenarioFileError(
                [
                    f"{loaded.source}: gains.file = {g.file!r} is invalid; its gains are for "
                    f"coordinates {list(gs.coordinates)}, the model has {list(coordinates)}"
                ]
            )
        idx = [gs.coordinates.index(c) for c in coordinates]
        return gs.KP[np.ix_(idx, idx)], gs.KD[np.ix_(idx, idx)]
    errs = _Errors(str(path))
    try:
        gf = GainsSpec.model_validate(raw)
    except ValidationError as exc:
        errs.pydantic(exc, (), GainsSpec)
        errs.raise_if_any()
    if gf.file is not None:
        errs.add(("file",), "expected KP and KD; a gains file cannot name another", gf.file)
        errs.raise_if_any()
    return gf.KP, gf.KD


_SOURCES: weakref.WeakKeyDictionary[Scenario, LoadedSpec] = weakref.WeakKeyDictionary()


def build_scenario(loaded: LoadedSpec) -> Scenario:
    """The :class:`Scenario` of a validated spec: checks the spec against the model
    (coordinates, outputs, vector lengths, gain shapes) and reports every problem."""
    spec, source = loaded.spec, loaded.source
    model, parameters = build_model(spec.model, loaded.base_dir, source=source)
    errs = _Errors(source)
    coords, outputs = model.coordinates, model.output_names
    # trajectory: exactly one profile per output
    missing = [o for o in outputs if o not in spec.trajectory]
    unknown = [o for o in spec.trajectory if o not in outputs]
    for o in unknown:
        errs.add(("trajectory", o), f"unknown output; the model's outputs are {list(outputs)}")
    if missing:
        errs.add(
            ("trajectory",), f"no profile for output(s) {missing}; one per output {list(outputs)}"
        )
    profiles = {}
    for o in outputs:
        if o in spec.trajectory:
            try:
                profiles[o] = build_profile(spec.trajectory[o])
            except ModelError as exc:
                errs.add(("trajectory", o), str(exc).removeprefix("profile: "))
    try:
        KP, KD = resolve_gains(loaded, coords)
    except ScenarioFileError as exc:
        errs.lines += exc.errors
        KP = KD = None
    if KP is not None:
        KP = _gain(KP, coords, ("gains", "KP"), errs)
        KD = _gain(KD, coords, ("gains", "KD"), errs)
    st = spec.initial_state
    state = {}
    for key in ("q0", "qdot0", "qd0", "yd0"):
        val = getattr(st, key)
        state[key] = None if val is None else _vector(val, coords, ("initial_state", key), errs)
    if spec.phases != sorted(set(spec.phases)) or not spec.phases:
        errs.add(("phases",), "expected increasing phase boundaries, s", spec.phases)
    errs.raise_if_any()
    from ..trajectories import Reference

    hints = spec.plot_hints.model_dump(exclude_none=True)
    limits = _limits(spec.input_limits, model, errs)
    errs.raise_if_any()
    try:
        scenario = Scenario(
            name=spec.name,
            model=model,
            reference=Reference(profiles),
            KP=KP,
            KD=KD,
            h=spec.h,
            t_final=spec.t_final,
            q0=state["q0"],
            qd0=state["qd0"],
            qdot0=state["qdot0"],
            yd0=state["yd0"],
            newton=NewtonOptions(**spec.newton.model_dump()),
            baumgarte=Baumgarte(**spec.plant.baumgarte.model_dump()),
            substeps=spec.plant.substeps,
            phases=tuple(spec.phases),
            parameters=parameters,
            plot_hints=hints,
            limits=limits,
        )
        # the same check simulate() makes, reported now and naming the file's key
        model.check_state(scenario.q0, scenario.qdot0, tol=1e-8, label="initial_state q0")
    except ModelError as exc:
        raise ScenarioFileError([f"{source}: {exc}"]) from None
    _SOURCES[scenario] = LoadedSpec(_resolved(loaded, parameters, KP, KD), loaded.base_dir, source)
    return scenario


def _resolved(loaded: LoadedSpec, parameters: dict, KP: np.ndarray, KD: np.ndarray) -> ScenarioSpec:
    """The spec with the gains file read in and the model parameters filled in."""
    from ..control.controller import describe_gains

    spec = loaded.spec
    model = spec.model.model_copy(update={"parameters": dict(parameters)})
    if model.file is not None and loaded.base_dir is not None:
        model = model.model_copy(update={"file": str((loaded.base_dir / model.file).resolve())})
    gains = spec.gains
    if gains.file is not None:
        d = describe_gains(KP, KD, tuple(f"c{k}" for k in range(KP.shape[0])))
        gains = GainsSpec(KP=d["KP"], KD=d["KD"])
    return spec.model_copy(update={"model": model, "gains": gains})


def load_scenario(
    path: str | Path | None, overrides: Iterable[str | tuple[Loc | str, Any]] = ()
) -> Scenario:
    """The :class:`Scenario` of a scenario file (``None``: the built-in paper scenario),
    with ``--set``-style overrides. Raises :class:`ScenarioFileError` listing every
    problem."""
    return build_scenario(load_spec(path, overrides))


def source_of(scenario: Scenario) -> ScenarioSpec | None:
    """The resolved spec a scenario was built from by :func:`build_scenario` (None for
    a scenario built in code, or one changed by ``replace``)."""
    loaded = _SOURCES.get(scenario)
    return None if loaded is None else loaded.spec


def spec_to_dict(spec: ScenarioSpec) -> dict[str, Any]:
    """The spec as plain data (TOML-ready: no None values)."""
    d = spec.model_dump(mode="json", exclude_none=True)
    d["trajectory"] = {
        k: v["value"] if v.get("kind") == "constant" and len(v) == 2 else v
        for k, v in (
            (o, _validate_profile(p, (), _Errors("")) or p) for o, p in spec.trajectory.items()
        )
    }
    return d


def scenario_to_toml(scenario: Scenario | ScenarioSpec) -> str:
    """The fully resolved scenario as TOML text that :func:`load_scenario` reads back
    into the same scenario. Raises ModelError for a scenario not built from a spec."""
    import tomli_w

    spec = scenario if isinstance(scenario, ScenarioSpec) else source_of(scenario)
    if spec is None:
        raise ModelError(
            "scenario_to_toml: this scenario was not built from a scenario file; build it "
            "with servoctc.scenario.files.load_scenario"
        )
    head = "# fully resolved servoctc scenario: servoctc run THIS_FILE reproduces the run\n"
    return head + tomli_w.dumps(spec_to_dict(spec))


# -- the paper scenario as a spec ----------------------------------------------------------
def paper_spec() -> dict[str, Any]:
    """The paper's scenario (Sec. 4, Fig. 3) as a raw scenario dict; identical to
    ``scenarios/paper.toml`` and to :func:`~servoctc.models.acroboter_planar.paper_scenario`."""
    from ..models.acroboter_planar import (
        COORDINATES,
        PAPER_KD,
        PAPER_KP,
        PAPER_Q0,
        PAPER_QD0,
        AcroboterParameters,
    )

    def table(v: Sequence[float]) -> dict[str, float]:
        return dict(zip(COORDINATES, map(float, v), strict=True))

    params = {f.name: getattr(AcroboterParameters(), f.name) for f in fields(AcroboterParameters)}
    params = {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()}
    return {
        "name": "paper",
        "h": 0.01,
        "t_final": 6.0,
        "phases": [0.0, 2.0, 4.0],
        "model": {"name": "acroboter_planar", "parameters": params},
        "gains": {"KP": table(PAPER_KP), "KD": table(PAPER_KD)},
        "trajectory": {
            "x_CU": {"kind": "ramp", "t1": 3.0, "t2": 4.0, "start": 0.0, "rise": 0.4},
            "h_CC": {"kind": "ramp", "t1": 2.0, "t2": 4.0, "start": 0.8, "rise": -0.2},
            "x_SU": {"kind": "ramp", "t1": 2.0, "t2": 4.0, "start": 0.0, "rise": 0.2},
            "z_SU": {"kind": "ramp", "t1": 2.0, "t2": 4.0, "start": -1.5, "rise": 0.4},
            "dz_SU": 0.0,
        },
        "initial_state": {"q0": table(PAPER_Q0), "qd0": table(PAPER_QD0)},
        "newton": {"tol": 1e-10, "max_iter": 20, "jacobian": "exact", "fd_step": 1e-7},
        "plant": {"substeps": 1, "baumgarte": {"alpha": 40.0, "beta": 60.0}},
        "plot_hints": {"trace_point": "SU.O", "phase_times": [2.0, 3.0, 4.0], "ceiling_z": 0.0},
    }
