r"""The workspace's balances and margins, vectorised over poses (docs/planning.md).

**Balances.** The static balance of a constant task ``p``
(:func:`servoctc.equations.static_balance`)::

    R(w, p) = [ g(q) - p ;  phi(q) ;  Q_g + Q_f(q, 0) + H(q) u - Phi_q(q)^T lambda ] = 0,
    w = [q, u, lambda]

is solved for all poses of a chunk at once: Newton's method on the stacked balances (the
model's CasADi function ``map``-ped over the poses), by continuation from the scenario's
start pose (``CONTINUATION`` stages along the straight line to each pose). A square model
(as many inputs as outputs) has a square ``dR/dw``: a batched dense solve. A redundant
model (``l`` inputs for ``l_g < l`` outputs, e.g. the six-fan robot) has ``l - l_g`` more
unknowns than equations: the minimum-norm Newton step ``dw = pinv(dR/dw) R`` (batched)
converges to one balance of the family.

**Margins.** The margin is the largest ``t`` with a balance whose inputs keep ``t`` from
every finite limit::

    maximise t   subject to   R(w, p) = 0,   lower + t <= u <= upper - t

* Square model: the balance fixes ``u``, so the margin is ``min_k min(u_k - lower_k,
  upper_k - u_k)``.
* Redundant model: at the balance's ``q`` the force equations are linear in ``(u,
  lambda)``, and their solutions are ``w + N z`` with ``N`` the null space of
  ``dR/dw`` (an orthonormal basis from its SVD, ``l - l_g`` columns for full row rank).
  Where ``N``'s rows of ``q`` vanish (checked, to ``NULL_Q_TOL``: the redundancy does not
  move the pose, as for the six-fan robot, whose fans of a pair act along one line), the
  family is exactly ``u = u_0 + N_u z``, and the margin is the LP in ``(z, t)``::

      maximise t   subject to   lower + t <= u_0 + N_u z <= upper - t

  solved by HiGHS (:func:`scipy.optimize.linprog`) for a whole chunk at once: the
  chunk's LPs are independent blocks of one block-diagonal LP whose objective is the sum
  of the ``t``; its optimum is every block's optimum.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._core.errors import ConfigError
from ..equations import static_balance

if TYPE_CHECKING:
    from ..model import Model

__all__ = [
    "CHUNK",
    "CONTINUATION",
    "MAX_ITER",
    "TOL",
    "balance_poses",
    "margins",
    "solve_chunk",
]

#: the stages of the continuation from the start pose to each pose
CONTINUATION = 4
#: Newton's tolerance on the balance's residual (infinity norm) and its iterations per stage
TOL = 1e-10
MAX_ITER = 30
#: poses per chunk of work
CHUNK = 256
#: a redundant model's null directions must leave q alone to this (infinity norm)
NULL_Q_TOL = 1e-8


def _step(Jb: np.ndarray, R: np.ndarray, square: bool) -> np.ndarray:
    """Newton steps of the stacked systems ``Jb`` (K x rows x cols), residuals R (K x rows):
    the solve (square) or the minimum-norm step (redundant)."""
    if square:
        return np.linalg.solve(Jb, R[:, :, None])[:, :, 0]
    return np.einsum("kij,kj->ki", np.linalg.pinv(Jb), R)


def solve_chunk(
    md: Model, P: np.ndarray, w0: np.ndarray, p0: np.ndarray, shift: np.ndarray | None = None
) -> tuple:
    """The balances of the rows of ``P`` (K x l_g) by continuation from ``(w0, p0)``:
    ``(W, ok)``, W K x (n + l + m); rows without a balance are NaN. ``shift``: a constant
    subtracted from the residual (the dynamic variant's ``[0; 0; M qdd]``)."""
    fn = static_balance(md)
    square = not md.redundant
    K, nw = P.shape[0], w0.size
    nr = md.n + md.l_g + md.m
    fmap = fn.map(K, "serial")
    W = np.tile(w0, (K, 1))
    ok = np.ones(K, dtype=bool)
    for stage in range(1, CONTINUATION + 1):
        Ps = p0 + (P - p0) * (stage / CONTINUATION)
        conv = np.zeros(K, dtype=bool)
        for it in range(MAX_ITER + 1):
            R, J = fmap(W.T, Ps.T)
            R = np.asarray(R, float).T  # K x nr
            if shift is not None:
                R = R - shift
            res = np.max(np.abs(R), axis=1)
            conv = np.isfinite(res) & (res <= TOL)
            active = ok & ~conv & np.isfinite(res)
            if not np.any(active) or it == MAX_ITER:
                break
            Jb = np.asarray(J.full(), float).reshape(nr, K, nw).transpose(1, 0, 2)
            idx = np.flatnonzero(active)
            try:
                dW = _step(Jb[idx], R[idx], square)
            except np.linalg.LinAlgError:  # some singular: one by one
                dW = np.zeros((idx.size, nw))
                for j, i in enumerate(idx):
                    try:
                        dW[j] = _step(Jb[i][None], R[i][None], square)[0]
                    except np.linalg.LinAlgError:
                        ok[i] = False
            W[idx] -= dW
        ok &= conv
        W[~ok] = np.nan
    return W, ok


def balance_poses(
    model: Model,
    P: np.ndarray,
    w0: np.ndarray,
    p0: np.ndarray,
    shift: np.ndarray | None = None,
) -> tuple:
    """The static balances of the poses ``P`` (K x l_g, the model's output order) by the
    vectorised continuation of the module docstring from the balance ``w0 = [q, u,
    lambda]`` of ``p0``: ``(W, ok)``; rows without a balance are NaN."""
    P = np.atleast_2d(np.asarray(P, float))
    W = np.empty((P.shape[0], w0.size))
    ok = np.zeros(P.shape[0], dtype=bool)
    for a in range(0, P.shape[0], CHUNK):
        W[a : a + CHUNK], ok[a : a + CHUNK] = solve_chunk(model, P[a : a + CHUNK], w0, p0, shift)
    return W, ok


def chunk_worker(item: tuple) -> tuple:
    """One chunk on an executor: the model built (once per process) from its ``[model]``
    spec, then :func:`solve_chunk`."""
    from ..scenario.files import build_model
    from ..scenario.spec import ModelSpec

    start, model_spec, base_dir, P, w0, p0, shift = item
    md, _ = build_model(ModelSpec.model_validate(model_spec), base_dir)
    W, ok = solve_chunk(md, P, w0, p0, shift)
    return start, W, ok


def margins(
    md: Model,
    W: np.ndarray,
    ok: np.ndarray,
    P: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The margins (N; NaN without a balance or without a finite limit) and the inputs
    (K x l) of the balances ``W`` of the poses ``P`` (module docstring)."""
    n, l = md.n, md.l
    U = W[:, n : n + l].copy()
    if md.redundant:
        M = np.full(W.shape[0], np.nan)
        for a in range(0, W.shape[0], CHUNK):
            sl = slice(a, a + CHUNK)
            M[sl], U[sl] = _lp_chunk(md, W[sl], ok[sl], P[sl], lo, hi)
        return M, U
    with np.errstate(invalid="ignore"):
        gaps = np.concatenate([U - lo, hi - U], axis=1)
    gaps = np.where(np.isfinite(gaps), gaps, np.inf)
    margin = np.min(gaps, axis=1)
    margin = np.where(ok, margin, np.nan)
    margin[np.isinf(margin)] = np.nan  # no finite limit at all: no margin to report
    return margin, U


def null_spaces(md: Model, W: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Orthonormal null spaces of ``dR/dw`` at the balances ``W`` (K x (n+l+m) x r), r =
    l - l_g; ConfigError if one has rows of ``q`` (the redundancy would move the pose) or
    if ``dR/dw`` is rank deficient there."""
    K, nw = W.shape
    nr = md.n + md.l_g + md.m
    _, J = static_balance(md).map(K, "serial")(W.T, P.T)
    Jb = np.asarray(J.full(), float).reshape(nr, K, nw).transpose(1, 0, 2)
    _, s, Vt = np.linalg.svd(Jb)
    if np.any(s[:, -1] <= 1e-9 * s[:, 0]):
        raise ConfigError(
            f"workspace: the static balance of {md.name!r} is rank deficient at a pose; "
            "the LP over its redundant inputs needs a full-rank balance"
        )
    N = Vt[:, nr:, :].transpose(0, 2, 1)
    moved = float(np.max(np.abs(N[:, : md.n, :]))) if N.size else 0.0
    if moved > NULL_Q_TOL:
        raise ConfigError(
            f"workspace: the redundant inputs of {md.name!r} move the pose (null direction "
            f"with |dq| = {moved:.3g}); the LP margin needs a redundancy at fixed q"
        )
    return N


def _lp_chunk(
    md: Model, W: np.ndarray, ok: np.ndarray, P: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The LP margins of one chunk of a redundant model (module docstring)."""
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    n, l = md.n, md.l
    K = W.shape[0]
    M = np.full(K, np.nan)
    U = W[:, n : n + l].copy()
    idx = np.flatnonzero(ok)
    fin_lo, fin_hi = np.flatnonzero(np.isfinite(lo)), np.flatnonzero(np.isfinite(hi))
    if idx.size == 0 or fin_lo.size + fin_hi.size == 0:
        return M, U
    N = null_spaces(md, W[idx], P[idx])[:, n : n + l, :]  # K' x l x r
    r = N.shape[2]
    u0 = W[idx, n : n + l]
    nv = r + 1  # z, t per pose
    # rows per pose: -N_u z + t <= u0 - lo (finite lo), N_u z + t <= hi - u0 (finite hi)
    A_blk = np.concatenate(
        [
            np.concatenate([-N[:, fin_lo, :], np.ones((idx.size, fin_lo.size, 1))], axis=2),
            np.concatenate([N[:, fin_hi, :], np.ones((idx.size, fin_hi.size, 1))], axis=2),
        ],
        axis=1,
    )  # K' x rows x nv
    b = np.concatenate([u0[:, fin_lo] - lo[fin_lo], hi[fin_hi] - u0[:, fin_hi]], axis=1)
    nrow = A_blk.shape[1]
    kk, ii, jj = np.meshgrid(np.arange(idx.size), np.arange(nrow), np.arange(nv), indexing="ij")
    A = coo_matrix(
        (A_blk.ravel(), ((kk * nrow + ii).ravel(), (kk * nv + jj).ravel())),
        shape=(idx.size * nrow, idx.size * nv),
    ).tocsr()
    c = np.zeros(idx.size * nv)
    c[r::nv] = -1.0  # maximise the sum of the t
    span = float(np.max(np.abs(b))) if b.size else 1.0
    bounds = [(None, None)] * r + [(None, 10.0 * span + 1.0)]
    sol = linprog(c, A_ub=A, b_ub=b.ravel(), bounds=bounds * idx.size, method="highs")
    if sol.status != 0:
        raise ConfigError(f"workspace: the margins' LP failed ({sol.message})")
    x = sol.x.reshape(idx.size, nv)
    M[idx] = x[:, r]
    U[idx] = u0 + np.einsum("kir,kr->ki", N, x[:, :r])
    return M, U
