r"""``invert(scenario)``: the feedforward of a scenario's task over its whole horizon.

Two methods (:data:`METHODS`):

* ``"stable"`` -- the stable inverse: the Backward-Euler residuals of eq. (8) of every
  step stacked into one square sparse system with the split boundary conditions (the
  stable internal modes start at rest at ``t = 0``, the unstable ones end at rest at
  ``t_final``; :mod:`~servoctc.inversion.boundary`, :mod:`~servoctc.inversion.horizon`),
  solved by Newton's method on the whole horizon. Bounded for non-minimum-phase tasks,
  non-causal: the inputs act before the reference moves (pre-actuation) and after it
  stops (post-actuation).
* ``"forward"`` -- the paper's step forward in time with zero gains (the controller's
  ideal feedforward, :func:`servoctc.analysis.feasibility.ideal_inputs`), for comparison:
  the same equations as an initial value problem from the desired start. For a flat or
  minimum-phase task both give the same rows (to the solvers' tolerance); for a
  non-minimum-phase task the forward method integrates the unstable zero dynamics and
  its desired motion diverges.

See docs/inversion.md.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg

from .._core import validate as v
from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError, ConvergenceError
from .._core.fastcall import mapped
from .._core.status import Status
from ..analysis.stability import equilibrium
from ..analysis.zero_dynamics import zero_dynamics
from ..control.controller import ServoConstraintCTC
from ..equations import static_balance, unknowns
from ..simulation.simulate import steps
from ..solvers import Newton
from .boundary import ModeSplit, mode_split
from .horizon import HorizonProblem, solve_horizon
from .optimal import OptimalProblem
from .result import FeedforwardResult

if TYPE_CHECKING:
    from ..model import Model
    from ..scenario.scenario import Scenario

__all__ = ["METHODS", "InversionOptions", "invert"]

#: the methods of :func:`invert`
METHODS = ("stable", "forward", "optimal")

#: the deviation from rest at an end (relative to the motion's largest) above which the
#: result warns that the horizon cuts the pre- or post-actuation off
CUT_OFF_WARNING = 1e-3


@dataclass(frozen=True)
class InversionOptions:
    """Numerical options of :func:`invert`.

    Parameters
    ----------
    tol : float
        Convergence when ``||R||_inf <= tol`` for the stacked residual (its rows are
        those of eq. (8): m, m/s, output units, constraint units; the boundary rows are
        m and m/s); the forward method's Newton tolerance per step.
    max_iter : int
        Newton updates of the whole horizon (forward: per step).
    output_weight, input_weight : float
        ``method="optimal"`` only: the weights ``W_y`` (1/output unit^2, on every output)
        and ``W_u`` (1/input unit^2, on every input) of its least-squares cost
        (:mod:`~servoctc.inversion.optimal`); the input weight is a regularisation, small
        against the output weight (docs/inversion.md). A scenario's values (a scenario
        file's ``[inversion]`` ``output_weight``, ``input_weight``;
        ``Scenario.optimal_weights``) are those of :meth:`for_scenario`, which
        :func:`invert` uses when it is given no options.
    """

    tol: float = 1e-10
    max_iter: int = 50
    output_weight: float = 1.0
    input_weight: float = 1e-12

    def __post_init__(self) -> None:
        tol = v.positive("InversionOptions", "tol", self.tol, error=ConfigError)
        if tol > 1e-3:
            raise ConfigError(
                f"InversionOptions: tol={self.tol!r} is invalid; expected a number > 0 and <= 0.001"
            )
        object.__setattr__(self, "tol", tol)
        WORK_BOUNDS["inversion.max_iter"].check("InversionOptions", "max_iter", self.max_iter)
        for key in ("output_weight", "input_weight"):
            value = v.positive("InversionOptions", key, getattr(self, key), error=ConfigError)
            object.__setattr__(self, key, value)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def for_scenario(cls, scenario: Scenario, **given: Any) -> InversionOptions:
        """The options of ``scenario``: its optimal method's weights
        (``scenario.optimal_weights``, a scenario file's ``[inversion]`` ``output_weight``,
        ``input_weight``) and the defaults, each replaced by the value of ``given`` (the
        keywords of the class; ``None`` values ignored: what ``servoctc invert``'s
        options do)."""
        given = {k: val for k, val in given.items() if val is not None}
        return cls(**{**dict(scenario.optimal_weights), **given})


def invert(
    scenario: Scenario,
    method: str = "stable",
    *,
    h: float | None = None,
    t_final: float | None = None,
    options: InversionOptions | None = None,
) -> FeedforwardResult:
    """The feedforward of ``scenario``'s task over ``[0, t_final]`` (module docstring).

    Parameters
    ----------
    scenario : Scenario
        Its model (square: as many outputs as inputs), reference, desired start ``qd0``
        (the guess of the rest pose of ``p(0)``; the forward method starts there, with
        ``yd0``), ``h`` and ``t_final``. Gains, plant and step solver are not used.
    method : {"stable", "forward", "optimal"}
    h, t_final : float, optional
        Override the scenario's step and horizon (s); ``t_final`` a whole number of steps.
    options : InversionOptions, optional
        Default ``InversionOptions.for_scenario(scenario)``: the scenario's optimal
        weights (its file's ``[inversion]`` ``output_weight``, ``input_weight``), else the
        defaults. Options given are used as they are, the scenario's weights not looked
        at: ``InversionOptions.for_scenario(scenario, tol=...)`` changes one option and
        keeps them.

    Raises
    ------
    ConvergenceError
        If Newton does not converge (the message says what to try) or the result is not
        finite; a result is never returned unconverged.
    ConfigError, ModelError
        For an unknown method, bad ``h``/``t_final``, or a task the method cannot invert.
    """
    if method not in METHODS:
        raise ConfigError(f"invert: method={method!r} is invalid; expected one of {METHODS}")
    opts = InversionOptions.for_scenario(scenario) if options is None else options
    if not isinstance(opts, InversionOptions):
        raise ConfigError(
            f"invert: options={options!r} is invalid; expected servoctc.inversion."
            "InversionOptions(...)"
        )
    h = scenario.h if h is None else v.positive("invert", "h", h, error=ConfigError)
    T = (
        scenario.t_final
        if t_final is None
        else v.positive("invert", "t_final", t_final, error=ConfigError)
    )
    md = scenario.model
    md.require_square("the inversion over the horizon (invert)")
    N = round(T / h)
    if N < 1 or abs(N * h - T) > 1e-9 * max(1.0, T):
        raise ConfigError(
            f"invert: t_final={T!r} s is not a whole number of steps h={h!r} s; choose "
            "t_final = N*h"
        )
    N = steps(T, h)  # (and not more than simulate accepts)
    t = np.arange(N + 1) * h
    P = scenario.reference(t)
    start = zero_dynamics(md, P[0], scenario.qd0)
    path = _rest_path(md, P, start.q)
    end = zero_dynamics(md, P[-1], path[1][-1])
    split = mode_split(start, end)
    if method == "forward":
        return _forward(scenario, split, h, t, P, opts)
    if method == "optimal":
        return _optimal(scenario, split, h, t, P, path, opts)
    return _stable(scenario, split, h, t, P, path, opts)


#: the rows of the reference at which the quasi-static guess is an equilibrium
GUESS_SAMPLES = 17


def _rest_path(md: Model, P: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, Q)``: the static equilibria of ``p(t_i)`` at :data:`GUESS_SAMPLES` rows
    from 0 to N, each found from the previous one (a continuation along the reference,
    which reaches poses a single Newton solve from the start misses: the crane's cart
    under its load 2 m away). A sample without an equilibrium is left out; the last
    row's is the end's rest pose guess."""
    rows = np.unique(np.linspace(0, P.shape[0] - 1, GUESS_SAMPLES).round().astype(int))
    keep, Q, q = [0], [q0], q0
    fn = static_balance(md)
    for i in rows[1:]:
        try:
            q = equilibrium(md, P[i], q, function=fn).q
        except ConvergenceError:
            if i == rows[-1]:
                raise
            continue
        keep.append(int(i))
        Q.append(q)
    return np.asarray(keep), np.asarray(Q)


def _guess(
    md: Model, split: ModeSplit, h: float, P: np.ndarray, path: tuple[np.ndarray, np.ndarray]
) -> np.ndarray:
    """The initial rows, quasi-static: ``q_i`` interpolated in time between the equilibria
    of :func:`_rest_path`, then moved onto ``g(q) = p(t_i)`` by one minimum-norm
    Gauss-Newton step (the constraints linearised at the nearest sample); ``y_i`` their
    differences over ``h``; ``u``, ``lambda`` of the start's static balance; ``c = 0``."""
    n, l = md.n, md.l
    rows, Qs = path
    i = np.arange(P.shape[0])
    Q = np.column_stack([np.interp(i, rows, Qs[:, k]) for k in range(n)])
    near = rows[np.clip(np.searchsorted(rows, i), 0, rows.size - 1)]
    for r in np.unique(near):
        sel = near == r
        q = Q[sel]
        A = np.vstack([md.g_q(Qs[rows == r][0]), md.Phi_q(Qs[rows == r][0])])
        G = mapped(md.functions["g"], q) - P[sel]
        Phi = mapped(md.functions["phi"], q) if md.m else np.zeros((q.shape[0], 0))
        Q[sel] = q - np.linalg.lstsq(A, np.hstack([G, Phi]).T, rcond=None)[0].T
    Z = np.empty((P.shape[0], unknowns(md)))
    Z[:, :n] = Q
    Z[0, n : 2 * n] = 0.0
    Z[1:, n : 2 * n] = np.diff(Q, axis=0) / h
    Z[:, 2 * n : 2 * n + l] = split.start.u
    Z[:, 2 * n + l :] = split.start.linear.lam0
    return np.concatenate([Z.ravel(), np.zeros(split.n_unstable)])


def _rest_state(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q, np.zeros_like(q)])


