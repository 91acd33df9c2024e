"""``servoctc bench``: every method timed on a built-in scenario, interleaved over the
repeats (:func:`run_benchmark`; the methods and the rules are in the package docstring),
servoctc's own loops (the compiled batch, the compiled API, the bounded solver's rows),
and the compile times."""

from __future__ import annotations

import os
import statistics
import time
from typing import Any

import numpy as np

from .._core.bounds import WORK_BOUNDS
from ..backends.base import step_layout
from ..backends.compiled import library_for
from ..cases import acroboter_spatial
from ..cases.acroboter_planar import paper_scenario
from ..scenario.files import builtin_scenario
from ..simulation.metrics import ACTIVE_TOL
from ..solvers import Bounded
from .machine import floor_us, machine
from .methods import FSOLVE_WORST, python_loop, python_methods

__all__ = [
    "BENCH_MODELS",
    "BOUNDED_METHODS",
    "BOUNDED_SCENARIOS",
    "METHODS",
    "compile_times",
    "compiled_figures",
    "run_benchmark",
]


def _spatial(t_final: float | None = None):
    return acroboter_spatial.scenario(t_final=t_final)


#: the models ``servoctc bench --model`` times, each by its built-in scenario (``t_final``
#: None: the file's, 6 s for the paper, 8 s for the spatial task)
BENCH_MODELS = {"acroboter_planar": paper_scenario, "acroboter_spatial": _spatial}

#: CPU time per step of the compiled batch runs (us), see _compiled_batch
BATCH_CPU_US: list[float] = []

METHODS = ("paper_fd", "fsolve", "casadi_rootfinder", "vm", "compiled_api", "compiled_batch")

#: the built-in scenario of each bench model that the bounded solver's rows run
BOUNDED_SCENARIOS = {
    "acroboter_planar": "paper_bounded",
    "acroboter_spatial": "spatial_fast_bounded",
}

BOUNDED_METHODS = (
    "bounded_vm",
    "bounded_compiled_api",
    "bounded_active",
    "bounded_compiled_batch",
    "bounded_all_hard",
)


def _compiled_api(sc) -> tuple[np.ndarray, list[float], list[int]]:
    """The closed loop through the Python API (``ControlLoop.step``, ``plant.step``) on
    ``sc``'s backend (compiled unless ``sc`` says otherwise)."""
    return _api_loop(sc)[:3]


def _api_loop(sc) -> tuple[np.ndarray, list[float], list[int], np.ndarray]:
    """:func:`_compiled_api` and the inputs ``u`` of every row."""
    ctrl, plant = sc.controller(), sc.plant()
    loop = ctrl.loop(sc.reference, sc.qd0, sc.yd0)
    N = round(sc.t_final / sc.h)
    q, qdot = sc.q0.copy(), sc.qdot0.copy()
    Q, times, iters = np.empty((N + 1, sc.model.n)), [], []
    U = np.empty((N + 1, sc.model.l))
    clock = time.perf_counter
    for i in range(N + 1):
        Q[i] = q
        t0 = clock()
        s = loop.step(q, qdot)
        if i < N:
            q, qdot = plant.step(q, qdot, s.u, sc.h)
        times.append(clock() - t0)
        iters.append(s.iterations)
        U[i] = s.u
    return Q, times, iters, U


def _at_bound(sc, U: np.ndarray) -> np.ndarray:
    """Rows of ``U`` with an input at a bound of ``sc``'s Bounded solver (the rule of
    ``result.info.bounded["active"]``: ``ACTIVE_TOL`` relative)."""
    plan = sc.solver.plan(step_layout(sc.model))
    lo, hi = plan.lower, plan.upper
    at = np.zeros(U.shape, dtype=bool)
    for b in (lo, hi):
        fin = np.isfinite(b)  # an infinite bound is never active
        at[:, fin] |= np.abs(U[:, fin] - b[fin]) <= ACTIVE_TOL * (1 + np.abs(b[fin]))
    return np.any(at, axis=1)


