"""The closed-loop step on the paper scenario: servoctc against the alternatives.

A benchmark, not a test: ``make bench`` or ``python benchmarks/bench_paper.py``. The work
is :func:`servoctc.benchmark.run_benchmark` (also ``servoctc bench``); this script prints
its table and keeps the JSON in ``benchmarks/results/`` (git-ignored), named by date.
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

from servoctc.cli import main

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(__file__).parent / "results" / f"bench_paper-{stamp}.json"
    sys.exit(main(["bench", "--repeats", str(args.repeats), "--out", str(out)]))
