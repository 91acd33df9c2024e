r"""The delay and lag margins of the sampled closed loop, predicted and simulated.

The one-step map of :mod:`servoctc.analysis.closed_loop_map` is linearised at the
equilibrium of a pose into its pieces (exact, from the symbolic model: the controller's
root by the implicit function theorem, the plant's RK4 step by AD)::

    dz_{i+1} = Z_m dm_i + Z_d dd_i        the controller: measurement m, desired state d
    ds_{i+1} = P_s ds_i + P_u dw_i        the plant: true state s = (q, qdot), input w

and the loop of :mod:`servoctc.control.realism` is assembled from them with the states of
its delay lines and filters (timing as drawn there): a measurement delay of ``K``
samples (``m_i = s_{i-K}``), an actuator dead time of ``k`` samples (the command
``c_i = u`` rows of ``z_{i+1}``, the actuator acting on ``c_{i-k}``) and first-order lags
``y_{i+1} = A y_i + (I - A) c_{i-k}`` with ``A = diag(exp(-h / tau_j))`` (``w_i =
y_{i+1}``)::

    x_i = [s_i, d_i, s_{i-1} .. s_{i-K}, c_{i-1} .. c_{i-k}, y_i]     4n + 2n K + l k + l

Its spectral radius per step decides the stability of the real loop at the pose
(:func:`analyze_delay`; ``K = k = 0``, no lag: the radius of
:func:`~servoctc.analysis.stability.analyze`, a test checks it). Rate limits,
saturation, noise and quantisation are not linear; they are not in the map.

* :func:`delay_margin`: the largest ``K`` such that every delay ``0 .. K`` is stable
  (``None`` if the loop is unstable without delay);
* :func:`lag_margin`: the largest time constant ``tau`` (s) of the given inputs' lag such
  that every ``tau' <= tau`` is stable (a scan, then bisection on the first crossing);
* :func:`simulated_delay_margin`, :func:`simulated_lag_margin`: the same found by
  nonlinear simulation of the loop (the task frozen at the pose, the robot started
  off it), a run counting as unstable when it fails or its servo error grows
  (:func:`grows`).

Units: SI; the radius is per control step ``h``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from .._core.errors import ConfigError, ConvergenceError, ModelError, SimulationError
from ..control.gains import gain_matrix
from ..control.realism import ActuatorOptions, SensorOptions, real_plant
from ..trajectories import Reference
from .closed_loop_map import ClosedLoopMap
from .equilibrium import Equilibrium, equilibrium
from .stability import resolve_pose

if TYPE_CHECKING:
    from ..scenario.scenario import Scenario
    from ..simulation.result import SimulationResult

__all__ = [
    "DelayAnalysis",
    "LoopBlocks",
    "PoseLinearisation",
    "actuator_lags",
    "analyze_delay",
    "delay_margin",
    "grows",
    "lag_margin",
    "linearise",
    "simulate_at_pose",
    "simulated_delay_margin",
    "simulated_lag_margin",
]


@dataclass(frozen=True)
class LoopBlocks:
    """The linearised pieces of the loop at a fixed point (see the module doc):
    ``Zm``, ``Zd`` (nz x 2n) the controller's root against the measurement and the
    desired state, ``Ps`` (2n x 2n), ``Pu`` (2n x l) the plant step's."""

    Zm: np.ndarray
    Zd: np.ndarray
    Ps: np.ndarray
    Pu: np.ndarray
    n: int
    l: int


def _blocks_function(cmap: ClosedLoopMap) -> ca.Function:
    ctrl, plant, md = cmap.controller, cmap.plant, cmap.model
    n, l = md.n, md.l
    Z = ca.MX.sym("z", ctrl.nz)
    Mq, Mv = ca.MX.sym("qm", n), ca.MX.sym("vm", n)  # the measurement
    Dq, Dv = ca.MX.sym("qd", n), ca.MX.sym("yd", n)  # the desired state
    S, U, P = ca.MX.sym("s", 2 * n), ca.MX.sym("u", l), ca.MX.sym("p", md.l_g)
    KP, KD = ca.MX.sym("KP", n, n), ca.MX.sym("KD", n, n)
    F = ctrl.residual_function(Z, Dq, Dv, Mq, Mv, P, KP, KD, cmap.h)
    Fz = ca.jacobian(F, Z)
    Zm = -ca.solve(Fz, ca.jacobian(F, ca.vertcat(Mq, Mv)))
    Zd = -ca.solve(Fz, ca.jacobian(F, ca.vertcat(Dq, Dv)))
    q1, v1 = plant.step_function(S[:n], S[n:], U, cmap.h)
    nxt = ca.vertcat(q1, v1)
    return ca.Function(
        "loop_blocks",
        [Z, Mq, Mv, Dq, Dv, S, U, P, KP, KD],
        [Zm, Zd, ca.jacobian(nxt, S), ca.jacobian(nxt, U), F],
    )


