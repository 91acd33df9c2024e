r"""A small dense strictly convex QP: the inner problem of the bounded step solver.

Solves::

    minimise    1/2 e^T Q e + c^T e          Q symmetric positive definite (k x k)
    subject to  N^T e <= b                   one column of N per inequality row

by the dual active-set method of Goldfarb and Idnani (Math. Programming 27, 1983): it
starts at the unconstrained minimum ``-Q^-1 c`` and adds the most violated row, dropping
an active row whenever its multiplier would turn negative. Every iterate is dual
feasible; the method ends in finitely many changes of the active set at the exact
solution, or proves the rows infeasible (a violated row whose normal is a nonnegative
combination of the active normals: no ``e`` can meet them all).

Why this and not a general QP code (CasADi's ``qrqp``, daqp, proxsuite, OSQP): the
bounded step solver condenses each Gauss-Newton subproblem onto the released
servo-constraints, so the QP has at most ``l`` unknowns (two in the paper's case) and
``2 l`` rows. At that size a general solver's setup costs more than the whole solve; this
one is a few dozen lines, needs no dependency, and the same algorithm runs in the
compiled runtime (``servoctc_ctrl.c``, ``sv_dual_qp``) so that the backends agree to
round-off. Tests compare it with an independent solution by enumeration of the KKT
systems.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["QP_TOL", "QPResult", "dual_active_set"]

#: relative tolerance of a row's violation, ``N_i'e - b_i <= QP_TOL (1 + |b_i|)``
QP_TOL = 1e-10


class QPResult(NamedTuple):
    e: np.ndarray  #: the minimiser (the last iterate when not ``ok``)
    active: tuple[int, ...]  #: the active rows at the solution
    multipliers: np.ndarray  #: their multipliers (>= 0)
    changes: int  #: additions plus removals of rows
    status: str  #: "ok", "infeasible", "max_iter" or "singular" (Q not positive definite)


def dual_active_set(
    Q: np.ndarray,
    c: np.ndarray,
    N: np.ndarray,
    b: np.ndarray,
    *,
    tol: float = QP_TOL,
    max_changes: int = 100,
) -> QPResult:
    """``min 1/2 e'Qe + c'e  s.t.  N'e <= b`` (see the module docstring). A row counts as
    violated when ``N_i'e - b_i > tol * (1 + |b_i|)``."""
    r = N.shape[1]
    try:
        L = np.linalg.cholesky(Q)
    except np.linalg.LinAlgError:  # Q not positive definite (a singular condensed step)
        return QPResult(np.zeros(Q.shape[0]), (), np.zeros(0), 0, "singular")

    def qinv(v: np.ndarray) -> np.ndarray:
        return np.linalg.solve(L.T, np.linalg.solve(L, v))

    e = -qinv(c)
    active: list[int] = []
    mu = np.zeros(0)
    changes = 0
    thresh = tol * (1.0 + np.abs(b))
    while True:
        viol = N.T @ e - b if r else np.zeros(0)
        if active:
            viol[active] = 0.0
        p = int(np.argmax(viol - thresh)) if r else -1
        if r == 0 or viol[p] <= thresh[p]:
            return QPResult(e, tuple(active), mu, changes, "ok")
        mu_p = 0.0
        while True:
            if changes >= max_changes:
                return QPResult(e, tuple(active), mu, changes, "max_iter")
            np_ = N[:, p]
            qn = qinv(np_)
            if active:
                NA = N[:, active]
                QNA = qinv(NA)
                rr = np.linalg.solve(NA.T @ QNA, NA.T @ qn)
                z = qn - QNA @ rr
            else:
                rr, z = np.zeros(0), qn
            s = float(np_ @ e - b[p])
            nz = float(np_ @ z)
            t2 = s / nz if nz > 1e-14 * max(1.0, float(np_ @ qn)) else np.inf
            pos = rr > 1e-14
            t1, jdrop = np.inf, -1
            if pos.any():
                ratios = np.where(pos, mu / np.where(pos, rr, 1.0), np.inf)
                jdrop = int(np.argmin(ratios))
                t1 = float(ratios[jdrop])
            if not np.isfinite(t1) and not np.isfinite(t2):
                return QPResult(e, tuple(active), mu, changes, "infeasible")
            t = min(t1, t2)
            if np.isfinite(t2):
                e = e - t * z
            mu = mu - t * rr
            mu_p += t
            if t2 <= t1:
                active.append(p)
                mu = np.append(mu, mu_p)
                changes += 1
                break
            del active[jdrop]
            mu = np.delete(mu, jdrop)
            changes += 1