def _stable(
    scenario: Scenario,
    split: ModeSplit,
    h: float,
    t: np.ndarray,
    P: np.ndarray,
    path: tuple[np.ndarray, np.ndarray],
    opts: InversionOptions,
) -> FeedforwardResult:
    md = scenario.model
    xs, xe = _rest_state(split.start.q), _rest_state(split.end.q)
    prob = HorizonProblem(md, h, P, xs, xe, split.basis, split.end_rows)
    rep = solve_horizon(prob, _guess(md, split, h, P, path), tol=opts.tol, max_iter=opts.max_iter)
    if rep.status is not Status.OK:
        raise ConvergenceError(
            f"invert: Newton on the whole horizon {rep.status.verb} after {rep.iterations} "
            f"iterations (||R||_inf = {rep.residual:.3g} > tol {opts.tol:g}, from "
            f"{rep.residual0:.3g} at the initial guess); {_advice(rep.status)}",
            t=float(t[-1]),
            residual=rep.residual,
            iterations=rep.iterations,
        )
    Z, _ = prob.unpack(rep.w)
    return _result(
        scenario,
        split,
        "stable",
        h,
        t,
        P,
        Z,
        split.n_stable,
        split.n_unstable,
        rep.iterations,
        rep.time_s,
    )


def _optimal(
    scenario: Scenario,
    split: ModeSplit,
    h: float,
    t: np.ndarray,
    P: np.ndarray,
    path: tuple[np.ndarray, np.ndarray],
    opts: InversionOptions,
) -> FeedforwardResult:
    """The optimal-control inversion (:mod:`~servoctc.inversion.optimal`) from the
    quasi-static guess, zero multipliers."""
    md = scenario.model
    n, l = md.n, md.l
    xs, xe = _rest_state(split.start.q), _rest_state(split.end.q)
    Nb = scipy.linalg.null_space(md.Phi_q(split.end.q)) if md.m else np.eye(n)
    L = scipy.linalg.block_diag(Nb, Nb).T  # the end's independent components
    prob = OptimalProblem(
        md,
        h,
        P,
        xs,
        xe,
        L,
        np.full(md.l_g, opts.output_weight),
        np.full(l, opts.input_weight),
        split.start.u,
    )
    guess = _guess(md, split, h, P, path)[: t.size * unknowns(md)].reshape(t.size, -1)
    rep = solve_horizon(prob, prob.pack(guess), tol=opts.tol, max_iter=opts.max_iter)
    if rep.status is not Status.OK:
        raise ConvergenceError(
            f"invert (optimal): Newton on the optimality conditions {rep.status.verb} after "
            f"{rep.iterations} iterations (||KKT||_inf = {rep.residual:.3g} > tol "
            f"{opts.tol:g}, from {rep.residual0:.3g} at the initial guess); " + _advice(rep.status),
            t=float(t[-1]),
            residual=rep.residual,
            iterations=rep.iterations,
        )
    Z, _, _ = prob.unpack(rep.w)
    res = _result(
        scenario,
        split,
        "optimal",
        h,
        t,
        P,
        np.ascontiguousarray(Z),
        split.n_stable,
        split.n_unstable,
        rep.iterations,
        rep.time_s,
    )
    weights = {
        "output_weight": opts.output_weight,
        "input_weight": opts.input_weight,
        "cost": prob.cost,
    }
    return dataclasses.replace(res, weights=weights)


