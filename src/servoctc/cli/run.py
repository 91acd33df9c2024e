"""``servoctc run [SCENARIO]``: simulate a scenario (default the paper's) and write its files."""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path
from typing import Annotated

import typer

from ._app import (
    Backend,
    InertiaAbout,
    Jacobian,
    PlantKind,
    ScenarioArgument,
    SetOption,
    StepOption,
    TFinalOption,
    app,
    positive_or_none,
    resolve_scenario,
)


def force_text(x: float) -> str:
    """:func:`servoctc.simulation.metrics.force_text` (imported when called: ``--help``
    loads no numerics)."""
    from ..simulation.metrics import force_text as text

    return text(x)


@app.command()
def run(
    scenario_file: ScenarioArgument = None,
    set_: SetOption = None,
    t_final: TFinalOption = None,
    dt: StepOption = None,
    jacobian: Annotated[
        Jacobian | None,
        typer.Option("--jacobian", help="Newton Jacobian (paper: exact).", show_default=False),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", help="Output folder. Default: out/<scenario name>.", show_default=False
        ),
    ] = None,
    inertia_about: Annotated[
        InertiaAbout | None,
        typer.Option(
            "--inertia-about",
            help="Read the paper's I_SU = 0.4 kg m^2 about the CoG (default) or "
            "about P3 (the literal reading, unstable at h = 0.01 s).",
            show_default=False,
        ),
    ] = None,
    tol: Annotated[
        float | None,
        typer.Option(
            "--tol",
            callback=positive_or_none,
            help="Newton tolerance on ||F||_inf (paper: 1e-10).",
            show_default=False,
        ),
    ] = None,
    max_iter: Annotated[
        int | None,
        typer.Option(
            "--max-iter", min=1, help="Newton iterations per step (paper: 20).", show_default=False
        ),
    ] = None,
    backend: Annotated[
        Backend,
        typer.Option(
            "--backend",
            help="compiled: generated C (compiled on first use, cached); vm: CasADi's "
            "virtual machine. Both give the same trajectory to round-off.",
        ),
    ] = Backend.compiled,
    plant: Annotated[
        PlantKind | None,
        typer.Option(
            "--plant",
            help="The simulated robot: baumgarte (servoctc's equations of motion, eq. 15) or "
            "mujoco (MuJoCo simulating the model's MJCF; needs servoctc[mujoco]). Default: "
            "the scenario's plant.kind (baumgarte).",
            show_default=False,
        ),
    ] = None,
    figure: Annotated[
        bool,
        typer.Option(
            "--figure/--no-figure",
            help="Write the motion figure (motion.png; the paper scenario's: figure3.png).",
        ),
    ] = True,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="No summary table and no progress bar.")
    ] = False,
    gains: Annotated[Path | None, typer.Option("--gains", help="Gains file (TOML).")] = None,
) -> None:
    """Run a scenario: the built-in paper scenario (planar ACROBOTER, Zelei & Stepan,
    Fig. 3) or a scenario file. Writes result.csv, result.json, result.nc,
    scenario.toml (the fully resolved scenario) and the motion figure (motion.png, or
    the name the scenario's plot_hints.motion_figure gives: the paper's figure3.png)
    into --out. On a terminal, a run predicted to take more than 2 s (from its first
    steps) shows a progress bar with the time remaining."""
    from ..output.atomic import check_target  # the API, loaded by the command only
    from ..output.io import write_run  # (a fast --help)
    from ..scenario.files import scenario_to_toml

    if out is not None:
        _check_folder(out)
    options = {
        "t_final": t_final,
        "h": dt,
        "newton.jacobian": None if jacobian is None else jacobian.value,
        "newton.tol": tol,
        "newton.max_iter": max_iter,
        "model.parameters.inertia_about": None if inertia_about is None else inertia_about.value,
        "plant.kind": None if plant is None else plant.value,
    }
    overrides = [(k, v) for k, v in options.items() if v is not None]
    if gains is not None:
        overrides.append(("gains", {"file": str(gains.resolve())}))
    scenario = resolve_scenario(scenario_file, [*overrides, *(set_ or [])])
    out = _check_folder(_default_out(scenario.name)) if out is None else out
    check_target(out)  # refused before the run, not after it
    resolved = scenario_to_toml(scenario)  # the backend is a numerical choice, not recorded
    from ..analysis.zero_dynamics import task_warnings

    for w in task_warnings(scenario, smoothness=False):  # a non-minimum-phase task
        typer.echo(f"warning: {w}", err=True)
    result = _run_with_progress(scenario.replace(backend=backend.value), quiet)
    paths = write_run(result, out, figure=figure, scenario_toml=resolved)
    summary = result.summary()
    from ..simulation.metrics import push_warning

    warning = push_warning(summary)
    if warning:  # said even with -q: it changes what the run means
        typer.echo(f"warning: {warning}", err=True)
    warning = applied_warning(result)
    if warning:
        typer.echo(f"warning: {warning}", err=True)
    if not quiet:
        _print_summary(result, paths)


