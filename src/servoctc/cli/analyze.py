"""``servoctc analyze``: stability of the linearised closed loop at a pose, or the zero
dynamics of the task (``--zero-dynamics``)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from ._app import Failed, app, resolve_scenario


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
    scenario_path: Annotated[
        Path | None, typer.Argument(metavar="SCENARIO", help="Scenario file (default: paper).")
    ] = None,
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
    sc = scenario_with_gains(resolve_scenario(scenario_path), gains, any_h=any_h)
    if zero_dynamics:
        _zero_dynamics(sc, p, as_json)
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
