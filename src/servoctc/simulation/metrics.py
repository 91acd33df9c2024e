"""Metrics of a :class:`~servoctc.simulation.result.SimulationResult`: the one place they
are computed, for single runs, sweeps and run comparisons.

* :func:`summarize` -- the nested summary of a run (``result.summary()``, the
  ``"summary"`` of ``result.json``);
* :func:`case_metrics` -- the flat metrics row of a run (the metric columns of a
  sweep's store, :func:`metric_columns`; :func:`failed_metrics` for a case without a
  result), and :func:`comparison_row`, the row of
  :func:`servoctc.analysis.tuning.compare_runs` derived from it;
* :func:`settling` / :func:`settling_time` -- the settling rule;
* :func:`intervals` -- runs of ``True`` of a per-row mask as time intervals, and
  :func:`push_intervals`, where a cable's tension is negative.

Flat row columns (``<o>`` an output, ``<u>`` an input, ``<c>`` a unilateral input,
i.e. a cable)::

    servo_error_max.<o>     max_t |g_o(q) - p_o(t)|  (output units, m)
    servo_error_final.<o>   |g_o(q) - p_o(t)| at t_final
    servo_error_max         max over outputs of servo_error_max.<o>
    servo_error_final       max over outputs of servo_error_final.<o>
    settled.<o>, settled    see below; ``settled`` = every output settled
    settling_time.<o>       s, NaN if not settled; ``settling_time`` the latest
    max_constraint_violation_m   max_t max_k |v_k(q)|, m: v_k the geometric violations
                            the constraint elements define (distance errors, a
                            spatial body's edges and unit vector; summarize())
    min_tension.<c>, min_cable_tension   min_t of the cable tensions u_c, N
                            (negative = the cable would have to push)
    pushing_cables          how many cables would have to push at some row
    peak_input.<u>          max_t |u_u|, N
    newton_iterations_total, newton_iterations_max, steps
    wall_time_s, cpu_time_s the simulation's wall-clock and CPU time (a sweep's
                            runner adds cpu_time_s; both vary from run to run)

Settling: an error signal has settled at ``T`` when ``|e(t)| <= tol`` for every
sample ``t >= T`` up to ``t_final``, and it counts as settled when the earliest such
``T`` leaves at least ``hold`` seconds before ``t_final``. The settling time is that
earliest ``T`` (``t_0`` if the error never left the band), NaN if not settled.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..model.model import Model
    from .result import SimulationResult

__all__ = [
    "bound_activity",
    "case_metrics",
    "chunk_metrics",
    "comparison_row",
    "display_unit",
    "failed_metrics",
    "force_text",
    "intervals",
    "metric_columns",
    "metric_display",
    "metric_unit",
    "output_units",
    "phase_intervals",
    "push_intervals",
    "push_warning",
    "settling",
    "settling_time",
    "span_text",
    "summarize",
    "worst_constraint",
]

#: slack of the phase boundaries and of the settling hold (s), against round-off of t_i = i h
TIME_EPS = 1e-12


def phase_intervals(t_final: float, phases: tuple[float, ...]) -> list[tuple[float, float]]:
    """Half-open phases ``(a, b]`` from boundaries: ``(0, 2, 4)`` and ``t_final = 6``
    give ``[(0, 2), (2, 4), (4, 6)]``."""
    bounds = [float(b) for b in phases if b < t_final] + [float(t_final)]
    return list(itertools.pairwise(bounds))


def intervals(t: Any, mask: Any, h: float | None = None) -> list[list[float]]:
    """Runs of ``True`` in ``mask`` as ``[t_first, t_last + h]`` (``h`` default the
    spacing of ``t``; the end is clipped to ``t[-1]``). With the row convention (the
    input of row ``i`` is held on ``[t_i, t_i + h]``) these are the times a per-row
    condition of the inputs holds."""
    t, mask = np.asarray(t, float), np.asarray(mask, bool)
    if not mask.any():
        return []
    if h is None:
        h = float(t[1] - t[0]) if t.size > 1 else 0.0
    d = np.diff(np.r_[0, mask.astype(int), 0])
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    return [[float(t[a]), float(min(t[b] + h, t[-1]))] for a, b in zip(starts, ends, strict=True)]


def settling(t: Any, err: Any, tol: float, hold: float = 0.0) -> tuple[bool, float]:
    """``(settled, settling_time)`` of an error signal (see the module docstring):
    ``err`` one value per row of ``t``, or rows x signals (then the largest ``|e|``
    of each row counts)."""
    t, e = np.asarray(t, float), np.abs(np.asarray(err, float))
    if e.ndim > 1:
        e = e.max(axis=1)
    outside = np.flatnonzero(e > tol)
    if outside.size == 0:
        T = float(t[0])
    elif outside[-1] + 1 < t.size:
        T = float(t[outside[-1] + 1])
    else:
        return False, math.nan
    if float(t[-1]) - T < hold - TIME_EPS:
        return False, math.nan
    return True, T


def settling_time(result: SimulationResult, tol: float = 2e-3, hold: float = 0.0) -> float:
    """The earliest row time after which every servo error stays within ``tol`` (output
    units, m for the ACROBOTER) to the end of the run, with at least ``hold`` seconds
    left; ``nan`` if the last row is outside (:func:`settling` of all outputs)."""
    return settling(result.t, result.phis, tol, hold)[1]


def _key(a: float, b: float) -> str:
    return f"({a:g},{b:g}]"


def _reduce(fn: Any, a: np.ndarray) -> float:
    """``fn`` over ``a``, NaN for an empty array (a failed run may have no rows)."""
    return float(fn(a)) if a.size else float("nan")


def _final_errors(result: SimulationResult) -> dict[str, float]:
    """The signed servo error of each output at the last row (NaN without rows)."""
    t = result.t
    return {
        name: float(result.phis[-1, k]) if t.size else float("nan")
        for k, name in enumerate(result.outputs)
    }


def push_intervals(result: SimulationResult) -> dict[str, list[list[float]]]:
    """Per cable (unilateral input), the intervals ``[a, b]`` (s) where its computed
    tension is negative: the cable would have to push (:func:`intervals`)."""
    h = result.h if len(result) > 1 else None
    return {
        c: intervals(result.t, result.u[:, result.inputs.index(c)] < 0, h)
        for c in result.unilateral_inputs
    }


#: a bound counts as active in a row when ``|u - bound| <= ACTIVE_TOL (1 + |bound|)`` (N)
ACTIVE_TOL = 1e-8


def bound_activity(
    t: Any,
    U: Any,
    soft_error: Any,
    spec: Mapping[str, Any],
    inputs: tuple[str, ...],
    h: float | None = None,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Per row, which input bounds of a bounded step solver are active, and where its soft
    servo-constraints are released.

    ``spec`` is the solver's record (``{"lower": {input: N}, "upper": {...}, "soft":
    [output, ...], "release_tol": x}``; :meth:`servoctc.solvers.Bounded.report_spec`),
    ``soft_error`` the desired servo errors ``g(q^d_i) - p(t_i)`` of the soft outputs
    (rows x soft). Returns the rows x bounded-inputs array (``-1`` at the lower bound,
    ``+1`` at the upper, ``0`` between; inputs in ``spec["inputs"]`` order) and the
    record ``{"inputs", "soft", "release_tol", "bounds", "active": {input: {"lower" |
    "upper": {"steps", "intervals"}}}, "released": {output: {"steps", "max_abs",
    "t_max", "intervals"}}}``."""
    t, U = np.asarray(t, float), np.asarray(U, float)
    E = np.asarray(soft_error, float)
    lower, upper = dict(spec.get("lower", {})), dict(spec.get("upper", {}))
    names = [nm for nm in inputs if nm in lower or nm in upper]
    act = np.zeros((t.size, len(names)), dtype=np.int8)
    active: dict[str, Any] = {}
    for j, nm in enumerate(names):
        u = U[:, inputs.index(nm)]
        rec = {}
        for side, sign, b in (("lower", -1, lower.get(nm)), ("upper", 1, upper.get(nm))):
            if b is None:
                continue
            mask = np.abs(u - b) <= ACTIVE_TOL * (1 + abs(b))
            act[mask, j] = sign
            if mask.any():
                rec[side] = {"steps": int(mask.sum()), "intervals": intervals(t, mask, h)}
        if rec:
            active[nm] = rec
    tol = float(spec.get("release_tol", 0.0))
    released: dict[str, Any] = {}
    for j, nm in enumerate(spec.get("soft", [])):
        e = np.abs(E[:, j])
        mask = e > tol
        if mask.any():
            k = int(np.argmax(e))
            released[nm] = {
                "steps": int(mask.sum()),
                "max_abs": float(e[k]),
                "t_max": float(t[k]),
                "intervals": intervals(t, mask, h),
            }
    record = {
        "inputs": names,
        "soft": list(spec.get("soft", [])),
        "release_tol": tol,
        "bounds": {nm: [lower.get(nm), upper.get(nm)] for nm in names},
        "active": active,
        "released": released,
    }
    return act, record


