"""IPOPT's iterations and wall time of ``servoctc plan`` against the horizon's length.

A benchmark, not a test: ``python benchmarks/bench_planning.py [--cases paper spatial]
[--dts 0.05 0.04 0.03 0.02 0.01] [--json FILE]``. For each case the bisected smoothstep
(the warm start) is computed once; then for each target step ``dt`` of the free-time
transcription (``N = ceil(T_s / dt)`` steps) the plan is solved, its polish on the
scenario's step included. Reported per case and ``dt``:

``N``                 the free-time stage's steps, ``max(ceil(T_s / dt), 2 (n - m))``;
``line``, ``free``, ``polish``
    per stage: IPOPT's iterations and its wall time (s), summed over the stage's solves
    (the free stage runs from the smoothstep and, where that is not faster than the line,
    from the line's optimum);
``T_free``            the free-time minimum (s), ``T`` the plan's move time after the polish;
``total_s``           :func:`servoctc.planning.plan` end to end (the bisection included).

Cases: ``paper`` is ``scenarios/paper_bounded.toml`` (the planar ACROBOTER, T_min = 5 N),
``spatial`` is ``scenarios/spatial_fast_bounded.toml`` (the spatial ACROBOTER, T_min = 5 N).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "paper": ROOT / "scenarios" / "paper_bounded.toml",
    "spatial": ROOT / "scenarios" / "spatial_fast_bounded.toml",
}


def run(case: str, dts: list[float]) -> list[dict]:
    from servoctc.planning import PlanOptions, plan
    from servoctc.scenario.files import load_scenario

    sc = load_scenario(CASES[case])
    rows = []
    for dt in dts:
        t0 = time.perf_counter()
        r = plan(sc, PlanOptions(dt=dt, reserve=0.0, check=False))  # the transcription alone
        total = time.perf_counter() - t0
        stages: dict[str, dict] = {}
        for s in r.solves:  # the free stage may run twice (from the smoothstep, the line)
            acc = stages.setdefault(s["path"], {**s, "iterations": 0, "wall_time_s": 0.0})
            acc["iterations"] += s["iterations"]
            acc["wall_time_s"] += s["wall_time_s"]
            acc["build_time_s"] = s["build_time_s"]
        free = min(
            (s for s in r.solves if s["path"] in ("line", "free")), key=lambda s: s["move_time_s"]
        )
        row = {
            "case": case,
            "dt": dt,
            "N": r.solves[0]["steps"],  # at least 2 (n - m): the line's end conditions
            "T_s": r.smoothstep.move_time_s,
            "T_free": free["move_time_s"],
            "T": r.move_time_s,
            "total_s": total,
        }
        for name, s in stages.items():
            row[name] = {
                "iterations": s["iterations"],
                "wall_s": s["wall_time_s"],
                "build_s": s["build_time_s"],
                "T": s["move_time_s"],
                "status": s["status"],
            }
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--dts", nargs="+", type=float, default=[0.05, 0.04, 0.03, 0.02, 0.01])
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    rows = [r for case in args.cases for r in run(case, args.dts)]
    print()
    print("| case | dt | N | line it / s | free it / s | polish it / s | T_free | T | total s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        cells = []
        for k in ("line", "free", "polish"):
            s = r.get(k)
            cells.append("" if s is None else f"{s['iterations']} / {s['wall_s']:.2f}")
        print(
            f"| {r['case']} | {r['dt']:g} | {r['N']} | {' | '.join(cells)} | "
            f"{r['T_free']:.4f} | {r['T']:.2f} | {r['total_s']:.1f} |"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
