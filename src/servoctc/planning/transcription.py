r"""The fastest rest-to-rest move as a nonlinear program: a direct transcription of the
servo-constraint DAE, solved by IPOPT (``casadi.nlpsol``).

The rows are those of the stable inverse (:mod:`servoctc.inversion.horizon`): one
Backward-Euler step of eq. (8) with zero gains per row, generated from the model
(:func:`servoctc.inversion.horizon_block`). Row ``i = 1 .. N`` at ``t_i = i h`` has the
unknowns ``z_i = [q_i, y_i, u_i, lambda_i]`` and, the outputs being free now, ``p_i``::

    F(z_i; x_{i-1}, p_i, h) = 0            (nz rows: dynamics, g(q_i) = p_i, phi(q_i) = 0)
    x_0 = [q_s; 0]                          rest at the start (row 0 is the static balance)
    N_e^T (q_N - q_e) = 0,  N_e^T y_N = 0   rest at the end (N_e: a basis of null Phi_q(q_e))
    lower <= u_i <= upper                   every limit at every step

The end condition is written in the ``n - m`` directions along the constraint manifold
only (``phi(q_N) = 0`` and ``phi(q_{N-1}) = 0`` hold already), so that the constraints'
Jacobian keeps full row rank. With the path ``"line"``, ``p_i = p_s + s_i (p_e - p_s)``
with one unknown ``s_i`` per row instead of ``p_i`` (so ``N + 1 >= 2 (n - m)``); with the
path ``"free"`` the outputs that move are the unknowns ``p_i``, each in the box of its
move (``path_margin``), and the others stay at their value.

The step ``h = T / N`` is an unknown (free final time). The objective, in seconds::

    J = T + smoothness * sum_{i=1}^{N+1} sum_k ((u_{i,k} - u_{i-1,k}) / U_k)^2 / h

is the move time plus ``smoothness`` (s^2) times the discrete ``int (du/dt / U)^2 dt``,
with ``u_0`` and ``u_{N+1}`` the rest inputs of the two ends and ``U_k`` a force scale per
input (the largest of its rest values and finite limits, or of the other inputs' when all
are zero). ``smoothness = 0`` leaves the time alone: bang-bang inputs where the limits
allow. The unknowns are scaled (the inputs by ``U_k``, the multipliers by the rest's) and
the objective by the warm start's move time.

IPOPT (shipped in the casadi wheel, with MUMPS) runs on the exact Hessian of the
Lagrangian (CasADi's AD through a ``map`` of the rows, expanded to SX). With equal
``h_bounds`` the step is fixed and ``time_weight = 0`` leaves the smoothness alone: the
polish of :func:`servoctc.planning.plan`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from ..equations import unknowns
from ..inversion import horizon_block
from ..model import Model
from .task import MoveTask

__all__ = ["PATHS", "Transcription", "TranscriptionResult", "input_scales"]

#: the path shapes of a plan: the outputs free, or on the straight line between the ends
PATHS = ("free", "line")


def input_scales(task: MoveTask) -> np.ndarray:
    """``U_k``: the largest of the input's rest values and finite limits (module
    docstring); inputs where all are zero take the largest of the others' (or 1)."""
    cols = [np.abs(task.rest_start.u), np.abs(task.rest_end.u)]
    for b in (task.lower, task.upper):
        cols.append(np.where(np.isfinite(b), np.abs(b), 0.0))
    U = np.max(np.vstack(cols), axis=0)
    fallback = float(np.max(U)) if np.max(U) > 0 else 1.0
    return np.where(U > 0, U, fallback)


def _row_function(md: Model) -> ca.Function:
    """``(z, x_prev, p, h) -> F``: the first output of the inversion's block, on its own
    (the Jacobian blocks, unused, are left out of the expression graph)."""
    blk = horizon_block(md)
    args = [ca.SX.sym(nm, blk.sparsity_in(k)) for k, nm in enumerate(blk.name_in())]
    return ca.Function("plan_row", args, [blk(*args)[0]], list(blk.name_in()), ["F"])


@dataclass(frozen=True, eq=False)
class TranscriptionResult:
    """What IPOPT returned, unscaled: the rows ``0 .. N`` (row 0 the start's rest)."""

    h: float
    q: np.ndarray  #: (N + 1) x n
    y: np.ndarray  #: (N + 1) x n, the Backward-Euler velocities
    u: np.ndarray  #: (N + 1) x l
    lam: np.ndarray  #: (N + 1) x m
    p: np.ndarray  #: (N + 1) x l, the outputs g(q_i)
    status: str  #: IPOPT's return status
    success: bool
    iterations: int
    objective: float
    smoothness_term: float  #: the smoothness part of J, s
    max_residual: float  #: of the equality constraints, at the returned point
    wall_time_s: float
    build_time_s: float

    @property
    def steps(self) -> int:
        return self.q.shape[0] - 1

    @property
    def move_time(self) -> float:
        return self.steps * self.h


