"""``servoctc tune``: design gains on the linearised closed loop, write a gains file."""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from ._app import Failed, ScenarioArgument, app, resolve_scenario
from .analyze import GUESS_HELP, parse_guess


class Method(StrEnum):
    lqr = "lqr"
    diagonal = "diagonal"


def _radius(value: float) -> float:
    if not 0 < value < 1:
        raise typer.BadParameter(
            f"{value!r} is invalid; expected a spectral radius per step in (0, 1) "
            "(a radius >= 1 is an unstable loop)"
        )
    return value


@app.command()
def tune(
    scenario_path: ScenarioArgument = None,
    out: Annotated[Path, typer.Option("--out", help="Gains file to write (TOML).")] = Path(
        "gains.toml"
    ),
    levels: Annotated[int, typer.Option("--levels", min=2, help="Grid levels per output.")] = 2,
    samples: Annotated[
        int, typer.Option("--samples", min=0, help="Extra poses along the reference.")
    ] = 7,
    sweeps: Annotated[int, typer.Option("--sweeps", min=1, help="Coordinate sweeps.")] = 2,
    target: Annotated[
        float,
        typer.Option(
            "--target",
            callback=_radius,
            help="Spectral radius per step to reach, in (0, 1).",
        ),
    ] = 0.995,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing gains file.")] = False,
    method: Annotated[
        Method, typer.Option("--method", help="lqr (full matrices) or diagonal (search).")
    ] = Method.lqr,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object (the gains included).")
    ] = False,
    guess: Annotated[str | None, typer.Option("--guess", help=GUESS_HELP)] = None,
) -> None:
    """Design gains for a stable loop over the task's workspace; write a gains file.

    The file (TOML) is what run, analyze and check accept with --gains.
    """
    from ..analysis.tuning import tune as run_tune
    from ..scenario.gains_file import write_gains

    if out.is_dir():
        raise typer.BadParameter(f"{str(out)!r} is a folder; expected a file", param_hint="'--out'")
    if scenario_path is not None and out.resolve() == scenario_path.resolve():
        raise typer.BadParameter(
            f"{str(out)!r} is the input scenario; tune never overwrites it", param_hint="'--out'"
        )
    if out.exists() and not force:
        raise typer.BadParameter(
            f"{str(out)!r} exists; give --force to replace it", param_hint="'--out'"
        )
    sc = resolve_scenario(scenario_path)
    res = run_tune(
        sc,
        method=method.value,
        levels=levels,
        samples=samples,
        sweeps=sweeps,
        target=target,
        guess=parse_guess(sc, guess),
    )
    if not res.target_met:
        raise Failed(
            f"tune: the {method.value} design reaches spectral radius "
            f"{res.radius_after.max():.6g} per step (verified on the exact one-step map at "
            f"{res.grid.shape[0]} poses), above --target {target:g}; no gains file written"
        )
    write_gains(out, res.gains)
    if as_json:
        typer.echo(json.dumps({"out": str(out), **res.to_dict()}))
        return
    d = res.to_dict()
    (b0, b1), (a0, a1) = d["spectral_radius_before"], d["spectral_radius_after"]
    n = len(d["coordinates"])
    typer.echo(
        f"tune: {method.value} design verified on the exact one-step map at {d['poses']} "
        f"poses ({d['evaluations']} evaluations)\n"
        f"spectral radius per step: {b0:.6g} to {b1:.6g} with the scenario's gains, "
        f"{a0:.6g} to {a1:.6g} with the new ones (target {target:g}: met)\n"
        f"wrote {out} (KP and KD, {n} x {n}; run, analyze and check take it with --gains)"
    )
