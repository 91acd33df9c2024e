r"""The two-degree-of-freedom closed loop: the inverse as feedforward, a time-varying LQR
about its desired motion as feedback.

The stable inverse (:func:`~servoctc.inversion.invert`) gives, on the rows ``t_i = i h``,
the desired state ``x^d_i = [q^d_i; qdot^d_i]`` and the inputs ``u^ff_i`` (Backward
Euler's: ``u^ff_{i+1}`` belongs on ``[t_i, t_{i+1}]``). The plant's step with the input
held (eq. 15 by RK4, :class:`~servoctc.BaumgartePlant`), ``x_{i+1} = f(x_i, u)``, is
linearised along the inverse by AD::

    A_i = df/dx (x^d_i, u^ff_{i+1}),     B_i = df/du (x^d_i, u^ff_{i+1})

and restricted to the constraint manifold, ``dx = W_i xi`` with ``W_i = blkdiag(N_i, N_i)``
and ``N_i`` an orthonormal basis of ``null(Phi_q(q^d_i))``::

    xi_{i+1} = W_{i+1}^T A_i W_i xi_i + W_{i+1}^T B_i du

The finite-horizon discrete LQR of that time-varying system, with the stage cost
``xi^T Q xi + du^T R du`` (:class:`TrackingOptions`: ``Q = diag(q_weight I, v_weight I)``
on the position and velocity deviations, in the coordinates' units^-2 and (s/unit)^2,
``R = r I`` on the inputs', in their units^-2; a scenario file's ``[inversion]``
``tracking_q_weight``, ``tracking_v_weight``, ``tracking_r``, ``Scenario.tracking``)
and the final cost the stationary LQR's at the end's rest pose
(``P_N`` of the discrete algebraic Riccati equation), is the backward Riccati
recursion::

    K_i = (R + B_i^T P_{i+1} B_i)^-1 B_i^T P_{i+1} A_i
    P_i = Q + A_i^T P_{i+1} (A_i - B_i K_i)

and the control law, at ``t_i`` with the measured ``x_i``, holds on ``[t_i, t_{i+1}]``::

    u_i = u^ff_{i+1} - K_i W_i^T (x_i - x^d_i)

The gains are computed once, before the run (a table of ``N`` matrices ``l x 2 n``);
each step is a table lookup and one matrix-vector product. On a plant of the compiled
backend the whole loop runs in C (``sv_track``: the desired motion, the feedforward and
the gains as tables the C loop reads, no Python per step); on any other plant (the VM's,
MuJoCo) it is stepped from Python. The feedforward is first
order in ``h`` (Backward Euler against the plant's RK4), so the tracking error is too;
the feedback keeps it from growing along the unstable zero dynamics, which the
feedforward alone (open loop) cannot.

The result is a :class:`~servoctc.SimulationResult` with the columns of ``simulate``
(``qd``, ``yd`` are the inverse's desired motion, ``u`` the applied input, ``lam_d`` the
inverse's multipliers; no Newton iterations); ``info.controller`` (``result.json``'s
``controller``) records the feedforward (method, step, horizon, its summary) and the
feedback (weights, the gains' range).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import scipy.linalg

from .._core.errors import ConfigError, SimulationError
from .._core.status import Status
from ..control.controller import DesiredState, StepSolution
from ..control.diagnostics import plant_failure
from ..control.options import TrackingOptions
from ..control.plant import BaumgartePlant, native_tracking_loop
from ..simulation.trace import Trace
from .invert import invert
from .result import FeedforwardResult

if TYPE_CHECKING:
    from ..control.plant import Plant
    from ..scenario.scenario import Scenario
    from ..simulation.result import SimulationResult

__all__ = ["TrackingGains", "TrackingOptions", "track", "tracking_gains"]


@dataclass(frozen=True, eq=False)
class TrackingGains:
    """The feedback of the tracking loop: ``K[i]`` (``l x 2 n``, acting on
    ``[q - q^d_i; qdot - qdot^d_i]``) for the steps ``i = 0 .. N - 1``."""

    K: np.ndarray
    options: TrackingOptions
    design_plant: dict[str, Any]

    def describe(self) -> dict[str, Any]:
        norms = np.linalg.norm(self.K, ord=2, axis=(1, 2))
        return {
            "type": "time-varying LQR about the inverse's desired motion",
            "law": "u_i = u_ff[i+1] - K_i (x_i - x_d[i])",
            "weights": self.options.to_dict(),
            "design_plant": self.design_plant,
            "steps": int(self.K.shape[0]),
            "gain_norm": [float(norms.min()), float(norms.max())],
        }


def _design_plant(scenario: Scenario) -> BaumgartePlant:
    return BaumgartePlant(
        scenario.model, scenario.baumgarte, substeps=scenario.substeps, backend="vm"
    )


def tracking_gains(
    scenario: Scenario, ff: FeedforwardResult, options: TrackingOptions | None = None
) -> TrackingGains:
    """The time-varying LQR gains along ``ff`` on ``scenario``'s Baumgarte plant (the
    module docstring), designed whatever plant the loop will run, with the weights
    ``options`` (default ``scenario.tracking``: a scenario file's ``[inversion]``
    ``tracking_*`` keys, else :class:`TrackingOptions`'s defaults)."""
    opts = scenario.tracking if options is None else options
    if not isinstance(opts, TrackingOptions):
        raise ConfigError(
            f"tracking_gains: options={opts!r} is invalid; expected a "
            "servoctc.inversion.TrackingOptions"
        )
    md, h = scenario.model, ff.h
    n, l = md.n, md.l
    N = len(ff) - 1
    plant = _design_plant(scenario)
    X, U = ca.MX.sym("x", 2 * n), ca.MX.sym("u", l)
    q1, v1 = plant.step_function(X[:n], X[n:], U, h)
    nxt = ca.vertcat(q1, v1)
    lin = ca.Function("plant_linearised", [X, U], [ca.jacobian(nxt, X), ca.jacobian(nxt, U)])
    Xd = np.hstack([ff.q, ff.qdot])  # (N + 1) x 2n
    A_all, B_all = lin.map(N + 1)(Xd.T, np.vstack([ff.u[1:], ff.u[-1:]]).T)
    A_all = np.asarray(A_all, dtype=float).reshape(2 * n, N + 1, 2 * n)  # [:, i] = A_i
    B_all = np.asarray(B_all, dtype=float).reshape(2 * n, N + 1, l)
    W = [_manifold_basis(md, q) for q in ff.q]
    d = W[0].shape[1] // 2
    Q = np.diag(np.r_[np.full(d, opts.q_weight), np.full(d, opts.v_weight)])
    R = opts.r * np.eye(l)
    # the final cost: the stationary LQR at the last row (at rest, the end's pose)
    Ar, Br = W[N].T @ A_all[:, N, :] @ W[N], W[N].T @ B_all[:, N, :]
    try:
        P = scipy.linalg.solve_discrete_are(Ar, Br, Q, R)
    except (np.linalg.LinAlgError, ValueError):
        P = Q.copy()
    K = np.empty((N, l, 2 * n))
    for i in range(N - 1, -1, -1):
        Ai = W[i + 1].T @ A_all[:, i, :] @ W[i]
        Bi = W[i + 1].T @ B_all[:, i, :]
        PB = P @ Bi
        Ki = np.linalg.solve(R + Bi.T @ PB, PB.T @ Ai)
        P = Q + Ai.T @ P @ (Ai - Bi @ Ki)
        P = 0.5 * (P + P.T)
        K[i] = Ki @ W[i].T
    return TrackingGains(K, opts, plant.describe())


def _manifold_basis(md: Any, q: np.ndarray) -> np.ndarray:
    """``blkdiag(N, N)``, ``N`` an orthonormal basis of ``null(Phi_q(q))``."""
    N = scipy.linalg.null_space(md.Phi_q(q)) if md.m else np.eye(md.n)
    return scipy.linalg.block_diag(N, N)


def track(
    scenario: Scenario,
    ff: FeedforwardResult | None = None,
    *,
    plant: Plant | None = None,
    options: TrackingOptions | None = None,
    gains: TrackingGains | None = None,
) -> SimulationResult:
    """Run ``scenario`` in the two-degree-of-freedom loop (module docstring): ``ff``
    (default: ``invert(scenario, "optimal")``, with the scenario's weights
    ``scenario.optimal_weights``, for ``inversion = "optimal"``, else ``invert(scenario)``)
    as feedforward, the time-varying LQR ``gains``
    (default :func:`tracking_gains` with ``options``, by default ``scenario.tracking``)
    as feedback, on ``plant`` (default
    ``scenario.plant()``: the Baumgarte plant on the scenario's backend, or MuJoCo),
    from the scenario's actual initial state ``q0``, ``qdot0``.

    Raises :class:`~servoctc.SimulationError` if the plant fails (with the rows so far
    as ``exc.result``)."""
    if ff is None:  # a scenario's own method over the horizon, else the stable inverse
        ff = invert(scenario, "optimal" if scenario.inversion == "optimal" else "stable")
    if not isinstance(ff, FeedforwardResult):
        raise ConfigError(f"track: ff must be a FeedforwardResult, got {type(ff).__name__}")
    md, h = scenario.model, ff.h
    if ff.coordinates != md.coordinates or ff.inputs != tuple(md.input_names):
        raise ConfigError(
            "track: the feedforward was computed on another model "
            f"({list(ff.coordinates)}, {list(ff.inputs)})"
        )
    gains = tracking_gains(scenario, ff, options) if gains is None else gains
    N = len(ff) - 1
    if gains.K.shape != (N, md.l, 2 * md.n):
        raise ConfigError(
            f"track: gains for {gains.K.shape[0]} steps; the feedforward has {N} steps"
        )
    plant = scenario.plant() if plant is None else plant
    q = np.array(scenario.q0, dtype=float)
    qdot = np.array(scenario.qdot0, dtype=float)
    plant.model.check_state(q, qdot, tol=1e-8, label="initial state q0")
    feedforward = {"method": ff.method, "h": ff.h, "t_final": ff.t_final, **ff.to_dict()}
    native = native_tracking_loop(plant)
    info = {
        "controller": {
            "type": "TrackingLoop",
            "h": h,
            "feedforward": feedforward,
            "feedback": gains.describe(),
            # where the loop runs: in the compiled backend's C, or stepped from Python
            "loop": "compiled" if native is not None else "stepped",
        },
        "plant": _describe(plant),
        "scenario": scenario.to_dict(),
        "phases": list(scenario.phases),
        "plot_hints": dict(scenario.plot_hints),
    }
    trace = Trace(md, plant.model, scenario.reference, ff.t, info)
    Xd = np.hstack([ff.q, ff.qdot])
    if native is not None:
        return _track_native(native, trace, ff, gains, Xd, q, qdot)
    for i in range(N + 1):
        t0 = time.perf_counter()
        desired = DesiredState(ff.q[i], ff.qdot[i], ff.u[i], ff.lam[i])
        trace.state(i, q, qdot, desired)
        j = min(i + 1, N)
        u = ff.u[j] - gains.K[min(i, N - 1)] @ (np.r_[q, qdot] - Xd[i])
        sol = StepSolution(
            float(ff.t[j]),
            DesiredState(ff.q[j], ff.qdot[j], u, ff.lam[j]),
            0,
            0.0,
            time.perf_counter() - t0,
            0,
            0,
        )
        trace.step(i, sol)
        if i < N:
            try:
                q, qdot = plant.step(q, qdot, u, h)
            except SimulationError as exc:
                err = plant_failure(str(exc), (i + 1) * h)
                err.result = trace.result(i + 1, "failed", str(err))
                raise err from None
            trace.counters["plant_steps"] += 1
    return trace.result(N + 1, "success", f"completed {N} steps of h = {h:g} s (tracking)")


def _track_native(
    native: Any,
    trace: Trace,
    ff: FeedforwardResult,
    gains: TrackingGains,
    Xd: np.ndarray,
    q: np.ndarray,
    qdot: np.ndarray,
) -> SimulationResult:
    """The loop of :func:`track` in the backend (``sv_track``), its rows copied into
    ``trace``: the result, or the plant's error, as the stepped loop gives them (to
    round-off: the same control law, summed in C)."""
    N, h = len(ff) - 1, ff.h
    n, l = q.size, ff.u.shape[1]
    Q, Qdot = np.empty((N + 1, n)), np.empty((N + 1, n))
    Q[0], Qdot[0] = q, qdot
    U, tstep = np.empty((N + 1, l)), np.empty(N + 1)
    tables = (np.ascontiguousarray(a, dtype=float) for a in (Xd, ff.u, gains.K))
    k, status = native.run(N, h, *tables, Q, Qdot, U, tstep)
    trace.Q[:k], trace.Qdot[:k] = Q[:k], Qdot[:k]
    trace.Qd[:k], trace.Yd[:k] = ff.q[:k], ff.qdot[:k]
    trace.U[:k], trace.Lam[:k] = U[:k], ff.lam[np.minimum(np.arange(k) + 1, N)]
    trace.resid[:k], trace.tstep[:k] = 0.0, tstep[:k]
    c = trace.counters
    c["controller_steps"] = k
    if status is not Status.OK:
        c["plant_steps"] = k - 1
        err = plant_failure(status, k * h)
        err.result = trace.result(k, "failed", str(err))
        raise err
    c["plant_steps"] = N
    return trace.result(N + 1, "success", f"completed {N} steps of h = {h:g} s (tracking)")


def _describe(plant: Any) -> dict[str, Any]:
    describe = getattr(plant, "describe", None)
    return describe() if callable(describe) else {"type": type(plant).__name__}
