"""Typed metadata of a run: :class:`RunInfo`, the ``info`` of a
:class:`~servoctc.simulation.result.SimulationResult`.

A run records what it was computed from: the descriptions of the model, the
controller, the plant and the task, the resolved scenario when there was one, the
phases and plot hints the summary and figures use, the input-limit record, and, for a
case of a batch or a failed case, where it stands and what stopped it. Each is a
typed field of :class:`RunInfo`; code of the package reads the fields
(``result.info.scenario``, ``result.info.plot_hints``, ...).

The descriptions keep the JSON-ready form in which the files record them
(``result.json``, the netCDF attributes): plain ``dict``/``list`` values, to be
read, never changed. :class:`RunInfo` is frozen.

Compatibility (one release): a :class:`RunInfo` is also a read-only mapping with the
keys of the former ``info`` dict (``"model"``, ``"scenario"``, ``"plot_hints"``, ...;
only those that are set), so ``result.info["scenario"]`` and
``result.info.get("phases")`` keep working. That view is deprecated: read the fields.
Results are still built from a plain ``info`` dict (:meth:`RunInfo.from_mapping`);
writing into the view (``result.info["error"] = ...``) still works, with a
:class:`DeprecationWarning`; use :meth:`SimulationResult.with_info
<servoctc.simulation.result.SimulationResult.with_info>` instead.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from .._core.errors import ConfigError
from ..elements.actuators import unilateral_names

__all__ = ["BatchPosition", "LoadedFrom", "RunError", "RunInfo"]


@dataclass(frozen=True, slots=True)
class RunError:
    """What stopped a failed run that is returned rather than raised (a case of a
    batch): the exception's class name, the time ``t`` (s) and its message."""

    type: str
    t: float
    message: str

    @classmethod
    def from_exception(cls, exc: Exception) -> RunError:
        """The record of ``exc`` (a :class:`~servoctc.ConvergenceError` or
        :class:`~servoctc.SimulationError`, which carry ``t``)."""
        return cls(type(exc).__name__, getattr(exc, "t", float("nan")), str(exc))

    def to_dict(self) -> dict[str, Any]:
        return {"type": self.type, "t": self.t, "message": self.message}


@dataclass(frozen=True, slots=True)
class BatchPosition:
    """A case's place in a batch (:func:`~servoctc.simulate_batch`): ``index`` of
    ``size``."""

    index: int
    size: int

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "size": self.size}


@dataclass(frozen=True, slots=True)
class LoadedFrom:
    """Where a result read back from files came from (:func:`servoctc.output.io.load_run`):
    the folder ``path``, the fields the files do not record (``not_recorded``, NaN in
    the result) and, when the plot hints were not in the files, where they came from
    (``plot_hints``)."""

    path: str
    not_recorded: tuple[str, ...] = ()
    plot_hints: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "not_recorded", tuple(self.not_recorded))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"path": self.path, "not_recorded": list(self.not_recorded)}
        if self.plot_hints is not None:
            out["plot_hints"] = self.plot_hints
        return out


