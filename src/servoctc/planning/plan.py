r"""``plan(scenario)``: the fastest feasible rest-to-rest move of a scenario's task.

1. **The move and its limits** (:func:`~servoctc.planning.task.move_task`): from each
   output's start value to its final value, rest at both ends, the scenario's
   ``[input_limits]``.
2. **The warm start**: the scaled smoothstep that first meets the limits, found by
   bisection on its move time ``T_s`` (:func:`~servoctc.planning.task.smoothstep_time`).
   An input without a limit (a fan or a drive with no ``max_abs``, a cable's upper
   tension) is held to the largest magnitude that smoothstep needs (times
   ``free_input_scale``): without any bound the fastest move would use unbounded inputs
   for an impulse, and with these bounds the smoothstep is feasible, so the plan is never
   slower than it.
3. **The transcription** (:mod:`~servoctc.planning.transcription`), ``N`` steps
   (``ceil(T_s / dt)``, or ``steps``; at least ``2 (n - m)``), warm-started from the
   inverse of that smoothstep at the step ``T_s / N``, the step free. It is solved on the
   straight line (well conditioned: one unknown per row for the path) and, for the free
   path, from the smoothstep and, where that is not faster than the line, again from the
   line's optimum (the free problem is not convex); the fastest accepted solution is
   kept.
4. **The polish** (``polish``, default on): the same problem on the scenario's step
   ``h`` with ``ceil(T (1 + time_slack) / h)`` steps, the smoothness alone minimised. Its
   rows are those the scenario's controller solves at its steps, so the controller's
   ideal feedforward of the written reference is the plan (every limit met to round-off).
   ``reserve`` (N) plans that far inside the scenario's own limits, for the feedback.
5. **The closed-loop check** (``check``, default on;
   :mod:`~servoctc.planning.closed_loop`): the written scenario run with the paper's
   controller (Newton, no bounds); per limit of ``[input_limits]`` the closed loop's
   extreme input and its excess beyond the limit widened by ``check_tol`` (0.5 N).
6. **The reserve's rounds** (``reserve="auto"``, the default). Round 1 plans with no
   reserve and checks. While the check fails, the reserve of each limit the closed loop
   passes is raised by its excess plus ``reserve_margin`` (0.25 N), and the move is
   planned again from the same smoothstep (stages 3-5). The rounds stop when the check
   holds, after ``reserve_rounds`` (4) plans, when a round does not reduce the largest
   excess, when a round cannot plan (no room between the limits, IPOPT fails), or when
   the closed loop fails with no limit passed (nothing to raise); the
   plan kept is the one with the smallest largest excess, and
   :attr:`PlanResult.reserve_note` says which and why. A number (``reserve=2.0``, ``0``)
   plans once with that reserve on every limit (and checks, unless ``check=False``).
7. **The result** (:class:`PlanResult`): the rows, the move time, the active limits and
   their intervals, IPOPT's status and iterations; :meth:`PlanResult.trajectory` is
   ``p(t)`` as ``kind = "table"`` profiles (C2 quintic Hermite pieces through the rows:
   values ``g(q_i)``, rates and accelerations by central differences, zero at both
   ends).

A solve that fails (IPOPT's status other than ``Solve_Succeeded`` or
``Solved_To_Acceptable_Level``, a residual above ``1e-6`` or a limit broken by more than
``1e-6`` of its scale) raises :class:`~servoctc.ConvergenceError`.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core import validate as v
from .._core.errors import ConfigError, ConvergenceError
from .closed_loop import CHECK_TOL, ClosedLoopCheck, Schedule, closed_loop_check
from .task import MoveTask, SmoothstepFit, move_task, smoothstep_inverse, smoothstep_time
from .transcription import PATHS, Transcription, TranscriptionResult, input_scales

if TYPE_CHECKING:
    import pandas as pd

    from ..scenario.scenario import Scenario
    from ..scenario.spec import ScenarioSpec

__all__ = ["ACTIVE_TOL", "PlanOptions", "PlanResult", "plan", "planned_spec"]

#: an input within this fraction of its scale ``U_k`` of a limit counts as at the limit
ACTIVE_TOL = 1e-6
#: IPOPT statuses accepted as a solution
ACCEPTED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class PlanOptions:
    """Options of :func:`plan` (module docstring).

    Parameters
    ----------
    dt : float
        The target step of the transcription, s: ``N = ceil(T_s / dt)``.
    steps : int, optional
        ``N`` itself (overrides ``dt``).
    path : {"free", "line"}
        The outputs free between the ends (each in the box of its move, widened by
        ``path_margin`` times its move; an output that does not move stays), or on the
        straight line between them.
    path_margin : float
        See ``path``.
    smoothness : float
        Weight of ``int (du/dt / U)^2 dt`` in the objective, s^2 (0: the time alone).
    smoothstep_order : int
        The order of the warm start's smoothstep (2: the quintic).
    free_input_scale : float
        The bound of an input without a limit, as a multiple of the smoothstep's peak.
    tol : float
        IPOPT's tolerance (``tol`` and ``constr_viol_tol``).
    max_iter : int
        IPOPT's iterations, per solve.
    polish : bool
        Solve once more on the scenario's step (module docstring); off: the free-time
        solution, on its own step.
    time_slack : float
        The polish's move time may exceed the free-time minimum by this fraction (then
        rounded up to whole steps), room for smoother inputs.
    reserve : float or "auto"
        Plan this far (N) inside every limit of ``[input_limits]`` (not the smoothstep's
        peaks), for the closed loop's feedback; ``"auto"`` (the default): found by the
        closed-loop check, per limit (module docstring, 6.).
    reserve_margin : float
        With ``reserve="auto"``: the reserve of a limit the closed loop passes is raised
        by its excess plus this, N.
    reserve_rounds : int
        With ``reserve="auto"``: at most this many plans.
    check : bool
        Run the closed-loop check after the plan (:mod:`~servoctc.planning.closed_loop`);
        ``reserve="auto"`` needs it.
    check_tol : float
        The closed loop may pass a limit by this much, N.
    """

    dt: float = 0.02
    steps: int | None = None
    path: str = "free"
    path_margin: float = 0.25
    smoothness: float = 1e-7
    smoothstep_order: int = 2
    free_input_scale: float = 1.0
    tol: float = 1e-9
    max_iter: int = 3000
    polish: bool = True
    time_slack: float = 0.05
    reserve: float | str = "auto"
    reserve_margin: float = 0.25
    reserve_rounds: int = 4
    check: bool = True
    check_tol: float = CHECK_TOL

    def __post_init__(self) -> None:
        o = "PlanOptions"
        object.__setattr__(self, "dt", v.positive(o, "dt", self.dt, error=ConfigError))
        if self.steps is not None:
            object.__setattr__(
                self, "steps", v.integer(o, "steps", self.steps, 2, error=ConfigError)
            )
        v.choice(o, "path", self.path, PATHS, error=ConfigError)
        s = v.finite(o, "smoothness", self.smoothness, error=ConfigError)
        if s < 0:
            raise ConfigError(f"{o}: smoothness={self.smoothness!r} is invalid; expected >= 0")
        object.__setattr__(self, "smoothness", s)
        object.__setattr__(
            self,
            "smoothstep_order",
            v.integer(
                o, "smoothstep_order", self.smoothstep_order, 1, maximum=10, error=ConfigError
            ),
        )
        object.__setattr__(
            self,
            "free_input_scale",
            v.positive(o, "free_input_scale", self.free_input_scale, error=ConfigError),
        )
        object.__setattr__(self, "tol", v.positive(o, "tol", self.tol, error=ConfigError))
        object.__setattr__(
            self, "max_iter", v.integer(o, "max_iter", self.max_iter, 1, error=ConfigError)
        )
        for key in ("polish", "check"):
            if not isinstance(getattr(self, key), bool):
                raise ConfigError(
                    f"{o}: {key}={getattr(self, key)!r} is invalid; expected true or false"
                )
        if isinstance(self.reserve, str):
            if self.reserve != "auto":
                raise ConfigError(
                    f"{o}: reserve={self.reserve!r} is invalid; expected a number >= 0 (N) "
                    'or "auto"'
                )
            if not self.check:
                raise ConfigError(
                    f'{o}: reserve="auto" needs the closed-loop check; check=False goes with '
                    "a reserve in N"
                )
        else:
            object.__setattr__(
                self, "reserve", v.non_negative(o, "reserve", self.reserve, error=ConfigError)
            )
        for key in ("time_slack", "path_margin", "reserve_margin", "check_tol"):
            val = v.non_negative(o, key, getattr(self, key), error=ConfigError)
            object.__setattr__(self, key, val)
        object.__setattr__(
            self,
            "reserve_rounds",
            v.integer(o, "reserve_rounds", self.reserve_rounds, 1, error=ConfigError),
        )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _intervals(mask: np.ndarray, t: np.ndarray, h: float) -> list[list[float]]:
    """Rows ``i`` with ``mask[i]`` as time intervals: row ``i``'s input acts on
    ``[t_i - h, t_i]`` (Backward Euler's input at the end of its step)."""
    out: list[list[float]] = []
    i, n = 0, mask.size
    while i < n:
        if mask[i]:
            j = i
            while j + 1 < n and mask[j + 1]:
                j += 1
            out.append([float(max(t[i] - h, t[0])), float(t[j])])
            i = j + 1
        else:
            i += 1
    return out


def _trajectory(
    task: MoveTask, path: str, t: np.ndarray, P: np.ndarray, h: float, t0: float
) -> dict[str, Any]:
    """:meth:`PlanResult.trajectory` of the rows ``t``, ``P`` (step ``h``)."""
    rate = np.zeros_like(P)
    accel = np.zeros_like(P)
    rate[1:-1] = (P[2:] - P[:-2]) / (2 * h)
    accel[1:-1] = (P[2:] - 2 * P[1:-1] + P[:-2]) / h**2
    times = (t0 + t).tolist()
    out: dict[str, Any] = {}
    for k, name in enumerate(task.model.output_names):
        col = P[:, k]
        if task.start[k] == task.end[k] and path == "free":
            out[name] = float(task.start[k])  # held by the plan (to round-off)
            continue
        if np.all(col == col[0]):
            out[name] = float(col[0])
            continue
        out[name] = {
            "kind": "table",
            "t": times,
            "value": col.tolist(),
            "rate": rate[:, k].tolist(),
            "accel": accel[:, k].tolist(),
        }
    return out


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The plan (module docstring). Rows ``i = 0 .. N`` at ``t_i = i h`` from the start
    of the move (row 0 the start's rest; row ``i``'s input acts on ``[t_{i-1}, t_i]``)."""

    scenario: str
    model_name: str
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    constraints: int
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    u: np.ndarray
    lam: np.ndarray
    p: np.ndarray
    h: float
    lower: np.ndarray  #: the limits planned with (N)
    upper: np.ndarray
    limit_source: dict[str, dict[str, str]]
    task: MoveTask = field(repr=False)
    smoothstep: SmoothstepFit = field(repr=False)
    solves: tuple[dict[str, Any], ...]
    options: PlanOptions
    wall_time_s: float
    #: the reserves planned with, N per input (0 where the limit is not [input_limits]'s)
    reserve_lower: np.ndarray | None = None
    reserve_upper: np.ndarray | None = None
    rounds: tuple[dict[str, Any], ...] = ()  #: the reserve's rounds (``plan.json``)
    closed_loop: ClosedLoopCheck | None = field(default=None, repr=False)  #: the kept plan's
    reserve_note: str = ""  #: what the rounds did, one line

    @property
    def steps(self) -> int:
        return int(self.t.size - 1)

    @property
    def move_time_s(self) -> float:
        return float(self.steps * self.h)

    @property
    def status(self) -> str:
        return str(self.solves[-1]["status"])

    @property
    def iterations(self) -> int:
        return int(sum(s["iterations"] for s in self.solves))

    def active_limits(self) -> dict[str, dict[str, Any]]:
        """Per input and side, the rows at the limit (within :data:`ACTIVE_TOL` of the
        input's scale) as intervals (s, from the start of the move) and their count."""
        U = input_scales(self.task)
        out: dict[str, dict[str, Any]] = {}
        for k, name in enumerate(self.inputs):
            for side, bound in (("lower", self.lower[k]), ("upper", self.upper[k])):
                if not np.isfinite(bound):
                    continue
                at = np.abs(self.u[1:, k] - bound) <= ACTIVE_TOL * U[k]
                if not np.any(at):
                    continue
                mask = np.r_[False, at]
                out.setdefault(name, {})[side] = {
                    "limit": float(bound),
                    "source": self.limit_source[name][side],
                    "steps": int(np.count_nonzero(at)),
                    "intervals": _intervals(mask, self.t, self.h),
                }
        return out

    def trajectory(self, t0: float = 0.0) -> dict[str, Any]:
        """``p(t)`` as scenario-file profiles, the move starting at ``t0`` (s): a
        ``kind = "table"`` entry per output (C2: values, central-difference rates and
        accelerations, zero at both ends), a number for an output that does not move (the
        free path holds an output whose start and end agree)."""
        return _trajectory(self.task, self.options.path, self.t, self.p, self.h, t0)

    def to_dict(self) -> dict[str, Any]:
        """``plan.json``: the move time and how it was found."""
        last = self.solves[-1]
        return {
            "scenario": self.scenario,
            "model": self.model_name,
            "move_time_s": self.move_time_s,
            "status": last["status"],
            "iterations": self.iterations,
            "solves": list(self.solves),
            "steps": self.steps,
            "h": self.h,
            "path": self.options.path,
            "start": dict(zip(self.outputs, self.task.start.tolist(), strict=True)),
            "end": dict(zip(self.outputs, self.task.end.tolist(), strict=True)),
            "move_start_s": self.task.t_start,
            "limits": {
                name: {
                    side: (
                        {"limit": float(b[k]), "source": self.limit_source[name][side]}
                        if np.isfinite(b[k])
                        else None
                    )
                    for side, b in (("lower", self.lower), ("upper", self.upper))
                }
                for k, name in enumerate(self.inputs)
            },
            "active_limits": self.active_limits(),
            "smoothstep": self.smoothstep.to_dict(),
            "speedup": self.smoothstep.move_time_s / self.move_time_s,
            "smoothness_term_s": last["smoothness_term_s"],
            "max_residual": last["max_residual"],
            "reserve_mode": "auto" if self.options.reserve == "auto" else "fixed",
            "reserve": self.reserve(),
            "reserve_note": self.reserve_note,
            "rounds": list(self.rounds),
            "closed_loop": None if self.closed_loop is None else self.closed_loop.to_dict(),
            "options": self.options.to_dict(),
            "wall_time_s": self.wall_time_s,
        }

    def reserve(self) -> dict[str, dict[str, float]]:
        """The reserve planned with, per input and side of an ``[input_limits]`` limit,
        N."""
        zero = np.zeros(len(self.inputs))
        rlo = zero if self.reserve_lower is None else self.reserve_lower
        rhi = zero if self.reserve_upper is None else self.reserve_upper
        return _reserve_table(self.inputs, self.limit_source, rlo, rhi)

    def to_pandas(self) -> pd.DataFrame:
        """The rows: ``t``, ``q_*``, ``qdot_*``, ``u_*``, ``lambda_*``, ``p_*``."""
        import pandas as pd

        cols: dict[str, Any] = {"t": self.t}
        for k, c in enumerate(self.coordinates):
            cols[f"q_{c}"] = self.q[:, k]
        for k, c in enumerate(self.coordinates):
            cols[f"qdot_{c}"] = self.qdot[:, k]
        for k, c in enumerate(self.inputs):
            cols[f"u_{c}"] = self.u[:, k]
        for k in range(self.lam.shape[1]):
            cols[f"lambda_{k}"] = self.lam[:, k]
        for k, c in enumerate(self.outputs):
            cols[f"p_{c}"] = self.p[:, k]
        return pd.DataFrame(cols)


def _bounds(
    task: MoveTask, fit: SmoothstepFit, scale: float
) -> tuple[np.ndarray, np.ndarray, dict[str, dict[str, str]]]:
    peak = np.max(np.abs(fit.feedforward.u), axis=0) * scale
    lo, hi = task.lower.copy(), task.upper.copy()
    src: dict[str, dict[str, str]] = {}
    for k, name in enumerate(task.model.input_names):
        s = src[name] = {}
        for side, b in (("lower", lo), ("upper", hi)):
            if np.isfinite(b[k]):
                s[side] = "input_limits"
            else:
                b[k] = -peak[k] if side == "lower" else peak[k]
                s[side] = "smoothstep peak"
        if lo[k] > hi[k]:  # a one-sided limit beyond the smoothstep's peak (cannot be)
            hi[k] = lo[k]
    return lo, hi, src


def _solve(
    task: MoveTask,
    N: int,
    path: str,
    opts: PlanOptions,
    lo: np.ndarray,
    hi: np.ndarray,
    T_ref: float,
    h0: float,
    Z0: np.ndarray,
    P0: np.ndarray,
) -> TranscriptionResult:
    ipopt = {
        "tol": opts.tol,
        "constr_viol_tol": opts.tol,
        "max_iter": opts.max_iter,
        "mu_strategy": "adaptive",
    }
    tr = Transcription(
        task,
        N,
        path=path,
        smoothness=opts.smoothness,
        lower=lo,
        upper=hi,
        h_bounds=(0.05 * T_ref / N, 20.0 * T_ref / N),
        time_scale=T_ref,
        path_margin=opts.path_margin,
        ipopt=ipopt,
    )
    return tr.solve(tr.pack(h0, Z0, P0))


def _record(path: str, r: TranscriptionResult) -> dict[str, Any]:
    return {
        "path": path,
        "steps": r.steps,
        "status": r.status,
        "iterations": r.iterations,
        "move_time_s": r.move_time,
        "smoothness_term_s": r.smoothness_term,
        "max_residual": r.max_residual,
        "wall_time_s": r.wall_time_s,
        "build_time_s": r.build_time_s,
    }


def _accepted(r: TranscriptionResult, lo: np.ndarray, hi: np.ndarray, U: np.ndarray) -> bool:
    if r.status not in ACCEPTED or not np.all(np.isfinite(r.u)) or r.max_residual > 1e-6:
        return False
    over = np.maximum(lo - r.u[1:], r.u[1:] - hi) / U
    return bool(np.max(over) <= 1e-6)


def _failed(r: TranscriptionResult) -> ConvergenceError:
    return ConvergenceError(
        f"plan: IPOPT did not solve the transcription ({r.status} after {r.iterations} "
        f"iterations, constraint residual {r.max_residual:.3g}); try more steps "
        "(--steps/--dt), a larger --smoothness, or --path line",
        t=0.0,
        residual=r.max_residual,
        iterations=r.iterations,
    )


#: the polish tries this many more steps when the rounded-up move time is not feasible
POLISH_TRIES = 3


def _polish(
    h: float,
    task: MoveTask,
    opts: PlanOptions,
    lo: np.ndarray,
    hi: np.ndarray,
    r: TranscriptionResult,
    Ts: float,
    solves: list[dict[str, Any]],
) -> TranscriptionResult:
    """The second stage: the controller's step ``h`` fixed, ``N = ceil(T (1 + slack) /
    h)`` steps, the smoothness alone minimised (module docstring); warm-started from the
    first stage's rows interpolated in time (the end's rest held after its move)."""
    t1 = np.arange(r.steps + 1) * r.h
    rows1 = np.hstack([r.q, r.y, r.u, r.lam, r.p])
    N2 = max(2, math.ceil(r.move_time * (1.0 + opts.time_slack) / h - 1e-9))
    nz = rows1.shape[1] - task.model.l
    ipopt = {
        "tol": opts.tol,
        "constr_viol_tol": opts.tol,
        "max_iter": opts.max_iter,
        "mu_strategy": "adaptive",
    }
    last = r
    for N in range(N2, N2 + POLISH_TRIES):
        t2 = np.arange(1, N + 1) * h
        rows2 = np.column_stack([np.interp(t2, t1, rows1[:, k]) for k in range(rows1.shape[1])])
        tr = Transcription(
            task,
            N,
            path=opts.path,
            smoothness=1.0,
            lower=lo,
            upper=hi,
            h_bounds=(h, h),
            time_scale=1.0,
            time_weight=0.0,
            path_margin=opts.path_margin,
            ipopt=ipopt,
        )
        last = tr.solve(tr.pack(h, rows2[:, :nz], rows2[:, nz:]))
        rec = _record("polish", last)
        rec["smoothness_term_s"] = opts.smoothness * last.smoothness_term
        solves.append(rec)
        if _accepted(last, lo, hi, input_scales(task)):
            return last
    raise _failed(last)


def _round_bounds(
    md: Any, opts_reserve: Any, lo: np.ndarray, hi: np.ndarray, rlo: np.ndarray, rhi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The limits planned with: the scenario's own limits tightened by the reserves (the
    smoothstep peaks are not limits, ``rlo``/``rhi`` are 0 there)."""
    plo, phi = lo + rlo, hi - rhi
    if np.any(plo > phi):
        bad = {
            n: [float(rlo[k]), float(rhi[k])]
            for k, n in enumerate(md.input_names)
            if plo[k] > phi[k]
        }
        raise ConfigError(
            f"plan: reserve={opts_reserve!r} leaves no room between the limits of "
            f"{list(bad)} (reserves [lower, upper] {bad} N)"
        )
    return plo, phi


def _plan_round(
    scenario: Scenario,
    task: MoveTask,
    opts: PlanOptions,
    plo: np.ndarray,
    phi: np.ndarray,
    N: int,
    Ts: float,
    Z0: np.ndarray,
    P0: np.ndarray,
) -> tuple[TranscriptionResult, list[dict[str, Any]]]:
    """The stages of the module docstring (3 and 4) within ``plo``/``phi``: the accepted
    fastest solution (polished) and the record of every solve."""
    U = input_scales(task)
    solves: list[dict[str, Any]] = []
    line = _solve(task, N, "line", opts, plo, phi, Ts, Ts / N, Z0, P0)
    solves.append(_record("line", line))
    found = [line] if _accepted(line, plo, phi, U) else []
    r = line
    if opts.path == "free":
        # from the smoothstep; and from the line's optimum where that did not do better
        # than the line (the free problem is not convex: the two starts find its basins)
        r = _solve(task, N, "free", opts, plo, phi, Ts, Ts / N, Z0, P0)
        solves.append(_record("free", r))
        good = _accepted(r, plo, phi, U)
        if good:
            found.append(r)
        if line in found and (not good or r.move_time > line.move_time):
            Zl = np.hstack([line.q, line.y, line.u, line.lam])[1:]
            r2 = _solve(task, N, "free", opts, plo, phi, Ts, line.h, Zl, line.p[1:])
            solves.append(_record("free", r2))
            if _accepted(r2, plo, phi, U):
                found.append(r2)
    if not found:
        raise _failed(r)
    r = min(found, key=lambda x: x.move_time)  # the line is a path of the free problem too
    if opts.polish:
        r = _polish(scenario.h, task, opts, plo, phi, r, Ts, solves)
    return r, solves


def _round_record(
    j: int,
    names: tuple[str, ...],
    src: dict[str, dict[str, str]],
    rlo: np.ndarray,
    rhi: np.ndarray,
    r: TranscriptionResult,
    solves: list[dict[str, Any]],
    check: ClosedLoopCheck | None,
) -> dict[str, Any]:
    """One round of the reserve (``plan.json``'s ``rounds``)."""
    return {
        "round": j,
        "reserve": _reserve_table(names, src, rlo, rhi),
        "move_time_s": float(r.steps * r.h),
        "iterations": int(sum(s["iterations"] for s in solves)),
        "closed_loop": None if check is None else check.to_dict(),
    }


def _reserve_table(
    names: tuple[str, ...], src: dict[str, dict[str, str]], rlo: np.ndarray, rhi: np.ndarray
) -> dict[str, dict[str, float]]:
    """The reserves per input and side of an [input_limits] limit, N."""
    out: dict[str, dict[str, float]] = {}
    for k, name in enumerate(names):
        for side, r in (("lower", rlo), ("upper", rhi)):
            if src[name][side] == "input_limits":
                out.setdefault(name, {})[side] = float(r[k])
    return out


def plan(
    scenario: Scenario,
    options: PlanOptions | None = None,
    *,
    start: Any = None,
    end: Any = None,
) -> PlanResult:
    """The fastest feasible rest-to-rest move of ``scenario``'s task (module docstring).

    Parameters
    ----------
    scenario : Scenario
        Its model (square), reference (the ends of the move, by default, and its window),
        ``[input_limits]``, desired start ``qd0`` (the guess of the start's rest pose)
        and step ``h`` (of the smoothstep's bisection); its controller, plant and initial
        state for the closed-loop check.
    options : PlanOptions, optional
    start, end : mapping of output name to float, optional
        Replace the trajectory's start and final values of the named outputs.

    Raises
    ------
    ConvergenceError
        If IPOPT does not solve the transcription of the first round (module docstring),
        or no smoothstep meets the limits.
    ConfigError, ModelError
        For bad options, a task that does not move, or ends without a static balance.
    """
    opts = PlanOptions() if options is None else options
    if not isinstance(opts, PlanOptions):
        raise ConfigError(f"plan: options={options!r} is invalid; expected PlanOptions(...)")
    t0 = time.perf_counter()
    md = scenario.model
    task = move_task(scenario, start=start, end=end)
    fit = smoothstep_time(scenario, task, order=opts.smoothstep_order, rtol=1e-4)
    lo, hi, src = _bounds(task, fit, opts.free_input_scale)
    Ts = fit.move_time_s
    # at least 2 (n - m) steps: the line's one unknown per row must reach the rest's
    # 2 (n - m) end conditions
    N = opts.steps if opts.steps is not None else math.ceil(Ts / opts.dt - 1e-9)
    N = max(N, 2 * (md.n - md.m))
    ff = smoothstep_inverse(scenario, task, Ts, order=opts.smoothstep_order, h=Ts / N, hold=0.0)
    Z0 = np.hstack([ff.q, ff.qdot, ff.u, ff.lam])[1 : N + 1]
    P0 = ff.p[1 : N + 1]
    # the reserve, per limit of [input_limits] (0 on the smoothstep peaks)
    limited_lo = np.array([src[n]["lower"] == "input_limits" for n in md.input_names])
    limited_hi = np.array([src[n]["upper"] == "input_limits" for n in md.input_names])
    auto = opts.reserve == "auto"
    r0 = 0.0 if auto else float(opts.reserve)
    rlo, rhi = np.where(limited_lo, r0, 0.0), np.where(limited_hi, r0, 0.0)
    rounds: list[dict[str, Any]] = []
    kept: dict[str, Any] | None = None  # the round kept: the best closed loop so far
    note = ""
    for j in range(1, (opts.reserve_rounds if auto else 1) + 1):
        try:
            plo, phi = _round_bounds(md, opts.reserve, lo, hi, rlo, rhi)
            r, solves = _plan_round(scenario, task, opts, plo, phi, N, Ts, Z0, P0)
        except (ConfigError, ConvergenceError) as exc:
            if kept is None:
                raise
            note = f"round {j} did not plan ({exc}); kept round {kept['round']}'s plan"
            break
        check = None
        if opts.check:
            T = r.steps * r.h
            check = closed_loop_check(
                scenario,
                _trajectory(task, opts.path, np.arange(r.steps + 1) * r.h, r.p, r.h, task.t_start),
                Schedule.of(task.t_start, T, task.hold, scenario.h),
                lo,
                hi,
                src,
                tol=opts.check_tol,
            )
        rounds.append(_round_record(j, md.input_names, src, rlo, rhi, r, solves, check))
        prev = kept
        if prev is None or check is None or check.worst_excess < prev["check"].worst_excess:
            kept = {"round": j, "r": r, "solves": solves, "bounds": (plo, phi), "check": check}
            kept["reserve"] = (rlo, rhi)
        if check is None:
            break
        if check.passed:
            note = f"the closed-loop check holds after {j} round(s)"
            break
        if not auto:
            note = "the closed-loop check fails (a fixed reserve: one round)"
            break
        if not check.worst_excess > 0:  # the run failed with every limit kept so far
            note = (
                f"the closed loop of round {j} failed ({check.message}) with no limit "
                "passed: no reserve to raise"
            )
            break
        if prev is not None and not check.worst_excess < prev["check"].worst_excess:
            note = (
                f"round {j} did not reduce the closed loop's largest excess "
                f"({check.worst_excess:.3g} N, round {prev['round']}: "
                f"{prev['check'].worst_excess:.3g} N); kept round {prev['round']}'s plan"
            )
            break
        if j == opts.reserve_rounds:
            note = (
                f"the closed-loop check still fails after {j} rounds; kept round "
                f"{kept['round']}'s plan (the smallest excess)"
            )
            break
        exlo, exhi = check.excess(md.input_names)
        rlo = rlo + np.where(exlo > 0, exlo + opts.reserve_margin, 0.0)
        rhi = rhi + np.where(exhi > 0, exhi + opts.reserve_margin, 0.0)
    assert kept is not None
    r, solves, check = kept["r"], kept["solves"], kept["check"]
    (plo, phi), (rlo, rhi) = kept["bounds"], kept["reserve"]
    N1 = r.steps
    return PlanResult(
        scenario=scenario.name,
        model_name=md.name,
        coordinates=tuple(md.coordinates),
        inputs=tuple(md.input_names),
        outputs=tuple(md.output_names),
        constraints=md.m,
        t=np.arange(N1 + 1) * r.h,
        q=r.q,
        qdot=r.y,
        u=r.u,
        lam=r.lam,
        p=r.p,
        h=r.h,
        lower=plo,
        upper=phi,
        limit_source=src,
        task=task,
        smoothstep=fit,
        solves=tuple(solves),
        options=opts,
        wall_time_s=time.perf_counter() - t0,
        reserve_lower=rlo,
        reserve_upper=rhi,
        rounds=tuple(rounds),
        closed_loop=check,
        reserve_note=note,
    )


def planned_spec(scenario: Scenario, result: PlanResult) -> ScenarioSpec:
    """The scenario file of the plan: ``scenario``'s (it must come from a scenario file)
    with ``[trajectory]`` the plan's tables, the move starting where the scenario's
    starts (``t_start``) and held for the scenario's time after its move; ``t_final`` a
    whole number of steps; phases and ``phase_times`` at the start and end of the move;
    ``name`` with ``_plan`` appended. Everything else (model, gains, initial state,
    solver, limits, plant) is the scenario's."""
    from ..scenario.files import source_of

    spec = source_of(scenario)
    if spec is None:
        raise ConfigError(
            "plan: the scenario was not read from a scenario file, so no scenario.toml can "
            "be written for the plan; load it with servoctc.scenario.files.load_scenario"
        )
    task = result.task
    sched = Schedule.of(task.t_start, result.move_time_s, task.hold, spec.h)
    hints = spec.plot_hints.model_copy(update={"phase_times": sched.phase_times})
    return spec.model_copy(
        update={
            "name": f"{spec.name}_plan",
            "trajectory": result.trajectory(task.t_start),
            "t_final": sched.t_final,
            "phases": sched.phases,
            "plot_hints": hints,
        }
    )
