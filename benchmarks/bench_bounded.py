"""The bounded step solver against Newton on the planar paper task, compiled backend.

A benchmark, not a test: ``python benchmarks/bench_bounded.py [--repeats 7]``. All cases
run in one process, interleaved ``repeats`` times so that machine noise hits them alike:

``newton``
    the paper scenario (Newton, the default);
``bounded_hard``
    :class:`~servoctc.solvers.Bounded` with every servo-constraint hard and cable bounds
    that are never reached (-1e4 N): the issue's "no bound active" case;
``bounded_soft``
    the priorities of ``paper_bounded.toml`` (z_SU, h_CC, dz_SU soft) without bounds;
``paper_bounded``
    ``scenarios/paper_bounded.toml`` (T_min = 5 N): its steps with a bound active and
    those without, separately;
``spatial_newton``
    ``scenarios/spatial.toml`` (the three-signed-fan spatial robot, Newton);
``spatial_6fans``
    ``scenarios/spatial_6fans.toml``: the same task on the six-fan robot (12 inputs for 9
    servo-constraints, fans 0..40 N, cables >= 5 N), the bounded solver on the redundant
    input set; one fan of every pair (both at rest) on its bound 0 N (``_active``: the
    steps with a bound active, which here is every step);
``spatial_fast_6fans``
    ``scenarios/spatial_fast_bounded.toml`` on the six-fan robot (fans 0..200 N): soft
    z_SU released, cables on T_min and the redundant directions in one QP.

Step times are the C runtime's own clock around each controller step of the closed loop
(``result.step_time_s``): medians over all steps of all repeats. ``amortised`` repeats
one controller step with a bound active (the first of ``paper_bounded``, t = 4.00 s)
``calls`` times through the Python binding, and Newton's step at the same row of the
paper run, reporting the mean time per call (the Python call overhead included).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from servoctc.backends.compiled._bind import ControllerBinding
from servoctc.benchmark import machine
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.scenario.files import load_scenario
from servoctc.solvers import Bounded

ROOT = Path(__file__).resolve().parents[1]


FANS = tuple(f"F_T{k}{s}" for k in (1, 2, 3) for s in "pm")


def cases():
    paper = paper_scenario()
    fast6 = ["model.name=acroboter_spatial_6fans"]
    fast6 += [f"input_limits.lower.{f}=0.0" for f in FANS]
    fast6 += [f"input_limits.upper.{f}=200.0" for f in FANS]
    bounded = load_scenario(ROOT / "scenarios" / "paper_bounded.toml")
    loose = {c: -1e4 for c in ("F_1", "F_2", "F_3")}
    soft = dict(bounded.solver.to_dict()["priorities"])
    return {
        "newton": paper,
        "bounded_hard": paper.replace(solver=Bounded(lower=loose, h=paper.h)),
        "bounded_soft": paper.replace(solver=Bounded(priorities=soft, h=paper.h)),
        "paper_bounded": bounded,
        "spatial_newton": load_scenario(ROOT / "scenarios" / "spatial.toml"),
        "spatial_6fans": load_scenario(ROOT / "scenarios" / "spatial_6fans.toml"),
        "spatial_fast_6fans": load_scenario(
            ROOT / "scenarios" / "spatial_fast_bounded.toml", fast6
        ),
    }


def amortised(scen, row: int, calls: int) -> float:
    """Mean time (s) of one compiled controller step at ``row`` of a run of ``scen``."""
    res = scen.run()
    ctrl = scen.controller()
    b = ControllerBinding(ctrl.spec)
    md = scen.model
    n, l = md.n, md.l
    qd, yd = res.qd[row], res.yd[row]
    u0, lam0 = res.u[row - 1], res.lam_d[row - 1]
    q, qdot = res.q[row], res.qdot[row]
    p = scen.reference(res.t[row + 1])
    rep = b.solve(qd, yd, u0, lam0, q, qdot, p)
    assert rep.status == 0 and np.allclose(rep.z[2 * n : 2 * n + l], res.u[row])
    t0 = time.perf_counter()
    for _ in range(calls):
        b.solve(qd, yd, u0, lam0, q, qdot, p)
    return (time.perf_counter() - t0) / calls


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    cs = cases()
    times: dict[str, list[float]] = {
        k: [] for k in (*cs, "paper_bounded_active", "spatial_6fans_active")
    }
    newton_rows_free: list[float] = []
    bounded_rows_free: list[float] = []
    last = {}
    for _ in range(args.repeats):
        for name, scen in cs.items():
            res = scen.run()
            last[name] = res
            if name == "spatial_6fans":
                act6 = (res.bound_active != 0).any(axis=1)
                times["spatial_6fans_active"] += res.step_time_s[act6].tolist()
            if name != "paper_bounded":
                times[name] += res.step_time_s.tolist()
                continue
            act = (res.bound_active != 0).any(axis=1)
            times["paper_bounded_active"] += res.step_time_s[act].tolist()
            times["paper_bounded"] += res.step_time_s[~act].tolist()
            bounded_rows_free += res.step_time_s[~act].tolist()
            newton_rows_free += last["newton"].step_time_s[~act].tolist()
    act = (last["paper_bounded"].bound_active != 0).any(axis=1)
    active_rows = np.flatnonzero(act)
    row = int(active_rows[0])
    med = {k: statistics.median(v) for k, v in times.items()}
    out = {
        "machine": machine(),
        "repeats": args.repeats,
        "median_step_us": {k: v * 1e6 for k, v in med.items()},
        "mean_step_us_bound_active": 1e6 * statistics.fmean(times["paper_bounded_active"]),
        "steps_with_bound_active_per_run": int(act.sum()),
        "ratio_to_newton": {
            "bounded_hard": med["bounded_hard"] / med["newton"],
            "bounded_soft": med["bounded_soft"] / med["newton"],
            "paper_bounded_free_rows": statistics.median(bounded_rows_free)
            / statistics.median(newton_rows_free),
        },
        "ratio_to_spatial_newton": {
            k: med[k] / med["spatial_newton"]
            for k in ("spatial_6fans", "spatial_6fans_active", "spatial_fast_6fans")
        },
        "iterations_per_run": {
            k: int(last[k].counters["newton_iterations"])
            for k in ("spatial_newton", "spatial_6fans", "spatial_fast_6fans")
        },
        "active_set_changes_per_run": {
            k: int(last[k].counters.get("active_set_changes", 0))
            for k in ("spatial_6fans", "spatial_fast_6fans")
        },
        "amortised_us": {
            "paper_bounded_active_step": 1e6 * amortised(cs["paper_bounded"], row, args.calls),
            "newton_same_row": 1e6 * amortised(cs["newton"], row, args.calls),
            "row": row,
            "t": float(last["paper_bounded"].t[row]),
        },
    }
    text = json.dumps(out, indent=2)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


if __name__ == "__main__":
    main()
