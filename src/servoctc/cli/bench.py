"""``servoctc bench``: the closed-loop step, servoctc against the alternatives."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from ._app import app


@app.command()
def bench(
    repeats: Annotated[int, typer.Option("--repeats", min=1, help="Runs of each method.")] = 3,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    out: Annotated[
        Path | None, typer.Option("--out", help="Also write the JSON to this file.")
    ] = None,
    model: Annotated[
        str,
        typer.Option(
            "--model",
            help="acroboter_planar (the paper scenario) or acroboter_spatial (the spatial "
            "task; the planar figures are measured in the same run).",
        ),
    ] = "acroboter_planar",
) -> None:
    """Time one closed-loop step on a built-in scenario (a benchmark, takes a minute or two)."""
    from ..benchmark import BENCH_MODELS, run_benchmark

    if model not in BENCH_MODELS:
        from .._core.errors import ConfigError

        raise ConfigError(
            f"--model {model!r} is invalid; expected one of {', '.join(BENCH_MODELS)}"
        )

    def progress(msg: str) -> None:
        if not as_json and sys.stderr.isatty():
            print(f"\r{msg:60s}", end="", file=sys.stderr, flush=True)

    res = run_benchmark(repeats=repeats, progress=progress, model=model)
    text = json.dumps(res, indent=1)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
    if as_json:
        typer.echo(text)
        return
    if sys.stderr.isatty():
        print(file=sys.stderr)
    from rich.console import Console
    from rich.table import Table

    m = res["machine"]
    tab = Table(
        title=f"closed-loop step, {res['scenario']} scenario ({m['cpu']}, {m['cores']} cores, "
        f"load {m['load_1min']})"
    )
    tab.add_column("method", no_wrap=True, min_width=22)  # names never cut (bounded_...)
    for col in ("median step, us", "x vs paper_fd", "iterations/step", "max |dq|, m"):
        tab.add_column(col, justify="right")
    for name, e in res["methods"].items():
        tab.add_row(
            name,
            f"{e['step_us']:.1f}",
            f"{e['speedup_vs_paper_fd']:.0f}",
            f"{e['newton_iterations_mean']:.2f}",
            f"{e['max_dq_m']:.1e}",
        )
    con = Console(markup=False)  # texts with [brackets] (a scenario table) print as they are
    con.print(tab)
    act = res["methods"].get("bounded_active")
    con.print(
        f"bounded_*: the bounded step solver on the {res['bounded_scenario']} scenario"
        + (f" (bounded_active: its {act['steps']} steps with a bound active)" if act else "")
        + f"; bounded_all_hard: Bounded() on the {res['scenario']} scenario, "
        "max |dq| against compiled_api"
    )
    con.print(
        f"arithmetic floor: {res['floor_us']:.2f} us per step "
        f"({res['floor']['flops_per_step']:.0f} flops at "
        f"{res['floor']['lapack_lu_gflops']:.2f} GFLOP/s LAPACK LU); "
        f"scenario end to end: {res['end_to_end_ms']:.1f} ms; compiled batch CPU time "
        f"{res['methods']['compiled_batch']['cpu_us']:.1f} us per step"
    )
    c = res["compile"]
    con.print(
        f"first compile: {c['first_compile_s']:.2f} s; cache hit: {c['cache_hit_s'] * 1e3:.0f} ms"
    )
    pl = res.get("planar")
    if pl:
        con.print(
            f"planar paper scenario, same run: compiled batch {pl['compiled_batch_step_us']:.1f}"
            f" us/step (CPU {pl['compiled_batch_cpu_us']:.1f} us), per-step API "
            f"{pl['compiled_api_step_us']:.1f} us, first compile "
            f"{pl['compile']['first_compile_s']:.2f} s, cache hit "
            f"{pl['compile']['cache_hit_s'] * 1e3:.0f} ms"
        )
