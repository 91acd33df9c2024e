"""The figure of an inversion over the horizon (``FeedforwardResult.plot()``).

Three panels against time: the inputs ``u`` (with their rest values at the two ends
dashed), the desired coordinates ``q``, and the servo error ``g(q) - p``; the move of
the reference is marked and the pre- and post-actuation intervals are shaded.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import matplotlib
from matplotlib.figure import Figure

from .plotting import PHASE_STYLE, styled

if TYPE_CHECKING:
    from ..inversion.result import FeedforwardResult

__all__ = ["plot_feedforward"]

#: the shading of the pre- and post-actuation intervals
ACTUATION_SHADE: dict[str, Any] = {"color": "tab:orange", "alpha": 0.12, "lw": 0}


@styled
def plot_feedforward(result: FeedforwardResult, *, title: str | None = None) -> Figure:
    """The figure of the module docstring for ``result``."""
    if len(result) == 0:
        raise ValueError("nothing to plot: the inversion has no rows")
    fig = Figure(figsize=(8.0, 7.0), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    t = result.t
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    ax = axes[0]
    for k, nm in enumerate(result.inputs):
        c = colors[k % len(colors)]
        ax.plot(t, result.u[:, k], color=c, label=nm)
        for rest in result.u_rest:
            ax.axhline(rest[k], color=c, lw=0.6, ls="--")
    ax.set_ylabel("input u")
    ax = axes[1]
    for k, nm in enumerate(result.coordinates):
        ax.plot(t, result.q[:, k], label=nm)
    ax.set_ylabel("desired q [m]")
    ax = axes[2]
    for k, nm in enumerate(result.outputs):
        ax.plot(t, result.servo_error[:, k], label=nm)
    ax.set_ylabel("g(q) - p")
    ax.set_xlabel("t [s]")
    move = result.move_interval()
    for a in axes:
        if move is not None:
            for tm in move:
                a.axvline(tm, **PHASE_STYLE)
        for iv in (result.pre_actuation, result.post_actuation):
            if iv is not None:
                a.axvspan(iv[0], iv[1], **ACTUATION_SHADE)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="best")
    fig.suptitle(
        title
        or (
            f"{result.scenario or 'inversion'}: {result.method} inverse, h = {result.h:g} s, "
            f"{result.unstable_modes} unstable / {result.stable_modes} stable internal modes"
        )
    )
    return fig
