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
) -> None:
    """Animate a recorded run: cables coloured by tension, thrust, desired ghost, trace."""
    from ..output.animation import animate as write_animation
    from ..output.io import load_run

    out = result_dir / "animation.gif" if output is None else output
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise typer.BadParameter(
            f"{str(out)!r} has suffix {out.suffix!r}; expected .gif or .mp4", param_hint="'-o'"
        )
    info = write_animation(load_run(result_dir), out, speed=speed, fps=fps, dpi=dpi)
    typer.echo(f"wrote {info}")
