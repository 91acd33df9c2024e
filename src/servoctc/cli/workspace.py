"""``servoctc workspace SCENARIO --grid ... --out DIR``: where the robot can hold a pose."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import ExecutorKind, ScenarioArgument, SetOption, app, resolve_scenario
from ._app import parse_assignments as _pairs


@app.command()
def workspace(
    out: Annotated[
        Path,
        typer.Option(
            "--out", help="Output folder (workspace.csv, slices.png, volume.png, workspace.json)."
        ),
    ],
    grid: Annotated[
        list[str],
        typer.Option(
            "--grid",
            metavar="OUTPUT=START:STOP:NUM",
            help="A gridded output, e.g. --grid x_SU=-0.6:0.6:25 (repeatable, 1-3 axes for "
            "the figures).",
        ),
    ],
    scenario_path: ScenarioArgument = None,
    set_: SetOption = None,
    at: Annotated[
        list[str] | None,
        typer.Option(
            "--at",
            metavar="OUTPUT=VALUE",
            help="Value of an output that is not gridded (default: its trajectory's start "
            "value, e.g. the climbing unit's place, h_CC, the orientation; repeatable).",
        ),
    ] = None,
    t_min: Annotated[
        float | None,
        typer.Option("--t-min", help="Every cable's lowest tension, N (default: the scenario's)."),
    ] = None,
    t_max: Annotated[
        float | None,
        typer.Option("--t-max", help="Every cable's highest tension, N (default: none)."),
    ] = None,
    max_abs: Annotated[
        list[str] | None,
        typer.Option(
            "--max-abs",
            metavar="INPUT=VALUE",
            help="|u| <= VALUE for an input, e.g. a fan's thrust --max-abs F_T1=40 (repeatable).",
        ),
    ] = None,
    executor: Annotated[
        ExecutorKind,
        typer.Option("--executor", help="Where the chunks of poses run."),
    ] = ExecutorKind.serial,
    workers: Annotated[
        int | None,
        typer.Option("--workers", min=1, help="Processes or Dask workers (default: cores)."),
    ] = None,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="No figures.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary.")] = False,
) -> None:
    """For every pose of the grid (the other outputs at their start values, or --at), is
    there a static balance with every input within its limits, and how far is the
    nearest input from its limit (the margin, N)? Writes workspace.csv, slices.png,
    volume.png and workspace.json (the feasible volume) into --out."""
    from ..output.atomic import check_target
    from ..output.planning_files import WORKSPACE_JSON, write_workspace
    from ..planning.workspace import parse_axis
    from ..planning.workspace import workspace as run_workspace
    from ..sweep.executors import make_executor

    if out.exists() and not out.is_dir():
        raise typer.BadParameter(f"{str(out)!r} is a file; expected a folder", param_hint="'--out'")
    check_target(out, WORKSPACE_JSON)
    axes = dict(parse_axis(g) for g in grid)
    scenario = resolve_scenario(scenario_path, set_ or [])
    md = scenario.model
    lower, upper = {}, {}
    for name in md.unilateral_inputs:
        if t_min is not None:
            lower[name] = t_min
        if t_max is not None:
            upper[name] = t_max
    for name, x in _pairs(max_abs, "--max-abs", "INPUT").items():
        lower[name], upper[name] = -abs(x), abs(x)
    ex = make_executor(executor.value, workers=workers)
    with ex:
        res = run_workspace(
            scenario,
            axes,
            at=_pairs(at, "--at", "OUTPUT") or None,
            lower=lower or None,
            upper=upper or None,
            executor=ex,
        )
    paths = write_workspace(res, out, figures=not no_figures)
    if not quiet:
        d = res.to_dict()
        typer.echo(
            f"{res.scenario}: {d['feasible']} of {d['poses']} poses feasible "
            f"({d['balanced']} with a static balance); feasible {res.measure_name} "
            f"{res.feasible_measure:.4g} {res.measure_unit}; {d['wall_time_s']:.3g} s on "
            f"{d['executor']} ({d['workers']} workers)"
        )
        if d["max_margin"] is not None:
            where = ", ".join(f"{k} = {v:.4g}" for k, v in d["max_margin_at"].items())
            typer.echo(f"  largest margin {d['max_margin']:.4g} N at {where}")
        typer.echo(f"  wrote {paths['csv']} and {paths['json']}")
