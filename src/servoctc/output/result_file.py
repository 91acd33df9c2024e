"""The schema of a result folder's ``result.json``, checked when a run is read back.

``result.json`` is written last (it carries the manifest of the other files, see
:mod:`servoctc.output.atomic`), but the manifest cannot cover the file that holds it: an
edited or damaged ``result.json`` is caught here instead, at the file boundary, so that
``report``, ``animate`` and :func:`~servoctc.output.io.load_run` refuse it with one line
per problem naming the key, never fail on it later with a traceback. Only the types of
what the readers use are checked; unknown keys (of a newer servoctc) are kept.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..scenario.errors import ErrorCollector
from ..scenario.spec import PlotHintsSpec

__all__ = ["check_result_json"]


class _Record(BaseModel):
    """A part of result.json: typed keys strict, other keys kept."""

    model_config = ConfigDict(extra="allow", strict=True, allow_inf_nan=True)


class _Interval(_Record):
    steps: int
    intervals: list[list[float]]


class _Release(_Interval):
    max_abs: float
    t_max: float


class _Bounded(_Record):
    """The bounded step solver's record (``SimulationResult.info.bounded``)."""

    inputs: list[str]
    soft: list[str]
    release_tol: float | None = None
    bounds: dict[str, list[float | None]] = Field(default_factory=dict)
    active: dict[str, dict[str, _Interval]] = Field(default_factory=dict)
    released: dict[str, _Release] = Field(default_factory=dict)


class _PlotHints(PlotHintsSpec):
    """The scenario's ``[plot_hints]`` as recorded (the file's own schema, newer keys
    kept)."""

    model_config = ConfigDict(extra="allow", strict=True, frozen=True)


class _ResultJson(_Record):
    status: str
    message: str = ""
    scenario: dict[str, Any] | None = None
    plot_hints: _PlotHints | None = None
    controller: dict[str, Any] = Field(default_factory=dict)
    plant: dict[str, Any] = Field(default_factory=dict)
    summary: dict[str, Any] = Field(default_factory=dict)
    counters: dict[str, Any] = Field(default_factory=dict)
    bounded: _Bounded | None = None
    columns: list[str] | None = None


def check_result_json(meta: dict[str, Any], path: Path) -> None:
    """Refuse a ``result.json`` (parsed as ``meta``, read from ``path``) whose entries are
    not of the types servoctc wrote: :class:`~servoctc.scenario.errors.ScenarioFileError`
    (a :class:`~servoctc.ConfigError`), one line per problem, e.g. ``result.json:
    scenario = 'paper' is invalid; expected a table``."""
    try:
        _ResultJson.model_validate(meta)
    except ValidationError as exc:
        errs = ErrorCollector(f"{path}: damaged")
        errs.pydantic(exc, model=_ResultJson)
        errs.raise_if_any()
