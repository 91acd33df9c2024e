"""``servoctc report RESULT_DIR``: one self-contained HTML report of a recorded run."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import app


@app.command()
def report(
    result_dir: Annotated[
        Path, typer.Argument(help="A result folder written by 'servoctc run --out DIR'.")
    ],
    output: Annotated[
        Path | None,
        typer.Option("--output", "-o", help="The HTML file [default: RESULT_DIR/report.html]."),
    ] = None,
) -> None:
    """Write an offline HTML report: scenario, summary, figures and a motion player."""
    from ..output.io import load_run
    from ..output.report import write_report

    out = result_dir / "report.html" if output is None else output
    if out.is_dir():
        raise typer.BadParameter(f"{str(out)!r} is a folder; expected a file", param_hint="'-o'")
    typer.echo(f"wrote {write_report(load_run(result_dir), out)}")
