"""Figures of simulation results (matplotlib, no GUI backend).

Only this module (and the CLI) imports matplotlib; the numerics never do.
Figures are drawn from a :class:`~servoctc.simulation.result.SimulationResult` alone: it
carries the point trajectories and the model description.

:func:`plot_motion` is the generic motion figure (``result.plot("motion")``); its
layout follows the paper's Fig. 3, and ``plot_figure3`` / ``result.plot("figure3")``
are the same figure under the old name.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.path import Path as MplPath

from ..elements.drawing import model_drawables
from ..simulation.metrics import push_intervals
from .scene import JOINT_STYLES, SPIRAL_RADII, spiral

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ..simulation.result import SimulationResult

__all__ = [
    "STYLE",
    "draw_configuration",
    "input_limits",
    "plot_eigenvalues",
    "plot_figure3",
    "plot_inputs",
    "plot_motion",
    "plot_overview",
    "plot_solver",
    "servo_units",
    "shade_bounded_intervals",
    "shade_push_intervals",
]

_MM = 1e3

#: the one style of every figure of the package (applied while a figure is built)
STYLE: dict[str, Any] = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.fontsize": 7,
    "legend.framealpha": 0.85,
    "lines.linewidth": 1.0,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "figure.facecolor": "white",
    "svg.fonttype": "none",
}
#: the grid of the planar motion figure (11 x 8 in): margins and gaps as fractions
_PLANAR_MOTION_GRID = {
    "left": 0.06,
    "right": 0.992,
    "bottom": 0.055,
    "top": 0.93,
    "wspace": 0.24,
    "hspace": 0.3,
}
#: a title at the top of its axes (where matplotlib's automatic placement puts it when no
#: tick labels are on top and the y offset text, at the left, does not reach the centred
#: title): the automatic placement measures every y tick label at each draw
_FIXED_TITLE: dict[str, Any] = {"y": 1.0}
PHASE_STYLE: dict[str, Any] = {"color": "0.45", "lw": 0.9, "ls": ":", "zorder": 0}

_F = TypeVar("_F", bound=Callable[..., Figure])


def styled(fn: _F) -> _F:
    """Build the figure of ``fn`` under :data:`STYLE` (a temporary rc context)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Figure:
        with matplotlib.rc_context(STYLE):
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def _require_rows(result: SimulationResult) -> None:
    if len(result) == 0:
        raise ValueError(
            f"nothing to plot: the result has no rows (status {result.status!r}: {result.message})"
        )


def servo_units(result: SimulationResult) -> tuple[float, str, list[str]]:
    """Scale, axis label and per-output unit of the servo errors: millimetres when every
    output is a length (m), the outputs' own units otherwise."""
    outs = (result.info.model or {}).get("outputs", [])
    units = [o.get("unit", "") for o in outs] if len(outs) == len(result.outputs) else []
    if units and all(u == "m" for u in units):
        return 1e3, "servo error [mm]", ["mm"] * len(units)
    units = units or [""] * len(result.outputs)
    return 1.0, "servo error [output units]", [u or "-" for u in units]


def _hints(result: SimulationResult) -> dict[str, Any]:
    return dict(result.info.plot_hints or {})