def summarize(result: SimulationResult, phases: tuple[float, ...] | None = None) -> dict[str, Any]:
    """Summary of a run.

    Returns a dict with

    * ``max_constraint_violation_m`` -- the largest geometric violation in metres at the
      measured states, over every quantity the constraint elements define
      (:meth:`~servoctc.elements.base.ConstraintElement.violation_m`: a distance error
      ``| |r_i - r_j| - L |``, a spatial body's edge lengths and unit vector; the columns
      of ``result.distance_error``); 0 for a model without constraints;
    * ``worst_constraint`` -- the label of that quantity (e.g. ``"SU.length"``,
      ``"SU.rigid |A3-A2|"``), ``None`` without constraints or rows;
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
      :func:`push_intervals`).

    ``phases`` are the phase boundaries; default ``result.info.phases`` (set by a
    :class:`~servoctc.scenario.Scenario`), else ``(0,)``: one phase ``(0, t_final]``.
    Values are NaN where a (failed) result has no rows.
    """
    if phases is None:
        phases = (0.0,) if result.info.phases is None else result.info.phases
    t = result.t
    t_final = float(t[-1]) if t.size else 0.0
    spans = phase_intervals(t_final, tuple(phases)) if t.size else []
    servo: dict[str, dict[str, float]] = {}
    for k, name in enumerate(result.outputs):
        e = np.abs(result.phis[:, k])
        row = {}
        for a, b in spans:
            sel = (t > a + TIME_EPS) & (t <= b + TIME_EPS)
            row[_key(a, b)] = _reduce(np.max, e[sel])
        row["all"] = _reduce(np.max, e)
        servo[name] = row
    hist = Counter(int(i) for i in result.newton_iters)
    cables = result.unilateral_inputs
    return {
        "status": result.status,
        "steps": max(int(t.size) - 1, 0),
        # a model without such constraints cannot violate them: 0, not NaN
        "max_constraint_violation_m": _reduce(np.max, np.abs(result.distance_error))
        if result.distance_error.shape[1] or not t.size
        else 0.0,
        "worst_constraint": worst_constraint(result.distance_error, result.distance_constraints),
        "max_constraint_residual": _reduce(np.max, np.abs(result.phi))
        if result.phi.shape[1] or not t.size
        else 0.0,
        "servo_error_max": servo,
        "servo_error_final": _final_errors(result),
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
        "min_cable_tension": {
            c: _reduce(np.min, result.u[:, result.inputs.index(c)]) for c in cables
        },
        "cable_push_intervals": push_intervals(result),
        **({} if result.info.bounded is None else {"bounded": _bounded_summary(result)}),
    }


