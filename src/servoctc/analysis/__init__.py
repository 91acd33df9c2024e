"""Layer 8: stability analysis of the sampled closed loop (its equilibria, the one-step map
and its spectrum), gain design, zero dynamics and feasibility of the ideal inputs.

Imports scenario and everything below; plotting only through ``.plot()`` delegates.
"""

from .closed_loop_map import ClosedLoopMap
from .delay import (
    DelayAnalysis,
    analyze_delay,
    delay_margin,
    lag_margin,
    simulated_delay_margin,
    simulated_lag_margin,
)
from .equilibrium import Equilibrium, equilibrium
from .stability import (
    Mode,
    StabilityAnalysis,
    analyze,
    analyze_equilibrium,
    analyze_run,
    pose_grid,
    resolve_pose,
)

__all__ = [
    "ClosedLoopMap",
    "DelayAnalysis",
    "Equilibrium",
    "Mode",
    "StabilityAnalysis",
    "analyze",
    "analyze_delay",
    "analyze_equilibrium",
    "analyze_run",
    "delay_margin",
    "equilibrium",
    "lag_margin",
    "pose_grid",
    "resolve_pose",
    "simulated_delay_margin",
    "simulated_lag_margin",
]
