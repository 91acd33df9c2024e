"""Running a sweep: cases in chunks through an executor, rows into the store.

The parent process splits the missing case indices into chunks and hands
``(sweep, indices)`` to the executor; a worker (:func:`run_chunk`) builds each
case's scenario from its index, runs it with :func:`run_case`, computes the
metrics row and returns the rows (and the trajectories asked for). The parent
writes each chunk's rows as one part file the moment the chunk comes back.

Failures of a case -- the Newton iteration not converging
(:class:`~servoctc._core.errors.ConvergenceError`), an unstable plant
(:class:`~servoctc._core.errors.SimulationError`), a non-finite metric, or case values
that make an invalid scenario (:class:`~servoctc._core.errors.ModelError` or
:class:`~servoctc._core.errors.ConfigError`, status ``"invalid"``) -- are recorded in
the case's row with the error type and message; they never stop the sweep.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._core.errors import (
    ConfigError,
    ConvergenceError,
    ModelError,
    ServoctcError,
    SimulationError,
)
from ..scenario.batch import batch_groups, simulate_batch
from ..scenario.scenario import Scenario
from ..simulation.result import SimulationResult
from ..simulation.run_info import RunError
from .executors import Executor, ProcessExecutor
from .fast import FastPlan, plan, run_fast
from .metrics import ROW_COLUMNS, case_metrics, failed_metrics, metric_columns, scalar
from .spec import Sweep, load_sweep, probe_scenario
from .store import SweepStore

__all__ = [
    "SweepReport",
    "run_case",
    "run_cases",
    "run_chunk",
    "run_chunk_per_case",
    "run_sweep",
]

#: the default chunking: about this many chunks per worker, at most this many cases each
CHUNKS_PER_WORKER = 4
MAX_CHUNK_SIZE = 256
#: the executor recorded when a run had nothing to compute
NO_EXECUTOR: dict[str, Any] = {"executor": "none", "workers": 0}


def run_case(scenario: Scenario) -> SimulationResult:
    """Run one case on its own (cases that cannot share a batch, or a batch that a
    case's inconsistent data stopped)."""
    return scenario.run()


def run_cases(scenarios: Sequence[Scenario]) -> list[tuple[SimulationResult | None, Any]]:
    """Run cases; ``(result, error)`` per case, in order. The place a sweep runs
    simulations.

    Consecutive cases that share their geometry and numerical options (masses, gains,
    initial states and references may differ) run in one call of the compiled closed
    loop (:func:`servoctc.simulate_batch`); a group that a case's invalid data stops is
    run case by case, so that only that case is recorded as invalid.
    """
    out: list[tuple[SimulationResult | None, Any]] = [(None, None)] * len(scenarios)
    for group in batch_groups(scenarios):
        if len(group) > 1:
            try:
                results = simulate_batch([scenarios[k] for k in group])
            except (ModelError, ConfigError):  # a case's data: run the group case by case
                results = None
            if results is not None:
                for k, res in zip(group, results, strict=True):
                    out[k] = (res, res.info.error)
                continue
        for k in group:
            try:
                out[k] = (run_case(scenarios[k]), None)
            except (ConvergenceError, SimulationError) as exc:
                out[k] = (exc.result, exc)
            except Exception as exc:  # recorded in the row (invalid, or a bug)
                out[k] = (None, exc)
    return out


def _row(
    sweep: Sweep,
    index: int,
    model: Any,
    result: SimulationResult | None,
    error: Any,
    cpu: float,
) -> dict[str, Any]:
    """The store row of case ``index``. ``error`` is the exception that stopped the case,
    or a batch's record of it (a :class:`~servoctc.simulation.run_info.RunError`), or
    None."""
    row: dict[str, Any] = {
        "case": index,
        "status": "success",
        "error_type": "",
        "error": "",
        "failed_at_s": math.nan,
    }
    values = sweep.case(index)
    row.update({k: scalar(values[k]) for k in sweep.parameters})
    if isinstance(error, RunError):
        row.update(status="failed", error_type=error.type, error=error.message, failed_at_s=error.t)
    elif isinstance(error, ConvergenceError | SimulationError):
        row.update(
            status="failed", error_type=type(error).__name__, error=str(error), failed_at_s=error.t
        )
    elif isinstance(error, ModelError | ConfigError):  # the case's values make no valid scenario
        row.update(
            status="invalid", error_type=type(error).__name__, error=" ".join(str(error).split())
        )
    elif error is not None:  # a bug must not stop the sweep either; it is recorded
        row.update(status="error", error_type=type(error).__name__, error=str(error))
    elif result is not None:
        try:
            if not (np.isfinite(result.q).all() and np.isfinite(result.u).all()):
                raise SimulationError("non-finite state or input in a completed run", t=math.nan)
            m = sweep.spec.metrics
            row.update(
                case_metrics(result, model, settle_tol=m.settle_tol, settle_hold=m.settle_hold)
            )
            row["cpu_time_s"] = cpu
        except SimulationError as exc:
            row.update(status="failed", error_type=type(exc).__name__, error=str(exc))
    base = model if model is not None else _base_model(sweep)
    cols = metric_columns(base)
    if row["status"] != "success":
        row = {**row, **failed_metrics(base)}
    order = [*ROW_COLUMNS, *sweep.parameters, *cols]
    return {c: row[c] for c in order}


_BASE_MODELS: dict[str, Any] = {}


def _base_model(sweep: Sweep) -> Any:
    """The model of the base scenario with the varied keys at their base values (for the
    columns of a case that has no model; case 0 itself may be invalid)."""
    key = sweep.definition_hash()
    if key not in _BASE_MODELS:
        _BASE_MODELS[key] = probe_scenario(sweep).model
    return _BASE_MODELS[key]


def _keep(sweep: Sweep, index: int, status: str) -> bool:
    sel = sweep.spec.store.trajectories
    if sel in ("all", "none"):
        return sel == "all"
    if sel == "failed":
        return status != "success"
    return index in sel


def run_chunk(
    task: tuple[Sweep, Sequence[int]],
) -> tuple[list[dict], list[tuple[int, Any]], dict[str, Any]]:
    """Worker function: the rows (and kept trajectories) of a chunk of case indices, and
    which path computed them (``{"chunked": cases, "per_case": cases, "reason": why
    the chunked path did not apply, or None}``).

    The chunk runs on the chunked fast path (:mod:`servoctc.sweep.fast`: the cases as
    arrays, one batch call, metrics vectorised) where the sweep allows it; the cases it
    hands back, and every case of a sweep it cannot express, run on the per-case path
    (:func:`run_chunk_per_case`). Rows come back in the order of ``indices``.
    """
    sweep, indices = task
    p = plan(sweep)
    fast_rows: list[dict] = []
    rest = [int(i) for i in indices]
    if isinstance(p, FastPlan):
        fast_rows, rest = run_fast(sweep, p, rest)
    rows, trajs = run_chunk_per_case((sweep, rest)) if rest else ([], [])
    by_case = {r["case"]: r for r in (*fast_rows, *rows)}
    info = {
        "chunked": len(fast_rows),
        "per_case": len(rows),
        "reason": None if isinstance(p, FastPlan) else p,
    }
    return [by_case[int(i)] for i in indices], trajs, info


def run_chunk_per_case(
    task: tuple[Sweep, Sequence[int]],
) -> tuple[list[dict], list[tuple[int, Any]]]:
    """The per-case path of a chunk: the rows (and kept trajectories) of its cases.

    Each case's scenario is built from its index (models are cached per process by
    :func:`servoctc.scenario.files.build_model`), then the chunk runs through
    :func:`run_cases`, in batches of the compiled loop where the cases allow.
    """
    sweep, indices = task
    built: list[tuple[int, Scenario | None, Any]] = []
    for i in map(int, indices):
        try:
            built.append((i, sweep.scenario(i), None))
        except Exception as exc:  # Model/ConfigError: invalid values; else: recorded
            built.append((i, None, exc))
    runnable = [(i, sc) for i, sc, _ in built if sc is not None]
    cpu0 = time.process_time()
    outcomes = dict(
        zip((i for i, _ in runnable), run_cases([sc for _, sc in runnable]), strict=True)
    )
    cpu = (time.process_time() - cpu0) / max(1, len(runnable))
    rows, trajs = [], []
    for i, sc, err in built:
        result, error = outcomes.get(i, (None, err))
        row = _row(sweep, i, None if sc is None else sc.model, result, error, cpu)
        rows.append(row)
        if result is not None and len(result) and _keep(sweep, i, row["status"]):
            trajs.append((i, result.to_xarray()))
    return rows, trajs


@dataclass(frozen=True)
class SweepReport:
    """What a :func:`run_sweep` call did."""

    store: Path
    n_cases: int
    already_done: int
    computed: int
    succeeded: int
    failed: int
    wall_time_s: float
    executor: dict[str, Any] = field(default_factory=dict)
    #: which path computed the cases of this run: ``{"chunked": cases, "per_case":
    #: cases, "reason": why the chunked path did not apply (None if it did)}``
    path: dict[str, Any] = field(default_factory=dict)

    @property
    def rate(self) -> float:
        """Cases computed per second of wall time."""
        return self.computed / self.wall_time_s if self.wall_time_s > 0 else math.nan

    @property
    def rate_per_worker(self) -> float:
        return self.rate / max(1, int(self.executor.get("workers", 1)))


def default_chunk_size(n: int, workers: int) -> int:
    """About four chunks per worker (``CHUNKS_PER_WORKER``), at most 256 cases per chunk
    (``MAX_CHUNK_SIZE``: a chunk is one batch call and one part file of the store, and
    the work a kill -9 can lose)."""
    return max(1, min(MAX_CHUNK_SIZE, math.ceil(n / (CHUNKS_PER_WORKER * max(1, workers)))))


def _open_store(sweep: Sweep, out: str | Path, overwrite: bool) -> SweepStore:
    """The sweep's store at ``out``, new or resumed (with the sweep file and the resolved
    base scenario beside the results)."""
    metrics = metric_columns(_base_model(sweep))
    extra = {"base_scenario.toml": sweep.base_scenario_toml()}
    if Path(sweep.source).is_file():
        extra["sweep.toml"] = Path(sweep.source).read_text()
    return SweepStore.create_or_resume(
        out,
        definition=sweep.definition(),
        definition_sha256=sweep.definition_hash(),
        n_cases=sweep.n_cases,
        parameters=list(sweep.parameters),
        metrics=metrics,
        extra_files=extra,
        overwrite=overwrite,
    )


def _run_chunks(
    sweep: Sweep,
    store: SweepStore,
    executor: Executor | None,
    chunks: list[list[int]],
    progress: Callable[[int, int], None] | None,
    *,
    already_done: int,
    out: str | Path,
) -> tuple[int, dict[str, Any]]:
    """Hand the chunks to the executor and write each chunk's rows (and kept
    trajectories) the moment it comes back; returns the number of cases computed and
    which path computed them (:attr:`SweepReport.path`)."""
    total = sum(len(c) for c in chunks)
    computed = 0
    path: dict[str, Any] = {"chunked": 0, "per_case": 0, "reason": None}
    if progress is not None:
        progress(0, total)
    if not chunks:
        return computed, path
    assert executor is not None
    results = executor.imap_unordered(run_chunk, [(sweep, c) for c in chunks])
    while True:
        try:
            rows, trajs, info = next(results)
        except StopIteration:
            break
        except Exception as exc:  # a worker died (killed, out of memory, ...)
            raise ServoctcError(
                f"the {executor.name} executor failed ({type(exc).__name__}: {exc}); the "
                f"{already_done + computed} finished cases are kept in {out}; run the "
                "same command again to resume"
            ) from exc
        for i, ds in trajs:
            store.write_trajectory(i, ds)
        store.write_rows(rows)
        computed += len(rows)
        path["chunked"] += info["chunked"]
        path["per_case"] += info["per_case"]
        path["reason"] = path["reason"] or info["reason"]
        if progress is not None:
            progress(computed, total)
    return computed, path


@contextlib.contextmanager
def _executor(given: Executor | None, needed: bool) -> Iterator[Executor | None]:
    """The executor to run on: ``given`` (left open), else, when there is work, a
    :class:`ProcessExecutor` on all cores that is closed at the end."""
    if given is not None:
        yield given
        return
    own = ProcessExecutor() if needed else None
    try:
        yield own
    finally:
        if own is not None:
            own.close()


def _report(
    store: SweepStore,
    sweep: Sweep,
    executor: Executor | None,
    *,
    already_done: int,
    computed: int,
    wall: float,
    path: dict[str, Any],
) -> SweepReport:
    """What the run did, counted from the store's rows (all runs of the sweep)."""
    df = store.read()
    ok = int((df["status"] == "success").sum()) if len(df) else 0
    return SweepReport(
        store=store.path,
        n_cases=sweep.n_cases,
        already_done=already_done,
        computed=computed,
        succeeded=ok,
        failed=len(df) - ok,
        wall_time_s=wall,
        executor=executor.describe() if executor is not None else dict(NO_EXECUTOR),
        path=path,
    )


def run_sweep(
    sweep: Sweep | str | Path,
    out: str | Path,
    *,
    executor: Executor | None = None,
    overwrite: bool = False,
    chunk_size: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SweepReport:
    """Run (or resume) a sweep into the store ``out``.

    Parameters
    ----------
    sweep : Sweep or path of a sweep file
    out : path
        The store folder: created, or resumed if it holds the same sweep (only the
        missing cases are computed). A different sweep's store is refused.
    executor : Executor, optional
        Default: a :class:`ProcessExecutor` on all cores (closed at the end).
    overwrite : bool
        Delete an existing store first.
    chunk_size : int, optional
        Cases per task; default :func:`default_chunk_size`.
    progress : callable(done, total), optional
        Called after each chunk with the cases computed so far in this call.
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    store = _open_store(sweep, out, overwrite)
    try:
        done = store.done()
        missing = [i for i in range(sweep.n_cases) if i not in done]
        with _executor(executor, needed=bool(missing)) as ex:
            size = chunk_size or default_chunk_size(len(missing), ex.workers if ex else 1)
            chunks = [missing[k : k + size] for k in range(0, len(missing), size)]
            t0 = time.perf_counter()
            computed, path = _run_chunks(
                sweep, store, ex, chunks, progress, already_done=len(done), out=out
            )
        wall = time.perf_counter() - t0
        report = _report(
            store, sweep, ex, already_done=len(done), computed=computed, wall=wall, path=path
        )
        store.finish(
            {
                "computed": computed,
                "wall_time_s": wall,
                "executor": report.executor,
                "chunk_size": size,
                "path": path,
            }
        )
        return report
    finally:
        store.close()


def columns(sweep: Sweep) -> list[str]:
    """All columns of the store's rows, in order."""
    return [*ROW_COLUMNS, *sweep.parameters, *metric_columns(sweep.scenario(0).model)]
