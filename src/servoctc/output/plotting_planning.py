"""Figures of a plan (:func:`plan_figure`) and of a static workspace (:func:`workspace_slices`,
:func:`workspace_volume`). matplotlib only (Agg); no computation."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..planning.plan import PlanResult
    from ..planning.workspace import WorkspaceResult

__all__ = ["plan_figure", "workspace_slices", "workspace_volume"]


def _figure(**kwargs: Any) -> Figure:
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def plan_figure(result: PlanResult) -> Figure:
    """The planned inputs (left, each with its limits, dashed where they come from the
    smoothstep's peak) beside the inverse of the bisected smoothstep, and the planned
    outputs against the smoothstep's (right), over time from the start of the move."""
    l = len(result.inputs)
    fig = _figure(figsize=(11, 1.9 * max(l, len(result.outputs)) + 0.6), layout="constrained")
    gs = fig.add_gridspec(max(l, len(result.outputs)), 2)
    ss = result.smoothstep.feedforward
    T = result.move_time_s
    for k, name in enumerate(result.inputs):
        ax = fig.add_subplot(gs[k, 0])
        ax.step(result.t, result.u[:, k], where="pre", color="C0", label="plan")
        ax.plot(ss.t, ss.u[:, k], color="C1", lw=1, label="smoothstep")
        for side, b in (("lower", result.lower[k]), ("upper", result.upper[k])):
            if np.isfinite(b):
                given = result.limit_source[name][side] == "input_limits"
                ax.axhline(b, color="C3" if given else "0.5", ls="-" if given else "--", lw=0.8)
        ax.axvline(T, color="0.7", lw=0.8)
        ax.set_ylabel(f"{name}, N")
        if k == 0:
            ax.legend(loc="best", fontsize="small")
            ax.set_title(
                f"inputs: plan {T:.3g} s, smoothstep {result.smoothstep.move_time_s:.3g} s"
            )
    for k, name in enumerate(result.outputs):
        ax = fig.add_subplot(gs[k, 1])
        ax.plot(result.t, result.p[:, k], color="C0", label="plan")
        ax.plot(ss.t, ss.p[:, k], color="C1", lw=1, label="smoothstep")
        ax.set_ylabel(name)
        if k == 0:
            ax.set_title("outputs p(t)")
    for ax in fig.axes[l - 1 : l] + fig.axes[-1:]:
        ax.set_xlabel("t from the start of the move, s")
    return fig


def workspace_slices(result: WorkspaceResult, *, max_slices: int = 6) -> Figure:
    """Slices of the grid at levels of its last axis, coloured by the margin (N); poses
    without a balance within the limits white, hatched. A 1-D or 2-D grid is one panel."""
    import matplotlib as mpl

    axes_names = result.axes
    vals = result.values
    M = result.margin  # grid shape, nan where no balance, < 0 infeasible
    finite = M[np.isfinite(M)]
    vmax = float(np.max(np.abs(finite))) if finite.size else 1.0
    norm = mpl.colors.TwoSlopeNorm(vmin=-vmax, vcenter=0.0, vmax=vmax)
    cmap = mpl.colormaps["RdYlGn"]
    if M.ndim == 1:
        fig = _figure(figsize=(6, 3.5), layout="constrained")
        ax = fig.add_subplot()
        ax.plot(vals[0], M, "o-")
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xlabel(axes_names[0])
        ax.set_ylabel("margin, N")
        return fig
    if M.ndim == 2:
        levels = [None]
    else:
        nz = M.shape[2]
        levels = sorted(set(np.linspace(0, nz - 1, min(nz, max_slices)).round().astype(int)))
    cols = min(3, len(levels))
    rows = -(-len(levels) // cols)
    fig = _figure(figsize=(4.2 * cols + 1, 3.6 * rows), layout="constrained")
    for j, lev in enumerate(levels):
        ax = fig.add_subplot(rows, cols, j + 1)
        S = M if lev is None else M[:, :, lev]
        X, Y = np.meshgrid(vals[0], vals[1], indexing="ij")
        masked = np.ma.masked_invalid(S)
        im = ax.pcolormesh(X, Y, masked, cmap=cmap, norm=norm, shading="nearest")
        ax.contour(X, Y, np.nan_to_num(S, nan=-vmax), levels=[0.0], colors="k", linewidths=1)
        ax.set_xlabel(axes_names[0])
        ax.set_ylabel(axes_names[1])
        ax.set_aspect("equal")
        if lev is not None:
            ax.set_title(f"{axes_names[2]} = {vals[2][lev]:.4g}")
    fig.colorbar(im, ax=fig.axes, label="margin to the nearest limit, N")
    return fig


def workspace_volume(result: WorkspaceResult) -> Figure:
    """The feasible poses of a 3-D grid as points coloured by margin (a 2-D grid: the
    feasible cells), titled with the feasible volume (or area)."""
    vals = result.values
    M = result.margin
    fig = _figure(figsize=(6.5, 5.5), layout="constrained")
    ok = np.isfinite(M) & (M >= 0)
    title = f"feasible {result.measure_name}: {result.feasible_measure:.4g} {result.measure_unit}"
    if M.ndim == 3:
        ax = fig.add_subplot(projection="3d")
        G = np.meshgrid(*vals, indexing="ij")
        sc = ax.scatter(G[0][ok], G[1][ok], G[2][ok], c=M[ok], cmap="viridis", s=8)
        ax.set_xlabel(result.axes[0])
        ax.set_ylabel(result.axes[1])
        ax.set_zlabel(result.axes[2])
        fig.colorbar(sc, ax=ax, label="margin, N", shrink=0.7)
    else:
        ax = fig.add_subplot()
        if M.ndim == 2:
            X, Y = np.meshgrid(vals[0], vals[1], indexing="ij")
            ax.scatter(X[ok], Y[ok], c=M[ok], cmap="viridis", s=12)
            ax.set_ylabel(result.axes[1])
        else:
            ax.plot(vals[0][ok], M[ok], "o")
            ax.set_ylabel("margin, N")
        ax.set_xlabel(result.axes[0])
    ax.set_title(title)
    return fig
