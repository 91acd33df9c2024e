"""servoctc: servo-constraint computed-torque control of underactuated multibody robots.

Pipeline: model elements -> :class:`Model` -> :mod:`trajectories` ->
:class:`ServoConstraintCTC` -> :class:`BaumgartePlant` -> :func:`simulate` ->
:class:`SimulationResult` -> :mod:`plotting` -> :mod:`cli`.
"""

from ._version import __version__
from .batch import simulate_batch
from .controller import DesiredState, ServoConstraintCTC, StepSolution
from .errors import ConvergenceError, ModelError, ServoctcError, SimulationError
from .limits import InputLimits
from .model import Model
from .options import Baumgarte, NewtonOptions
from .plant import BaumgartePlant
from .result import SimulationResult
from .scenario import Scenario
from .simulate import simulate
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