@dataclass(eq=False)
class PoseLinearisation:
    """The loop linearised at the equilibrium of one pose: :attr:`blocks`, and the
    augmented map and its radius for any delay, dead time and lag
    (:meth:`matrix`, :meth:`radius`)."""

    pose: Any
    equilibrium: Equilibrium
    blocks: LoopBlocks
    h: float
    input_names: tuple[str, ...]
    _cache: dict = field(default_factory=dict, repr=False)

    def lag_coefficients(self, time_constant: float | Mapping[str, float]) -> np.ndarray:
        """``a_j = exp(-h / tau_j)`` per input (0 where ``tau_j = 0``): a number for every
        input or a table per input (:class:`~servoctc.control.realism.ActuatorOptions`)."""
        tau = _per_input(time_constant, self.input_names)
        return np.array([math.exp(-self.h / t) if t > 0 else 0.0 for t in tau])

    def size(self, delay: int = 0, dead_time: int = 0, time_constant: Any = 0.0) -> int:
        """The states of :meth:`matrix`: ``4n + 2n K + l k`` and one per lagged input."""
        K, k = _steps("delay", delay), _steps("dead_time", dead_time)
        nl = int(np.count_nonzero(self.lag_coefficients(time_constant) > 0))
        return 4 * self.blocks.n + 2 * self.blocks.n * K + self.blocks.l * k + nl

    def matrix(self, delay: int = 0, dead_time: int = 0, time_constant: Any = 0.0) -> np.ndarray:
        """The augmented map ``x_{i+1} = A x_i`` (see the module doc)."""
        K, k = _steps("delay", delay), _steps("dead_time", dead_time)
        b = self.blocks
        n2, l = 2 * b.n, b.l
        a = self.lag_coefficients(time_constant)
        lagged = np.flatnonzero(a > 0)
        nl = lagged.size
        size = self.size(K, k, time_constant)
        A = np.zeros((size, size))
        S, D = slice(0, n2), slice(n2, 2 * n2)

        def sline(j: int) -> slice:  # s_{i-j}, j = 1..K
            o = 2 * n2 + (j - 1) * n2
            return slice(o, o + n2)

        def cline(j: int) -> slice:  # c_{i-j}, j = 1..k
            o = 2 * n2 + n2 * K + (j - 1) * l
            return slice(o, o + l)

        Y = slice(size - nl, size)
        m = S if K == 0 else sline(K)  # the measurement's columns
        Zu_m, Zu_d = b.Zm[n2 : n2 + l], b.Zd[n2 : n2 + l]
        # the desired state: d_{i+1} = Zd_m m_i + Zd_d d_i
        A[D, m] += b.Zm[:n2]
        A[D, D] += b.Zd[:n2]
        # the command c_i = Zu_m m_i + Zu_d d_i, as a row block E (l x size)
        C = np.zeros((l, size))
        C[:, m] += Zu_m
        C[:, D] += Zu_d
        E = C if k == 0 else _select(size, cline(k), l)  # what the actuator acts on
        # the input w_i = a y_i + (1 - a) e_i (a = 0: e_i), per input
        W = E * (1.0 - a)[:, None]
        if nl:
            W[lagged, Y] += np.diag(a[lagged])
            A[Y] = W[lagged]  # y_{i+1} = w_i for the lagged inputs
        A[S, S] += b.Ps
        A[S] += b.Pu @ W
        for j in range(1, K + 1):  # the measurement line: s_{i-j+1} -> s_{i-j}
            A[sline(j), S if j == 1 else sline(j - 1)] = np.eye(n2)
        for j in range(1, k + 1):  # the command line
            A[cline(j)] = C if j == 1 else _select(size, cline(j - 1), l)
        return A

    def radius(self, delay: int = 0, dead_time: int = 0, time_constant: Any = 0.0) -> float:
        """The spectral radius per step of :meth:`matrix`."""
        key = (int(delay), int(dead_time), tuple(self.lag_coefficients(time_constant)))
        if key not in self._cache:
            A = self.matrix(delay, dead_time, time_constant)
            self._cache[key] = float(np.max(np.abs(np.linalg.eigvals(A))))
        return self._cache[key]


