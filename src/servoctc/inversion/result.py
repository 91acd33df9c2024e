r"""The result of an inversion over the horizon: the feedforward and how it was found.

Rows ``i = 0 .. N`` at ``t_i = i h``; row ``i`` holds the inverse at ``t_i``: the desired
motion ``q_i``, ``qdot_i`` (the Backward-Euler velocity ``y_i``), the inputs ``u_i`` and
the multipliers ``lambda_i`` of ``z_i`` (:mod:`servoctc.inversion.horizon`). Fed to a
plant with a zero-order hold, ``u_{i+1}`` belongs on ``[t_i, t_{i+1}]`` (Backward Euler's
input is the one at the end of its step, as the controller's, see
:mod:`servoctc.control.controller`).

**Pre- and post-actuation**: the rows before the reference starts moving (``p`` equal
to ``p(0)``) and after it stops (``p`` equal to ``p(t_final)``) where some input
differs from its rest value at that end by more than :data:`ACTUATION_THRESHOLD` of its
largest difference over the horizon; reported as intervals ``[t_first, t_move_start]``
and ``[t_move_end, t_last]`` (s), or ``None`` (a causal inverse has no pre-actuation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.fastcall import mapped
from .._core.jsonsafe import json_safe
from ..model import Model

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

__all__ = ["ACTUATION_THRESHOLD", "JSON_KEYS", "FeedforwardResult"]

#: the relative size of ``|u - u_rest|`` (of its maximum) above which an input acts
ACTUATION_THRESHOLD = 1e-6

#: the keys of :meth:`FeedforwardResult.to_dict`, in order (``feedforward.json``)
JSON_KEYS = (
    "status",
    "method",
    "h",
    "stable_modes",
    "unstable_modes",
    "boundary_residuals",
    "max_servo_error",
    "pre_actuation",
    "post_actuation",
    "iterations",
    "wall_time_s",
)


@dataclass(frozen=True, eq=False)
class FeedforwardResult:
    """The inverse of a scenario's task over ``[0, t_final]`` (module docstring).

    Attributes
    ----------
    method : str
        ``"stable"`` (the horizon solve with split boundary conditions), ``"forward"``
        (the paper's step forward in time, zero gains) or ``"optimal"`` (the servo rows
        relaxed to a least-squares output error, rest at both ends).
    status : str
        ``"converged"``: a result is returned only when the solve converged (otherwise
        :func:`~servoctc.inversion.invert` raises :class:`~servoctc.ConvergenceError`).
    h : float
        Step, s.
    t, q, qdot, u, lam : numpy.ndarray
        The rows: ``t`` (N + 1), ``q`` and ``qdot`` (N + 1) x n (m, m/s), ``u``
        (N + 1) x l, ``lam`` (N + 1) x m.
    p : numpy.ndarray
        ``p(t_i)``, (N + 1) x l.
    u_rest : tuple of numpy.ndarray
        The static inputs at the rest poses of ``p(0)`` and ``p(t_final)``.
    stable_modes, unstable_modes : int
        Internal modes started at rest at ``t = 0`` (stable and marginal) and brought to
        rest at ``t_final`` (unstable; 0 for the forward method, which starts them all).
    eigenvalues : numpy.ndarray
        Of the zero dynamics at the start pose (1/s).
    time_constants : dict
        ``{"stable": s or None, "unstable": s or None}``: the slowest decay after the
        move and rise before it (:meth:`~servoctc.inversion.boundary.ModeSplit.time_constants`).
    boundary_residuals : dict
        ``start_stable`` / ``end_unstable``: the infinity norm of the stable part of
        ``[q - q_rest; qdot]`` at ``t_0`` and of the unstable part at ``t_final`` (the
        split conditions, about round-off); ``start_rest`` / ``end_rest``: the whole
        deviation from rest there (how much of the pre- or post-actuation the horizon
        cuts off).
    iterations : int
        Newton updates (stable: of the whole horizon; forward: summed over the steps).
    wall_time_s : float
        Of the solve, s.
    warnings : tuple of str
        One line each: a horizon too short for the pre- or post-actuation, a reference
        not at rest at an end, the forward method on a non-minimum-phase task.
    weights : dict or None
        ``method="optimal"`` only: its ``output_weight``, ``input_weight`` and the cost
        at the solution (:mod:`~servoctc.inversion.optimal`); ``feedforward.json`` then
        has the key ``weights`` after those of :data:`JSON_KEYS`.
    """

    method: str
    status: str
    h: float
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    u: np.ndarray
    lam: np.ndarray
    p: np.ndarray
    u_rest: tuple[np.ndarray, np.ndarray]
    stable_modes: int
    unstable_modes: int
    eigenvalues: np.ndarray
    time_constants: dict[str, float | None]
    boundary_residuals: dict[str, float]
    iterations: int
    wall_time_s: float
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    servo_error: np.ndarray = field(repr=False)
    warnings: tuple[str, ...] = ()
    scenario: str = ""
    weights: dict[str, float] | None = None

    @classmethod
    def from_rows(
        cls, model: Model, Z: np.ndarray, t: np.ndarray, P: np.ndarray, **fields: Any
    ) -> FeedforwardResult:
        """From the rows ``Z`` ((N + 1) x nz, ``z_i = [q, y, u, lambda]``) on ``model``."""
        n, l = model.n, model.l
        q = np.ascontiguousarray(Z[:, :n])
        return cls(
            t=np.asarray(t, dtype=float),
            q=q,
            qdot=np.ascontiguousarray(Z[:, n : 2 * n]),
            u=np.ascontiguousarray(Z[:, 2 * n : 2 * n + l]),
            lam=np.ascontiguousarray(Z[:, 2 * n + l :]),
            p=np.asarray(P, dtype=float),
            coordinates=tuple(model.coordinates),
            inputs=tuple(model.input_names),
            outputs=tuple(model.output_names),
            servo_error=mapped(model.functions["g"], q) - P,
            **fields,
        )

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def t_final(self) -> float:
        return float(self.t[-1])

    @property
    def max_servo_error(self) -> float:
        """``max |g(q_i) - p(t_i)|`` over the rows and outputs (output units)."""
        return float(np.max(np.abs(self.servo_error), initial=0.0))

    # -- pre- and post-actuation -------------------------------------------------------
    def move_interval(self) -> tuple[float, float] | None:
        """``(t_a, t_b)``: the last row with ``p = p(0)`` before the reference moves and
        the first with ``p = p(t_final)`` after it; ``None`` for a constant reference."""
        # a few round-offs: a rest-to-rest profile is exactly at its end values at rest
        tol = 4 * np.finfo(float).eps * max(1.0, float(np.max(np.abs(self.p), initial=0.0)))
        at0 = np.all(np.abs(self.p - self.p[0]) <= tol, axis=1)
        atN = np.all(np.abs(self.p - self.p[-1]) <= tol, axis=1)
        if at0.all():
            return None
        i = int(np.argmin(at0)) - 1  # the last row before the first that moved
        j = len(self) - int(np.argmin(atN[::-1]))  # the first row of the final rest
        return float(self.t[max(i, 0)]), float(self.t[min(j, len(self) - 1)])

    def _acting(self, rest: np.ndarray) -> np.ndarray:
        dev = np.abs(self.u - rest)
        scale = np.max(dev, axis=0)
        act = (dev > ACTUATION_THRESHOLD * scale) & (scale > 0)
        return np.any(act, axis=1)

    @property
    def pre_actuation(self) -> tuple[float, float] | None:
        """``[t_first, t_move_start]``, s: inputs acting while ``p`` is still at ``p(0)``
        (module docstring); ``None`` if none does."""
        move = self.move_interval()
        if move is None:
            return None
        before = self.t < move[0] - 1e-9 * self.h
        act = self._acting(self.u_rest[0]) & before
        if not act.any():
            return None
        return float(self.t[int(np.argmax(act))]), move[0]

    @property
    def post_actuation(self) -> tuple[float, float] | None:
        """``[t_move_end, t_last]``, s: inputs acting after ``p`` reached ``p(t_final)``;
        ``None`` if none does."""
        move = self.move_interval()
        if move is None:
            return None
        after = self.t > move[1] + 1e-9 * self.h
        act = self._acting(self.u_rest[1]) & after
        if not act.any():
            return None
        return move[1], float(self.t[len(self) - 1 - int(np.argmax(act[::-1]))])

    # -- export ------------------------------------------------------------------------
    def to_pandas(self) -> pd.DataFrame:
        """The rows: columns ``t``, ``q_<coord>``, ``qdot_<coord>``, ``u_<input>``,
        ``lambda_<k>`` (k from 1), in that order (``feedforward.csv``)."""
        import pandas as pd

        cols: dict[str, np.ndarray] = {"t": self.t}
        cols.update({f"q_{c}": self.q[:, k] for k, c in enumerate(self.coordinates)})
        cols.update({f"qdot_{c}": self.qdot[:, k] for k, c in enumerate(self.coordinates)})
        cols.update({f"u_{nm}": self.u[:, k] for k, nm in enumerate(self.inputs)})
        cols.update({f"lambda_{k + 1}": self.lam[:, k] for k in range(self.lam.shape[1])})
        return pd.DataFrame(cols)

    def to_dict(self) -> dict[str, Any]:
        """The summary of :data:`JSON_KEYS` (``feedforward.json``), JSON-ready."""
        pre, post = self.pre_actuation, self.post_actuation
        out = {
            "status": self.status,
            "method": self.method,
            "h": self.h,
            "stable_modes": self.stable_modes,
            "unstable_modes": self.unstable_modes,
            "boundary_residuals": dict(self.boundary_residuals),
            "max_servo_error": self.max_servo_error,
            "pre_actuation": None if pre is None else list(pre),
            "post_actuation": None if post is None else list(post),
            "iterations": self.iterations,
            "wall_time_s": self.wall_time_s,
        }
        if self.weights is not None:
            out["weights"] = dict(self.weights)
        return json_safe(out)

    def plot(self, **kwargs: Any) -> Figure:
        """The inputs, the desired motion and the servo error against time, with the
        pre- and post-actuation shaded
        (:func:`servoctc.output.plotting_inversion.plot_feedforward`)."""
        from ..output.plotting_inversion import plot_feedforward

        return plot_feedforward(self, **kwargs)
