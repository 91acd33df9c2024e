"""Reproduce the comparison tables of docs/analysis.md (about 10 s).

Run from the repository root: ``.venv/bin/python docs/compare_paper_gains.py``.
"""

from pathlib import Path

import pandas as pd

from servoctc import blended_ramp, quintic, ramp
from servoctc.analysis.stability import analyze
from servoctc.analysis.tuning import compare_runs, grid_spectral_radii, read_gains
from servoctc.cases.acroboter_planar import paper_reference, paper_scenario

HERE = Path(__file__).parent


def paper_task(w):
    return paper_reference(w)


def main() -> None:
    sc = paper_scenario()
    gains = {"paper": (sc.KP, sc.KD)}
    for tag, fname in (
        ("lqr", "paper_tuned_gains.toml"),
        ("diag", "paper_tuned_gains_diagonal.toml"),
    ):
        gains[tag] = read_gains(HERE / fname).for_model(sc.model)
    refs = {
        "ramp": paper_task(ramp),
        "quintic": paper_task(quintic),
        "blend0.5": paper_task(lambda a, b: blended_ramp(a, b, 0.5)),
    }
    for tag, (KP, KD) in gains.items():
        r = grid_spectral_radii(sc, KP, KD, levels=3)
        s, f = analyze(sc, "start", KP=KP, KD=KD), analyze(sc, "final", KP=KP, KD=KD)
        print(
            f"{tag}: radius over 81 poses {r.min():.5f} .. {r.max():.5f} ({(r >= 1).sum()} >= 1); "
            f"start {s.spectral_radius:.6f}, final {f.spectral_radius:.6f}"
        )
    runs = {
        f"{g}/{rn}": sc.replace(KP=KP, KD=KD, reference=R).run()
        for g, (KP, KD) in gains.items()
        for rn, R in refs.items()
    }
    df = compare_runs(runs, window=(5.0, 6.0))
    mm = [c for c in df if c.startswith(("err_", "resid_"))]
    df[mm] *= 1e3  # mm
    with pd.option_context("display.width", 250, "display.max_columns", 50):
        print(df.round(3).T)


if __name__ == "__main__":
    main()
