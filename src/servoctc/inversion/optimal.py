r"""The optimal-control inversion: the servo-constraints relaxed to a least-squares output
error over the whole horizon (after Bastos, Seifried & Brüls, Multibody Syst. Dyn. 2013).

The rows are those of the stable inverse (:mod:`servoctc.inversion.horizon`), eq. (8)
with zero gains, generated from the model. Row ``i = 0 .. N`` (``t_i = i h``) has the
unknowns ``z_i = [q_i, y_i, u_i, lambda_i]``; its kinematic, dynamic and geometric rows
are kept as constraints, and its servo rows ``e_i = g(q_i) - p(t_i)`` become the
output error of a weighted least-squares cost::

    minimise   J = 1/2 sum_i h ( e_i^T W_y e_i + (u_i - u_r)^T W_u (u_i - u_r) )
    subject to c_i(z_i, x_{i-1}) = [ q_i - q_{i-1} - h y_i
                                     y_i - y_{i-1} - h M^-1 (-Phi_q^T lambda_i + Q_g + Q_f + H u_i)
                                     phi(q_i) ] = 0                     i = 0 .. N
               x_{-1} = x_r(0),    L (x_N - x_r(t_final)) = 0

``x_r = [q_rest; 0]`` are the rest states at the poses of ``p(0)`` and ``p(t_final)``,
``L = blkdiag(N, N)^T`` (``N`` an orthonormal basis of ``null(Phi_q)`` at the end's pose):
rest at both ends. ``W_y`` (``output_weight``, per output, 1/output unit^2) and ``W_u``
(``input_weight``, per input, 1/input unit^2) are diagonal; ``u_r`` is the static input at
the start's pose. With a small input weight the minimiser is the bounded inverse, its
output error a vanishing relaxation (docs/inversion.md).

The optimality (KKT) conditions with the multipliers ``mu_i`` of the rows and ``nu`` of
the end::

    dJ/dz_i + (dc_i/dz_i)^T mu_i + (dc_{i+1}/dx_i)^T mu_{i+1} [+ L^T nu at i = N] = 0
    c_i = 0,      L (x_N - x_r(t_final)) = 0

are one square sparse system in ``w = [z_0, mu_0, ..., z_N, mu_N, nu]``. Its Jacobian
holds the Hessian of the Lagrangian, exact by CasADi's AD of the one row
(:func:`optimal_block`), block tridiagonal; it is solved by Newton's method with the
sparse LU of :func:`~servoctc.inversion.horizon.solve_horizon`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import scipy.sparse

from ..equations import servo_step, unknowns
from ..equations.cache import of_model
from ..model import Model
from .horizon import horizon_block

if TYPE_CHECKING:
    from .result import FeedforwardResult

__all__ = ["OptimalProblem", "StepGrowth", "optimal_block", "step_growth"]


def optimal_block(model: Model) -> ca.Function:
    """``(z_i, x_{i-1}, p_i, h, mu_i, w_y, w_u, u_r) -> (c, dc/dz, dc/dx, dJ_i/dz,
    H, e, J_i)``: one row of the optimal-control inversion (module docstring), ``H`` the
    Hessian of ``J_i + mu_i^T c_i`` in ``[z_i; x_{i-1}]``; built once per model from the
    residual of eq. (8) (:func:`servoctc.equations.servo_step`)."""
    return of_model(model).get("inversion.optimal_block", lambda: _build(model))


def _build(md: Model) -> ca.Function:
    n, l, lg, m = md.n, md.l, md.l_g, md.m
    nz = unknowns(md)
    z, x = ca.SX.sym("z", nz), ca.SX.sym("x_prev", 2 * n)
    p, h = ca.SX.sym("p", lg), ca.SX.sym("h")
    mu = ca.SX.sym("mu", 2 * n + m)
    wy, wu, ur = ca.SX.sym("w_y", lg), ca.SX.sym("w_u", l), ca.SX.sym("u_r", l)
    zero = ca.SX(n, n)
    F = servo_step(md).F(z, x[:n], x[n:], x[:n], x[n:], p, zero, zero, h)
    c = ca.vertcat(F[: 2 * n], F[2 * n + lg :])
    e = F[2 * n : 2 * n + lg]
    du = z[2 * n : 2 * n + l] - ur
    J = 0.5 * h * (ca.dot(wy * e, e) + ca.dot(wu * du, du))
    H = ca.hessian(J + ca.dot(mu, c), ca.vertcat(z, x))[0]
    outs = [c, ca.jacobian(c, z), ca.jacobian(c, x), ca.gradient(J, z), H, e, J]
    return ca.Function(
        "inversion_optimal_block",
        [z, x, p, h, mu, wy, wu, ur],
        [ca.densify(o) for o in outs],
        ["z", "x_prev", "p", "h", "mu", "w_y", "w_u", "u_r"],
        ["c", "Jz", "Jx", "gz", "H", "e", "J"],
    )


def _dense_block(r0: np.ndarray, c0: np.ndarray, nr: int, nc: int) -> tuple[Any, Any]:
    """Rows and columns of dense ``nr x nc`` blocks at the offsets ``(r0[k], c0[k])``,
    each block row-major."""
    rr, cc = np.meshgrid(np.arange(nr), np.arange(nc), indexing="ij")
    return (
        (r0[:, None] + rr.ravel()[None, :]).ravel(),
        (c0[:, None] + cc.ravel()[None, :]).ravel(),
    )


class OptimalProblem:
    """The KKT system of the optimal-control inversion (module docstring): the residual
    and its sparse Jacobian, for :func:`~servoctc.inversion.horizon.solve_horizon`.

    Parameters
    ----------
    model : Model
        A square model.
    h : float
        Step, s.
    P : array_like
        ``(N + 1) x l``: ``p(t_i)``.
    x_start, x_end : array_like
        The rest states ``[q_rest; 0]`` (``2 n``) of the two ends.
    L : array_like
        ``n_e x 2 n``: the end's rows (the independent components of the state there).
    output_weight, input_weight : array_like
        The diagonals of ``W_y`` (``l``) and ``W_u`` (``l``).
    u_ref : array_like
        ``u_r`` (``l``).
    """

    def __init__(
        self,
        model: Model,
        h: float,
        P: Any,
        x_start: Any,
        x_end: Any,
        L: Any,
        output_weight: Any,
        input_weight: Any,
        u_ref: Any,
    ) -> None:
        self.model, self.h = model, float(h)
        n2 = 2 * model.n
        self.P = np.ascontiguousarray(np.asarray(P, dtype=float).T)  # l x (N + 1)
        self.rows = K = self.P.shape[1]
        self.x_start = np.asarray(x_start, dtype=float)
        self.x_end = np.asarray(x_end, dtype=float)
        self.L = np.asarray(L, dtype=float)
        self.wy = np.asarray(output_weight, dtype=float)
        self.wu = np.asarray(input_weight, dtype=float)
        self.ur = np.asarray(u_ref, dtype=float)
        self.nz, self.nc, self.ne = unknowns(model), n2 + model.m, self.L.shape[0]
        self.b = b = self.nz + self.nc  # a row's unknowns: z_i, then mu_i
        self.size = K * b + self.ne
        shared = [3, 5, 6, 7]  # h and the weights: the same for every row
        self._map = optimal_block(model).map("inversion_optimal_blocks", "serial", K, shared, [])
        nz, nc, ne = self.nz, self.nc, self.ne
        base = np.arange(K, dtype=np.int64) * b
        lo, hi = base[:-1], base[1:]
        pieces = [
            _dense_block(base, base, nz, nz),  # d s_i / d z_i: H_zz of row i
            _dense_block(lo, lo, n2, n2),  # d s_i / d x_i: H_xx of row i + 1
            _dense_block(hi, lo, nz, n2),  # d s_i / d x_{i-1}: H_zx of row i
            _dense_block(lo, hi, n2, nz),  # d s_{i-1} / d z_i: its transpose
            _dense_block(base, base + nz, nz, nc),  # d s_i / d mu_i: (dc_i/dz_i)^T
            _dense_block(lo, hi + nz, n2, nc),  # d s_i / d mu_{i+1}: (dc_{i+1}/dx_i)^T
            _dense_block(base + nz, base, nc, nz),  # d c_i / d z_i
            _dense_block(hi + nz, lo, nc, n2),  # d c_i / d x_{i-1}
        ]
        if ne:
            last, end = np.array([(K - 1) * b]), np.array([K * b])
            pieces += [_dense_block(last, end, n2, ne), _dense_block(end, last, ne, n2)]
        self._rows = np.concatenate([r for r, _ in pieces])
        self._cols = np.concatenate([c for _, c in pieces])
        self.output_error = np.zeros((K, model.l_g))
        self.cost = 0.0

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Z, MU, nu)``: ``Z`` is ``(N + 1) x nz`` (row ``i`` is ``z_i``), ``MU`` the
        rows' multipliers, ``nu`` the end's."""
        k = self.rows * self.b
        B = w[:k].reshape(self.rows, self.b)
        return B[:, : self.nz], B[:, self.nz :], w[k:]

    def pack(self, Z: np.ndarray) -> np.ndarray:
        """``w`` with the rows ``Z`` and zero multipliers (an initial guess)."""
        w = np.zeros(self.size)
        w[: self.rows * self.b].reshape(self.rows, self.b)[:, : self.nz] = Z
        return w

    def _evaluate(self, w: np.ndarray, jacobian: bool) -> tuple[np.ndarray, Any]:
        K, b, nz, nc, ne = self.rows, self.b, self.nz, self.nc, self.ne
        n2 = 2 * self.model.n
        Z, MU, nu = self.unpack(w)
        X = np.empty((n2, K))
        X[:, 0] = self.x_start
        X[:, 1:] = Z[:-1, :n2].T
        out = self._map(Z.T, X, self.P, self.h, MU.T, self.wy, self.wu, self.ur)
        c = np.asarray(out[0], dtype=float).T
        Jz = np.asarray(out[1], dtype=float).reshape(nc, K, nz).transpose(1, 0, 2)
        Jx = np.asarray(out[2], dtype=float).reshape(nc, K, n2).transpose(1, 0, 2)
        S = np.asarray(out[3], dtype=float).T + np.einsum("kij,ki->kj", Jz, MU)
        S[:-1, :n2] += np.einsum("kij,ki->kj", Jx[1:], MU[1:])
        self.output_error = np.asarray(out[5], dtype=float).T
        self.cost = float(np.sum(np.asarray(out[6], dtype=float)))
        R = np.empty(self.size)
        Rb = R[: K * b].reshape(K, b)
        Rb[:, :nz], Rb[:, nz:] = S, c
        if ne:
            Rb[-1, :n2] += self.L.T @ nu
            R[K * b :] = self.L @ (Z[-1, :n2] - self.x_end)
        if not jacobian:
            return R, None
        nv = nz + n2
        H = np.asarray(out[4], dtype=float).reshape(nv, K, nv).transpose(1, 0, 2)
        Hzx = H[1:, :nz, nz:]
        vals = [
            H[:, :nz, :nz].ravel(),
            H[1:, nz:, nz:].ravel(),
            Hzx.ravel(),
            Hzx.transpose(0, 2, 1).ravel(),
            Jz.transpose(0, 2, 1).ravel(),
            Jx[1:].transpose(0, 2, 1).ravel(),
            Jz.ravel(),
            Jx[1:].ravel(),
        ]
        if ne:
            vals += [self.L.T.ravel(), self.L.ravel()]
        J = scipy.sparse.csc_matrix(
            (np.concatenate(vals), (self._rows, self._cols)), shape=(self.size, self.size)
        )
        return R, J

    def residual(self, w: np.ndarray) -> np.ndarray:
        return self._evaluate(w, False)[0]

    def residual_and_jacobian(self, w: np.ndarray) -> tuple[np.ndarray, scipy.sparse.csc_matrix]:
        return self._evaluate(w, True)


