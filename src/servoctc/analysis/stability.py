r"""Stability of the sampled closed loop: the spectrum of the one-step map and its modes.

The one-step map and its exact Jacobian ``A = dx_{i+1}/dx_i`` are
:class:`~servoctc.analysis.closed_loop_map.ClosedLoopMap`'s, on the state
``x_i = [q_i, qdot_i, q^d_i, y^d_i]``; the static equilibria where it is linearised are
:func:`~servoctc.analysis.equilibrium.equilibrium`'s. This module reads the spectrum.

Decomposition of the spectrum (at an equilibrium)
-------------------------------------------------
Two families of eigenvalues do not depend on the gains:

* **Baumgarte** (``2 m``): the plant's constraint violation ``c = [Phi_q dq, Phi_q dqdot]``
  obeys ``phi'' + 2 alpha phi' + beta^2 phi = 0`` whatever ``u`` is, so ``c`` evolves on
  its own, by RK4 of that oscillator (``|mu| = exp(-alpha h)`` to RK4 accuracy:
  0.670 for the paper's ``alpha = 40``, ``h = 0.01``).
* **servo projection** (``2 (l + m)``, eigenvalue 0): every step puts ``q^d_{i+1}`` on
  ``g(q^d) = p, phi(q^d) = 0``, so the components ``G dq^d`` and ``G dy^d``
  (``G = [g_q; Phi_q]``) are forgotten after two steps (nilpotent).

The rest is the **physical** part: ``A`` restricted to the invariant subspace
``V = {Phi_q dq = 0, Phi_q dqdot = 0, G dq^d = 0, G dy^d = 0}`` (dimension
``2 (n - m) + 2 (n - l - m)``): the motion of the robot on its constraints and of the
desired motion on the task. Its spectral radius is the one that tells how fast the
loop forgets a disturbance; the whole map's radius is
``max(physical, Baumgarte)``. :class:`StabilityAnalysis` reports both and the
decomposition's consistency (``decomposition_error``).

Modes
-----
An eigenvalue ``mu`` of the per-step map corresponds to ``s = ln(mu) / h``:
frequency ``|Im s| / (2 pi)`` Hz, damping ratio ``-Re s / |s|`` and time constant
``-1 / Re s = -h / ln|mu|`` s. A negative real ``mu`` maps to the Nyquist frequency
``1 / (2 h)``. Conjugate pairs are reported once. A mode's ``shape`` gives, per
coordinate, the eigenvector's actual-position components ``dq`` scaled so that the
largest is 1, signed after turning the phase of that largest component to zero (for
an oscillatory mode the sign says in or out of phase with it; ``phase_deg`` has the
exact phases). Where ``dq`` is zero (a mode of the desired motion only), the shape is
taken from ``dq^d`` and ``shape_of`` says so.

Units: SI; eigenvalues are per control step ``h``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError, ModelError
from ..control.controller import ServoConstraintCTC
from .closed_loop_map import ClosedLoopMap
from .equilibrium import Equilibrium, equilibrium

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

    from ..scenario.scenario import Scenario
    from ..simulation.result import SimulationResult

__all__ = [
    "Mode",
    "StabilityAnalysis",
    "analyze",
    "analyze_equilibrium",
    "analyze_run",
    "pose_grid",
    "resolve_pose",
]


# -- modes and the result object --------------------------------------------------------


@dataclass(frozen=True)
class Mode:
    """One eigenvalue ``mu`` of the one-step map (a conjugate pair is one mode).

    ``kind`` is ``"physical"``, ``"baumgarte"`` or ``"full"`` (an unclassified
    eigenvalue of a linearisation along a trajectory); see :mod:`servoctc.analysis`.
    """

    eigenvalue: complex
    kind: str
    h: float
    shape: dict[str, float] = field(default_factory=dict)
    phase_deg: dict[str, float] = field(default_factory=dict)
    shape_of: str = "q"
    #: the eigenvector on the state ``[q, qdot, q^d, y^d]`` (complex, unit norm)
    vector: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def abs(self) -> float:
        return float(abs(self.eigenvalue))

    @property
    def s(self) -> complex:
        """The continuous-time equivalent ``ln(mu) / h`` (1/s)."""
        mu = self.eigenvalue
        if mu == 0:
            return complex(-math.inf, 0.0)
        return complex(np.log(complex(mu))) / self.h

    @property
    def frequency_hz(self) -> float:
        s = self.s
        return 0.0 if math.isinf(s.real) else abs(s.imag) / (2 * math.pi)

    @property
    def damping_ratio(self) -> float:
        s = self.s
        if math.isinf(s.real):
            return 1.0
        return float(-s.real / abs(s)) if abs(s) > 0 else 0.0

    @property
    def time_constant_s(self) -> float:
        """``-1 / Re s`` (s): the e-folding time of a decaying mode, negative (the
        e-folding time of the growth) for a growing one, ``inf`` on the unit circle and
        0 for ``mu = 0``."""
        s = self.s
        if math.isinf(s.real):
            return 0.0
        return -1.0 / s.real if s.real != 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        tc = self.time_constant_s
        return {
            "kind": self.kind,
            "eigenvalue": [float(self.eigenvalue.real), float(self.eigenvalue.imag)],
            "abs": self.abs,
            "frequency_hz": self.frequency_hz,
            "damping_ratio": self.damping_ratio,
            "time_constant_s": tc if math.isfinite(tc) else None,
            "shape": dict(self.shape),
            "shape_of": self.shape_of,
            "phase_deg": dict(self.phase_deg),
        }


def _shape(vec: np.ndarray, coords: tuple[str, ...]) -> tuple[dict, dict, str]:
    n = len(coords)
    part, of = vec[:n], "q"
    if np.max(np.abs(part)) < 1e-8 * max(np.max(np.abs(vec)), 1e-300):
        part, of = vec[2 * n : 3 * n], "qdes"
    k = int(np.argmax(np.abs(part)))
    if abs(part[k]) == 0:
        return dict.fromkeys(coords, 0.0), dict.fromkeys(coords, 0.0), of
    rot = part * np.exp(-1j * np.angle(part[k])) / abs(part[k])
    mag = np.abs(rot)
    ph = np.degrees(np.angle(rot))
    ph[mag < 1e-9] = 0.0
    sign = np.where(np.abs(ph) <= 90.0, 1.0, -1.0)
    shape = {c: float(round(sign[j] * mag[j], 12)) for j, c in enumerate(coords)}
    phase = {c: float(round(ph[j], 6)) for j, c in enumerate(coords)}
    return shape, phase, of


def _modes(
    vals: np.ndarray, vecs: np.ndarray, kind: str, h: float, coords: tuple[str, ...]
) -> list[Mode]:
    out = []
    for j, mu in enumerate(vals):
        if mu.imag < -1e-12 * max(1.0, abs(mu)):
            continue  # the conjugate is reported
        shape, phase, of = _shape(vecs[:, j], coords)
        vec = vecs[:, j] / np.linalg.norm(vecs[:, j])
        out.append(Mode(complex(mu), kind, h, shape, phase, of, vec))
    return out


@dataclass(frozen=True, eq=False)
class StabilityAnalysis:
    """The linearised one-step map at one point, its spectrum and modes.

    ``spectral_radius`` is that of the whole map, ``spectral_radius_physical`` that of
    its physical part (``nan`` when unclassified); ``stable`` means the whole map's
    radius is below 1. ``modes`` are sorted by ``abs`` (least damped per step first).
    ``A`` is the ``4n x 4n`` Jacobian on ``state_names``.
    """

    pose: Any
    p: dict[str, float]
    equilibrium: dict[str, float]
    inputs: dict[str, float]
    A: np.ndarray = field(repr=False)
    eigenvalues: np.ndarray = field(repr=False)
    modes: tuple[Mode, ...]
    spectral_radius: float
    spectral_radius_physical: float
    spectral_radius_baumgarte: float
    zero_eigenvalues: int
    decomposition_error: float
    h: float
    state_names: tuple[str, ...]
    classified: bool = True

    @property
    def stable(self) -> bool:
        return bool(self.spectral_radius < 1.0)

    def least_damped(self, k: int = 3, kind: str | None = "physical") -> list[Mode]:
        ms = [m for m in self.modes if kind is None or m.kind == kind or not self.classified]
        return ms[:k]

    def __repr__(self) -> str:
        return (
            f"StabilityAnalysis(pose={self.pose!r}, spectral_radius={self.spectral_radius:.6g}, "
            f"physical={self.spectral_radius_physical:.6g}, stable={self.stable})"
        )

    def to_dict(self, modes: int | None = None) -> dict[str, Any]:
        """JSON-ready: the keys of ``servoctc analyze --json`` and more."""
        ms = self.modes if modes is None else self.modes[:modes]
        return {
            "pose": self.pose,
            "spectral_radius": self.spectral_radius,
            "spectral_radius_physical": self.spectral_radius_physical,
            "spectral_radius_baumgarte": self.spectral_radius_baumgarte,
            "stable": self.stable,
            "h": self.h,
            "p": dict(self.p),
            "equilibrium": dict(self.equilibrium),
            "inputs": dict(self.inputs),
            "zero_eigenvalues": self.zero_eigenvalues,
            "decomposition_error": self.decomposition_error,
            "modes": [m.to_dict() for m in ms],
        }

    def to_pandas(self) -> pd.DataFrame:
        """One row per mode: kind, eigenvalue, abs, frequency, damping, time constant,
        and the shape weight per coordinate (columns ``shape_<coordinate>``)."""
        import pandas as pd

        rows = []
        for m in self.modes:
            row = {
                "kind": m.kind,
                "eig_real": m.eigenvalue.real,
                "eig_imag": m.eigenvalue.imag,
                "abs": m.abs,
                "frequency_hz": m.frequency_hz,
                "damping_ratio": m.damping_ratio,
                "time_constant_s": m.time_constant_s,
                "shape_of": m.shape_of,
            }
            row.update({f"shape_{c}": w for c, w in m.shape.items()})
            rows.append(row)
        return pd.DataFrame(rows)

    def plot(self, **kwargs: Any) -> Figure:
        """Eigenvalues against the unit circle (see
        :func:`servoctc.output.plotting.plot_eigenvalues`)."""
        from ..output.plotting import plot_eigenvalues

        return plot_eigenvalues(self, **kwargs)


def _analysis(
    cmap: ClosedLoopMap,
    A: np.ndarray,
    *,
    pose: Any,
    p: np.ndarray,
    q: np.ndarray,
    u: np.ndarray,
    classify: bool,
) -> StabilityAnalysis:
    md, h = cmap.model, cmap.h
    coords = md.coordinates
    vals, vecs = np.linalg.eig(A)
    rho = float(np.max(np.abs(vals)))
    if classify:
        W, C, _ = cmap.subspaces(q)
        Av = W.T @ A @ W
        pv, pvecs = np.linalg.eig(Av)
        Lc = C @ A @ np.linalg.pinv(C)
        bv = np.linalg.eigvals(Lc) if Lc.size else np.zeros(0, complex)
        nzero = A.shape[0] - pv.size - bv.size
        union = np.concatenate([pv, bv, np.zeros(nzero)])
        err = _spectrum_distance(vals, union)
        err = max(err, float(np.linalg.norm(A @ W - W @ Av)), float(np.linalg.norm(C @ A - Lc @ C)))
        modes = _modes(pv, W @ pvecs, "physical", h, coords)
        # Baumgarte modes: the full eigenvectors whose eigenvalues they are
        for mu in bv:
            if mu.imag < -1e-12:
                continue
            j = int(np.argmin(np.abs(vals - mu)))
            modes += _modes(np.array([mu]), vecs[:, [j]], "baumgarte", h, coords)
        rho_p = float(np.max(np.abs(pv))) if pv.size else 0.0
        rho_b = float(np.max(np.abs(bv))) if bv.size else 0.0
    else:
        modes = _modes(vals, vecs, "full", h, coords)
        rho_p = rho_b = float("nan")
        nzero, err = int(np.sum(np.abs(vals) < 1e-6)), float("nan")
    modes.sort(key=lambda m: -m.abs)
    return StabilityAnalysis(
        pose=pose,
        p=dict(zip(md.output_names, map(float, p), strict=True)),
        equilibrium=dict(zip(coords, map(float, q), strict=True)),
        inputs=dict(zip(md.input_names, map(float, u), strict=True)),
        A=A,
        eigenvalues=vals,
        modes=tuple(modes),
        spectral_radius=rho,
        spectral_radius_physical=rho_p,
        spectral_radius_baumgarte=rho_b,
        zero_eigenvalues=int(nzero),
        decomposition_error=float(err),
        h=h,
        state_names=cmap.state_names,
        classified=classify,
    )


def _spectrum_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance of an eigenvalue of ``a`` to the nearest unused one of ``b``
    (greedy matching, largest first; zeros compared on the scale of sqrt(eps))."""
    b = list(b)
    worst = 0.0
    for mu in sorted(a, key=lambda x: -abs(x)):
        j = int(np.argmin([abs(mu - v) for v in b]))
        d = abs(mu - b.pop(j))
        worst = max(worst, d)
    return float(worst)


