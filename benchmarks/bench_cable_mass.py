"""How tracking on the paper's task changes with the main cable's mass: the planar
ACROBOTER with a lumped-mass cable of N segments (servoctc.model.library.acroboter_planar.
build_lumped_cable_model) against the paper's massless cable. Not a test; prints a table
and writes benchmarks/results/cable_mass.json.

    .venv/bin/python benchmarks/bench_cable_mass.py [--segments 2 4 8] \\
        [--masses 0.001 0.01 0.1] [--t-final 6]

The task, gains and start are those of benchmarks/bench_scaling.py (the paper's ramps
and gains, zero gains on the cable's coordinates, at rest on the task at t = 0); the
controller is model-based on the same lumped model as the plant (RK4 with the substeps
``substeps_for`` gives, Baumgarte as the paper). Per case: the largest servo error of each
output and the largest distance of the paper's seven coordinates from the massless
model's trajectory, both over t < 4 s (``--window``), and how far the run got.

At t = 4 s, where the ramps end, the paper's task asks the main cable to *push* for one
step (F_1 = -1.2 kN, ``servoctc.simulation.metrics.push_intervals``): the massless
cable of the model can, a chain of point masses on rigid links buckles (its transverse
modes grow at ~ sqrt(|F_1| / (m l))), so runs with light or many segments end there.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from bench_scaling import MOVE, scenario

ROOT = Path(__file__).resolve().parents[1]


def run(segments: int, mass: float, t_final: float, window: float) -> dict:
    from servoctc import ServoctcError

    steps = round((t_final - MOVE) / 0.01)
    sc, _ = scenario(segments, steps, "auto", mass)
    sc = sc.replace(t_final=t_final)
    row = {"segments": segments, "mass_per_length": mass, "substeps": sc.substeps}
    try:
        res = sc.run()
    except ServoctcError as exc:
        res = getattr(exc, "result", None)
        row["failed"] = str(exc).split(";")[0]
    if res is None or res.t.size == 0:
        return row
    row["t_end"] = float(res.t[-1])
    sel = res.t < window
    row["servo_error_max"] = {
        name: float(np.max(np.abs(res.phis[sel, k]))) for k, name in enumerate(res.outputs)
    }
    row["newton_iters_mean"] = float(np.mean(res.newton_iters))
    row["q"] = res.q[sel, :7]
    return row


def describe(r: dict) -> str:
    """One line of the table."""
    label = (
        "massless (paper)"
        if r["segments"] == 1
        else f"N={r['segments']:2d} {r['mass_per_length']:g} kg/m"
    )
    errs = r.get("servo_error_max", {})
    line = f"{label:22s} substeps {r['substeps']:3d}  to t = {r.get('t_end', np.nan):.2f} s  "
    line += "  ".join(f"{k} {v:.2e}" for k, v in errs.items())
    if "max_dq_paper_coords_m" in r:
        line += f"  |dq| {r['max_dq_paper_coords_m']:.2e} m"
    if "failed" in r:
        line += f"  FAILED: {r['failed']}"
    return line


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, nargs="+", default=[2, 4, 8])
    ap.add_argument("--masses", type=float, nargs="+", default=[0.001, 0.01, 0.1])
    ap.add_argument("--t-final", type=float, default=6.0)
    ap.add_argument("--window", type=float, default=3.995, help="errors over t < this (s)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args()
    base = run(1, 0.1, args.t_final, args.window)  # the paper's massless cable
    rows = [base]
    for N in args.segments:
        for mu in args.masses:
            rows.append(run(N, mu, args.t_final, args.window))
    base_q = base.pop("q", None)
    for r in rows:
        q = r.pop("q", None)
        if q is not None and base_q is not None and r is not base:
            k = min(len(q), len(base_q))
            r["max_dq_paper_coords_m"] = float(np.max(np.abs(q[:k] - base_q[:k])))
        print(describe(r), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "cable_mass.json").write_text(
        json.dumps({"rows": rows, "window_s": args.window, "load": os.getloadavg()[0]}, indent=2)
    )


if __name__ == "__main__":
    main()
