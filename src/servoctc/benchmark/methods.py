"""The closed-loop step written as a user would in Python, timed by :func:`python_loop`:
Newton with finite differences as in the paper, ``scipy.optimize.fsolve``,
``casadi.rootfinder`` and servoctc's VM controller (:func:`python_methods`; the package
docstring says what each does)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .._core.fastcall import FastFunction
from ..control import BaumgartePlant, DesiredState

__all__ = ["FSOLVE_WORST", "python_loop", "python_methods"]

#: the largest final residual fsolve reached (MINPACK stops on a step criterion, so it may
#: stop short of 1e-10 when "not making good progress")
FSOLVE_WORST = [0.0]


def python_loop(sc, solve, plant) -> tuple[np.ndarray, list[float], list[int]]:
    """The closed loop with ``solve(z_i, q, qdot, p_next) -> (z_next, iterations)``."""
    ctrl = sc.controller()
    N = round(sc.t_final / sc.h)
    p_all = sc.reference(np.arange(N + 2) * sc.h)
    z = ctrl.initial_state(sc.qd0, sc.yd0, p0=p_all[0]).z
    q, qdot = sc.q0.copy(), sc.qdot0.copy()
    n, l = sc.model.n, sc.model.l
    Q, times, iters = np.empty((N + 1, n)), [], []
    clock = time.perf_counter
    for i in range(N + 1):
        Q[i] = q
        t0 = clock()
        z, it = solve(z, q, qdot, p_all[i + 1])
        if i < N:
            q, qdot = plant(q, qdot, z[2 * n : 2 * n + l])
        times.append(clock() - t0)
        iters.append(it)
    return Q, times, iters


def python_methods(sc) -> dict[str, Any]:
    """The methods :func:`python_loop` times on scenario ``sc``, by name: ``(solve,
    plant)`` of ``paper_fd``, ``fsolve``, ``casadi_rootfinder`` and ``vm`` (the package
    docstring)."""
    import casadi as ca
    from scipy.optimize import fsolve

    md, tol = sc.model, sc.solver.tol
    vm_ctrl = sc.replace(backend="vm").controller()
    vm_plant = BaumgartePlant(md, sc.baumgarte, backend="vm")
    F_plain = vm_ctrl.residual_function  # called with numpy: DM conversions, as a user would
    n = md.n
    fixed = (vm_ctrl.KP, vm_ctrl.KD, sc.h)
    step_plain = vm_plant.step_function

    def plant_plain(q, qdot, u):
        q1, v1 = step_plain(q, qdot, u, sc.h)
        return np.array(q1).ravel(), np.array(v1).ravel()

    def paper_fd(z, q, qdot, p):
        args = (z[:n], z[n : 2 * n], q, qdot, p, *fixed)
        for it in range(sc.solver.max_iter + 1):
            F = np.array(F_plain(z, *args)).ravel()
            if np.max(np.abs(F)) <= tol:
                return z, it
            dz = sc.solver.fd_step * np.maximum(1.0, np.abs(z))
            J = np.empty((z.size, z.size))
            for j in range(z.size):
                zp = z.copy()
                zp[j] += dz[j]
                J[:, j] = (np.array(F_plain(zp, *args)).ravel() - F) / dz[j]
            z = z - np.linalg.solve(J, F)
        raise RuntimeError("paper_fd did not converge")

    fastF = FastFunction(vm_ctrl.residual_function)
    fastFJ = FastFunction(vm_ctrl.residual_jacobian_function)
    fsolve_worst = FSOLVE_WORST

    def fsolve_step(z, q, qdot, p):
        args = (z[:n].copy(), z[n : 2 * n].copy(), q, qdot, p, *fixed)
        sol, info, _ier, msg = fsolve(
            lambda x: fastF(x, *args)[0].copy(),
            z,
            fprime=lambda x: fastFJ(x, *args)[1].copy(),
            xtol=1e-13,
            full_output=True,
        )
        r = float(np.max(np.abs(info["fvec"])))
        fsolve_worst[0] = max(fsolve_worst[0], r)
        if r > 1e-6:
            raise RuntimeError(f"fsolve: {msg} (residual {r:.3g})")
        return sol, int(info["nfev"])

    zs = ca.MX.sym("z", vm_ctrl.nz)
    ps = ca.MX.sym("par", 4 * n + md.l)
    Fm = F_plain(
        zs, ps[:n], ps[n : 2 * n], ps[2 * n : 3 * n], ps[3 * n : 4 * n], ps[4 * n :], *fixed
    )
    rf = ca.rootfinder(
        "rf",
        "newton",
        ca.Function("g", [zs, ps], [Fm]),
        {"abstol": tol, "max_iter": sc.solver.max_iter, "error_on_fail": True},
    )

    def rootfinder_step(z, q, qdot, p):
        par = np.concatenate([z[:n], z[n : 2 * n], q, qdot, p])
        out = rf(z, par)
        return np.array(out).ravel(), int(rf.stats()["iter_count"]) if rf.stats() else -1

    def vm_step(z, q, qdot, p):
        d = DesiredState(z[:n], z[n : 2 * n], z[2 * n : 2 * n + md.l], z[2 * n + md.l :])
        s = vm_ctrl.step(d, q, qdot, p)
        return s.desired.z, s.iterations

    return {
        "paper_fd": (paper_fd, plant_plain),
        "fsolve": (fsolve_step, plant_plain),
        "casadi_rootfinder": (rootfinder_step, plant_plain),
        "vm": (vm_step, lambda q, v, u: vm_plant.step(q, v, u, sc.h)),
    }
