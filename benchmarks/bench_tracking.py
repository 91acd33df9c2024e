"""The closed loop of the stable inverse (feedforward plus time-varying LQR, ``track``)
against the paper's forward step, in one run per scenario and backend.

A benchmark, not a test: ``python benchmarks/bench_tracking.py [--repeats 3] [--json FILE]``.
For each scenario and backend (``vm``, ``compiled``), after a warm-up run (which builds
the functions and, for the compiled backend, compiles or finds the library), the best of
``repeats``:

``forward``
    ``Scenario.run()``: the controller's Newton step and the plant, both in the backend
    (the compiled backend runs the whole loop in C). ``per_step_us`` is the run's wall
    time over its steps, ``law_us`` the median controller solve time per step.
``stable``
    ``invert`` (the stable inverse over the horizon), ``tracking_gains`` (the LQR's
    Riccati recursion, once) and ``track`` (the loop, stepped from Python: a table
    lookup and one matrix-vector product, then the backend's plant step).
    ``per_step_us`` is the loop's wall time over its steps, ``law_us`` the median
    time of the control law.

Scenarios (all at h = 0.01 s): ``cart_pole`` (marginal, both methods run),
``crane`` (flat, index 5), ``two_mass_nmp_stable`` (non-minimum phase; the forward method
runs but its desired motion diverges).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("cart_pole", "crane", "two_mass_nmp_stable")


def measure(name: str, backend: str, repeats: int) -> dict:
    from servoctc.inversion import invert, track, tracking_gains
    from servoctc.scenario.files import load_scenario

    base = load_scenario(ROOT / "scenarios" / f"{name}.toml").replace(backend=backend)
    fw = base.replace(inversion="forward")
    N = round(fw.t_final / fw.h)
    fw.run()  # warm-up: functions, the compiled library
    best_fw, law_fw = np.inf, np.nan
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = fw.run()
        dt = time.perf_counter() - t0
        if dt < best_fw:
            best_fw, law_fw = dt, float(np.median(res.step_time_s))
    track(base)  # warm-up
    best = {"invert_s": np.inf, "gains_s": np.inf, "loop_s": np.inf, "law_us": np.nan}
    for _ in range(repeats):
        t0 = time.perf_counter()
        ff = invert(base)
        t1 = time.perf_counter()
        gains = tracking_gains(base, ff)
        t2 = time.perf_counter()
        res = track(base, ff, gains=gains)
        t3 = time.perf_counter()
        best["invert_s"] = min(best["invert_s"], t1 - t0)
        best["gains_s"] = min(best["gains_s"], t2 - t1)
        if t3 - t2 < best["loop_s"]:
            best["loop_s"], best["law_us"] = t3 - t2, float(np.median(res.step_time_s)) * 1e6
    return {
        "scenario": name,
        "backend": backend,
        "steps": N,
        "forward": {"per_step_us": best_fw / N * 1e6, "law_us": law_fw * 1e6},
        "stable": {**best, "per_step_us": best["loop_s"] / N * 1e6},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    out = []
    for name in SCENARIOS:
        for backend in ("vm", "compiled"):
            r = measure(name, backend, args.repeats)
            out.append(r)
            f, s = r["forward"], r["stable"]
            print(
                f"{name:20s} {backend:8s} forward {f['per_step_us']:7.1f} us/step "
                f"(law {f['law_us']:6.2f} us) | stable loop {s['per_step_us']:7.1f} us/step "
                f"(law {s['law_us']:5.2f} us), invert {s['invert_s']:.3f} s, "
                f"gains {s['gains_s']:.3f} s ({r['steps']} steps)",
                flush=True,
            )
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
