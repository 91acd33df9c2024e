"""``servoctc sweep SWEEP --out STORE``: run (or resume) a parameter sweep."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from . import _app
from ._app import TERMINATED, ExecutorKind, Failed, app


@app.command()
def sweep(
    sweep_file: Annotated[
        Path, typer.Argument(metavar="SWEEP", help="Sweep file (TOML, see docs/sweeps.md).")
    ],
    out: Annotated[Path, typer.Option("--out", help="Results store (a folder).")],
    executor: Annotated[
        ExecutorKind | None,
        typer.Option(
            "--executor",
            help="Where cases run: serial, processes (default, all cores) or dask.",
            show_default=False,
        ),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", min=1, help="Local processes (default: one per core)."),
    ] = None,
    dask_local: Annotated[
        int | None,
        typer.Option(
            "--dask-local", min=1, metavar="N", help="Start a Dask LocalCluster of N workers."
        ),
    ] = None,
    dask_scheduler: Annotated[
        str | None,
        typer.Option(
            "--dask-scheduler", metavar="tcp://HOST:PORT", help="Use a running Dask scheduler."
        ),
    ] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Delete an existing store and start again.")
    ] = False,
    chunk_size: Annotated[
        int | None, typer.Option("--chunk-size", min=1, help="Cases per task (default: auto).")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress, no table.")] = False,
) -> None:
    """Run a sweep into STORE, one row per case as each chunk finishes. Running the same
    command again resumes: only missing cases are computed. Failed cases are recorded
    with their error and do not stop the sweep."""
    from ..sweep import load_sweep, make_executor, run_sweep

    sw = load_sweep(sweep_file)
    ex = make_executor(
        None if executor is None else executor.value,
        workers=workers,
        dask_local=dask_local,
        dask_scheduler=dask_scheduler,
    )
    try:
        with _Interrupt() as interrupt:
            if quiet or not sys.stderr.isatty():
                report = run_sweep(
                    sw,
                    out,
                    executor=ex,
                    overwrite=overwrite,
                    chunk_size=chunk_size,
                    progress=interrupt.check,
                )
            else:
                report = _with_progress(sw, out, ex, overwrite, chunk_size, interrupt.check)
    except KeyboardInterrupt:
        ex.close()
        ended = _app.sigterm_seen
        raise Failed(
            f"{'terminated' if ended else 'interrupted'}; the {_kept(out)} finished cases "
            f"are kept in {out}; run the same command again to resume",
            TERMINATED if ended else 130,
        ) from None
    finally:
        ex.close()
    if not quiet:
        _print_summary(report)
    _warn_pushing(report)  # said even with -q: it changes what the cases mean
    total = report.succeeded + report.failed
    if total and not report.succeeded:
        raise Failed(f"all {total} cases of the sweep failed; see servoctc sweep-report {out}")
    typer.echo(
        f"{report.failed} of {total} cases failed"
        if report.failed
        else f"all {total} cases succeeded"
    )


def _warn_pushing(report) -> None:
    """One line on stderr when cables would have to push in completed cases."""
    from ..sweep import SweepStore

    df = SweepStore.open(report.store).read()
    if not len(df) or "pushing_cables" not in df.columns:
        return
    ok = df[df["status"] == "success"]
    pushing = int((ok["pushing_cables"].astype(float) > 0).sum())
    if pushing:
        typer.echo(
            f"warning: in {pushing} of {len(ok)} completed cases a cable would have to push "
            "(negative tension; column pushing_cables of the store): the plant was given the "
            'computed tension; bound it with the bounded step solver (solver = "bounded" and '
            "[input_limits] min_tension)",
            err=True,
        )


def _kept(out: Path) -> int:
    """Cases already in the store at ``out`` (0 if it cannot be read)."""
    from ..sweep import SweepStore

    try:
        return len(SweepStore.open(out).done())
    except Exception:  # a count for a message only
        return 0


class _Interrupt:
    """Ctrl-C during a sweep is never lost. Python raises ``KeyboardInterrupt`` wherever
    the main thread is when the signal lands, and where that is a finaliser (``__del__``
    of a CasADi or other library object, run by the garbage collector between cases) the
    exception is printed and dropped, so the sweep would go on to its end. The handler
    also records the signal, and :meth:`check` (called after every chunk) raises it
    again."""

    def __init__(self) -> None:
        self.seen = False
        self._previous = None

    def _on_sigint(self, signum, frame) -> None:
        self.seen = True
        raise KeyboardInterrupt

    def check(self, done: int = 0, total: int = 0) -> None:
        if self.seen:
            raise KeyboardInterrupt

    def __enter__(self) -> _Interrupt:
        import signal

        self._previous = signal.signal(signal.SIGINT, self._on_sigint)
        return self

    def __exit__(self, *exc: object) -> None:
        import signal

        signal.signal(signal.SIGINT, self._previous)


def _with_progress(sw, out, ex, overwrite, chunk_size, check):
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    from ..sweep import run_sweep

    class Rate(ProgressColumn):
        def render(self, task):
            return Text("-- cases/s" if task.speed is None else f"{task.speed:.1f} cases/s")

    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        Rate(),
        TimeElapsedColumn(),
        "ETA",
        TimeRemainingColumn(),
        transient=True,
    ) as prog:
        task = prog.add_task(f"sweep ({ex.name} x{ex.workers})", total=None)

        def cb(done: int, total: int) -> None:
            prog.update(task, completed=done, total=total)
            check()

        return run_sweep(
            sw, out, executor=ex, overwrite=overwrite, chunk_size=chunk_size, progress=cb
        )


def _print_summary(report) -> None:
    from rich.console import Console
    from rich.table import Table

    from ..simulation.metrics import metric_display
    from ..sweep import SweepStore
    from .sweep_report import store_output_units

    df = SweepStore.open(report.store).read()
    con = Console(markup=False)  # texts with [brackets] (a scenario table) print as they are
    tab = Table(title=f"sweep store {report.store}")
    tab.add_column("")
    tab.add_column("value", justify="right")
    ex = report.executor
    rows = [
        ("cases in the sweep", f"{report.n_cases}"),
        ("already in the store", f"{report.already_done}"),
        ("computed now", f"{report.computed}"),
        ("succeeded / failed (store)", f"{report.succeeded} / {report.failed}"),
        ("executor", f"{ex.get('executor')} x {ex.get('workers')}"),
        ("wall time", f"{report.wall_time_s:.2f} s"),
    ]
    if report.computed:
        rows.append(
            ("rate", f"{report.rate:.2f} cases/s ({report.rate_per_worker:.2f} per worker)")
        )
        path = report.path
        rows.append(
            (
                "path",
                f"chunked {path.get('chunked', 0)} / per case {path.get('per_case', 0)}",
            )
        )
    for r in rows:
        tab.add_row(*r)
    con.print(tab)
    if report.computed and report.path.get("reason"):
        con.print(f"per-case path: {report.path['reason']}")
    ok = df[df["status"] == "success"] if len(df) else df
    if len(ok):
        met = Table(title="metrics over the completed cases")
        for c in ("metric", "min", "median", "max"):
            met.add_column(c, justify="right" if c != "metric" else "left")
        units = store_output_units(SweepStore.open(report.store))
        for m in (
            "servo_error_max",
            "servo_error_final",
            "max_constraint_violation_m",
            "min_cable_tension",
            "settling_time",
            "newton_iterations_max",
        ):
            label, scale = metric_display(m, units)  # the units of sweep-report's figures
            v = ok[m].astype(float) * scale
            met.add_row(label, f"{v.min():.4g}", f"{v.median():.4g}", f"{v.max():.4g}")
        met.add_row("settled", "", f"{int(ok['settled'].sum())} of {len(ok)}", "")
        con.print(met)

    con.print(f"report: servoctc sweep-report {report.store}")