def applied_warning(result) -> str:
    """One line on the inputs the plant applied otherwise than commanded (the MuJoCo
    plant clamps ``ctrl`` to ``ctrlrange``: a cable's negative tension to 0, a motor to its
    range), with the intervals; empty when it applied every input as given."""
    from ..simulation.metrics import intervals

    if result.u_applied is None:
        return ""
    parts = []
    for k, c in enumerate(result.inputs):
        mask = result.u_applied[:, k] != result.u[:, k]
        if mask.any():
            parts.append(f"{c} (t in {_spans(intervals(result.t, mask))} s)")
    return (
        f"the plant applied other inputs than the controller commanded: {', '.join(parts)} "
        "(MuJoCo clamps ctrl to its ctrlrange); result.csv records them as u_applied_<input>"
    )


def _default_out(name: str) -> Path:
    """``out/<scenario name>``, the name made a safe folder name."""
    return Path("out") / (re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "run")


def _check_folder(out: Path) -> Path:
    """``out``, which must not be a file (a folder, or not there yet)."""
    if out.exists() and not out.is_dir():
        raise typer.BadParameter(f"{str(out)!r} is a file; expected a folder", param_hint="'--out'")
    return out


#: ``servoctc run`` shows its progress bar when the run is predicted to take longer, s
PROGRESS_THRESHOLD_S = 2.0
#: the bar is decided on after this many steps or this time, s, whichever comes first
PROGRESS_PROBE_STEPS = 100
PROGRESS_PROBE_S = 0.2


def progress_bar_wanted(
    done: int,
    total: int,
    elapsed_s: float,
    *,
    threshold_s: float = PROGRESS_THRESHOLD_S,
    probe_steps: int = PROGRESS_PROBE_STEPS,
    probe_s: float = PROGRESS_PROBE_S,
) -> bool:
    """Whether ``servoctc run`` should show its progress bar now, ``done`` of ``total``
    steps having taken ``elapsed_s`` seconds (timed from the first step's report, so the
    controller's set-up, e.g. a compile, is not counted as a per-step cost).

    The whole run is predicted from the measured cost per step, ``elapsed_s / done *
    total``: the bar shows when that exceeds ``threshold_s`` (2 s) and the rest of the run,
    ``elapsed_s / done * (total - done)``, is still more than a quarter of it (no bar that
    appears only to vanish). Nothing is decided before a probe of ``probe_steps`` steps
    or ``probe_s`` seconds (a few chunks of a compiled run, whose steps are reported in
    1 % chunks), and nothing once the run is done. Re-evaluated at every report until the
    bar shows, so a run that slows down later still gets it."""
    if done <= 0 or done >= total:
        return False
    if done < probe_steps and elapsed_s < probe_s:
        return False  # too early to predict
    per_step = elapsed_s / done
    predicted, remaining = per_step * total, per_step * (total - done)
    return predicted > threshold_s and remaining > 0.25 * threshold_s


def _progress_console():
    """The console of the progress bar: stderr (the summary goes to stdout)."""
    from rich.console import Console

    return Console(stderr=True)


def _interactive() -> bool:
    return sys.stdout.isatty() and sys.stderr.isatty()


def _run_with_progress(scenario, quiet: bool):
    """``scenario.run()``, with a progress bar (rich, with ETA) when the run is predicted
    to be long (:func:`progress_bar_wanted`); never with ``-q`` or when stdout or stderr
    is not a terminal. A scenario of ``[inversion] method = "stable"`` runs the stable
    inverse as feedforward with its time-varying LQR (:func:`servoctc.inversion.track`;
    its gains are designed before the loop, which is quick: no progress bar)."""
    if scenario.inversion != "forward":
        from ..inversion import track

        return track(scenario)
    if quiet or not _interactive():
        return scenario.run()
    state: dict = {"t0": None, "i0": 0, "prog": None, "task": None}

    def cb(i: int, n: int) -> None:
        now = time.perf_counter()
        if state["t0"] is None:  # the first report: timing starts here
            state["t0"], state["i0"] = now, i + 1
            return
        prog = state["prog"]
        if prog is None:
            done, total = i + 1 - state["i0"], n + 1 - state["i0"]
            if not progress_bar_wanted(done, total, now - state["t0"]):
                return
            from rich.progress import BarColumn, Progress, TimeRemainingColumn

            prog = Progress(
                "[progress.description]{task.description}",
                BarColumn(),
                "{task.completed}/{task.total} steps",
                TimeRemainingColumn(),
                transient=True,
                console=_progress_console(),
            )
            prog.start()
            task = prog.add_task(f"simulating {scenario.name}", total=n + 1, completed=i + 1)
            state["prog"], state["task"] = prog, task
            return
        prog.update(state["task"], completed=i + 1, total=n + 1)

    try:
        return scenario.run(callback=cb)
    finally:
        if state["prog"] is not None:
            state["prog"].stop()


def _spans(intervals) -> str:
    from ..simulation.metrics import span_text

    return span_text(intervals)


