"""How the cost grows with the model: the planar ACROBOTER whose main cable is a lumped-
mass cable of N segments (servoctc.model.library.acroboter_planar.lumped_cable_definition),
N = 1, 2, 4, 8, 16, 32, each with the dense Newton system (``Newton(linear_solver=
"dense")``, the earlier releases' step, up to ``--dense-max`` segments) and the structured
one (``"sparse"``) side by side in one run. Not a test; prints a table, fits exponents,
writes benchmarks/results/scaling.json and scaling.png.

    .venv/bin/python benchmarks/bench_scaling.py [--segments 1 2 4 8 16 32] [--steps 200]
                                                 [--dense-max 16] [--out DIR]

Per N and linear solver, against nz (the unknowns of one control step, 2 n + l + m):
model build time; building the step's symbolic functions; first compile into an empty
cache (and the size of the library); the median step of the VM backend, of the compiled
backend through the per-step API (controller step plus one plant step), the controller's
step inside the compiled closed loop (its ``step_time_s``, timed in C) and the whole
compiled loop per step (controller plus the plant's RK4 substeps); mean Newton
iterations; the peak resident memory the process grew by while building and running.
The task is the paper's (its ramps) with the paper's gains on the paper's coordinates
(zero gains on the cable's), started at rest on the task: the step times are taken over
the ``--steps`` steps of the move after t = 2 s (the whole-loop time as the difference of a run to
2 s + steps h and a run to 2 s, per step); the plant takes RK4 substeps enough for the
cable's stiff transverse modes (see ``substeps_for``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: the paper's task rests until t = 2 s
MOVE = 2.0


def substeps_for(segments: int, h: float = 0.01, mass_per_length: float = 0.1) -> int:
    """RK4 substeps that keep omega_max h / substeps below 1 (RK4 is stable to 2.8) for the
    highest transverse mode of the chain, omega_max ~ 2 c / l with the wave speed
    c = sqrt(T / mu) at the swinging unit's weight (about 100 N, mu = 0.1 kg/m). (A ratio
    of 2 is not enough from N = 16 on: the move's accelerations raise the tension.)"""
    if segments == 1:
        return 1
    c = (100.0 / mass_per_length) ** 0.5
    seg = 0.35 / (segments - 1)
    return max(1, int(np.ceil(2 * c / seg * h)))


