"""The closed-loop step of the paper scenario (or the spatial one) with MuJoCo as the
plant, against servoctc's compiled Baumgarte plant.

A benchmark, not a test: ``python benchmarks/bench_mujoco.py [--scenario spatial]`` (needs
``servoctc[mujoco]``).
The controller is the compiled one in every row; the plants:

* ``baumgarte, whole loop in C``: the compiled Baumgarte plant, the loop run in one call
  of the generated code (what ``servoctc run`` does);
* ``baumgarte, stepped``: the same plant stepped from Python (as any other plant is);
* ``mujoco, bilateral cables``: :class:`servoctc.plants.MujocoPlant` (RK4) with cables
  that may push, as the Baumgarte plant's: the same problem (``max |dq|`` against the
  first row), the whole loop in C (controller, generated maps, ``mj_step``);
* ``mujoco, stepped``: the same plant stepped from Python (``native_loop = False``);
* ``mujoco, unilateral cables``: real cables (``ctrlrange >= 0``): from t = 4 s, where the
  paper's controller commands negative tensions, another trajectory (the spatial
  scenario's cables never go slack: the same trajectory).

Each row is the best of ``--repeats`` whole runs (paper: 6 s, 600 steps; spatial: 8 s,
800 steps, the swinging unit on a free joint); the time per step is
the run's wall time over its steps, and ``plant step`` times the plant's ``step`` alone
along the row's own trajectory.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from servoctc import simulate
from servoctc.cases import acroboter_spatial
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.plants import MujocoPlant, mujoco_version


class Stepped:
    """A wrapper that hides the Baumgarte plant's type: simulate() then steps it from
    Python instead of running the whole loop in C."""

    def __init__(self, inner):
        self.model, self.inner = inner.model, inner

    def step(self, q, qdot, u, h):
        return self.inner.step(q, qdot, u, h)


def run(case, plant, repeats):
    best = np.inf
    for _ in range(repeats):
        ctrl = case.controller()
        t0 = time.perf_counter()
        res = simulate(
            case.model, ctrl, plant, case.reference, t_final=case.t_final, q0=case.q0,
            qd0=case.qd0,
        )  # fmt: skip
        best = min(best, time.perf_counter() - t0)
    return best / (len(res.t) - 1), res


def plant_step(plant, res, repeats):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(len(res.t) - 1):
            plant.step(res.q[i], res.qdot[i], res.u[i], res.t[i + 1] - res.t[i])
        best = min(best, time.perf_counter() - t0)
    return best / (len(res.t) - 1)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenario", choices=("paper", "spatial"), default="paper")
    args = ap.parse_args()
    case = paper_scenario() if args.scenario == "paper" else acroboter_spatial.scenario()
    bg = case.plant()
    mj = MujocoPlant(case.model, unilateral_cables=False)
    mj_stepped = MujocoPlant(case.model, unilateral_cables=False)
    mj_stepped.native_loop = False
    mj_uni = MujocoPlant(case.model)
    _, ref = run(case, bg, 1)  # compile and warm up
    rows = [
        ("baumgarte, whole loop in C", bg, bg),
        ("baumgarte, stepped", Stepped(bg), bg),
        ("mujoco, bilateral cables", mj, mj),
        ("mujoco, stepped", mj_stepped, mj_stepped),
        ("mujoco, unilateral cables", mj_uni, mj_uni),
    ]
    steps = round(case.t_final / case.h)
    print(f"{args.scenario} scenario, {steps} steps of h = {case.h} s; MuJoCo "
          f"{mujoco_version()}, {platform.processor() or platform.machine()}")  # fmt: skip
    print(f"{'plant':<28} {'closed-loop step':>18} {'plant step':>12} {'max |dq|':>10}")
    for name, plant, inner in rows:
        per_step, res = run(case, plant, args.repeats)
        ps = plant_step(inner, res, args.repeats)
        dq = np.abs(res.q - ref.q).max()
        print(f"{name:<28} {per_step * 1e6:>15.1f} us {ps * 1e6:>9.1f} us {dq:>8.1e} m")