def _advice(status: Status) -> str:
    if status is Status.SINGULAR:
        return (
            "the stacked Jacobian is singular: the servo-constraints may be dependent or "
            "the task not invertible along the reference (servoctc analyze --zero-dynamics)"
        )
    return (
        "try a slower or smoother reference, a longer horizon around the move, or "
        "more iterations (InversionOptions(max_iter=...), servoctc invert --max-iter)"
    )


def _forward(
    scenario: Scenario,
    split: ModeSplit,
    h: float,
    t: np.ndarray,
    P: np.ndarray,
    opts: InversionOptions,
) -> FeedforwardResult:
    """The paper's step with zero gains from the desired start, the measurement equal to
    the desired state (the ideal feedforward)."""
    md = scenario.model
    ctrl = ServoConstraintCTC(
        md,
        0.0,
        0.0,
        h,
        solver=Newton(tol=opts.tol, max_iter=opts.max_iter),
        backend=scenario.backend,
    )
    t0 = time.perf_counter()
    loop = ctrl.loop(scenario.reference, scenario.qd0, scenario.yd0)
    Z = np.empty((t.size, unknowns(md)))
    Z[0] = loop.desired.z
    iterations = 0
    for i in range(1, t.size):
        sol = loop.step(loop.desired.qd, loop.desired.yd)
        Z[i] = sol.desired.z
        iterations += sol.iterations
    wall = time.perf_counter() - t0
    return _result(
        scenario,
        split,
        "forward",
        h,
        t,
        P,
        Z,
        split.n_stable,
        split.n_unstable,
        iterations,
        wall,
    )