def worst_constraint(distance_error: Any, labels: Sequence[str]) -> str | None:
    """The label of the column of ``distance_error`` (rows x quantities, m) with the
    largest ``|value|``: where the geometric constraints are violated most. ``None``
    without columns, rows or a finite value; the first such column on a tie."""
    e = np.abs(np.asarray(distance_error, float))
    if e.ndim != 2 or not e.size or not np.isfinite(e).any():
        return None
    col = np.where(np.isfinite(e), e, -np.inf).max(axis=0)
    return str(labels[int(np.argmax(col))])


def _bounded_summary(result: SimulationResult) -> dict[str, Any]:
    """The bounded solver's active bounds and released soft servo-constraints."""
    rec = result.info.bounded or {}
    return {
        "active_bounds": rec.get("active", {}),
        "released_soft_constraints": rec.get("released", {}),
        "release_tol": rec.get("release_tol"),
    }


# -- the flat metrics row ----------------------------------------------------------------


def metric_columns(model: Model) -> list[str]:
    """The columns of :func:`case_metrics` for runs of ``model`` (in order)."""
    outs, ins, cables = model.output_names, model.input_names, model.unilateral_inputs
    return _columns(outs, ins, cables)


def _columns(outs: Sequence[str], ins: Sequence[str], cables: Sequence[str]) -> list[str]:
    cols = [f"servo_error_max.{o}" for o in outs] + [f"servo_error_final.{o}" for o in outs]
    cols += ["servo_error_max", "servo_error_final"]
    cols += [f"settled.{o}" for o in outs] + ["settled"]
    cols += [f"settling_time.{o}" for o in outs] + ["settling_time"]
    cols += ["max_constraint_violation_m"]
    cols += [f"min_tension.{c}" for c in cables] + ["min_cable_tension", "pushing_cables"]
    cols += [f"peak_input.{u}" for u in ins]
    cols += ["newton_iterations_total", "newton_iterations_max", "steps", "wall_time_s"]
    cols += ["cpu_time_s"]
    return cols