def scenario(segments: int, steps: int, linear_solver: str = "auto", mass_per_length: float = 0.1):
    from servoctc import Scenario
    from servoctc.cases.acroboter_planar import PAPER_KD, PAPER_KP, paper_reference
    from servoctc.model.library.acroboter_planar import build_lumped_cable_model
    from servoctc.solvers import Newton

    t0 = time.perf_counter()
    md = build_lumped_cable_model(segments, mass_per_length)
    build_s = time.perf_counter() - t0
    n = md.n
    KP, KD = np.zeros(n), np.zeros(n)
    KP[:7], KD[:7] = (
        np.diag(PAPER_KP) if np.ndim(PAPER_KP) == 2 else PAPER_KP,
        (np.diag(PAPER_KD) if np.ndim(PAPER_KD) == 2 else PAPER_KD),
    )
    from servoctc.model.file import model_file_from_dict
    from servoctc.model.library.acroboter_planar import lumped_cable_definition

    definition = lumped_cable_definition(segments, mass_per_length)
    pose = model_file_from_dict(definition, None).reference_pose
    sc = Scenario(
        name=f"cable{segments}",
        model=md,
        reference=paper_reference(),
        KP=KP,
        KD=KD,
        h=0.01,
        t_final=MOVE + 0.01 * steps,
        q0=pose,
        qd0=pose,
        substeps=substeps_for(segments, 0.01, mass_per_length),
        solver=Newton(linear_solver=linear_solver),
    )
    return sc, build_s


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure(segments: int, steps: int, repeats: int, linear_solver: str) -> dict:
    from servoctc.backends.base import ControllerSpec, step_structure
    from servoctc.backends.compiled import library_for
    from servoctc.equations import parametric_servo_step, parametric_structured_servo_step

    mem0 = rss_mb()
    sc, build_s = scenario(segments, steps, linear_solver)
    md = sc.model
    KP, KD = (np.diag(K) if np.ndim(K) == 1 else np.asarray(K) for K in (sc.KP, sc.KD))
    spec = ControllerSpec(md, KP, KD, sc.h, sc.solver)
    structure = step_structure(spec)
    t0 = time.perf_counter()
    if structure is None:
        fns = parametric_servo_step(md)
        instructions = fns.FJ.n_instructions()
    else:
        fns = parametric_structured_servo_step(md, structure)
        instructions = fns.FJ.n_instructions() + fns.Fdz.n_instructions()
    symbolic_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    lib = library_for(md, structure=structure)
    compile_s = time.perf_counter() - t0
    vm = sc.replace(backend="vm")
    ctrl, plant = sc.controller(), sc.plant()
    vctrl, vplant = vm.controller(), vm.plant()
    res = sc.run()
    if not res.success:
        raise RuntimeError(f"N = {segments}: {res.message}")
    q, qd = res.q, res.qdot
    first = round(MOVE / sc.h)
    rest = sc.replace(t_final=MOVE)
    names = ("vm", "vm_ctrl", "compiled_api", "compiled_api_ctrl", "compiled_ctrl")
    times: dict[str, list[float]] = {k: [] for k in (*names, "compiled_loop")}
    for _ in range(repeats):
        for name, (c, p) in {"vm": (vctrl, vplant), "compiled_api": (ctrl, plant)}.items():
            loop = c.loop(sc.reference, sc.qd0)
            ts, tc = [], []
            for i in range(first + (min(steps, 50) if name == "vm" else steps)):
                t1 = time.perf_counter()
                s = loop.step(q[i], qd[i])
                t2 = time.perf_counter()
                p.step(q[i], qd[i], s.u, sc.h)
                if i >= first:
                    ts.append(time.perf_counter() - t1)
                    tc.append(t2 - t1)
            times[name].append(statistics.median(ts))
            times[f"{name}_ctrl"].append(statistics.median(tc))
        t1 = time.perf_counter()
        run = sc.run()
        t2 = time.perf_counter()
        rest.run()
        t3 = time.perf_counter()
        times["compiled_loop"].append(max((t2 - t1) - (t3 - t2), 0.0) / steps)
        times["compiled_ctrl"].append(float(np.median(run.step_time_s[first:-1])))
    return {
        "segments": segments,
        "linear_solver": linear_solver,
        "structure": structure or "dense",
        "n": md.n,
        "m": md.m,
        "l": md.l,
        "nz": 2 * md.n + md.l + md.m,
        "substeps": sc.substeps,
        "build_s": build_s,
        "symbolic_s": symbolic_s,
        "jacobian_instructions": int(instructions),
        "first_compile_s": compile_s,
        "library_kb": lib.path.stat().st_size / 1024.0,
        **{f"{k}_us": min(v) * 1e6 for k, v in times.items()},
        "newton_iters_mean": float(np.mean(res.newton_iters[first:])),
        "memory_mb": rss_mb() - mem0,
    }


KEYS = (
    "build_s",
    "symbolic_s",
    "first_compile_s",
    "vm_us",
    "vm_ctrl_us",
    "compiled_api_us",
    "compiled_api_ctrl_us",
    "compiled_ctrl_us",
    "compiled_loop_us",
    "jacobian_instructions",
)


