"""Sweep throughput: six-second paper simulations per second per core through the sweep
runner, serial vs local processes vs a Dask LocalCluster, and the projected time of a
10,000-case Monte Carlo sweep. Not a test; prints a table.

    .venv/bin/python benchmarks/bench_sweep.py [--cases N] [--workers W] [--mc 10000]

Each executor is started and warmed (its workers import servoctc and build the model)
before the timed sweep, so the rates are steady-state; the start-up times are printed
separately. ``bare run`` is ``Scenario.run()`` in a loop without the sweep machinery:
the difference to ``serial`` is the runner's overhead (case build, metrics, store).
The machine is shared: the load average is printed with the results, and each executor
is measured in ``--repeats`` interleaved rounds, keeping its best rate.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SWEEP = """
name = "bench: paper Monte Carlo"
base = "paper.toml"
seed = 1
samples = {n}
[draws]
model.parameters.m_su = {{ dist = "uniform", low = -0.2, high = 0.2, mode = "relative" }}
initial_state.q0.z2 = {{ dist = "normal", mean = 0.0, std = 0.005, mode = "offset" }}
"""


def main() -> None:
    from servoctc.sweep import (
        DaskExecutor,
        ProcessExecutor,
        SerialExecutor,
        SweepStore,
        load_sweep,
        run_sweep,
    )

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40, help="cases per parallel executor")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--mc", type=int, default=10_000, help="Monte Carlo size to project")
    ap.add_argument("--repeats", type=int, default=2, help="rounds; the best rate is kept")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    try:
        shutil.copy(ROOT / "scenarios" / "paper.toml", tmp / "paper.toml")

        def make_sweep(n: int):
            (tmp / f"sweep-{n}.toml").write_text(SWEEP.format(n=n))
            return load_sweep(tmp / f"sweep-{n}.toml")

        n_serial = max(4, args.cases // 2)
        sweep = make_sweep(n_serial)
        scenarios = [sweep.scenario(i) for i in range(n_serial)]
        scenarios[0].run()  # warm
        t0, c0 = time.perf_counter(), time.process_time()
        for s in scenarios:
            s.run()
        bare = n_serial / (time.perf_counter() - t0)
        bare_cpu = n_serial / (time.process_time() - c0)
        rows = [("bare run (no sweep machinery)", 1, bare, 0.0, n_serial, bare_cpu)]
        warm = make_sweep(2 * args.workers)

        best: dict[str, tuple] = {}

        def timed(label, make, n_cases, r):
            t0 = time.perf_counter()
            ex = make()
            run_sweep(warm, tmp / f"warm-{label}-{r}", executor=ex, chunk_size=1)  # warm up
            startup = time.perf_counter() - t0
            rep = run_sweep(make_sweep(n_cases), tmp / f"store-{label}-{r}", executor=ex)
            ex.close()
            df = SweepStore.open(tmp / f"store-{label}-{r}").read()
            cpu_rate = 1.0 / float(df["cpu_time_s"].median())
            row = (label, ex.workers, rep.rate, startup, rep.computed, cpu_rate)
            if label not in best or row[2] > best[label][2]:
                best[label] = row
            print(f"  round {r}: {label}: {rep.rate:.2f} sims/s", flush=True)

        for r in range(args.repeats):  # rounds, so that load changes hit every executor
            timed("serial", SerialExecutor, n_serial, r)
            timed("processes", lambda: ProcessExecutor(args.workers), args.cases, r)
            timed("dask LocalCluster", lambda: DaskExecutor(n_workers=args.workers), args.cases, r)
        rows += list(best.values())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    load = os.getloadavg()
    print(
        f"paper scenario, t_final = 6 s, h = 0.01 s (601 controller steps), {args.workers} workers"
    )
    print(f"load average during the run: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(
        f"{'executor':30s} {'workers':>7s} {'cases':>6s} {'sims/s':>7s} {'per core':>8s} "
        f"{'startup s':>9s} {'sims/CPU-s':>10s}"
    )
    for label, w, rate, startup, n, cpu_rate in rows:
        print(
            f"{label:30s} {w:7d} {n:6d} {rate:7.2f} {rate / w:8.2f} {startup:9.2f} {cpu_rate:10.2f}"
        )
    print("sims/CPU-s: simulations per CPU-second of a worker (median case; load-independent)")
    for label, w, rate, _, _, cpu_rate in rows[1:]:
        print(
            f"projected {args.mc}-case Monte Carlo sweep, {label} x {w}: "
            f"{args.mc / rate:.0f} s ({args.mc / rate / 60:.1f} min) at the measured rate; "
            f"{args.mc / (cpu_rate * w):.0f} s on {w} idle cores"
        )


if __name__ == "__main__":
    main()
