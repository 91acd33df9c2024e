"""Motions the robot can make: the fastest feasible rest-to-rest move (:func:`plan`, a
direct transcription of the servo-constraint DAE solved by IPOPT) and the static
workspace (:func:`workspace`). See docs/planning.md.

Sits above :mod:`servoctc.inversion` (it reuses the horizon's rows of eq. (8) and the
stable inverse for its warm start) and below the output layer; computation only.
"""

from .plan import ACTIVE_TOL, PlanOptions, PlanResult, plan, planned_spec
from .task import MoveTask, SmoothstepFit, move_task, smoothstep_reference, smoothstep_time
from .transcription import PATHS, Transcription, TranscriptionResult
from .workspace import WorkspaceResult, workspace

__all__ = [
    "ACTIVE_TOL",
    "PATHS",
    "MoveTask",
    "PlanOptions",
    "PlanResult",
    "SmoothstepFit",
    "Transcription",
    "TranscriptionResult",
    "WorkspaceResult",
    "move_task",
    "plan",
    "planned_spec",
    "smoothstep_reference",
    "smoothstep_time",
    "workspace",
]