def _select(size: int, cols: slice, l: int) -> np.ndarray:
    E = np.zeros((l, size))
    E[:, cols] = np.eye(l)
    return E


def _steps(key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ConfigError(f"delay analysis: {key}={value!r} is invalid; expected an integer >= 0")
    return int(value)


def _per_input(value: Any, names: Sequence[str]) -> np.ndarray:
    if isinstance(value, Mapping):
        out = np.zeros(len(names))
        for k, t in value.items():
            if k not in names:
                raise ConfigError(
                    f"delay analysis: time_constant[{k!r}] names an unknown input; the "
                    f"model's inputs are {list(names)}"
                )
            out[list(names).index(k)] = float(t)
    else:
        out = np.full(len(names), float(value))
    if not np.all(np.isfinite(out)) or np.any(out < 0):
        raise ConfigError(f"delay analysis: time_constant={value!r} is invalid; expected s >= 0")
    return out


def linearise(
    scenario: Scenario,
    pose: Any = "start",
    *,
    KP: Any = None,
    KD: Any = None,
    closed_loop: ClosedLoopMap | None = None,
) -> PoseLinearisation:
    """The loop of ``scenario`` linearised at the equilibrium of ``pose`` (``"start"``,
    ``"final"`` or a time, as :func:`~servoctc.analysis.stability.analyze`)."""
    label, T = resolve_pose(scenario, pose)
    if closed_loop is None:
        scenario.model.require_square("the delay analysis")
        gains = {k: v for k, v in (("KP", KP), ("KD", KD)) if v is not None}
        closed_loop = ClosedLoopMap(scenario.replace(**gains).controller(), scenario.plant())
    cmap = closed_loop
    md = cmap.model
    n = md.n
    p = scenario.reference(T)
    eq = equilibrium(md, p, scenario.qd0, function=cmap.static_function)
    x, z = cmap.equilibrium_point(eq)
    KPm = cmap.controller.KP if KP is None else gain_matrix(KP, n, "KP")
    KDm = cmap.controller.KD if KD is None else gain_matrix(KD, n, "KD")
    fn = _blocks_function(cmap)
    Zm, Zd, Ps, Pu, F = (
        np.array(a, dtype=float)
        for a in fn(
            z, x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :], x[: 2 * n], eq.u, eq.p, KPm, KDm
        )
    )
    if not np.max(np.abs(F)) <= 1e-6:
        raise ModelError(
            "delay analysis: the equilibrium is not a root of eq. (8) "
            f"(||F||_inf = {np.max(np.abs(F)):.3g})"
        )
    blocks = LoopBlocks(Zm, Zd, Ps, Pu, n, md.l)
    return PoseLinearisation(label, eq, blocks, cmap.h, tuple(md.input_names))


def _linearised(
    scenario: Scenario, pose: Any, KP: Any, KD: Any, given: PoseLinearisation | None
) -> PoseLinearisation:
    """``given``, or :func:`linearise` of the scenario at ``pose`` with the gains."""
    return linearise(scenario, pose, KP=KP, KD=KD) if given is None else given


@dataclass(frozen=True)
class DelayAnalysis:
    """The spectral radius of the real loop's linearised map at a pose."""

    pose: Any
    delay_steps: int
    dead_time_steps: int
    time_constant: dict[str, float]
    spectral_radius: float
    h: float
    size: int

    @property
    def stable(self) -> bool:
        return bool(self.spectral_radius < 1.0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "pose": self.pose,
            "delay_steps": self.delay_steps,
            "dead_time_steps": self.dead_time_steps,
            "time_constant": dict(self.time_constant),
            "spectral_radius": self.spectral_radius,
            "stable": self.stable,
            "h": self.h,
            "states": self.size,
        }


def analyze_delay(
    scenario: Scenario,
    pose: Any = "start",
    *,
    delay: int = 0,
    dead_time: int = 0,
    time_constant: Any = 0.0,
    KP: Any = None,
    KD: Any = None,
    linearisation: PoseLinearisation | None = None,
) -> DelayAnalysis:
    """The spectral radius of ``scenario``'s loop at ``pose`` with ``delay`` samples of
    measurement delay, ``dead_time`` samples of actuator dead time and first-order
    actuator lags ``time_constant`` (s; a number for every input or a table)."""
    lin = _linearised(scenario, pose, KP, KD, linearisation)
    tau = _per_input(time_constant, lin.input_names)
    return DelayAnalysis(
        lin.pose,
        int(delay),
        int(dead_time),
        {nm: float(t) for nm, t in zip(lin.input_names, tau, strict=True) if t > 0},
        lin.radius(delay, dead_time, time_constant),
        lin.h,
        lin.size(delay, dead_time, time_constant),
    )


