r"""The servo-constraint task linearised at rest: internal (zero) dynamics and the index.

At a configuration ``q0`` at rest (``qdot = 0``) with inputs ``u0`` and multipliers
``lambda0`` (a static balance), small motions on the constraint manifold,
``dq = N xi`` with ``N`` an orthonormal basis of ``null(Phi_q(q0))``, obey::

    M_r xi'' + C_r xi' + K_r xi = B_r du,        dy = G_r xi   (dy = G_r xi' for a
                                                              velocity-level output)

    M_r = N^T M N,   C_r = -N^T (dQ_f/dqdot) N,   B_r = N^T H(q0),   G_r = g_q(q0) N
    K_r = N^T d/dq [ Phi_q^T lambda0 - Q_f(q, 0) - H(q) u0 ] N    (geometric stiffness
                                                                  included, by AD)

With the state ``x = [xi, xi']`` this is ``x' = A x + B du, dy = C x``. Holding the
outputs fixed (``dy = 0``) leaves the **zero dynamics**: their eigenvalues are the
invariant zeros of ``(A, B, C)``, the finite generalised eigenvalues of the Rosenbrock
pencil ::

    [ A - s I   B ]
    [ C         0 ]

The **index**: the task's inputs appear first in the ``r``-th derivative of the outputs
(for several outputs, ``r`` is the largest order of the infinite zeros, from the ranks of
the block Toeplitz matrices of the Markov parameters ``C A^k B``). The servo-constraint
DAE then has differentiation index ``r + 1``, and the inputs need ``p^(r)``: a reference
of class ``C^r`` for continuous inputs (``C^(r-2)`` for bounded ones in the limit).
``r = 2`` (index 3) when the structural matrix of :mod:`servoctc.model.structure` is
regular; the overhead crane has ``r = 4`` (index 5), the chain of ``n`` masses with
a non-collocated output ``r = 2n``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["LinearTask", "linearize_at_rest", "static_multipliers"]


def _null_space(P: np.ndarray, n: int, rtol: float = 1e-10) -> np.ndarray:
    if P.size == 0:
        return np.eye(n)
    _, s, vt = np.linalg.svd(P)
    rank = int(np.sum(s > rtol * max(s[0], np.finfo(float).tiny))) if s.size else 0
    return vt[rank:].T.copy()


def static_multipliers(
    model: Any, q: Any, qdot: Any | None = None, *, matrix: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(u, lambda)`` of the balance ``H u - Phi_q^T lambda = -(Q_g + Q_f(q, qdot))`` at
    ``q`` (``qdot`` default 0: the static balance) by least squares (exact at an
    equilibrium, the minimum-norm fit elsewhere). ``matrix`` is ``[H(q), -Phi_q(q)^T]``
    when the caller has it (shared by models of one geometry). The one least squares of
    the desired start (the controller), the linearisation at rest and the equilibria of
    the stability analysis."""
    q = model.coordinate_vector(q)
    A = np.hstack([model.H(q), -model.Phi_q(q).T]) if matrix is None else matrix
    sol = np.linalg.lstsq(A, -model.applied_force(q, qdot), rcond=None)[0]
    return sol[: model.l].copy(), sol[model.l :].copy()


