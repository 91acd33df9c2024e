"""A validated model file built into a :class:`~servoctc.Model`: names, parameters and
references resolved, each element built by its own type (its entry's ``element``, with an
:class:`EntryContext`, :mod:`servoctc.elements.schema`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ..._core.errors import ModelError
from ...elements import Gravity, Point
from ...elements.schema import Number
from ..model import Model
from .schema import IDENTIFIER, FileSchema

__all__ = ["Builder", "EntryContext", "ModelFile"]

#: the Model argument of each element family
_MODEL_ARGS = {
    "inertial": "bodies",
    "force": "forces",
    "constraint": "constraints",
    "actuator": "actuators",
    "output": "outputs",
}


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


class Builder:
    """Resolves parameters and references, then builds the elements and the Model."""

    def __init__(
        self,
        spec: Any,
        schema: FileSchema,
        source: str,
        overrides: Mapping[str, float] | None,
    ) -> None:
        self.spec = spec
        self.sections = schema.sections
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
        #: the rigid bodies (the inertial entries with local points): their local points
        self.bodies: dict[str, tuple[str, ...]] = {
            nm: tuple(entry.local_points)
            for sec in self.sections
            if sec.family == "inertial"
            for nm, entry in self.entries(sec.name).items()
            if hasattr(entry, "local_points")
        }

    def fail(self, key: str, message: str) -> ModelError:
        return ModelError(f"{self.source}: {key}: {message}")

    def entries(self, section: str) -> dict[str, Any]:
        return getattr(self.spec, section)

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
        for nm in self.points:
            claim(nm, f"points.{nm}")
        for sec in self.sections:
            for nm in self.entries(sec.name):
                if sec.family == "inertial":
                    claim(nm, f"{sec.name}.{nm}")
                else:
                    self.ident(f"{sec.name}.{nm}", nm)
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

    def bounded(self, key: str, value: Number, what: str, *, strict: bool) -> float:
        """:meth:`num`, > 0 (``strict``) or >= 0; ``what`` is the expectation."""
        x = self.num(key, value)
        if x <= 0 if strict else x < 0:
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
            known = {"C", *self.bodies[body]}
            if local in known:
                return ref
            raise self.fail(
                key,
                f"{ref!r}: body {body!r} has no local point {local!r}; its points are "
                f"{sorted(known)} (declare it in bodies.{body}.local_points)",
            )
        names = sorted(self.points)
        if not top_level:
            names += [f"{b}.{p}" for b, lp in self.bodies.items() for p in ("C", *lp)]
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

    def body(self, key: str, name: str) -> tuple[str, ...]:
        if name not in self.bodies:
            raise self.fail(
                key, f"{name!r} is not a rigid body; bodies: {sorted(self.bodies) or 'none'}"
            )
        return self.bodies[name]

    # -- the model ---------------------------------------------------------------------
    def _points(self) -> list[Point]:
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
        return points

    def build(self) -> ModelFile:
        self._check_names()
        spec = self.spec
        points = self._points()
        # the inertial elements first (in the order of their sections), then by family
        elements: dict[str, list[Any]] = {family: [] for family in _MODEL_ARGS}
        for family in _MODEL_ARGS:
            for sec in self.sections:
                if sec.family != family:
                    continue
                for nm, entry in self.entries(sec.name).items():
                    ctx = EntryContext(self, f"{sec.name}.{nm}", nm)
                    elements[family].append(entry.element(ctx))

        g = spec.gravity
        gctx = EntryContext(self, "gravity", "gravity")
        if g.vector is not None:
            if "g" in g.model_fields_set or "axis" in g.model_fields_set:
                raise gctx.fail("give either vector or g and axis, not both")
            vec = gctx.vector("vector", g.vector, len(self.axes))
            gravity = gctx.make(Gravity.from_vector, vec, tuple(self.axes))
        else:
            gravity = gctx.make(
                Gravity, self.num("gravity.g", g.g), self.axis("gravity.axis", g.axis)
            )
        forces = elements.pop("force")
        try:
            model = Model(
                name=spec.model.name,
                coordinates=tuple(self.coords),
                points=tuple(points),
                **{_MODEL_ARGS[f]: tuple(els) for f, els in elements.items()},
                gravity=gravity,
                axes=tuple(self.axes),
                **({"forces": tuple(forces)} if forces else {}),
            )
        except ModelError as exc:
            raise ModelError(f"{self.source}: {exc}") from None
        pose = self._pose(model)
        return ModelFile(model, self.params, pose, spec.model.description, self.source)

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


class EntryContext:
    """The :class:`~servoctc.elements.schema.FileContext` of one entry ``key`` (e.g.
    ``"actuators.T"``) of the file a :class:`Builder` builds; keys given to it are
    relative to the entry."""

    def __init__(self, builder: Builder, key: str, name: str) -> None:
        self.builder = builder
        self.key = key
        self.name = name
        self.axes = tuple(builder.axes)

    def _key(self, key: str) -> str:
        return f"{self.key}.{key}" if key else self.key

    def fail(self, message: str, key: str = "") -> ModelError:
        return self.builder.fail(self._key(key), message)

    def number(self, key: str, value: Number) -> float:
        return self.builder.num(self._key(key), value)

    def positive(self, key: str, value: Number, what: str) -> float:
        return self.builder.bounded(self._key(key), value, what, strict=True)

    def nonnegative(self, key: str, value: Number, what: str) -> float:
        return self.builder.bounded(self._key(key), value, what, strict=False)

    def vector(self, key: str, value: list[Number], length: int) -> tuple[float, ...]:
        return self.builder.vector(self._key(key), value, length)

    def coordinate(self, key: str, name: str) -> str:
        return self.builder.coordinate(self._key(key), name)

    def point(self, key: str, ref: str, *, declared: bool = False) -> str:
        return self.builder.point_ref(self._key(key), ref, top_level=declared)

    def axis(self, key: str, name: str) -> str:
        return self.builder.axis(self._key(key), name)

    def quantity(self, key: str, ref: str) -> str:
        return self.builder.quantity(self._key(key), ref)

    def ident(self, key: str, name: str) -> str:
        return self.builder.ident(self._key(key), name)

    def body(self, key: str, name: str) -> tuple[str, ...]:
        return self.builder.body(self._key(key), name)

    def make(self, cls: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return cls(*args, **kwargs)
        except ModelError as exc:
            raise self.fail(str(exc)) from None