def _bounded_rows(model: str, sc, repeats: int, Qnewton: np.ndarray, progress=None):
    """The bounded solver's rows (module docstring): ``(times, iterations, max_dq,
    scenario name, active steps)`` by method, interleaved over ``repeats``."""
    bsc = builtin_scenario(BOUNDED_SCENARIOS[model], t_final=sc.t_final)
    hard = sc.replace(solver=Bounded())
    bsc.run()  # compile (or find the cache) before timing
    hard.run()
    times: dict[str, list[float]] = {m: [] for m in BOUNDED_METHODS}
    iters: dict[str, list[int]] = {}
    dq: dict[str, float] = {}
    active = 0
    for r in range(repeats):
        if progress:
            progress(f"repeat {r + 1}/{repeats}: bounded")
        Qb, per_step, it_b, _ = _compiled_batch(bsc)
        times["bounded_compiled_batch"].append(per_step)
        iters["bounded_compiled_batch"], dq["bounded_compiled_batch"] = it_b, 0.0
        Q, ts, it, U = _api_loop(bsc)
        mask = _at_bound(bsc, U)
        active = int(mask.sum())
        times["bounded_compiled_api"] += ts
        times["bounded_active"] += [t for t, a in zip(ts, mask, strict=True) if a]
        iters["bounded_compiled_api"] = it
        iters["bounded_active"] = [i for i, a in zip(it, mask, strict=True) if a]
        dq["bounded_compiled_api"] = dq["bounded_active"] = float(np.abs(Q - Qb).max())
        Q, ts, it, _ = _api_loop(bsc.replace(backend="vm"))
        times["bounded_vm"] += ts
        iters["bounded_vm"], dq["bounded_vm"] = it, float(np.abs(Q - Qb).max())
        Q, ts, it, _ = _api_loop(hard)
        times["bounded_all_hard"] += ts
        iters["bounded_all_hard"] = it
        dq["bounded_all_hard"] = float(np.abs(Q - Qnewton).max())
    if not active:  # pragma: no cover - the scenarios are built so that bounds bind
        times.pop("bounded_active")
    return times, iters, dq, bsc.name, active


def _compiled_batch(sc) -> tuple[np.ndarray, float, list[int], float]:
    """The C loop alone (one call over all rows), and simulate() end to end. The loop's
    CPU time per step (``time.process_time``, blind to other processes sharing the cores)
    is appended to :data:`BATCH_CPU_US`."""
    ctrl, plant = sc.controller(), sc.plant()
    N = round(sc.t_final / sc.h)
    p_all = np.ascontiguousarray(sc.reference(np.arange(N + 2) * sc.h))
    d = ctrl.initial_state(sc.qd0, sc.yd0, p0=p_all[0])
    cl = ctrl.backend.closed_loop(ctrl.spec, plant.spec)
    Q, Qd = np.full((N + 1, sc.model.n), np.nan), np.full((N + 1, sc.model.n), np.nan)
    Z = np.empty((N + 2, ctrl.nz))
    Z[0], Q[0], Qd[0] = d.z, sc.q0, sc.qdot0
    it = np.zeros(N + 1, dtype=np.intc)
    r, ts = np.empty(N + 1), np.empty(N + 1)
    c0, t0 = time.process_time(), time.perf_counter()
    done, fail = cl.run(0, N + 1, N, p_all, Q, Qd, Z, it, r, ts)
    loop_s = time.perf_counter() - t0
    BATCH_CPU_US.append((time.process_time() - c0) / (N + 1) * 1e6)
    if fail is not None:
        raise RuntimeError(f"compiled loop failed at row {done}")
    t0 = time.perf_counter()
    sc.run()
    e2e = time.perf_counter() - t0
    return Q, loop_s / (N + 1), it.tolist(), e2e


def compile_times(factory=paper_scenario) -> dict[str, float]:
    """First compile into an empty cache, then a cache hit from a freshly built model (so
    the lookup regenerates and hashes the sources, as a new process does); ``factory()``
    makes the scenario (default the paper's)."""
    import tempfile

    old = os.environ.get("SERVOCTC_CACHE_DIR")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["SERVOCTC_CACHE_DIR"] = tmp
        try:
            out = {}
            for key in ("first_compile_s", "cache_hit_s"):
                sc = factory()
                ctrl, plant = sc.controller(), sc.plant()
                t0 = time.perf_counter()
                lib = library_for(ctrl.model, plant.model, memo=False)
                out[key] = time.perf_counter() - t0
                out[key.replace("_s", "_compiled")] = bool(lib.info.compiled)
        finally:
            if old is None:
                os.environ.pop("SERVOCTC_CACHE_DIR", None)
            else:
                os.environ["SERVOCTC_CACHE_DIR"] = old
    return out


