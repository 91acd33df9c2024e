"""``servoctc analyze``: stability of the linearised closed loop at a pose, or the zero
dynamics of the task (``--zero-dynamics``)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from ._app import Failed, ScenarioArgument, app, resolve_scenario


def _pose(value: str) -> str | float:
    if value in ("start", "final"):
        return value
    try:
        t = float(value)
    except ValueError:
        raise typer.BadParameter(
            f"{value!r} is invalid; expected 'start', 'final' or a time in seconds"
        ) from None
    if not t >= 0:
        raise typer.BadParameter(f"{value!r} is invalid; expected a time >= 0 s")
    return t


def parse_guess(sc, text: str | None):
    """``--guess "xc=2, xL=2"``: the scenario's desired start ``qd0`` with the named
    coordinates replaced (m or rad), the start of the static-equilibrium solve; ``None``
    without the option."""
    if text is None:
        return None
    q = sc.qd0.copy()
    coords = sc.model.coordinates
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq or name not in coords:
            raise typer.BadParameter(
                f"{item!r} is invalid; expected COORDINATE=VALUE with a coordinate of "
                f"{list(coords)}",
                param_hint="'--guess'",
            )
        try:
            x = float(value)
        except ValueError:
            x = float("nan")
        if not math.isfinite(x):
            raise typer.BadParameter(
                f"{item!r} is invalid; expected a finite number for {name}",
                param_hint="'--guess'",
            )
        q[coords.index(name)] = x
    return q


#: the help of ``--guess`` (analyze, tune)
GUESS_HELP = (
    "Start of the static-equilibrium solve: COORDINATE=VALUE, ... (the others from the "
    "desired start qd0)."
)


def scenario_with_gains(scenario, gains: Path | None, *, any_h: bool = False):
    """The scenario with the gains of a gains file (``--gains``), if given; gains designed
    for another step ``h`` only with ``any_h``."""
    if gains is None:
        return scenario
    from ..scenario.files import h_mismatch
    from ..scenario.gains_file import read_gains

    gs = read_gains(gains)
    h_mismatch(gs.h, scenario.h, f"gains file {str(gains)!r}", override="--any-h", allow=any_h)
    KP, KD = gs.for_model(scenario.model)
    return scenario.replace(KP=KP, KD=KD)


@app.command()
def analyze(
    scenario_path: ScenarioArgument = None,
    pose: Annotated[
        str, typer.Option("--pose", help="start | final | T_SECONDS (task frozen at p(T)).")
    ] = "start",
    gains: Annotated[Path | None, typer.Option("--gains", help="Gains file (TOML).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    details: Annotated[
        bool,
        typer.Option(
            "--details",
            help="With --json: add time constants, mode kinds and the physical and "
            "Baumgarte radii.",
        ),
    ] = False,
    modes: Annotated[int, typer.Option("--modes", min=1, help="Modes to report.")] = 6,
    plot: Annotated[
        Path | None,
        typer.Option("--plot", help="Write the eigenvalue plot to this file (.png, .pdf, .svg)."),
    ] = None,
    strict: Annotated[
        bool, typer.Option("--strict", help="Exit 1 when the loop is unstable.")
    ] = False,
    any_h: Annotated[
        bool, typer.Option("--any-h", help="Accept gains designed for another step h.")
    ] = False,
    guess: Annotated[str | None, typer.Option("--guess", help=GUESS_HELP)] = None,
    zero_dynamics: Annotated[
        bool,
        typer.Option(
            "--zero-dynamics",
            help="Instead: the zero dynamics of the task at the pose (outputs held fixed), "
            "its classification (flat, minimum phase, marginal, non-minimum phase) and index.",
        ),
    ] = False,
    delay: Annotated[
        int | None,
        typer.Option(
            "--delay",
            min=0,
            help="Samples of measurement delay K (the controller at t_i sees the state of "
            "t_{i-K}): the spectral radius of the loop augmented with the delay line. "
            "Default: the scenario's [sensor] delay_steps (none: 0); --delay 0: without.",
            show_default=False,
        ),
    ] = None,
    dead_time: Annotated[
        int | None,
        typer.Option(
            "--dead-time",
            min=0,
            help="Samples of actuator dead time. Default: the scenario's [actuator_dynamics] "
            "dead_time_steps (none: 0); --dead-time 0: without.",
            show_default=False,
        ),
    ] = None,
    lag: Annotated[
        list[str] | None,
        typer.Option(
            "--lag",
            help="First-order actuator lag: TAU_SECONDS (every input) or INPUT=TAU_SECONDS; "
            "repeatable. Default: the scenario's [actuator_dynamics] time_constant (none: no "
            "lag); --lag 0: without.",
        ),
    ] = None,
    with_delay_margin: Annotated[
        bool,
        typer.Option(
            "--delay-margin",
            help="Also the largest delay K that stays stable at the pose (delay_margin_steps).",
        ),
    ] = False,
    with_lag_margin: Annotated[
        bool,
        typer.Option(
            "--lag-margin",
            help="Also the largest stable lag time constant, s, of --lag-inputs (lag_margin_s).",
        ),
    ] = False,
    lag_inputs: Annotated[
        str | None,
        typer.Option("--lag-inputs", help="Comma-separated inputs of --lag-margin (default all)."),
    ] = None,
) -> None:
    """Stability of the sampled closed loop at the equilibrium of a pose.

    Reports the spectral radius per step, the least-damped modes and whether it is stable.
    """
    from ..analysis.stability import analyze as run_analysis

    p = _pose(pose)
    if plot is not None and zero_dynamics:
        raise typer.BadParameter(
            "draws the sampled closed loop's eigenvalues, which --zero-dynamics does not "
            "compute (its eigenvalues are printed, or with --json); drop one of the two",
            param_hint="'--plot'",
        )
    if plot is not None:
        _check_plot_path(plot)
    given = bool(delay or dead_time or lag or with_delay_margin or with_lag_margin)
    if given and (zero_dynamics or plot is not None):
        raise typer.BadParameter(
            "the delay and lag analysis reports a spectral radius and margins only; drop "
            "--zero-dynamics and --plot",
            param_hint="'--delay'",
        )
    sc = scenario_with_gains(resolve_scenario(scenario_path), gains, any_h=any_h)
    # where no option is given, the scenario's own real loop: its sensor's delay, its
    # actuators' dead time and lags
    loop = _loop_values(sc, delay, dead_time, None if lag is None else _lags(lag))
    own = [LOOP_TERMS[k] for k, (val, src) in loop.items() if val and src == SCENARIO_KEYS[k]]
    if own and (zero_dynamics or plot is not None):  # these are of the ideal loop
        typer.echo(
            f"note: the scenario's {' and '.join(own)} are not in "
            f"{'the zero dynamics' if zero_dynamics else 'the plot'} (the loop without "
            f"them; analyze without {'--zero-dynamics' if zero_dynamics else '--plot'} gives "
            "the radius with them)",
            err=True,
        )
        loop = {k: (0, src) for k, (_, src) in loop.items()}
    _note_nonlinear(sc)
    delay, dead_time, tau = (loop[k][0] for k in LOOP_OPTIONS)
    if zero_dynamics:
        _zero_dynamics(sc, p, as_json)
        return
    if delay or dead_time or tau or given:
        d = _delay(sc, p, delay, dead_time, tau, with_delay_margin, with_lag_margin, lag_inputs)
        d["sources"] = {k: src for k, (_, src) in loop.items()}
        _show_delay(d, as_json)
        if strict and not d["stable"]:
            raise Failed(
                f"analyze --strict: the loop is unstable at pose {d['pose']} with "
                f"{d['delay_steps']} samples of delay, {d['dead_time_steps']} of dead time"
                f"{', the lag' if d['time_constant'] else ''}: spectral radius "
                f"{d['spectral_radius']:.6f} >= 1 per step of h = {d['h']:g} s"
            )
        return
    a = run_analysis(sc, p, guess=parse_guess(sc, guess))
    if plot is not None:
        a.plot().savefig(plot, dpi=120)
    d = a.to_dict(modes=modes)
    _show(d, as_json, details)
    if plot is not None:  # on stderr: stdout may be the JSON
        typer.echo(f"wrote {plot} (the eigenvalues of the sampled closed loop)", err=True)
    if strict and not d["stable"]:
        raise Failed(
            f"analyze --strict: the loop is unstable at pose {d['pose']}: spectral radius "
            f"{d['spectral_radius']:.6f} >= 1 per step of h = {d['h']:g} s"
        )


#: the file types matplotlib writes that --plot accepts
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff", ".webp")


def _check_plot_path(plot: Path) -> None:
    if plot.is_dir():
        raise typer.BadParameter(
            f"{str(plot)!r} is a folder; expected a file", param_hint="'--plot'"
        )
    if plot.suffix.lower() not in PLOT_SUFFIXES:
        raise typer.BadParameter(
            f"{str(plot)!r} has suffix {plot.suffix!r}; expected one of {', '.join(PLOT_SUFFIXES)}",
            param_hint="'--plot'",
        )


def _show(d: dict, as_json: bool, details: bool) -> None:
    if as_json:
        keep = ["abs", "frequency_hz", "damping_ratio", "shape"]
        if details:
            keep += ["time_constant_s", "kind"]
        out = {
            "pose": d["pose"],
            "spectral_radius": d["spectral_radius"],
            "stable": d["stable"],
            "equilibrium": d["equilibrium"],
            "modes": [{k: m[k] for k in keep} for m in d["modes"]],
        }
        if details:
            for k in ("spectral_radius_physical", "spectral_radius_baumgarte", "h", "inputs"):
                out[k] = d[k]
        typer.echo(json.dumps(out))
        return
    from rich.console import Console
    from rich.table import Table

    con = Console(markup=False)  # texts with [brackets] (a scenario table) print as they are
    con.print(
        f"pose {d['pose']}: spectral radius {d['spectral_radius']:.6f} per step of h = "
        f"{d['h']:g} s (physical {d['spectral_radius_physical']:.6f}, Baumgarte "
        f"{d['spectral_radius_baumgarte']:.6f}, {d['zero_eigenvalues']} zero): "
        f"{'STABLE' if d['stable'] else 'UNSTABLE'}"
    )
    tab = Table(title="least-damped modes")
    for col in ("kind", "|mu|", "f [Hz]", "zeta", "tau [s]", "shape (largest)"):
        tab.add_column(col)
    for m in d["modes"]:
        top = sorted(m["shape"].items(), key=lambda kv: -abs(kv[1]))[:3]
        tau = m["time_constant_s"]
        tab.add_row(
            m["kind"],
            f"{m['abs']:.6f}",
            f"{m['frequency_hz']:.3f}",
            f"{m['damping_ratio']:.4f}",
            "inf" if tau is None else f"{tau:.3f}",
            ", ".join(f"{k} {w:+.2f}" for k, w in top),
        )
    con.print(tab)


def _zero_dynamics(sc, pose, as_json: bool) -> None:
    from ..analysis.zero_dynamics import scenario_zero_dynamics

    zd = scenario_zero_dynamics(sc, pose)
    d = {"scenario": sc.name, "pose": pose, **zd.to_dict()}
    if as_json:
        typer.echo(json.dumps(d))
        return
    typer.echo(f"scenario {sc.name}, pose {pose}: {zd.classification}; index {zd.index}")
    typer.echo(f"  {zd.message}")
    if zd.non_minimum_phase:
        typer.echo(
            '  recommended: [inversion] method = "stable" in the scenario file (the stable '
            "inverse as feedforward with a time-varying LQR; docs/inversion.md)"
        )
    if zd.eigenvalues.size:
        typer.echo("  zero-dynamics eigenvalues (1/s):")
        for z in zd.eigenvalues:
            typer.echo(f"    {z.real:+.6g} {z.imag:+.6g}i")
    else:
        typer.echo(f"  no internal dynamics: all {2 * zd.dof} states follow from the outputs")


def _lags(values: list[str] | None) -> float | dict[str, float]:
    """``--lag`` values: one TAU for every input, or INPUT=TAU entries."""
    if not values:
        return 0.0
    out: dict[str, float] = {}
    for v in values:
        name, eq, tau = v.rpartition("=")
        try:
            t = float(tau)
        except ValueError:
            t = float("nan")
        if not t >= 0 or not (eq or len(values) == 1):
            raise typer.BadParameter(
                f"{v!r} is invalid; expected TAU_SECONDS >= 0 (every input) or INPUT=TAU_SECONDS",
                param_hint="'--lag'",
            )
        if not eq:
            return t
        out[name] = t
    return out


#: the scenario's keys ``analyze`` takes, by the key of its record's ``sources``
SCENARIO_KEYS = {
    "delay_steps": "scenario [sensor] delay_steps",
    "dead_time_steps": "scenario [actuator_dynamics] dead_time_steps",
    "time_constant": "scenario [actuator_dynamics] time_constant",
}
#: the options that override them
LOOP_OPTIONS = {
    "delay_steps": "--delay",
    "dead_time_steps": "--dead-time",
    "time_constant": "--lag",
}
#: their names in the text output
LOOP_TERMS = {"delay_steps": "delay", "dead_time_steps": "dead time", "time_constant": "lag"}


def _loop_values(sc, delay, dead_time, lag) -> dict[str, tuple]:
    """``{"delay_steps", "dead_time_steps", "time_constant": (value, where from)}``: the option
    given, else the scenario's ``[sensor] delay_steps``, ``[actuator_dynamics]
    dead_time_steps`` and ``time_constant`` (per input,
    :func:`~servoctc.analysis.delay.actuator_lags`), else none."""
    from ..analysis.delay import actuator_lags

    k, tau = actuator_lags(sc)
    act = sc.actuator_dynamics
    own = {  # (the scenario's value, its section or None)
        "delay_steps": (0 if sc.sensor is None else int(sc.sensor.delay_steps), sc.sensor),
        "dead_time_steps": (k, act),
        "time_constant": (tau or 0.0, act),
    }
    given = {"delay_steps": delay, "dead_time_steps": dead_time, "time_constant": lag}
    out = {}
    for key, (val, section) in own.items():
        if given[key] is not None:
            out[key] = (given[key], f"option {LOOP_OPTIONS[key]}")
        elif section is not None:
            out[key] = (val, SCENARIO_KEYS[key])
        else:
            out[key] = (val, f"none (no {SCENARIO_KEYS[key].split()[1]} in the scenario)")
    return out


def _note_nonlinear(sc) -> None:
    a = sc.actuator_dynamics
    if a is not None and (a.rate_limit is not None or a.lower or a.upper):
        typer.echo(
            "note: the scenario's actuator rate limits and saturation are not linear; they "
            "are not in the linearised loop",
            err=True,
        )


def _delay(sc, pose, delay, dead_time, lag, with_delay_margin, with_lag_margin, lag_inputs):
    from ..analysis.delay import analyze_delay, delay_margin, lag_margin, linearise

    lin = linearise(sc, pose)
    d = analyze_delay(
        sc, pose, delay=delay, dead_time=dead_time, time_constant=lag, linearisation=lin
    ).to_dict()
    d["equilibrium"] = dict(zip(sc.model.coordinates, map(float, lin.equilibrium.q), strict=True))
    if with_delay_margin:
        d["delay_margin_steps"] = delay_margin(
            sc, pose, dead_time=dead_time, time_constant=lag, linearisation=lin
        )
    if with_lag_margin:
        names = None if lag_inputs is None else [x.strip() for x in lag_inputs.split(",")]
        d["lag_margin_s"] = lag_margin(
            sc,
            pose,
            inputs=names,
            delay=delay,
            dead_time=dead_time,
            time_constant=lag,
            linearisation=lin,
        )
        d["lag_inputs"] = list(sc.model.input_names) if names is None else names
    return d


def _show_delay(d: dict, as_json: bool) -> None:
    if as_json:
        typer.echo(json.dumps(d))
        return
    lags = ", ".join(f"{k} {v * 1e3:g} ms" for k, v in d["time_constant"].items()) or "none"
    typer.echo(
        f"pose {d['pose']}: {d['delay_steps']} samples of measurement delay, "
        f"{d['dead_time_steps']} of actuator dead time, lag {lags}: spectral radius "
        f"{d['spectral_radius']:.6f} per step of h = {d['h']:g} s ({d['states']} states): "
        f"{'STABLE' if d['stable'] else 'UNSTABLE'}"
    )
    typer.echo("  from: " + "; ".join(f"{LOOP_TERMS[k]}: {src}" for k, src in d["sources"].items()))
    if "delay_margin_steps" in d:
        m = d["delay_margin_steps"]
        typer.echo(
            "  delay margin: unstable without delay"
            if m is None
            else f"  delay margin: {m} samples ({m * d['h'] * 1e3:g} ms)"
        )
    if "lag_margin_s" in d:
        m = d["lag_margin_s"]
        what = ", ".join(d["lag_inputs"])
        typer.echo(
            f"  lag margin ({what}): unstable without lag"
            if m is None
            else f"  lag margin ({what}): {m * 1e3:.4g} ms"
        )
