"""Gain design on the linearised closed loop, and the comparison of runs.

:func:`tune` searches diagonal gains ``K_P, K_D`` that minimise the largest
physical spectral radius of the one-step map (:mod:`servoctc.analysis`) over a
grid of constant poses covering the task's workspace (:func:`~servoctc.analysis.pose_grid`).
The search is a coordinate search over a logarithmic set of values per gain
(objective ``max rho + 0.1 mean rho`` over the grid), started from the scenario's
gains; the equilibria are solved once, each objective evaluation is one exact
Jacobian and one ``eig`` per pose.

The designed gains are written as a gains file (:mod:`servoctc.scenario.gains_file`:
:class:`GainSet`, :func:`read_gains`, :func:`write_gains`, importable from here too).

:func:`compare_runs` tabulates runs with the metrics of
:mod:`servoctc.simulation.metrics` (:func:`~servoctc.simulation.metrics.comparison_row`;
:func:`settling_time` is that module's, importable from here too).
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError, ModelError
from .._version import __version__
from ..control.controller import gain_matrix
from ..scenario.gains_file import GainSet, matrix_entries, read_gains, write_gains
from ..simulation.metrics import comparison_row, settling_time
from .closed_loop_map import ClosedLoopMap
from .equilibrium import equilibrium
from .stability import pose_grid, resolve_pose

if TYPE_CHECKING:
    from ..scenario.scenario import Scenario

__all__ = [
    "GainSet",
    "TuningResult",
    "compare_runs",
    "grid_spectral_radii",
    "read_gains",
    "settling_time",
    "tune",
    "write_gains",
]


# -- design -----------------------------------------------------------------------------
def _closed_loop(scenario: Scenario) -> ClosedLoopMap:
    """The one-step map of the scenario's loop: its controller and plant."""
    return ClosedLoopMap(scenario.controller(), scenario.plant())


def _grid_points(
    scenario: Scenario, cmap: ClosedLoopMap, grid: np.ndarray, guess: Any = None
) -> list:
    """The equilibria of the poses of ``grid`` (rows of ``p``), each from the previous
    one's (the first from ``guess``, default the scenario's desired start ``qd0``), with
    the one-step map's rest point of each."""
    pts, guess = [], scenario.qd0 if guess is None else guess
    for p in grid:
        eq = equilibrium(scenario.model, p, guess, function=cmap.static_function)
        guess = eq.q
        pts.append((eq, *cmap.equilibrium_point(eq)))
    return pts


def _radii(cmap: ClosedLoopMap, pts: list, KP: np.ndarray, KD: np.ndarray) -> np.ndarray:
    """Whole-map spectral radius per pose (the Baumgarte part is gain-independent and
    smaller, so this is the physical radius wherever that exceeds it)."""
    return np.array(
        [np.max(np.abs(np.linalg.eigvals(cmap.jacobian(x, z, eq.p, KP, KD)))) for eq, x, z in pts]
    )


def grid_spectral_radii(
    scenario: Scenario, KP: Any = None, KD: Any = None, *, levels: int = 3
) -> np.ndarray:
    """Spectral radius of the one-step map at every pose of ``pose_grid(scenario, levels)``."""
    cmap = _closed_loop(scenario)
    pts = _grid_points(scenario, cmap, pose_grid(scenario, levels))
    n = scenario.model.n
    KP = scenario.KP if KP is None else gain_matrix(KP, n, "KP")
    KD = scenario.KD if KD is None else gain_matrix(KD, n, "KD")
    return _radii(cmap, pts, KP, KD)


@dataclass(frozen=True, eq=False)
class TuningResult:
    """Designed gains and the spectral radii over the design grid before and after."""

    gains: GainSet
    radius_before: np.ndarray
    radius_after: np.ndarray
    grid: np.ndarray
    evaluations: int

    @property
    def target_met(self) -> bool:
        """Whether every pose of the grid is at or below the target radius."""
        return bool(self.gains.provenance.get("target_met"))

    def to_dict(self) -> dict[str, Any]:
        return {
            "KP": matrix_entries(self.gains.KP),
            "KD": matrix_entries(self.gains.KD),
            "coordinates": list(self.gains.coordinates),
            "spectral_radius_before": [
                float(self.radius_before.min()),
                float(self.radius_before.max()),
            ],
            "spectral_radius_after": [
                float(self.radius_after.min()),
                float(self.radius_after.max()),
            ],
            "poses": int(self.grid.shape[0]),
            "evaluations": self.evaluations,
        }


