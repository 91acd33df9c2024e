"""The controller FMU's step inside FMPy, against the compiled batch step and FMPy's own
per-call overhead.

A benchmark, not a test: ``python benchmarks/bench_fmu.py [--repeats 5] [SCENARIO ...]``
(default the paper and spatial scenarios). For each scenario it exports the controller
FMU (``servoctc.fmu.export_fmu``), drives it open loop with the measured states of the
scenario's compiled run, row by row, and prints medians over every step of every repeat:

* ``batch step``: the controller's solve inside the compiled closed loop (``sv_simulate``,
  the run's ``step_time_s``): the same C, no call boundary;
* ``fmi2DoStep, ctypes``: the FMU's ``fmi2DoStep`` called through ctypes directly;
* ``doStep, FMPy``: the same through FMPy's ``FMU2Slave.doStep`` (its checks, logging);
* ``one master step, FMPy``: ``setReal(q)``, ``setReal(qdot)``, ``doStep``, ``getReal(u)``;
* ``FMPy call overhead``: ``FMU2Slave.getInteger`` of one variable (the FMU does nothing).
"""

from __future__ import annotations

import argparse
import ctypes
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from servoctc.fmu import export_fmu
from servoctc.scenario.files import builtin_scenario


def _ns(f, *args) -> float:
    t0 = time.perf_counter_ns()
    f(*args)
    return time.perf_counter_ns() - t0


def bench(name: str, repeats: int, folder: Path) -> dict[str, float]:
    sc = builtin_scenario(name)
    run = sc.run()
    t0 = time.perf_counter()
    path = export_fmu(sc, folder / f"{name}.fmu")
    export_s = time.perf_counter() - t0
    md = read_model_description(str(path))
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(path)),
        modelIdentifier=md.coSimulation.modelIdentifier,
    )
    fmu.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    q_vr = [vr[f"q_{c}"] for c in sc.model.coordinates]
    qd_vr = [vr[f"qdot_{c}"] for c in sc.model.coordinates]
    u_vr = [vr[f"u_{k}"] for k in sc.model.input_names]
    raw = fmu.dll.fmi2DoStep
    raw.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    raw.restype = ctypes.c_int
    h, rows = sc.h, len(run.t)
    times: dict[str, list[float]] = {k: [] for k in ("raw", "fmpy", "master", "call")}

    def restart():
        fmu.reset()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()

    for _ in range(repeats):
        for kind in ("raw", "fmpy", "master"):
            restart()
            for i in range(rows):
                q, qdot = list(run.q[i]), list(run.qdot[i])
                if kind == "master":
                    t0 = time.perf_counter_ns()
                    fmu.setReal(q_vr, q)
                    fmu.setReal(qd_vr, qdot)
                    fmu.doStep(i * h, h)
                    fmu.getReal(u_vr)
                    times["master"].append(time.perf_counter_ns() - t0)
                    continue
                fmu.setReal(q_vr, q)
                fmu.setReal(qd_vr, qdot)
                if kind == "raw":
                    t0 = time.perf_counter_ns()
                    status = raw(fmu.component, i * h, h, 1)
                    times["raw"].append(time.perf_counter_ns() - t0)
                    assert status == 0
                else:
                    times["fmpy"].append(_ns(fmu.doStep, i * h, h))
        times["call"] += [_ns(fmu.getInteger, [vr["status"]]) for _ in range(rows)]
    u = np.array(fmu.getReal(u_vr))
    assert np.max(np.abs(u - run.u[-1])) <= 1e-9 * np.max(np.abs(run.u))
    fmu.terminate()
    fmu.freeInstance()
    out = {k: float(np.median(v)) / 1e3 for k, v in times.items()}
    out["batch"] = float(np.median(run.step_time_s)) * 1e6
    out["export_s"] = export_s
    out["size_kib"] = path.stat().st_size / 1024
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=["paper", "spatial"])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    rows = [
        ("batch step (sv_simulate)", "batch"),
        ("fmi2DoStep, ctypes", "raw"),
        ("doStep, FMPy", "fmpy"),
        ("one master step, FMPy", "master"),
        ("FMPy call overhead (getInteger)", "call"),
    ]
    with tempfile.TemporaryDirectory() as tmp:
        results = {name: bench(name, args.repeats, Path(tmp)) for name in args.scenarios}
    print(f"medians over every step of {args.repeats} repeats, microseconds")
    print(f"{'':34s}" + "".join(f"{name:>14s}" for name in results))
    for label, key in rows:
        print(f"{label:34s}" + "".join(f"{r[key]:14.1f}" for r in results.values()))
    print(f"{'FMU size, KiB':34s}" + "".join(f"{r['size_kib']:14.0f}" for r in results.values()))
    print(f"{'export, s':34s}" + "".join(f"{r['export_s']:14.1f}" for r in results.values()))
