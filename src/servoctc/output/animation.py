r"""Animations of a run: GIF and MP4, drawn with matplotlib (Agg, no pyplot).

:func:`animate` builds the run's :class:`~servoctc.output.scene.Scene` (what is drawn and
where, frame by frame: :mod:`servoctc.output.scene`), projects a spatial scene through its
:class:`~servoctc.output.scene.View`, draws each frame with one matplotlib figure whose
moving artists are updated per frame, and encodes the frames
(:mod:`servoctc.output.encoders`). The scene's items are drawn by kind and role: cables
coloured by their tension (colour bar in N; dashed red where the tension is negative),
the other segments (ropes, springs, rods) in their role's style, rigid bodies as a bar
with the quartered centre-of-mass symbol (a spatial body: its translucent plate), point
masses as discs or trolleys, the joints' markers (a circle, filled when driven, a spiral
for a spring) with the parent's link to a branch's joint, force arrows with their value,
the desired configuration as a grey ghost, the traced path, the ceiling and the clock.

Timing: frame ``j`` shows the result row nearest to ``t = j * speed / fps``,
so ``speed = 1`` plays in real time. GIF frame delays are whole hundredths of
a second: the frame rate actually used is ``100 / round(100 / fps)`` (25 fps
is exact) and is reported in :class:`AnimationInfo`.

The scene's names (:class:`Scene`, :class:`View`, :data:`VIEWS`, :func:`build_scene`,
:func:`frame_rows`, :func:`view_of`) are importable from here too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Polygon, Rectangle, Wedge
from matplotlib.path import Path as MplPath

from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError
from .encoders import write_gif, write_mp4
from .scene import (
    ARROW_COLORS,
    BODY_COLOR,
    CEILING_FILL,
    GHOST_COLOR,
    JOINT_STYLES,
    LINK_STYLES,
    PLATE_FILL,
    PUSH_COLOR,
    TENSION_CMAP,
    TRACE_COLOR,
    VIEWS,
    Scene,
    View,
    build_scene,
    frame_rows,
    spiral,
    view_of,
)

if TYPE_CHECKING:
    from ..simulation.result import SimulationResult

__all__ = [
    "MAX_DPI",
    "MIN_DPI",
    "MIN_FPS",
    "PUSH_COLOR",
    "VIEWS",
    "AnimationInfo",
    "Scene",
    "View",
    "animate",
    "build_scene",
    "frame_rows",
    "view_of",
]

#: the pixel density accepted (10: 64 x 48 pixels; 1000: 6400 x 4800 per frame)
MIN_DPI, MAX_DPI = (int(x) for x in WORK_BOUNDS["animation.dpi"][:2])
#: the lowest frame rate accepted (a GIF stores a frame's delay in 1/100 s, at most 655 s)
MIN_FPS = 0.1
#: where the drawing and the tension colour bar sit in the figure (left, bottom, width,
#: height as fractions of the figure)
AXES_BOX = (0.11, 0.09, 0.74, 0.84)
COLORBAR_BOX = (0.88, 0.2, 0.025, 0.6)
#: the centre-of-mass symbol's radius and a trolley's width, as fractions of the width shown
COM_RADIUS_FRACTION = 0.018
TROLLEY_WIDTH_FRACTION = 0.07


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
        self._add_links()
        self._add_cables()
        self._add_bodies(width)
        self._add_masses(width)
        self._add_joints()
        self._add_arrows()
        self._add_trace_and_clock()
        self._add_legend()
        self._freeze_background()

    # -- the figure, step by step (the order of the artists is the order of drawing) --
    def _add_colorbar(self) -> None:
        """The tension colour bar, beside the axes (only for a model with cables)."""
        from matplotlib import colormaps
        from matplotlib.cm import ScalarMappable

        self.cmap = colormaps[TENSION_CMAP]
        self.norm = Normalize(0.0, self.scene.tension_max)
        if not self.scene.cables:
            return
        cax = self.fig.add_axes(COLORBAR_BOX)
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
        labels = self.scene.axis_labels
        if labels is None:  # an oblique view of a spatial scene: no world axis to label
            ax.set_xticks([])
            ax.set_yticks([])
        else:
            ax.set_xlabel(labels[0])
            ax.set_ylabel(labels[1])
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
        if scene.ceiling_outline is not None:  # the ceiling plane of a spatial scene
            ax.add_patch(
                Polygon(
                    scene.ceiling_outline,
                    closed=True,
                    facecolor=CEILING_FILL,
                    edgecolor="0.35",
                    lw=1.5,
                    zorder=1,
                )
            )
        if scene.axis_labels is None and scene.view is not None:
            self._add_triad(scene.view)
        if scene.trace_desired is not None:
            tdes = scene.trace_desired
            ax.plot(tdes[:, 0], tdes[:, 1], color="0.35", lw=1.0, ls="--", zorder=2)

    def _add_triad(self, view: View) -> None:
        """The world axes x, y, z as seen in ``view``, in the lower left corner."""
        origin = (0.07, 0.09)
        for k, (sx, sy) in enumerate(view.basis()[:2].T):
            self.ax.annotate(
                "xyz"[k],
                xy=origin,
                xycoords="axes fraction",
                xytext=(22 * sx, 22 * sy),
                textcoords="offset points",
                ha="center",
                va="center",
                fontsize=8,
                color="0.25",
                arrowprops={
                    "arrowstyle": "<-",
                    "color": "0.25",
                    "lw": 1.0,
                    "shrinkA": 4,
                    "shrinkB": 0,
                },
                zorder=2,
            )

    def _add_ghosts(self) -> None:
        """The desired configuration: faint grey cables, links, bodies and masses."""
        ax, scene = self.ax, self.scene
        self.ghost: dict[str, Line2D] = {}
        for c in scene.cables:
            (self.ghost[c["name"]],) = ax.plot([], [], color=GHOST_COLOR, lw=1.0, alpha=0.5)
        self.link_ghosts = [
            ax.plot([], [], color=GHOST_COLOR, lw=1.0, alpha=0.5)[0] for _ in scene.links
        ]
        for b in scene.bodies:
            (self.ghost[b["name"]],) = ax.plot(
                [],
                [],
                color=GHOST_COLOR,
                lw=3 if "outline" in b else 5,
                alpha=0.4,
                solid_capstyle="round",
            )
        for m in scene.masses:
            (self.ghost[m["name"]],) = ax.plot(
                [], [], "o", color=GHOST_COLOR, alpha=0.4, ms=self._ms(m)
            )

    def _add_links(self) -> None:
        """Each segment that is neither a cable nor a body (a rope, a spring, a rod): a
        line in its role's style (:data:`~servoctc.output.scene.LINK_STYLES`)."""
        self.links = []
        for link in self.scene.links:
            style = LINK_STYLES[link["role"]]
            dash = style["dash"]
            (line,) = self.ax.plot(
                [],
                [],
                color=style["color"],
                lw=style["width"],
                ls="-" if dash is None else (0, tuple(dash)),
                zorder=4,
            )
            self.links.append(line)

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
        self.plates: dict[str, Polygon] = {}
        for b in self.scene.bodies:
            if "outline" in b:  # a spatial body: its translucent polygon, under the cables
                plate = Polygon(
                    np.zeros((len(b["outline"]), 2)),
                    closed=True,
                    facecolor=PLATE_FILL,
                    edgecolor="k",
                    lw=1.5,
                    zorder=3.5,
                )
                ax.add_patch(plate)
                self.plates[b["name"]] = plate
            else:
                (edge,) = ax.plot([], [], color="k", lw=8, solid_capstyle="round", zorder=5)
                (fill,) = ax.plot([], [], color=BODY_COLOR, lw=6, solid_capstyle="round", zorder=6)
                self.bars[b["name"]] = (edge, fill)
            if "com" not in b:
                continue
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

    def _add_joints(self) -> None:
        """Each joint: the parent's link to it (a bar as a body's, thinner), the spiral of
        a spring or the ring of a damper, the joint's circle (filled in the torque's
        colour when driven; a dot in a loop's coincidence)."""
        self.joint_art: list[tuple[dict[str, Any], list[Line2D], list[Line2D]]] = []
        for jt in self.scene.joints:
            self.joint_art.append((jt, joint_links(self.ax, jt), joint_markers(self.ax, jt)))

    def _add_arrows(self) -> None:
        """Each thruster and linear drive: an arrow and its value."""
        ax = self.ax
        self.arrows: dict[str, tuple[FancyArrowPatch, Any]] = {}
        for a in self.scene.arrows:
            color = ARROW_COLORS.get(a["role"], "k")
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
                    color=ARROW_COLORS.get(a["role"], "k"),
                    lw=2,
                    label=f"{a['name']} (max {a['max_N']:.3g} N)",
                )
            )
        joints = scene.joints
        if any(j["torque"] for j in joints):
            handles.append(
                Line2D([], [], ls="none", marker="o", mfc=JOINT_STYLES["torque"]["fill"],
                       mec="k", label="joint driven by a torque")
            )  # fmt: skip
        for kind, label, marker in (("spring", "joint spring", MplPath(spiral())),
                                    ("damper", "joint damper", "o")):  # fmt: skip
            if any(j["spring"] == kind for j in joints):
                handles.append(
                    Line2D([], [], ls="none", marker=marker, ms=9, mfc="none",
                           mec=JOINT_STYLES[kind]["color"], label=label)
                )  # fmt: skip
        self.ax.legend(handles=handles, loc="lower right", fontsize=7, framealpha=0.85)

    def _freeze_background(self) -> None:
        """Mark the moving artists as animated and draw everything else once: frames only
        redraw the moving artists over this background."""
        self.dynamic = sorted(
            [*self.ghost.values(), *self.cables.values(), self.trace, self.clock]
            + self.link_ghosts
            + self.links
            + [ln for pair in self.bars.values() for ln in pair]
            + list(self.plates.values())
            + [w for ws in self.coms.values() for w in ws]
            + [m[1] for m in self.masses.values()]
            + [a for _, links, marks in self.joint_art for a in (*links, *marks)]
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
        for link, ghost, line in zip(sc.links, self.link_ghosts, self.links, strict=True):
            a, b = D(link["a"]), D(link["b"])
            ghost.set_data([a[0], b[0]], [a[1], b[1]])
            a, b = P(link["a"]), P(link["b"])
            line.set_data([a[0], b[0]], [a[1], b[1]])
        for b in sc.bodies:
            if "outline" in b:
                ring = np.array([D(r) for r in (*b["outline"], b["outline"][0])])
                self.ghost[b["name"]].set_data(ring[:, 0], ring[:, 1])
                self.plates[b["name"]].set_xy(np.array([P(r) for r in b["outline"]]))
            else:
                a, e = D(b["first"]), D(b["second"])
                self.ghost[b["name"]].set_data([a[0], e[0]], [a[1], e[1]])
                a, e = P(b["first"]), P(b["second"])
                for ln in self.bars[b["name"]]:
                    ln.set_data([a[0], e[0]], [a[1], e[1]])
            if "com" not in b:
                continue
            c = P(b["com"])
            for w in self.coms[b["name"]]:
                w.set_center((float(c[0]), float(c[1])))
        for m in sc.masses:
            self.ghost[m["name"]].set_data([D(m["point"])[0]], [D(m["point"])[1]])
            kind, art, w, h = self.masses[m["name"]]
            p = P(m["point"])
            if kind == "rail":  # under the rail; a spatial carriage: centred on its point
                art.set_xy((p[0] - w / 2, p[1] - (h / 2 if m.get("centred") else h)))
            else:
                art.set_data([p[0]], [p[1]])
        for jt, links, marks in self.joint_art:
            p = P(jt["point"])
            for ln in links:
                a = P(jt["parent"])
                ln.set_data([a[0], p[0]], [a[1], p[1]])
            for mk in marks:
                mk.set_data([p[0]], [p[1]])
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


def joint_links(ax: Any, joint: dict[str, Any], *, zorder: float = 5.0) -> list[Line2D]:
    """The parent's link to ``joint`` (a scene's joint entry): an outlined bar, empty (to be
    placed with ``set_data``); none when the joint has no ``parent``."""
    if not joint.get("parent"):
        return []
    st = JOINT_STYLES["link"]
    w = st["width"]
    edge = ax.plot([], [], color="k", lw=w + 2, solid_capstyle="round", zorder=zorder)[0]
    fill = ax.plot([], [], color=st["color"], lw=w, solid_capstyle="round", zorder=zorder + 1)
    return [edge, fill[0]]


def joint_markers(
    ax: Any, joint: dict[str, Any], *, scale: float = 1.0, zorder: float = 7.4
) -> list[Line2D]:
    """The markers of ``joint`` (a scene's joint entry), empty (placed with ``set_data``):
    the spring's spiral or the damper's ring, the joint's circle in its role's style
    (:data:`~servoctc.output.scene.JOINT_STYLES`; filled in the torque's colour when
    driven) and a loop coincidence's dot; ``scale`` multiplies the sizes."""
    r = JOINT_STYLES["radius"] * scale
    style = JOINT_STYLES[joint["role"]]
    out = []
    spring = joint.get("spring")
    if spring == "spring":
        path = MplPath(spiral())
        lim = float(np.abs(spiral()).max())
        out += ax.plot(
            [],
            [],
            ls="none",
            marker=path,
            ms=2 * r * lim,
            mfc="none",
            mec=JOINT_STYLES["spring"]["color"],
            mew=1.3 * scale,
            zorder=zorder,
        )
    elif spring == "damper":
        out += ax.plot(
            [],
            [],
            ls="none",
            marker="o",
            ms=2 * r * 1.7,
            mfc="none",
            mec=JOINT_STYLES["damper"]["color"],
            mew=1.3 * scale,
            zorder=zorder,
        )
    fill = JOINT_STYLES["torque"]["fill"] if joint.get("torque") else style["fill"]
    out += ax.plot(
        [],
        [],
        ls="none",
        marker="o",
        ms=2 * r,
        mfc=fill,
        mec=style["edge"],
        mew=1.2 * scale,
        zorder=zorder + 0.1,
    )
    if joint["role"] == "coincidence":
        out += ax.plot(
            [],
            [],
            ls="none",
            marker="o",
            ms=0.8 * r,
            mfc=style["edge"],
            mec=style["edge"],
            zorder=zorder + 0.2,
        )
    return out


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
    #: the view of a spatial run (``None`` for a planar one)
    view: View | None = None

    def __str__(self) -> str:
        seen = "" if self.view is None else f", {self.view.label}"
        return (
            f"{self.path}: {self.frames} frames, {self.width}x{self.height}, {self.fps:g} fps, "
            f"{self.duration_s:.2f} s at x{self.speed:g}{seen}, {self.bytes / 1e6:.2f} MB, "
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
    view: Any = None,
) -> AnimationInfo:
    """Write an animation of ``result`` to ``path`` (``.gif`` or ``.mp4``).

    ``speed`` is the playback speed (1 = real time, 0.5 = slow motion); ``fps``
    the frame rate (for GIF rounded to a whole number of hundredths of a second per
    frame, at most 50 fps). The image is ``figsize * dpi`` pixels (default
    640 x 480); MP4 frames are padded with white to a multiple of 16 pixels.
    ``view`` (spatial runs only): the orthographic view, a name of :data:`VIEWS`
    (default ``"iso"``), a :class:`View` or ``(azim, elev)`` in degrees.
    """
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in ("gif", "mp4"):
        raise ConfigError(
            f"animation: {str(path)!r} has suffix {path.suffix!r}; expected .gif or .mp4"
        )
    if not MIN_FPS <= fps < float("inf"):  # NaN and 0.001 (a GIF frame of 1000 s) included
        raise ConfigError(
            f"animation: fps={fps!r} is invalid; expected a number >= {MIN_FPS:g} "
            "(one frame per 10 s of play at the least)"
        )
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
    if scene.dim == 3:
        scene = scene.projected(view_of(view))
    elif view is not None:
        seen = view.label if isinstance(view, View) else repr(view)
        raise ConfigError(
            f"animation: a view ({seen}) is for spatial runs; this model is planar "
            f"(axes {tuple((result.info.model or {}).get('axes', ('x', 'z')))}) and has one view"
        )
    rend = _Renderer(scene, speed=speed, dpi=dpi, figsize=figsize)
    frames = (rend.draw(j) for j in range(scene.frames))
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "gif":
        width, height = write_gif(frames, path, 10 * delay_cs)
    else:
        width, height = write_mp4(frames, path, fps)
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
        view=scene.view,
    )
