"""``servoctc tune``: design gains on the linearised closed loop, write a gains file."""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from ._app import app, resolve_scenario


class Method(StrEnum):
    lqr = "lqr"
    diagonal = "diagonal"


@app.command()
def tune(
    scenario_path: Annotated[
        Path | None, typer.Argument(metavar="[SCENARIO]", help="Scenario file (default: paper).")
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="Gains file to write (TOML).")] = Path(
        "gains.toml"
    ),
    levels: Annotated[int, typer.Option("--levels", min=2, help="Grid levels per output.")] = 2,
    samples: Annotated[
        int, typer.Option("--samples", min=0, help="Extra poses along the reference.")
    ] = 7,
    sweeps: Annotated[int, typer.Option("--sweeps", min=1, help="Coordinate sweeps.")] = 2,
    target: Annotated[float, typer.Option("--target", help="Spectral radius to reach.")] = 0.995,
    method: Annotated[
        Method, typer.Option("--method", help="lqr (full matrices) or diagonal (search).")
    ] = Method.lqr,
) -> None:
    """Design gains for a stable loop over the task's workspace; write a gains file.

    The file (TOML) is what run, analyze and check accept with --gains.
    """
    from ..analysis.tuning import tune as run_tune
    from ..scenario.gains_file import write_gains

    sc = resolve_scenario(scenario_path)
    res = run_tune(
        sc, method=method.value, levels=levels, samples=samples, sweeps=sweeps, target=target
    )
    write_gains(out, res.gains)
    typer.echo(json.dumps({"out": str(out), **res.to_dict()}))