class Transcription:
    """The NLP of the module docstring for ``task`` with ``N`` steps.

    Parameters
    ----------
    task : MoveTask
    N : int
        Steps of the transcription (rows ``1 .. N``).
    path : {"free", "line"}
    smoothness : float
        Weight of the smoothness term, s^2 (0: the time alone).
    lower, upper : array_like, optional
        The input limits (default the task's); ``-inf``/``inf`` where unbounded.
    h_bounds : (float, float)
        Bounds of the step h, s (equal: a fixed step, the move time ``N h`` given).
    time_scale : float
        The objective is divided by it (s; the warm start's move time).
    time_weight : float
        The weight of ``T`` in the objective (1; 0 with a fixed step: the smoothness
        alone).
    path_margin : float
        The free path keeps each output ``k`` within ``[min(p_s, p_e) - w_k, max(p_s,
        p_e) + w_k]``, ``w_k = path_margin |p_e - p_s|``: an output that does not move
        stays where it is, and none leaves the neighbourhood of its move (the model's
        cables have no length limits of their own).
    ipopt : dict
        Options passed to IPOPT (``{"tol": 1e-8, ...}``), over the defaults here.
    """

    def __init__(
        self,
        task: MoveTask,
        N: int,
        *,
        path: str = "free",
        smoothness: float = 0.0,
        lower: Any = None,
        upper: Any = None,
        h_bounds: tuple[float, float],
        time_scale: float = 1.0,
        time_weight: float = 1.0,
        path_margin: float = 0.25,
        ipopt: dict[str, Any] | None = None,
    ) -> None:
        t0 = time.perf_counter()
        md = task.model
        self.task, self.N, self.path = task, int(N), path
        n, l, m = md.n, md.l, md.m
        nz = unknowns(md)
        self.nz = nz
        self.lower = np.asarray(task.lower if lower is None else lower, float)
        self.upper = np.asarray(task.upper if upper is None else upper, float)
        self.U = input_scales(task)
        lam_scale = np.maximum(
            np.maximum(np.abs(task.rest_start.lam), np.abs(task.rest_end.lam)), 1.0
        )
        self.S = np.concatenate([np.ones(2 * n), self.U, lam_scale])  # z = S * z_scaled
        # the free path's unknowns: the outputs that move (the others stay where they are)
        self.moving = np.flatnonzero(task.end != task.start)
        self.np_ = self.moving.size if path == "free" else 1
        nv = nz + self.np_
        self.nv = nv
        # the unknowns: w = [h, v_1, ..., v_N], v_i = [z_i / S, p_i or s_i]
        w = ca.MX.sym("w", 1 + N * nv)
        h = w[0]
        V = ca.reshape(w[1:], nv, N)
        Z = ca.times(V[:nz, :], ca.repmat(ca.DM(self.S), 1, N))
        if path == "free":
            E = np.zeros((l, self.np_))
            E[self.moving, np.arange(self.np_)] = 1.0
            base = np.where(task.end != task.start, 0.0, task.start)
            P = ca.repmat(ca.DM(base), 1, N) + ca.mtimes(ca.DM(E), V[nz:, :])
        else:
            d = ca.DM(task.end - task.start)
            P = ca.repmat(ca.DM(task.start), 1, N) + ca.mtimes(d, V[nz:, :])
        x0 = ca.DM(np.concatenate([task.rest_start.q, np.zeros(n)]))
        Xprev = ca.horzcat(x0, Z[: 2 * n, : N - 1])
        F = _row_function(md).map(N, "serial")(Z, Xprev, P, h)
        Ne = scipy.linalg.null_space(md.Phi_q(task.rest_end.q)) if m else np.eye(n)
        qN, yN = Z[:n, N - 1], Z[n : 2 * n, N - 1]
        end = ca.vertcat(
            ca.mtimes(ca.DM(Ne.T), qN - ca.DM(task.rest_end.q)), ca.mtimes(ca.DM(Ne.T), yN)
        )
        g = ca.vertcat(ca.vec(F), end)
        Us = V[2 * n : 2 * n + l, :]  # the inputs over U
        u0 = ca.DM(task.rest_start.u / self.U)
        ue = ca.DM(task.rest_end.u / self.U)
        dU = ca.horzcat(Us[:, 0] - u0, Us[:, 1:] - Us[:, :-1], ue - Us[:, N - 1])
        smooth = smoothness * ca.sumsqr(dU) / h
        J = (time_weight * N * h + smooth) / time_scale
        self._smooth_fn = ca.Function("smooth", [w], [smooth])
        self._g_fn = ca.Function("g", [w], [g])
        self.ng = int(g.numel())
        opts = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "expand": True,  # the MX graph expanded to SX: evaluations in a few microseconds
            "ipopt.tol": 1e-9,
            "ipopt.constr_viol_tol": 1e-9,
            "ipopt.max_iter": 3000,
            "ipopt.honor_original_bounds": "yes",  # the limits met exactly at the solution
        }
        for k, val in (ipopt or {}).items():
            opts[f"ipopt.{k}"] = val
        self.solver = ca.nlpsol("plan", "ipopt", {"x": w, "f": J, "g": g}, opts)
        # bounds of the unknowns
        lbv = np.full(nv, -np.inf)
        ubv = np.full(nv, np.inf)
        lbv[2 * n : 2 * n + l] = self.lower / self.U
        ubv[2 * n : 2 * n + l] = self.upper / self.U
        if path == "free":  # each output in the box of its move, widened by the margin
            a, b = np.minimum(task.start, task.end), np.maximum(task.start, task.end)
            wide = path_margin * (b - a)
            lbv[nz:], ubv[nz:] = (a - wide)[self.moving], (b + wide)[self.moving]
        self.lbx = np.concatenate([[h_bounds[0]], np.tile(lbv, N)])
        self.ubx = np.concatenate([[h_bounds[1]], np.tile(ubv, N)])
        if path == "free":  # p_N is g(q_e) by the end condition: a bound there is redundant
            self.lbx[-self.np_ :], self.ubx[-self.np_ :] = -np.inf, np.inf
        self.build_time_s = time.perf_counter() - t0

    def pack(self, h: float, Zrows: np.ndarray, Prows: np.ndarray | None = None) -> np.ndarray:
        """The unknowns from rows ``1 .. N`` of ``z`` (N x nz) and of ``p`` (N x l; for
        the path "line" the fraction ``s_i`` is fitted from them)."""
        task = self.task
        Zs = np.asarray(Zrows, float) / self.S
        if self.path == "free":
            extra = np.asarray(Prows, float)[:, self.moving]
        else:
            d = task.end - task.start
            extra = ((np.asarray(Prows, float) - task.start) @ d / (d @ d))[:, None]
        return np.concatenate([[h], np.hstack([Zs, extra]).ravel()])

    def unpack(self, w: np.ndarray) -> tuple[float, np.ndarray]:
        V = np.asarray(w[1:], float).reshape(self.N, self.nv)
        return float(w[0]), V[:, : self.nz] * self.S

    def solve(self, w0: np.ndarray) -> TranscriptionResult:
        md, task = self.task.model, self.task
        n, l = md.n, md.l
        t0 = time.perf_counter()
        sol = self.solver(x0=w0, lbx=self.lbx, ubx=self.ubx, lbg=0.0, ubg=0.0)
        wall = time.perf_counter() - t0
        st = self.solver.stats()
        self.last_stats = st
        w = np.asarray(sol["x"], float).ravel()
        h, Z = self.unpack(w)
        rest = np.concatenate(
            [task.rest_start.q, np.zeros(n), task.rest_start.u, task.rest_start.lam]
        )
        Z = np.vstack([rest, Z])
        q, y = Z[:, :n], Z[:, n : 2 * n]
        u, lam = Z[:, 2 * n : 2 * n + l], Z[:, 2 * n + l :]
        p = np.asarray(md.functions["g"].map(q.shape[0])(q.T), float).T
        gres = np.asarray(self._g_fn(w), float).ravel()
        return TranscriptionResult(
            h=h,
            q=q,
            y=y,
            u=u,
            lam=lam,
            p=p,
            status=str(st["return_status"]),
            success=bool(st["success"]),
            iterations=int(st["iter_count"]),
            objective=float(sol["f"]),
            smoothness_term=float(self._smooth_fn(w)),
            max_residual=float(np.max(np.abs(gres), initial=0.0)),
            wall_time_s=wall,
            build_time_s=self.build_time_s,
        )
