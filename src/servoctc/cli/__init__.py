"""Command-line interface: a thin layer over the API.

``servoctc run`` simulates the built-in paper scenario and writes
``result.csv``, ``result.json`` and ``figure3.png`` into ``--out``.

User errors (bad options, invalid models or states) print one line and exit
with code 2; a run that fails numerically (non-convergence, unstable plant)
prints one line and exits with code 1. No tracebacks.
"""

from __future__ import annotations

import sys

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
    analyze,
    animate,
    bench,
    check,
    codegen,
    report,
    run,
    sweep,
    sweep_report,
    tune,
)
from ._app import Failed, app

# isort: split
from . import model  # noqa: F401  (servoctc model show)

__all__ = ["MAX_ERROR_LINES", "app", "entry", "main"]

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


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (2 for user errors, 1 for failed runs)."""
    cmd = typer.main.get_command(app)
    args = sys.argv[1:] if argv is None else list(argv)
    if not args:  # no command: show the help, and say so in the exit code
        cmd.main(args=["--help"], prog_name="servoctc", standalone_mode=False)
        return 2
    try:
        rv = cmd.main(args=args, prog_name="servoctc", standalone_mode=False)
    except _CLICK_ERROR as exc:
        return _fail(exc.format_message(), int(getattr(exc, "exit_code", 2)) or 2)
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
        return _fail("interrupted; no results were written", 130)
    if rv == 130:  # Typer turns Ctrl-C into exit code 130, silently
        return _fail("interrupted; no results were written", 130)
    return rv if isinstance(rv, int) else 0


def entry() -> None:
    """Console-script entry point (``servoctc``, ``python -m servoctc``)."""
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    entry()