def analyze_equilibrium(
    cmap: ClosedLoopMap,
    p: Any,
    guess: Any,
    *,
    pose: Any = None,
    KP: Any = None,
    KD: Any = None,
    eq: Equilibrium | None = None,
) -> StabilityAnalysis:
    """Linearise the closed loop about the equilibrium of the constant task ``p``.

    Raises :class:`ModelError` if the equilibrium of the controller's model is not a
    rest state of the plant (a plant built on a model with other parameters): the
    analysis is of the nominal loop.
    """
    md = cmap.model
    if eq is None:
        eq = equilibrium(md, p, guess, function=cmap.static_function)
    x, z = cmap.equilibrium_point(eq)
    _, v1 = cmap.plant.step(eq.q, np.zeros(md.n), eq.u, cmap.h)
    if np.max(np.abs(v1)) > 1e-8:
        raise ModelError(
            "analysis: the controller's equilibrium is not at rest in the plant (max |qdot| "
            f"after one step {np.max(np.abs(v1)):.3g} m/s); build the plant on the "
            "controller's model to analyse the nominal loop"
        )
    A = cmap.jacobian(x, z, eq.p, KP, KD)
    return _analysis(cmap, A, pose=pose, p=eq.p, q=eq.q, u=eq.u, classify=True)


