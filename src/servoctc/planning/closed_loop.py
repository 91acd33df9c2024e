r"""The closed-loop check of a plan: the planned motion run with the paper's controller.

**The scenario of the check** (:func:`checked_scenario`) is the scenario the plan writes
(:func:`~servoctc.planning.plan.planned_spec`: the plan's ``p(t)`` as its reference, the
move starting at the scenario's ``t_start`` and held for the scenario's time after it,
the same ``t_final`` and phases), solved by **the paper's controller**: Newton with the
scenario's ``[newton]`` options (``tol``, ``max_iter``) and no bounds. The scenario's own
bounded solver would clip the inputs at the limits and the check would say nothing. The
rest is the scenario's: gains, plant, initial state (the paper's 3-cm start offset), real
loop. The forward method runs it, with no limit check of its own (the check is here).

**The check** (:func:`closed_loop_check`): per limit of ``[input_limits]`` (the planned
limits whose source is ``"input_limits"``; not the smoothstep's peaks, which bound an
input without a limit), the closed loop's extreme input over the whole run and its
**excess**: how far (N) it goes beyond the limit widened by ``tol``. The check holds
where every excess is ``<= 0`` (issue 28: every cable ``>= T_min - 0.5 N``, every fan
within its thrust, to the same ``tol``) and the run succeeds. It also records the
lowest cable tensions, the largest magnitudes of the other inputs (fans, drives) and
the largest servo errors after the move starts (m or rad, per output).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.errors import ConvergenceError, SimulationError
from ..scenario.registry import build_profile
from ..solvers import Newton
from ..trajectories import Reference

if TYPE_CHECKING:
    from ..scenario.scenario import Scenario
    from ..simulation.result import SimulationResult

__all__ = ["CHECK_TOL", "ClosedLoopCheck", "Schedule", "checked_scenario", "closed_loop_check"]

#: the closed loop may pass a limit by this much (N): issue 28's T_min - 0.5 N
CHECK_TOL = 0.5


@dataclass(frozen=True)
class Schedule:
    """Where a plan's move sits in the scenario it writes: the move on ``[t_start,
    t_end]`` (s), the end held until ``t_final`` (a whole number of steps ``h`` after the
    scenario's hold), phases at the start and end of the move."""

    t_start: float
    t_end: float
    t_final: float

    @classmethod
    def of(cls, t_start: float, move_time: float, hold: float, h: float) -> Schedule:
        steps = math.ceil((t_start + move_time + hold) / h - 1e-9)
        return cls(float(t_start), round(t_start + move_time, 9), round(steps * h, 12))

    @property
    def phases(self) -> list[float]:
        return sorted({0.0, self.t_start, self.t_end})

    @property
    def phase_times(self) -> list[float]:
        return sorted({self.t_start, self.t_end})


def checked_scenario(
    scenario: Scenario, trajectory: dict[str, Any], schedule: Schedule
) -> Scenario:
    """The scenario of the check (module docstring): ``trajectory`` the plan's profiles
    (:meth:`PlanResult.trajectory <servoctc.planning.plan.PlanResult.trajectory>` at
    ``schedule.t_start``)."""
    reference = Reference({name: build_profile(entry) for name, entry in trajectory.items()})
    newton = Newton(**scenario.solver.record()["newton"])
    return scenario.replace(
        name=f"{scenario.name}_plan_check",
        reference=reference,
        t_final=schedule.t_final,
        phases=tuple(schedule.phases),
        solver=newton,
        limits=None,
        inversion="forward",
    )


@dataclass(frozen=True, eq=False)
class ClosedLoopCheck:
    """The closed-loop check of a plan (module docstring)."""

    status: str  #: the run's status ("success" or "failed")
    message: str
    tol: float  #: N
    #: per input and side of an [input_limits] limit: ``limit``, the closed loop's
    #: ``extreme``, its ``excess`` beyond the limit widened by ``tol`` (N) and its time ``t``
    limits: dict[str, dict[str, dict[str, float]]]
    min_cable_tension: dict[str, float]  #: N, over the whole run
    max_abs_input: dict[str, float]  #: the other inputs (fans, drives), N
    servo_error_max: dict[str, float]  #: after the move starts, per output (m or rad)
    wall_time_s: float
    result: SimulationResult | None = field(default=None, repr=False)

    @property
    def worst_excess(self) -> float:
        """The largest excess (N; ``-inf`` without limits)."""
        return max(
            (s["excess"] for sides in self.limits.values() for s in sides.values()),
            default=-math.inf,
        )

    @property
    def passed(self) -> bool:
        return self.status == "success" and self.worst_excess <= 0.0

    def excess(self, inputs: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """The excesses as arrays (lower side, upper side) in the order of ``inputs``, 0
        where there is no limit or no excess."""
        lo, hi = np.zeros(len(inputs)), np.zeros(len(inputs))
        for k, name in enumerate(inputs):
            sides = self.limits.get(name, {})
            for side, arr in (("lower", lo), ("upper", hi)):
                if side in sides:
                    arr[k] = max(sides[side]["excess"], 0.0)
        return lo, hi

    def to_dict(self) -> dict[str, Any]:
        return {
            "passed": self.passed,
            "status": self.status,
            "message": self.message,
            "tol_N": self.tol,
            "worst_excess_N": self.worst_excess if self.limits else None,
            "limits": self.limits,
            "min_cable_tension": self.min_cable_tension,
            "max_abs_input": self.max_abs_input,
            "servo_error_max": self.servo_error_max,
            "wall_time_s": self.wall_time_s,
        }


def closed_loop_check(
    scenario: Scenario,
    trajectory: dict[str, Any],
    schedule: Schedule,
    lower: np.ndarray,
    upper: np.ndarray,
    source: dict[str, dict[str, str]],
    *,
    tol: float = CHECK_TOL,
) -> ClosedLoopCheck:
    """Run :func:`checked_scenario` and check it against ``lower``/``upper`` (N, model
    input order) where ``source`` names the limit ``"input_limits"`` (module
    docstring). A run that fails is checked on its rows so far (``status "failed"``)."""
    sc = checked_scenario(scenario, trajectory, schedule)
    try:
        res = sc.run()
    except (ConvergenceError, SimulationError) as exc:  # its rows so far, status "failed"
        if getattr(exc, "result", None) is None:
            raise
        res = exc.result
    md = sc.model
    t, u = res.t, res.u
    rows = t.size > 0
    limits: dict[str, dict[str, dict[str, float]]] = {}
    for k, name in enumerate(md.input_names):
        for side, bound in (("lower", lower[k]), ("upper", upper[k])):
            if source[name][side] != "input_limits" or not rows:
                continue
            i = int(np.argmin(u[:, k]) if side == "lower" else np.argmax(u[:, k]))
            x = float(u[i, k])
            excess = (bound - tol) - x if side == "lower" else x - (bound + tol)
            limits.setdefault(name, {})[side] = {
                "limit": float(bound),
                "extreme": x,
                "excess": float(excess),
                "t": float(t[i]),
            }
    nan = float("nan")
    cables = md.unilateral_inputs
    after = t > schedule.t_start + 1e-9
    servo = {
        name: float(np.max(np.abs(res.phis[after, k]))) if np.any(after) else nan
        for k, name in enumerate(md.output_names)
    }
    return ClosedLoopCheck(
        status=str(res.status),
        message=str(res.message or ""),
        tol=float(tol),
        limits=limits,
        min_cable_tension={
            c: float(np.min(u[:, md.input_names.index(c)])) if rows else nan for c in cables
        },
        max_abs_input={
            name: float(np.max(np.abs(u[:, k]))) if rows else nan
            for k, name in enumerate(md.input_names)
            if name not in cables
        },
        servo_error_max=servo,
        wall_time_s=float(res.wall_time_s),
        result=res,
    )
