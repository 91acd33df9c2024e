r"""The move a plan is for, and the scaled smoothstep that first meets the limits.

**The move** (:func:`move_task`). By default each output goes from its trajectory's start
value ``p(0)`` to its final value ``p(t_final)`` (``start=``/``end=`` name others, by
output). Both ends are static equilibria (:func:`servoctc.analysis.stability.equilibrium`):
the rest pose of the start from the scenario's desired start ``qd0``, the rest pose of the
end by a continuation along the straight line between the two. The scenario's own move
window ``[t_start, t_end]`` (where its reference leaves ``p(0)`` and reaches
``p(t_final)``) places the plan in time: the planned move starts at ``t_start`` and the
written scenario holds the end for ``t_final - t_end`` after it.

**The limits** are the scenario's ``[input_limits]`` (:meth:`InputLimits.bounds
<servoctc.simulation.limits.InputLimits.bounds>`: cable tensions, fan thrusts, drive
forces); a model without them is planned with its cables' default ``>= 0`` only.

**The scaled smoothstep** (:func:`smoothstep_time`): every output moves as
``p_s + (p_e - p_s) S((t - t_0) / T)`` with the smoothstep ``S`` of ``order``
(:func:`servoctc.trajectories.smoothstep`, order 2: the quintic). Its inputs are the
inverse over the move and the hold after it (:func:`servoctc.inversion.invert`, at the
scenario's step ``h``), so that the swing it leaves behind is checked too. The shortest
``T`` whose inputs meet every limit at every step is found by bisection on ``T``
(doubling or halving from the scenario's own move time until the limits change sides,
then halving the bracket to a relative width of ``rtol``; the hold checked after the move
is at most :data:`CHECK_HOLD`). Both ends' static balances must meet the limits, or no
motion from rest to rest can (a ConfigError says which input).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.errors import ConfigError, ConvergenceError, ModelError
from ..analysis.stability import equilibrium
from ..equations import static_balance
from ..inversion import FeedforwardResult, invert
from ..trajectories import Reference, smoothstep

if TYPE_CHECKING:
    from ..model import Model
    from ..scenario.scenario import Scenario

__all__ = [
    "MoveTask",
    "Rest",
    "SmoothstepFit",
    "move_task",
    "smoothstep_reference",
    "smoothstep_time",
]

#: how far an input may be beyond its limit and still count as meeting it (N)
LIMIT_TOL = 1e-9
#: the bisection gives up beyond this multiple of the scenario's own move time
MAX_SCALE = 64
#: the steps of the continuation to the end's rest pose
CONTINUATION_STEPS = 8


@dataclass(frozen=True)
class Rest:
    """A static equilibrium: configuration ``q`` (m), inputs ``u`` (N), multipliers
    ``lam``."""

    q: np.ndarray
    u: np.ndarray
    lam: np.ndarray


@dataclass(frozen=True, eq=False)
class MoveTask:
    """A rest-to-rest move of a scenario's outputs (module docstring).

    Attributes
    ----------
    start, end : numpy.ndarray
        ``p`` at the two ends, in the model's output order.
    rest_start, rest_end : Rest
        The static equilibria there.
    lower, upper : numpy.ndarray
        Per-input limits (``-inf``/``inf`` where unbounded), model input order.
    t_start, t_end : float
        The scenario's own move window, s.
    hold : float
        The time the scenario holds the end after its move, s (``t_final - t_end``, at
        least one step).
    """

    model: Model
    start: np.ndarray
    end: np.ndarray
    rest_start: Rest
    rest_end: Rest
    lower: np.ndarray
    upper: np.ndarray
    t_start: float
    t_end: float
    hold: float
    limit_source: dict[str, str] = field(default_factory=dict)

    @property
    def scenario_move_time(self) -> float:
        return self.t_end - self.t_start

    def violation(self, u: np.ndarray) -> np.ndarray:
        """Per row, the largest amount (N) by which some input is beyond its limit (<= 0:
        every limit met)."""
        u = np.atleast_2d(u)
        with np.errstate(invalid="ignore"):
            v = np.maximum(self.lower - u, u - self.upper)
        return np.max(np.where(np.isfinite(v), v, -np.inf), axis=1)


def _named(model: Model, values: Any, what: str, base: np.ndarray) -> np.ndarray:
    out = base.copy()
    if values is None:
        return out
    names = tuple(model.output_names)
    for k, x in dict(values).items():
        if k not in names:
            raise ConfigError(
                f"plan: {what} names output {k!r}; the model's outputs are {list(names)}"
            )
        out[names.index(k)] = float(x)
    return out


def _window(scenario: Scenario, p0: np.ndarray, p1: np.ndarray) -> tuple[float, float]:
    h = scenario.h
    N = round(scenario.t_final / h)
    t = np.arange(N + 1) * h
    P = scenario.reference(t)
    scale = 1e-12 * max(1.0, float(np.max(np.abs(P))))
    left = np.flatnonzero(np.any(np.abs(P - p0) > scale, axis=1))
    right = np.flatnonzero(np.any(np.abs(P - p1) > scale, axis=1))
    t_start = float(t[max(left[0] - 1, 0)]) if left.size else 0.0
    t_end = float(t[min(right[-1] + 1, N)]) if right.size else t_start
    return t_start, max(t_end, t_start)


def rest_of(model: Model, p: np.ndarray, guess: np.ndarray) -> Rest:
    """The static equilibrium of the constant task ``p`` nearest to ``guess``."""
    eq = equilibrium(model, p, guess, function=static_balance(model))
    return Rest(np.asarray(eq.q, float), np.asarray(eq.u, float), np.asarray(eq.lam, float))


def move_task(scenario: Scenario, *, start: Any = None, end: Any = None) -> MoveTask:
    """The move of ``scenario`` (module docstring); ``start``/``end``: ``{output: value}``
    replacing the trajectory's start and final values."""
    md = scenario.model
    md.require_square("planning (servoctc plan)")
    p0_ref = np.asarray(scenario.reference(0.0), float)
    p1_ref = np.asarray(scenario.reference(scenario.t_final), float)
    p0 = _named(md, start, "start", p0_ref)
    p1 = _named(md, end, "end", p1_ref)
    if np.array_equal(p0, p1):
        raise ConfigError(
            f"plan: the task does not move (start = end = {p0.tolist()} for outputs "
            f"{list(md.output_names)}); give a trajectory that moves, or --end"
        )
    t_start, t_end = _window(scenario, p0_ref, p1_ref)
    if t_end <= t_start:
        t_end = t_start + scenario.h
    hold = max(scenario.t_final - t_end, scenario.h)
    try:
        rs = rest_of(md, p0, scenario.qd0)
        q = rs.q
        for s in np.linspace(0.0, 1.0, CONTINUATION_STEPS + 1)[1:]:
            re = rest_of(md, p0 + s * (p1 - p0), q)
            q = re.q
    except ConvergenceError as exc:
        raise ModelError(f"plan: no static equilibrium at an end of the move: {exc}") from None
    if scenario.limits is not None:
        lo, hi = scenario.limits.bounds(md)
    else:
        lo = np.array([0.0 if n in md.unilateral_inputs else -np.inf for n in md.input_names])
        hi = np.full(md.l, np.inf)
    for label, rest in (("start", rs), ("end", re)):
        over = np.maximum(lo - rest.u, rest.u - hi)
        if np.max(over) > LIMIT_TOL:
            k = int(np.argmax(over))
            side = "lower" if rest.u[k] < lo[k] else "upper"
            raise ConfigError(
                f"plan: the static balance at the {label} of the move needs "
                f"{md.input_names[k]} = {rest.u[k]:.6g}, beyond its {side} limit "
                f"{(lo if side == 'lower' else hi)[k]:.6g}; no motion from rest to rest meets "
                "the limits (check [input_limits])"
            )
    src = {
        n: "input_limits"
        for k, n in enumerate(md.input_names)
        if np.isfinite(lo[k]) or np.isfinite(hi[k])
    }
    return MoveTask(md, p0, p1, rs, re, lo, hi, t_start, t_end, hold, src)


