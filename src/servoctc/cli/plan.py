"""``servoctc plan SCENARIO --out DIR``: the fastest feasible rest-to-rest move."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from ._app import (
    ScenarioArgument,
    SetOption,
    app,
    check_out_folder,
    parse_assignments,
    positive_or_none,
    resolve_scenario,
)


class PathShape(StrEnum):
    free = "free"
    line = "line"


def _reserve(value: str | None) -> float | str | None:
    """``--reserve``: a number of newtons >= 0 or ``auto``."""
    if value is None or value == "auto":
        return value
    try:
        x = float(value)
    except ValueError:
        x = float("nan")
    if not x >= 0 or x == float("inf"):
        raise typer.BadParameter(f"{value!r} is invalid; expected a number >= 0 (N) or auto")
    return x


@app.command()
def plan(
    out: Annotated[
        Path,
        typer.Option("--out", help="Output folder (scenario.toml, plan.csv, plan.png, plan.json)."),
    ],
    scenario_path: ScenarioArgument = None,
    set_: SetOption = None,
    start: Annotated[
        list[str] | None,
        typer.Option(
            "--start",
            metavar="OUTPUT=VALUE",
            help="Start of the move of an output (default: its trajectory's start value; "
            "repeatable).",
        ),
    ] = None,
    end: Annotated[
        list[str] | None,
        typer.Option(
            "--end",
            metavar="OUTPUT=VALUE",
            help="End of the move of an output (default: its trajectory's final value; "
            "repeatable).",
        ),
    ] = None,
    path: Annotated[
        PathShape,
        typer.Option(
            "--path",
            help="free: the outputs free (each within the box of its move); line: on the "
            "straight line between the ends.",
        ),
    ] = PathShape.free,
    dt: Annotated[
        float | None,
        typer.Option(
            "--dt",
            callback=positive_or_none,
            help="Target step of the free-time transcription, s (default 0.02).",
            show_default=False,
        ),
    ] = None,
    steps: Annotated[
        int | None,
        typer.Option("--steps", min=2, help="Steps N of the transcription (overrides --dt)."),
    ] = None,
    smoothness: Annotated[
        float | None,
        typer.Option(
            "--smoothness",
            min=0.0,
            help="Weight of the inputs' smoothness beside the move time, s^2 (default 1e-7).",
            show_default=False,
        ),
    ] = None,
    reserve: Annotated[
        str | None,
        typer.Option(
            "--reserve",
            metavar="N|auto",
            callback=_reserve,
            help="Plan this far (N) inside every [input_limits] limit, for the feedback; "
            "auto (default): raised per limit, round by round, until the plan's closed loop "
            "(the paper's controller) keeps every limit to 0.5 N (--reserve 0: none).",
            show_default=False,
        ),
    ] = None,
    no_check: Annotated[
        bool,
        typer.Option(
            "--no-check",
            help="No closed-loop check (needs a reserve in N, e.g. --reserve 0).",
        ),
    ] = False,
    time_slack: Annotated[
        float | None,
        typer.Option(
            "--time-slack",
            min=0.0,
            help="The polish on the scenario's step may take this fraction longer than "
            "the minimum time, for smoother inputs (default 0.05).",
            show_default=False,
        ),
    ] = None,
    no_polish: Annotated[
        bool,
        typer.Option(
            "--no-polish",
            help="Keep the free-time solution (its step, not the scenario's).",
        ),
    ] = False,
    no_figure: Annotated[bool, typer.Option("--no-figure", help="No plan.png.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary.")] = False,
) -> None:
    """Plan the fastest rest-to-rest move of the scenario's task that meets its
    [input_limits] at every step (a direct transcription of the servo-constraint DAE
    solved by IPOPT), and write it as a scenario that runs it (scenario.toml, the move as
    kind = "table" trajectories), its rows (plan.csv) and its summary (plan.json).
    A failed solve exits with code 1 and leaves --out as it was."""
    from ..output.planning_files import PLAN_JSON, write_plan
    from ..planning import PlanOptions
    from ..planning import plan as run_plan
    from ..planning.plan import planned_spec
    from ..scenario.files import scenario_to_toml

    check_out_folder(out, PLAN_JSON)
    given = {
        "dt": dt,
        "steps": steps,
        "smoothness": smoothness,
        "reserve": reserve,
        "time_slack": time_slack,
    }
    if no_check and reserve in (None, "auto"):
        raise typer.BadParameter(
            "the auto reserve needs the closed-loop check; give --reserve N with --no-check",
            param_hint="'--no-check'",
        )
    opts = PlanOptions(
        path=path.value,
        polish=not no_polish,
        check=not no_check,
        **{k: val for k, val in given.items() if val is not None},
    )
    starts = parse_assignments(start, "--start", "OUTPUT", "z_SU=-1.2") or None
    ends = parse_assignments(end, "--end", "OUTPUT", "z_SU=-1.2") or None
    scenario = resolve_scenario(scenario_path, set_ or [])
    res = run_plan(scenario, opts, start=starts, end=ends)
    text = scenario_to_toml(planned_spec(scenario, res))
    paths = write_plan(res, text, out, figure=not no_figure)
    if not quiet:
        _print(res, paths)


def _print(res, paths) -> None:
    d = res.to_dict()
    typer.echo(
        f"{res.scenario}: move in {d['move_time_s']:.4g} s ({d['steps']} steps of "
        f"{d['h']:.4g} s, path {d['path']}); the smoothstep that first meets the limits "
        f"takes {d['smoothstep']['move_time_s']:.4g} s"
    )
    typer.echo(
        f"  IPOPT: {d['status']}, {d['iterations']} iterations over {len(d['solves'])} "
        f"solves, {d['wall_time_s']:.3g} s"
    )
    for name, sides in d["active_limits"].items():
        for side, a in sides.items():
            iv = ", ".join(f"[{x:.3g}, {y:.3g}]" for x, y in a["intervals"])
            typer.echo(f"  {name} at its {side} limit {a['limit']:.4g} N ({a['source']}): {iv} s")
    for rd in d["rounds"]:
        reserve = ", ".join(
            f"{name} {side} {r:.3g}"
            for name, sides in rd["reserve"].items()
            for side, r in sides.items()
            if r
        )
        cl = rd["closed_loop"]
        verdict = "" if cl is None else _verdict(cl)
        typer.echo(
            f"  round {rd['round']}: reserve {reserve or 'none'} (N); move in "
            f"{rd['move_time_s']:.4g} s{verdict}"
        )
    if d["reserve_note"]:
        typer.echo(f"  {d['reserve_note']}")
    typer.echo(f"  wrote {paths['scenario']}, {paths['csv']} and {paths['json']}")


def _verdict(cl: dict) -> str:
    """The closed-loop check of a round, in a few words."""
    cables = ", ".join(f"{c} {x:.4g}" for c, x in cl["min_cable_tension"].items())
    text = f"; closed loop {'holds' if cl['passed'] else 'fails'}"
    if cl["status"] != "success":
        text += f" ({cl['status']}: {cl['message']})"
    if cables:
        text += f", lowest cables {cables} N"
    if cl["worst_excess_N"] is not None and cl["worst_excess_N"] > 0:
        text += f", {cl['worst_excess_N']:.3g} N beyond a limit and its {cl['tol_N']:g}-N tolerance"
    return text
