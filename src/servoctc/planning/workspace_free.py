r"""The climbing unit "free within its reach" (docs/planning.md).

For every pose of the grid: the best margin over the climbing unit's places ``c`` within
its reach ``[lo_j, hi_j]`` (one interval per free output, e.g. ``x_CU`` and ``y_CU``),
and the place that gives it::

    margin_free(p) = max_{c in reach} margin(p, c)

**Translation invariance (exact, checked).** The ceiling is a plane and gravity is
vertical: moving the whole robot by ``s`` along the ceiling moves every point by ``s``
and leaves every input and multiplier as it was. So the balance at ``(p_a, c)`` is the
balance at ``(p_a - c, 0)`` translated, with the same inputs, and::

    margin_free(p) = max_{c in reach} margin_0(p_a - c)

with ``margin_0`` the margin with the climbing unit at 0. The free output ``f`` pairs with
the gridded output ``a`` it carries along (``x_CU`` with ``x_SU``); :func:`pair_free` finds
the pair and checks the invariance numerically: the balance at ``p_0`` with ``f`` and
``a`` both moved by ``s`` is the start balance with its coordinates moved by ``s tau``
(``tau`` a 0/1 vector: the coordinates along that axis), to the balance's tolerance, and
the same inputs.

**Coarse search: the offsets' lattice.** The climbing unit's places on the lattice
``c_k = lo + k Delta`` (``Delta`` the grid's spacing along ``a``; ``FREE_LATTICE`` points
across the reach where ``a`` has one value) give offsets ``p_a - c_k`` on one lattice of
``N + K - 1`` points: ``margin_0`` on it is one fixed-climbing-unit workspace (vectorised
and on the executors, as any other), and each pose's best lattice place is a
sliding-window maximum over its ``K`` offsets.

**Refinement.** The margin is maximised over the continuous offsets by SciPy
(:func:`scipy.optimize.minimize`): for a square model SLSQP on the epigraph form ``max t
s.t. gap_k(d) >= t`` with the gaps' exact gradients (implicit differentiation of the
balance: ``dw/dp = (dR/dw)^-1 [I; 0; 0]``), for a redundant model Nelder-Mead on the LP
margin, restarted from its best with smaller simplices. The landscape is not concave (the
spatial robot's has a plateau at the centred place and narrow peaks off it), so the
refinement starts

* from every local maximum of the offsets' lattice, per level (the grid's other values;
  the ``MAX_PEAKS`` highest), over the lattice's whole extent: each pose takes the best
  refined peak inside its reach;
* from each pose's own best lattice offset, once per group of poses with the same level,
  the same offset and the same faces of their reaches touched, in the intersection of
  their reaches (so its optimum is valid for each of them): the optima on a reach's edge.

A refined place is kept only where it is better than the lattice's, so the result is
never below the coarse search's; it is the maximum over the reach wherever the best local
maximum is among those refined (a peak narrower than the lattice, which is as fine as the
grid, can be missed).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.errors import ConfigError
from ..equations import static_balance
from .workspace_balance import MAX_ITER, TOL, balance_poses, margins

if TYPE_CHECKING:
    from ..model import Model

__all__ = ["FREE_LATTICE", "FreeSearch", "pair_free", "search_free"]

#: lattice points across the reach of a free output whose paired axis has one value
FREE_LATTICE = 21
#: the shift of the invariance check (m)
PAIR_STEP = 0.1
#: refinements at most (the rest keep their lattice optimum)
MAX_REFINE = 20000
#: refined local maxima of the offsets' landscape per level at most
MAX_PEAKS = 16


def pair_free(
    md: Model,
    free: Sequence[str],
    axes: Sequence[str],
    w0: np.ndarray,
    p0: np.ndarray,
    shift: np.ndarray | None = None,
) -> dict[str, tuple[str, np.ndarray]]:
    """For each free output, the gridded output it carries along and ``tau`` (module
    docstring); ConfigError if the balance is not invariant under moving it with any."""
    out: dict[str, tuple[str, np.ndarray]] = {}
    for f in free:
        found = None
        for a in axes:
            if a in free or a in (v[0] for v in out.values()):
                continue
            tau = translation(md, (f, a), w0, p0, shift)
            if tau is not None:
                found = (a, tau)
                break
        if found is None:
            raise ConfigError(
                f"workspace: the free output {f!r} carries no gridded output along (the "
                f"grid's outputs are {list(axes)}): the static balance is not invariant "
                f"under moving {f!r} together with one of them; a free climbing unit needs "
                "the swinging unit's position along the same axis in the grid"
            )
        out[f] = found
    return out


def translation(
    md: Model,
    outputs: Sequence[str],
    w0: np.ndarray,
    p0: np.ndarray,
    shift: np.ndarray | None = None,
) -> np.ndarray | None:
    """``tau`` if moving ``outputs`` together by ``s`` moves the balance ``w0`` of ``p0``
    by ``s tau`` in its coordinates, ``tau`` a 0/1 vector, with the same inputs and
    multipliers (to the balance's tolerance); else None."""
    names = tuple(md.output_names)
    n = md.n
    p1 = p0.copy()
    for o in outputs:
        p1[names.index(o)] += PAIR_STEP
    W1, ok = balance_poses(md, p1[None], w0, p0, shift)
    if not ok[0]:
        return None
    tau = (W1[0, :n] - w0[:n]) / PAIR_STEP
    if np.max(np.abs(tau - np.round(tau))) > 1e-6:
        return None
    tau = np.round(tau)
    w1 = w0.copy()
    w1[:n] += PAIR_STEP * tau
    R = np.asarray(static_balance(md)(w1, p1)[0], float).ravel()
    if shift is not None:
        R = R - shift
    return tau if float(np.max(np.abs(R))) <= 1e3 * TOL else None


@dataclass(frozen=True, eq=False)
class FreeSearch:
    """The result of :func:`search_free`: per pose (flat, the grid's order) the best
    margin, its inputs, its balance (translated to the pose) and the climbing unit's
    place (K x len(free)), and the numbers of the search."""

    margin: np.ndarray
    U: np.ndarray
    W: np.ndarray
    ok: np.ndarray
    place: np.ndarray
    info: dict[str, Any]


def search_free(
    md: Model,
    axes: Sequence[str],
    values: Sequence[np.ndarray],
    base: np.ndarray,
    reach: Mapping[str, tuple[float, float] | None],
    lo: np.ndarray,
    hi: np.ndarray,
    w0: np.ndarray,
    p0: np.ndarray,
    solve: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    shift: np.ndarray | None = None,
) -> FreeSearch:
    """The free climbing unit's search (module docstring) on the grid ``axes x values``
    (the other outputs at ``base``); ``solve(P) -> (W, ok)`` computes balances (on the
    executor)."""
    names = tuple(md.output_names)
    free = tuple(reach)
    pairs = pair_free(md, free, axes, w0, p0, shift)
    shape = tuple(v.size for v in values)
    # the offsets' lattice of each free output's axis
    ext_values = [np.asarray(v, float) for v in values]
    lat: dict[str, dict[str, Any]] = {}
    for f in free:
        a, tau = pairs[f]
        k_ax = list(axes).index(a)
        v = np.asarray(values[k_ax], float)
        if reach[f] is None:  # the ceiling above the grid: the paired axis's range
            if v.size < 2:
                raise ConfigError(
                    f"workspace: the free output {f!r} needs its reach: the grid has one "
                    f"value of {a!r}, the output it carries along"
                )
            reach = {**reach, f: (float(v[0]), float(v[-1]))}
        rlo, rhi = reach[f]
        if v.size >= 2:
            step = (v[-1] - v[0]) / (v.size - 1)
        else:
            step = (rhi - rlo) / (FREE_LATTICE - 1) if rhi > rlo else 1.0
        K = int(np.floor((rhi - rlo) / step + 1e-9)) + 1
        d = v[0] - (rlo + (K - 1) * step) + step * np.arange(v.size + K - 1)
        ext_values[k_ax] = d
        lat[f] = {"axis": a, "k": k_ax, "tau": tau, "K": K, "step": step, "v": v, "d": d}
    # margin_0 on the extended grid, the free outputs at 0
    G = np.meshgrid(*ext_values, indexing="ij")
    ext_shape = G[0].shape
    P = np.tile(base, (G[0].size, 1))
    for a, g in zip(axes, G, strict=True):
        P[:, names.index(a)] = g.ravel()
    for f in free:
        P[:, names.index(f)] = 0.0
    W_ext, ok_ext = solve(P)
    M_ext, U_ext = margins(md, W_ext, ok_ext, P, lo, hi)
    # sliding-window maxima along each paired axis, tracking the chosen offsets
    best = np.where(ok_ext & np.isfinite(M_ext), M_ext, -np.inf).reshape(ext_shape)
    args = {f: np.broadcast_to(_iota(ext_shape, lat[f]["k"]), ext_shape) for f in free}
    for f in free:
        k_ax, K, N = lat[f]["k"], lat[f]["K"], shape[lat[f]["k"]]
        cur = np.full((*best.shape[:k_ax], N, *best.shape[k_ax + 1 :]), -np.inf)
        cur_args = {g: np.zeros(cur.shape, dtype=int) for g in free}
        for s in range(K):
            window = np.take(best, np.arange(s, s + N), axis=k_ax)
            better = window > cur
            cur = np.where(better, window, cur)
            for g in free:
                cur_args[g] = np.where(
                    better, np.take(args[g], np.arange(s, s + N), axis=k_ax), cur_args[g]
                )
        best, args = cur, cur_args
    best_flat = best.ravel()
    m_idx = {f: args[f].ravel() for f in free}
    # the flat index into the extended grid of each pose's best lattice offset
    grid_idx = np.unravel_index(np.arange(best_flat.size), shape)
    ext_idx = list(grid_idx)
    for f in free:
        ext_idx[lat[f]["k"]] = m_idx[f]
    flat = np.ravel_multi_index(tuple(ext_idx), ext_shape)
    ok = np.isfinite(best_flat)
    W = W_ext[flat].copy()
    U = U_ext[flat].copy()
    margin = np.where(ok, best_flat, np.nan)
    offs = np.stack([lat[f]["d"][m_idx[f]] for f in free], axis=1)  # K x J
    pose_vals = np.stack([lat[f]["v"][grid_idx[lat[f]["k"]]] for f in free], axis=1)
    refined = _refine(
        shift,
        md,
        names,
        free,
        lat,
        reach,
        ok,
        offs,
        pose_vals,
        grid_idx,
        axes,
        shape,
        W,
        U,
        margin,
        P[flat],
        lo,
        hi,
    )
    peaks = _peaks(md, free, lat, reach, ext_shape, M_ext, ok_ext, W_ext, P, lo, hi, shift)
    _take_peaks(free, lat, reach, shape, grid_idx, peaks, offs, pose_vals, W, U, margin)
    ok = np.isfinite(margin)
    place = pose_vals - offs
    place[~ok] = np.nan
    # the balance translated to the pose: q + sum_j c_j tau_j
    for j, f in enumerate(free):
        W[:, : md.n] += place[:, j : j + 1] * lat[f]["tau"][None, :]
    W[~ok] = np.nan
    U[~ok] = np.nan
    info = {
        "free": {f: [float(reach[f][0]), float(reach[f][1])] for f in free},
        "free_pairs": {f: lat[f]["axis"] for f in free},
        "free_lattice": {f: int(lat[f]["K"]) for f in free},
        "free_offsets_solved": int(P.shape[0]),
        "free_refined": refined + sum(len(v) for v in peaks.values()),
        "free_peaks": sum(len(v) for v in peaks.values()),
    }
    return FreeSearch(margin, U, W, ok, place, info)


def _iota(shape: tuple[int, ...], axis: int) -> np.ndarray:
    r = [1] * len(shape)
    r[axis] = shape[axis]
    return np.arange(shape[axis]).reshape(r)


def _refine(
    shift,
    md,
    names,
    free,
    lat,
    reach,
    ok,
    offs,
    pose_vals,
    grid_idx,
    axes,
    shape,
    W,
    U,
    margin,
    P_best,
    lo,
    hi,
) -> int:
    """Refine the best offsets in place (``offs``, ``W``, ``U``, ``margin``), one
    refinement per group of poses (module docstring); the number of refinements."""
    paired = {lat[f]["k"] for f in free}
    level_axes = [k for k in range(len(shape)) if k not in paired]
    # the faces of its reach a pose's best lattice offset lies on (d = v - hi, d = v - lo)
    rlo = np.array([reach[f][0] for f in free])
    rhi = np.array([reach[f][1] for f in free])
    tol = 1e-9 * (1.0 + np.abs(pose_vals).max())
    on_lo = np.abs(offs - (pose_vals - rhi)) <= tol
    on_hi = np.abs(offs - (pose_vals - rlo)) <= tol
    keys = np.concatenate(
        [
            np.array([grid_idx[k] for k in level_axes], dtype=np.int64).T.reshape(
                offs.shape[0], -1
            ),
            np.round(
                (offs - np.array([lat[f]["d"][0] for f in free]))
                / np.array([lat[f]["step"] for f in free])
            ).astype(np.int64),
            on_lo.astype(np.int64),
            on_hi.astype(np.int64),
        ],
        axis=1,
    )
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return 0
    _, inverse = np.unique(keys[idx], axis=0, return_inverse=True)
    inverse = np.asarray(inverse).ravel()
    groups = [idx[inverse == g] for g in range(int(inverse.max()) + 1)]
    groups.sort(key=lambda g: -g.size)
    count = 0
    steps = np.array([lat[f]["step"] for f in free])
    for members in groups[:MAX_REFINE]:
        # the members' reaches in offsets: d_j in [v - hi_j, v - lo_j]; their intersection
        box_lo = np.max(pose_vals[members] - np.array([reach[f][1] for f in free]), axis=0)
        box_hi = np.min(pose_vals[members] - np.array([reach[f][0] for f in free]), axis=0)
        i0 = members[0]
        p_base = P_best[i0].copy()
        cols = [names.index(lat[f]["axis"]) for f in free]
        got = _refine_one(
            md, p_base, cols, offs[i0], W[i0], margin[i0], box_lo, box_hi, lo, hi, steps, shift
        )
        count += 1
        if got is None:
            continue
        d, w, m, u = got
        for i in members:
            if m > margin[i]:
                offs[i], W[i], U[i], margin[i] = d, w, u, m
    return count


def _peaks(md, free, lat, reach, ext_shape, M_ext, ok_ext, W_ext, P, lo, hi, shift) -> dict:
    """Per level (the indices of the grid's other axes): the refined local maxima of the
    offsets' landscape ``margin_0`` (the lattice points not below any of their 3^J - 1
    neighbours, at most ``MAX_PEAKS`` per level, the highest), each refined over the
    lattice's whole extent: ``{level: [(d, w, margin, u), ...]}``."""
    from scipy.ndimage import maximum_filter

    names = tuple(md.output_names)
    paired = [lat[f]["k"] for f in free]
    level_axes = [k for k in range(len(ext_shape)) if k not in paired]
    M = np.where(ok_ext & np.isfinite(M_ext), M_ext, -np.inf).reshape(ext_shape)
    order = level_axes + paired
    Mt = np.transpose(M, order)
    lvl_shape = tuple(ext_shape[k] for k in level_axes)
    box_lo = np.array([lat[f]["d"][0] for f in free])
    box_hi = np.array([lat[f]["d"][-1] for f in free])
    cols = [names.index(lat[f]["axis"]) for f in free]
    steps = np.array([lat[f]["step"] for f in free])
    out: dict[tuple, list] = {}
    for level in np.ndindex(*lvl_shape) if lvl_shape else [()]:
        A = Mt[level]
        peak = np.isfinite(A) & (A >= maximum_filter(A, size=3, mode="constant", cval=-np.inf))
        cand = np.argwhere(peak)
        if cand.size == 0:
            out[level] = []
            continue
        cand = cand[np.argsort(-A[tuple(cand.T)])][:MAX_PEAKS]
        got = []
        for c in cand:
            ext = [0] * len(ext_shape)
            for k, i in zip(level_axes, level, strict=True):
                ext[k] = i
            for k, i in zip(paired, c, strict=True):
                ext[k] = int(i)
            fl = int(np.ravel_multi_index(tuple(ext), ext_shape))
            d0 = np.array([lat[f]["d"][int(i)] for f, i in zip(free, c, strict=True)])
            r = _refine_one(
                md,
                P[fl].copy(),
                cols,
                d0,
                W_ext[fl],
                float(A[tuple(c)]),
                box_lo,
                box_hi,
                lo,
                hi,
                steps,
                shift,
            )
            if r is not None:
                got.append(r)
        out[level] = got
    return out


def _take_peaks(free, lat, reach, shape, grid_idx, peaks, offs, pose_vals, W, U, margin) -> None:
    """Each pose takes the best refined peak of its level inside its reach (in offsets,
    ``[v - hi, v - lo]``) where it beats the pose's own best (in place)."""
    paired = [lat[f]["k"] for f in free]
    level_axes = [k for k in range(len(shape)) if k not in paired]
    lvl = (
        np.stack([grid_idx[k] for k in level_axes], axis=1)
        if level_axes
        else np.zeros((offs.shape[0], 0), dtype=int)
    )
    rlo = np.array([reach[f][0] for f in free])
    rhi = np.array([reach[f][1] for f in free])
    for level, got in peaks.items():
        at = (
            np.flatnonzero(np.all(lvl == np.array(level, dtype=int), axis=1))
            if level
            else (np.arange(offs.shape[0]))
        )
        for d, w, m, u in got:
            inside = np.all(
                (d >= pose_vals[at] - rhi - 1e-12) & (d <= pose_vals[at] - rlo + 1e-12), axis=1
            )
            take = at[inside & ~(np.nan_to_num(margin[at], nan=-np.inf) >= m)]
            offs[take], W[take], U[take], margin[take] = d, w, u, m


def _newton(fn: Any, w: np.ndarray, p: np.ndarray, square: bool, shift: Any) -> tuple | None:
    """One balance by Newton's method from ``w``: ``(w, J)`` or None."""
    for _ in range(MAX_ITER):
        R, J = fn(w, p)
        R = np.asarray(R, float).ravel()
        if shift is not None:
            R = R - shift
        J = np.asarray(J, float)
        if not np.all(np.isfinite(R)):
            return None
        if np.max(np.abs(R)) <= TOL:
            return w, J
        try:
            dw = np.linalg.solve(J, R) if square else np.linalg.pinv(J) @ R
        except np.linalg.LinAlgError:
            return None
        w = w - dw
    return None


def _refine_one(
    md, p_base, cols, d0, w0, m0, box_lo, box_hi, lo, hi, step, shift=None
) -> tuple | None:
    """Maximise the margin over the offsets ``d`` (at ``p_base``'s columns ``cols``) in
    the box, from ``(d0, w0)`` with margin ``m0`` (``step``: the lattice's spacings); the
    best found ``(d, w, margin, u)``."""
    from scipy.optimize import minimize

    fn = static_balance(md)
    square = not md.redundant
    n, l = md.n, md.l
    fin_lo, fin_hi = np.isfinite(lo), np.isfinite(hi)
    ng = int(fin_lo.sum() + fin_hi.sum())
    state = {"w": w0.copy(), "best": (d0.copy(), w0.copy(), m0, w0[n : n + l].copy())}
    cache: dict[bytes, Any] = {}

    def at(d: np.ndarray) -> Any:
        key = np.asarray(d, float).tobytes()
        if key in cache:
            return cache[key]
        p = p_base.copy()
        p[cols] = d
        got = _newton(fn, state["w"], p, square, shift)
        if got is None:
            cache[key] = None
            return None
        w, J = got
        state["w"] = w
        if square:
            u = w[n : n + l]
            m = float(np.min(np.concatenate([(u - lo)[fin_lo], (hi - u)[fin_hi]])))
            E = np.zeros((J.shape[0], len(cols)))
            E[cols, np.arange(len(cols))] = 1.0  # dR/dp = [-I; 0; 0]: dw/dp = J^-1 E
            du = np.linalg.solve(J, E)[n : n + l]
            gaps = np.concatenate([(u - lo)[fin_lo], (hi - u)[fin_hi]])
            dg = np.concatenate([du[fin_lo], -du[fin_hi]])
        else:
            mm, uu = margins(md, w[None], np.array([True]), p[None], lo, hi)
            m, u, gaps, dg = float(mm[0]), uu[0], None, None
        inside = np.all(d >= box_lo - 1e-12) and np.all(d <= box_hi + 1e-12)
        if inside and m > state["best"][2]:
            state["best"] = (np.asarray(d, float).copy(), w.copy(), m, np.asarray(u).copy())
        cache[key] = (m, gaps, dg)
        return cache[key]

    bounds = list(zip(box_lo, box_hi, strict=True))
    try:
        if square:

            def cons(x):
                r = at(x[:-1])
                return np.full(ng, -1e3) if r is None else r[1] - x[-1]

            def cons_jac(x):
                r = at(x[:-1])
                if r is None:
                    return np.zeros((ng, x.size))
                return np.hstack([r[2], -np.ones((r[2].shape[0], 1))])

            minimize(
                lambda x: -x[-1],
                np.append(np.clip(d0, box_lo, box_hi), m0),
                jac=lambda x: np.append(np.zeros(x.size - 1), -1.0),
                method="SLSQP",
                bounds=[*bounds, (None, None)],
                constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                options={"maxiter": 60, "ftol": 1e-10},
            )
        else:
            # restarts from the best found with shrinking simplices (a step of a
            # lattice spacing, a quarter, a sixteenth along each axis, into the box: a
            # start on a face must not give a flat simplex), the remedy for the method's
            # stalls on a kinked margin
            for size in (1.0, 0.25, 1.0 / 16):
                x0 = np.clip(state["best"][0], box_lo, box_hi)
                simplex = [np.asarray(x0, float)]
                for j in range(x0.size):
                    e = np.array(x0, float)
                    up, down = box_hi[j] - x0[j], x0[j] - box_lo[j]
                    h = size * step[j]
                    e[j] += min(h, up) if up >= down else -min(h, down)
                    simplex.append(e)
                minimize(
                    lambda d: 1e3 if at(d) is None else -at(d)[0],
                    x0,
                    method="Nelder-Mead",
                    bounds=bounds,
                    options={
                        "xatol": 1e-6,
                        "fatol": 1e-9,
                        "maxiter": 300,
                        "initial_simplex": np.array(simplex),
                    },
                )
    except (ValueError, np.linalg.LinAlgError):
        pass
    return state["best"]