def _lqr_gains(scenario: Scenario, plant: Any, eq: Any, r: float) -> tuple[np.ndarray, ...]:
    """``(K_P, K_D)`` realising a discrete LQR of the plant at ``eq`` (see the module doc)."""
    import casadi as ca
    import scipy.linalg as sl

    md, h = scenario.model, scenario.h
    n, l = md.n, md.l
    X, U = ca.MX.sym("x", 2 * n), ca.MX.sym("u", l)
    q1, v1 = plant.step_function(X[:n], X[n:], U, h)
    nxt = ca.vertcat(q1, v1)
    jac = ca.Function("plant_lin", [X, U], [ca.jacobian(nxt, X), ca.jacobian(nxt, U)])
    A, B = (np.array(a, dtype=float) for a in jac(np.r_[eq.q, np.zeros(n)], eq.u))
    Phi = md.Phi_q(eq.q)
    N = sl.null_space(Phi) if Phi.size else np.eye(n)
    W = sl.block_diag(N, N)
    Ar, Br = W.T @ A @ W, W.T @ B
    k = Ar.shape[0]
    P = sl.solve_discrete_are(Ar, Br, np.eye(k), r * np.eye(l))
    K = np.linalg.solve(r * np.eye(l) + Br.T @ P @ Br, Br.T @ P @ Ar)
    Kq, Kv = K[:, : k // 2] @ N.T, K[:, k // 2 :] @ N.T
    G = np.vstack([md.g_q(eq.q), Phi])
    V = sl.null_space(G)
    S = np.hstack([md.H(eq.q), -Phi.T, -(md.M @ V)])
    try:
        L = np.linalg.inv(S)[:l]
    except np.linalg.LinAlgError:
        raise ModelError(
            "[H, -Phi_q^T, -M V] is singular (an input drives the task's internal motion V "
            "directly, so the controller's answer to a PD force is not unique)"
        ) from None
    Lp = np.linalg.pinv(L)
    KP, KD = Lp @ Kq, Lp @ Kv
    for Kx in (KP, KD):  # round-off entries (rows the input cannot see) to exact zeros
        Kx[np.abs(Kx) < 1e-10 * np.abs(Kx).max()] = 0.0
    return KP, KD


def tune(
    scenario: Scenario,
    *,
    method: str = "lqr",
    levels: int = 2,
    samples: int = 7,
    values: Any = None,
    sweeps: int = 2,
    target: float = 0.995,
    design_poses: Any = ("start", "middle", "final"),
    r_values: Any = (3e-3, 1e-3, 5e-4),
    guess: Any = None,
) -> TuningResult:
    """Gains minimising the largest spectral radius over the workspace grid.

    ``method="lqr"``: LQR designs at each of ``design_poses`` (``"start"``,
    ``"middle"`` = ``t_final/2``, ``"final"`` or times) with each input weight in
    ``r_values`` (1/N^2 against 1/m^2 and s^2/m^2 state weights); the set whose largest
    exact radius over the grid is smallest is kept (full matrices).

    A model with a redundant input set (more inputs than servo-constraints) is refused
    (ModelError): the designs linearise Newton's square step.

    ``method="diagonal"``: ``values`` are the candidate values of every gain entry
    (default 0 and 16 values from 0.1 to 316, log-spaced; larger gains buy little
    radius and cost transient error), tried in ``sweeps`` coordinate sweeps from the
    scenario's gains; it stops early when every pose is at or below ``target``.
    Diagonal gains act on each coordinate's own error only; for the ACROBOTER they
    cannot damp the connector's horizontal swing (``x2``, the zero dynamics of the
    task) below ``|mu| ~ 0.9995`` per step, the full LQR matrices can.

    The grid is ``pose_grid(scenario, levels, samples=samples)``; its static equilibria
    are found from ``guess`` (a pose ``q``, default the scenario's desired start ``qd0``;
    :func:`~servoctc.analysis.equilibrium`). The provenance records the grid, the method,
    the radii and whether ``target`` was met.

    ``method="lqr"`` needs the linearised controller's map from a generalised force to
    the inputs (``[H, -Phi_q^T, -M V]^-1``): where an input drives the task's internal
    motion ``V`` directly (a crane's cart, the last mass of a chain) it is singular, and
    the method is refused (ModelError) in favour of ``"diagonal"``.
    """
    if method not in ("lqr", "diagonal"):
        raise ConfigError(f"tune: method={method!r} is invalid; expected 'lqr' or 'diagonal'")
    if isinstance(target, bool) or not isinstance(target, (int, float)) or not 0 < target < 1:
        raise ConfigError(
            f"tune: target={target!r} is invalid; expected a spectral radius per step in (0, 1) "
            "(a radius >= 1 is an unstable loop)"
        )
    WORK_BOUNDS["tune.sweeps"].check("tune", "sweeps", sweeps)
    scenario.model.require_square("gain design (tune)")
    cmap = _closed_loop(scenario)
    grid = pose_grid(scenario, levels, samples=samples)
    pts = _grid_points(scenario, cmap, grid, guess)
    if method == "lqr":
        KP, KD, r0, r1, evals, how = _tune_lqr(scenario, cmap, pts, design_poses, r_values, guess)
    else:
        KP, KD, r0, r1, evals, how = _tune_diagonal(scenario, cmap, pts, values, sweeps, target)
    # verify: the radii of the returned matrices, from the exact one-step map again
    r1 = _radii(cmap, pts, KP, KD)
    prov = {**_provenance(scenario, levels, samples, grid, r0, r1, target), **how}
    gains = GainSet(scenario.model.coordinates, KP, KD, scenario.h, prov)
    return TuningResult(gains, r0, r1, grid, evals)


def _tune_lqr(
    scenario: Scenario,
    cmap: ClosedLoopMap,
    pts: list,
    design_poses: Any,
    r_values: Any,
    guess: Any = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, dict[str, Any]]:
    """``(KP, KD, radii before, radii after, evaluations, provenance)`` of the best LQR
    design over ``design_poses`` x ``r_values`` (the equilibria from ``guess``, default
    ``qd0``); a ModelError when no design pose admits one."""
    md = scenario.model
    guess = scenario.qd0 if guess is None else guess
    r0 = _radii(cmap, pts, scenario.KP, scenario.KD)
    best = None
    evals = 1
    why: dict[str, str] = {}
    for pose in design_poses:
        T = scenario.t_final / 2 if pose == "middle" else resolve_pose(scenario, pose)[1]
        eq = equilibrium(md, scenario.reference(T), guess, function=cmap.static_function)
        for r in r_values:
            try:
                KP, KD = _lqr_gains(scenario, cmap.plant, eq, float(r))
            except ModelError as exc:  # the realisation: the same at every r
                why[str(pose)] = str(exc)
                break
            except np.linalg.LinAlgError:
                why[str(pose)] = f"the discrete Riccati equation has no solution for r = {r:g}"
                continue
            rad = _radii(cmap, pts, KP, KD)
            evals += 1
            if best is None or rad.max() < best[0].max():
                best = (rad, KP, KD, pose, float(r))
    if best is None:
        by: dict[str, list[str]] = {}
        for pose, text in why.items():
            by.setdefault(text, []).append(pose)
        reasons = "; ".join(
            f"at the {_and(poses)} pose{'s' if len(poses) > 1 else ''} {text}"
            for text, poses in by.items()
        )
        raise ModelError(
            f"tune: the LQR design cannot be realised through the servo-constraint controller "
            f"on model {md.name!r}: {reasons}; use method='diagonal' (servoctc tune --method "
            "diagonal)"
        )
    rad, KP, KD, pose, r = best
    how = {
        "method": (
            "discrete LQR of the plant's RK4 step on its constraint manifold (Q = I, R = r I), "
            "realised through the servo-constraint controller as K_P = L^+ K_q, K_D = L^+ K_v"
        ),
        "design_pose": pose if isinstance(pose, str) else float(pose),
        "lqr_r": r,
        "candidates": f"poses {list(design_poses)} x r {list(r_values)}",
    }
    return KP, KD, r0, rad, evals, how


def _and(words: list[str]) -> str:
    """``"a, b and c"``."""
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} and {words[-1]}"