def smoothstep_reference(task: MoveTask, T: float, order: int = 2, t0: float = 0.0) -> Reference:
    """``p_s + (p_e - p_s) S((t - t0)/T)`` for every output (constant outputs stay)."""
    w = smoothstep(t0, t0 + T, order=order)
    profiles = {}
    for k, name in enumerate(task.model.output_names):
        a, b = float(task.start[k]), float(task.end[k])
        profiles[name] = a + (b - a) * w if b != a else a
    return Reference(profiles)


def smoothstep_inverse(
    scenario: Scenario,
    task: MoveTask,
    T: float,
    *,
    order: int = 2,
    h: float | None = None,
    hold: float | None = None,
) -> FeedforwardResult:
    """The inverse (:func:`servoctc.inversion.invert`, method "stable") of the smoothstep
    over ``[0, T]`` and the hold after it, at step ``h`` (default the scenario's)."""
    h = scenario.h if h is None else float(h)
    hold = task.hold if hold is None else float(hold)
    N = max(1, math.ceil((T + hold) / h - 1e-9))
    sc = scenario.replace(
        reference=smoothstep_reference(task, T, order), t_final=N * h, h=h, qd0=task.rest_start.q
    )
    return invert(sc, "stable")


@dataclass(frozen=True, eq=False)
class SmoothstepFit:
    """The shortest scaled smoothstep that meets the limits (module docstring)."""

    move_time_s: float  #: the feasible end of the final bracket, s
    infeasible_s: float  #: the infeasible end, s
    order: int
    feedforward: FeedforwardResult  #: its inverse at the scenario's step
    binding: dict[str, Any]  #: the input closest to its limit and where
    evaluations: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "move_time_s": self.move_time_s,
            "bracket_s": [self.infeasible_s, self.move_time_s],
            "order": self.order,
            "binding": self.binding,
            "evaluations": self.evaluations,
        }