#: the description fields: JSON-ready dicts, as the files record them
_DESCRIPTIONS = (
    "model",
    "plant_model",
    "scenario",
    "reference",
    "controller",
    "plant",
    "plot_hints",
    "input_limits",
    "bounded",
)
#: the keys of the former ``info`` dict, in the order of the mapping view
_KEYS = (*_DESCRIPTIONS, "phases", "batch", "error", "loaded_from")


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class RunInfo(Mapping[str, Any]):
    """The metadata of a run. Every field is optional (``None``: not recorded).

    Attributes
    ----------
    model : dict or None
        Description of the controller's model (``Model.describe()``): elements, axes,
        sizes. Figures and animations draw from it.
    plant_model : dict or None
        Description of the plant's model, when it differs from the controller's (a
        model mismatch).
    scenario : dict or None
        The resolved scenario (``Scenario.to_dict()``) when the run came from one.
    reference : dict or None
        The task ``p(t)``: output name -> formula (``Reference.describe()``).
    controller, plant : dict or None
        ``describe()`` of the controller and the plant as run (gains, options, backend).
    phases : tuple of float or None
        Phase boundaries of the summary's servo errors (``None``: one phase).
    plot_hints : dict or None
        Hints of the figures (``trace_point``, ``phase_times``, ``ceiling_z``,
        ``input_limits``).
    input_limits : dict or None
        The record of the run's :class:`~servoctc.simulation.limits.InputLimits`
        (:meth:`~servoctc.simulation.limits.InputLimits.record`): limits, bounds,
        violations.
    bounded : dict or None
        For a run of the bounded step solver: its bounds and soft servo-constraints, the
        intervals where each bound is active and where each soft servo-constraint is
        released, with the largest residual
        (:func:`~servoctc.simulation.metrics.bound_activity`).
    batch : BatchPosition or None
        The case's place in a batch.
    error : RunError or None
        What stopped a failed case that was returned, not raised.
    loaded_from : LoadedFrom or None
        Set on a result read back from files.
    unilateral_inputs : tuple of str
        Names of the inputs that act one way only (cable tensions), in input order:
        from the model when the result was built with one, else from the recorded
        model description (a result read back from files).
    extra : dict
        Any other metadata a caller gave (``simulate(..., info={...})``).
    """

    model: Mapping[str, Any] | None = None
    plant_model: Mapping[str, Any] | None = None
    scenario: Mapping[str, Any] | None = None
    reference: Mapping[str, Any] | None = None
    controller: Mapping[str, Any] | None = None
    plant: Mapping[str, Any] | None = None
    phases: tuple[float, ...] | None = None
    plot_hints: Mapping[str, Any] | None = None
    input_limits: Mapping[str, Any] | None = None
    bounded: Mapping[str, Any] | None = None
    batch: BatchPosition | None = None
    error: RunError | None = None
    loaded_from: LoadedFrom | None = None
    unilateral_inputs: tuple[str, ...] | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in _DESCRIPTIONS:
            value = getattr(self, key)
            if value is not None and not isinstance(value, Mapping):
                raise ConfigError(
                    f"result info: {key}={value!r} is invalid; expected a mapping (a description)"
                )
        if self.phases is not None:
            try:
                phases = tuple(float(b) for b in self.phases)
            except (TypeError, ValueError):
                raise ConfigError(
                    f"result info: phases={self.phases!r} is invalid; expected numbers"
                ) from None
            object.__setattr__(self, "phases", phases)
        for key, cls in (
            ("batch", BatchPosition),
            ("error", RunError),
            ("loaded_from", LoadedFrom),
        ):
            value = getattr(self, key)
            if value is not None and not isinstance(value, cls):
                raise ConfigError(
                    f"result info: {key}={value!r} is invalid; expected a {cls.__name__}"
                )
        if self.unilateral_inputs is None:
            acts = (self.model or {}).get("actuators", [])
            object.__setattr__(self, "unilateral_inputs", unilateral_names(acts))
        else:
            object.__setattr__(self, "unilateral_inputs", tuple(self.unilateral_inputs))
        clash = sorted(set(self.extra) & set(_KEYS))
        if clash:
            raise ConfigError(f"result info: extra metadata {clash} would hide the fields")

    @classmethod
    def from_mapping(
        cls, info: Mapping[str, Any], *, unilateral_inputs: tuple[str, ...] | None = None
    ) -> RunInfo:
        """The :class:`RunInfo` of a former ``info`` dict: its known keys become the
        fields (``"batch"``, ``"error"`` and ``"loaded_from"`` given as dicts), the
        others ``extra``. A ``None`` value counts as not given."""
        d = dict(info)
        kw: dict[str, Any] = {k: d.pop(k) for k in (*_DESCRIPTIONS, "phases") if k in d}
        for key, cls_ in (
            ("batch", BatchPosition),
            ("error", RunError),
            ("loaded_from", LoadedFrom),
        ):
            value = d.pop(key, None)
            if isinstance(value, Mapping):
                try:
                    value = cls_(**value)
                except TypeError:
                    names = [f.name for f in dataclasses.fields(cls_)]
                    raise ConfigError(
                        f"result info: {key}={dict(value)!r} is invalid; expected the keys {names}"
                    ) from None
            kw[key] = value
        return cls(**kw, unilateral_inputs=unilateral_inputs, extra=d)

    # -- the deprecated mapping view ---------------------------------------------------
    def _legacy(self, key: str) -> Any:
        value = getattr(self, key)
        if value is None:
            return None
        if key == "phases":
            return list(value)
        if key in ("batch", "error", "loaded_from"):
            return value.to_dict()
        return value

    def __getitem__(self, key: str) -> Any:
        if key in _KEYS:
            value = self._legacy(key)
            if value is None:
                raise KeyError(key)
            return value
        return self.extra[key]

    def __iter__(self) -> Iterator[str]:
        yield from (k for k in _KEYS if getattr(self, k) is not None)
        yield from self.extra

    def __len__(self) -> int:
        return sum(getattr(self, k) is not None for k in _KEYS) + len(self.extra)

    def __setitem__(self, key: str, value: Any) -> None:
        """Deprecated: the former ``info`` dict was written into; read-only next release."""
        warnings.warn(
            f"result.info[{key!r}] = ... is deprecated (the run metadata is frozen); use "
            "result.with_info(...)",
            DeprecationWarning,
            stacklevel=2,
        )
        new = RunInfo.from_mapping({**self, key: value}, unilateral_inputs=self.unilateral_inputs)
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, getattr(new, f.name))

    def __repr__(self) -> str:
        scenario = (self.scenario or {}).get("name")
        model = (self.model or {}).get("name")
        return f"RunInfo(scenario={scenario!r}, model={model!r}, keys={list(self)})"
