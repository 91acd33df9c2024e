"""Layer 5: the servo-constraint controller (eqs. 3-10), the plant (eq. 15 + RK4), their
options and gains.

Imports backends, equations, solvers, model, trajectories, elements and _core.
"""

from .controller import ControlLoop, DesiredState, ServoConstraintCTC, StepSolution
from .gains import describe_gains, gain_matrix
from .options import Baumgarte
from .plant import BaumgartePlant, Plant, native_closed_loop, native_tracking_loop

__all__ = [
    "Baumgarte",
    "BaumgartePlant",
    "ControlLoop",
    "DesiredState",
    "Plant",
    "ServoConstraintCTC",
    "StepSolution",
    "describe_gains",
    "gain_matrix",
    "native_closed_loop",
    "native_tracking_loop",
]