def delay_margin(
    scenario: Scenario,
    pose: Any = "start",
    *,
    max_delay: int = 100,
    dead_time: int = 0,
    time_constant: Any = 0.0,
    KP: Any = None,
    KD: Any = None,
    linearisation: PoseLinearisation | None = None,
) -> int | None:
    """The largest ``K`` such that the loop is stable with every measurement delay
    ``0 .. K`` samples; ``None`` if it is unstable without delay, ``max_delay`` if it is
    stable up to it."""
    lin = _linearised(scenario, pose, KP, KD, linearisation)
    for K in range(_steps("max_delay", max_delay) + 1):
        if not lin.radius(K, dead_time, time_constant) < 1.0:
            return None if K == 0 else K - 1
    return int(max_delay)


def lag_margin(
    scenario: Scenario,
    pose: Any = "start",
    *,
    inputs: Sequence[str] | None = None,
    delay: int = 0,
    dead_time: int = 0,
    time_constant: Any = 0.0,
    tau_max: float = 1.0,
    scan: int = 100,
    rtol: float = 1e-3,
    KP: Any = None,
    KD: Any = None,
    linearisation: PoseLinearisation | None = None,
) -> float | None:
    """The largest time constant ``tau`` (s) of a first-order lag on ``inputs`` (default
    all) such that every ``tau' <= tau`` keeps the loop stable: a scan of ``scan`` equal
    steps up to ``tau_max``, then bisection on the first crossing to ``rtol``. ``None`` if
    the loop is unstable without lag, ``tau_max`` (``inf`` is not claimed) if it stays
    stable up to it. With ``delay`` samples of measurement delay, ``dead_time`` samples of
    actuator dead time, and the lags ``time_constant`` (s, a number for every input or a
    table) on the other inputs (those of ``inputs`` take the scanned ``tau``)."""
    lin = _linearised(scenario, pose, KP, KD, linearisation)
    names = lin.input_names if inputs is None else tuple(inputs)
    for nm in names:
        if nm not in lin.input_names:
            raise ConfigError(
                f"lag_margin: input {nm!r} is unknown; the model's inputs are "
                f"{list(lin.input_names)}"
            )

    base = dict(zip(lin.input_names, _per_input(time_constant, lin.input_names), strict=True))

    def stable(tau: float) -> bool:
        return lin.radius(delay, dead_time, {**base, **dict.fromkeys(names, tau)}) < 1.0

    if not stable(0.0):
        return None
    lo = 0.0
    for j in range(1, scan + 1):
        tau = tau_max * j / scan
        if not stable(tau):
            hi = tau
            break
        lo = tau
    else:
        return float(tau_max)
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return float(lo)


def actuator_lags(scenario: Scenario) -> tuple[int, dict[str, float]]:
    """``(dead_time, time_constant)``: the scenario's ``[actuator_dynamics]`` as the linear
    loop takes them, its dead time in samples and its lags per input (s, those > 0; a
    number applies to the options' ``inputs``, default all, as
    :class:`~servoctc.control.realism.Actuators` applies it); ``(0, {})`` without
    actuator dynamics. Rate limits and saturation are not linear: not in the map."""
    a = scenario.actuator_dynamics
    if a is None:
        return 0, {}
    names = scenario.model.input_names
    if isinstance(a.time_constant, Mapping):
        tau = {k: float(t) for k, t in a.time_constant.items()}
    else:
        on = names if a.inputs is None else a.inputs
        tau = dict.fromkeys(on, float(a.time_constant))
    return int(a.dead_time_steps), {k: t for k, t in tau.items() if t > 0}


