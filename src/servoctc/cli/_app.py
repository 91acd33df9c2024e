"""The Typer application and the option helpers shared by the commands.

Each command lives in its own module of this package and registers itself on
:data:`app` when imported; :mod:`servoctc.cli` imports them all.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from .._version import __version__

app = typer.Typer(
    name="servoctc",
    help="Servo-constraint computed-torque control of underactuated multibody robots.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help text is plain: '[parameters]' stays as written
)


class Failed(Exception):
    """A command's numerical verdict is negative (``tune`` missed its target, ``analyze
    --strict`` found an unstable loop): one line, exit code ``code`` (1)."""

    def __init__(self, message: str, code: int = 1) -> None:
        super().__init__(message)
        self.code = code


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread as an interrupt (see :func:`on_sigterm`), so that
    what an interrupt cleans up is cleaned up: temporary result folders, a sweep's
    workers, a progress bar's hidden terminal cursor. Exit code :data:`TERMINATED`."""


#: the exit code of a command ended by SIGTERM: 128 + 15, as a shell reports it
TERMINATED = 143


#: set by :func:`on_sigterm` (click turns the interrupt into its ``Abort``, or Typer into
#: an exit code, so the exception's type does not always reach the entry point)
sigterm_seen = False


def on_sigterm(signum: int, frame: object) -> None:
    """The CLI's SIGTERM handler: raise :class:`Terminated` where the program is."""
    global sigterm_seen
    sigterm_seen = True
    raise Terminated()


class Jacobian(StrEnum):
    exact = "exact"
    finite_difference = "finite-difference"


class ExecutorKind(StrEnum):
    """Where the chunks of a sweep or a workspace run (:mod:`servoctc.sweep.executors`)."""

    serial = "serial"
    processes = "processes"
    dask = "dask"


class Backend(StrEnum):
    compiled = "compiled"
    vm = "vm"


class PlantKind(StrEnum):
    baumgarte = "baumgarte"
    mujoco = "mujoco"


class InertiaAbout(StrEnum):
    com = "com"
    first_point = "first_point"


def positive(value: float) -> float:
    """Option callback: a number > 0."""
    if not value > 0:
        raise typer.BadParameter(f"{value!r} is invalid; expected a number > 0")
    return value


def positive_or_none(value: float | None) -> float | None:
    """Option callback: a number > 0, or None (the option not given)."""
    return None if value is None else positive(value)


# -- the declarations the commands share --------------------------------------------------
#: ``SCENARIO``: a scenario file, default the built-in paper scenario (:func:`resolve_scenario`)
ScenarioArgument = Annotated[
    Path | None,
    typer.Argument(
        metavar="SCENARIO",
        help="Scenario file (TOML, see docs/scenarios.md); default the paper scenario.",
        show_default=False,
    ),
]
#: ``--set KEY.PATH=VALUE``: scenario fields overridden (:func:`resolve_scenario`)
SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="KEY.PATH=VALUE",
        help="Override a scenario field, e.g. --set h=0.02, --set gains.KP.x1=120, --set "
        "input_limits.min_tension=20 (repeatable).",
    ),
]
#: ``--t-final``: the scenario's final time (the horizon) replaced, s
TFinalOption = Annotated[
    float | None,
    typer.Option(
        "--t-final",
        callback=positive_or_none,
        help="Final time, s. Default: the scenario's (paper: 6); a whole number of steps.",
        show_default=False,
    ),
]
#: ``--dt``: the scenario's step ``h`` replaced, s
StepOption = Annotated[
    float | None,
    typer.Option(
        "--dt",
        callback=positive_or_none,
        help="Control and plant step h, s. Default: the scenario's (paper: 0.01).",
        show_default=False,
    ),
]


def check_out_folder(out: Path, marker: str) -> None:
    """``--out`` of a command that writes a folder marked by ``marker``: a file is a usage
    error, and a folder servoctc did not write is refused
    (:func:`servoctc.output.atomic.check_target`), before the command's work, not after
    it."""
    from ..output.atomic import check_target

    if out.exists() and not out.is_dir():
        raise typer.BadParameter(f"{str(out)!r} is a file; expected a folder", param_hint="'--out'")
    check_target(out, marker)


def parse_assignments(
    values: Sequence[str] | None, option: str, what: str, example: str = "", value: str = "VALUE"
) -> dict[str, float]:
    """``NAME=VALUE`` strings (``--start``, ``--at``, ``--max-abs``, ``model --set``) as a
    dict; a bad one is a usage error naming ``option`` and the form ``{what}={value}``
    (and ``example``)."""
    form = f"a number, e.g. {example}" if example else "a number"
    out: dict[str, float] = {}
    for text in values or []:
        name, sep, val = text.partition("=")
        try:
            if not sep or not name.strip():
                raise ValueError
            out[name.strip()] = float(val)
        except ValueError:
            raise typer.BadParameter(
                f"{text!r} is invalid; expected {what}={value} ({form})", param_hint=f"'{option}'"
            ) from None
    return out


def version_text() -> str:
    """What ``servoctc --version`` prints: the version, CasADi's and the C compiler found.

    ::

        servoctc 0.1.0
        casadi 3.7.0
        C compiler /usr/bin/cc (cc (Debian 14.2.0-19) 14.2.0)

    The compiler is the one the compiled backend would use (``$CC``, else ``cc``, ``gcc``,
    ``clang``); without one the line says so and runs fall back to the CasADi VM.
    """
    import casadi  # heavy: only when asked, so that `servoctc --help` stays fast

    from ..backends.compiled import compiler_version, find_compiler

    cc = find_compiler()
    compiler = f"{cc} ({compiler_version(cc)})" if cc else "none found (the VM backend is used)"
    return f"servoctc {__version__}\ncasadi {casadi.__version__}\nC compiler {compiler}"


def _version(value: bool) -> None:
    if value:
        typer.echo(version_text())
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_version,
            is_eager=True,
            help="Print the version, the CasADi version and the C compiler found, and exit.",
        ),
    ] = False,
) -> None:
    """servoctc command line."""


def resolve_scenario(path: Path | None, overrides: Sequence[Any] = ()):
    """The scenario a command works on: the built-in paper scenario, or a scenario file.

    Every command that takes an optional ``SCENARIO`` argument goes through here, so
    that scenario files (TOML) are read in one place. ``overrides`` are ``--set``
    strings ``key.path=value`` applied before validation. Problems raise
    :class:`~servoctc.scenario.files.ScenarioFileError` (one line per problem, exit 2).
    The resolved TOML of the result is
    :func:`servoctc.scenario.files.scenario_to_toml` of the scenario.
    """
    from ..scenario.files import load_scenario  # the API, loaded by the command only

    return load_scenario(path, overrides)
