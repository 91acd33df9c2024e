"""``servoctc check``: ideal inputs along the planned trajectory against input limits."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from ._app import ScenarioArgument, app, parse_assignments, resolve_scenario


@app.command()
def check(
    scenario_path: ScenarioArgument = None,
    min_tension: Annotated[
        float, typer.Option("--min-tension", help="Lowest admissible cable tension, N.")
    ] = 0.0,
    max_abs: Annotated[
        list[str] | None,
        typer.Option("--max-abs", help="INPUT=N: |input| limit, repeatable (e.g. F_T=30)."),
    ] = None,
    gains: Annotated[Path | None, typer.Option("--gains", help="Gains file (TOML).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    strict: Annotated[
        bool, typer.Option("--strict", help="Exit with code 1 when the plan is infeasible.")
    ] = False,
) -> None:
    """Check the planned motion for slack cables and inputs beyond limits, and warn when
    the task is non-minimum phase or its reference is less smooth than its index needs.

    The ideal inverse-dynamics inputs come from the controller with the actual state
    equal to the desired one at every step.
    """
    from ..analysis.feasibility import feasibility
    from ..analysis.zero_dynamics import task_warnings
    from ..simulation.limits import InputLimits
    from .analyze import scenario_with_gains

    sc = scenario_with_gains(resolve_scenario(scenario_path), gains)
    limits = parse_assignments(max_abs, "--max-abs", "INPUT", "F_T=30")
    lim = InputLimits(min_tension=min_tension, max_abs=limits)
    rep = feasibility(sc, lim)
    rep["warnings"] = task_warnings(sc)
    if as_json:
        typer.echo(json.dumps(rep))
    else:
        _print(rep)
        for w in rep["warnings"]:
            typer.echo(f"warning: {w}", err=True)
    if strict and not rep["feasible"]:
        raise typer.Exit(1)


def _print(rep: dict) -> None:
    typer.echo(f"scenario {rep['scenario']}: {'feasible' if rep['feasible'] else 'INFEASIBLE'}")
    for nm in rep["min_input"]:
        typer.echo(
            f"  {nm}: min {rep['min_input'][nm]:10.3f} N, max {rep['max_input'][nm]:10.3f} N"
        )
    for nm, v in rep["violations"].items():
        ivs = ", ".join(f"[{a:.2f}, {b:.2f}]" for a, b in v["intervals"])
        typer.echo(
            f"  {nm} beyond limit {v['limit']:g} N in {v['steps']} steps, worst {v['worst']:.3f} N "
            f"at t = {v['t_worst']:.2f} s; intervals (s): {ivs}"
        )
    rec = rep.get("bounded")
    if rec is not None:
        for nm, sides in rec["active"].items():
            for side, r in sides.items():
                ivs = ", ".join(f"[{a:.2f}, {b:.2f}]" for a, b in r["intervals"])
                typer.echo(f"  bound active: {nm} at its {side} bound in {r['steps']} steps: {ivs}")
        for nm, r in rec["released"].items():
            ivs = ", ".join(f"[{a:.2f}, {b:.2f}]" for a, b in r["intervals"])
            typer.echo(
                f"  soft servo-constraint released: {nm} in {r['steps']} steps, max |g - p| "
                f"{r['max_abs']:.3g} at t = {r['t_max']:.2f} s; intervals (s): {ivs}"
            )