# -- simulated margins ------------------------------------------------------------------------
def simulate_at_pose(
    scenario: Scenario,
    pose: Any = "start",
    *,
    sensor: SensorOptions | None = None,
    actuators: ActuatorOptions | None = None,
    t_final: float = 40.0,
    offset: Any = None,
    excite: float = 1e-3,
) -> SimulationResult | None:
    """The nonlinear loop with the task frozen at ``pose``: the desired start at the
    pose's equilibrium ``q*``, the robot ``offset`` away from it (default none) and moved
    by ``excite`` (m, largest entry) along a fixed pseudo-random direction of the
    constraint manifold, so that every mode is excited (a symmetric offset such as the
    scenarios' 3 cm drop leaves the connector's swing at rest), then put back on
    ``phi = 0`` by Gauss-Newton; run for
    ``t_final`` s with the given sensor and actuator dynamics. A run that fails (a step
    does not converge, the plant state leaves the finite numbers) is returned with its
    rows so far and ``status == "failed"``."""
    from ..simulation.simulate import simulate

    label, T = resolve_pose(scenario, pose)
    md = scenario.model
    p = scenario.reference(T)
    eq = equilibrium(md, p, scenario.qd0)
    d = np.zeros(md.n) if offset is None else md.coordinate_vector(offset, "offset")
    q0 = eq.q + d
    if excite:
        import scipy.linalg  # this path only: `servoctc run` imports no scipy

        N = scipy.linalg.null_space(md.Phi_q(q0))
        v = N @ np.random.default_rng(20100607).standard_normal(N.shape[1])
        q0 = q0 + excite * v / np.abs(v).max()
        for _ in range(50):
            r = md.phi(q0)
            if np.abs(r).max() <= 1e-14:
                break
            q0 = q0 - np.linalg.lstsq(md.Phi_q(q0), r, rcond=None)[0]
    ref = Reference(dict(zip(md.output_names, (float(x) for x in p), strict=True)))
    plant = real_plant(scenario.plant(), sensor, actuators)
    try:
        res = simulate(
            md,
            scenario.controller(),
            plant,
            ref,
            t_final=t_final,
            q0=q0,
            qd0=eq.q,
            info={"pose": label},
        )
    except (ConvergenceError, SimulationError) as exc:
        return getattr(exc, "result", None)
    return res


def grows(
    result: SimulationResult | None,
    window: float = 5.0,
    limit: float = 1.0,
    floor: float = 1e-8,
) -> bool:
    """Whether a run at a pose (:func:`simulate_at_pose`) diverged: it failed (``None`` or
    ``status == "failed"``),
    the largest deviation of the true state from the pose, ``max_k |q_k - q*_k|`` (m),
    exceeds ``limit``, or its largest value over the last ``window`` s exceeds that over
    the ``window`` s ending at half of the run (it grows instead of decaying) and
    ``floor`` (m; below it the run has converged to round-off and the Newton tolerance). The
    deviation, not only the servo error: the connector's swing, an internal motion the
    servo errors hardly see, is the paper's least-damped mode."""
    if result is None or not result.success:
        return True
    E = np.max(np.abs(result.q - result.qd[0]), axis=1)
    if not np.all(np.isfinite(E)) or E.max() > limit:
        return True
    t, T = result.t, float(result.t[-1])
    late = E[t > T - window].max()
    mid = E[(t > T / 2 - window) & (t <= T / 2)].max()
    return bool(late > mid and late > floor)


def simulated_delay_margin(
    scenario: Scenario,
    pose: Any = "start",
    *,
    max_delay: int = 30,
    t_final: float = 40.0,
    window: float = 5.0,
) -> int | None:
    """The largest ``K`` whose runs with the delays ``0 .. K`` do not diverge
    (:func:`simulate_at_pose`, :func:`grows`): one less than the smallest delay whose run
    diverges; ``None`` if the run without delay diverges."""
    for K in range(_steps("max_delay", max_delay) + 1):
        run = simulate_at_pose(scenario, pose, sensor=SensorOptions(delay_steps=K), t_final=t_final)
        if grows(run, window):
            return None if K == 0 else K - 1
    return int(max_delay)


def simulated_lag_margin(
    scenario: Scenario,
    pose: Any = "start",
    *,
    inputs: Sequence[str] | None = None,
    taus: Sequence[float] = (),
    t_final: float = 40.0,
    window: float = 5.0,
) -> float | None:
    """The largest of the increasing time constants ``taus`` (s) whose runs (the lag on
    ``inputs``, default all) and those of all smaller ones do not diverge; ``None`` if the
    first diverges."""
    names = scenario.model.input_names if inputs is None else tuple(inputs)
    best = None
    for tau in taus:
        opts = ActuatorOptions(time_constant=dict.fromkeys(names, float(tau)))
        if grows(simulate_at_pose(scenario, pose, actuators=opts, t_final=t_final), window):
            return best
        best = float(tau)
    return best
