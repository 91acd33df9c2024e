"""servoctc: servo-constraint computed-torque control of underactuated multibody robots.

The layers, bottom to top (docs/architecture.md)::

    _core -> elements -> model, trajectories -> equations, solvers -> backends
          -> control -> simulation -> scenario -> cases, analysis, sweep -> benchmark
          -> output -> cli

This module is a facade: it re-exports the public names of the layers, each loaded on
first use (PEP 562), so that ``import servoctc`` -- and the command line's ``--help`` --
does not load CasADi, numpy or SciPy until a name that needs them is used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._core.errors import (
    ConfigError,
    ConvergenceError,
    ModelError,
    ServoctcError,
    SimulationError,
)
from ._version import __version__

#: public name -> the module that defines it (imported when the name is first used)
_EXPORTS: dict[str, str] = {
    "Status": "._core.status",
    "DesiredState": ".control.controller",
    "ServoConstraintCTC": ".control.controller",
    "StepSolution": ".control.controller",
    "Baumgarte": ".control.options",
    "BaumgartePlant": ".control.plant",
    "Plant": ".control.plant",
    "Model": ".model.model",
    "from_mjcf": ".plants.mjcf_import",
    "simulate_batch": ".scenario.batch",
    "Scenario": ".scenario.scenario",
    "InputLimits": ".simulation.limits",
    "SimulationResult": ".simulation.result",
    "simulate": ".simulation.simulate",
    "invert": ".inversion",
    "Bounded": ".solvers",
    "RK4": ".solvers",
    "Heun": ".solvers",
    "Newton": ".solvers",
    "Profile": ".trajectories",
    "Reference": ".trajectories",
    "blended_ramp": ".trajectories",
    "constant": ".trajectories",
    "profile": ".trajectories",
    "quintic": ".trajectories",
    "ramp": ".trajectories",
    "smoothstep": ".trajectories",
}

#: the subpackages, importable as attributes (``servoctc.cases``) on first use
_SUBPACKAGES = frozenset(
    {
        "analysis",
        "backends",
        "benchmark",
        "cases",
        "cli",
        "control",
        "elements",
        "equations",
        "fmu",
        "inversion",
        "model",
        "output",
        "planning",
        "plants",
        "scenario",
        "simulation",
        "solvers",
        "sweep",
        "trajectories",
    }
)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is not None:
        value = getattr(importlib.import_module(module, __name__), name)
    elif name in _SUBPACKAGES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module 'servoctc' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS, *_SUBPACKAGES})


if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs
    from ._core.status import Status
    from .control.controller import DesiredState, ServoConstraintCTC, StepSolution
    from .control.options import Baumgarte
    from .control.plant import BaumgartePlant, Plant
    from .inversion import invert
    from .model.model import Model
    from .plants.mjcf_import import from_mjcf
    from .scenario.batch import simulate_batch
    from .scenario.scenario import Scenario
    from .simulation.limits import InputLimits
    from .simulation.result import SimulationResult
    from .simulation.simulate import simulate
    from .solvers import RK4, Bounded, Heun, Newton
    from .trajectories import (
        Profile,
        Reference,
        blended_ramp,
        constant,
        profile,
        quintic,
        ramp,
        smoothstep,
    )

__all__ = [
    "RK4",
    "Baumgarte",
    "BaumgartePlant",
    "Bounded",
    "ConfigError",
    "ConvergenceError",
    "DesiredState",
    "Heun",
    "InputLimits",
    "Model",
    "ModelError",
    "Newton",
    "Plant",
    "Profile",
    "Reference",
    "Scenario",
    "ServoConstraintCTC",
    "ServoctcError",
    "SimulationError",
    "SimulationResult",
    "Status",
    "StepSolution",
    "__version__",
    "blended_ramp",
    "constant",
    "from_mjcf",
    "invert",
    "profile",
    "quintic",
    "ramp",
    "simulate",
    "simulate_batch",
    "smoothstep",
]
