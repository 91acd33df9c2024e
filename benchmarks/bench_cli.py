"""CLI latency: whole processes, timed as a user feels them. Not a test; prints a table
and writes JSON to benchmarks/results/cli.json.

    .venv/bin/python benchmarks/bench_cli.py [--repeats 7] [--servoctc PATH]

Every command is run ``--repeats`` times, interleaved (one round runs each command
once), after one warm-up round that also fills the compile cache; the table gives
medians, and each median's ratio to ``python -c "import numpy"`` measured in the same
rounds (the interpreter's own start-up with the lightest numeric import), so that the
figures of a loaded machine can be compared. ``--servoctc`` times another installation
(e.g. an older checkout's ``.venv/bin/servoctc``) side by side.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commands(servoctc: str, out: str) -> dict[str, list[str]]:
    return {
        "python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
        "servoctc --help": [servoctc, "--help"],
        "servoctc run --no-figure": [servoctc, "run", "--out", f"{out}/a", "--no-figure", "-q"],
        "servoctc run": [servoctc, "run", "--out", f"{out}/b", "-q"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--servoctc", default=str(Path(sys.executable).parent / "servoctc"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as out:
        cmds = commands(args.servoctc, out)
        times: dict[str, list[float]] = {k: [] for k in cmds}
        for rnd in range(args.repeats + 1):
            for name, cmd in cmds.items():
                t0 = time.perf_counter()
                subprocess.run(cmd, check=True, capture_output=True)
                if rnd:  # round 0 warms the caches (compile cache, file system, fonts)
                    times[name].append(time.perf_counter() - t0)
    base = statistics.median(times["python -c 'import numpy'"])
    rows = {
        k: {"median_s": statistics.median(v), "ratio_to_numpy": statistics.median(v) / base}
        for k, v in times.items()
    }
    print(f"{'command':28s} {'median':>9s} {'x numpy':>8s}")
    for k, r in rows.items():
        print(f"{k:28s} {r['median_s']:8.3f}s {r['ratio_to_numpy']:8.1f}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"({args.repeats} rounds; load average {load:.2f}; {platform.processor() or ''})")
    res = ROOT / "benchmarks" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "cli.json").write_text(
        json.dumps(
            {"servoctc": args.servoctc, "repeats": args.repeats, "load": load, "rows": rows},
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