# -- scenario-level entry points ----------------------------------------------------------


def resolve_pose(scenario: Scenario, pose: Any) -> tuple[Any, float]:
    """``(label, time)`` of a pose: ``"start"`` is ``p(0)``, ``"final"`` is
    ``p(t_final)`` of the scenario's reference, a number ``T`` is ``p(T)`` (s)."""
    if pose == "start":
        return "start", 0.0
    if pose == "final":
        return "final", float(scenario.t_final)
    try:
        T = float(pose)
    except (TypeError, ValueError):
        raise ModelError(
            f"pose={pose!r} is invalid; expected 'start', 'final' or a time in seconds"
        ) from None
    if not (math.isfinite(T) and T >= 0):
        raise ModelError(f"pose={pose!r} is invalid; expected a time >= 0 s")
    return T, T


def _scenario_map(scenario: Scenario, KP: Any = None, KD: Any = None) -> ClosedLoopMap:
    scenario.model.require_square("the stability analysis")
    ctrl = ServoConstraintCTC(
        scenario.model,
        scenario.KP if KP is None else KP,
        scenario.KD if KD is None else KD,
        scenario.h,
        solver=scenario.solver,
    )
    return ClosedLoopMap(ctrl, scenario.plant())


def analyze(
    scenario: Scenario,
    pose: Any = "start",
    *,
    KP: Any = None,
    KD: Any = None,
    closed_loop: ClosedLoopMap | None = None,
    guess: Any = None,
) -> StabilityAnalysis:
    """Stability of ``scenario``'s closed loop at the equilibrium of a frozen pose.

    ``pose`` is ``"start"``, ``"final"`` or a time ``T`` (s): the task is frozen at
    ``p(T)`` and the loop linearised about its static equilibrium (found from ``guess``,
    a pose ``q``, default the scenario's desired start ``qd0``). ``KP, KD`` override the
    scenario's gains.

    >>> from servoctc.cases.acroboter_planar import paper_scenario
    >>> a = analyze(paper_scenario(), "start")
    >>> a.stable, round(a.equilibrium["z2"], 6)
    (True, -0.7)
    """
    label, T = resolve_pose(scenario, pose)
    cmap = _scenario_map(scenario, KP, KD) if closed_loop is None else closed_loop
    p = scenario.reference(T)
    guess = scenario.qd0 if guess is None else guess
    return analyze_equilibrium(cmap, p, guess, pose=label, KP=KP, KD=KD)


