"""Layer 5: the servo-constraint controller (eqs. 3-10), the plant (eq. 15 + RK4), their
options and gains.

Imports backends, equations, model, trajectories, elements and _core.
"""

from .controller import ControlLoop, DesiredState, ServoConstraintCTC, StepSolution
from .options import Baumgarte, NewtonOptions
from .plant import BaumgartePlant

__all__ = [
    "Baumgarte",
    "BaumgartePlant",
    "ControlLoop",
    "DesiredState",
    "NewtonOptions",
    "ServoConstraintCTC",
    "StepSolution",
]
