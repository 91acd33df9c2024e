r"""Zero dynamics and index of a servo-constraint task: does the paper's method apply?

The servo-constraint controller computes the desired motion by integrating the
servo-constraint DAE (eq. 8). Holding the outputs on the reference leaves the
**internal (zero) dynamics** free; the controller integrates them inside its desired
motion. Linearised at a static equilibrium of the task (:mod:`servoctc.model.linear`),
their eigenvalues classify the task::

    flat                no internal dynamics (every coordinate follows from p and its
                        derivatives): the crane, the mass-spring chain, a fully
                        actuated arm
    minimum phase       all eigenvalues in the open left half-plane
    marginal            some on the imaginary axis, none to the right: the cart-pole
                        with the cart as output (the pendulum, s = +-i sqrt(g/L)),
                        the planar ACROBOTER (the cable connector's swing)
    non-minimum phase   some in the right half-plane: the computed desired motion
                        diverges whatever the gains; such tasks need stable inversion
                        (a non-causal solution of the internal dynamics), which the
                        paper's forward-in-time method does not do: a scenario file's
                        ``[inversion] method = "stable"`` (docs/inversion.md)

The same linearisation gives the **index** ``r + 1`` (``r`` the largest relative degree,
the highest derivative of ``p`` in the inputs), so the reference must be ``C^r`` for
continuous inputs; :func:`reference_smoothness` measures a reference's class.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..model.linear import LinearTask, linearize_at_rest
from .equilibrium import equilibrium
from .stability import resolve_pose

if TYPE_CHECKING:
    from ..model.model import Model
    from ..scenario.scenario import Scenario
    from ..trajectories import Reference

__all__ = [
    "CLASSES",
    "ZeroDynamics",
    "reference_smoothness",
    "scenario_zero_dynamics",
    "task_warnings",
    "zero_dynamics",
]

#: the classification of a task by its zero dynamics
CLASSES = ("flat", "minimum phase", "marginal", "non-minimum phase")


@dataclass(frozen=True)
class ZeroDynamics:
    """The zero dynamics of a task linearised at an equilibrium.

    Attributes
    ----------
    eigenvalues : numpy.ndarray
        Of the zero dynamics (1/s, complex), sorted; empty for a flat task.
    classification : str
        One of :data:`CLASSES`.
    q, u : numpy.ndarray
        The equilibrium (m) and its inputs.
    relative_degrees : tuple of int or None
        Orders of the outputs' derivatives in which the inputs appear (``None`` if the
        linearised task is not invertible).
    dof : int
        Degrees of freedom; ``2 dof - len(eigenvalues)`` states follow from the outputs.
    """

    eigenvalues: np.ndarray
    classification: str
    q: np.ndarray
    u: np.ndarray
    relative_degrees: tuple[int, ...] | None
    dof: int
    linear: LinearTask
    tol: float = 1e-7

    @property
    def index(self) -> int | None:
        """Differentiation index of the servo-constraint DAE, ``max(relative degree) + 1``."""
        return None if self.relative_degrees is None else max(self.relative_degrees) + 1

    @property
    def required_smoothness(self) -> int | None:
        """``r``: the reference must be ``C^r`` for continuous inputs."""
        return None if self.relative_degrees is None else max(self.relative_degrees)

    @property
    def frequencies(self) -> np.ndarray:
        """The distinct ``|Im s|`` > 0 of the eigenvalues, rad/s (oscillatory modes)."""
        im = np.abs(self.eigenvalues.imag)
        return np.unique(np.round(im[im > self.tol], 12))

    @property
    def non_minimum_phase(self) -> bool:
        return self.classification == "non-minimum phase"

    @property
    def message(self) -> str:
        """One line: the classification and what it means for the method."""
        if self.classification == "flat":
            return "flat task: no internal dynamics; every coordinate follows from p(t)"
        worst = float(np.max(self.eigenvalues.real))
        if self.classification == "non-minimum phase":
            return (
                f"non-minimum-phase task: a zero-dynamics eigenvalue at Re s = {worst:+.4g} 1/s; "
                "the computed desired motion diverges whatever the gains (needs stable "
                'inversion: [inversion] method = "stable", docs/inversion.md)'
            )
        if self.classification == "marginal":
            f = ", ".join(f"{w:.4g}" for w in self.frequencies) or "0"
            return (
                f"marginal zero dynamics (undamped internal motion at {f} rad/s): the desired "
                "internal motion keeps oscillating, damped only by Backward Euler"
            )
        return f"minimum-phase task: the internal dynamics decay (slowest Re s = {worst:.4g} 1/s)"

    @property
    def recommended_method(self) -> str:
        """The inversion a scenario of this task should use (``[inversion] method``):
        ``"stable"`` for a non-minimum-phase task, else ``"forward"``, the paper's."""
        return "stable" if self.non_minimum_phase else "forward"

    def to_dict(self) -> dict[str, Any]:
        return {
            "classification": self.classification,
            "recommended_method": self.recommended_method,
            "eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
            "frequencies_rad_s": self.frequencies.tolist(),
            "relative_degrees": None
            if self.relative_degrees is None
            else list(self.relative_degrees),
            "index": self.index,
            "required_smoothness": self.required_smoothness,
            "dof": self.dof,
            "q": self.q.tolist(),
            "u": self.u.tolist(),
            "message": self.message,
        }