def pose_grid(scenario: Scenario, levels: int = 3, *, samples: int = 0) -> np.ndarray:
    """Constant tasks covering the scenario's workspace (rows of ``p``).

    Every output that varies along the reference over ``[0, t_final]`` takes
    ``levels`` equally spaced values between its minimum and maximum (the others keep
    their value): ``levels ** k`` poses for ``k`` varying outputs. With ``samples > 0``,
    ``samples`` poses along the reference ``p(t)`` are added.
    """
    t = np.linspace(0.0, scenario.t_final, 601)
    P = scenario.reference(t)
    lo, hi = P.min(axis=0), P.max(axis=0)
    varying = int(np.sum(hi - lo > 1e-12))
    poses, most = float(levels) ** varying + samples, WORK_BOUNDS["tune.poses"].high
    if poses > most:  # counted before the grid is built
        raise ConfigError(
            f"pose grid: levels={levels!r} for {varying} varying outputs and samples="
            f"{samples!r} make {poses:.6g} poses, more than {most:g}; choose fewer levels "
            "or samples"
        )
    axes = [
        np.linspace(a, b, levels) if b - a > 1e-12 else np.array([a])
        for a, b in zip(lo, hi, strict=True)
    ]
    grid = np.array(list(itertools.product(*axes)))
    if samples:
        grid = np.vstack([grid, scenario.reference(np.linspace(0, scenario.t_final, samples))])
    return grid