def failed_metrics(model: Model) -> dict[str, Any]:
    """The metrics row of a case without a result: NaN, not settled."""
    return {c: (False if c.startswith("settled") else math.nan) for c in metric_columns(model)}


def case_metrics(
    result: SimulationResult,
    model: Model | None = None,
    *,
    settle_tol: float,
    settle_hold: float = 0.0,
) -> dict[str, Any]:
    """The flat metrics row of a run with rows (the columns of :func:`metric_columns`
    but ``cpu_time_s``, which the sweep's runner measures). The cables are ``model``'s
    unilateral inputs (default the result's); settling as in :func:`settling`
    with ``tol = settle_tol`` and ``hold = settle_hold`` (s)."""
    cables = result.unilateral_inputs if model is None else model.unilateral_inputs
    col = _metrics_of_runs(
        result.t,
        result.phis[None],
        result.distance_error[None],
        result.u[None],
        result.newton_iters[None],
        (result.outputs, result.inputs, cables),
        settle_tol,
        settle_hold,
    )
    row: dict[str, Any] = {name: v[0].item() for name, v in col.items()}
    row["wall_time_s"] = float(result.wall_time_s)
    return row


def chunk_metrics(
    t: Any,
    phis: Any,
    distance_error: Any,
    u: Any,
    newton_iters: Any,
    model: Model,
    *,
    settle_tol: float,
    settle_hold: float = 0.0,
) -> dict[str, np.ndarray]:
    """:func:`case_metrics` of many runs of ``model`` at once, vectorised over the runs:
    the column of each metric (one entry per run) for the runs' arrays stacked along a
    first axis -- ``phis`` (runs x rows x outputs), ``distance_error`` (runs x rows x
    distance constraints), ``u`` (runs x rows x inputs), ``newton_iters`` (runs x rows),
    on the common times ``t`` (rows). Every run must have all its rows (a finished
    run); ``wall_time_s`` and ``cpu_time_s`` are left to the caller.

    Entry ``k`` of each column equals what :func:`case_metrics` gives for run ``k``
    (bit for bit: maxima, minima and integer sums do not depend on the order of the
    reduction)."""
    names = (model.output_names, model.input_names, model.unilateral_inputs)
    return _metrics_of_runs(
        t, phis, distance_error, u, newton_iters, names, settle_tol, settle_hold
    )


# -- display units: one table for the run summary, the sweep summary and sweep figures ---

#: how a value in an SI unit is shown: (label, scale from SI, number format) -- lengths in
#: mm, angles in mrad, dimensionless values (a tilt, a component of a unit vector) as they
#: are; any other unit (N, s) as it is. The run summary's table, the sweep summary and the
#: sweep-report figures all show values in these units.
DISPLAY_UNITS: dict[str, tuple[str, float, str]] = {
    "m": ("mm", 1e3, ".3f"),
    "rad": ("mrad", 1e3, ".3f"),
    "1": ("1", 1.0, ".3e"),
}


def display_unit(unit: str) -> tuple[str, float, str]:
    """``(label, scale, format)`` of a value in the SI ``unit`` (:data:`DISPLAY_UNITS`;
    another unit is shown as it is, ``""`` as ``"1"``)."""
    return DISPLAY_UNITS.get(unit, (unit or "1", 1.0, ".4g"))


def metric_unit(column: str, output_units: Mapping[str, str] | None = None) -> str:
    """The SI unit of a flat metric column (the module docstring's table): a servo error
    of output ``o`` in ``o``'s unit (``output_units``, e.g. from the model description;
    default m), the largest over the outputs in their common unit (``"output units"``
    where they differ), ``max_constraint_violation_m`` in m, tensions and peak inputs in
    N, times in s, counts and flags ``""``."""
    units = dict(output_units or {})
    name, _, output = column.partition(".")
    if name in ("servo_error_max", "servo_error_final"):
        if output:
            return units.get(output, "m")
        common = set(units.values()) or {"m"}
        return common.pop() if len(common) == 1 else "output units"
    if name == "max_constraint_violation_m":
        return "m"
    if name in ("min_tension", "min_cable_tension", "peak_input"):
        return "N"
    if name in ("settling_time", "wall_time_s", "cpu_time_s", "failed_at_s"):
        return "s"
    return ""


def metric_display(column: str, output_units: Mapping[str, str] | None = None) -> tuple[str, float]:
    """``(label, scale)`` of a metric column as shown: the column's name without a
    ``_m``/``_s`` unit suffix and its display unit, e.g. ``("max_constraint_violation
    (mm)", 1e3)``, ``("newton_iterations_max", 1.0)`` (:func:`metric_unit`,
    :func:`display_unit`)."""
    unit = metric_unit(column, output_units)
    if not unit:
        return column, 1.0
    label, scale, _ = display_unit(unit)
    name = column.removesuffix("_m") if unit == "m" else column
    name = name.removesuffix("_s") if unit == "s" else name
    return f"{name} ({label})", scale


def output_units(model_description: Mapping[str, Any] | None) -> dict[str, str]:
    """Each output's SI unit from a model description (``Model.describe()``, the
    ``model`` of a result's record): ``{output: unit}`` (m where none is given)."""
    outs = (model_description or {}).get("outputs", [])
    return {str(o.get("name")): str(o.get("unit", "m")) for o in outs if isinstance(o, Mapping)}


def _metrics_of_runs(
    t: Any,
    phis: Any,
    distance_error: Any,
    u: Any,
    newton_iters: Any,
    names: tuple[Sequence[str], Sequence[str], Sequence[str]],
    settle_tol: float,
    settle_hold: float,
) -> dict[str, np.ndarray]:
    """The metric columns of runs stacked along a first axis (:func:`chunk_metrics`;
    :func:`case_metrics` is its one-run case); ``names`` = (outputs, inputs, cables)."""
    t = np.asarray(t, float)
    e = np.asarray(phis, float)
    dist, U = np.asarray(distance_error, float), np.asarray(u, float)
    iters = np.asarray(newton_iters)
    K, rows, _ = e.shape
    outs, ins, cables = names
    col: dict[str, np.ndarray] = {}
    ae = np.abs(e)
    emax, efin = ae.max(axis=1), ae[:, -1, :]
    for k, o in enumerate(outs):
        col[f"servo_error_max.{o}"] = emax[:, k]
    for k, o in enumerate(outs):
        col[f"servo_error_final.{o}"] = efin[:, k]
    col["servo_error_max"] = emax.max(axis=1)
    col["servo_error_final"] = efin.max(axis=1)
    # settling (see settling()): the row after the last one outside the band
    outside = ae > settle_tol
    anyout = outside.any(axis=1)
    last = rows - 1 - np.argmax(outside[:, ::-1, :], axis=1)
    first_in = np.where(anyout, last + 1, 0)
    inside = first_in < rows
    T = t[np.minimum(first_in, rows - 1)]
    ok = inside & ~(float(t[-1]) - T < settle_hold - TIME_EPS)
    Ts = np.where(ok, T, math.nan)
    for k, o in enumerate(outs):
        col[f"settled.{o}"] = ok[:, k]
    every = ok.all(axis=1)
    col["settled"] = every
    for k, o in enumerate(outs):
        col[f"settling_time.{o}"] = Ts[:, k]
    col["settling_time"] = (
        np.where(every, Ts.max(axis=1), math.nan) if len(outs) else np.full(K, math.nan)
    )
    col["max_constraint_violation_m"] = (
        np.abs(dist).reshape(K, -1).max(axis=1) if dist.size else np.zeros(K)
    )
    idx = {nm: k for k, nm in enumerate(ins)}
    mins = [U[:, :, idx[c]].min(axis=1) for c in cables]
    for c, v in zip(cables, mins, strict=True):
        col[f"min_tension.{c}"] = v
    col["min_cable_tension"] = np.min(mins, axis=0) if mins else np.full(K, math.nan)
    # the cables that would have to push (negative tension) at some row, as in
    # push_intervals: a fact that changes what a case means
    col["pushing_cables"] = (
        np.sum([v < 0 for v in mins], axis=0).astype(np.int64) if mins else np.zeros(K, np.int64)
    )
    peak = np.abs(U).max(axis=1)
    for k, nm in enumerate(ins):
        col[f"peak_input.{nm}"] = peak[:, k]
    col["newton_iterations_total"] = iters.astype(np.int64).sum(axis=1)
    col["newton_iterations_max"] = iters.max(axis=1)
    col["steps"] = np.full(K, rows - 1)
    return col