def _in_unit(value: float, unit: str | None) -> str:
    """A servo error in its output's display unit (mm, mrad, 1), e.g. ``1.46 mm``."""
    from ..simulation.metrics import display_unit

    label, scale, _ = display_unit(unit or "")
    return f"{value * scale:.3g} {label}"


def _print_bounded(con, rec, units=None) -> None:
    """The bounded step solver's active bounds and released soft servo-constraints."""
    if rec is None:
        return
    for nm, sides in rec["active_bounds"].items():
        for side, r in sides.items():
            con.print(
                f"bound active: {nm} at its {side} bound for {r['steps']} steps, "
                f"t in {_spans(r['intervals'])} s"
            )
    for nm, r in rec["released_soft_constraints"].items():
        worst = _in_unit(r["max_abs"], (units or {}).get(nm))
        con.print(
            f"soft servo-constraint released: {nm} for {r['steps']} steps, t in "
            f"{_spans(r['intervals'])} s, max |g - p| {worst} at t = {r['t_max']:g} s"
        )
    if not rec["active_bounds"] and not rec["released_soft_constraints"]:
        con.print("bounded solver: no bound active, every soft servo-constraint met")


def output_units(result) -> dict[str, str]:
    """Each output's unit, from the model description the result carries."""
    from ..simulation.metrics import output_units as units_of

    return units_of(result.info.model)


def constraint_line(s: dict, has_metres: bool, has_constraints: bool) -> str:
    """The summary's line of the geometric constraint violation: in mm with the constraint
    where it is worst (``s`` a run's summary), the residual where the constraints say
    nothing in metres, or that there are none."""
    if has_metres:
        v, worst = s["max_constraint_violation_m"], s.get("worst_constraint")
        return f"max constraint violation: {v * 1e3:.3g} mm" + (f" ({worst})" if worst else "")
    if has_constraints:
        res = s["max_constraint_residual"]
        return f"max constraint residual |phi|: {res:.3g} (constraint units)"
    return "max constraint violation: none (the model has no geometric constraints)"


def _print_summary(result, paths) -> None:
    from rich.console import Console
    from rich.table import Table

    from ..simulation.metrics import display_unit

    s = result.summary()
    con = Console(markup=False)  # texts with [brackets] (a scenario table) print as they are
    tab = Table(title=f"servo-constraint errors |g(q) - p(t)|, {s['steps']} steps")
    keys = [k for k in next(iter(s["servo_error_max"].values())) if k != "all"]
    tab.add_column("constraint")
    tab.add_column("unit")
    for k in keys:
        tab.add_column(f"max {k} s", justify="right")
    tab.add_column("final", justify="right")
    units = output_units(result)
    for name, row in s["servo_error_max"].items():
        label, scale, fmt = display_unit(units.get(name, ""))
        tab.add_row(
            name,
            label,
            *[format(row[k] * scale, fmt) for k in keys],
            format(s["servo_error_final"][name] * scale, "+" + fmt),
        )
    con.print(tab)
    tin = Table(title="inputs in N")
    tin.add_column("input")
    tin.add_column("min", justify="right")
    tin.add_column("max", justify="right")
    for name in s["min_input"]:
        tin.add_row(name, force_text(s["min_input"][name]), force_text(s["max_input"][name]))
    con.print(tin)
    hist = ", ".join(f"{k}: {v}" for k, v in s["newton_iterations"].items())
    plant = result.info.plant or {}
    if plant.get("type") == "MujocoPlant":
        why = (
            "is MuJoCo's soft enforcement of its connect equalities"
            if plant.get("soft_equalities")
            else "is zero by construction (joint coordinates)"
        )
        con.print(
            f"plant: MuJoCo {plant.get('mujoco_version')} (RK4); the constraint violation "
            f"below {why}"
        )
    con.print(constraint_line(s, bool(result.distance_constraints), bool(result.phi.shape[1])))
    ctrl = result.info.controller or {}
    if ctrl.get("type") == "TrackingLoop":  # [inversion] method = "stable"
        ff, fb = ctrl["feedforward"], ctrl["feedback"]
        con.print(
            f"controller: the {ff['method']} inverse ({ff['iterations']} Newton updates of "
            f"the whole horizon, {ff['wall_time_s']:.3g} s; pre-actuation "
            f"{_spans([ff['pre_actuation']])} s, post-actuation {_spans([ff['post_actuation']])}"
            f" s) as feedforward, time-varying LQR (||K|| {fb['gain_norm'][0]:.3g} to "
            f"{fb['gain_norm'][1]:.3g}) as feedback"
        )
    else:
        con.print(f"Newton iterations per step (iterations: steps): {hist}")
    _print_bounded(con, s.get("bounded"), units)
    con.print(
        f"wall time: {s['wall_time_s']:.3f} s "
        f"(median step {s['step_time_s']['median'] * 1e6:.0f} us)"
    )
    con.print("wrote: " + ", ".join(str(p) for p in paths.values()))