def _classify(z: np.ndarray, tol: float) -> str:
    if z.size == 0:
        return "flat"
    scale = max(1.0, float(np.max(np.abs(z))))
    re = z.real / scale
    if np.any(re > tol):
        return "non-minimum phase"
    if np.any(re >= -tol):
        return "marginal"
    return "minimum phase"


def zero_dynamics(
    model: Model, p: Any = None, guess: Any = None, *, tol: float = 1e-7
) -> ZeroDynamics:
    """The zero dynamics of ``model``'s task held at the constant output ``p``, linearised
    at the static equilibrium nearest to ``guess``
    (:func:`servoctc.analysis.equilibrium.equilibrium`). ``p`` defaults to ``g(guess)``;
    ``guess`` is required.

    ``tol`` is the relative tolerance on the real parts below which an eigenvalue counts as
    on the imaginary axis."""
    model.require_square("the zero dynamics (a square linearised task)")
    if guess is None:
        raise ValueError("zero_dynamics: give guess, a configuration near the equilibrium")
    q_guess = model.coordinate_vector(guess, "guess")
    p = model.g(q_guess) if p is None else np.asarray(p, dtype=float)
    eq = equilibrium(model, p, q_guess)
    lin = linearize_at_rest(model, eq.q, eq.u, eq.lam)
    z = lin.zeros()
    return ZeroDynamics(
        eigenvalues=z,
        classification=_classify(z, tol),
        q=eq.q.copy(),
        u=eq.u.copy(),
        relative_degrees=lin.infinite_zero_orders(),
        dof=lin.dof,
        linear=lin,
        tol=tol,
    )


def scenario_zero_dynamics(scenario: Scenario, pose: str | float = "start") -> ZeroDynamics:
    """The zero dynamics of a scenario's task frozen at ``pose`` (``"start"``, ``"final"``
    or a time in s), at the equilibrium nearest to the desired start."""
    _, T = resolve_pose(scenario, pose)
    return zero_dynamics(scenario.model, scenario.reference(T), scenario.qd0)


def reference_smoothness(
    reference: Reference, t_final: float, *, max_order: int = 10, samples: int = 4001
) -> dict[str, int]:
    """The class ``C^k`` of each profile of ``reference`` on ``[0, t_final]``: the largest
    ``k <= max_order`` such that the derivatives up to ``k`` are continuous, measured on
    ``samples`` points: the ``j``-th derivative jumps where one step changes it by more
    than twice the step times the largest ``(j+1)``-th derivative (a smooth function
    cannot, by the mean-value theorem)."""
    t = np.linspace(0.0, float(t_final), int(samples))
    dt = t[1] - t[0]
    out = {}
    for name, prof in reference.profiles.items():
        k, cur = max_order, prof
        vals = np.asarray(cur(t), dtype=float)
        for j in range(max_order + 1):
            nxt = cur.derivative()
            dvals = np.asarray(nxt(t), dtype=float)
            jump = np.max(np.abs(np.diff(vals)), initial=0.0)
            bound = 2.0 * dt * np.max(np.abs(dvals), initial=0.0) + 1e-12 * max(
                1.0, float(np.max(np.abs(vals), initial=0.0))
            )
            if jump > bound:
                k = j - 1
                break
            cur, vals = nxt, dvals
        out[name] = k
    return out


def task_warnings(scenario: Scenario, *, smoothness: bool = True) -> list[str]:
    """One-line warnings about whether the paper's method applies to ``scenario``: a
    non-minimum-phase task (at its start) inverted by the forward method (the line names
    ``[inversion] method = "stable"``; a scenario that has it is not warned), and
    (``smoothness``) a reference less smooth than the index needs. Empty when neither
    applies or the task cannot be linearised (no equilibrium at the start)."""
    from .._core.errors import ServoctcError

    out: list[str] = []
    try:
        zd = scenario_zero_dynamics(scenario, "start")
    except (ServoctcError, np.linalg.LinAlgError, ValueError):
        return out
    if zd.non_minimum_phase and scenario.inversion == "forward":
        out.append(zd.message)
    r = zd.required_smoothness
    if smoothness and r is not None:
        cls = reference_smoothness(scenario.reference, scenario.t_final, max_order=r)
        for name, k in cls.items():  # every reference that is not smooth enough, in order
            if k >= r:
                continue
            effect = (
                f"the inputs jump where p^({k + 1}) does"
                if k == r - 1
                else f"the inputs grow like {_inv_h(r - 1 - k)} where p^({k + 1}) jumps"
            )
            out.append(
                f"reference {name!r} is C^{max(k, 0)} but the task has index {zd.index} and "
                f"needs C^{r} for continuous inputs: {effect}"
            )
    return out


def _inv_h(power: int) -> str:
    return "1/h" if power == 1 else f"1/h^{power}"
