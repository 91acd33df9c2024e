"""``servoctc export fmu [SCENARIO] --out NAME.fmu [--plant] [--fmi 3]``: a scenario's
controller (or its Baumgarte plant) as an FMI 2.0 (or 3.0) co-simulation FMU
(docs/fmu.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import SetOption, app, resolve_scenario

export_app = typer.Typer(
    help="Export a scenario for other tools (FMI co-simulation FMUs).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
app.add_typer(export_app, name="export")


@export_app.command("fmu")
def fmu(
    scenario_file: Annotated[
        Path | None,
        typer.Argument(
            metavar="SCENARIO",
            help="Scenario file (TOML); default the paper scenario. Its step solver (Newton "
            "or bounded) is the one compiled in.",
            show_default=False,
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="The FMU to write, NAME.fmu. Default: <scenario>.fmu (<scenario>_plant.fmu "
            "with --plant) in the current folder. An existing file is replaced only if "
            "servoctc wrote it.",
            show_default=False,
        ),
    ] = None,
    plant: Annotated[
        bool,
        typer.Option(
            "--plant",
            help="Export the scenario's Baumgarte plant (eq. 15, RK4) instead of its controller.",
        ),
    ] = False,
    fmi: Annotated[
        int,
        typer.Option(
            "--fmi",
            min=2,
            max=3,
            help="FMI version: 2 (FMI 2.0 co-simulation) or 3 (FMI 3.0 co-simulation).",
        ),
    ] = 2,
    set_: SetOption = None,
) -> None:
    """Write the controller of a scenario (default the paper's), or with --plant its plant,
    as an FMI 2.0 (--fmi 3: 3.0) co-simulation FMU: self-contained C (no Python at run
    time), built for this platform, with its sources. Needs fmpy (pip install
    'servoctc[fmu]') for the FMI headers, and a C compiler."""
    from ..fmu import check_fmu_target, export_fmu, fmi_headers, model_identifier

    if out is not None:
        check_fmu_target(out)  # before any work: nothing of the user's is replaced
    fmi_headers(fmi)  # fmpy missing: say so before loading the scenario
    sc = resolve_scenario(scenario_file, set_ or ())
    if out is None:
        out = Path(model_identifier(sc.name) + ("_plant" if plant else "") + ".fmu")
    path = export_fmu(sc, out, plant=plant, fmi=fmi)
    what = "plant" if plant else "controller"
    size = path.stat().st_size / 1024
    typer.echo(f"wrote the {what} of scenario {sc.name!r} to {path} ({size:.0f} KiB, FMI {fmi}.0)")
