"""Wall time and memory of ``servoctc.inversion.invert`` against the horizon and the model.

A benchmark, not a test: ``python benchmarks/bench_inversion.py [--repeats 3]
[--horizons 1 10 100] [--json FILE]``. Each (case, horizon) runs in a fresh Python process
(so that its peak resident memory is its own): the model and its CasADi functions are
built and one small inversion is run first (the warm-up: function construction is not
counted), then the timed inversions at ``h = 0.01`` s. Reported per case and horizon:

``rows``, ``unknowns``
    ``N + 1`` and ``(N + 1) nz + n_u`` of the stacked system;
``iterations``
    Newton updates of the whole horizon;
``total_s``
    :func:`~servoctc.inversion.invert` end to end, best of ``repeats`` (the rest poses,
    the zero dynamics at both ends, the guess, Newton, the result);
``newton_s``
    its Newton iteration alone (``FeedforwardResult.wall_time_s``), best of ``repeats``;
``peak_rss_mib``, ``rss_growth_mib``
    the process's peak resident memory, and its growth over the warmed-up process.

Cases (a move of 0.5 m in 2 s in the middle of the horizon, or in a horizon under 5 s
one of 0.4 T with the same largest acceleration; the shipped reference for the robots):

``two_mass_nmp``  n = 2, nz = 5, linear, non-minimum phase;
``cart_pole_tip`` n = 3, nz = 8, nonlinear, non-minimum phase (the point beyond the bob,
                  ``tests/test_inversion.py``);
``paper``         n = 7, nz = 20, the planar ACROBOTER's scenario (its moves in 2-4 s,
                  at rest after);
``spatial``       n = 17, nz = 49, ``scenarios/spatial.toml``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = ("two_mass_nmp", "cart_pole_tip", "paper", "spatial")
H = 0.01


def _rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def build(case: str, T: float):
    from servoctc import Reference, smoothstep
    from servoctc.scenario.files import load_scenario

    # the move: 0.5 m in 2 s in the middle of the horizon; in a horizon shorter than 5 s
    # a move of 0.4 T with the same largest acceleration (0.5 m (0.2 T / 1 s)^2)
    d = min(2.0, 0.4 * T)
    move = 0.5 * (d / 2.0) ** 2 * smoothstep(0.5 * (T - d), 0.5 * (T + d), order=4)
    if case == "two_mass_nmp":
        sc = load_scenario(ROOT / "scenarios" / "two_mass_nmp.toml")
        return sc.replace(reference=Reference({"y": 1.5 + move}), t_final=T, backend="vm")
    if case == "cart_pole_tip":
        sys.path.insert(0, str(ROOT))
        from tests.test_inversion import cart_pole_tip

        return cart_pole_tip().replace(reference=Reference({"y": move}), t_final=T)
    path = None if case == "paper" else ROOT / "scenarios" / f"{case}.toml"
    return load_scenario(path).replace(t_final=T, backend="vm")


def one(case: str, T: float, repeats: int) -> dict:
    """In this process: warm up, then time ``repeats`` inversions of ``case`` over ``T``."""
    from servoctc.inversion import invert

    invert(build(case, 1.0), h=H)  # the CasADi functions, built once per model
    sc = build(case, T)
    base = _rss_mib()
    best, newton, res = float("inf"), float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = invert(sc, h=H)
        best = min(best, time.perf_counter() - t0)
        newton = min(newton, res.wall_time_s)
    nz = res.q.shape[1] * 2 + res.u.shape[1] + res.lam.shape[1]
    return {
        "case": case,
        "t_final": T,
        "rows": len(res),
        "nz": nz,
        "unknowns": len(res) * nz + res.unstable_modes,
        "unstable_modes": res.unstable_modes,
        "iterations": res.iterations,
        "total_s": best,
        "newton_s": newton,
        "peak_rss_mib": _rss_mib(),
        "rss_growth_mib": _rss_mib() - base,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--horizons", type=float, nargs="+", default=[1.0, 10.0, 100.0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--one", nargs=2, metavar=("CASE", "T"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(args.one[0], float(args.one[1]), args.repeats)))
        return
    from servoctc.benchmark import machine

    rows = []
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    for case in args.cases:
        for T in args.horizons:
            out = subprocess.run(
                [sys.executable, __file__, "--one", case, str(T), "--repeats", str(args.repeats)],
                capture_output=True, text=True, check=True, env=env,
            )  # fmt: skip
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
            r = rows[-1]
            print(
                f"{case:14s} T = {T:6g} s  rows {r['rows']:6d}  unknowns {r['unknowns']:7d}  "
                f"iterations {r['iterations']:2d}  total {r['total_s']:8.3f} s  newton "
                f"{r['newton_s']:8.3f} s  peak RSS {r['peak_rss_mib']:7.1f} MiB "
                f"(+{r['rss_growth_mib']:.1f})",
                flush=True,
            )
    if args.json:
        args.json.write_text(json.dumps({"machine": machine(), "h": H, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
