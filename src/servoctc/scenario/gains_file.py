"""Gains files: gain matrices on named coordinates, with their provenance (TOML).

A gains file (written by ``servoctc tune``, read by ``--gains`` and by a scenario's
``[gains] file = ...``)::

    [gains]
    coordinates = ["x1", "x2", ...]
    KP = [150.0, 0.0, ...]            # a diagonal, or a list of rows
    KD = [1000.0, 0.5, ...]
    h = 0.01                          # the step they were designed for, s

    [provenance]
    servoctc_version = "..."
    created_utc = "..."
    scenario = "paper"
    method = "..."
    spectral_radius_max = 0.99998      # ... and the grid's figures

:func:`read_gains` validates a file (pydantic) and :func:`write_gains` writes one.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator

from .._core import tomlsafe as _toml
from .._core.errors import ConfigError, ModelError
from ..control.controller import gain_matrix

__all__ = ["GainSet", "matrix_entries", "read_gains", "write_gains"]


class _GainsTable(BaseModel):
    model_config = ConfigDict(extra="forbid")
    coordinates: list[str]
    KP: list[float] | list[list[float]]
    KD: list[float] | list[list[float]]
    h: float | None = None

    @field_validator("coordinates")
    @classmethod
    def _nonempty(cls, v: list[str]) -> list[str]:
        if not v or len(set(v)) != len(v):
            raise ValueError("must be a non-empty list of distinct coordinate names")
        return v


class _GainsFile(BaseModel):
    model_config = ConfigDict(extra="forbid")
    gains: _GainsTable
    provenance: dict[str, Any] = {}


@dataclass(frozen=True, eq=False)
class GainSet:
    """Gain matrices ``KP`` (N/m) and ``KD`` (N s/m) on named coordinates, with provenance."""

    coordinates: tuple[str, ...]
    KP: np.ndarray
    KD: np.ndarray
    h: float | None = None
    provenance: dict[str, Any] = field(default_factory=dict)

    def for_model(self, model: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(KP, KD)`` in the model's coordinate order; a ConfigError if the names differ."""
        if set(self.coordinates) != set(model.coordinates):
            raise ConfigError(
                f"gains are for coordinates {list(self.coordinates)}, the model has "
                f"{list(model.coordinates)}"
            )
        idx = [self.coordinates.index(c) for c in model.coordinates]
        return self.KP[np.ix_(idx, idx)], self.KD[np.ix_(idx, idx)]


def matrix_entries(a: np.ndarray) -> list:
    """A gain matrix as a gains file writes it: its diagonal if it is diagonal, else its
    rows (floats)."""
    if not np.count_nonzero(a - np.diag(np.diag(a))):
        return [float(x) for x in np.diag(a)]
    return [[float(x) for x in row] for row in a]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def write_gains(path: str | Path, gains: GainSet) -> Path:
    """Write ``gains`` as a TOML gains file (see the module doc) and return the path."""
    path = Path(path)
    lines = ["# servoctc gains file", "[gains]"]
    lines.append(f"coordinates = {_toml_value(list(gains.coordinates))}")
    for key, mat in (("KP", gains.KP), ("KD", gains.KD)):
        val = matrix_entries(mat)
        if val and isinstance(val[0], list):  # one row per line
            rows = ",\n".join(f"    {_toml_value(r)}" for r in val)
            lines.append(f"{key} = [\n{rows},\n]")
        else:
            lines.append(f"{key} = {_toml_value(val)}")
    if gains.h is not None:
        lines.append(f"h = {_toml_value(float(gains.h))}")
    lines.append("")
    lines.append("[provenance]")
    for k, v in gains.provenance.items():
        if v is None:
            continue
        lines.append(f"{k} = {_toml_value(v)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def read_gains(path: str | Path) -> GainSet:
    """Read and validate a gains file; :class:`~servoctc._core.errors.ConfigError` names
    the problem."""
    path = Path(path)
    where = f"gains file {str(path)!r}"
    try:
        raw = _toml.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where} is not valid TOML: {exc}") from None
    try:
        doc = _GainsFile.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"])
        raise ConfigError(f"{where}: {loc}: {err['msg']}") from None
    n = len(doc.gains.coordinates)
    try:
        KP = gain_matrix(doc.gains.KP, n, f"{where}: KP")
        KD = gain_matrix(doc.gains.KD, n, f"{where}: KD")
    except ModelError as exc:  # a matrix of the wrong shape: the file's problem
        raise ConfigError(str(exc)) from None
    return GainSet(tuple(doc.gains.coordinates), KP, KD, doc.gains.h, dict(doc.provenance))