@dataclass(frozen=True)
class StepGrowth:
    """How the exact rows of eq. (8) (the servo rows kept: the forward step, or the
    square horizon solve) propagate a perturbation along an inverse (:func:`step_growth`).

    Attributes
    ----------
    t : numpy.ndarray
        ``t_1 .. t_N``, s.
    radius : numpy.ndarray
        The spectral radius of the one-step map ``Phi_i = dx_i/dx_{i-1}`` at each row.
    log_growth : numpy.ndarray
        ``t_0 .. t_N``: the cumulative natural log of the growth of the most amplified
        direction of ``Phi_i ... Phi_1`` (QR iteration), 0 at ``t_0``.
    """

    t: np.ndarray
    radius: np.ndarray
    log_growth: np.ndarray

    @property
    def window(self) -> float:
        """The largest growth over any interval, natural log: a perturbation of the
        rows is amplified up to ``exp(window)``."""
        L = self.log_growth
        return float(np.max(L - np.minimum.accumulate(L), initial=0.0))


def step_growth(model: Model, ff: FeedforwardResult) -> StepGrowth:
    """The one-step maps ``Phi_i = -(dF/dz_i)^-1 dF/dx_{i-1}`` (their ``x`` part) of the
    exact rows of eq. (8) (:func:`~servoctc.inversion.horizon.horizon_block`), linearised
    along the rows of ``ff``, and the growth of their product (:class:`StepGrowth`): where
    it exceeds ``1/eps``, the forward step diverges from round-off, and no boundary
    condition of the square horizon system can bound it (docs/inversion.md)."""
    n2 = 2 * model.n
    blk = horizon_block(model)
    Z = np.hstack([ff.q, ff.qdot, ff.u, ff.lam])
    X = np.vstack([np.r_[ff.q[0], np.zeros(model.n)], Z[:-1, :n2]])
    _, Jz, Jx = blk.map(len(ff), "serial")(Z.T, X.T, ff.p.T, ff.h)
    nz = Z.shape[1]
    Jz = np.asarray(ca.densify(Jz), dtype=float).reshape(nz, len(ff), nz).transpose(1, 0, 2)
    Jx = np.asarray(ca.densify(Jx), dtype=float).reshape(nz, len(ff), n2).transpose(1, 0, 2)
    maps = -np.linalg.solve(Jz[1:], Jx[1:])[:, :n2]
    radius = np.max(np.abs(np.linalg.eigvals(maps)), axis=1)
    Q = np.linalg.qr(np.random.default_rng(0).standard_normal((n2, 2)))[0]
    logs = np.empty(maps.shape[0])
    for i, P in enumerate(maps):
        Q, R = np.linalg.qr(P @ Q)
        logs[i] = np.log(abs(R[0, 0]))
    return StepGrowth(ff.t[1:].copy(), radius, np.concatenate([[0.0], np.cumsum(logs)]))
