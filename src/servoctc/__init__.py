"""servoctc: servo-constraint computed-torque control of underactuated multibody robots.

The layers, bottom to top (docs/architecture.md)::

    _core -> elements -> model, trajectories -> equations, solvers -> backends
          -> control -> simulation -> scenario -> models, analysis, sweep -> benchmark
          -> output -> cli

This module is a facade: it re-exports the public names of the layers.
"""

from ._core.errors import (
    ConfigError,
    ConvergenceError,
    ModelError,
    ServoctcError,
    SimulationError,
)
from ._core.status import Status
from ._version import __version__
from .control.controller import DesiredState, ServoConstraintCTC, StepSolution
from .control.options import Baumgarte, NewtonOptions
from .control.plant import BaumgartePlant, Plant
from .model.model import Model
from .scenario.batch import simulate_batch
from .scenario.scenario import Scenario
from .simulation.limits import InputLimits
from .simulation.result import SimulationResult
from .simulation.simulate import simulate
from .solvers import RK4, Heun, Newton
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
    "ConfigError",
    "ConvergenceError",
    "DesiredState",
    "Heun",
    "InputLimits",
    "Model",
    "ModelError",
    "Newton",
    "NewtonOptions",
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
    "profile",
    "quintic",
    "ramp",
    "simulate",
    "simulate_batch",
    "smoothstep",
]