@dataclass(frozen=True)
class LinearTask:
    """The task linearised at rest (module docstring), in the coordinates ``xi`` of the
    constraint manifold (``dq = N xi``)."""

    q0: np.ndarray  #: the configuration, m
    u0: np.ndarray  #: the inputs there
    lam0: np.ndarray  #: the multipliers there
    N: np.ndarray  #: n x d orthonormal basis of null(Phi_q)
    M: np.ndarray  #: d x d
    C: np.ndarray  #: d x d, damping
    K: np.ndarray  #: d x d, stiffness
    B: np.ndarray  #: d x l
    G: np.ndarray  #: l x d
    #: the outputs' servo levels (``Model.output_levels``; empty: all position-level): a
    #: velocity-level output's row of ``G`` measures ``xi'``, not ``xi``
    levels: tuple[int, ...] = ()

    @property
    def dof(self) -> int:
        return int(self.N.shape[1])

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)`` of ``x = [xi, xi']``."""
        d, l = self.dof, self.B.shape[1]
        Mi = np.linalg.inv(self.M)
        A = np.block([[np.zeros((d, d)), np.eye(d)], [-Mi @ self.K, -Mi @ self.C]])
        B = np.vstack([np.zeros((d, l)), Mi @ self.B])
        C = np.hstack([self.G, np.zeros((self.G.shape[0], d))])
        if any(self.levels):  # dy = G_r xi' for a velocity-level output
            rate = np.asarray(self.levels, dtype=bool)
            C[rate] = np.hstack([np.zeros((int(rate.sum()), d)), self.G[rate]])
        return A, B, C

    def time_scale(self) -> float:
        """A characteristic time (s) of the linear dynamics, to make ranks scale-free:
        ``1/sqrt(rho(M^-1 K))`` (1 s if the system has no stiffness)."""
        Mi = np.linalg.inv(self.M)
        rho = max(float(np.max(np.abs(np.linalg.eigvals(Mi @ self.K)), initial=0.0)), 0.0)
        rho = max(rho, float(np.max(np.abs(np.linalg.eigvals(Mi @ self.C)), initial=0.0)) ** 2)
        return 1.0 / np.sqrt(rho) if rho > 1e-12 else 1.0

    def infinite_zero_orders(self, rtol: float = 1e-8) -> tuple[int, ...] | None:
        """The orders of the infinite zeros (sorted), from the block Toeplitz matrices of
        the Markov parameters in scaled time; ``None`` if the task is not invertible
        (the inputs do not determine the outputs' motion within ``2 dof`` derivatives)."""
        A, B, C = self.state_space()
        l, nx = B.shape[1], A.shape[0]
        if C.shape[0] != l or l == 0:
            return None
        tau = self.time_scale()
        As = A * tau
        # Markov parameters C A^k B in scaled time (each row of C scaled to unit norm)
        Cn = C / np.maximum(np.linalg.norm(C, axis=1, keepdims=True), 1e-300)
        Bn = B / np.maximum(np.linalg.norm(B, axis=0, keepdims=True), 1e-300)
        markov, Ak = [], np.eye(nx)
        for _ in range(nx + 1):
            markov.append(Cn @ Ak @ Bn)
            Ak = Ak @ As
        ranks = [0]
        for k in range(1, nx + 2):
            Tk = np.zeros((k * l, k * l))
            for i in range(k):
                for j in range(i + 1):
                    Tk[i * l : (i + 1) * l, j * l : (j + 1) * l] = markov[i - j]
            s = np.linalg.svd(Tk, compute_uv=False)
            ranks.append(int(np.sum(s > rtol * max(s[0], np.finfo(float).tiny))))
            if ranks[-1] - ranks[-2] == l:
                break
        else:
            return None
        delta = np.diff(ranks)  # delta_k = number of infinite zeros of order <= k
        orders = []
        for k in range(1, len(delta) + 1):
            prev = delta[k - 2] if k >= 2 else 0
            orders += [k] * int(delta[k - 1] - prev)
        # C A^(k-1) B is the first Markov parameter in y^(k): the orders are the relative
        # degrees (2 for a collocated mechanical output, since C B = G 0 = 0)
        return tuple(sorted(orders))

    def relative_degree(self) -> int | None:
        """``r``: the highest derivative of the outputs in which the inputs appear first
        (``None`` if the task is not invertible)."""
        o = self.infinite_zero_orders()
        return None if o is None else max(o)

    def zeros(self, rtol: float = 1e-9) -> np.ndarray:
        """The invariant zeros (eigenvalues of the zero dynamics, 1/s), sorted by real part
        then imaginary part; empty if there are no internal dynamics (flat).

        Computed with numpy alone (no generalised eigenproblem, so no scipy on the run
        path): the zero dynamics live on ``V*``, the largest subspace of ``ker C`` that
        an input can keep invariant (Wonham's algorithm, in time scaled by
        :meth:`time_scale`)::

            V_0 = ker C,    V_(k+1) = ker C  n  A^-1 (V_k + im B)    until it stops shrinking

        and on ``V*`` the output-zeroing input makes ``A V = V Y - B X``: the zeros are
        the eigenvalues of ``Y``, the finite eigenvalues of the Rosenbrock pencil (module
        docstring) of an invertible task. ``rtol``: relative singular-value threshold of
        the rank decisions (the matrices are scaled to unit size)."""
        V, Y, tau, _ = self._wonham(rtol)
        if V.shape[1] == 0:
            return np.zeros(0)
        z = np.linalg.eigvals(Y) / tau
        z = np.where(np.abs(z.imag) < 1e-9 * np.maximum(1.0, np.abs(z)), z.real, z)
        return np.array(sorted(z, key=lambda c: (round(c.real, 9), c.imag)))

    def zero_subspace(self, rtol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
        """``(V, Y)``: the zero dynamics as a linear system on ``V*`` (see :meth:`zeros`), in
        the state ``x = [xi, xi']`` (SI units) and time in s: every motion of the
        linearised task that keeps the outputs fixed is ``x(t) = V a(t)`` with
        ``a' = Y a``; ``eig(Y)`` are the zeros. ``V`` is ``2 dof x k`` (``k = 0``: flat)."""
        V, Y, tau, T = self._wonham(rtol)
        return V / T[:, None], Y / tau

    def _wonham(self, rtol: float) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """``V*`` and the zero dynamics on it in scaled time (:meth:`zeros`): ``(V, Y,
        tau, T)`` with the scaled state ``T x`` and the scaled time ``t / tau``."""
        A, B, C = self.state_space()
        nx, l = A.shape[0], B.shape[1]
        if C.shape[0] != l:
            raise ValueError("zeros: as many outputs as inputs are needed")
        d, tau = self.dof, self.time_scale()
        # scaled time t/tau with the state [xi, tau xi']: A_s = tau T A T^-1, T = diag(I, tau)
        T = np.concatenate([np.ones(d), np.full(nx - d, tau)])
        As = tau * (T[:, None] * A / T[None, :])
        Bs = T[:, None] * B
        Cs = C / T[None, :]
        Bs = Bs / np.maximum(np.linalg.norm(Bs, axis=0, keepdims=True), 1e-300)
        Cs = Cs / np.maximum(np.linalg.norm(Cs, axis=1, keepdims=True), 1e-300)
        V = _null_space(Cs, nx, rtol)
        while V.shape[1]:
            U = _range(np.hstack([V, Bs]), rtol)
            Uperp = _null_space(U.T, nx, rtol)  # (V + im B)^perp
            Vn = _null_space(np.vstack([Cs, Uperp.T @ As]), nx, rtol)
            if Vn.shape[1] == V.shape[1]:
                break
            V = Vn
        k = V.shape[1]
        Y = np.linalg.lstsq(np.hstack([V, Bs]), As @ V, rcond=None)[0][:k]
        return V, Y, tau, T


def _range(P: np.ndarray, rtol: float) -> np.ndarray:
    """An orthonormal basis of the column space of ``P``."""
    if P.size == 0:
        return P[:, :0]
    u, s, _ = np.linalg.svd(P, full_matrices=False)
    rank = int(np.sum(s > rtol * max(s[0], np.finfo(float).tiny))) if s.size else 0
    return u[:, :rank].copy()


def linearize_at_rest(model: Any, q0: Any, u0: Any = None, lam0: Any = None) -> LinearTask:
    """The task of ``model`` linearised at rest at ``q0`` (module docstring); ``u0``,
    ``lam0`` default to :func:`static_multipliers`."""
    q0 = model.coordinate_vector(q0)
    if u0 is None or lam0 is None:
        u0, lam0 = static_multipliers(model, q0)
    u0, lam0 = np.asarray(u0, dtype=float), np.asarray(lam0, dtype=float)
    s, n = model.symbols, model.n
    q, qdot = s["q"], s["qdot"]
    lam, u = ca.SX.sym("lam", model.m), ca.SX.sym("u", model.l)
    resid = ca.mtimes(s["Phi_q"].T, lam) - ca.mtimes(s["H"], u)
    damp = ca.SX.zeros(n, n)
    if model.has_forces:
        resid = resid - s["Q_f"]
        damp = -ca.jacobian(s["Q_f"], qdot)
    f = ca.Function("lin", [q, qdot, u, lam], [ca.jacobian(resid, q), damp])
    Kq, Cq = (np.array(a, dtype=float) for a in f(q0, np.zeros(n), u0, lam0))
    N = _null_space(model.Phi_q(q0), n)
    return LinearTask(
        q0=q0.copy(),
        u0=u0.copy(),
        lam0=lam0.copy(),
        N=N,
        M=N.T @ model.M @ N,
        C=N.T @ Cq @ N,
        K=N.T @ Kq @ N,
        B=N.T @ model.H(q0),
        G=model.g_q(q0) @ N,
        levels=tuple(getattr(model, "output_levels", ())),
    )