def comparison_row(
    result: SimulationResult,
    *,
    settle_tol: float = 2e-3,
    window: tuple[float, float] | None = None,
) -> dict[str, float]:
    """The row of a comparison of runs (:func:`servoctc.analysis.tuning.compare_runs`),
    from :func:`case_metrics`: per output ``err_max_<o>`` (= ``servo_error_max.<o>``)
    and ``err_final_<o>`` (the *signed* final error, as in :func:`summarize`),
    ``settling_time_s`` (:func:`settling_time` with ``tol = settle_tol``, no hold),
    ``peak_<u>`` (= ``peak_input.<u>``), ``min_<c>`` (= ``min_tension.<c>``) and, with
    a ``window = (a, b)`` (s), the residual oscillation ``resid_<o>``: the largest
    ``|e_o|`` on ``a <= t <= b`` (NaN if no row is in it). SI units."""
    m = case_metrics(result, settle_tol=settle_tol)
    final = _final_errors(result)
    row: dict[str, float] = {}
    for o in result.outputs:
        row[f"err_max_{o}"] = m[f"servo_error_max.{o}"]
        row[f"err_final_{o}"] = final[o]
    row["settling_time_s"] = settling_time(result, settle_tol)
    for u in result.inputs:
        row[f"peak_{u}"] = m[f"peak_input.{u}"]
    for c in result.unilateral_inputs:
        row[f"min_{c}"] = m[f"min_tension.{c}"]
    if window is not None:
        sel = (result.t >= window[0]) & (result.t <= window[1])
        for k, o in enumerate(result.outputs):
            row[f"resid_{o}"] = float(np.abs(result.phis[sel, k]).max()) if sel.any() else np.nan
    return row


def force_text(x: float) -> str:
    """An input (N) to 0.01 N, as the summaries print it; round-off below it (a fan or a
    slack cable at its 0-N bound, -1e-12 N) prints as 0.00, not -0.00."""
    text = f"{x:.2f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def span_text(intervals: Any) -> str:
    """Intervals ``[[a, b], ...]`` (s) as ``[a, b], ...`` (``none`` when empty)."""
    return ", ".join(f"[{a:g}, {b:g}]" for a, b in intervals) or "none"


def push_warning(summary: dict) -> str:
    """One line on the cables that would have to push in a run (``summary`` of
    :meth:`~servoctc.SimulationResult.summary`): which, when, the worst tension and the
    remedy; empty when none does."""
    pushing = {c: iv for c, iv in summary.get("cable_push_intervals", {}).items() if iv}
    if not pushing:
        return ""
    worst = summary.get("min_cable_tension", {})
    parts = [
        f"{c} (t in {span_text(iv)} s, down to {force_text(worst.get(c, float('nan')))} N)"
        for c, iv in pushing.items()
    ]
    many = len(parts) > 1
    return (
        f"{'cables' if many else 'cable'} {', '.join(parts)} would have to push; a cable "
        "cannot, and the plant was given the computed tension: bound it with the bounded "
        'step solver (solver = "bounded" and [input_limits] min_tension; for the paper\'s '
        "task scenarios/paper_bounded.toml)"
    )
