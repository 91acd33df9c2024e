r"""The sweep file and the cases it defines.

A sweep file (TOML) names a base scenario file and what varies::

    name = "paper: gains x payload"
    base = "paper.toml"            # relative to this file
    seed = 7                       # Monte Carlo seed: any integer >= 0 (default 0)
    samples = 1                    # Monte Carlo draws per grid point

    [fixed]                        # overrides applied to every case
    t_final = 6.0

    [grid]                         # Cartesian product, in file order
    gains.KP.x1 = [100.0, 150.0, 200.0]                          # a list of values
    model.parameters.m_su = { start = 7.44, stop = 11.16, num = 5 }   # linspace
    h = { start = 0.005, stop = 0.02, step = 0.005 }             # arange, stop included

    [draws]                        # Monte Carlo, `samples` per grid point
    model.parameters.m_su = { dist = "uniform", low = -0.2, high = 0.2, mode = "relative" }
    initial_state.q0.z2 = { dist = "normal", mean = 0.0, std = 0.005, mode = "offset" }

    [metrics]
    settle_tol = 1e-3              # |servo error| tolerance of "settled", output units (m)
    settle_hold = 0.5              # settled: within tolerance for at least this long, s

    [store]
    trajectories = [0, 7]          # cases whose full time series are kept ("all", "failed")

Keys of ``[fixed]``, ``[grid]`` and ``[draws]`` are scenario key paths as for
``servoctc run --set`` (``gains.KD[2]`` for list entries; quote such keys in TOML).
A draw's ``mode`` is ``"absolute"`` (the value is the draw), ``"offset"`` (base +
draw) or ``"relative"`` (base * (1 + draw)).

Case numbering and reproducibility: there are ``G * samples`` cases, ``G`` the
grid size (1 without a grid). Case ``i`` is grid point ``i // samples`` (the grid
in C order: the last axis varies fastest) and sample ``i % samples``; its draws
come from ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))`` in
the order the draws are written. So every case depends on its index and the
seed only, never on which worker ran it or what ran before.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator

from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError, ModelError
from ..scenario.errors import ErrorCollector, ScenarioFileError
from ..scenario.files import (
    LoadedSpec,
    build_scenario,
    check_phases,
    read_toml,
    scenario_to_toml,
    validate_spec,
)
from ..scenario.overrides import apply_overrides, get_path, parse_path
from ..scenario.scenario import Scenario
from ..scenario.spec import StrictSpec

__all__ = ["Sweep", "SweepSpec", "load_sweep"]

#: the most cases one sweep may define
MAX_CASES = int(WORK_BOUNDS["sweep.cases"].high)
#: how many cases (and grid points with their scenario) a :class:`Sweep` remembers
CASE_MEMO_SIZE = 64
GRID_MEMO_SIZE = 16
#: a range's last step may fall short of ``stop`` by this fraction of a step (rounding)
RANGE_STEP_TOL = 1e-9

# what the scenario-file helpers raise for a malformed key path or value (a ModelError
# before the ConfigError class existed; both are accepted)
_INPUT_ERRORS = (ConfigError, ModelError)


class RangeSpec(StrictSpec):
    """``{ start, stop, num }`` (linspace, both ends) or ``{ start, stop, step }``
    (``start, start + step, ...`` up to and including ``stop``)."""

    start: float
    stop: float
    num: Annotated[int, Field(ge=1)] | None = None
    step: Annotated[float, Field(gt=0)] | None = None

    @model_validator(mode="after")
    def _one(self) -> RangeSpec:
        if (self.num is None) == (self.step is None):
            raise ValueError("expected exactly one of 'num' and 'step'")
        if self.step is not None and self.stop < self.start:
            raise ValueError(f"expected stop >= start, got start={self.start}, stop={self.stop}")
        return self

    def count(self) -> int:
        """How many values :meth:`values` gives (counted without building them)."""
        if self.num is not None:
            return self.num
        assert self.step is not None
        k = (self.stop - self.start) / self.step + RANGE_STEP_TOL
        return math.floor(k) + 1 if math.isfinite(k) else MAX_CASES + 1

    def values(self) -> list[float]:
        if self.num is not None:
            return [float(v) for v in np.linspace(self.start, self.stop, self.num)]
        assert self.step is not None
        k = math.floor((self.stop - self.start) / self.step + RANGE_STEP_TOL)
        return [self.start + j * self.step for j in range(k + 1)]


class DrawSpec(StrictSpec):
    """One Monte Carlo draw: ``uniform(low, high)`` or ``normal(mean, std)``."""

    dist: Literal["uniform", "normal"]
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: Annotated[float, Field(ge=0)] | None = None
    mode: Literal["absolute", "offset", "relative"] = "absolute"

    @model_validator(mode="after")
    def _params(self) -> DrawSpec:
        if self.dist == "uniform":
            if (
                self.low is None
                or self.high is None
                or self.mean is not None
                or self.std is not None
            ):
                raise ValueError("expected 'low' and 'high' (and no mean/std) for dist = 'uniform'")
            if self.high < self.low:
                raise ValueError(f"expected high >= low, got low={self.low}, high={self.high}")
        elif self.mean is None or self.std is None or self.low is not None or self.high is not None:
            raise ValueError("expected 'mean' and 'std' (and no low/high) for dist = 'normal'")
        return self

    def draw(self, rng: np.random.Generator) -> float:
        if self.dist == "uniform":
            return float(rng.uniform(self.low, self.high))
        return float(rng.normal(self.mean, self.std))


class MetricsSpec(StrictSpec):
    """``[metrics]``: the settling criterion (see :func:`~servoctc.sweep.case_metrics`)."""

    settle_tol: Annotated[float, Field(gt=0)] = 1e-3
    settle_hold: Annotated[float, Field(ge=0)] = 0.5


class StoreSpec(StrictSpec):
    """``[store]``: which cases keep their full trajectories (netCDF)."""

    trajectories: list[Annotated[int, Field(ge=0)]] | Literal["none", "all", "failed"] = "none"


class SweepSpec(StrictSpec):
    """A whole sweep file (key paths flattened)."""

    name: str = "sweep"
    base: str
    seed: Annotated[int, Field(ge=0)] = 0
    samples: Annotated[int, Field(ge=1)] = 1
    fixed: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any] | RangeSpec] = Field(default_factory=dict)
    draws: dict[str, DrawSpec] = Field(default_factory=dict)
    metrics: MetricsSpec = Field(default_factory=MetricsSpec)
    store: StoreSpec = Field(default_factory=StoreSpec)


def _flatten(table: Any, is_leaf: Any, prefix: str = "") -> dict[str, Any]:
    """TOML dotted keys make nested tables: turn them back into key paths."""
    if not isinstance(table, dict):
        return table
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict) and not is_leaf(v):
            out.update(_flatten(v, is_leaf, key))
        else:
            out[key] = v
    return out


def _range_like(v: dict) -> bool:
    return bool(v) and set(v) <= {"start", "stop", "num", "step"}


def _draw_like(v: dict) -> bool:
    return "dist" in v


@dataclass(frozen=True, eq=False)
class Sweep:
    """A validated sweep: the base scenario and the cases, each built from its index.

    Plain data only (picklable): workers receive it and rebuild scenarios.
    """

    spec: SweepSpec
    base_raw: dict[str, Any]
    base_dir: str | None
    source: str
    grid_axes: tuple[tuple[str, tuple[Any, ...]], ...]

    # -- sizes and names ------------------------------------------------------------
    @property
    def grid_shape(self) -> tuple[int, ...]:
        return tuple(len(v) for _, v in self.grid_axes)

    @property
    def n_cases(self) -> int:
        return math.prod(self.grid_shape) * self.spec.samples

    @property
    def parameters(self) -> tuple[str, ...]:
        """The varied key paths: grid axes, then draws."""
        return (
            *(k for k, _ in self.grid_axes),
            *(k for k in self.spec.draws if k not in dict(self.grid_axes)),
        )

    def definition(self) -> dict[str, Any]:
        """What the results depend on: the sweep (without the base file's name), the base
        scenario's content and the content of every file a case reads (the model files and
        gains files that the base scenario, ``[fixed]`` or a grid axis names, as SHA-256 by
        key path and file name). Stored with the results; resuming requires equality, so
        editing a gains or model file between two runs of one sweep is refused."""
        sweep = self.spec.model_dump(mode="json")
        sweep.pop("base")
        out: dict[str, Any] = {"sweep": sweep, "base_scenario": self.base_raw}
        files = self.file_dependencies()
        if files:
            out["files"] = files
        return out

    def file_dependencies(self) -> dict[str, dict[str, str]]:
        """``{key path: {file name: sha256 of its bytes}}`` for the files the cases read
        (``model.file``, ``gains.file``; a file that cannot be read is ``"unreadable"``, and
        the case that needs it fails with the scenario's own message)."""
        folder = Path(self.base_dir) if self.base_dir is not None else Path.cwd()
        out: dict[str, dict[str, str]] = {}
        for key in _FILE_KEYS:
            names: list[Any] = []
            section, _, leaf = key.partition(".")
            base = self.base_raw.get(section)
            if isinstance(base, Mapping) and leaf in base:
                names.append(base[leaf])
            if key in self.spec.fixed:
                names.append(self.spec.fixed[key])
            names.extend(dict(self.grid_axes).get(key, ()))
            found = {}
            for nm in names:
                if isinstance(nm, str) and nm not in found:
                    found[nm] = _file_digest(folder / nm)
            if found:
                out[key] = dict(sorted(found.items()))
        return out

    def definition_hash(self) -> str:
        text = json.dumps(self.definition(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    # -- cases ----------------------------------------------------------------------
    def case(self, index: int) -> dict[str, Any]:
        """The varied values of case ``index``: ``{key path: value}`` (a copy; the last
        few cases are remembered, as a worker asks for each twice)."""
        memo = self.__dict__.setdefault("_case_memo", {})
        if index not in memo:
            if len(memo) >= CASE_MEMO_SIZE:
                memo.pop(next(iter(memo)))
            memo[index] = self._case(index)
        return dict(memo[index])

    def _grid_raw(self, g: int, values: dict[str, Any]) -> dict[str, Any]:
        """The base scenario with grid point ``g``'s values set (read only; one per grid
        point is remembered, so draws need not copy the scenario per case)."""
        memo = self.__dict__.setdefault("_grid_memo", {})
        if g not in memo:
            if len(memo) >= GRID_MEMO_SIZE:
                memo.pop(next(iter(memo)))
            memo[g] = apply_overrides(self.base_raw, values.items())
        return memo[g]

    def _case(self, index: int) -> dict[str, Any]:
        if not 0 <= index < self.n_cases:
            raise ConfigError(
                f"case index {index} is out of range; the sweep has {self.n_cases} cases"
            )
        samples = self.spec.samples
        g, _ = divmod(index, samples)
        values: dict[str, Any] = {}
        if self.grid_axes:
            idx = np.unravel_index(g, self.grid_shape)
            for (key, vals), j in zip(self.grid_axes, idx, strict=True):
                values[key] = vals[int(j)]
        if self.spec.draws:
            rng = np.random.default_rng(np.random.SeedSequence(self.spec.seed, spawn_key=(index,)))
            raw = self._grid_raw(int(g), values)
            for key, d in self.spec.draws.items():
                x = d.draw(rng)
                if d.mode == "absolute":
                    values[key] = x
                else:
                    base = float(get_path(raw, parse_path(key)))
                    values[key] = base + x if d.mode == "offset" else base * (1.0 + x)
        return values

    def case_raw(self, index: int) -> dict[str, Any]:
        """The raw scenario dict of case ``index`` (base with the case's values set)."""
        return apply_overrides(self.base_raw, self.case(index).items())

    def case_loaded(self, index: int) -> LoadedSpec:
        source = f"{self.source} case {index}"
        base_dir = None if self.base_dir is None else Path(self.base_dir)
        return LoadedSpec(validate_spec(self.case_raw(index), source), base_dir, source)

    def scenario(self, index: int) -> Scenario:
        """The :class:`Scenario` of case ``index`` (raises ScenarioFileError if the case's
        values make an invalid scenario, e.g. a negative drawn mass)."""
        return build_scenario(self.case_loaded(index))

    def base_scenario_toml(self) -> str:
        base_dir = None if self.base_dir is None else Path(self.base_dir)
        spec = validate_spec(self.base_raw, self.source)
        return scenario_to_toml(LoadedSpec(spec, base_dir, self.source).spec)

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.spec.name,
            "source": self.source,
            "n_cases": self.n_cases,
            "grid": {k: list(v) for k, v in self.grid_axes},
            "samples": self.spec.samples,
            "draws": {k: d.model_dump(exclude_none=True) for k, d in self.spec.draws.items()},
            "seed": self.spec.seed,
            "parameters": list(self.parameters),
            "definition_sha256": self.definition_hash(),
        }


#: the scenario keys whose value names a file that a case reads
_FILE_KEYS = ("model.file", "gains.file")


def _file_digest(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return "unreadable"


def _read_sweep(
    path: str | Path | Mapping[str, Any], base_dir: str | Path | None
) -> tuple[dict[str, Any], str, Path]:
    """The raw sweep (a copy), its source name and the folder its ``base`` is relative to."""
    if isinstance(path, Mapping):
        raw, source = dict(path), "sweep"
        folder = Path(base_dir) if base_dir is not None else Path.cwd()
    else:
        path = Path(path)
        raw, source, folder = read_toml(path, "sweep"), str(path), path.parent
    return copy.deepcopy(raw), source, folder


def _validate_sweep(raw: dict[str, Any], errs: ErrorCollector) -> SweepSpec:
    """The sweep file's schema and what it says without its base scenario: key paths
    well-formed, grid axes not empty, a parameter varied one way only, ``samples`` only
    with draws."""
    for key, leaf in (("fixed", lambda v: False), ("grid", _range_like), ("draws", _draw_like)):
        if isinstance(raw.get(key), dict):
            raw[key] = _flatten(raw[key], leaf)
    try:
        spec = SweepSpec.model_validate(raw)
    except ValidationError as exc:
        errs.pydantic(exc, (), SweepSpec)
        errs.raise_if_any()
    for section in ("fixed", "grid", "draws"):
        for key in getattr(spec, section):
            try:
                parse_path(key)
            except _INPUT_ERRORS as exc:
                errs.add((section, key), str(exc))
    for key, vals in spec.grid.items():
        if isinstance(vals, list) and not vals:
            errs.add(("grid", key), "expected a non-empty list of values or a range table", vals)
    both = [k for k in spec.grid if k in spec.draws]
    for k in both:
        errs.add(("draws", k), "is also a grid axis; vary a parameter one way only")
    if spec.samples > 1 and not spec.draws:
        errs.add(
            ("samples",), "expected 1 without [draws] (the cases would be identical)", spec.samples
        )
    errs.raise_if_any()
    return spec


def _base_scenario(
    spec: SweepSpec, folder: Path, errs: ErrorCollector
) -> tuple[Path, dict[str, Any]]:
    """The base scenario file's path and its raw content with ``[fixed]`` applied; checks
    that each relative or offset draw has a number to start from."""
    base_path = folder / spec.base
    base_raw = read_toml(base_path, "base scenario")
    own, phases = base_raw.get("t_final"), base_raw.get("phases")
    if isinstance(own, int | float) and not isinstance(own, bool) and isinstance(phases, list):
        check_phases(phases, float(own), str(base_path))  # the base file's own (cases cut them)
    try:
        base_raw = apply_overrides(base_raw, spec.fixed.items())
    except _INPUT_ERRORS as exc:
        errs.add(("fixed",), str(exc))
        errs.raise_if_any()
    for key, d in spec.draws.items():
        if d.mode != "absolute":
            try:
                v = get_path(base_raw, parse_path(key))
                ok = isinstance(v, int | float) and not isinstance(v, bool)
            except (KeyError, IndexError, TypeError):
                v, ok = None, False
            if not ok:
                errs.add(
                    ("draws", key, "mode"),
                    f"expected a number at {key} in the base scenario {base_path} for mode = "
                    f"{d.mode!r}, found {v!r}",
                )
    errs.raise_if_any()
    return base_path, base_raw


def probe_raw(sweep: Sweep) -> dict[str, Any]:
    """The base scenario with each varied key path set to its base value (or, where the
    base has none, case 0's value): the scenario whose model names a sweep's columns."""
    probe = copy.deepcopy(sweep.base_raw)
    case0 = sweep.case(0)
    for key in sweep.parameters:
        loc = parse_path(key)
        try:
            value = get_path(sweep.base_raw, loc)
        except (KeyError, IndexError, TypeError):
            value = case0[key]
        probe = apply_overrides(probe, [(loc, value)])
    return probe


def probe_scenario(sweep: Sweep) -> Scenario:
    """The scenario of :func:`probe_raw` (its model names the columns of every case,
    including cases whose values are invalid)."""
    base_dir = None if sweep.base_dir is None else Path(sweep.base_dir)
    return build_scenario(
        LoadedSpec(validate_spec(probe_raw(sweep), sweep.source), base_dir, sweep.source)
    )


def _check_varied_keys(sweep: Sweep, base_path: Path) -> None:
    """The key paths must exist in the scenario schema: build the base scenario with each
    varied path set to its base value (or, where the base has none, case 0's value).
    Values that are wrong for some cases only (a drawn negative mass) fail those cases."""
    source = sweep.source
    probe = probe_raw(sweep)
    try:
        build_scenario(LoadedSpec(validate_spec(probe, source), base_path.parent, source))
    except ScenarioFileError as exc:
        raise ScenarioFileError(
            [f"{source}: the varied keys do not make a valid scenario: {e}" for e in exc.errors]
        ) from None
    except _INPUT_ERRORS as exc:
        raise ScenarioFileError([f"{source}: {exc}"]) from None


def load_sweep(
    path: str | Path | Mapping[str, Any], *, base_dir: str | Path | None = None
) -> Sweep:
    """Read and validate a sweep file (or an already-parsed dict with ``base_dir``).

    Checks everything that is wrong for every case: unknown keys, bad ranges and
    distributions, key paths that do not exist in the base scenario, and that case 0
    is a valid scenario. Raises :class:`ScenarioFileError` listing the problems."""
    raw, source, folder = _read_sweep(path, base_dir)
    errs = ErrorCollector(source)
    spec = _validate_sweep(raw, errs)
    base_path, base_raw = _base_scenario(spec, folder, errs)
    # count the cases from the ranges before building them (a range of 1e12 steps
    # would otherwise fill the memory before the limit is checked)
    counted, where = spec.samples, "samples"
    for k, v in [("", None), *spec.grid.items()]:
        if v is not None:
            counted *= v.count() if isinstance(v, RangeSpec) else len(v)
            where = f"grid.{k}"
        if counted > MAX_CASES:
            errs.add(
                (), f"defines more than {MAX_CASES} cases (counted up to {where}); shrink the grid"
            )
            errs.raise_if_any()
    axes = tuple(
        (k, tuple(v.values() if isinstance(v, RangeSpec) else v)) for k, v in spec.grid.items()
    )
    sweep = Sweep(spec, base_raw, str(base_path.parent), source, axes)
    kept = spec.store.trajectories
    if isinstance(kept, list) and any(k >= sweep.n_cases for k in kept):
        errs.add(
            ("store", "trajectories"),
            f"expected case indices below the sweep's {sweep.n_cases} cases",
            [k for k in kept if k >= sweep.n_cases],
        )
        errs.raise_if_any()
    if sweep.n_cases > MAX_CASES:
        errs.add((), f"defines {sweep.n_cases} cases, more than {MAX_CASES}; shrink the grid")
        errs.raise_if_any()
    _check_varied_keys(sweep, base_path)
    return sweep