def fit(rows: list[dict]) -> dict:
    """Exponents k of cost ~ nz^k, log-log least squares over nz >= 30 (all if < 2)."""
    nz = np.array([r["nz"] for r in rows], dtype=float)
    big = nz >= 30 if (nz >= 30).sum() >= 2 else nz > 0
    if big.sum() < 2:
        return {}
    return {
        k: float(np.polyfit(np.log(nz[big]), np.log([r[k] for r in np.array(rows)[big]]), 1)[0])
        for k in KEYS
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32])
    # the move ends at t = 4 s; after it the lumped cable's closed loop diverges for N >= 8
    # (docs/performance.md), so at most 200 steps of it
    ap.add_argument("--steps", type=int, default=200, choices=range(1, 201), metavar="1..200")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dense-max", type=int, default=16, help="largest N with the dense step")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args()
    rows: dict[str, list[dict]] = {"dense": [], "sparse": []}
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as cache:
        os.environ["SERVOCTC_CACHE_DIR"] = cache  # first compiles, into an empty cache
        for N in args.segments:
            for ls in ("dense", "sparse"):
                if ls == "dense" and N > args.dense_max:
                    continue
                r = measure(N, args.steps, args.repeats, ls)
                rows[ls].append(r)
                print(
                    f"N={N:3d} nz={r['nz']:4d} {r['structure']:8s} build {r['build_s']:.3f}s "
                    f"symbolic {r['symbolic_s']:5.2f}s compile {r['first_compile_s']:6.2f}s "
                    f"({r['library_kb']:4.0f} kB)  controller: vm {r['vm_ctrl_us']:6.0f}us "
                    f"api {r['compiled_api_ctrl_us']:5.1f}us in-loop {r['compiled_ctrl_us']:5.1f}us"
                    f"  with plant: vm {r['vm_us']:7.0f}us api {r['compiled_api_us']:7.1f}us "
                    f"loop {r['compiled_loop_us']:7.1f}us  iters {r['newton_iters_mean']:.2f}  "
                    f"substeps {r['substeps']:2d}  mem +{r['memory_mb']:.0f} MB",
                    flush=True,
                )
    fits = {ls: fit(rs) for ls, rs in rows.items()}
    for ls, f in fits.items():
        print(
            f"fitted exponents, {ls} (cost ~ nz^k, nz >= 30):",
            {k: round(v, 2) for k, v in f.items()},
        )
    load = (load0, os.getloadavg())
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "scaling.json").write_text(
        json.dumps({"rows": rows, "exponents": fits, "load_before_after": load}, indent=2)
    )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), layout="constrained")
    for ls, style in (("dense", "--"), ("sparse", "-")):
        rs = rows[ls]
        if not rs:
            continue
        nz = np.array([r["nz"] for r in rs], dtype=float)
        for key, label, marker in (
            ("vm_ctrl_us", "VM", "o"),
            ("compiled_api_ctrl_us", "compiled, per-step API", "s"),
            ("compiled_ctrl_us", "compiled, in the C loop", "^"),
        ):
            k = fits[ls].get(key)
            tail = f" ~ nz^{k:.2f}" if k is not None else ""
            y = [r[key] for r in rs]
            axes[0].loglog(nz, y, marker + style, label=f"{ls}: {label}{tail}")
        k = fits[ls].get("first_compile_s")
        tail = f" ~ nz^{k:.2f}" if k is not None else ""
        axes[1].loglog(nz, [r["first_compile_s"] for r in rs], "o" + style, label=f"{ls}{tail}")
    axes[0].axhline(40, color="grey", lw=0.8)
    axes[1].axhline(30, color="grey", lw=0.8)
    axes[0].set_xlabel("unknowns per step nz")
    axes[0].set_ylabel("µs per step")
    axes[0].set_title("controller step (grey: the 40 µs target at N = 16)")
    axes[1].set_xlabel("unknowns per step nz")
    axes[1].set_ylabel("s")
    axes[1].set_title("first compile (grey: 30 s target at N = 16)")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.suptitle("planar ACROBOTER with an N-segment lumped main cable (dashed: dense step)")
    fig.savefig(args.out / "scaling.png", dpi=110)
    print(f"(load average {load}) -> {args.out / 'scaling.json'}, {args.out / 'scaling.png'}")


if __name__ == "__main__":
    main()
