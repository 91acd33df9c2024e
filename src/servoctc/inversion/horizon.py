r"""The servo-constraint DAE over the whole horizon as one sparse nonlinear system.

The residual of one step is eq. (8) of :mod:`servoctc.equations.servo_step`, generated
from the model, with zero gains (the desired motion is the inverse itself)::

    F(z_i; x_{i-1}, p_i) = [ q_i - q_{i-1} - h y_i
                             y_i - y_{i-1} - h M^-1 (-Phi_q^T lambda_i + Q_g + Q_f + H u_i)
                             g(q_i) - p(t_i)
                             phi(q_i) ],            z_i = [q_i, y_i, u_i, lambda_i],
                                                    x_i = [q_i, y_i]

Stacked over the rows ``i = 0 .. N`` (``t_i = i h``) with the boundary conditions of
:mod:`servoctc.inversion.boundary` (``x_r`` the rest states ``[q_rest; 0]`` of the two
ends)::

    R(w) = [ F(z_0; x_r(0) + E c, p_0)          the state before t_0 on the unstable
             F(z_1; x_0, p_1)                    subspace of the start (c: n_u entries)
             ...
             F(z_N; x_{N-1}, p_N)
             L (x_N - x_r(t_final)) ]           no unstable part at the end (n_u rows)

    w = [z_0, ..., z_N, c]            (N + 1) nz + n_u unknowns and rows: square

Its Jacobian is block bidiagonal (``dF_i/dz_i`` and ``dF_i/dx_{i-1}``, by CasADi's AD of
the one step, evaluated for all rows at once by a ``map``) plus the border of ``c`` and
``L``; it is assembled as a SciPy sparse matrix and factorised by SuperLU (COLAMD
ordering), so that one Newton step costs O(N) time and memory. With ``n_u = 0`` the
rows ``F`` alone are the forward method's equations, solved all at once.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from .._core.status import Status
from ..equations import servo_step, unknowns
from ..equations.cache import of_model
from ..model import Model

__all__ = ["HorizonProblem", "HorizonReport", "horizon_block", "solve_horizon"]


def horizon_block(model: Model) -> ca.Function:
    """``(z_i, x_{i-1}, p_i, h) -> (F, dF/dz_i, dF/dx_{i-1})``: one row of the stacked
    system, eq. (8) with zero gains (``q_i, qdot_i`` of eq. 9 unused), built once per
    model from :func:`servoctc.equations.servo_step`."""
    return of_model(model).get("inversion.horizon_block", lambda: _build_block(model))


def _build_block(md: Model) -> ca.Function:
    n, nz = md.n, unknowns(md)
    z, x = ca.SX.sym("z", nz), ca.SX.sym("x_prev", 2 * n)
    p, h = ca.SX.sym("p", md.l_g), ca.SX.sym("h")
    zero = ca.SX(n, n)
    F = servo_step(md).F(z, x[:n], x[n:], x[:n], x[n:], p, zero, zero, h)
    return ca.Function(
        "inversion_block",
        [z, x, p, h],
        [F, ca.jacobian(F, z), ca.jacobian(F, x)],
        ["z", "x_prev", "p", "h"],
        ["F", "Jz", "Jx"],
    )


def _triplets(sp: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    r, c = sp.get_triplet()
    return np.asarray(r, dtype=np.int64), np.asarray(c, dtype=np.int64)


class HorizonProblem:
    """The stacked residual ``R(w)`` and its sparse Jacobian (module docstring).

    Parameters
    ----------
    model : Model
        A square model (as many outputs as inputs).
    h : float
        Step, s.
    P : array_like
        ``(N + 1) x l``: ``p(t_i)`` at the rows.
    x_start, x_end : array_like
        The rest states ``[q_rest; 0]`` (``2 n``) of the two ends.
    E : array_like
        ``2 n x n_u``: the unstable directions at the start.
    L : array_like
        ``n_u x 2 n``: the unstable part at the end.
    """

    def __init__(
        self, model: Model, h: float, P: Any, x_start: Any, x_end: Any, E: Any, L: Any
    ) -> None:
        self.model, self.h = model, float(h)
        self.P = np.ascontiguousarray(np.asarray(P, dtype=float).T)  # l x (N + 1)
        self.rows = self.P.shape[1]
        self.x_start = np.asarray(x_start, dtype=float)
        self.x_end = np.asarray(x_end, dtype=float)
        self.E, self.L = np.asarray(E, dtype=float), np.asarray(L, dtype=float)
        self.nz, self.nu, n2 = unknowns(model), self.E.shape[1], 2 * model.n
        self.size = self.rows * self.nz + self.nu
        blk = horizon_block(model)
        self._map = blk.map("inversion_blocks", "serial", self.rows, [3], [])
        # the pattern: Jz blocks on the diagonal, Jx blocks below it, then the border
        nz, K = self.nz, self.rows
        rz, cz = _triplets(blk.sparsity_out(1))
        rx, cx = _triplets(blk.sparsity_out(2))
        self._nnz = (rz.size, rx.size)
        off = np.arange(K, dtype=np.int64)[:, None] * nz
        rows = [(off + rz).ravel(), (off[1:] + rx).ravel()]
        cols = [(off + cz).ravel(), (off[:-1] + cx).ravel()]
        if self.nu:
            r0, c0 = np.meshgrid(np.arange(nz), np.arange(self.nu), indexing="ij")
            rows.append(r0.ravel())
            cols.append(K * nz + c0.ravel())
            rL, cL = np.meshgrid(np.arange(self.nu), np.arange(n2), indexing="ij")
            rows.append(K * nz + rL.ravel())
            cols.append((K - 1) * nz + cL.ravel())
        self._rows, self._cols = np.concatenate(rows), np.concatenate(cols)
        self._rx, self._cx = rx, cx

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(Z, c)``: ``Z`` is ``(N + 1) x nz`` (row ``i`` is ``z_i``)."""
        k = self.rows * self.nz
        return w[:k].reshape(self.rows, self.nz), w[k:]

    def _evaluate(self, w: np.ndarray, jacobian: bool) -> tuple[np.ndarray, Any]:
        n2 = 2 * self.model.n
        Z, c = self.unpack(w)
        X = np.empty((n2, self.rows))
        X[:, 0] = self.x_start + self.E @ c
        X[:, 1:] = Z[:-1, :n2].T
        F, Jz, Jx = self._map(Z.T, X, self.P, self.h)
        R = np.empty(self.size)
        k = self.rows * self.nz
        R[:k] = np.asarray(F, dtype=float).T.ravel()
        if self.nu:
            R[k:] = self.L @ (Z[-1, :n2] - self.x_end)
        if not jacobian:
            return R, None
        vz = np.asarray(Jz.nonzeros(), dtype=float)
        vx = np.asarray(Jx.nonzeros(), dtype=float).reshape(self.rows, self._nnz[1])
        vals = [vz, vx[1:].ravel()]
        if self.nu:
            Jx0 = np.zeros((self.nz, n2))
            Jx0[self._rx, self._cx] = vx[0]
            vals += [(Jx0 @ self.E).ravel(), self.L.ravel()]
        J = scipy.sparse.csc_matrix(
            (np.concatenate(vals), (self._rows, self._cols)), shape=(self.size, self.size)
        )
        return R, J

    def residual(self, w: np.ndarray) -> np.ndarray:
        return self._evaluate(w, False)[0]

    def residual_and_jacobian(self, w: np.ndarray) -> tuple[np.ndarray, scipy.sparse.csc_matrix]:
        return self._evaluate(w, True)


