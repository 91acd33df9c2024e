r"""Animations of a run: GIF (Pillow) and MP4 (imageio-ffmpeg's bundled ffmpeg).

What is drawn comes from the result alone (``result.points``,
``result.points_desired``, ``result.u`` and the model description in
``result.info.model``), so any planar model animates:

* **cables** (the unilateral inputs, ``result.unilateral_inputs``) as lines between their
  attachment points, coloured by their tension (the cable's input ``u``,
  colour bar in N); a cable whose computed tension is negative (it would have
  to push) is drawn **dashed red**;
* **rigid bodies** (:class:`~servoctc.elements.RigidBody2D`) as a bar between
  their basic points with the centre-of-mass symbol at ``"<body>.C"``;
* **point masses** as discs (area ~ mass), or as a trolley on the rail when
  the point stays on the ceiling;
* **thrusters** as arrows at their point along their body-fixed direction,
  length proportional to the thrust (the largest thrust of the run is 15 % of
  the drawing's size); **linear drives** likewise along their coordinate's axis;
* the **desired configuration** (from ``q^d``) as a faint grey ghost;
* the path of the traced point (``plot_hints["trace_point"]``): realised up to
  now (red) against the whole desired path (grey dashed);
* the ceiling (``plot_hints["ceiling_z"]``), and the time stamp.

Timing: frame ``j`` shows the result row nearest to ``t = j * speed / fps``,
so ``speed = 1`` plays in real time. GIF frame delays are whole hundredths of
a second: the frame rate actually used is ``100 / round(100 / fps)`` (25 fps
is exact) and is reported in :class:`AnimationInfo`.

:class:`Scene` is the drawing's geometry per frame; the HTML report's player
(:mod:`servoctc.output.report`) draws the same scene from its JSON form.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Rectangle, Wedge

from .._core.errors import ConfigError

if TYPE_CHECKING:
    from ..simulation.result import SimulationResult

__all__ = ["MAX_DPI", "MIN_DPI", "AnimationInfo", "Scene", "animate", "build_scene", "frame_rows"]

#: the pixel density accepted (10: 64 x 48 pixels; 1000: 6400 x 4800 per frame)
MIN_DPI, MAX_DPI = 10, 1000

#: colour map of cable tension (no red in it: red is kept for pushing cables)
TENSION_CMAP = "viridis"
PUSH_COLOR = "#d62728"
GHOST_COLOR = "#9a9a9a"
BODY_COLOR = "#4a6fa5"
TRACE_COLOR = "#d62728"
ARROW_COLORS = {"Thruster": "#ff7f0e", "LinearDrive": "#8c564b"}
MAX_FRAMES = 20_000
#: where the drawing and the tension colour bar sit in the figure (left, bottom, width,
#: height as fractions of the figure)
AXES_BOX = (0.11, 0.09, 0.74, 0.84)
COLORBAR_BOX = (0.88, 0.2, 0.025, 0.6)
#: the largest force of each arrow kind is drawn this fraction of the drawing's size long
ARROW_FRACTION = 0.15
#: free space around everything drawn, as a fraction of the drawing's size
MARGIN_FRACTION = 0.12
#: the tension colour scale ends at this percentile of the positive tensions
TENSION_PERCENTILE = 99
#: N: the least top of the tension colour scale (a scale even when no cable pulls)
MIN_TENSION_SCALE = 1.0
#: the centre-of-mass symbol's radius and a trolley's width, as fractions of the width shown
COM_RADIUS_FRACTION = 0.018
TROLLEY_WIDTH_FRACTION = 0.07
#: m: a point mass within this distance of the ceiling for the whole run rides on the rail
ON_RAIL_TOL = 1e-9
_S = {"left": np.array([[0.0, -1.0], [1.0, 0.0]]), "right": np.array([[0.0, 1.0], [-1.0, 0.0]])}


# -- geometry ------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Scene:
    """The geometry of a run, frame by frame, for drawing (SI units).

    ``t`` has one entry per frame; ``points`` / ``desired`` map each point name
    to an ``(frames, 2)`` array of ``(x, z)`` positions (m); ``inputs`` maps each
    input name to its value per frame (N for cables and thrusters). ``cables``,
    ``bodies``, ``masses`` and ``arrows`` list what to draw (names refer to
    points and inputs); an arrow's ``vector`` is the force per frame (N) and
    its ``scale`` the drawn length per newton (m/N). Tension colours run from 0 to
    ``tension_max`` (the 99th percentile of the positive tensions; higher ones,
    ``tension_clipped``, show the top colour). ``bounds`` is
    ``(x_min, x_max, z_min, z_max)`` of everything drawn over the whole run.
    """

    t: np.ndarray
    points: dict[str, np.ndarray]
    desired: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]
    cables: tuple[dict[str, Any], ...]
    bodies: tuple[dict[str, Any], ...]
    masses: tuple[dict[str, Any], ...]
    arrows: tuple[dict[str, Any], ...]
    trace_point: str | None
    trace_desired: np.ndarray | None
    ceiling_z: float | None
    bounds: tuple[float, float, float, float]
    tension_max: float
    tension_clipped: bool
    title: str

    @property
    def frames(self) -> int:
        return int(self.t.size)

    def to_json(self, decimals: int = 5) -> dict[str, Any]:
        """A JSON-serialisable form (positions rounded to ``decimals`` digits in m)."""

        def arr(a: np.ndarray, d: int = decimals) -> Any:
            return np.round(np.asarray(a, dtype=float), d).tolist()

        return {
            "title": self.title,
            "t": arr(self.t, 6),
            "points": {k: arr(v) for k, v in self.points.items()},
            "desired": {k: arr(v) for k, v in self.desired.items()},
            "inputs": {k: arr(v, 4) for k, v in self.inputs.items()},
            "cables": list(self.cables),
            "bodies": list(self.bodies),
            "masses": list(self.masses),
            "arrows": [
                {**{k: v for k, v in a.items() if k != "vector"}, "vector": arr(a["vector"], 4)}
                for a in self.arrows
            ],
            "trace_point": self.trace_point,
            "trace_desired": None if self.trace_desired is None else arr(self.trace_desired),
            "ceiling_z": self.ceiling_z,
            "bounds": list(self.bounds),
            "tension_max": self.tension_max,
            "tension_clipped": self.tension_clipped,
            "colors": {
                "push": PUSH_COLOR,
                "ghost": GHOST_COLOR,
                "body": BODY_COLOR,
                "trace": TRACE_COLOR,
                "arrows": ARROW_COLORS,
                "tension": _cmap_stops(TENSION_CMAP),
            },
        }


def _cmap_stops(name: str, n: int = 9) -> list[str]:
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    cm = colormaps[name]
    return [to_hex(cm(k / (n - 1))) for k in range(n)]


def frame_rows(result: SimulationResult, *, speed: float = 1.0, fps: float = 25.0) -> np.ndarray:
    """Result rows shown by the frames: frame ``j`` shows the row nearest to
    ``t = j * speed / fps`` (``t`` from 0 to the last row)."""
    if not speed > 0 or not np.isfinite(speed):
        raise ConfigError(f"animation: speed={speed!r} is invalid; expected a number > 0")
    if not fps > 0 or not np.isfinite(fps):
        raise ConfigError(f"animation: fps={fps!r} is invalid; expected a number > 0")
    if len(result) == 0:
        raise ConfigError(f"animation: the result has no rows (status {result.status!r})")
    t = result.t
    dt_frame = speed / fps
    n = int(np.floor((t[-1] - t[0]) / dt_frame + 1e-9)) + 1
    if n > MAX_FRAMES:
        raise ConfigError(
            f"animation: {n} frames at speed {speed:g} and {fps:g} fps exceed {MAX_FRAMES}; "
            "choose a larger speed or a lower fps"
        )
    times = t[0] + dt_frame * np.arange(n)
    hi = np.clip(np.searchsorted(t, times), 0, t.size - 1)
    lo = np.clip(hi - 1, 0, t.size - 1)
    return np.where(np.abs(t[lo] - times) <= np.abs(t[hi] - times), lo, hi)


def _planar_model(result: SimulationResult) -> dict[str, Any]:
    """The model description of ``result``; refuses an empty result or a non-planar model."""
    if len(result) == 0:
        raise ConfigError(f"animation: the result has no rows (status {result.status!r})")
    info = dict(result.info.model or {})
    axes = tuple(info.get("axes", ("x", "z")))
    if len(axes) != 2:
        raise ConfigError(f"animation: the model has axes {axes}; only planar models are drawn")
    return info


def _bodies_and_masses(
    info: dict[str, Any], result: SimulationResult, ceiling: float | None
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Rigid bodies (a bar and the centre of mass) and point masses (a disc, or a trolley
    when the point stays on the ceiling for the whole run)."""
    bodies, masses = [], []
    for b in info.get("bodies", []):
        if b.get("type") == "RigidBody2D":
            bodies.append(
                {
                    "name": b["name"],
                    "first": b["first"],
                    "second": b["second"],
                    "com": f"{b['name']}.C",
                    "mass": b.get("mass"),
                }
            )
        elif b.get("type") == "PointMass":
            z = result.points[b["point"]][:, 1]
            on_rail = ceiling is not None and bool(np.all(np.abs(z - ceiling) < ON_RAIL_TOL))
            masses.append(
                {"name": b["name"], "point": b["point"], "mass": b["mass"], "on_rail": on_rail}
            )
    return bodies, masses


def _thruster_arrow(
    a: dict[str, Any], body: dict[str, Any], pts: dict[str, np.ndarray], u: np.ndarray
) -> dict[str, Any]:
    """A thruster's force along its body-fixed direction, at its point on the body."""
    r1, r2 = pts[body["first"]], pts[body["second"]]
    ex = (r2 - r1) / np.linalg.norm(r2 - r1, axis=1, keepdims=True)
    ez = ex @ _S[body.get("zbar_side", "left")].T
    dx, dz = a["local_direction"]
    d = dx * ex + dz * ez
    return {
        "name": a["name"],
        "kind": a["type"],
        "point": f"{a['body']}.{a['local_point']}",
        "vector": u[:, None] * d,
    }


def _drive_arrow(
    a: dict[str, Any], points: list[dict[str, Any]], u: np.ndarray
) -> dict[str, Any] | None:
    """A linear drive's force along its coordinate's axis, at the first point that has
    the coordinate among its components (None if no point has)."""
    for p in points:
        comps = p["components"]
        if a["coordinate"] in comps:
            e = np.zeros(2)
            e[comps.index(a["coordinate"])] = 1.0
            return {
                "name": a["name"],
                "kind": a["type"],
                "point": p["name"],
                "vector": u[:, None] * e,
            }
    return None


