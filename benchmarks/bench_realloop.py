"""The cost of the real loop's wrappers in the compiled closed loop (issue 27).

A benchmark, not a test: ``python benchmarks/bench_realloop.py [--repeats 7]``. In one
process, interleaved ``repeats`` times so that machine noise hits every case alike, the
paper scenario (6 s, 600 steps) and the spatial scenario (8 s, 800 steps) run in the
one-call C loop

``none``
    the plain loop (``sv_simulate``);
``all``
    every wrapper on (``sv_simulate_real``): a sensor with noise on every position and
    velocity, quantisation and a delay of 1 sample (measured velocities: with the
    estimated ones on top of the delay the spatial loop diverges); actuators with
    a lag of 2 ms on every input, a rate limit and saturation (wide: a delay of 1 sample
    is the paper loop's margin, so no dead time on top); a
    band-limited random force on the swinging unit's point O and a payload step;
``stepped``
    the same ``all`` loop stepped from Python (the C loop disabled), for scale.

Per case: the wall time of the whole ``simulate`` call per step (median over the
repeats; the Python around the call included, so ``all`` also pays for generating the
disturbance rows and the real loop's parameters) and the median controller step time of
the C runtime's own clock (``result.step_time_s``), the overhead of ``all`` against
``none``, and the part of it spent in Python making the real loop's values
(:func:`~servoctc.control.realism.real_loop_spec`: the disturbance rows, the payload
stages). ``--json FILE`` writes the numbers.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import servoctc as sc
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.control.realism import (
    ActuatorOptions,
    DisturbanceOptions,
    ExternalForce,
    PayloadStep,
    SensorOptions,
    real_loop_spec,
    real_plant,
)
from servoctc.scenario.files import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _options(s):
    md = s.model
    dim = len(md.axes)
    gust = tuple(3.0 if k == 0 else 0.0 for k in range(dim))
    sensor = SensorOptions(
        delay_steps=1, noise_std=1e-5, velocity_noise_std=1e-5, quantum=1e-6, seed=1
    )
    actuators = ActuatorOptions(
        time_constant=0.002,
        rate_limit=1e6,
        lower={nm: -1e4 for nm in md.unilateral_inputs},
        dead_time_steps=0,
    )
    disturbances = DisturbanceOptions(
        forces=(ExternalForce("SU.O", gust, kind="random", cutoff_hz=2.0, seed=2, start=1.0),),
        payload=(PayloadStep("SU", 0.5, 3.0),),
    )
    return sensor, actuators, disturbances


def _run(s, plant):
    return sc.simulate(
        s.model, s.controller(), plant, s.reference, t_final=s.t_final, q0=s.q0, qd0=s.qd0
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    simulate_module = sys.modules["servoctc.simulation.simulate"]
    cases = {
        "paper": paper_scenario(),
        "spatial": load_scenario(ROOT / "scenarios" / "spatial.toml"),
    }
    times: dict[str, dict[str, list[float]]] = {k: {} for k in cases}
    steps: dict[str, dict[str, list[float]]] = {k: {} for k in cases}
    for s in cases.values():  # warm up: compile, build the functions
        _run(s, s.plant())
        _run(s, real_plant(s.plant(), *_options(s)))
    for _ in range(args.repeats):
        for name, s in cases.items():
            N = round(s.t_final / s.h)
            for kind in ("none", "all", "stepped"):
                plant = s.plant() if kind == "none" else real_plant(s.plant(), *_options(s))
                orig = simulate_module.native_real_loop
                if kind == "stepped":
                    simulate_module.native_real_loop = lambda *a: None
                try:
                    t0 = time.perf_counter()
                    res = _run(s, plant)
                    wall = time.perf_counter() - t0
                finally:
                    simulate_module.native_real_loop = orig
                assert res.success, (name, kind, res.message)
                times[name].setdefault(kind, []).append(wall / N)
                steps[name].setdefault(kind, []).append(float(np.median(res.step_time_s)))
            t0 = time.perf_counter()  # the real loop's values, made in Python per run
            real_loop_spec(real_plant(s.plant(), *_options(s)), s.h, N)
            times[name].setdefault("prep", []).append((time.perf_counter() - t0) / N)
    out: dict[str, dict[str, float]] = {}
    print(f"{'case':10s} {'loop':8s} {'wall/step [us]':>15s} {'ctrl step [us]':>15s}")
    for name in cases:
        row = {}
        for kind in ("none", "all", "stepped"):
            w = statistics.median(times[name][kind]) * 1e6
            c = statistics.median(steps[name][kind]) * 1e6
            row[f"{kind}_wall_per_step_us"], row[f"{kind}_ctrl_step_us"] = w, c
            print(f"{name:10s} {kind:8s} {w:15.2f} {c:15.2f}")
        row["overhead_all_vs_none"] = row["all_wall_per_step_us"] / row["none_wall_per_step_us"]
        row["prep_per_step_us"] = statistics.median(times[name]["prep"]) * 1e6
        print(
            f"{name:10s} all/none wall per step: {row['overhead_all_vs_none']:.3f} (of it the "
            f"real loop's values made in Python: {row['prep_per_step_us']:.2f} us per step)"
        )
        out[name] = row
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
