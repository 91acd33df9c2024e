"""Figures of a sweep's results (the plotting layer; the sweep engine never imports this).

Both functions take the DataFrame of :meth:`servoctc.sweep.SweepStore.read` (one
row per case; parameter columns named by their key paths, metric columns as in
:mod:`servoctc.simulation.metrics`, the flat row a sweep stores) and return a
matplotlib figure.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ..simulation.metrics import metric_display

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

__all__ = ["metric_label", "plot_sweep_heatmap", "plot_sweep_metric"]


def metric_label(metric: str, units: Mapping[str, str] | None = None) -> str:
    """An axis label with the display unit of a metric column, the sweep summary's
    (:func:`servoctc.simulation.metrics.metric_display`: lengths in mm, angles in mrad;
    ``units`` the outputs' SI units, default m)."""
    return metric_display(metric, units)[0]


def plot_sweep_heatmap(
    df: pd.DataFrame,
    x: str,
    y: str,
    metric: str = "servo_error_final",
    *,
    reduce: Literal["max", "mean", "min"] = "max",
    units: Mapping[str, str] | None = None,
) -> Figure:
    """Heat map of ``metric`` over two parameters ``x`` and ``y``, in the metric's display
    unit (:func:`metric_label`; ``units`` the outputs' SI units, default m).

    Cases sharing ``(x, y)`` (other parameters, Monte Carlo samples) are reduced
    with ``reduce`` (default the worst case, ``max``); failed cases count as NaN
    and a cell whose cases all failed is drawn hatched and labelled ``failed``.
    """
    import matplotlib.pyplot as plt

    for col in (x, y, metric):
        if col not in df.columns:
            raise ValueError(
                f"plot_sweep_heatmap: no column {col!r}; columns are {list(df.columns)}"
            )
    ok = df["status"] == "success"
    label, scale = metric_display(metric, units)
    vals = df[metric].where(ok).astype(float) * scale
    table = vals.groupby([df[y], df[x]]).agg(reduce).unstack(x)
    xs, ys = list(table.columns), list(table.index)
    fig, ax = plt.subplots(figsize=(1.2 * len(xs) + 3, 0.8 * len(ys) + 2.2), layout="constrained")
    A = table.to_numpy(dtype=float)
    im = ax.imshow(np.ma.masked_invalid(A), origin="lower", aspect="auto", cmap="viridis")
    ax.set_facecolor("0.85")
    for (i, j), v in np.ndenumerate(A):
        txt = "failed" if not np.isfinite(v) else f"{v:.3g}"
        ax.text(
            j,
            i,
            txt,
            ha="center",
            va="center",
            fontsize=8,
            color="k" if not np.isfinite(v) or v > np.nanmean(A) else "w",
        )
    ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v) for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else str(v) for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    others = "" if table.size * 1 == len(df) else f" ({reduce} over the other parameters)"
    ax.set_title(f"{metric}{others}", fontsize=10)
    fig.colorbar(im, ax=ax, label=label)
    return fig


def plot_sweep_metric(
    df: pd.DataFrame,
    parameter: str,
    metric: str = "servo_error_final",
    *,
    units: Mapping[str, str] | None = None,
    **kwargs: Any,
) -> Figure:
    """``metric`` against one ``parameter``, every case a dot, in the metric's display unit
    (:func:`metric_label`; ``units`` the outputs' SI units, default m); failed cases are
    marked with red crosses on the axis (they have no metric)."""
    import matplotlib.pyplot as plt

    for col in (parameter, metric):
        if col not in df.columns:
            raise ValueError(
                f"plot_sweep_metric: no column {col!r}; columns are {list(df.columns)}"
            )
    ok = df["status"] == "success"
    label, scale = metric_display(metric, units)
    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    ax.plot(
        df.loc[ok, parameter],
        df.loc[ok, metric].astype(float) * scale,
        "o",
        ms=4,
        alpha=0.7,
        label="completed",
        **kwargs,
    )
    if (~ok).any():
        base = float(np.nanmin(df.loc[ok, metric])) * scale if ok.any() else 0.0
        ax.plot(
            df.loc[~ok, parameter],
            np.full(int((~ok).sum()), base),
            "x",
            color="tab:red",
            label=f"failed ({int((~ok).sum())})",
        )
    ax.set_xlabel(parameter)
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig
