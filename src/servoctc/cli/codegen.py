"""``servoctc codegen [SCENARIO]``: a scenario's controller step (default the paper's) as
standalone C, with a test program."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import app, positive, resolve_scenario


@app.command()
def codegen(
    scenario_file: Annotated[
        Path | None,
        typer.Argument(
            metavar="SCENARIO",
            help="Scenario file (TOML); default the paper scenario. Its solver (Newton or "
            "bounded) is the one written.",
            show_default=False,
        ),
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="Folder for the C files.")] = Path(
        "out/codegen"
    ),
    t_record: Annotated[
        float,
        typer.Option(
            "--t-record",
            callback=positive,
            help="Time, s, of the closed-loop step the test program repeats.",
        ),
    ] = 3.0,
) -> None:
    """Write the controller step of a scenario (default the paper's) as C99 (no Python, no
    CasADi), with its solver: Newton, or the bounded solver (input bounds, soft
    servo-constraints)."""
    from ..backends.compiled.standalone import check_codegen_target, write_standalone

    if out.exists() and not out.is_dir():
        raise typer.BadParameter(f"{str(out)!r} is a file; expected a folder", param_hint="'--out'")
    check_codegen_target(out)  # before the run: nothing of the user's is replaced
    sc = resolve_scenario(scenario_file).replace(backend="vm")
    if t_record > sc.t_final:
        raise typer.BadParameter(
            f"{t_record!r} is after the scenario's end {sc.t_final:g} s", param_hint="'--t-record'"
        )
    res = sc.run()
    ctrl = sc.controller()
    i = round(t_record / sc.h)
    # the step solved at row i: its warm start is row i's desired state and row i-1's u, lambda
    start = ctrl.initial_state(sc.qd0, sc.yd0)
    u_prev = start.u if i == 0 else res.u[i - 1]
    lam_prev = start.lam if i == 0 else res.lam_d[i - 1]
    from ..control.controller import DesiredState

    desired = DesiredState(res.qd[i], res.yd[i], u_prev, lam_prev)
    p_next = sc.reference((i + 1) * sc.h)
    sol = ctrl.step(desired, res.q[i], res.qdot[i], p_next)
    paths = write_standalone(ctrl, out, record=(desired, res.q[i], res.qdot[i], p_next, sol))
    typer.echo(f"wrote {len(paths)} files to {out} (step at t = {i * sc.h:g} s recorded)")
    typer.echo(f"build and check: make -C {out} test")
