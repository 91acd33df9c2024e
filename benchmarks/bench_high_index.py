"""High-index tasks at the usual step: the usable step sizes before and after the remedy of
docs/inversion.md ("High-index tasks at the usual step").

A benchmark, not a test: ``python benchmarks/bench_high_index.py [--json FILE]
[--quick]``. It runs the paper's forward step with zero gains and the measured state equal
to the desired one (the ideal feedforward) on the VM and reports, per task and step
``h``, the largest error of the input against its closed form and the Newton updates per
step (mean and largest):

``before``
    the smoothstep evaluated by Horner's rule on its coefficients (the form of the earlier
    releases, rebuilt here from ``smoothstep_coefficients``) and ``Newton(min_iter=0)``,
    at ``tol = 1e-12`` (the chains' table in docs/benchmarks.md) and the default
    ``1e-10``;
``after``
    ``smoothstep`` as shipped (the Bernstein form from order 5 on) and
    ``Newton(min_iter=1)`` at the default ``tol = 1e-10``.

Tasks:

``chain n``  ``mass_spring_chain`` with ``n = 2, 3, 4`` masses of 1 kg (index 5, 7, 9),
             the first mass moving 1 m in 20 s (the table of docs/benchmarks.md), against
             the flat inverse ``mass_spring_chain.flat_inverse``;
``crane``    ``scenarios/double_pendulum_crane.toml`` (index 7 at rest), its 2 m move in
             6 s and a move of 2 mm (the linear regime), against the flat inverse of the
             crane linearised at rest (``F = m_c x_c'' + m_h x_h'' + m_L x_L''`` with
             ``x_h = p + L2/g p''``, ``x_c = x_h + L1 (m_h x_h'' + m_L p'')/((m_h + m_L) g)``).

"usable": an error below 10 % of the largest input.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HS = (0.4, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005)
CRANE_HS = (0.08, 0.04, 0.02, 0.01, 0.005)


def horner_smoothstep(t1: float, t2: float, k: int):
    """The smoothstep of order ``k`` as the earlier releases evaluated it (Horner's rule)."""
    from servoctc.trajectories.profiles import Profile, T, smoothstep_coefficients

    coef = smoothstep_coefficients(k)
    tau = ca.fmin(ca.fmax((T - t1) / (t2 - t1), 0.0), 1.0)
    poly = coef[-2] + coef[-1] * tau
    for c in reversed(coef[:-2]):
        poly = c + tau * poly
    return Profile(tau ** (k + 1) * poly, f"horner_smoothstep{k}")


def run_forward(scenario, exact_u) -> dict:
    """The ideal feedforward of ``scenario`` against ``exact_u(t)`` (N) at ``t_{i+1}``
    (``None``: no closed form, only whether it runs and its iterations)."""
    from servoctc._core.errors import ServoctcError
    from servoctc.simulation.simulate import steps

    h = scenario.h
    loop = scenario.controller().loop(scenario.reference, scenario.qd0, scenario.yd0)
    N = steps(scenario.t_final, h)
    U, its = np.empty(N + 1), []
    t0 = time.perf_counter()
    try:
        for i in range(N + 1):
            st = loop.step(loop.desired.qd, loop.desired.yd)
            U[i] = st.u[0]
            its.append(st.iterations)
    except ServoctcError as exc:
        return {"status": "failed", "t_fail": float(exc.t), "message": str(exc)[:200]}
    out = {"status": "ok", "error": None, "relative": None, "usable": None}
    if exact_u is not None:
        exact = exact_u((np.arange(N + 1) + 1) * h)
        err, umax = float(np.max(np.abs(U - exact))), float(np.max(np.abs(exact)))
        out.update(error=err, relative=err / umax, usable=err < 0.1 * umax)
    return {
        **out,
        "u_max": float(np.max(np.abs(U))),
        "iterations_mean": float(np.mean(its)),
        "iterations_max": int(np.max(its)),
        "wall_s": time.perf_counter() - t0,
    }


def chain_case(n: int, h: float, variant: str) -> dict:
    from servoctc import Reference
    from servoctc.cases import mass_spring_chain as msc
    from servoctc.trajectories import smoothstep

    t1, duration = 0.5, 20.0
    if variant.startswith("before"):
        prof = horner_smoothstep(t1, t1 + duration, 2 * n)
    else:
        prof = smoothstep(t1, t1 + duration, order=2 * n)
    ref = Reference({"x_first": prof})
    tol = 1e-12 if variant == "before_1e-12" else 1e-10
    min_iter = 1 if variant == "after" else 0
    sc = msc.chain_scenario(n, h=h, tol=tol, min_iter=min_iter, t_final=duration + 2.0).replace(
        reference=ref, backend="vm"
    )
    flat = msc.flat_inverse(ref, n)
    fmap = flat.map(1)

    def exact(t):
        return np.array([float(fmap(ti)[1]) for ti in t])

    return run_forward(sc, exact)


#: the crane's parameters (scenarios/double_pendulum_crane.toml)
MC, MH, ML, L1, L2, G = 10.0, 2.0, 5.0, 1.0, 0.5, 9.81


def crane_linear_flat(p):
    """The crane linearised at rest: the cart force of the load's path ``p`` (a Profile)."""
    d = [p.derivative(k) for k in range(7)]

    def F(t):
        dv = [np.asarray(dk(t), dtype=float) for dk in d]
        xh = [dv[k] + L2 / G * dv[k + 2] for k in range(5)]
        xc2 = xh[2] + L1 * (MH * xh[4] + ML * dv[4]) / ((MH + ML) * G)
        return MC * xc2 + MH * xh[2] + ML * dv[2]

    return F


def crane_case(rise: float, h: float, variant: str) -> dict:
    from servoctc import Reference
    from servoctc.scenario.files import load_scenario
    from servoctc.solvers import Newton
    from servoctc.trajectories import smoothstep

    base = load_scenario(ROOT / "scenarios" / "double_pendulum_crane.toml")
    if variant.startswith("before"):
        prof = rise * horner_smoothstep(0.5, 6.5, 6)
    else:
        prof = rise * smoothstep(0.5, 6.5, order=6)
    tol = 1e-12 if variant == "before_1e-12" else 1e-10
    min_iter = 1 if variant == "after" else 0
    zero = np.zeros((5, 5))
    sc = base.replace(
        reference=Reference({"x_load": prof}),
        h=h,
        solver=Newton(tol=tol, min_iter=min_iter),
        KP=zero,
        KD=zero,
        backend="vm",
    )
    # the linearised flat inverse is the crane's only for small moves (2 mm: to 1e-7 N)
    return run_forward(sc, crane_linear_flat(prof) if rise < 0.01 else None)


VARIANTS = ("before_1e-12", "before_1e-10", "after")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--quick", action="store_true", help="n = 3 and the crane only")
    args = ap.parse_args(argv)
    out: list[dict] = []

    def show(task: str, h: float, variant: str, r: dict) -> None:
        out.append({"task": task, "h": h, "variant": variant, **r})
        if r["status"] == "ok" and r["error"] is None:
            print(
                f"{task:14s} h={h:<6g} {variant:13s} runs, max |u| {r['u_max']:.4g}, "
                f"iterations/step {r['iterations_mean']:.2f} (max {r['iterations_max']})",
                flush=True,
            )
        elif r["status"] == "ok":
            tag = "usable" if r["usable"] else "      "
            print(
                f"{task:14s} h={h:<6g} {variant:13s} err {r['error']:9.3g} "
                f"({100 * r['relative']:8.3g} %) {tag} iterations/step "
                f"{r['iterations_mean']:.2f} (max {r['iterations_max']})",
                flush=True,
            )
        else:
            print(f"{task:14s} h={h:<6g} {variant:13s} fails at t = {r['t_fail']:g} s", flush=True)

    for n in (3,) if args.quick else (2, 3, 4):
        for h in HS:
            for variant in VARIANTS:
                show(f"chain n={n}", h, variant, chain_case(n, h, variant))
    for rise in (2.0, 0.002):
        for h in CRANE_HS:
            for variant in VARIANTS:
                show(f"crane {rise:g} m", h, variant, crane_case(rise, h, variant))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
