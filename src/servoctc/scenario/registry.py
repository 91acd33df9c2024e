"""The registries a scenario file names things from: built-in models and profile kinds.

* :data:`BUILTIN_MODELS` -- the models built in Python from a parameter dataclass
  (``acroboter_planar``: :class:`~servoctc.model.library.acroboter_planar.AcroboterParameters`),
  each with the schema of its ``[model.parameters]``; the other built-in names are the
  model files of :mod:`servoctc.model.library` (:func:`file_builtin_models`).
  :func:`build_model` turns a ``[model]`` section into a model.
* :data:`PROFILE_KINDS` -- the ``kind = ...`` trajectory profiles; add one with
  :func:`register_profile`. :func:`build_profile` turns a table into a profile.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, Field, ValidationError, create_model

from .._core import tomlsafe as _toml
from .._core.errors import ConfigError, ModelError
from ..model.file import read_model_file
from ..model.library import builtin_model_path, builtin_models
from ..model.library.acroboter_planar import INERTIAL_PARAMETERS, AcroboterParameters
from ..model.library.acroboter_planar import build_model as build_acroboter
from ..model.library.acroboter_planar import definition as acroboter_definition
from ..model.model import Model
from ..trajectories import Profile, blended_ramp, constant, quintic, ramp, smoothstep
from .errors import ErrorCollector, Loc, ScenarioFileError
from .spec import (
    BlendedRampSpec,
    ConstantSpec,
    ModelSpec,
    QuinticSpec,
    RampSpec,
    SmoothstepSpec,
    StepSpec,
    StrictSpec,
    SumSpec,
)
from .table_profile import TableSpec, table_profile

__all__ = [
    "BUILTIN_MODELS",
    "PROFILE_KINDS",
    "AcroboterParametersSpec",
    "BuiltinModel",
    "ProfileKind",
    "build_model",
    "build_profile",
    "file_builtin_models",
    "inertia_variant",
    "inertial_fields",
    "model_names",
    "parameter_schema",
    "register_profile",
    "step_profile",
    "validate_profile",
]


# -- built-in models ----------------------------------------------------------------------
def parameter_schema(cls: type, name: str) -> type[BaseModel]:
    """The strict pydantic schema of a parameter dataclass: its fields in order, with their
    defaults and the constraints their ``Annotated`` types carry; a ``tuple`` field becomes
    a list of that length (TOML has no tuples)."""
    hints = typing.get_type_hints(cls, include_extras=True)
    fields: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        tp, default = hints[f.name], f.default
        if typing.get_origin(tp) is tuple:
            args = typing.get_args(tp)
            tp = Annotated[list[args[0]], Field(min_length=len(args), max_length=len(args))]
            default = list(default)
        fields[f.name] = (tp, default)
    doc = f"Validated overrides of :class:`{cls.__module__}.{cls.__qualname__}` (SI units)."
    return create_model(name, __base__=StrictSpec, __doc__=doc, __module__=__name__, **fields)


#: ``[model.parameters]`` of ``name = "acroboter_planar"``: the fields of AcroboterParameters
AcroboterParametersSpec = parameter_schema(AcroboterParameters, "AcroboterParametersSpec")


def _acroboter(params: dict[str, Any], like: Model | None) -> tuple[Model, dict[str, Any]]:
    p = AcroboterParameters(
        **{k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}
    )
    return build_acroboter(p, like=like), p.to_dict()


@dataclass(frozen=True)
class BuiltinModel:
    """A built-in model: its parameter schema and a builder ``(params, like) -> (Model,
    dict)``. ``inertial`` names the parameters that change the masses and inertia only:
    the builder then gets ``like``, a model of the same geometry already built (or None),
    to share its symbolic functions (``Model.with_inertia``)."""

    parameters: type[BaseModel]
    build: Callable[[dict[str, Any], Model | None], tuple[Model, dict[str, Any]]]
    inertial: tuple[str, ...] = ()
    #: the model file as a dict (parameter names where the file has them), for
    #: :func:`inertia_variant`
    definition: Callable[[], Mapping[str, Any]] | None = None


#: built-in models by name
BUILTIN_MODELS: dict[str, BuiltinModel] = {
    "acroboter_planar": BuiltinModel(
        AcroboterParametersSpec, _acroboter, INERTIAL_PARAMETERS, acroboter_definition
    ),
}

#: built models by source and parameters (models are immutable)
_MODEL_CACHE: dict[str, tuple[Model, dict[str, Any]]] = {}
#: one built model per geometry of a registered model: models that differ in inertia only
#: share it (Model.with_inertia)
_GEOMETRY_CACHE: dict[str, Model] = {}


def file_builtin_models() -> tuple[str, ...]:
    """The built-in model files :data:`BUILTIN_MODELS` does not build in Python (``crane``,
    ``two_link_arm``, ``cart_pole``): ``name = "crane"`` loads the file shipped in
    :mod:`servoctc.model.library` (:func:`servoctc.model.library.read_builtin`)."""
    return tuple(n for n in builtin_models() if n not in BUILTIN_MODELS)


def model_names() -> tuple[str, ...]:
    """Every name ``[model] name`` accepts: :data:`BUILTIN_MODELS`, then the built-in
    model files."""
    return (*BUILTIN_MODELS, *file_builtin_models())


def build_model(
    spec: ModelSpec, base_dir: Path | None = None, *, source: str = "scenario", cache: bool = True
) -> tuple[Model, dict[str, Any]]:
    """The model of a ``[model]`` section and its resolved parameters.

    * ``name`` in :data:`BUILTIN_MODELS` (``acroboter_planar``): the Python builder with
      its parameter schema (:data:`AcroboterParametersSpec`, the fields of
      :class:`~servoctc.model.library.acroboter_planar.AcroboterParameters`: the masses,
      ``L34``, ``I_su``, ``inertia_about``, ``r_C``, ``r_T``, ``r_O``, ``g``). It builds
      the shipped file ``acroboter_planar.toml`` with the swinging unit's points and
      ``inertia_about`` written in; load that file with ``file = ...`` (or a copy of it)
      to edit the model itself.
    * any other built-in name (:func:`file_builtin_models`: ``crane``,
      ``two_link_arm``, ``cart_pole``): the model file shipped in
      :mod:`servoctc.model.library`;
    * ``file``: a model file (:mod:`servoctc.model.file`, ``docs/models.md``),
      relative to ``base_dir`` (the scenario file's folder).

    For a model file, ``parameters`` override entries of its ``[parameters]``
    table (each must be declared there and be a finite number); the resolved
    parameters are all of the file's, overrides applied.

    Models are cached per process by source and parameters (they are immutable), so
    that a sweep builds (and, with a compiled backend, compiles) each distinct
    model once per worker; ``cache=False`` builds a new model (of a new geometry) and
    does not remember it.
    """
    errs = ErrorCollector(source)
    if spec.file is not None:
        path = Path(spec.file) if base_dir is None else base_dir / spec.file
        if not path.is_file():
            errs.add(
                ("model", "file"),
                f"expected a model file (TOML, see docs/models.md); {path} "
                + ("is a folder" if path.is_dir() else "does not exist"),
                spec.file,
            )
            errs.raise_if_any()
        return _file_model(path, spec, ("model", "file"), spec.file, errs, cache=cache)
    name = str(spec.name)
    if name in BUILTIN_MODELS:
        return _registered_model(name, spec.parameters, errs, cache)
    if name in file_builtin_models():
        path, label = builtin_model_path(name), f"the built-in model {name!r}"
        return _file_model(path, spec, ("model", "name"), name, errs, label, cache=cache)
    errs.add(
        ("model", "name"),
        f"expected one of {', '.join(map(repr, model_names()))} "
        '(or file = "<model file>.toml" instead of name)',
        spec.name,
    )
    raise ScenarioFileError(errs.lines)


def _registered_model(
    name: str, raw: Mapping[str, Any], errs: ErrorCollector, cache: bool
) -> tuple[Model, dict[str, Any]]:
    """A model of :data:`BUILTIN_MODELS`: its parameters validated, then built (cached:
    once per parameters, and on the geometry of a model built before where only inertial
    parameters differ)."""
    entry = BUILTIN_MODELS[name]
    try:
        params = entry.parameters.model_validate(dict(raw)).model_dump()
    except ValidationError as exc:
        errs.pydantic(exc, ("model", "parameters"), entry.parameters)
        errs.raise_if_any()
    key = json.dumps([name, params], sort_keys=True)
    if cache and key in _MODEL_CACHE:
        return _MODEL_CACHE[key]
    geometric = {k: v for k, v in params.items() if k not in entry.inertial}
    geo = json.dumps([name, geometric], sort_keys=True)
    like = _GEOMETRY_CACHE.get(geo) if cache and entry.inertial else None
    try:
        built = entry.build(params, like)
    except ModelError as exc:
        raise ScenarioFileError([f"{errs.source}: model: {exc}"]) from None
    if cache:
        _MODEL_CACHE[key] = built
        _GEOMETRY_CACHE.setdefault(geo, built[0])
    return built


_FIELDS: dict[str, dict[str, tuple[tuple[str, str], ...]]] = {}


def inertial_fields(name: str) -> dict[str, tuple[tuple[str, str], ...]]:
    """Which element fields each parameter of the built-in model ``name`` is: ``{parameter:
    ((element, "mass" | "inertia"), ...)}`` for the masses and moments of inertia its
    model file gives by a parameter's name (empty for a model without a definition)."""
    if name not in _FIELDS:
        entry = BUILTIN_MODELS[name]
        data = entry.definition() if entry.definition is not None else {}
        out: dict[str, list[tuple[str, str]]] = {}
        for table in ("point_masses", "bodies"):
            for el, t in data.get(table, {}).items():
                for key in ("mass", "inertia"):
                    if isinstance(t.get(key), str):
                        out.setdefault(t[key], []).append((el, key))
        _FIELDS[name] = {k: tuple(v) for k, v in out.items()}
    return _FIELDS[name]


def inertia_variant(
    spec: ModelSpec, like: Model, varied: Sequence[str], *, source: str = "scenario"
) -> Model:
    """The model of ``spec`` (a model of :data:`BUILTIN_MODELS`) built on ``like``, a
    model :func:`build_model` gave for the same ``[model]`` but for the ``varied``
    parameters, which must be masses or moments of inertia of its elements
    (:func:`inertial_fields`): ``like.with_inertia`` with those fields set. ``M``,
    ``M^-1`` and ``Q_g`` are :func:`build_model`'s bit for bit (the same elements), in a
    fraction of the time (no model definition built, nothing cached). The parameters
    are validated by the same schema (:class:`ScenarioFileError` as
    :func:`build_model` raises it); a value the elements refuse raises ModelError."""
    errs = ErrorCollector(source)
    name = str(spec.name)
    entry = BUILTIN_MODELS[name]
    fields = inertial_fields(name)
    unknown = [p for p in varied if p not in fields]
    if spec.file is not None or unknown:
        raise ConfigError(
            f"inertia_variant: {unknown or spec.file!r} is not a mass or inertia parameter of "
            f"the built-in model {name!r}; use build_model"
        )
    try:
        params = entry.parameters.model_validate(dict(spec.parameters)).model_dump()
    except ValidationError as exc:
        errs.pydantic(exc, ("model", "parameters"), entry.parameters)
        errs.raise_if_any()
    change: dict[str, dict[str, float]] = {}
    for p in varied:
        for el, key in fields[p]:
            change.setdefault(el, {})[key] = float(params[p])
    bodies = [
        dataclasses.replace(b, **change[b.name]) if b.name in change else b for b in like.bodies
    ]
    return like.with_inertia(bodies)


def _file_overrides(
    path: Path, spec: ModelSpec, errs: ErrorCollector, label: str
) -> tuple[str, dict[str, float]]:
    """The file's text and the ``[model.parameters]`` overrides, checked against its
    ``[parameters]`` (names declared, values finite numbers)."""
    try:
        text = path.read_text(encoding="utf-8")
        declared = _toml.loads(text).get("parameters", {})
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return "", {}  # read_model_file says what is wrong with the file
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
    return text, overrides


def _file_model(
    path: Path,
    spec: ModelSpec,
    loc: Loc,
    value: Any,
    errs: ErrorCollector,
    label: str = "",
    *,
    cache: bool = True,
) -> tuple[Model, dict[str, Any]]:
    """A model file with the ``[model.parameters]`` overrides checked against its
    ``[parameters]`` (names declared, values finite numbers) before it is built."""
    text, overrides = _file_overrides(path, spec, errs, label)
    digest = hashlib.sha256(text.encode()).hexdigest()  # an edited file is another model
    key = json.dumps(["file", str(path.resolve()), digest, sorted(overrides.items())])
    if not cache or key not in _MODEL_CACHE:
        try:
            mf = read_model_file(path, overrides or None)
        except (ModelError, ConfigError) as exc:
            # blame the real cause: the scenario's parameter overrides only when the file
            # is a valid model without them, else the model file itself
            blame_overrides = False
            if overrides:
                try:
                    read_model_file(path, None)
                    blame_overrides = True
                except (ModelError, ConfigError):
                    pass
            if blame_overrides:
                errs.add(
                    ("model", "parameters"),
                    f"expected parameters giving a valid model; {exc}",
                    overrides,
                )
            else:
                errs.add(loc, f"expected a valid model file; {exc}", value)
            errs.raise_if_any()
        if not cache:
            return mf.model, dict(mf.parameters)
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


def step_profile(start: float, rise: float, w: Profile) -> Profile:
    """``start + rise * w``, written as the paper writes eq. (13): ``0.4 w``,
    ``0.8 - 0.2 w``, ``-1.5 + 0.4 w`` (so that a file's profile is bit for bit the one
    written in code)."""
    body = (-rise) * w if rise < 0 else rise * w
    if start == 0.0:
        return -body if rise < 0 else body
    return start - body if rise < 0 else start + body


def _step(s: StepSpec, w: Profile) -> Profile:
    return step_profile(s.start, s.step_rise, w)


@register_profile("constant", ConstantSpec)
def _constant(s: ConstantSpec) -> Profile:
    return constant(s.value)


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


register_profile("table", TableSpec)(table_profile)


def validate_profile(raw: Any, loc: Loc, errs: ErrorCollector) -> dict[str, Any] | None:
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
        terms = [validate_profile(t, (*loc, "terms", k), errs) for k, t in enumerate(out["terms"])]
        if any(t is None for t in terms):
            return None
        out["terms"] = terms
    return out


def build_profile(raw: float | Mapping[str, Any]) -> Profile:
    """The :class:`~servoctc.trajectories.Profile` of one trajectory entry (a number or
    a ``{ kind = ... }`` table). Raises :class:`ScenarioFileError` for a bad table."""
    errs = ErrorCollector("profile")
    norm = validate_profile(dict(raw) if isinstance(raw, Mapping) else raw, (), errs)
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
