"""The double pendulum crane's 2 m move (scenarios/double_pendulum_crane_stable.toml) by
the optimal-control inversion, and the study behind it (docs/inversion.md, "The double
pendulum crane's move at the usual step").

For each h: the exact stacked system of eq. (8) linearised along the optimal inverse (its
one-step maps, their spectral radius, the growth of their product: how much the forward
step, or the square horizon solve of method "stable", amplifies a perturbation), the
forward method's failure time, and the optimal inverse (iterations, wall time, output
error, boundary residuals, the error in u against h, the plant under the feedforward
alone and in the closed loop). Run: python benchmarks/bench_inversion_crane.py
"""

from __future__ import annotations

import sys

import numpy as np

from servoctc import ConvergenceError
from servoctc.inversion import invert, step_growth, track
from servoctc.scenario.files import builtin_scenario

STEPS = (0.04, 0.02, 0.01, 0.005)


def main() -> int:
    sc = builtin_scenario("double_pendulum_crane_stable")
    runs = {}
    for h in STEPS:
        try:
            invert(sc, "forward", h=h)
            fwd = "runs"
        except ConvergenceError as exc:
            fwd = f"fails at t = {exc.t:.4g} s" if exc.t is not None else "fails"
        ff = invert(sc, "optimal", h=h)
        runs[h] = ff
        g = step_growth(sc.model, ff)
        rho, window = g.radius, g.window
        print(
            f"h = {h:g} s: forward {fwd}; exact rows: max spectral radius {rho.max():.4g} "
            f"(> 1 on {np.mean(rho > 1) * 100:.0f} % of the steps), growth over the move "
            f"exp({window:.1f}) = {np.exp(window):.3g}"
        )
        print(
            f"  optimal: {ff.iterations} Newton steps, {ff.wall_time_s:.3g} s, max |g(q) - p| "
            f"{ff.max_servo_error:.3g} m, max |F| {np.abs(ff.u).max():.5g} N, boundary "
            f"residuals {ff.boundary_residuals}"
        )
    # the error in u as h halves, on the rows of the coarsest step, against the Richardson
    # extrapolation 2 u(h/2) - u(h) of the two finest steps (first order)
    fine = invert(sc, "optimal", h=STEPS[-1] / 2)
    c = round(STEPS[0] / fine.h)
    ref = 2 * fine.u[::c] - runs[STEPS[-1]].u[:: c // 2]
    errs = [float(np.abs(runs[h].u[:: round(STEPS[0] / h)] - ref).max()) for h in STEPS]
    order = np.polyfit(np.log(STEPS), np.log(errs), 1)[0]
    print("error in F (Richardson):", [f"{e:.4g}" for e in errs], f"fitted order {order:.3f}")
    for h in (0.02, 0.01, 0.005):
        s = sc.replace(h=h)
        r = track(s, runs[h])
        err = np.abs(r.q[:, 3] - s.reference(r.t)[:, 0]).max()
        print(f"closed loop, Baumgarte plant, h = {h:g} s: max |xL - p| = {err * 1e3:.3f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
