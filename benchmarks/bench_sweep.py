"""Sweep throughput on the paper Monte Carlo (``scenarios/paper_montecarlo.toml``): cases
per second per core through the sweep runner, serially and on two local processes, the
compiled loop's own time per case, and the ratio of the two. Not a test; prints a table.

    .venv/bin/python benchmarks/bench_sweep.py [--samples 10000] [--workers 2] [--repeats 1]

* ``serial``: :func:`servoctc.sweep.run_sweep` with a ``SerialExecutor`` over the whole
  Monte Carlo (``--samples`` cases; the sweep file's other settings unchanged, its
  ``[store]`` too), after a warm-up sweep of a few cases in the same process (the model
  built, the compiled library loaded);
* ``processes``: the same with a ``ProcessExecutor(--workers)``, warmed up by a sweep of
  a few cases per worker first; ``per core`` is the rate divided by the workers, and
  ``x serial`` the rate over the serial rate;
* ``CPU``: the CPU time of the main process and (read from ``/proc``) of the workers
  during the timed sweep, per case: unlike the wall times it hardly depends on what
  else the machine runs; ``x serial (CPU)`` is the speed-up over serial that idle cores
  would give (``workers x serial CPU per case / CPU per case``);
* ``compiled loop``: the backend's batch call alone (``simulate_batch`` of the compiled
  backend: the C loop over every case of a batch and the marshalling of its parameter
  structs, nothing else), over the first ``--loop-cases`` cases of the sweep, the
  median of ``--loop-repeats`` calls, divided by the cases (wall and CPU). ``ratio`` is
  the wall time per case per core over the loop's wall time per case, ``CPU ratio`` the
  CPU time per case over the loop's CPU time per case.

The script uses only APIs that exist before and after the chunked fast path (issue 17),
so a before/after comparison runs the same file against two checkouts one right after
the other, e.g. ``/work/main/.venv/bin/python benchmarks/bench_sweep.py`` then
``.venv/bin/python benchmarks/bench_sweep.py``. The machine is shared: the load average
is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _write_sweep(tmp: Path, samples: int, name: str) -> Path:
    text = (ROOT / "scenarios" / "paper_montecarlo.toml").read_text()
    text, n = re.subn(r"(?m)^samples\s*=\s*\d+", f"samples = {samples}", text)
    assert n == 1, "paper_montecarlo.toml: no samples line"
    path = tmp / f"{name}.toml"
    path.write_text(text)
    return path


def _loop_time(sweep, n: int, repeats: int) -> tuple[float, int]:
    """Seconds per case of the compiled backend's batch call alone (median of
    ``repeats`` calls over the first ``n`` cases), and the cases it ran."""
    import servoctc.backends.compiled.backend as cb
    from servoctc.scenario.batch import simulate_batch

    scenarios = [sweep.scenario(i) for i in range(n)]
    inner = cb.simulate_batch
    spent: list[float] = []
    spent_cpu: list[float] = []

    def timed(*args, **kw):
        t0, c0 = time.perf_counter(), time.process_time()
        out = inner(*args, **kw)
        spent.append(time.perf_counter() - t0)
        spent_cpu.append(time.process_time() - c0)
        return out

    cb.simulate_batch = timed
    try:
        simulate_batch(scenarios[:2])  # warm
        spent.clear()
        spent_cpu.clear()
        for _ in range(repeats):
            simulate_batch(scenarios)
    finally:
        cb.simulate_batch = inner
    if len(spent) != repeats:
        raise RuntimeError("the compiled backend's batch call was not used")
    return statistics.median(spent) / n, statistics.median(spent_cpu) / n, n


def _cpu_of(pids: list[int]) -> float:
    """CPU seconds (user + system) the processes ``pids`` have used so far (Linux)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0
    for pid in pids:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        total += int(fields[11]) + int(fields[12])  # utime, stime (fields 14, 15)
    return total / tick