#: the longest hold after the move that the bisection checks (the swing left behind), s
CHECK_HOLD = 1.0


def _check(
    scenario: Scenario, task: MoveTask, T: float, order: int
) -> tuple[bool, FeedforwardResult | None]:
    try:
        hold = min(task.hold, CHECK_HOLD)
        ff = smoothstep_inverse(scenario, task, T, order=order, hold=hold)
    except ConvergenceError:
        return False, None
    return bool(np.max(task.violation(ff.u)) <= LIMIT_TOL), ff


def smoothstep_time(
    scenario: Scenario, task: MoveTask, *, order: int = 2, rtol: float = 1e-3, max_evals: int = 60
) -> SmoothstepFit:
    """The bisection of the module docstring. Raises ConvergenceError when no smoothstep
    up to :data:`MAX_SCALE` times the scenario's move time meets the limits."""
    T_hi = max(task.scenario_move_time, 10 * scenario.h)
    ok, ff = _check(scenario, task, T_hi, order)
    evals = 1
    T_lo = T_hi
    while not ok:
        T_lo, T_hi = T_hi, 2 * T_hi
        ok, ff = _check(scenario, task, T_hi, order)
        evals += 1
        if T_hi > MAX_SCALE * max(task.scenario_move_time, 10 * scenario.h) or evals > max_evals:
            raise ConvergenceError(
                f"plan: no smoothstep of up to {T_hi:g} s meets the input limits; the move "
                "needs more than the limits give (widen [input_limits] or shorten the move)",
                t=0.0,
                residual=float("nan"),
                iterations=evals,
            )
    if T_lo == T_hi:  # feasible at the first try: halve until infeasible
        while True:
            trial = T_lo / 2
            good, f2 = _check(scenario, task, trial, order)
            evals += 1
            if not good or trial < 2 * scenario.h:
                T_lo = trial
                break
            T_hi, ff, T_lo = trial, f2, trial
    while T_hi - T_lo > rtol * T_hi and evals < max_evals:
        mid = 0.5 * (T_lo + T_hi)
        good, f2 = _check(scenario, task, mid, order)
        evals += 1
        if good:
            T_hi, ff = mid, f2
        else:
            T_lo = mid
    assert ff is not None
    return SmoothstepFit(T_hi, T_lo, order, ff, _binding(task, ff), evals)


def _binding(task: MoveTask, ff: FeedforwardResult) -> dict[str, Any]:
    """The input that comes closest to a limit, its value, the limit and the time."""
    md = task.model
    with np.errstate(invalid="ignore"):
        gap_lo = ff.u - task.lower
        gap_hi = task.upper - ff.u
    gap = np.fmin(
        np.where(np.isfinite(gap_lo), gap_lo, np.inf), np.where(np.isfinite(gap_hi), gap_hi, np.inf)
    )
    if not np.any(np.isfinite(gap)):
        return {}
    i, k = np.unravel_index(int(np.argmin(gap)), gap.shape)
    side = "lower" if gap_lo[i, k] <= gap_hi[i, k] else "upper"
    limit = task.lower[k] if side == "lower" else task.upper[k]
    return {
        "input": md.input_names[k],
        "side": side,
        "limit": float(limit),
        "value": float(ff.u[i, k]),
        "t": float(ff.t[i]),
    }
