"""The MuJoCo plant's cost (issue 24 §4): the closed-loop step with MuJoCo as the plant
against the compiled controller step plus ``mj_step``, per case, before and after.

A benchmark, not a test: ``python benchmarks/bench_mujoco_cost.py [--repeats 7]`` (needs
``servoctc[mujoco]``; dm_control and gymnasium for their models, ``servoctc[test-models]``).
Cases: the planar ACROBOTER (the paper scenario), the spatial one (a free joint), and the
imported dm_control acrobot and cart-pole and gymnasium's inverted double pendulum (MuJoCo
on the original file, the task of ``tests/test_mjcf_import.py``). Per case, interleaved
repeats in one process, three loops:

* ``before``: the loop stepped from Python with the plant's step as it was (the exported
  models' map per element in Python floats; the imported files' map was already CasADi
  bound to MjData);
* ``python``: the loop stepped from Python, the maps generated and bound (``native_loop =
  False``);
* ``C``: the whole loop in C (controller step, generated maps, ``mj_step``).

Columns (medians over rows and repeats, us): ``ctrl`` the compiled controller step and
``mj_step`` MuJoCo's step, both timed in C in the C loop's rows of the same process;
``map`` both maps of one plant step (the float map or the bound functions timed from
Python for ``before`` and ``python``, in C for ``C``); ``row`` the closed-loop step (one
row: controller and plant step; the Python loops' row from a per-row callback); ``run``
the whole ``simulate`` call over its steps (its setup and result included, best of the
repeats); ``ratio`` = ``row / (ctrl + mj_step)`` and ``run / (ctrl + mj_step)``. The
target of §4: ``row`` at most 1.3 x ``ctrl + mj_step``.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from servoctc import simulate
from servoctc.cases import acroboter_spatial
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.plants import MujocoPlant, from_mjcf, mujoco_version
from servoctc.scenario.files import load_scenario


class FloatMapPlant(MujocoPlant):
    """The MuJoCo plant's step as it was before the generated maps: the map per element
    in Python floats (:meth:`CoordinateMap.to_mujoco`, ``from_mujoco``), the loop stepped
    from Python."""

    native_loop = False

    def step(self, q, qdot, u, h):
        m = self.mj_model
        if h != self._h:
            m.opt.timestep = h / self.substeps
            self._h = h
        qpos, qvel, ctrl = self._views
        qpos[:], qvel[:] = self.coordinates.to_mujoco(q, qdot)
        ctrl[:] = u
        self._mj_step(m, self.mj_data, self.substeps)
        if not math.isfinite(float(qpos.sum() + qvel.sum())):
            raise RuntimeError("not finite")
        return self.coordinates.from_mujoco(qpos, qvel)


#: imported models: (package, file, qpos, output table, output name, rise) as the tests'
IMPORTED = {
    "dm_control acrobot": (
        "dm_control",
        "suite/acrobot.xml",
        [3.0670169114351067, 0.3],
        'type = "component"\npoint = "tip"\naxis = "z"',
        "tip_z",
        0.02,
    ),
    "dm_control cart-pole": (
        "dm_control",
        "suite/cartpole.xml",
        [0.0, math.pi],
        'type = "coordinate"\ncoordinate = "x_cart"',
        "x_cart",
        0.3,
    ),
    "gymnasium double pendulum": (
        "gymnasium",
        "envs/mujoco/assets/inverted_double_pendulum.xml",
        [0.0, math.pi, 0.0],
        'type = "coordinate"\ncoordinate = "x_cart"',
        "x_cart",
        0.2,
    ),
}


def package_file(package: str, relative: str) -> Path | None:
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        return None
    path = Path(next(iter(spec.submodule_search_locations))) / relative
    return path if path.is_file() else None


def imported_scenario(folder: Path, key: str):
    """The closed-loop scenario of ``tests/test_mjcf_import.py`` on the file, or None."""
    from servoctc.model.file import read_model_file

    package, rel, qpos, output, name, rise = IMPORTED[key]
    path = package_file(package, rel)
    if path is None:
        return None
    imp = from_mjcf(path)
    stem = key.replace(" ", "_")
    (folder / f"{stem}.model.toml").write_text(f"{imp.text}\n[outputs.{name}]\n{output}\n")
    q0, _ = imp.to_natural(qpos, np.zeros(len(qpos)))
    md = read_model_file(folder / f"{stem}.model.toml").model
    start = float(md.g(q0)[0])
    coords = md.coordinates
    q0s = ", ".join(f"{c} = {float(x)!r}" for c, x in zip(coords, q0, strict=True))
    kp = ", ".join(f"{c} = 50.0" for c in coords)
    kd = ", ".join(f"{c} = 10.0" for c in coords)
    f = folder / f"{stem}.toml"
    f.write_text(
        f'name = "{stem}"\nh = 0.01\nt_final = 4.0\n[model]\nfile = "{stem}.model.toml"\n'
        f"[gains]\nKP = {{ {kp} }}\nKD = {{ {kd} }}\n[trajectory]\n"
        f'{name} = {{ kind = "smoothstep", t1 = 0.5, t2 = 2.0, order = 4, '
        f"start = {start!r}, rise = {rise} }}\n"
        f'[initial_state]\nq0 = {{ {q0s} }}\n[plant]\nkind = "mujoco"\nmjcf = "{path}"\n'
    )
    return load_scenario(f)


def cases(folder: Path):
    """(name, scenario with the MuJoCo plant, its MuJoCo plant with bilateral cables)."""
    out = [
        ("planar ACROBOTER", paper_scenario()),
        ("spatial ACROBOTER", acroboter_spatial.scenario()),
    ]
    for key in IMPORTED:
        s = imported_scenario(folder, key)
        if s is None:
            print(f"({key}: {IMPORTED[key][0]} is not installed, skipped)")
            continue
        out.append((key, s))
    return out


def plants(s):
    """The three plants of a case: before, python, C (the imported files' before is
    their plant stepped from Python: its step is unchanged)."""
    if s.mjcf is not None:
        before = s.replace(plant_kind="mujoco").plant()
        before.native_loop = False
        python = None
    else:
        before = FloatMapPlant(s.model, substeps=s.substeps, unilateral_cables=False)
        python = MujocoPlant(s.model, substeps=s.substeps, unilateral_cables=False)
        python.native_loop = False
    c = (
        s.plant()
        if s.mjcf is not None
        else MujocoPlant(s.model, substeps=s.substeps, unilateral_cables=False)
    )
    c.record_loop_times = True
    return {"before": before, "python": python, "C": c}


def run_once(s, plant, rows: bool):
    """One simulate() call: (result, wall time, per-row times of a Python loop or None)."""
    ctrl = s.controller()
    stamps: list[float] = []
    cb = (lambda i, N: stamps.append(time.perf_counter())) if rows else None
    t0 = time.perf_counter()
    res = simulate(
        s.model, ctrl, plant, s.reference, t_final=s.t_final, q0=s.q0, qdot0=s.qdot0,
        qd0=s.qd0, yd0=s.yd0, callback=cb,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    return res, wall, (np.diff(stamps) if rows else None)


def map_cost(plant, res, loop: str) -> float:
    """Median seconds of both maps of one plant step timed from Python, over the rows."""
    co = plant.coordinates
    ts = []
    for i in range(0, len(res.t) - 1, max(1, (len(res.t) - 1) // 200)):
        q, v = res.q[i], res.qdot[i]
        if loop == "before":
            t0 = time.perf_counter()
            a, b = co.to_mujoco(q, v)
            co.from_mujoco(a, b)
        else:
            t0 = time.perf_counter()
            plant._q[:], plant._qd[:] = q, v
            plant._to_mj.trigger()
            plant._to_nat.trigger()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def bench(name, s, repeats):
    ps = plants(s)
    for p in ps.values():  # compile and warm up
        if p is not None:
            run_once(s, p, False)
    acc = {k: {"row": [], "run": [], "map": []} for k, p in ps.items() if p is not None}
    ctrl, mj, dq = [], [], {}
    ref = None
    for _ in range(repeats):
        for k, p in ps.items():
            if p is None:
                continue
            res, wall, rows = run_once(s, p, k != "C")
            N = len(res.t) - 1
            acc[k]["run"].append(wall / N)
            if k == "C":
                info = res.info["plant"]["loop"]
                assert info.startswith("C:"), info
                t = p.loop_runner.times[:N]
                acc[k]["row"].extend(t[:, 2])
                acc[k]["map"].extend(t[:, 1])
                ctrl.extend(res.step_time_s[:N])
                mj.extend(t[:, 0])
                ref = res
            else:
                acc[k]["row"].extend(rows)
                acc[k]["map"].append(map_cost(p, res, k))
            dq[k] = res
    base = float(np.median(ctrl) + np.median(mj))
    out = []
    for k, a in acc.items():
        row, run = float(np.median(a["row"])), float(np.min(a["run"]))
        diff = float(np.abs(dq[k].q - ref.q).max())
        out.append((name, k, np.median(ctrl), np.median(mj), np.median(a["map"]), row, run,
                    row / base, run / base, diff))  # fmt: skip
    return out


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    up = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    return f"{cpu}, {os.cpu_count()} cores; uptime: {up}"


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--only", default=None, help="a substring of the case names")
    args = ap.parse_args()
    print(f"MuJoCo {mujoco_version()}, Python {sys.version.split()[0]}; {machine()}")
    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for name, s in cases(Path(tmp)):
            if args.only and args.only not in name:
                continue
            rows += bench(name, s, args.repeats)
    print(f"after: {machine().split('uptime: ')[1]}")
    head = ("case", "loop", "ctrl", "mj_step", "map", "row", "run", "row/(c+mj)",
            "run/(c+mj)", "max|dq| vs C")  # fmt: skip
    print(f"{head[0]:<26} {head[1]:<7}" + "".join(f"{h:>10}" for h in head[2:7])
          + "".join(f"{h:>12}" for h in head[7:]))  # fmt: skip
    for r in rows:
        print(f"{r[0]:<26} {r[1]:<7}" + "".join(f"{x * 1e6:>10.2f}" for x in r[2:7])
              + f"{r[7]:>12.2f}{r[8]:>12.2f}{r[9]:>12.1e}")  # fmt: skip
