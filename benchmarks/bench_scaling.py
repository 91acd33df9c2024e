"""How the cost grows with the model: the planar ACROBOTER whose main cable is a lumped-
mass cable of N segments (servoctc.model.library.acroboter_planar.lumped_cable_definition),
N = 1, 2, 4, 8, 16, 32. Not a test; prints a table, fits exponents, writes
benchmarks/results/scaling.json and scaling.png.

    .venv/bin/python benchmarks/bench_scaling.py [--segments 1 2 4 8 16 32] [--steps 200]

Per N, against nz (the unknowns of one control step, 2 n + l + m):
model build time; first compile into an empty cache; the median step of the VM backend,
of the compiled backend through the per-step API, and of the compiled closed loop in one
call (controller step plus one plant step each); mean Newton iterations; the resident
memory the process grew by while building and running that N. The task is the paper's
(its ramps) with the paper's gains on the paper's coordinates (zero gains on the
cable's), started at rest on the task: the step times are taken over the ``--steps``
steps of the move after t = 2 s (the whole-loop time as the difference of a run to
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


def substeps_for(segments: int, h: float = 0.01) -> int:
    """RK4 substeps that keep omega_max h / substeps below 2 (RK4 is stable to 2.8) for the
    highest transverse mode of the chain, omega_max ~ 2 c / l with the wave speed
    c = sqrt(T / mu) at the swinging unit's weight (about 100 N, mu = 0.1 kg/m)."""
    if segments == 1:
        return 1
    c = (100.0 / 0.1) ** 0.5
    seg = 0.35 / (segments - 1)
    return max(1, int(np.ceil(2 * c / seg * h / 2.0)))


def scenario(segments: int, steps: int):
    from servoctc import Scenario
    from servoctc.model.library.acroboter_planar import build_lumped_cable_model
    from servoctc.models.acroboter_planar import PAPER_KD, PAPER_KP, paper_reference

    t0 = time.perf_counter()
    md = build_lumped_cable_model(segments)
    build_s = time.perf_counter() - t0
    n = md.n
    KP, KD = np.zeros(n), np.zeros(n)
    KP[:7], KD[:7] = (
        np.diag(PAPER_KP) if np.ndim(PAPER_KP) == 2 else PAPER_KP,
        (np.diag(PAPER_KD) if np.ndim(PAPER_KD) == 2 else PAPER_KD),
    )
    from servoctc.model.file import model_file_from_dict
    from servoctc.model.library.acroboter_planar import lumped_cable_definition

    pose = model_file_from_dict(lumped_cable_definition(segments), None).reference_pose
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
        substeps=substeps_for(segments),
    )
    return sc, build_s


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure(segments: int, steps: int, repeats: int) -> dict:
    from servoctc.backends.compiled import library_for

    mem0 = rss_mb()
    sc, build_s = scenario(segments, steps)
    t0 = time.perf_counter()
    library_for(sc.model)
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
    times = {"vm": [], "compiled_api": [], "compiled_batch": []}
    for _ in range(repeats):
        for name, (c, p) in {"vm": (vctrl, vplant), "compiled_api": (ctrl, plant)}.items():
            loop = c.loop(sc.reference, sc.qd0)
            ts = []
            for i in range(first + (min(steps, 50) if name == "vm" else steps)):
                t1 = time.perf_counter()
                s = loop.step(q[i], qd[i])
                p.step(q[i], qd[i], s.u, sc.h)
                if i >= first:
                    ts.append(time.perf_counter() - t1)
            times[name].append(statistics.median(ts))
        t1 = time.perf_counter()
        sc.run()
        t2 = time.perf_counter()
        rest.run()
        t3 = time.perf_counter()
        times["compiled_batch"].append(max((t2 - t1) - (t3 - t2), 0.0) / steps)
    md = sc.model
    return {
        "segments": segments,
        "n": md.n,
        "m": md.m,
        "l": md.l,
        "nz": 2 * md.n + md.l + md.m,
        "substeps": sc.substeps,
        "build_s": build_s,
        "first_compile_s": compile_s,
        **{f"{k}_us": min(v) * 1e6 for k, v in times.items()},
        "newton_iters_mean": float(np.mean(res.newton_iters[first:])),
        "memory_mb": rss_mb() - mem0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        os.environ["SERVOCTC_CACHE_DIR"] = cache  # first compiles, into an empty cache
        for N in args.segments:
            r = measure(N, args.steps, args.repeats)
            rows.append(r)
            print(
                f"N={N:3d} nz={r['nz']:4d} build {r['build_s']:.3f}s compile "
                f"{r['first_compile_s']:6.2f}s  vm {r['vm_us']:8.1f}us  api "
                f"{r['compiled_api_us']:7.1f}us  batch {r['compiled_batch_us']:7.1f}us  "
                f"iters {r['newton_iters_mean']:.2f}  substeps {r['substeps']:3d}  "
                f"mem +{r['memory_mb']:.0f} MB",
                flush=True,
            )
    nz = np.array([r["nz"] for r in rows], dtype=float)
    fits = {}
    for key in ("build_s", "first_compile_s", "vm_us", "compiled_api_us", "compiled_batch_us"):
        y = np.array([r[key] for r in rows])
        big = nz >= 30 if (nz >= 30).sum() >= 2 else nz > 0
        fits[key] = float(np.polyfit(np.log(nz[big]), np.log(y[big]), 1)[0])
    print(
        "fitted exponents (cost ~ nz^k, over nz >= 30):", {k: round(v, 2) for k, v in fits.items()}
    )
    out = ROOT / "benchmarks" / "results"
    out.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()[0]
    (out / "scaling.json").write_text(
        json.dumps({"rows": rows, "exponents": fits, "load": load}, indent=2)
    )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5), layout="constrained")
    for key, label in (
        ("vm_us", "VM step"),
        ("compiled_api_us", "compiled, per-step API"),
        ("compiled_batch_us", "compiled, whole loop in C"),
        ("first_compile_s", "first compile (s, x 1e6)"),
    ):
        y = np.array([r[key] for r in rows]) * (1e6 if key.endswith("_s") else 1.0)
        ax.loglog(nz, y, "o-", label=f"{label} ~ nz^{fits[key]:.2f}")
    ax.set_xlabel("unknowns per step nz")
    ax.set_ylabel("µs per step (closed loop)")
    ax.set_title("planar ACROBOTER with an N-segment lumped main cable")
    ax.legend(fontsize=7)
    fig.savefig(out / "scaling.png", dpi=110)
    print(f"(load average {load:.2f}) -> {out / 'scaling.json'}, {out / 'scaling.png'}")


if __name__ == "__main__":
    main()