def _result(
    scenario: Scenario,
    split: ModeSplit,
    method: str,
    h: float,
    t: np.ndarray,
    P: np.ndarray,
    Z: np.ndarray,
    n_stable: int,
    n_unstable: int,
    iterations: int,
    wall: float,
) -> FeedforwardResult:
    md = scenario.model
    n2 = 2 * md.n
    if not np.all(np.isfinite(Z)):
        bad = int(np.argmax(~np.all(np.isfinite(Z), axis=1)))
        raise ConvergenceError(
            f"invert ({method}): the inverse is not finite from t = {t[bad]:.6g} s on; "
            + (
                "the forward method diverges on a non-minimum-phase task: use method='stable'"
                if method == "forward" and split.n_unstable
                else "reduce the step h or check the model"
            ),
            t=float(t[bad]),
            residual=float("nan"),
            iterations=iterations,
        )
    d0 = Z[0, :n2] - _rest_state(split.start.q)
    dN = Z[-1, :n2] - _rest_state(split.end.q)
    resid = {
        "start_stable": _norm(split.start_rows @ d0),
        "end_unstable": _norm(split.end_rows @ dN),
        "start_rest": _norm(d0),
        "end_rest": _norm(dN),
    }
    res = FeedforwardResult.from_rows(
        md,
        Z,
        t,
        P,
        method=method,
        status="converged",
        h=float(h),
        u_rest=(split.start.u.copy(), split.end.u.copy()),
        stable_modes=int(n_stable),
        unstable_modes=int(n_unstable),
        eigenvalues=split.start.eigenvalues.copy(),
        time_constants=split.time_constants(),
        boundary_residuals=resid,
        iterations=int(iterations),
        wall_time_s=float(wall),
        scenario=scenario.name,
    )
    return _with_warnings(res, split, method, Z, n2)


def _norm(x: np.ndarray) -> float:
    return float(np.max(np.abs(x), initial=0.0))


def _with_warnings(
    res: FeedforwardResult, split: ModeSplit, method: str, Z: np.ndarray, n2: int
) -> FeedforwardResult:
    """The result with its one-line warnings (:attr:`FeedforwardResult.warnings`)."""
    out: list[str] = []
    if method == "forward":
        if split.n_unstable:
            out.append(
                "non-minimum-phase task: the forward method integrates the unstable zero "
                "dynamics and its desired motion diverges; use method='stable'"
            )
        return dataclasses.replace(res, warnings=tuple(out))
    tc = split.time_constants()
    motion = float(np.max(np.abs(Z[:, :n2] - Z[0, :n2]), initial=0.0)) or 1.0
    rel = {k: res.boundary_residuals[f"{k}_rest"] / motion for k in ("start", "end")}
    if rel["start"] > CUT_OFF_WARNING:
        out.append(
            f"the inverse is not at rest at t = 0 ({rel['start']:.2g} of the motion): the "
            "horizon cuts the pre-actuation off; start the move later" + _room(tc["unstable"])
        )
    if rel["end"] > CUT_OFF_WARNING:
        if split.end.classification == "marginal":
            f = ", ".join(f"{w:.4g}" for w in split.end.frequencies) or "0"
            out.append(
                f"the inverse is not at rest at t_final ({rel['end']:.2g} of the motion): "
                f"marginal internal modes (undamped, {f} rad/s) keep moving after the move, "
                "damped only by Backward Euler"
            )
        else:
            out.append(
                f"the inverse is not at rest at t_final ({rel['end']:.2g} of the motion): the "
                "horizon cuts the post-actuation off; give it more time after the move"
                + _room(tc["stable"])
            )
    return dataclasses.replace(res, warnings=tuple(out))


def _room(tau: float | None) -> str:
    return "" if tau is None else f" (about 5 time constants: {5 * tau:.3g} s)"
