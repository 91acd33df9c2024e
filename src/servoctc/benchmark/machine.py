"""The machine a benchmark runs on: its description (:func:`machine`) and the arithmetic
floor of one closed-loop step at its dense-LU throughput (:func:`floor_us`)."""

from __future__ import annotations

import os
import platform
import statistics
import time
from typing import Any

import numpy as np

from .._version import __version__

__all__ = ["floor_us", "machine"]


def machine() -> dict[str, Any]:
    """CPU, cores and versions, for the record."""
    import casadi
    import scipy

    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "load_1min": round(load, 2),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "casadi": casadi.__version__,
        "servoctc": __version__,
        "platform": platform.platform(),
    }


def floor_us(sc, iters: float) -> tuple[float, dict[str, float]]:
    """Flops of one step with ``iters`` Newton updates, at LAPACK's LU throughput."""
    import scipy.linalg

    ctrl, plant = sc.replace(backend="vm").controller(), sc.replace(backend="vm").plant()
    nz, nk = ctrl.nz, sc.model.n + sc.model.m
    fj = ctrl.parametric_residual_jacobian_function.n_instructions()
    kkt = plant.parametric_kkt_function.n_instructions()
    lu = lambda k: 2 / 3 * k**3 + 2 * k**2  # noqa: E731
    A = np.random.default_rng(0).standard_normal((400, 400))
    reps = []
    for _ in range(7):
        t0 = time.perf_counter()
        scipy.linalg.lu_factor(A)
        reps.append(time.perf_counter() - t0)
    gflops = (2 / 3 * 400**3) / statistics.median(reps) / 1e9
    flops = (iters + 1) * fj + iters * lu(nz) + 4 * (kkt + lu(nk))
    return flops / (gflops * 1e9) * 1e6, {
        "lapack_lu_gflops": gflops,
        "flops_per_step": flops,
        "instructions_F_and_J": fj,
        "instructions_kkt": kkt,
        "nz": nz,
    }
