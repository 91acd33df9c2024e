"""Benchmark of the closed-loop step on the paper scenario: servoctc's backends against
the numerics of the paper and the tools a user would pick instead.

A benchmark, never a test: ``servoctc bench`` or ``make bench``; ``servoctc bench --model
acroboter_spatial`` times the spatial ACROBOTER's 8-s task the same way and adds the paper
scenario's compiled figures and compile times from the same run (``"planar"``).

Every method runs the whole 6-s paper scenario in closed loop (controller to ``||F||_inf <=
1e-10`` plus one RK4 plant step per control step) ``repeats`` times, interleaved so that
machine noise hits all methods alike. ``step_us`` is the median over all steps and repeats
of the wall time of one closed-loop step; for ``compiled_batch`` (the whole run in one C
call) it is the run's time divided by its steps, median over repeats. Each method's
trajectory is compared with the compiled one (``max_dq_m``) so that no method is timed on a
different problem.

Methods:

``paper_fd``
    Newton with a forward-difference Jacobian and ``numpy.linalg.solve``, as in the paper;
    the residual of eq. (8) is the CasADi function called with numpy arguments (what a
    straightforward Python implementation does).
``fsolve``
    ``scipy.optimize.fsolve`` (MINPACK hybrj, given the exact Jacobian: with its own
    finite differences, hybrd stalls at residuals near 1e-2 on this badly scaled system)
    on the same residual, ``xtol=1e-13``.
``casadi_rootfinder``
    ``casadi.rootfinder("newton")`` with the exact Jacobian, called once per step.
``vm``
    servoctc, CasADi virtual machine, exact Jacobian, buffered calls.
``compiled_api``
    servoctc, compiled backend, one ``ControlLoop.step`` and one ``BaumgartePlant.step``
    per control step through the Python API.
``compiled_batch``
    servoctc, compiled backend, the whole closed loop in one call of the C runtime.

The bounded step solver (:class:`~servoctc.solvers.Bounded`, issue 13) on the model's
bounded scenario (:data:`BOUNDED_SCENARIOS`: ``paper_bounded``, the paper's task with
cables that cannot push, for the planar model; ``spatial_fast_bounded`` for the spatial
one), its trajectories compared with that scenario's compiled batch run:

``bounded_vm``, ``bounded_compiled_api``, ``bounded_compiled_batch``
    as ``vm``, ``compiled_api``, ``compiled_batch`` above, every step;
``bounded_active``
    the ``bounded_compiled_api`` steps on which a bound is active (an input at a bound
    to 1e-9 relative), where the inner QP works;
``bounded_all_hard``
    ``Bounded()`` (every servo-constraint hard, no bound: Newton's problem) on the
    model's own scenario through the compiled API, against ``compiled_api``'s
    trajectory: the price of the bounded solver where it reduces to Newton.

The arithmetic floor counts the flops of one step (CasADi instructions of F and dF/dz per
Newton iteration, LU ``2/3 n^3`` and the solves, four KKT evaluations and solves of the
plant) and divides by the machine's dense-LU throughput measured with LAPACK
(``scipy.linalg.lu_factor`` on a 400 x 400 matrix): a lower bound no implementation of
this algorithm beats on this machine.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from typing import Any

import numpy as np

from ._core.fastcall import FastFunction
from ._version import __version__
from .backends.base import step_layout
from .backends.compiled import library_for
from .control import BaumgartePlant, DesiredState
from .models import acroboter_spatial
from .models.acroboter_planar import paper_scenario
from .scenario.files import builtin_scenario
from .simulation.metrics import ACTIVE_TOL
from .solvers import Bounded

__all__ = ["BENCH_MODELS", "machine", "run_benchmark"]


def _spatial(t_final: float | None = None):
    return acroboter_spatial.scenario(t_final=t_final)


#: the models ``servoctc bench --model`` times, each by its built-in scenario (``t_final``
#: None: the file's, 6 s for the paper, 8 s for the spatial task)
BENCH_MODELS = {"acroboter_planar": paper_scenario, "acroboter_spatial": _spatial}

#: the largest final residual fsolve reached (MINPACK stops on a step criterion, so it may
#: stop short of 1e-10 when "not making good progress")
FSOLVE_WORST = [0.0]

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


def machine() -> dict[str, Any]:
    """CPU, cores and versions, for the record."""
    import casadi
    import scipy

    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "load_1min": round(load, 2),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "casadi": casadi.__version__,
        "servoctc": __version__,
        "platform": platform.platform(),
    }


def _python_loop(sc, solve, plant) -> tuple[np.ndarray, list[float], list[int]]:
    """The closed loop with ``solve(z_i, q, qdot, p_next) -> (z_next, iterations)``."""
    ctrl = sc.controller()
    N = round(sc.t_final / sc.h)
    p_all = sc.reference(np.arange(N + 2) * sc.h)
    z = ctrl.initial_state(sc.qd0, sc.yd0, p0=p_all[0]).z
    q, qdot = sc.q0.copy(), sc.qdot0.copy()
    n, l = sc.model.n, sc.model.l
    Q, times, iters = np.empty((N + 1, n)), [], []
    clock = time.perf_counter
    for i in range(N + 1):
        Q[i] = q
        t0 = clock()
        z, it = solve(z, q, qdot, p_all[i + 1])
        if i < N:
            q, qdot = plant(q, qdot, z[2 * n : 2 * n + l])
        times.append(clock() - t0)
        iters.append(it)
    return Q, times, iters


def _methods(sc) -> dict[str, Any]:
    import casadi as ca
    from scipy.optimize import fsolve

    md, tol = sc.model, sc.solver.tol
    vm_ctrl = sc.replace(backend="vm").controller()
    vm_plant = BaumgartePlant(md, sc.baumgarte, backend="vm")
    F_plain = vm_ctrl.residual_function  # called with numpy: DM conversions, as a user would
    n = md.n
    fixed = (vm_ctrl.KP, vm_ctrl.KD, sc.h)
    step_plain = vm_plant.step_function

    def plant_plain(q, qdot, u):
        q1, v1 = step_plain(q, qdot, u, sc.h)
        return np.array(q1).ravel(), np.array(v1).ravel()

    def paper_fd(z, q, qdot, p):
        args = (z[:n], z[n : 2 * n], q, qdot, p, *fixed)
        for it in range(sc.solver.max_iter + 1):
            F = np.array(F_plain(z, *args)).ravel()
            if np.max(np.abs(F)) <= tol:
                return z, it
            dz = sc.solver.fd_step * np.maximum(1.0, np.abs(z))
            J = np.empty((z.size, z.size))
            for j in range(z.size):
                zp = z.copy()
                zp[j] += dz[j]
                J[:, j] = (np.array(F_plain(zp, *args)).ravel() - F) / dz[j]
            z = z - np.linalg.solve(J, F)
        raise RuntimeError("paper_fd did not converge")

    fastF = FastFunction(vm_ctrl.residual_function)
    fastFJ = FastFunction(vm_ctrl.residual_jacobian_function)
    fsolve_worst = FSOLVE_WORST

    def fsolve_step(z, q, qdot, p):
        args = (z[:n].copy(), z[n : 2 * n].copy(), q, qdot, p, *fixed)
        sol, info, _ier, msg = fsolve(
            lambda x: fastF(x, *args)[0].copy(),
            z,
            fprime=lambda x: fastFJ(x, *args)[1].copy(),
            xtol=1e-13,
            full_output=True,
        )
        r = float(np.max(np.abs(info["fvec"])))
        fsolve_worst[0] = max(fsolve_worst[0], r)
        if r > 1e-6:
            raise RuntimeError(f"fsolve: {msg} (residual {r:.3g})")
        return sol, int(info["nfev"])

    zs = ca.MX.sym("z", vm_ctrl.nz)
    ps = ca.MX.sym("par", 4 * n + md.l)
    Fm = F_plain(
        zs, ps[:n], ps[n : 2 * n], ps[2 * n : 3 * n], ps[3 * n : 4 * n], ps[4 * n :], *fixed
    )
    rf = ca.rootfinder(
        "rf",
        "newton",
        ca.Function("g", [zs, ps], [Fm]),
        {"abstol": tol, "max_iter": sc.solver.max_iter, "error_on_fail": True},
    )

    def rootfinder_step(z, q, qdot, p):
        par = np.concatenate([z[:n], z[n : 2 * n], q, qdot, p])
        out = rf(z, par)
        return np.array(out).ravel(), int(rf.stats()["iter_count"]) if rf.stats() else -1

    def vm_step(z, q, qdot, p):
        d = DesiredState(z[:n], z[n : 2 * n], z[2 * n : 2 * n + md.l], z[2 * n + md.l :])
        s = vm_ctrl.step(d, q, qdot, p)
        return s.desired.z, s.iterations

    return {
        "paper_fd": (paper_fd, plant_plain),
        "fsolve": (fsolve_step, plant_plain),
        "casadi_rootfinder": (rootfinder_step, plant_plain),
        "vm": (vm_step, lambda q, v, u: vm_plant.step(q, v, u, sc.h)),
    }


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


def _floor_us(sc, iters: float) -> tuple[float, dict[str, float]]:
    """Flops of one step with ``iters`` Newton updates, at LAPACK's LU throughput."""
    import scipy.linalg

    ctrl, plant = sc.replace(backend="vm").controller(), sc.replace(backend="vm").plant()
    nz, nk = ctrl.nz, sc.model.n + sc.model.m
    fj = ctrl.parametric_residual_jacobian_function.n_instructions()
    kkt = plant.parametric_kkt_function.n_instructions()
    lu = lambda k: 2 / 3 * k**3 + 2 * k**2  # noqa: E731
    A = np.random.default_rng(0).standard_normal((400, 400))
    reps = []
    for _ in range(7):
        t0 = time.perf_counter()
        scipy.linalg.lu_factor(A)
        reps.append(time.perf_counter() - t0)
    gflops = (2 / 3 * 400**3) / statistics.median(reps) / 1e9
    flops = (iters + 1) * fj + iters * lu(nz) + 4 * (kkt + lu(nk))
    return flops / (gflops * 1e9) * 1e6, {
        "lapack_lu_gflops": gflops,
        "flops_per_step": flops,
        "instructions_F_and_J": fj,
        "instructions_kkt": kkt,
        "nz": nz,
    }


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
        from ._core.errors import ConfigError

        raise ConfigError(
            f"bench: model={model!r} is invalid; expected one of {', '.join(BENCH_MODELS)}"
        )
    factory = BENCH_MODELS[model]
    sc = factory(t_final=t_final)
    meths = _methods(sc)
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
            Q, ts, it = _python_loop(sc, solve, plant)
            times[name] += ts
            iters[name], dq[name] = it, float(np.abs(Q - Qref).max())
    btimes, biters, bdq, bname, bactive = _bounded_rows(model, sc, repeats, Qapi, progress)
    mean_it = float(np.mean(iters["compiled_batch"]))
    floor, floor_info = _floor_us(sc, mean_it)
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
