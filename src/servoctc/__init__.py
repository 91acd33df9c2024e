"""servoctc: servo-constraint computed-torque control of underactuated multibody robots.

Pipeline: model elements -> :class:`Model` -> :mod:`trajectories` ->
:class:`ServoConstraintCTC` -> :class:`BaumgartePlant` -> :func:`simulate` ->
:class:`SimulationResult` -> :mod:`plotting` -> :mod:`cli`.
"""

from ._core.errors import ConvergenceError, ModelError, ServoctcError, SimulationError
from ._version import __version__
from .control.controller import DesiredState, ServoConstraintCTC, StepSolution
from .control.options import Baumgarte, NewtonOptions
from .control.plant import BaumgartePlant
from .model.model import Model
from .scenario.batch import simulate_batch
from .scenario.scenario import Scenario
from .simulation.limits import InputLimits
from .simulation.result import SimulationResult
from .simulation.simulate import simulate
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
    "Baumgarte",
    "BaumgartePlant",
    "ConvergenceError",
    "DesiredState",
    "InputLimits",
    "Model",
    "ModelError",
    "NewtonOptions",
    "Profile",
    "Reference",
    "Scenario",
    "ServoConstraintCTC",
    "ServoctcError",
    "SimulationError",
    "SimulationResult",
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
