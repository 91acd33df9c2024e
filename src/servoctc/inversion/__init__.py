"""The inverse of a task over the whole horizon: the stable inverse of non-minimum-phase
tasks (pre- and post-actuation) from the same Backward-Euler residuals as the paper's
forward step, the optimal-control inverse for tasks unstable only in motion (the servo
rows relaxed to least squares), and the forward step itself for comparison; the
two-degree-of-freedom loop that runs the inverse as feedforward with a time-varying LQR
about it (:func:`track`). See docs/inversion.md.

Sits above the analysis layer (it splits the internal dynamics with
:mod:`servoctc.analysis.zero_dynamics`) and below the output layer; computation only.
"""

from .boundary import ModeSplit, mode_split
from .horizon import HorizonProblem, HorizonReport, horizon_block, solve_horizon
from .invert import METHODS, InversionOptions, invert
from .optimal import OptimalProblem, StepGrowth, optimal_block, step_growth
from .result import ACTUATION_THRESHOLD, JSON_KEYS, FeedforwardResult
from .tracking import TrackingGains, TrackingOptions, track, tracking_gains

__all__ = [
    "ACTUATION_THRESHOLD",
    "JSON_KEYS",
    "METHODS",
    "FeedforwardResult",
    "HorizonProblem",
    "HorizonReport",
    "InversionOptions",
    "ModeSplit",
    "OptimalProblem",
    "StepGrowth",
    "TrackingGains",
    "TrackingOptions",
    "horizon_block",
    "invert",
    "mode_split",
    "optimal_block",
    "solve_horizon",
    "step_growth",
    "track",
    "tracking_gains",
]
