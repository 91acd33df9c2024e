"""Summary metrics of a :class:`~servoctc.simulation.result.SimulationResult`."""

from __future__ import annotations

import itertools
from collections import Counter
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .result import SimulationResult

__all__ = ["phase_intervals", "summarize"]


def phase_intervals(t_final: float, phases: tuple[float, ...]) -> list[tuple[float, float]]:
    """Half-open phases ``(a, b]`` from boundaries: ``(0, 2, 4)`` and ``t_final = 6``
    give ``[(0, 2), (2, 4), (4, 6)]``."""
    bounds = [float(b) for b in phases if b < t_final] + [float(t_final)]
    return list(itertools.pairwise(bounds))


def _key(a: float, b: float) -> str:
    return f"({a:g},{b:g}]"


def _reduce(fn: Any, a: np.ndarray) -> float:
    """``fn`` over ``a``, NaN for an empty array (a failed run may have no rows)."""
    return float(fn(a)) if a.size else float("nan")


def summarize(result: SimulationResult, phases: tuple[float, ...] | None = None) -> dict[str, Any]:
    """Summary of a run.

    Returns a dict with

    * ``max_constraint_violation_m`` -- ``max_t max_k | |r_i - r_j| - L_k |`` over the
      distance constraints (m), at the measured states;
    * ``max_constraint_residual`` -- ``max_t |phi(q)|`` in the constraints' own units;
    * ``servo_error_max`` -- per servo-constraint, ``max |g_k(q) - p_k(t)|`` over each
      phase ``(a, b]`` (keys like ``"(0,2]"``; ``t = 0`` belongs to no phase) and over
      the whole run including ``t = 0`` (``"all"``);
    * ``servo_error_final`` -- per servo-constraint, the signed error at the last row;
    * ``newton_iterations`` -- histogram ``{iterations: steps}`` (keys are strings);
      ``newton_iterations_total`` and ``newton_iterations_max``;
    * ``min_input``, ``max_input`` -- per input;
    * ``step_time_s`` -- median and maximum controller solve time;
    * ``wall_time_s`` -- wall time of the simulation loop;
    * ``min_cable_tension`` -- per cable input, its minimum tension (N);
    * ``cable_push_intervals`` -- per cable, the intervals ``[a, b]`` (s) where the
      computed tension is negative (the cable would have to push; see
      :func:`servoctc.simulation.limits.intervals`).

    ``phases`` are the phase boundaries; default ``result.info["phases"]`` (set by a
    :class:`~servoctc.scenario.Scenario`), else ``(0,)``: one phase ``(0, t_final]``.
    Values are NaN where a (failed) result has no rows.
    """
    if phases is None:
        phases = tuple(result.info.get("phases", (0.0,)))
    t = result.t
    t_final = float(t[-1]) if t.size else 0.0
    intervals = phase_intervals(t_final, tuple(phases)) if t.size else []
    servo: dict[str, dict[str, float]] = {}
    for k, name in enumerate(result.outputs):
        e = np.abs(result.phis[:, k])
        row = {}
        for a, b in intervals:
            sel = (t > a + 1e-12) & (t <= b + 1e-12)
            row[_key(a, b)] = _reduce(np.max, e[sel])
        row["all"] = _reduce(np.max, e)
        servo[name] = row
    hist = Counter(int(i) for i in result.newton_iters)
    return {
        "status": result.status,
        "steps": max(int(t.size) - 1, 0),
        # a model without such constraints cannot violate them: 0, not NaN
        "max_constraint_violation_m": _reduce(np.max, np.abs(result.distance_error))
        if result.distance_error.shape[1] or not t.size
        else 0.0,
        "max_constraint_residual": _reduce(np.max, np.abs(result.phi))
        if result.phi.shape[1] or not t.size
        else 0.0,
        "servo_error_max": servo,
        "servo_error_final": {
            name: float(result.phis[-1, k]) if t.size else float("nan")
            for k, name in enumerate(result.outputs)
        },
        "newton_iterations": {str(k): v for k, v in sorted(hist.items())},
        "newton_iterations_total": int(result.newton_iters.sum()),
        "newton_iterations_max": int(result.newton_iters.max()) if t.size else 0,
        "min_input": {n: _reduce(np.min, result.u[:, k]) for k, n in enumerate(result.inputs)},
        "max_input": {n: _reduce(np.max, result.u[:, k]) for k, n in enumerate(result.inputs)},
        "step_time_s": {
            "median": _reduce(np.median, result.step_time_s),
            "max": _reduce(np.max, result.step_time_s),
        },
        "wall_time_s": float(result.wall_time_s),
        **_cable_metrics(result),
    }


def cable_inputs(result: SimulationResult) -> list[str]:
    """Names of the inputs that are cable tensions (from the recorded model description)."""
    acts = result.info.get("model", {}).get("actuators", [])
    return [a["name"] for a in acts if a.get("type") == "Cable" and a.get("name") in result.inputs]


def _cable_metrics(result: SimulationResult) -> dict[str, Any]:
    from .limits import intervals

    cab = cable_inputs(result)
    idx = [result.inputs.index(c) for c in cab]
    h = result.h if len(result) > 1 else None
    return {
        "min_cable_tension": {
            c: _reduce(np.min, result.u[:, k]) for c, k in zip(cab, idx, strict=True)
        },
        "cable_push_intervals": {
            c: intervals(result.t, result.u[:, k] < 0, h) for c, k in zip(cab, idx, strict=True)
        },
    }