def main() -> None:
    from servoctc.sweep import ProcessExecutor, SerialExecutor, SweepStore, load_sweep, run_sweep

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000, help="Monte Carlo cases")
    ap.add_argument("--workers", type=int, default=2, help="processes of the parallel run")
    ap.add_argument("--repeats", type=int, default=1, help="rounds; the best rate is kept")
    ap.add_argument("--loop-cases", type=int, default=256, help="cases of the loop timing")
    ap.add_argument("--loop-repeats", type=int, default=5)
    ap.add_argument("--skip-processes", action="store_true")
    args = ap.parse_args()

    import servoctc

    load0 = os.getloadavg()
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    try:
        shutil.copy(ROOT / "scenarios" / "paper.toml", tmp / "paper.toml")
        sweep = load_sweep(_write_sweep(tmp, args.samples, "mc"))
        warm = load_sweep(_write_sweep(tmp, 4 * args.workers, "warm"))
        best: dict[str, tuple[float, float, int, float, float]] = {}

        def timed(label, ex, r):
            run_sweep(warm, tmp / f"warm-{label}-{r}", executor=ex)
            pool = getattr(ex, "_pool", None)
            pids = [] if pool is None else list(pool._processes)
            t0, c0, w0 = time.perf_counter(), time.process_time(), _cpu_of(pids)
            rep = run_sweep(sweep, tmp / f"store-{label}-{r}", executor=ex)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            wcpu = _cpu_of(pids) - w0
            df = SweepStore.open(tmp / f"store-{label}-{r}").read()
            assert len(df) == args.samples, (len(df), args.samples)
            path = (SweepStore.open(tmp / f"store-{label}-{r}").meta["runs"][-1]).get("path")
            rate = rep.computed / wall
            ok = int((df["status"] == "success").sum())
            print(
                f"  round {r}: {label}: {rep.computed} cases in {wall:.2f} s = {rate:.1f} "
                f"cases/s ({ok} succeeded){'' if path is None else f'; path {path}'}",
                flush=True,
            )
            if label not in best or rate > best[label][0]:
                best[label] = (rate, wall, ex.workers, cpu / rep.computed, wcpu / rep.computed)
            return df

        frames = {}
        for r in range(args.repeats):
            with SerialExecutor() as ex:
                frames["serial"] = timed("serial", ex, r)
            if not args.skip_processes:
                with ProcessExecutor(args.workers) as ex:
                    frames["processes"] = timed("processes", ex, r)
        loop, loop_cpu, n_loop = _loop_time(
            sweep, min(args.loop_cases, args.samples), args.loop_repeats
        )
        if "processes" in frames:  # the executors computed the same rows
            cols = [c for c in frames["serial"].columns if c not in ("wall_time_s", "cpu_time_s")]
            a, b = frames["serial"][cols], frames["processes"][cols]
            assert a.equals(b), "serial and processes stores differ"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    load1 = os.getloadavg()

    print()
    print(
        f"servoctc {servoctc.__version__} at {servoctc.__file__}; paper Monte Carlo, "
        f"{args.samples} cases, t_final = 6 s, h = 0.01 s (600 steps a case)"
    )
    print(f"load average before: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}; ", end="")
    print(f"after: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}; cores: {os.cpu_count()}")
    print(
        f"compiled loop alone: {loop * 1e3:.3f} ms a case wall, {loop_cpu * 1e3:.3f} ms CPU "
        f"({loop / 600 * 1e6:.2f} us a step; median of {args.loop_repeats} batch calls over "
        f"{n_loop} cases)"
    )
    print(
        f"{'executor':10s} {'workers':>7s} {'wall s':>8s} {'cases/s':>8s} {'per core':>9s} "
        f"{'x serial':>8s} {'ratio':>6s} {'CPU ms/case':>11s} {'CPU ratio':>9s} "
        f"{'x serial (CPU)':>14s}"
    )
    s_rate, s_cpu = best["serial"][0], best["serial"][3]
    for label, (rate, wall, w, cpu, wcpu) in best.items():
        per_case = w / rate  # seconds of a core per case
        all_cpu = cpu + wcpu  # the main process and the workers
        print(
            f"{label:10s} {w:7d} {wall:8.2f} {rate:8.1f} {rate / w:9.1f} {rate / s_rate:8.2f} "
            f"{per_case / loop:6.2f} {all_cpu * 1e3:11.3f} {all_cpu / loop_cpu:9.2f} "
            f"{w * s_cpu / all_cpu:14.2f}"
        )
    print(
        "ratio: wall time per case per core over the compiled loop's own wall time per case\n"
        "CPU ms/case: CPU time of the main process and the workers per case (load-independent)"
        "\nCPU ratio: CPU ms/case over the compiled loop's own CPU time per case\n"
        "x serial (CPU): the speed-up on idle cores the CPU times allow, workers x serial CPU "
        "per case / CPU per case of main process and workers"
    )


if __name__ == "__main__":
    main()
