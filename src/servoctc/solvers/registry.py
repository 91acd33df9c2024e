"""The step solvers by name, as scipy's ``solve_ivp`` finds its methods (``METHODS``).

A scenario file's ``solver = "..."`` is a key of ``STEP_SOLVERS``; the scenario layer
builds its schema (the tables each solver defines, :attr:`StepSolver.file_tables`) and the
solver (:meth:`StepSolver.from_tables`) from this table alone. A new step solver is its
module and one entry here (and its export from :mod:`servoctc.solvers` and ``servoctc``).
The first entry is the default.
"""

from __future__ import annotations

from .._core.errors import ConfigError
from .base import FileTable
from .bounded import Bounded
from .newton import Newton

__all__ = ["STEP_SOLVERS", "solver_tables", "step_solver"]

#: name (a scenario file's ``solver = "..."``) -> step solver class; the first is the default
STEP_SOLVERS: dict[str, type] = {cls.name: cls for cls in (Newton, Bounded)}


def step_solver(name: str) -> type:
    """The step solver class registered as ``name``; a ConfigError names the choices."""
    try:
        return STEP_SOLVERS[name]
    except (KeyError, TypeError):
        raise ConfigError(
            f"solver={name!r} is invalid; expected one of "
            f"{', '.join(repr(k) for k in STEP_SOLVERS)}"
        ) from None


def solver_tables() -> dict[str, tuple[type, FileTable]]:
    """Every scenario-file table a registered solver defines: name -> (solver, table), in
    the registry's order."""
    out: dict[str, tuple[type, FileTable]] = {}
    for cls in STEP_SOLVERS.values():
        for table, spec in cls.file_tables.items():
            if table in out:
                raise ConfigError(
                    f"step solvers {out[table][0].__name__} and {cls.__name__} both define "
                    f"the scenario-file table [{table}]"
                )
            out[table] = (cls, spec)
    return out