def analyze_run(
    result: SimulationResult,
    closed_loop: ClosedLoopMap,
    times: Any,
) -> list[StabilityAnalysis]:
    """Linearise the one-step map about the states of a run at ``times`` (s).

    At row ``i`` the state is ``x_i`` of the run and the root ``z_{i+1}`` is the run's
    next desired state with the input held from ``t_i``. Along a moving trajectory the
    map varies from step to step, so these spectra are unclassified (``kind = "full"``)
    and a radius below one at every point is not by itself a proof of stability.
    """
    out = []
    for T in np.atleast_1d(np.asarray(times, dtype=float)):
        i = round(T / result.h)
        if not 0 <= i < len(result) - 1:
            raise ModelError(f"analyze_run: t = {T:g} s is outside the run's steps")
        x = np.concatenate([result.q[i], result.qdot[i], result.qd[i], result.yd[i]])
        z = np.concatenate([result.qd[i + 1], result.yd[i + 1], result.u[i], result.lam_d[i]])
        p = closed_loop.model.g(result.qd[i + 1])  # the task value that root meets
        A = closed_loop.jacobian(x, z, p)
        out.append(
            _analysis(
                closed_loop,
                A,
                pose=float(i * result.h),
                p=p,
                q=result.q[i],
                u=result.u[i],
                classify=False,
            )
        )
    return out
