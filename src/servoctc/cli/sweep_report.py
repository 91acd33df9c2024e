"""``servoctc sweep-report STORE``: figures of a sweep's metrics and its failures."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Annotated

import typer

from ._app import app


def store_output_units(store) -> dict[str, str] | None:
    """The units of the outputs of a sweep store's base model (``{output: SI unit}``), in
    which the sweep summary and the figures show the servo errors; ``None`` where the
    store alone cannot rebuild the model (a model file: the store does not record its
    folder), and the servo errors count as lengths."""
    from pydantic import ValidationError

    from .._core.errors import ServoctcError
    from ..scenario.registry import build_model
    from ..scenario.spec import ModelSpec
    from ..simulation.metrics import output_units

    raw = (store.meta.get("definition") or {}).get("base_scenario") or {}
    try:
        spec = ModelSpec.model_validate(raw.get("model") or {})
        if spec.file is not None:
            return None
        model, _ = build_model(spec)
    except (ServoctcError, ValidationError, OSError, TypeError, ValueError):
        return None
    return output_units(model.describe())


@app.command("sweep-report")
def sweep_report(
    store: Annotated[Path, typer.Argument(metavar="STORE", help="A sweep's --out folder.")],
    out: Annotated[
        Path | None, typer.Option("--out", help="Folder for the figures (default STORE/report).")
    ] = None,
    metric: Annotated[
        str, typer.Option("--metric", help="Metric column to plot.")
    ] = "servo_error_final",
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="Print only the file names.")
    ] = False,
) -> None:
    """Plot metrics against the swept parameters (a heat map for each pair of grid
    parameters, the metric against each parameter) and list the failed cases."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rich.console import Console
    from rich.table import Table

    from ..output.plotting_sweeps import plot_sweep_heatmap, plot_sweep_metric
    from ..sweep import SweepStore

    st = SweepStore.open(store)
    df = st.read()
    if metric not in st.metrics:
        raise typer.BadParameter(
            f"{metric!r} is not a metric of this store; expected one of {', '.join(st.metrics)}",
            param_hint="'--metric'",
        )
    folder = store / "report" if out is None else out
    folder.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    grid = list(st.meta["definition"]["sweep"]["grid"])
    numeric = [p for p in st.parameters if len(df) and df[p].dtype.kind in "if"]
    units = store_output_units(st)  # the servo errors in the sweep summary's units
    if len(df):
        for x, y in itertools.combinations([p for p in grid if p in numeric], 2):
            fig = plot_sweep_heatmap(df, x, y, metric, units=units)
            written.append(folder / f"heatmap_{metric}__{x}__{y}.png")
            fig.savefig(written[-1], dpi=120)
            plt.close(fig)
        for p in numeric:
            fig = plot_sweep_metric(df, p, metric, units=units)
            written.append(folder / f"{metric}__vs__{p}.png")
            fig.savefig(written[-1], dpi=120)
            plt.close(fig)
    con = Console(markup=False)  # texts with [brackets] (a scenario table) print as they are
    failed = df[df["status"] != "success"] if len(df) else df
    if not quiet:
        con.print(
            f"{len(df)} of {st.n_cases} cases in the store; "
            f"{len(df) - len(failed)} completed, {len(failed)} failed"
        )
        if len(failed):
            tab = Table(title="failed cases")
            for c in ("case", "status", "error type", "t (s)", "message"):
                tab.add_column(c)
            for _, r in failed.iterrows():
                t = "" if r["failed_at_s"] != r["failed_at_s"] else f"{r['failed_at_s']:.4g}"
                tab.add_row(str(r["case"]), r["status"], r["error_type"], t, str(r["error"])[:120])
            con.print(tab)
    for p in written:
        typer.echo(str(p))