def _legend(ax: Axes, **kwargs: Any) -> None:
    """A legend if the axes have labelled artists (none, and no warning, otherwise)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kwargs)


def _mark_phases(ax: Axes, result: SimulationResult, *, label: bool = False) -> None:
    """Dotted vertical lines at ``plot_hints["phase_times"]``; with ``label`` the
    first carries a legend entry and each is annotated with its time at the top."""
    times = [float(tb) for tb in _hints(result).get("phase_times", [])]
    for k, tb in enumerate(times):
        text = "phase boundaries" if label and k == 0 else None
        ax.axvline(tb, label=text, **PHASE_STYLE)
        if label:
            ax.annotate(
                f"{tb:g} s",
                (tb, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(2, -2),
                textcoords="offset points",
                va="top",
                fontsize=7,
                color="0.35",
            )


#: how a figure draws each segment role (:data:`servoctc.elements.drawing.ROLES`): line
#: width as a multiple of the configuration's, line style (None: the configuration's:
#: solid realised, dashed desired) and extra keywords
_SEGMENT_STYLE: dict[str, tuple[float, str | None, dict[str, Any]]] = {
    "cable": (0.7, None, {}),
    "rope": (0.7, None, {}),
    "spring": (1.0, ":", {}),
    "rod": (1.2, None, {}),
    "body": (2.5, None, {"solid_capstyle": "round"}),
}
#: a body polygon's line width (a multiple of the configuration's); the centre of mass's
#: marker size (points); a point mass's marker: a square from this mass (kg) on, else a disc
_POLYGON_LW = 1.8
_COM_MS = 2.5
_HEAVY_MASS = 5.0


def _mass_marker(size: float | None) -> tuple[str, float]:
    """Marker and marker size of a point mass of ``size`` kg."""
    heavy = size is not None and size >= _HEAVY_MASS
    return ("s", 5) if heavy else ("o", 3)


def draw_configuration(
    ax: Axes,
    model_info: dict[str, Any],
    points: dict[str, np.ndarray],
    k: int,
    *,
    color: Any = "k",
    ls: str = "-",
    alpha: float = 1.0,
    lw: float = 1.0,
) -> None:
    """Draw the robot at row ``k`` of ``points`` (actual or desired positions) from
    its description ``model_info`` (``Model.describe()``): the drawables of its elements
    (:func:`servoctc.elements.drawing.model_drawables`) by role -- cables and ropes as
    thin lines between their ends, spring-dampers dotted, rods as lines, rigid bodies as
    thick lines (a spatial body's outline) with their centre of mass, point masses as
    markers (a square from 5 kg on), joints as small circles (filled when a torque drives
    them, a spiral for a spring, a ring for a damper) with the parent's link to a branch's
    joint. Force arrows are not drawn."""

    def xy(ref: str) -> np.ndarray:
        return points[ref][k]

    for d in model_drawables(model_info):
        if d.kind == "segment":
            a, b = xy(d.a), xy(d.b)
            width, style, extra = _SEGMENT_STYLE[d.role]
            ax.plot(
                [a[0], b[0]],
                [a[1], b[1]],
                color=color,
                ls=style or ls,
                lw=width * lw,
                alpha=alpha,
                **extra,
            )
        elif d.kind == "polygon":
            ring = [xy(r) for r in (*d.points, d.points[0])]
            ax.plot(
                [p[0] for p in ring],
                [p[1] for p in ring],
                color=color,
                ls=ls,
                lw=_POLYGON_LW * lw,
                alpha=alpha,
                solid_capstyle="round",
            )
        elif d.kind == "marker" and d.role == "com":
            c = xy(d.point)
            ax.plot(c[0], c[1], marker="o", ms=_COM_MS, color=color, alpha=alpha)
        elif d.kind == "marker":
            p = xy(d.point)
            marker, ms = _mass_marker(d.size)
            ax.plot(
                p[0],
                p[1],
                marker=marker,
                ms=ms,
                color=color,
                alpha=alpha,
                mfc=color if ls == "-" else "none",
            )
        elif d.kind == "joint" and d.point in points:
            _draw_joint(
                ax,
                d,
                [xy(d.point)],
                xy(d.parent) if d.parent in points else None,
                color=color,
                alpha=alpha,
                lw=lw,
            )


def _draw_joint(
    ax: Any, d: Any, at: list[Any], parent: Any, *, color: Any, alpha: float, lw: float
) -> None:
    """A joint (:class:`~servoctc.elements.drawing.JointSite`) of a configuration at the
    coordinates ``at`` (``[x, z]``, or ``[x, y, z]`` on a 3D axes) in ``color``: the
    parent's link from ``parent``, the spring's spiral or the damper's ring, the circle
    (white, filled in ``color`` when driven, a grey sphere for a ball joint)."""
    p = np.asarray(at[0], dtype=float)
    coords = [[float(c)] for c in p]
    if parent is not None:
        a = np.asarray(parent, dtype=float)
        ax.plot(
            *[[float(u), float(v)] for u, v in zip(a, p, strict=True)],
            color=color,
            lw=_POLYGON_LW * lw,
            alpha=alpha,
            solid_capstyle="round",
        )
    r = 0.6 * JOINT_STYLES["radius"]
    if d.spring == "spring":
        ax.plot(
            *coords,
            ls="none",
            marker=MplPath(spiral()),
            ms=2 * r * SPIRAL_RADII[1],
            mfc="none",
            mec=color,
            mew=0.8,
            alpha=alpha,
        )
    elif d.spring == "damper":
        ax.plot(
            *coords,
            ls="none",
            marker="o",
            ms=2 * r * 1.7,
            mfc="none",
            mec=color,
            mew=0.8,
            alpha=alpha,
        )
    fill = color if d.torque else JOINT_STYLES["ball"]["fill"] if d.role == "ball" else "w"
    ax.plot(*coords, ls="none", marker="o", ms=2 * r, mfc=fill, mec=color, mew=0.9, alpha=alpha)


def draw_configuration_3d(
    ax: Any,
    model_info: dict[str, Any],
    points: dict[str, np.ndarray],
    k: int,
    *,
    color: Any = "k",
    ls: str = "-",
    alpha: float = 1.0,
    lw: float = 1.0,
) -> None:
    """:func:`draw_configuration` on a 3D axes (points with three components): segments
    by role, the outline of a spatial body with its centre of mass, point masses."""

    def line(refs: list[str], width: float, style: str) -> None:
        P = np.array([points[r][k] for r in refs])
        ax.plot(P[:, 0], P[:, 1], P[:, 2], color=color, ls=style, lw=width, alpha=alpha)

    for d in model_drawables(model_info):
        if d.kind == "segment":
            width, style, _ = _SEGMENT_STYLE[d.role]
            line([d.a, d.b], width * lw, style or ls)
        elif d.kind == "polygon":
            line([*d.points, d.points[0]], _POLYGON_LW * lw, ls)
        elif d.kind == "marker":
            p = points[d.point][k]
            marker, ms = ("o", _COM_MS) if d.role == "com" else _mass_marker(d.size)
            extra = {} if d.role == "com" else {"mfc": color if ls == "-" else "none"}
            ax.plot([p[0]], [p[1]], [p[2]], marker=marker, ms=ms, color=color, alpha=alpha, **extra)
        elif d.kind == "joint" and d.point in points:
            parent = points[d.parent][k] if d.parent in points else None
            _draw_joint(ax, d, [points[d.point][k]], parent, color=color, alpha=alpha, lw=lw)


def _strobe_3d(
    ax3: Any,
    ax_top: Any,
    result: SimulationResult,
    info: dict[str, Any],
    idx: np.ndarray,
    trace_point: str | None,
    hints: dict[str, Any],
) -> None:
    """Panels (a) and (a1) of the spatial motion figure: the 3D view and the top view."""
    cmap, t = _cmap(), result.t
    top = {k: v[:, :2] for k, v in result.points.items()}
    top_d = {k: v[:, :2] for k, v in result.points_desired.items()}
    for j, k in enumerate(idx):
        col = cmap(j / max(1, len(idx) - 1))
        draw_configuration_3d(ax3, info, result.points_desired, k, color=col, ls="--", alpha=0.6)
        draw_configuration_3d(ax3, info, result.points, k, color=col)
        draw_configuration(ax_top, info, top_d, k, color=col, ls="--", alpha=0.6)
        draw_configuration(ax_top, info, top, k, color=col)
        ax3.plot([], [], color=col, label=f"t = {t[k]:.1f} s")
    if trace_point and trace_point in result.points:
        pd_, pa = result.points_desired[trace_point], result.points[trace_point]
        ax3.plot(*pd_.T, color="0.3", lw=0.8, label=f"{trace_point} desired")
        ax3.plot(*pa.T, color="tab:red", lw=2.0, label=f"{trace_point} realised")
        ax_top.plot(pd_[:, 0], pd_[:, 1], color="0.3", lw=0.8)
        ax_top.plot(pa[:, 0], pa[:, 1], color="tab:red", lw=2.0)
    P = np.concatenate([v for v in result.points.values()])
    lo, hi = P.min(axis=0), P.max(axis=0)
    if "ceiling_z" in hints:
        cz = float(hints["ceiling_z"])
        xx, yy = np.meshgrid([lo[0] - 0.1, hi[0] + 0.1], [lo[1] - 0.1, hi[1] + 0.1])
        ax3.plot_surface(xx, yy, np.full_like(xx, cz), color="0.6", alpha=0.15)
        hi[2] = max(hi[2], cz)
    ax3.set_box_aspect(tuple(np.maximum(hi - lo, 0.05)))
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.view_init(elev=20, azim=-60)
    ax3.plot([], [], color="k", ls="-", label="realised")
    ax3.plot([], [], color="k", ls="--", label="desired")
    ax3.set_title("(a) stroboscopic motion")
    ax3.legend(fontsize=7, loc="upper left", ncol=2)
    ax_top.set_aspect("equal", adjustable="datalim")
    ax_top.set_xlabel("x [m]")
    ax_top.set_ylabel("y [m]")
    ax_top.set_title("(a1) top view (x-y)")


def _side_view(points: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Points of a spatial run projected on the vertical x-z plane (axes x, y, z -> x, z);
    planar points unchanged."""
    return {k: (v[:, [0, 2]] if v.shape[1] == 3 else v) for k, v in points.items()}


@styled
def plot_motion(
    result: SimulationResult, *, snapshots: int = 7, trace_point: str | None = None
) -> Figure:
    """The motion of a run, laid out as the paper's Fig. 3: (a) stroboscopic motion,
    realised (solid) and desired (dashed), with the path of the traced point
    (``trace_point``, default the plot hint's); (b) geometric constraint violation;
    (c), (d) servo-constraint errors. Phase boundaries dotted. ``snapshots``: the
    number of configurations drawn in (a).

    A spatial run (axes x, y, z) gets the 3D layout: (a) a stroboscopic 3D view with
    (a1) its top view (x-y) and (a2) its side view (x-z) below, and (b)-(d) as above."""
    _require_rows(result)
    hints = _hints(result)
    info = result.info.model or {}
    trace_point = trace_point or hints.get("trace_point")
    spatial = any(p.shape[1] == 3 for p in result.points.values())
    t = result.t
    idx = np.unique(np.linspace(0, t.size - 1, snapshots).round().astype(int))
    if spatial:
        fig = Figure(figsize=(14, 9), layout="constrained")
        gs = fig.add_gridspec(3, 3, width_ratios=[1, 1, 1.15], height_ratios=[1.2, 1, 1])
        ax_3d = fig.add_subplot(gs[0:2, 0:2], projection="3d")
        ax_top, ax_a = fig.add_subplot(gs[2, 0]), fig.add_subplot(gs[2, 1])
        ax_b = fig.add_subplot(gs[0, 2])
        ax_c = fig.add_subplot(gs[1, 2], sharex=ax_b)
        ax_d = fig.add_subplot(gs[2, 2], sharex=ax_b)
        _strobe_3d(ax_3d, ax_top, result, info, idx, trace_point, hints)
    else:
        # a fixed layout (what constrained layout gives for every built-in planar scenario,
        # within 0.01 of the figure): constrained layout would measure every tick label
        # twice per draw, a third of the time of `servoctc run`'s figure
        fig = Figure(figsize=(11, 8))
        gs = fig.add_gridspec(3, 2, width_ratios=[1.15, 1], **_PLANAR_MOTION_GRID)
        ax_a = fig.add_subplot(gs[:, 0])
        ax_b = fig.add_subplot(gs[0, 1])
        ax_c = fig.add_subplot(gs[1, 1], sharex=ax_b)
        ax_d = fig.add_subplot(gs[2, 1], sharex=ax_b)

    # (a) stroboscopic motion; a spatial model: its side view (x-z projection)
    points, points_desired = _side_view(result.points), _side_view(result.points_desired)
    cmap = _cmap()
    for j, k in enumerate(idx):
        col = cmap(j / max(1, len(idx) - 1))
        draw_configuration(ax_a, info, points_desired, k, color=col, ls="--", alpha=0.6)
        draw_configuration(ax_a, info, points, k, color=col)
        ax_a.plot([], [], color=col, label=f"t = {t[k]:.1f} s")
    if trace_point and trace_point in points:
        pd_, pa = points_desired[trace_point], points[trace_point]
        ax_a.plot(pd_[:, 0], pd_[:, 1], color="0.3", lw=0.8, label=f"{trace_point} desired")
        ax_a.plot(pa[:, 0], pa[:, 1], color="tab:red", lw=2.0, label=f"{trace_point} realised")
    if "ceiling_z" in hints:
        xs = np.concatenate([p[:, 0] for p in points.values()])
        lo, hi = float(xs.min()) - 0.2, float(xs.max()) + 0.2
        ax_a.plot([lo, hi], [hints["ceiling_z"]] * 2, color="k", lw=3, solid_capstyle="butt")
        ax_a.text(lo, hints["ceiling_z"] + 0.03, "ceiling", fontsize=8)
    ax_a.plot([], [], color="k", ls="-", label="realised")
    ax_a.plot([], [], color="k", ls="--", label="desired")
    ax_a.set_aspect("equal", adjustable="datalim")
    ax_a.set_xlabel("x [m]")
    ax_a.set_ylabel("z [m]")
    if spatial:
        ax_a.set_title("(a2) side view (x-z)", **_FIXED_TITLE)
    else:
        ax_a.set_title("(a) stroboscopic motion", **_FIXED_TITLE)
        ax_a.legend(fontsize=7, loc="lower right", ncol=2)

    # (b) geometric constraint violation
    de = result.distance_error
    if de.shape[1]:
        for k, name in enumerate(result.distance_constraints):
            ax_b.plot(t, de[:, k] * _MM, lw=1.0, label=name)
        ax_b.set_ylabel("constraint violation [mm]")
    elif result.phi.shape[1]:
        ax_b.plot(t, result.phi, lw=1.0)
        ax_b.set_ylabel("phi (constraint units)")
    else:
        ax_b.text(0.5, 0.5, "no geometric constraints", ha="center", transform=ax_b.transAxes)
    ax_b.set_title("(b) geometric constraint violation", **_FIXED_TITLE)

    # (c), (d) servo-constraint errors
    ls = result.phis.shape[1]
    first = list(range(min(2, ls)))
    rest = list(range(len(first), ls))
    scale, ylabel, units = servo_units(result)
    for ax, rows, title in ((ax_c, first, "(c)"), (ax_d, rest, "(d)")):
        for k in rows:
            label = f"phi_s,{k + 1} ({result.outputs[k]}, {units[k]})"
            ax.plot(t, result.phis[:, k] * scale, lw=1.0, label=label)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{title} servo-constraint errors", **_FIXED_TITLE)
        _legend(ax, fontsize=7, ncol=3)  # skips a panel left empty (one or two outputs)
        ax.axhline(0, color="0.8", lw=0.6)
    shade_bounded_intervals(result, errors=(ax_c, ax_d))
    ax_d.set_xlabel("t [s]")
    for ax in (ax_b, ax_c, ax_d):
        _mark_phases(ax, result, label=ax is ax_b)
    if de.shape[1] or result.phi.shape[1]:
        ax_b.legend(fontsize=7)
    name = (result.info.scenario or {}).get("name", "")
    fig.suptitle(f"servoctc: {name} scenario, h = {result.h:g} s" if name else "servoctc")
    return fig


#: the paper's name of :func:`plot_motion` (``result.plot("figure3")``)
plot_figure3 = plot_motion


@styled
def plot_overview(result: SimulationResult) -> Figure:
    """Servo errors, inputs, constraint violation and Newton iterations against time."""
    _require_rows(result)
    fig = Figure(figsize=(10, 8), layout="constrained")
    axs = fig.subplots(4, 1, sharex=True)
    t = result.t
    scale, ylabel, units = servo_units(result)
    for k, name in enumerate(result.outputs):
        axs[0].plot(t, result.phis[:, k] * scale, lw=1.0, label=f"{name} ({units[k]})")
    axs[0].set_ylabel(ylabel)
    for k, name in enumerate(result.inputs):
        axs[1].step(t, result.u[:, k], where="post", lw=1.0, label=name)
    axs[1].set_ylabel("input [N]")
    shade_push_intervals(axs[1], result)
    shade_bounded_intervals(result, inputs=axs[1], errors=(axs[0],))
    de = result.distance_error
    if de.shape[1]:
        axs[2].plot(t, np.abs(de).max(axis=1) * _MM, lw=1.0, label="over all constraints")
    else:
        axs[2].text(0.5, 0.5, "no geometric constraints", ha="center", transform=axs[2].transAxes)
    axs[2].set_ylabel("max |constraint violation| [mm]")
    axs[3].step(t, result.newton_iters, where="post", lw=1.0, label="iterations per step")
    axs[3].set_ylabel("Newton iterations")
    axs[3].set_xlabel("t [s]")
    for ax in axs:
        _mark_phases(ax, result, label=ax is axs[0])
        _legend(ax, fontsize=7, ncol=6, loc="upper right")
    return fig


def input_limits(result: SimulationResult) -> dict[str, tuple[float | None, float | None]]:
    """Limits ``(low, high)`` per input (N), ``None`` where unbounded.

    A cable cannot push: its low limit is 0 unless a higher minimum tension is
    given. Further limits come from the run's :class:`~servoctc.simulation.limits.InputLimits`
    (``info.input_limits["bounds"]``), ``plot_hints["input_limits"]`` or the recorded
    scenario's ``"input_limits"``, all ``{input: [low, high]}`` (``null`` for none).
    """
    limits: dict[str, tuple[float | None, float | None]] = {
        c: (0.0, None) for c in result.unilateral_inputs
    }
    given = dict((result.info.scenario or {}).get("input_limits") or {})
    given.update((result.info.input_limits or {}).get("bounds") or {})
    given.update(_hints(result).get("input_limits") or {})
    for name, pair in given.items():
        if name in result.inputs and isinstance(pair, list | tuple) and len(pair) == 2:
            lo, hi = (None if v is None else float(v) for v in pair)
            base = limits.get(name, (None, None))[0]
            if base is not None and (lo is None or lo < base):
                lo = base
            limits[name] = (lo, hi)
    return limits


@styled
def plot_inputs(result: SimulationResult) -> Figure:
    """Each input against time (held on ``[t_i, t_{i+1}]``) with its limits; for
    cables the stretches where the computed tension is negative (the cable would
    have to push) are shaded red. Phase boundaries dotted."""
    _require_rows(result)
    nin = len(result.inputs)
    fig = Figure(figsize=(10, 1.7 * max(nin, 1) + 0.6), layout="constrained")
    axs = np.atleast_1d(fig.subplots(max(nin, 1), 1, sharex=True))
    t = result.t
    limits = input_limits(result)
    cables = result.unilateral_inputs
    for k, (ax, name) in enumerate(zip(axs, result.inputs, strict=False)):
        u = result.u[:, k]
        ax.step(t, u, where="post", color=f"C{k}", label=name)
        lo, hi = limits.get(name, (None, None))
        for val, what in ((lo, "min"), (hi, "max")):
            if val is not None:
                text = (
                    "T >= 0 (cable cannot push)"
                    if name in cables and val == 0
                    else f"{what} {val:g} N"
                )
                ax.axhline(val, color="k", lw=0.9, ls="--", label=text)
        if lo is not None:
            below = u < lo
            if below.any():
                ax.fill_between(
                    t,
                    0,
                    1,
                    where=below,
                    step="post",
                    transform=ax.get_xaxis_transform(),
                    color="tab:red",
                    alpha=0.15,
                    lw=0,
                    label=f"below limit: {below.sum()} of {u.size} steps, min {u.min():.1f} N",
                )
        ax.set_ylabel(f"{name} [N]")
        _mark_phases(ax, result, label=k == 0)
        _legend(ax, loc="upper right", ncol=4)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle("inputs u (zero-order hold) and their limits")
    return fig


@styled
def plot_solver(result: SimulationResult) -> Figure:
    """Newton iterations per control step and the controller's solve time per step."""
    _require_rows(result)
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax_n, ax_t = fig.subplots(2, 1, sharex=True)
    t = result.t
    ax_n.step(t, result.newton_iters, where="post", color="C0", label="iterations per step")
    ax_n.set_ylabel("Newton iterations")
    ax_n.set_yticks(range(0, int(result.newton_iters.max()) + 2))
    us = result.step_time_s * 1e6
    ax_t.plot(t, us, ".", ms=2, color="C1", label="controller step")
    med = float(np.nanmedian(us))
    ax_t.axhline(med, color="k", lw=0.9, ls="--", label=f"median {med:.0f} us")
    ax_t.set_ylabel("solve time [us]")
    if np.nanmax(us, initial=0.0) > 0:  # a result of no controller steps has no times
        ax_t.set_yscale("log")
    ax_t.set_xlabel("t [s]")
    for ax in (ax_n, ax_t):
        _mark_phases(ax, result, label=ax is ax_n)
        _legend(ax, loc="upper right", ncol=3)
    fig.suptitle("Newton-Raphson: iterations and solve time per control step")
    return fig


def _cmap() -> Any:
    from matplotlib import colormaps

    return colormaps["viridis"]


def shade_push_intervals(ax: Axes, result: SimulationResult) -> int:
    """Shade, in an input panel, the intervals where a cable's tension is negative
    (it would have to push; :func:`servoctc.simulation.metrics.push_intervals`);
    returns the number of shaded intervals."""
    spans = push_intervals(result)
    k = 0
    for ivs in spans.values():
        for a, b in ivs:
            ax.axvspan(a, b, color="tab:red", alpha=0.15, lw=0, label=None if k else "cable pushes")
            k += 1
    return k


def shade_bounded_intervals(
    result: SimulationResult, *, inputs: Axes | None = None, errors: Any = ()
) -> int:
    """For a run of the bounded step solver (``result.info.bounded``), shade the intervals
    where an input bound is active in the ``inputs`` panel and those where a soft
    servo-constraint is released in each of the ``errors`` panels; returns the number of
    intervals shaded (0 for another solver)."""
    rec = result.info.bounded
    if rec is None:
        return 0
    k = 0
    if inputs is not None:
        spans = [
            iv for sides in rec["active"].values() for r in sides.values() for iv in r["intervals"]
        ]
        for j, (a, b) in enumerate(spans):
            inputs.axvspan(
                a, b, color="tab:orange", alpha=0.2, lw=0, label=None if j else "bound active"
            )
        k += len(spans)
    released = [iv for r in rec["released"].values() for iv in r["intervals"]]
    for ax in errors:
        for j, (a, b) in enumerate(released):
            ax.axvspan(
                a, b, color="tab:purple", alpha=0.15, lw=0, label=None if j else "soft released"
            )
    return k + len(released)


def plot_eigenvalues(analysis: Any, *, ax: Axes | None = None) -> Figure:
    """Eigenvalues of the one-step map (:class:`servoctc.analysis.StabilityAnalysis`)
    in the complex plane against the unit circle, by kind."""
    if ax is None:
        fig = Figure(figsize=(6, 6), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8, label="unit circle")
    styles = {"physical": ("o", "tab:blue"), "baumgarte": ("s", "tab:orange"), "full": ("o", "k")}
    for kind, (mk, col) in styles.items():
        mus = [m.eigenvalue for m in analysis.modes if m.kind == kind]
        mus += [mu.conjugate() for mu in mus if abs(mu.imag) > 0]
        if mus:
            ax.plot(
                np.real(mus), np.imag(mus), mk, color=col, mfc="none", ms=6, ls="none", label=kind
            )
    if analysis.zero_eigenvalues:
        ax.plot(0, 0, "x", color="tab:green", label=f"{analysis.zero_eigenvalues} x 0 (servo)")
    ax.set_aspect("equal")
    ax.set_xlabel("Re mu")
    ax.set_ylabel("Im mu")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(
        f"one-step map at pose {analysis.pose}: rho = {analysis.spectral_radius:.5f}"
        f" ({'stable' if analysis.stable else 'unstable'})",
        fontsize=9,
    )
    return fig
