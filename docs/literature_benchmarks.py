"""Reproduce the tables of docs/benchmarks.md (about a minute on one core).

Run from the repository root: ``.venv/bin/python docs/literature_benchmarks.py``.
"""

from __future__ import annotations

import numpy as np

from servoctc.analysis.feasibility import ideal_inputs
from servoctc.analysis.zero_dynamics import scenario_zero_dynamics, zero_dynamics
from servoctc.cases import cart_pole, crane, crane_winch, mass_spring_chain, two_link_arm
from servoctc.cases import two_mass_nmp as nmp
from servoctc.cases.acroboter_planar import paper_scenario

HS = (0.02, 0.01, 0.005)


def order(hs, errs) -> float:
    return float(np.polyfit(np.log(hs), np.log(errs), 1)[0])


def feedforward_errors(builder, flat) -> np.ndarray:
    """max |u_BE,i - u_flat(t_{i+1})| per input, for each h of HS (no gains)."""
    rows = []
    for h in HS:
        sc = builder(h=h, KP=0.0, KD=0.0)
        ide = ideal_inputs(sc)
        Uf = np.array([np.array(flat(t + h)[1]).ravel() for t in ide["t"]])
        rows.append(np.abs(ide["u"] - Uf).max(axis=0))
    return np.array(rows)


def flat_table() -> None:
    print("| benchmark | input | h = 20 ms | 10 ms | 5 ms | fitted order |")
    print("|---|---|---|---|---|---|")
    cases = [
        ("crane_winch", crane_winch.scenario, crane_winch.flat_inverse(), ("F [N]", "tau [N m]")),
        (
            "mass_spring_chain (n = 2)",
            mass_spring_chain.scenario,
            mass_spring_chain.flat_inverse(mass_spring_chain.scenario().reference, 2),
            ("F [N]",),
        ),
    ]
    for name, builder, flat, inputs in cases:
        E = feedforward_errors(builder, flat)
        for k, inp in enumerate(inputs):
            cells = " | ".join(f"{e:.4g}" for e in E[:, k])
            print(f"| {name} | {inp} | {cells} | {order(HS, E[:, k]):.3f} |")
    print(f"\nstatic winch torque -r m_L g = {crane_winch.static_torque():.4g} N m")


def zero_dynamics_table() -> None:
    print("\n| task | classification | eigenvalues (1/s) | closed form |")
    print("|---|---|---|---|")
    L, g = cart_pole.scenario().parameters["L"], 9.81
    om = np.sqrt(g / 0.5 * ((0.5 + 9.3) / 0.7 + 9.3 / 0.75))
    rows = [
        (
            "cart_pole (cart output)",
            cart_pole.scenario(),
            f"+-i sqrt(g/L) = +-{np.sqrt(g / L):.6g}i",
        ),
        ("crane", crane.scenario(), "none (flat)"),
        ("crane_winch", crane_winch.scenario(), "none (flat)"),
        ("mass_spring_chain", mass_spring_chain.scenario(), "none (flat)"),
        ("two_link_arm", two_link_arm.scenario(), "none (fully actuated)"),
        ("planar ACROBOTER (paper, start)", paper_scenario(), f"+-{om:.6g}i (connector swing)"),
        ("two_mass_nmp (alpha = 1.5)", nmp.scenario(), "0.1 +- sqrt(2.01) = 1.51774, -1.31774"),
    ]
    for name, sc, closed in rows:
        zd = scenario_zero_dynamics(sc)
        ev = ", ".join(f"{z.real:+.6g}{z.imag:+.6g}i" for z in zd.eigenvalues) or "none"
        print(f"| {name} | {zd.classification} (index {zd.index}) | {ev} | {closed} |")
    for alpha, d in ((0.5, 0.1), (0.0, 0.0), (1.0, 0.1), (2.5, 0.0)):
        zd = zero_dynamics(nmp.two_mass_model(alpha, d=d), guess=[0.0, 1.0])
        cf = nmp.zero_dynamics_closed_form(alpha, d=d)
        dev = float(np.max(np.abs(zd.eigenvalues - cf))) if cf.size else 0.0
        print(f"| two_mass alpha={alpha}, d={d} | {zd.classification} | max dev {dev:.2g} | |")


def chain_table() -> None:
    hs = (0.4, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005)
    # (tol, min_iter): the paper's Newton at three tolerances, then every step updated
    runs = ((1e-8, 0), (1e-10, 0), (1e-12, 0), (1e-10, 1))
    for duration in (10.0, 20.0):
        print(f"\nchain, x_1 moving 1 m in {duration:g} s (smoothstep of order 2n)")
        heads = [f"tol {t:g}" + (f", min_iter {m}" if m else "") for t, m in runs]
        print("| n | index | max abs F [N] | h [s] | " + " | ".join(heads) + " |")
        print("|---|---|---|---|" + "---|" * len(runs))
        for n in (2, 3, 4):
            flat = mass_spring_chain.flat_inverse(
                mass_spring_chain.chain_reference(n, t1=0.5, t2=0.5 + duration), n
            )
            umax = max(abs(float(flat(t)[1])) for t in np.linspace(0, duration + 1, 4001))
            for h in hs:
                errs = [
                    mass_spring_chain.feedforward_error(
                        n, h, tol, duration=duration, min_iter=min_iter
                    )
                    for tol, min_iter in runs
                ]
                cells = " | ".join(
                    "fails"
                    if not np.isfinite(e)
                    else f"{e:.3g} ({100 * e / umax:.0f} %)"
                    if e < 100 * umax
                    else f"{e:.3g}"
                    for e in errs
                )
                print(f"| {n} | {2 * n + 1} | {umax:.3g} | {h:g} | {cells} |")


if __name__ == "__main__":
    flat_table()
    zero_dynamics_table()
    chain_table()
