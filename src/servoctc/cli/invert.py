"""``servoctc invert SCENARIO --out DIR``: the feedforward of a task over its horizon."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from ._app import (
    ScenarioArgument,
    SetOption,
    StepOption,
    TFinalOption,
    app,
    check_out_folder,
    positive_or_none,
    resolve_scenario,
)


class Method(StrEnum):
    stable = "stable"
    forward = "forward"
    optimal = "optimal"


@app.command()
def invert(
    out: Annotated[
        Path,
        typer.Option("--out", help="Output folder (feedforward.csv, feedforward.json)."),
    ],
    scenario_path: ScenarioArgument = None,
    set_: SetOption = None,
    dt: StepOption = None,
    t_final: TFinalOption = None,
    method: Annotated[
        Method | None,
        typer.Option(
            "--method",
            help="stable: the horizon solve (unstable internal modes end at rest at "
            "t_final: pre-actuation); forward: the paper's step forward in time, zero gains; "
            "optimal: the servo-constraints relaxed to least squares, rest at both ends. "
            "Default: the scenario's [inversion] method when it is stable or optimal, "
            "else stable.",
            show_default=False,
        ),
    ] = None,
    tol: Annotated[
        float | None,
        typer.Option(
            "--tol",
            callback=positive_or_none,
            help="Newton tolerance on ||R||_inf of the stacked residual (default 1e-10).",
            show_default=False,
        ),
    ] = None,
    max_iter: Annotated[
        int | None,
        typer.Option(
            "--max-iter", min=1, help="Newton iterations (default 50).", show_default=False
        ),
    ] = None,
    input_weight: Annotated[
        float | None,
        typer.Option(
            "--input-weight",
            callback=positive_or_none,
            help="optimal: the least-squares weight on every input, 1/unit^2 (default the "
            "scenario's [inversion] input_weight, else 1e-12).",
            show_default=False,
        ),
    ] = None,
    output_weight: Annotated[
        float | None,
        typer.Option(
            "--output-weight",
            callback=positive_or_none,
            help="optimal: the weight on every output's error, 1/unit^2 (default the "
            "scenario's [inversion] output_weight, else 1).",
            show_default=False,
        ),
    ] = None,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="No summary (warnings are still printed).")
    ] = False,
) -> None:
    """Invert the scenario's task over its whole horizon [0, t_final] at once (the stable
    inverse, bounded for non-minimum-phase tasks) and write the rows (feedforward.csv:
    t, q_*, qdot_*, u_*, lambda_*) and the summary (feedforward.json) into --out.
    A failure to converge exits with code 1 and leaves --out as it was."""
    from ..inversion import InversionOptions
    from ..inversion import invert as run_inversion  # the API, loaded by the command only
    from ..output.feedforward import FEEDFORWARD_JSON, write_feedforward

    check_out_folder(out, FEEDFORWARD_JSON)
    scenario = resolve_scenario(scenario_path, set_ or [])
    if method is None:  # the scenario's own inverse, else the stable one
        method = Method(scenario.inversion if scenario.inversion != "forward" else "stable")
    for flag, val in (("--input-weight", input_weight), ("--output-weight", output_weight)):
        if val is not None and method is not Method.optimal:
            raise typer.BadParameter(
                f"{val!r} with --method {method.value}: the weight is the optimal method's "
                "cost; expected --method optimal",
                param_hint=f"'{flag}'",
            )
    # the scenario's [inversion] output_weight, input_weight, overridden by those given
    opts = InversionOptions.for_scenario(
        scenario,
        tol=tol,
        max_iter=max_iter,
        input_weight=input_weight,
        output_weight=output_weight,
    )
    res = run_inversion(scenario, method.value, h=dt, t_final=t_final, options=opts)
    for w in res.warnings:
        typer.echo(f"warning: {w}", err=True)
    paths = write_feedforward(res, out)
    if not quiet:
        _print(res, paths)


def _print(res, paths) -> None:
    d = res.to_dict()
    typer.echo(
        f"{res.scenario}: {d['method']} inverse {d['status']} after {d['iterations']} Newton "
        f"iteration(s), {d['wall_time_s']:.3g} s; h = {d['h']:g} s, {len(res)} rows"
    )
    typer.echo(
        f"  internal modes: {d['stable_modes']} stable (incl. marginal), "
        f"{d['unstable_modes']} unstable; max |g(q) - p| = {d['max_servo_error']:.3g}"
    )
    for key in ("pre_actuation", "post_actuation"):
        iv = d[key]
        text = "none" if iv is None else f"[{iv[0]:.4g}, {iv[1]:.4g}] s"
        typer.echo(f"  {key.replace('_', '-')}: {text}")
    typer.echo(f"  wrote {paths['csv']} and {paths['json']}")
