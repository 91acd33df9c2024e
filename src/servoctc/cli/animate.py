"""``servoctc animate RESULT_DIR``: a GIF or MP4 of a recorded run."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import app, positive


@app.command()
def animate(
    result_dir: Annotated[
        Path, typer.Argument(help="A result folder written by 'servoctc run --out DIR'.")
    ],
    output: Annotated[
        Path | None,
        typer.Option(
            "--output", "-o", help="FILE.gif or FILE.mp4 [default: RESULT_DIR/animation.gif]."
        ),
    ] = None,
    speed: Annotated[
        float, typer.Option("--speed", callback=positive, help="Playback speed, 1 = real time.")
    ] = 1.0,
    fps: Annotated[
        float, typer.Option("--fps", callback=positive, help="Frames per second.")
    ] = 25.0,
    dpi: Annotated[
        float, typer.Option("--dpi", callback=positive, help="Pixels per inch (100: 640x480).")
    ] = 100.0,
    view: Annotated[
        str | None,
        typer.Option(
            "--view",
            help="Spatial runs: the orthographic view, iso (azim -60, elev 30), top (-90, 90), "
            "side (-90, 0: x-z) or front (0, 0: y-z); iso if not given.",
        ),
    ] = None,
    azim: Annotated[
        float | None,
        typer.Option("--azim", help="Spatial runs: the view's azimuth in degrees (from +x)."),
    ] = None,
    elev: Annotated[
        float | None,
        typer.Option("--elev", help="Spatial runs: the view's elevation in degrees, -90 to 90."),
    ] = None,
) -> None:
    """Animate a recorded run: cables coloured by tension, thrust, desired ghost, trace.

    A spatial run is drawn in an orthographic view: --view picks a named one, --azim and
    --elev set (or change) its angles.
    """
    from ..output.animation import animate as write_animation
    from ..output.animation import view_of
    from ..output.io import load_run

    out = result_dir / "animation.gif" if output is None else output
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise typer.BadParameter(
            f"{str(out)!r} has suffix {out.suffix!r}; expected .gif or .mp4", param_hint="'-o'"
        )
    chosen = None
    if view is not None or azim is not None or elev is not None:
        chosen = view_of(view, azim=azim, elev=elev)
    info = write_animation(load_run(result_dir), out, speed=speed, fps=fps, dpi=dpi, view=chosen)
    typer.echo(f"wrote {info}")
