"""Per-case summary metrics of a sweep (one flat row per case).

Columns (``<o>`` an output, ``<u>`` an input, ``<c>`` a cable input)::

    servo_error_max.<o>     max_t |g_o(q) - p_o(t)|  (output units, m)
    servo_error_final.<o>   |g_o(q) - p_o(t)| at t_final
    servo_error_max         max over outputs of servo_error_max.<o>
    servo_error_final       max over outputs of servo_error_final.<o>
    settled.<o>, settled    see below; ``settled`` = every output settled
    settling_time.<o>       s, NaN if not settled; ``settling_time`` the latest
    max_constraint_violation_m   max_t max_k | |r_i - r_j| - L_k |, m
    min_tension.<c>, min_cable_tension   min_t of the cable tensions u_c, N
                            (cables: actuators of type Cable; negative = the cable
                            would have to push)
    peak_input.<u>          max_t |u_u|, N
    newton_iterations_total, newton_iterations_max, steps
    wall_time_s, cpu_time_s the simulation's wall-clock and CPU time (the runner
                            adds cpu_time_s; both vary from run to run)

Settling: output ``o`` has settled at ``T`` when ``|e_o(t)| <= settle_tol`` for
every sample ``t >= T`` up to ``t_final``, and ``settled.<o>`` is true when the
earliest such ``T`` leaves at least ``settle_hold`` seconds before ``t_final``.
``settling_time.<o>`` is that earliest ``T`` (``0`` if the error never left the
band). A failed case has NaN metrics and ``settled = False``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..model.model import Model
    from ..simulation.result import SimulationResult

__all__ = ["case_metrics", "metric_columns"]


def cable_inputs(model: Model) -> tuple[str, ...]:
    """Names of the inputs that are cable tensions."""
    from ..elements import Cable

    return tuple(a.name for a in model.actuators if isinstance(a, Cable))


def metric_columns(model: Model) -> list[str]:
    """The metric columns of every case of a sweep on ``model`` (in order)."""
    outs, ins, cables = model.output_names, model.input_names, cable_inputs(model)
    cols = [f"servo_error_max.{o}" for o in outs] + [f"servo_error_final.{o}" for o in outs]
    cols += ["servo_error_max", "servo_error_final"]
    cols += [f"settled.{o}" for o in outs] + ["settled"]
    cols += [f"settling_time.{o}" for o in outs] + ["settling_time"]
    cols += ["max_constraint_violation_m"]
    cols += [f"min_tension.{c}" for c in cables] + ["min_cable_tension"]
    cols += [f"peak_input.{u}" for u in ins]
    cols += ["newton_iterations_total", "newton_iterations_max", "steps", "wall_time_s"]
    cols += ["cpu_time_s"]
    return cols


def failed_metrics(model: Model) -> dict[str, Any]:
    """The metrics row of a case without a result: NaN, not settled."""
    return {c: (False if c.startswith("settled") else math.nan) for c in metric_columns(model)}


def settling(t: np.ndarray, err: np.ndarray, tol: float, hold: float) -> tuple[bool, float]:
    """``(settled, settling_time)`` of one error signal (see the module docstring)."""
    outside = np.flatnonzero(np.abs(err) > tol)
    if outside.size == 0:
        T = float(t[0])
    elif outside[-1] + 1 < t.size:
        T = float(t[outside[-1] + 1])
    else:
        return False, math.nan
    if float(t[-1]) - T < hold - 1e-12:
        return False, math.nan
    return True, T


def case_metrics(
    result: SimulationResult, model: Model, *, settle_tol: float, settle_hold: float
) -> dict[str, Any]:
    """The metrics row of one successful run (columns of :func:`metric_columns`)."""
    t, e = result.t, result.phis
    row: dict[str, Any] = {}
    outs = result.outputs
    emax = np.max(np.abs(e), axis=0)
    efin = np.abs(e[-1])
    for k, o in enumerate(outs):
        row[f"servo_error_max.{o}"] = float(emax[k])
    for k, o in enumerate(outs):
        row[f"servo_error_final.{o}"] = float(efin[k])
    row["servo_error_max"] = float(emax.max())
    row["servo_error_final"] = float(efin.max())
    settle = [settling(t, e[:, k], settle_tol, settle_hold) for k in range(len(outs))]
    for (ok, _), o in zip(settle, outs, strict=True):
        row[f"settled.{o}"] = bool(ok)
    row["settled"] = all(ok for ok, _ in settle)
    for (_, T), o in zip(settle, outs, strict=True):
        row[f"settling_time.{o}"] = T
    row["settling_time"] = max(T for _, T in settle) if row["settled"] else math.nan
    dist = result.distance_error
    row["max_constraint_violation_m"] = float(np.max(np.abs(dist))) if dist.size else 0.0
    cables = cable_inputs(model)
    idx = {u: k for k, u in enumerate(result.inputs)}
    mins = [float(np.min(result.u[:, idx[c]])) for c in cables]
    for c, v in zip(cables, mins, strict=True):
        row[f"min_tension.{c}"] = v
    row["min_cable_tension"] = min(mins) if mins else math.nan
    for k, u in enumerate(result.inputs):
        row[f"peak_input.{u}"] = float(np.max(np.abs(result.u[:, k])))
    row["newton_iterations_total"] = int(result.newton_iters.sum())
    row["newton_iterations_max"] = int(result.newton_iters.max())
    row["steps"] = len(result) - 1
    row["wall_time_s"] = float(result.wall_time_s)
    return row
