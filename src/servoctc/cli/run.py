"""``servoctc run``: simulate the built-in paper scenario and write its files."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from ._app import Backend, InertiaAbout, Jacobian, _positive, app


@app.command()
def run(
    t_final: Annotated[
        float, typer.Option("--t-final", callback=_positive, help="Final time, s.")
    ] = 6.0,
    dt: Annotated[
        float, typer.Option("--dt", callback=_positive, help="Control and plant step h, s.")
    ] = 0.01,
    jacobian: Annotated[Jacobian, typer.Option("--jacobian", help="Newton Jacobian.")] = (
        Jacobian.exact
    ),
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("out/paper"),
    inertia_about: Annotated[
        InertiaAbout,
        typer.Option(
            "--inertia-about",
            help="Read the paper's I_SU = 0.4 kg m^2 about the CoG (default) or "
            "about P3 (the literal reading, unstable at h = 0.01 s).",
        ),
    ] = InertiaAbout.com,
    tol: Annotated[
        float, typer.Option("--tol", callback=_positive, help="Newton tolerance on ||F||_inf.")
    ] = 1e-10,
    max_iter: Annotated[
        int, typer.Option("--max-iter", min=1, help="Newton iterations per step.")
    ] = 20,
    backend: Annotated[
        Backend,
        typer.Option(
            "--backend",
            help="compiled: generated C (compiled on first use, cached); vm: CasADi's "
            "virtual machine. Both give the same trajectory to round-off.",
        ),
    ] = Backend.compiled,
    figure: Annotated[bool, typer.Option("--figure/--no-figure", help="Write figure3.png.")] = True,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary table.")] = False,
    gains: Annotated[Path | None, typer.Option("--gains", help="Gains file (TOML).")] = None,
) -> None:
    """Run the built-in paper scenario (planar ACROBOTER, Zelei & Stepan, Fig. 3)."""
    from ..models.acroboter_planar import AcroboterParameters, paper_scenario
    from ..options import NewtonOptions
    from ..output import write_run

    if out.exists() and not out.is_dir():
        raise typer.BadParameter(f"{str(out)!r} is a file; expected a folder", param_hint="'--out'")
    scenario = paper_scenario(
        t_final=t_final,
        h=dt,
        newton=NewtonOptions(tol=tol, max_iter=max_iter, jacobian=jacobian.value),
        params=AcroboterParameters(inertia_about=inertia_about.value),
    ).replace(backend=backend.value)
    from .analyze import scenario_with_gains

    scenario = scenario_with_gains(scenario, gains)
    result = _run_with_progress(scenario, quiet)
    paths = write_run(result, out, figure=figure)
    if not quiet:
        _print_summary(result, paths)


def _run_with_progress(scenario, quiet: bool):
    if quiet or not sys.stderr.isatty():
        return scenario.run()
    from rich.progress import BarColumn, Progress, TimeRemainingColumn

    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        "{task.completed}/{task.total} steps",
        TimeRemainingColumn(),
        transient=True,
    ) as prog:
        task = prog.add_task(f"simulating {scenario.name}", total=None)

        def cb(i: int, n: int) -> None:
            prog.update(task, completed=i + 1, total=n + 1)

        return scenario.run(callback=cb)


def _print_summary(result, paths) -> None:
    from rich.console import Console
    from rich.table import Table

    s = result.summary()
    con = Console()
    tab = Table(title=f"servo-constraint errors |g(q) - p(t)| in mm, {s['steps']} steps")
    keys = [k for k in next(iter(s["servo_error_max"].values())) if k != "all"]
    tab.add_column("constraint")
    for k in keys:
        tab.add_column(f"max {k} s", justify="right")
    tab.add_column("final", justify="right")
    for name, row in s["servo_error_max"].items():
        tab.add_row(
            name,
            *[f"{row[k] * 1e3:.3f}" for k in keys],
            f"{s['servo_error_final'][name] * 1e3:+.3f}",
        )
    con.print(tab)
    tin = Table(title="inputs in N")
    tin.add_column("input")
    tin.add_column("min", justify="right")
    tin.add_column("max", justify="right")
    for name in s["min_input"]:
        tin.add_row(name, f"{s['min_input'][name]:.2f}", f"{s['max_input'][name]:.2f}")
    con.print(tin)
    hist = ", ".join(f"{k}: {v}" for k, v in s["newton_iterations"].items())
    con.print(f"max constraint violation: {s['max_constraint_violation_m'] * 1e3:.3g} mm")
    con.print(f"Newton iterations per step (iterations: steps): {hist}")
    con.print(
        f"wall time: {s['wall_time_s']:.3f} s "
        f"(median step {s['step_time_s']['median'] * 1e6:.0f} us)"
    )
    con.print("wrote: " + ", ".join(str(p) for p in paths.values()))
