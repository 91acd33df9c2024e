r"""The boundary conditions of the stable inverse: the internal dynamics split at the ends.

Holding the outputs on ``p(t)`` leaves the zero dynamics free (``servoctc.analysis.
zero_dynamics``). Linearised at rest at the pose of ``p(0)`` and at the pose of
``p(t_final)`` (:meth:`servoctc.model.linear.LinearTask.zero_subspace`), every motion
with the outputs fixed is ``x = V a`` with ``a' = Y a`` in the state ``x = [xi, xi']``
of the constraint manifold (``dq = N xi``). The eigenvalues of ``Y`` split into

* **stable** (``Re s < 0``) and **marginal** (``Re s = 0``, within the classification's
  tolerance): they *start at rest* at ``t = 0``; marginal modes are counted with the
  stable ones, as the forward method treats them (integrated forward in time);
* **unstable** (``Re s > 0``): they *end at rest* at ``t_final``.

In the deviations ``d = [q - q_rest; qdot]`` (``2 n`` entries) this gives, with the real
Schur forms of ``Y`` ordered so that the wanted invariant subspace comes first::

    start:  d_start = E c          E = blkdiag(N, N) V_0 Q_0[:, :n_u]   (c free, n_u entries)
    end:    L d(t_final) = 0       L = Q_N[:, n_s:]^T V_N^+ blkdiag(N, N)^T   (n_u rows)

``E`` spans the unstable invariant subspace at the start; ``L`` annihilates the stable
one at the end (its rows are the orthogonal complement of the stable subspace, in the
coordinates ``a`` of ``V*``). ``n_s + n_u`` is the order of the zero dynamics; a task
without unstable modes has ``n_u = 0``: no free start and no end condition, the forward
method's initial value problem.

The linearisation sets only these boundary conditions; the horizon is solved on the
nonlinear residuals (:mod:`servoctc.inversion.horizon`). At the ends the task is at rest,
so the deviations are small (about ``exp(-room / tau)`` of the motion's for a mode of time
constant ``tau`` and ``room`` seconds between the move and that end).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .._core.errors import ModelError
from ..analysis.zero_dynamics import ZeroDynamics

__all__ = ["ModeSplit", "mode_split"]


@dataclass(frozen=True)
class ModeSplit:
    """The internal dynamics at the two ends of the horizon, split for the boundary
    conditions (module docstring).

    Attributes
    ----------
    start, end : ZeroDynamics
        At the rest poses of ``p(0)`` and ``p(t_final)`` (``q``, ``u``, eigenvalues).
    basis : numpy.ndarray
        ``E``, ``2 n x n_u``: the unstable directions of ``d = [q - q_rest; qdot]`` at
        the start, unit columns.
    end_rows : numpy.ndarray
        ``L``, ``n_u x 2 n``: the unstable part of ``d`` at the end, unit rows.
    start_rows : numpy.ndarray
        ``n_s x 2 n``: the stable (and marginal) part of ``d`` at the start, unit rows
        (only reported: the start condition holds by construction).
    """

    start: ZeroDynamics
    end: ZeroDynamics
    basis: np.ndarray
    end_rows: np.ndarray
    start_rows: np.ndarray

    @property
    def n_unstable(self) -> int:
        return int(self.basis.shape[1])

    @property
    def n_stable(self) -> int:
        """Stable and marginal modes (they start at rest)."""
        return int(self.start_rows.shape[0])

    def time_constants(self) -> dict[str, float | None]:
        """The slowest time constants (s) of the modes the horizon's room is for:
        ``"stable"`` ``1 / min |Re s|`` over the strictly stable modes at the end (the
        post-actuation's decay), ``"unstable"`` ``1 / min Re s`` over the unstable modes at
        the start (the pre-actuation's rise); ``None`` where there is no such mode."""
        out: dict[str, float | None] = {"stable": None, "unstable": None}
        zs, zu = self.end.eigenvalues, self.start.eigenvalues
        neg = -zs.real[zs.real < -_threshold(zs, self.end.tol)]
        pos = zu.real[~_stable(zu, self.start.tol)]
        if neg.size:
            out["stable"] = float(1.0 / np.min(neg))
        if pos.size:
            out["unstable"] = float(1.0 / np.min(pos))
        return out


def _threshold(z: np.ndarray, tol: float) -> float:
    """The real part above which an eigenvalue counts as unstable: the classification's
    relative tolerance (:func:`servoctc.analysis.zero_dynamics.zero_dynamics`)."""
    return tol * max(1.0, float(np.max(np.abs(z), initial=0.0)))


def _stable(z: np.ndarray, tol: float) -> np.ndarray:
    """Stable or marginal (``Re s <= threshold``)."""
    return np.asarray(z.real <= _threshold(z, tol), dtype=bool)


def _pieces(zd: ZeroDynamics, unstable_first: bool) -> tuple[np.ndarray, np.ndarray, int]:
    """``(W, Q, k)``: ``W = blkdiag(N, N) V`` (``2 n x nzd``) maps the coordinates ``a`` of
    ``V*`` to ``d``; the columns of the orthogonal ``Q`` are a real Schur basis of ``Y``
    whose first ``k`` span the unstable (``unstable_first``) or the stable-and-marginal
    invariant subspace."""
    lin = zd.linear
    V, Y = lin.zero_subspace()
    n, d = lin.N.shape
    Nb = np.zeros((2 * n, 2 * d))
    Nb[:n, :d] = lin.N
    Nb[n:, d:] = lin.N
    W = Nb @ V
    if Y.size == 0:
        return W, np.zeros((0, 0)), 0
    thr = _threshold(np.linalg.eigvals(Y), zd.tol)
    if unstable_first:
        _, Q, k = scipy.linalg.schur(Y, output="real", sort=lambda re, im: re > thr)
    else:
        _, Q, k = scipy.linalg.schur(Y, output="real", sort=lambda re, im: re <= thr)
    return W, Q, int(k)


def _unit_rows(A: np.ndarray) -> np.ndarray:
    return A / np.maximum(np.linalg.norm(A, axis=1, keepdims=True), 1e-300)


def mode_split(start: ZeroDynamics, end: ZeroDynamics) -> ModeSplit:
    """The boundary conditions of the module docstring from the zero dynamics at the two
    rest poses. Raises :class:`~servoctc.ModelError` when the ends have different numbers
    of unstable modes (the stacked system would not be square)."""
    W0, Q0, nu = _pieces(start, unstable_first=True)
    WN, QN, ns_end = _pieces(end, unstable_first=False)
    nu_end = QN.shape[0] - ns_end
    if nu != nu_end:
        raise ModelError(
            f"the stable inverse needs as many unstable internal modes at both ends; the task "
            f"has {nu} at the start pose (eigenvalues {np.round(start.eigenvalues, 6).tolist()}) "
            f"and {nu_end} at the final pose ({np.round(end.eigenvalues, 6).tolist()})"
        )
    n2 = W0.shape[0]
    if Q0.size == 0:
        empty = np.zeros((0, n2))
        return ModeSplit(start, end, np.zeros((n2, 0)), empty, empty)
    E = W0 @ Q0[:, :nu]
    E = E / np.maximum(np.linalg.norm(E, axis=0, keepdims=True), 1e-300)
    L = QN[:, ns_end:].T @ np.linalg.pinv(WN)
    S = Q0[:, nu:].T @ np.linalg.pinv(W0)
    return ModeSplit(start, end, E, _unit_rows(L), _unit_rows(S))
