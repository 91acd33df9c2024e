"""``servoctc workspace SCENARIO --grid ... --out DIR``: where the robot can hold a pose."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import ExecutorKind, ScenarioArgument, SetOption, app, resolve_scenario
from ._app import parse_assignments as _pairs


def _at_free(
    at: list[str] | None, reach: list[str] | None, scenario
) -> tuple[dict[str, float], dict[str, tuple[float, float] | None]]:
    """``--at`` and ``--reach``: the fixed outputs' values and the free outputs' reach
    (None: the default reach). ``--at free`` frees the climbing unit's outputs
    (:func:`servoctc.planning.workspace.climbing_outputs`), ``--at x_CU=free`` one."""
    from ..planning.workspace import climbing_outputs

    fixed_text, free_names = [], []
    for text in at or []:
        name, sep, val = str(text).partition("=")
        if not sep and name.strip() == "free":
            got = climbing_outputs(scenario.model, scenario.qd0)
            if not got:
                raise typer.BadParameter(
                    f"'free': the model {scenario.model.name!r} has no climbing unit (no "
                    "output that is a driven coordinate); name the outputs, OUTPUT=free",
                    param_hint="'--at'",
                )
            free_names += got
        elif sep and val.strip() == "free":
            free_names.append(name.strip())
        else:
            fixed_text.append(text)
    free: dict[str, tuple[float, float] | None] = dict.fromkeys(free_names)
    for text in reach or []:
        name, sep, rng = str(text).partition("=")
        parts = rng.split(":")
        try:
            if not sep or len(parts) != 2:
                raise ValueError
            lo, hi = float(parts[0]), float(parts[1])
        except ValueError:
            raise typer.BadParameter(
                f"{text!r} is invalid; expected OUTPUT=LO:HI (m, e.g. x_CU=-1:1)",
                param_hint="'--reach'",
            ) from None
        if name.strip() not in free:
            raise typer.BadParameter(
                f"{text!r}: {name.strip()!r} is not free; free it with --at free or "
                f"--at {name.strip()}=free",
                param_hint="'--reach'",
            )
        free[name.strip()] = (lo, hi)
    return _pairs(fixed_text, "--at", "OUTPUT"), free


@app.command()
def workspace(
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            help="Output folder (workspace.csv, slices.png, volume.png, workspace.html, "
            "workspace.json).",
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
            "value, e.g. the climbing unit's place, h_CC, the orientation; repeatable). "
            "'free': the climbing unit free within its reach (best margin per pose); "
            "OUTPUT=free: that output free.",
        ),
    ] = None,
    reach: Annotated[
        list[str] | None,
        typer.Option(
            "--reach",
            metavar="OUTPUT=LO:HI",
            help="The reach of a free output, m, e.g. --reach x_CU=-1:1 (with --at free; "
            "default: the grid's range of the output it carries along, x_SU for x_CU).",
        ),
    ] = None,
    accel: Annotated[
        list[str] | None,
        typer.Option(
            "--accel",
            metavar="OUTPUT=A",
            help="The dynamic variant: the robot translating with acceleration A (m/s^2) of "
            "the output, e.g. --accel x_SU=1 (the climbing unit along), --accel z_SU=-2 "
            "(repeatable; default: the static balance).",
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
    volume.png, workspace.html (the feasible poses in the report's player) and
    workspace.json (the feasible volume) into --out."""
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
    fixed, free = _at_free(at, reach, scenario)
    ex = make_executor(executor.value, workers=workers)
    with ex:
        res = run_workspace(
            scenario,
            axes,
            at=fixed or None,
            free=free or None,
            accel=_pairs(accel, "--accel", "OUTPUT") or None,
            lower=lower or None,
            upper=upper or None,
            executor=ex,
        )
    paths = write_workspace(res, out, figures=not no_figures, scenario=scenario)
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
            place = ", ".join(f"{k} = {v:.4g}" for k, v in d.get("max_margin_place", {}).items())
            typer.echo(
                f"  largest margin {d['max_margin']:.4g} N at {where}"
                + (f" (climbing unit at {place})" if place else "")
            )
        if res.free:
            typer.echo(
                "  free within "
                + ", ".join(f"{k} in [{a:.4g}, {b:.4g}] m" for k, (a, b) in res.free.items())
            )
        typer.echo(f"  wrote {paths['csv']} and {paths['json']}")
        if "html" in paths:
            typer.echo(f"  the feasible poses in the player: {paths['html']}")