def _cables_and_arrows(
    info: dict[str, Any],
    pts: dict[str, np.ndarray],
    inputs: dict[str, np.ndarray],
    cable_names: set[str],
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Cables (the unilateral inputs ``cable_names``: lines between their attachment
    points) and the arrows of thrusters and linear drives, for the actuators whose input
    the result records."""
    cables, arrows = [], []
    body_of = {b["name"]: b for b in info.get("bodies", [])}
    for a in info.get("actuators", []):
        kind, name = a.get("type"), a.get("name")
        if name not in inputs:
            continue
        if name in cable_names:
            cables.append({"name": name, "a": a["a"], "b": a["b"]})
        elif kind == "Thruster" and a["body"] in body_of:
            arrows.append(_thruster_arrow(a, body_of[a["body"]], pts, inputs[name]))
        elif kind == "LinearDrive":
            arrow = _drive_arrow(a, info.get("points", []), inputs[name])
            if arrow is not None:
                arrows.append(arrow)
    return cables, arrows


def _extent(
    pts: dict[str, np.ndarray], des: dict[str, np.ndarray], ceiling: float | None
) -> tuple[np.ndarray, np.ndarray, float]:
    """Lower and upper corners ``(x, z)`` of the realised and desired points (and the
    ceiling) over the run, and the drawing's size (the larger side, m; 1 if none)."""
    allxy = np.concatenate([v for v in pts.values()] + [v for v in des.values()])
    lo, hi = np.nanmin(allxy, axis=0), np.nanmax(allxy, axis=0)
    if ceiling is not None:
        lo[1], hi[1] = min(lo[1], ceiling), max(hi[1], ceiling)
    return lo, hi, float(max(hi - lo)) or 1.0


def _scale_arrows(arrows: list[dict[str, Any]], size: float) -> None:
    """Set each arrow's ``scale`` (m/N) and ``max_N``: per kind, the largest force of the
    run is drawn ``ARROW_FRACTION`` of the drawing's size long."""
    for kind in ARROW_COLORS:
        group = [a for a in arrows if a["kind"] == kind]
        fmax = max(
            (float(np.nanmax(np.linalg.norm(a["vector"], axis=1))) for a in group), default=0.0
        )
        for a in group:
            a["scale"] = ARROW_FRACTION * size / fmax if fmax > 0 else 0.0
            a["max_N"] = fmax


def _tension_scale(
    inputs: dict[str, np.ndarray], cables: list[dict[str, Any]]
) -> tuple[float, bool]:
    """The top of the tension colour scale: the ``TENSION_PERCENTILE`` percentile of the
    positive tensions (brief spikes saturate the colour), and whether any is higher."""
    tens = np.concatenate([inputs[c["name"]] for c in cables]) if cables else np.zeros(1)
    tens = tens[np.isfinite(tens) & (tens > 0)]
    tmax = float(np.percentile(tens, TENSION_PERCENTILE)) if tens.size else 0.0
    clipped = bool(tens.size and tens.max() > tmax * (1 + 1e-9))
    return tmax, clipped


def build_scene(result: SimulationResult, rows: Any = None) -> Scene:
    """The :class:`Scene` of ``result`` at the given rows (default: every row)."""
    info = _planar_model(result)
    idx = np.arange(len(result)) if rows is None else np.asarray(rows, dtype=int)
    hints = dict(result.info.plot_hints or {})
    pts = {k: np.asarray(v, dtype=float)[idx] for k, v in result.points.items()}
    des = {k: np.asarray(v, dtype=float)[idx] for k, v in result.points_desired.items()}
    inputs = {nm: result.u[idx, k] for k, nm in enumerate(result.inputs)}
    ceiling = hints.get("ceiling_z")
    ceiling = None if ceiling is None else float(ceiling)
    bodies, masses = _bodies_and_masses(info, result, ceiling)
    cables, arrows = _cables_and_arrows(info, pts, inputs, set(result.unilateral_inputs))
    lo, hi, size = _extent(pts, des, ceiling)
    _scale_arrows(arrows, size)
    margin = MARGIN_FRACTION * size
    bounds = (
        float(lo[0] - margin),
        float(hi[0] + margin),
        float(lo[1] - margin),
        float(hi[1] + margin),
    )
    tmax, clipped = _tension_scale(inputs, cables)
    trace = hints.get("trace_point")
    trace = trace if trace in pts else None
    name = (result.info.scenario or {}).get("name") or info.get("name", "")
    return Scene(
        t=result.t[idx],
        points=pts,
        desired=des,
        inputs=inputs,
        cables=tuple(cables),
        bodies=tuple(bodies),
        masses=tuple(masses),
        arrows=tuple(arrows),
        trace_point=trace,
        trace_desired=None if trace is None else np.asarray(result.points_desired[trace]),
        ceiling_z=ceiling,
        bounds=bounds,
        tension_max=max(tmax, MIN_TENSION_SCALE),  # a colour scale even when no cable pulls
        tension_clipped=clipped,
        title=f"servoctc: {name}" if name else "servoctc",
    )


# -- drawing -------------------------------------------------------------------------
class _Renderer:
    """One matplotlib Figure (Agg canvas, no pyplot) whose artists are moved per frame."""

    def __init__(self, scene: Scene, *, speed: float, dpi: float, figsize: tuple[float, float]):
        self.scene, self.speed = scene, speed
        self.fig = Figure(figsize=figsize, dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes(AXES_BOX)
        self._add_colorbar()
        limits = self._set_limits(figsize)
        width = limits[1] - limits[0]
        self._add_background(limits)
        self._add_ghosts()
        self._add_cables()
        self._add_bodies(width)
        self._add_masses(width)
        self._add_arrows()
        self._add_trace_and_clock()
        self._add_legend()
        self._freeze_background()

    # -- the figure, step by step (the order of the artists is the order of drawing) --
    def _add_colorbar(self) -> None:
        """The tension colour bar, beside the axes."""
        from matplotlib import colormaps
        from matplotlib.cm import ScalarMappable

        cax = self.fig.add_axes(COLORBAR_BOX)
        self.cmap = colormaps[TENSION_CMAP]
        self.norm = Normalize(0.0, self.scene.tension_max)
        self.fig.colorbar(
            ScalarMappable(self.norm, self.cmap),
            cax=cax,
            label="cable tension [N]",
            extend="max" if self.scene.tension_clipped else "neither",
        )
        cax.tick_params(labelsize=7)

    def _set_limits(self, figsize: tuple[float, float]) -> tuple[float, float, float, float]:
        """Axes limits with equal scales on x and z, labels and grid; returns the limits
        ``(x0, x1, z0, z1)`` (m)."""
        ax = self.ax
        box = (AXES_BOX[2] * figsize[0], AXES_BOX[3] * figsize[1])
        x0, x1, z0, z1 = _fit_equal(self.scene.bounds, box)
        ax.set_xlim(x0, x1)
        ax.set_ylim(z0, z1)  # equal scales on x and z by construction of the limits
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        ax.set_title(self.scene.title, fontsize=10)
        ax.grid(alpha=0.25)
        return x0, x1, z0, z1

    def _add_background(self, limits: tuple[float, float, float, float]) -> None:
        """What does not move: the ceiling and the whole desired path of the traced point."""
        ax, scene = self.ax, self.scene
        if scene.ceiling_z is not None:
            x0, x1, z0, z1 = limits
            zc = scene.ceiling_z
            ax.add_patch(
                Rectangle(
                    (x0 - 10, zc),
                    x1 - x0 + 20,
                    0.04 * (z1 - z0),
                    hatch="///",
                    facecolor="0.85",
                    edgecolor="0.4",
                    lw=0,
                    zorder=1,
                )
            )
            ax.axhline(zc, color="0.2", lw=2.5, zorder=2)
        if scene.trace_desired is not None:
            tdes = scene.trace_desired
            ax.plot(tdes[:, 0], tdes[:, 1], color="0.35", lw=1.0, ls="--", zorder=2)

    def _add_ghosts(self) -> None:
        """The desired configuration: faint grey cables, bodies and masses."""
        ax, scene = self.ax, self.scene
        self.ghost: dict[str, Line2D] = {}
        for c in scene.cables:
            (self.ghost[c["name"]],) = ax.plot([], [], color=GHOST_COLOR, lw=1.0, alpha=0.5)
        for b in scene.bodies:
            (self.ghost[b["name"]],) = ax.plot(
                [], [], color=GHOST_COLOR, lw=5, alpha=0.4, solid_capstyle="round"
            )
        for m in scene.masses:
            (self.ghost[m["name"]],) = ax.plot(
                [], [], "o", color=GHOST_COLOR, alpha=0.4, ms=self._ms(m)
            )

    def _add_cables(self) -> None:
        """Each cable: a line, coloured per frame by its tension."""
        self.cables = {
            c["name"]: self.ax.plot([], [], lw=2.0, zorder=4)[0] for c in self.scene.cables
        }

    def _add_bodies(self, width: float) -> None:
        """Each rigid body: an outlined bar and the quartered disc of its centre of mass."""
        ax = self.ax
        com_radius = COM_RADIUS_FRACTION * width
        self.bars: dict[str, tuple[Line2D, Line2D]] = {}
        self.coms: dict[str, list[Wedge]] = {}
        for b in self.scene.bodies:
            (edge,) = ax.plot([], [], color="k", lw=8, solid_capstyle="round", zorder=5)
            (fill,) = ax.plot([], [], color=BODY_COLOR, lw=6, solid_capstyle="round", zorder=6)
            self.bars[b["name"]] = (edge, fill)
            self.coms[b["name"]] = [
                Wedge(
                    (0, 0), com_radius, th, th + 90, facecolor=fc, edgecolor="k", lw=0.6, zorder=7
                )
                for th, fc in ((0, "k"), (90, "w"), (180, "k"), (270, "w"))
            ]
            for w in self.coms[b["name"]]:
                ax.add_patch(w)

    def _add_masses(self, width: float) -> None:
        """Each point mass: a trolley on the rail, or a disc."""
        ax = self.ax
        self.masses: dict[str, tuple[str, Any, float, float]] = {}
        for m in self.scene.masses:
            if m["on_rail"]:
                w = TROLLEY_WIDTH_FRACTION * width
                h = 0.6 * w
                patch = Rectangle((0, 0), w, h, facecolor="0.3", edgecolor="k", zorder=6)
                ax.add_patch(patch)
                self.masses[m["name"]] = ("rail", patch, w, h)
            else:
                (mk,) = ax.plot([], [], "o", color="0.25", mec="k", ms=self._ms(m), zorder=6)
                self.masses[m["name"]] = ("disc", mk, 0, 0)

    def _add_arrows(self) -> None:
        """Each thruster and linear drive: an arrow and its value."""
        ax = self.ax
        self.arrows: dict[str, tuple[FancyArrowPatch, Any]] = {}
        for a in self.scene.arrows:
            color = ARROW_COLORS.get(a["kind"], "k")
            patch = FancyArrowPatch(
                (0, 0), (0, 0), arrowstyle="-|>", mutation_scale=12, lw=2, color=color, zorder=8
            )
            ax.add_patch(patch)
            label = ax.text(0, 0, "", fontsize=7, color=color, zorder=9)
            self.arrows[a["name"]] = (patch, label)

    def _add_trace_and_clock(self) -> None:
        ax = self.ax
        (self.trace,) = ax.plot([], [], color=TRACE_COLOR, lw=1.6, zorder=3)
        self.clock = ax.text(
            0.02,
            0.97,
            "",
            transform=ax.transAxes,
            va="top",
            fontsize=11,
            family="monospace",
            bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"},
        )

    def _add_legend(self) -> None:
        scene = self.scene
        handles = [
            Line2D([], [], color=GHOST_COLOR, lw=3, alpha=0.6, label="desired (q^d)"),
            Line2D([], [], color=PUSH_COLOR, lw=2, ls="--", label="cable pushing (T < 0)"),
        ]
        if scene.trace_point:
            handles += [
                Line2D([], [], color=TRACE_COLOR, lw=1.6, label=f"{scene.trace_point} realised"),
                Line2D([], [], color="0.35", lw=1, ls="--", label=f"{scene.trace_point} desired"),
            ]
        for a in scene.arrows:
            handles.append(
                Line2D(
                    [],
                    [],
                    color=ARROW_COLORS.get(a["kind"], "k"),
                    lw=2,
                    label=f"{a['name']} (max {a['max_N']:.3g} N)",
                )
            )
        self.ax.legend(handles=handles, loc="lower right", fontsize=7, framealpha=0.85)

    def _freeze_background(self) -> None:
        """Mark the moving artists as animated and draw everything else once: frames only
        redraw the moving artists over this background."""
        self.dynamic = sorted(
            [*self.ghost.values(), *self.cables.values(), self.trace, self.clock]
            + [ln for pair in self.bars.values() for ln in pair]
            + [w for ws in self.coms.values() for w in ws]
            + [m[1] for m in self.masses.values()]
            + [x for pair in self.arrows.values() for x in pair],
            key=lambda a: a.get_zorder(),
        )
        for art in self.dynamic:
            art.set_animated(True)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    @staticmethod
    def _ms(m: dict[str, Any]) -> float:
        return 4.0 + 3.0 * float(m["mass"]) ** (1 / 3)

    def draw(self, j: int) -> np.ndarray:
        """The RGB image (height, width, 3) of frame ``j``."""
        sc = self.scene
        P, D = (lambda n: sc.points[n][j]), (lambda n: sc.desired[n][j])
        for c in sc.cables:
            a, b = D(c["a"]), D(c["b"])
            self.ghost[c["name"]].set_data([a[0], b[0]], [a[1], b[1]])
            a, b = P(c["a"]), P(c["b"])
            ln, tension = self.cables[c["name"]], float(sc.inputs[c["name"]][j])
            ln.set_data([a[0], b[0]], [a[1], b[1]])
            if tension < 0:
                ln.set_color(PUSH_COLOR)
                ln.set_linestyle((0, (4, 2)))
            else:
                ln.set_color(self.cmap(self.norm(tension)))
                ln.set_linestyle("-")
        for b in sc.bodies:
            a, e = D(b["first"]), D(b["second"])
            self.ghost[b["name"]].set_data([a[0], e[0]], [a[1], e[1]])
            a, e = P(b["first"]), P(b["second"])
            for ln in self.bars[b["name"]]:
                ln.set_data([a[0], e[0]], [a[1], e[1]])
            c = P(b["com"])
            for w in self.coms[b["name"]]:
                w.set_center((float(c[0]), float(c[1])))
        for m in sc.masses:
            self.ghost[m["name"]].set_data([D(m["point"])[0]], [D(m["point"])[1]])
            kind, art, w, h = self.masses[m["name"]]
            p = P(m["point"])
            if kind == "rail":
                art.set_xy((p[0] - w / 2, p[1] - h))
            else:
                art.set_data([p[0]], [p[1]])
        for a in sc.arrows:
            patch, label = self.arrows[a["name"]]
            p, v = P(a["point"]), a["vector"][j] * a["scale"]
            patch.set_positions(
                (float(p[0]), float(p[1])), (float(p[0] + v[0]), float(p[1] + v[1]))
            )
            f = float(sc.inputs[a["name"]][j])
            label.set_position((float(p[0] + v[0]), float(p[1] + v[1])))
            label.set_text(f"  {a['name']} = {f:.1f} N")
        if sc.trace_point:
            tr = sc.points[sc.trace_point][: j + 1]
            self.trace.set_data(tr[:, 0], tr[:, 1])
        speed = "" if self.speed == 1 else f"  (x{self.speed:g})"
        self.clock.set_text(f"t = {sc.t[j]:5.2f} s{speed}")
        self.canvas.restore_region(self.background)
        for art in self.dynamic:
            self.ax.draw_artist(art)
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()


def _fit_equal(
    bounds: tuple[float, float, float, float], box: tuple[float, float]
) -> tuple[float, float, float, float]:
    """Widen ``bounds`` (x0, x1, z0, z1) about their centre so that an axes box of
    ``box`` (width, height) shows x and z at the same scale."""
    x0, x1, z0, z1 = bounds
    ratio = box[1] / box[0]
    dx, dz = x1 - x0, z1 - z0
    if dz < dx * ratio:
        zc, dz = 0.5 * (z0 + z1), dx * ratio
        z0, z1 = zc - dz / 2, zc + dz / 2
    else:
        xc, dx = 0.5 * (x0 + x1), dz / ratio
        x0, x1 = xc - dx / 2, xc + dx / 2
    return x0, x1, z0, z1


# -- writing -------------------------------------------------------------------------
@dataclass(frozen=True)
class AnimationInfo:
    """What :func:`animate` wrote: ``frames`` images of ``width x height`` pixels at
    ``fps`` frames per second (the rate actually stored), ``duration_s`` of play,
    ``bytes`` on disk, ``write_time_s`` to draw and encode."""

    path: Path
    format: str
    frames: int
    width: int
    height: int
    fps: float
    speed: float
    duration_s: float
    bytes: int
    write_time_s: float

    def __str__(self) -> str:
        return (
            f"{self.path}: {self.frames} frames, {self.width}x{self.height}, {self.fps:g} fps, "
            f"{self.duration_s:.2f} s at x{self.speed:g}, {self.bytes / 1e6:.2f} MB, "
            f"written in {self.write_time_s:.1f} s"
        )


def animate(
    result: SimulationResult,
    path: str | Path,
    *,
    speed: float = 1.0,
    fps: float = 25.0,
    dpi: float = 100.0,
    figsize: tuple[float, float] = (6.4, 4.8),
) -> AnimationInfo:
    """Write an animation of ``result`` to ``path`` (``.gif`` or ``.mp4``).

    ``speed`` is the playback speed (1 = real time, 0.5 = slow motion); ``fps``
    the frame rate (for GIF rounded to a whole number of hundredths of a second per
    frame, at most 50 fps). The image is ``figsize * dpi`` pixels (default
    640 x 480); MP4 frames are padded with white to a multiple of 16 pixels.
    """
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in ("gif", "mp4"):
        raise ConfigError(
            f"animation: {str(path)!r} has suffix {path.suffix!r}; expected .gif or .mp4"
        )
    if not fps > 0:
        raise ConfigError(f"animation: fps={fps!r} is invalid; expected a number > 0")
    if not MIN_DPI <= dpi <= MAX_DPI:
        raise ConfigError(
            f"animation: dpi={dpi!r} is invalid; expected a number from {MIN_DPI} to {MAX_DPI}"
        )
    if fmt == "gif":
        if fps > 50:
            raise ConfigError(
                f"animation: fps={fps:g} is too high for GIF (viewers show at most 50 frames "
                "per second); choose fps <= 50 or write .mp4"
            )
        delay_cs = max(2, round(100.0 / fps))
        fps = 100.0 / delay_cs
    start = time.perf_counter()
    rows = frame_rows(result, speed=speed, fps=fps)
    scene = build_scene(result, rows)
    rend = _Renderer(scene, speed=speed, dpi=dpi, figsize=figsize)
    frames = (rend.draw(j) for j in range(scene.frames))
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "gif":
        width, height = _write_gif(frames, path, 10 * delay_cs)
    else:
        width, height = _write_mp4(frames, path, fps)
    return AnimationInfo(
        path=path,
        format=fmt,
        frames=scene.frames,
        width=width,
        height=height,
        fps=fps,
        speed=speed,
        duration_s=scene.frames / fps,
        bytes=path.stat().st_size,
        write_time_s=time.perf_counter() - start,
    )


def _write_gif(frames: Iterator[np.ndarray], path: Path, duration_ms: int) -> tuple[int, int]:
    """One palette for all frames (median cut over a sample of them), no dithering:
    unchanged pixels keep their index, so Pillow stores only what moved."""
    from PIL import Image

    rgb = list(frames)
    sample = rgb[:: max(1, len(rgb) // 8)]
    montage = Image.fromarray(np.concatenate(sample, axis=0))
    palette = montage.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in rgb]
    first = images[0]
    first.save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=duration_ms,
        loop=0,
        optimize=False,
        disposal=1,
    )
    return first.size


def _write_mp4(frames: Iterator[np.ndarray], path: Path, fps: float) -> tuple[int, int]:
    import imageio_ffmpeg

    writer = None
    size = (0, 0)
    try:
        for f in frames:
            h, w = f.shape[:2]
            H, W = -(-h // 16) * 16, -(-w // 16) * 16
            if (H, W) != (h, w):
                pad = np.full((H, W, 3), 255, dtype=np.uint8)
                pad[:h, :w] = f
                f = pad
            if writer is None:
                size = (W, H)
                writer = imageio_ffmpeg.write_frames(
                    str(path),
                    size,
                    fps=fps,
                    codec="libx264",
                    pix_fmt_in="rgb24",
                    pix_fmt_out="yuv420p",
                    quality=7,
                    macro_block_size=16,
                    ffmpeg_log_level="error",
                )
                writer.send(None)
            writer.send(np.ascontiguousarray(f))
    finally:
        if writer is not None:
            writer.close()
    return size
