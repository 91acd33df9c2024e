"""Layer 6: the closed loop (:func:`simulate`), its result, metrics and input limits.

Imports control and everything below; never scenario, analysis or output.
"""

from .limits import InputLimitError, InputLimits
from .result import SimulationResult
from .simulate import simulate

__all__ = ["InputLimitError", "InputLimits", "SimulationResult", "simulate"]