def _tune_diagonal(
    scenario: Scenario, cmap: ClosedLoopMap, pts: list, values: Any, sweeps: int, target: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, dict[str, Any]]:
    """``(KP, KD, radii before, radii after, evaluations, provenance)`` of the coordinate
    search of diagonal gains from the scenario's."""
    n = scenario.model.n
    vals = np.r_[0.0, np.logspace(-1, 2.5, 16)] if values is None else np.asarray(values, float)
    kp, kd = np.diag(scenario.KP).copy(), np.diag(scenario.KD).copy()
    evals = 0

    def objective(kp: np.ndarray, kd: np.ndarray) -> tuple[float, np.ndarray]:
        nonlocal evals
        evals += 1
        r = _radii(cmap, pts, np.diag(kp), np.diag(kd))
        return float(r.max() + 0.1 * r.mean()), r

    best, r0 = objective(kp, kd)
    r_best = r0
    for _ in range(sweeps):
        if r_best.max() <= target:
            break
        for j in range(2 * n):
            for v in vals:
                kp2, kd2 = kp.copy(), kd.copy()
                (kp2 if j < n else kd2)[j % n] = v
                o, r = objective(kp2, kd2)
                if o < best - 1e-9:
                    best, kp, kd, r_best = o, kp2, kd2, r
    how = {
        "method": (
            "coordinate search of diagonal gains minimising max+0.1*mean of the exact "
            "one-step-map spectral radius over the pose grid"
        ),
        "start_gains": "the scenario's",
        "search": f"{sweeps} sweeps over {vals.size} values in [{vals.min():g}, {vals.max():g}]",
    }
    return np.diag(kp), np.diag(kd), r0, r_best, evals, how


