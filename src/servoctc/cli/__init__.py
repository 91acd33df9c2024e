"""Command-line interface: a thin layer over the API.

``servoctc run`` simulates the built-in paper scenario and writes
``result.csv``, ``result.json`` and ``figure3.png`` into ``--out``.

User errors (bad options, invalid models or states) print one line and exit
with code 2; a run that fails numerically (non-convergence, unstable plant)
prints one line and exits with code 1. No tracebacks.
"""

from __future__ import annotations

import errno
import signal
import sys
import threading

import typer

from .._core.errors import (
    ConfigError,
    ConvergenceError,
    ModelError,
    ServoctcError,
    SimulationError,
)

# Commands register themselves on ``app`` when their module is imported.
from . import (  # noqa: F401
    _app,
    analyze,
    animate,
    bench,
    check,
    codegen,
    invert,
    plan,
    report,
    run,
    sweep,
    sweep_report,
    tune,
    workspace,
)
from ._app import TERMINATED, Failed, app, on_sigterm

# isort: split
from . import model  # noqa: F401  (servoctc model show)

# isort: split
from . import export  # noqa: F401  (servoctc export fmu)

__all__ = ["BROKEN_PIPE", "MAX_ERROR_LINES", "app", "entry", "main"]

#: the exit code when the reader of stdout left (``| head``): 128 + SIGPIPE, as a shell
#: reports a process ended by a broken pipe; nothing is printed
BROKEN_PIPE = 141
#: the most problems printed for one error (then "... and N more")
MAX_ERROR_LINES = 10


# Typer raises click's exceptions (vendored in recent Typer releases); find their base
# class through a public Typer name so that both layouts work.
_CLICK_ERROR: type[Exception] = next(
    c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException"
)


def _fail(message: str, code: int) -> int:
    first = " ".join(str(message).split())
    print(f"servoctc: error: {first}", file=sys.stderr)
    return code


def _quiet_stdout() -> None:
    """Point stdout at /dev/null, so that flushing it at exit raises no second error."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout without a file descriptor (captured)
        pass


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (2 for user errors, 1 for failed runs, 130 for
    Ctrl-C and 143 for SIGTERM, which end a command as an interrupt does: no temporary
    folder is left behind and the terminal's cursor is shown again)."""
    if threading.current_thread() is not threading.main_thread():
        return _main(argv)
    previous = signal.signal(signal.SIGTERM, on_sigterm)
    _app.sigterm_seen = False
    try:
        return _main(argv)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _main(argv: list[str] | None) -> int:
    cmd = typer.main.get_command(app)
    args = sys.argv[1:] if argv is None else list(argv)
    if not args:  # no command: show the help, and say so in the exit code
        cmd.main(args=["--help"], prog_name="servoctc", standalone_mode=False)
        return 2
    try:
        rv = cmd.main(args=args, prog_name="servoctc", standalone_mode=False)
    except _CLICK_ERROR as exc:
        code = int(getattr(exc, "exit_code", 2)) or 2
        message = exc.format_message()
        if not message.strip():  # a group without its subcommand: the help was shown
            return code
        if type(exc).__name__ == "NoArgsIsHelpError" and getattr(exc, "ctx", None):
            print(exc.ctx.get_help())  # a group without its subcommand: its help
            return 2
        return _fail(message, code)
    except BrokenPipeError:  # `servoctc ... | head`: the reader left; exit quietly
        _quiet_stdout()
        return BROKEN_PIPE
    except SystemExit as exc:  # rich and click end a broken pipe with exit(1)
        cause = exc.__context__
        if isinstance(cause, BrokenPipeError) or (
            isinstance(cause, OSError) and cause.errno == errno.EPIPE
        ):
            _quiet_stdout()
            return BROKEN_PIPE
        raise
    except (ModelError, ConfigError) as exc:
        lines = list(getattr(exc, "errors", None) or [str(exc)])  # one line per problem
        for line in lines[:MAX_ERROR_LINES]:
            code = _fail(line, 2)
        if len(lines) > MAX_ERROR_LINES:
            code = _fail(f"... and {len(lines) - MAX_ERROR_LINES} more", 2)
        return code
    except Failed as exc:
        return _fail(str(exc), exc.code)
    except (ConvergenceError, SimulationError) as exc:
        return _fail(str(exc), 1)
    except ServoctcError as exc:
        return _fail(str(exc), 2)
    except OSError as exc:
        return _fail(f"{exc.strerror or exc}: {exc.filename}" if exc.filename else str(exc), 2)
    except MemoryError:
        return _fail("out of memory; choose a larger step --dt or a shorter --t-final", 2)
    except (KeyboardInterrupt, typer.Abort):
        return _interrupted()
    if rv == 130:  # Typer turns Ctrl-C into exit code 130, silently
        return _interrupted()
    return rv if isinstance(rv, int) else 0


def _interrupted() -> int:
    if _app.sigterm_seen:
        return _fail("terminated (SIGTERM); no results were written", TERMINATED)
    return _fail("interrupted; no results were written", 130)


def entry() -> None:
    """Console-script entry point (``servoctc``, ``python -m servoctc``)."""
    code = main()
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _quiet_stdout()
        code = BROKEN_PIPE
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
