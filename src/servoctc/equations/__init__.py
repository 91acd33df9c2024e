"""Layer 3: the equations as CasADi Functions: the Backward-Euler residual of eq. (8) with its
AD Jacobian, the Baumgarte-stabilised KKT system of eq. (15) with RK4, and the static balance.

Imports model, trajectories, elements and _core.
"""

from .baumgarte import (
    acceleration,
    kkt_parametric,
    kkt_parametric_sparse,
    plant_step,
    plant_step_forced,
)
from .cache import DerivedCache, of_geometry, of_model
from .servo_step import (
    GAIN_STRUCTURES,
    ParametricServoStep,
    ServoStepFunctions,
    StructuredServoStep,
    gain_structure,
    parametric_servo_step,
    parametric_structured_servo_step,
    residual_rows,
    servo_step,
    structured_servo_step,
    unknowns,
)
from .static import static_balance

__all__ = [
    "GAIN_STRUCTURES",
    "DerivedCache",
    "ParametricServoStep",
    "ServoStepFunctions",
    "StructuredServoStep",
    "acceleration",
    "gain_structure",
    "kkt_parametric",
    "kkt_parametric_sparse",
    "of_geometry",
    "of_model",
    "parametric_servo_step",
    "parametric_structured_servo_step",
    "plant_step",
    "plant_step_forced",
    "residual_rows",
    "servo_step",
    "static_balance",
    "structured_servo_step",
    "unknowns",
]