def _provenance(scenario, levels, samples, grid, r0, r1, target) -> dict[str, Any]:
    return {
        "servoctc_version": __version__,
        "created_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "scenario": scenario.name,
        "grid": f"pose_grid(levels={levels}, samples={samples}): {grid.shape[0]} poses",
        "spectral_radius_before_max": float(r0.max()),
        "spectral_radius_after_max": float(r1.max()),
        "spectral_radius_after_min": float(r1.min()),
        "target": float(target),
        "target_met": bool(r1.max() <= target),
    }


# -- comparison of runs -----------------------------------------------------------------
def _last_phase(result: Any) -> tuple[float, float]:
    """``(last phase boundary, end time)`` of a run (its scenario's ``phases``)."""
    phases = result.info.phases or (0.0,)
    return float(phases[-1]), float(result.t[-1])


def compare_runs(
    results: dict[str, Any],
    *,
    settle_tol: float = 2e-3,
    window: tuple[float, float] | None = None,
) -> Any:
    """One row per named result, :func:`~servoctc.simulation.metrics.comparison_row`: max
    and final servo errors (``err_max_<out>``, ``err_final_<out>``), ``settling_time_s``
    (:func:`~servoctc.simulation.metrics.settling_time`), peak ``|u|`` per input
    (``peak_<in>``), minimum cable tension (``min_<cable>``) and the residual
    oscillation, the largest servo error in ``window`` (``resid_<out>``; ``(t_a, t_b)``
    in s, default each run's last phase: from its scenario's last phase boundary to its
    end). SI units."""
    import pandas as pd

    rows = {
        name: comparison_row(
            res, settle_tol=settle_tol, window=_last_phase(res) if window is None else window
        )
        for name, res in results.items()
    }
    return pd.DataFrame.from_dict(rows, orient="index")
