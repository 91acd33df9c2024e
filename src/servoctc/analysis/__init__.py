"""Layer 8: stability analysis of the sampled closed loop, gain design and feasibility of
the ideal inputs.

Imports scenario and everything below; plotting only through ``.plot()`` delegates.
"""

from .stability import (
    ClosedLoopMap,
    Equilibrium,
    Mode,
    StabilityAnalysis,
    analyze,
    analyze_equilibrium,
    analyze_run,
    equilibrium,
    pose_grid,
    resolve_pose,
)

__all__ = [
    "ClosedLoopMap",
    "Equilibrium",
    "Mode",
    "StabilityAnalysis",
    "analyze",
    "analyze_equilibrium",
    "analyze_run",
    "equilibrium",
    "pose_grid",
    "resolve_pose",
]