def compiled_figures(sc, repeats: int) -> dict[str, Any]:
    """The compiled backend alone on scenario ``sc``: batch and per-step API step times
    (median, us), Newton iterations and the 8-s (6-s) run end to end (ms)."""
    sc.run()  # compile (or find the cache) before timing
    batch, api, e2e, its = [], [], [], []
    BATCH_CPU_US.clear()
    for _ in range(repeats):
        _Q, per_step, it_b, t_e2e = _compiled_batch(sc)
        batch.append(per_step)
        e2e.append(t_e2e)
        its = it_b
        api += _compiled_api(sc)[1]
    return {
        "scenario": sc.name,
        "compiled_batch_step_us": statistics.median(batch) * 1e6,
        "compiled_batch_cpu_us": statistics.median(BATCH_CPU_US),
        "compiled_api_step_us": statistics.median(api) * 1e6,
        "newton_iterations_mean": float(np.mean(its)),
        "end_to_end_ms": statistics.median(e2e) * 1e3,
    }


def run_benchmark(
    repeats: int = 5,
    t_final: float | None = None,
    progress=None,
    model: str = "acroboter_planar",
) -> dict[str, Any]:
    """Time every method on the built-in scenario of ``model`` (:data:`BENCH_MODELS`); the
    dict ``servoctc bench --json`` prints. For a model other than the paper's, ``planar``
    holds the paper scenario's compiled figures and compile times from the same run."""
    if model not in BENCH_MODELS:
        from .._core.errors import ConfigError

        raise ConfigError(
            f"bench: model={model!r} is invalid; expected one of {', '.join(BENCH_MODELS)}"
        )
    WORK_BOUNDS["bench.repeats"].check("bench", "repeats", repeats)
    factory = BENCH_MODELS[model]
    sc = factory(t_final=t_final)
    meths = python_methods(sc)
    times: dict[str, list[float]] = {m: [] for m in METHODS}
    iters: dict[str, list[int]] = {}
    dq: dict[str, float] = {}
    e2e: list[float] = []
    Qref = Qapi = None
    sc.run()  # compile (or find the cache) before timing
    BATCH_CPU_US.clear()
    for r in range(repeats):
        Qb, per_step, it_b, t_e2e = _compiled_batch(sc)
        Qref = Qb if Qref is None else Qref
        times["compiled_batch"].append(per_step)
        iters["compiled_batch"] = it_b
        e2e.append(t_e2e)
        Q, ts, it = _compiled_api(sc)
        times["compiled_api"] += ts
        iters["compiled_api"], dq["compiled_api"] = it, float(np.abs(Q - Qref).max())
        Qapi = Q
        for name, (solve, plant) in meths.items():
            if progress:
                progress(f"repeat {r + 1}/{repeats}: {name}")
            Q, ts, it = python_loop(sc, solve, plant)
            times[name] += ts
            iters[name], dq[name] = it, float(np.abs(Q - Qref).max())
    btimes, biters, bdq, bname, bactive = _bounded_rows(model, sc, repeats, Qapi, progress)
    mean_it = float(np.mean(iters["compiled_batch"]))
    floor, floor_info = floor_us(sc, mean_it)
    base = statistics.median(times["paper_fd"])
    out: dict[str, Any] = {
        "machine": machine(),
        "model": model,
        "scenario": sc.name,
        "repeats": repeats,
    }
    out["methods"] = {}
    for m in METHODS:
        med = statistics.median(times[m])
        entry = {
            "step_us": med * 1e6,
            "speedup_vs_paper_fd": base / med,
            "newton_iterations_mean": float(np.mean(iters[m])) if m in iters else None,
            "max_dq_m": dq.get(m, 0.0),
        }
        if m == "compiled_batch":
            # wall time counts the time other processes hold the core; CPU time does not
            entry["cpu_us"] = statistics.median(BATCH_CPU_US)
        if m == "fsolve":
            entry["note"] = "newton_iterations_mean counts fsolve's function evaluations"
            entry["max_final_residual"] = FSOLVE_WORST[0]
        out["methods"][m] = entry
    for m, ts in btimes.items():
        med = statistics.median(ts)
        out["methods"][m] = {
            "step_us": med * 1e6,
            "speedup_vs_paper_fd": base / med,
            "newton_iterations_mean": float(np.mean(biters[m])),
            "max_dq_m": bdq[m],
            "scenario": sc.name if m == "bounded_all_hard" else bname,
            **({"steps": bactive} if m == "bounded_active" else {}),
        }
    out["bounded_scenario"] = bname
    out["end_to_end_ms"] = statistics.median(e2e) * 1e3
    out["compile"] = compile_times(factory)
    out["floor_us"] = floor
    out["floor"] = {**floor_info, "newton_iterations_mean": mean_it}
    if model != "acroboter_planar":
        if progress:
            progress("planar figures")
        out["planar"] = {
            **compiled_figures(paper_scenario(), repeats),
            "compile": compile_times(paper_scenario),
        }
    return out