@dataclass(frozen=True)
class HorizonReport:
    """What the Newton iteration on the horizon did."""

    w: np.ndarray
    status: Status
    iterations: int  #: Newton updates of w
    residual: float  #: ``||R||_inf`` at the returned w
    residual0: float  #: at the initial guess
    backtracks: int  #: halvings of the Newton step by the line search
    time_s: float  #: wall time of the iteration


def solve_horizon(
    problem: HorizonProblem, w0: np.ndarray, *, tol: float, max_iter: int
) -> HorizonReport:
    """Newton's method on ``R(w) = 0`` with the sparse LU of the exact Jacobian and a
    backtracking line search on ``||R||_2`` (Armijo, the step halved at most 30 times).
    Status ``OK`` when ``||R||_inf <= tol``; never raises for a numerical failure."""
    t0 = time.perf_counter()
    w = np.array(w0, dtype=float)
    backtracks = 0
    R = problem.residual(w)
    res0 = res = float(np.max(np.abs(R)))
    for it in range(max_iter + 1):
        if not np.isfinite(res):
            return HorizonReport(w, Status.NONFINITE, it, res, res0, backtracks, _since(t0))
        if res <= tol:
            return HorizonReport(w, Status.OK, it, res, res0, backtracks, _since(t0))
        if it == max_iter:
            break
        _, J = problem.residual_and_jacobian(w)  # the Jacobian only where it is needed
        try:
            dw = scipy.sparse.linalg.splu(J, permc_spec="COLAMD").solve(R)
        except RuntimeError:  # SuperLU: "Factor is exactly singular"
            return HorizonReport(w, Status.SINGULAR, it, res, res0, backtracks, _since(t0))
        if not np.all(np.isfinite(dw)):
            return HorizonReport(w, Status.SINGULAR, it, res, res0, backtracks, _since(t0))
        norm0, step = float(np.linalg.norm(R)), 1.0
        for _ in range(30):
            w_try = w - step * dw
            R_try = problem.residual(w_try)
            if (
                np.all(np.isfinite(R_try))
                and float(np.linalg.norm(R_try)) <= (1.0 - 1e-4 * step) * norm0
            ):
                break
            step *= 0.5
            backtracks += 1
        else:  # no decrease along the Newton direction: take the full step and let it show
            w_try = w - dw
            R_try = problem.residual(w_try)
        w, R = w_try, R_try
        res = float(np.max(np.abs(R)))
    return HorizonReport(w, Status.MAX_ITER, max_iter, res, res0, backtracks, _since(t0))


def _since(t0: float) -> float:
    return time.perf_counter() - t0
