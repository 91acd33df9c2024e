"""CLI latency: whole processes, timed as a user feels them. Not a test; prints a table
and writes JSON to benchmarks/results/cli.json.

    .venv/bin/python benchmarks/bench_cli.py [--repeats 7] [--servoctc PATH]
                                             [--baseline PATH]

Every command is run ``--repeats`` times, interleaved (one round runs each command
once), after one warm-up round that also fills the compile cache; the table gives
medians, and each median's ratio to ``python -c "import numpy"`` measured in the same
rounds (the interpreter's own start-up with the lightest numeric import), so that the
figures of a loaded machine can be compared. ``--servoctc`` times another installation
(e.g. an older checkout's ``.venv/bin/servoctc``); ``--baseline`` times a second one side
by side in the same rounds (its rows are prefixed ``base:``, and the table adds the ratio
of each command's median to the baseline's). ``cpu`` is the median CPU time (user +
system) of the process, less sensitive than the wall time to other jobs on the machine.

The processes run with ``PYTHONDONTWRITEBYTECODE`` removed from their environment, as on
a user's machine: the warm-up round writes the bytecode caches (``__pycache__``), and
the timed rounds read them. With the variable set (some CI and sandbox shells set it),
every run compiles servoctc's ~70 modules from source again: about 0.2 s more per run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NUMPY = "python -c 'import numpy'"


def commands(servoctc: str, out: str, prefix: str = "") -> dict[str, list[str]]:
    return {
        f"{prefix}servoctc --help": [servoctc, "--help"],
        f"{prefix}servoctc run --no-figure": [
            servoctc,
            *("run", "--out", f"{out}/{prefix}a", "--no-figure", "-q"),
        ],
        f"{prefix}servoctc run": [servoctc, "run", "--out", f"{out}/{prefix}b", "-q"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--servoctc", default=str(Path(sys.executable).parent / "servoctc"))
    ap.add_argument("--baseline", default=None, help="a second servoctc, timed side by side")
    args = ap.parse_args()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory() as out:
        cmds = {NUMPY: [sys.executable, "-c", "import numpy"], **commands(args.servoctc, out)}
        if args.baseline:
            cmds.update(commands(args.baseline, out, "base: "))
        times: dict[str, list[float]] = {k: [] for k in cmds}
        cpu: dict[str, list[float]] = {k: [] for k in cmds}
        for rnd in range(args.repeats + 1):
            for name, cmd in cmds.items():
                r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                subprocess.run(cmd, check=True, capture_output=True, env=env)
                t1 = time.perf_counter()
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                if rnd:  # round 0 warms the caches (compile cache, file system, fonts)
                    times[name].append(t1 - t0)
                    cpu[name].append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
    base = statistics.median(times[NUMPY])
    rows = {
        k: {
            "median_s": statistics.median(v),
            "ratio_to_numpy": statistics.median(v) / base,
            "cpu_s": statistics.median(cpu[k]),
        }
        for k, v in times.items()
    }
    if args.baseline:
        for k, r in rows.items():
            if f"base: {k}" in rows:
                r["ratio_to_baseline"] = r["median_s"] / rows[f"base: {k}"]["median_s"]
    print(f"{'command':34s} {'median':>9s} {'x numpy':>8s} {'cpu':>8s} {'x base':>7s}")
    for k, r in rows.items():
        rb = f"{r['ratio_to_baseline']:7.2f}" if "ratio_to_baseline" in r else ""
        print(f"{k:34s} {r['median_s']:8.3f}s {r['ratio_to_numpy']:8.1f} {r['cpu_s']:7.3f}s {rb}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"({args.repeats} rounds; load average {load:.2f}; {platform.processor() or ''})")
    res = ROOT / "benchmarks" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "cli.json").write_text(
        json.dumps(
            {
                "servoctc": args.servoctc,
                "baseline": args.baseline,
                "repeats": args.repeats,
                "load": load,
                "rows": rows,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
