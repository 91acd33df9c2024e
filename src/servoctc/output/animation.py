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

A **spatial** model (axes x, y, z) gives a 3D :class:`Scene`; it is drawn through an
orthographic :class:`View` (``view="iso" | "top" | "side" | "front"`` or any azimuth and
elevation): :meth:`Scene.projected` maps it onto the view's screen plane and the same
drawing code as for a planar run draws the result. A spatial rigid body
(:class:`~servoctc.elements.RigidBody3D`) is drawn as the polygon of its basic points
(the swinging unit's plate triangle), the ceiling plane as a grey quadrilateral (a
hatched line when seen edge-on), a point mass that stays on the ceiling as a carriage
centred on its point. Items keep a fixed drawing order (cables over the plate, arrows
over both), not a depth order: the plate is translucent so that nothing hides behind it.

Timing: frame ``j`` shows the result row nearest to ``t = j * speed / fps``,
so ``speed = 1`` plays in real time. GIF frame delays are whole hundredths of
a second: the frame rate actually used is ``100 / round(100 / fps)`` (25 fps
is exact) and is reported in :class:`AnimationInfo`.

:class:`Scene` is the drawing's geometry per frame; the HTML report's player
(:mod:`servoctc.output.report`) draws the same scene from its JSON form.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Polygon, Rectangle, Wedge

from .._core.errors import ConfigError

if TYPE_CHECKING:
    from ..simulation.result import SimulationResult

__all__ = [
    "MAX_DPI",
    "MIN_DPI",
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
MIN_DPI, MAX_DPI = 10, 1000

#: colour map of cable tension (no red in it: red is kept for pushing cables)
TENSION_CMAP = "viridis"
PUSH_COLOR = "#d62728"
GHOST_COLOR = "#9a9a9a"
BODY_COLOR = "#4a6fa5"
#: a spatial body's plate and the ceiling plane (RGBA: translucent, nothing hides behind)
PLATE_FILL = (0.85, 0.88, 0.93, 0.55)
CEILING_FILL = (0.5, 0.5, 0.5, 0.12)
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


# -- views of a spatial scene --------------------------------------------------------
def _cos_sin(deg: float) -> tuple[float, float]:
    """``cos`` and ``sin`` of an angle in degrees, exact at multiples of 90 degrees (the
    named views then project onto exact world coordinates)."""
    quarter = deg / 90.0
    if quarter == round(quarter):
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[round(quarter) % 4]
    rad = math.radians(deg)
    return math.cos(rad), math.sin(rad)


@dataclass(frozen=True)
class View:
    r"""An orthographic view of a spatial scene: the viewer looks at the scene from the
    direction of azimuth ``azim`` and elevation ``elev`` (degrees, matplotlib's
    ``view_init`` convention), with the world's z axis pointing up on the screen::

                   z                      toward the viewer
                   |    d                 d     = (cos e cos a, cos e sin a, sin e)
                   |   /                  right = (-sin a, cos a, 0)
                   |  / e (elev)          up    = d x right
                   | /
                   +---------- y          a point p is drawn at
                  / \  a (azim, from x)     (p . right, p . up)  (m on the screen)
                 /   \                    and p . d is its depth (larger: nearer)
                x     proj. of d

    ``elev`` is in [-90, 90]; straight from above (elev 90) the screen's up is the
    horizontal direction ``-(cos a, sin a, 0)``, from below (-90) ``(cos a, sin a, 0)``.
    The named views
    (:data:`VIEWS`): ``iso`` (azim -60, elev 30, matplotlib's default 3D view),
    ``top`` (-90, 90: x right, y up), ``side`` (-90, 0: x right, z up, as the motion
    figure's side view) and ``front`` (0, 0: y right, z up).
    """

    azim: float = -60.0
    elev: float = 30.0
    name: str = ""

    def __post_init__(self) -> None:
        for key in ("azim", "elev"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(
                    f"view: {key}={v!r} is invalid; expected a finite angle in degrees"
                )
        if not -90.0 <= self.elev <= 90.0:
            raise ConfigError(
                f"view: elev={self.elev!r} is out of range; expected degrees in [-90, 90]"
            )

    def basis(self) -> np.ndarray:
        """Rows ``right``, ``up`` and ``toward`` the viewer (world components, 3 x 3)."""
        ca, sa = _cos_sin(self.azim)
        ce, se = _cos_sin(self.elev)
        d = np.array([ce * ca, ce * sa, se])
        r = np.array([-sa, ca, 0.0])
        return np.array([r, np.cross(d, r), d])

    def project(self, p: Any) -> np.ndarray:
        """Screen coordinates ``(..., 2)`` (m) of world points ``(..., 3)``; linear, so
        it maps force vectors as well as positions."""
        return np.asarray(p, dtype=float) @ self.basis()[:2].T

    @property
    def label(self) -> str:
        """``"iso view, azim -60 deg, elev 30 deg"``: how the drawing names its view."""
        head = f"{self.name} view" if self.name else "view"
        return f"{head}, azim {self.azim:g}\N{DEGREE SIGN}, elev {self.elev:g}\N{DEGREE SIGN}"

    def axis_labels(self) -> tuple[str, str] | None:
        """Screen axes named after world axes when the view looks along one (top, side,
        front: the projected coordinates are world coordinates); ``None`` otherwise."""
        names = []
        for row in self.basis()[:2]:
            k = int(np.argmax(np.abs(row)))
            if abs(abs(row[k]) - 1.0) > 1e-12:
                return None
            names.append(("" if row[k] > 0 else "-") + "xyz"[k] + " [m]")
        return names[0], names[1]


#: the named views of :func:`view_of` (``servoctc animate --view``)
VIEWS: dict[str, View] = {
    "iso": View(-60.0, 30.0, "iso"),
    "top": View(-90.0, 90.0, "top"),
    "side": View(-90.0, 0.0, "side"),
    "front": View(0.0, 0.0, "front"),
}


def view_of(view: Any = None, *, azim: float | None = None, elev: float | None = None) -> View:
    """A :class:`View` from a name in :data:`VIEWS` (default ``"iso"``), a ``View`` or an
    ``(azim, elev)`` pair; ``azim`` / ``elev`` (degrees) replace the view's angles."""
    if view is None:
        view = "iso"
    if isinstance(view, str):
        if view not in VIEWS:
            raise ConfigError(
                f"view: {view!r} is not a view; expected one of {', '.join(VIEWS)} "
                "or azimuth and elevation in degrees"
            )
        v = VIEWS[view]
    elif isinstance(view, View):
        v = view
    else:
        try:
            a, e = (float(x) for x in view)
        except (TypeError, ValueError):
            raise ConfigError(
                f"view: {view!r} is invalid; expected a name ({', '.join(VIEWS)}), a View "
                "or (azim, elev) in degrees"
            ) from None
        v = View(a, e)
    if azim is not None or elev is not None:
        v = View(
            v.azim if azim is None else azim,
            v.elev if elev is None else elev,
            v.name if (azim is None or azim == v.azim) and (elev is None or elev == v.elev) else "",
        )
    return v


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

    A spatial run's scene has ``dim = 3``: positions and force vectors ``(frames, 3)``
    ``(x, y, z)``, ``bounds`` ``(x_min, x_max, y_min, y_max, z_min, z_max)``, a body
    given by the ``outline`` of its basic points, the ceiling plane as the
    quadrilateral ``ceiling_outline`` ``(4, 3)`` and ``view`` the view it is first
    shown in. :meth:`projected` gives the 2D scene seen in a view (screen
    coordinates in m, ``axis_labels`` the screen axes' names or ``None``), which is
    what the animation draws; the HTML player projects the 3D scene itself.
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
    bounds: tuple[float, ...]
    tension_max: float
    tension_clipped: bool
    title: str
    dim: int = 2
    view: View | None = None
    axis_labels: tuple[str, str] | None = ("x [m]", "z [m]")
    ceiling_outline: np.ndarray | None = field(default=None)

    @property
    def frames(self) -> int:
        return int(self.t.size)

    def projected(self, view: Any = None) -> Scene:
        """The 2D scene of this spatial scene seen in ``view`` (see :func:`view_of`;
        default this scene's view, else ``"iso"``): positions, arrows, the traced path and
        the ceiling in screen coordinates (m), bounds refitted, point masses on the
        ceiling drawn centred on their point."""
        if self.dim != 3:
            raise ConfigError(
                "animation: a planar scene has one view only; view= is for spatial runs"
            )
        v = view_of(self.view if view is None else view)
        proj = v.project
        pts = {k: proj(a) for k, a in self.points.items()}
        des = {k: proj(a) for k, a in self.desired.items()}
        edge_on = v.basis()[2, 2] == 0.0  # horizontal line of sight: the ceiling is a line
        ceiling_z = outline = None
        if self.ceiling_z is not None and self.ceiling_outline is not None:
            if edge_on:
                ceiling_z = float(self.ceiling_z * v.basis()[1, 2])
            else:
                outline = proj(self.ceiling_outline)
        lo, hi, size = _extent(pts, des, ceiling_z)
        if outline is not None:
            lo, hi = np.minimum(lo, outline.min(axis=0)), np.maximum(hi, outline.max(axis=0))
            size = float(max(hi - lo)) or 1.0
        margin = MARGIN_FRACTION * size
        bounds = (
            float(lo[0] - margin),
            float(hi[0] + margin),
            float(lo[1] - margin),
            float(hi[1] + margin),
        )
        return replace(
            self,
            points=pts,
            desired=des,
            masses=tuple({**m, "centred": True} for m in self.masses),
            arrows=tuple({**a, "vector": proj(a["vector"])} for a in self.arrows),
            trace_desired=None if self.trace_desired is None else proj(self.trace_desired),
            ceiling_z=ceiling_z,
            ceiling_outline=outline,
            bounds=bounds,
            title=f"{self.title} ({v.label})",
            dim=2,
            view=v,
            axis_labels=v.axis_labels(),
        )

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
            **(self._json_3d(arr) if self.dim == 3 else {}),
            "colors": {
                "push": PUSH_COLOR,
                "ghost": GHOST_COLOR,
                "body": BODY_COLOR,
                "trace": TRACE_COLOR,
                "arrows": ARROW_COLORS,
                "tension": _cmap_stops(TENSION_CMAP),
            },
        }

    def _json_3d(self, arr: Any) -> dict[str, Any]:
        """The keys only a spatial scene has: its dimension, the ceiling quadrilateral,
        the view to start in and the named views (degrees)."""
        v = view_of(self.view)
        return {
            "dim": 3,
            "ceiling_outline": None if self.ceiling_outline is None else arr(self.ceiling_outline),
            "view": {"name": v.name, "azim": v.azim, "elev": v.elev},
            "views": {k: [w.azim, w.elev] for k, w in VIEWS.items()},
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


def _model_info(result: SimulationResult) -> dict[str, Any]:
    """The model description of ``result``; refuses an empty result, or a model that is
    neither planar (axes x, z) nor spatial (x, y, z)."""
    if len(result) == 0:
        raise ConfigError(f"animation: the result has no rows (status {result.status!r})")
    info = dict(result.info.model or {})
    axes = tuple(info.get("axes", ("x", "z")))
    if len(axes) not in (2, 3):
        raise ConfigError(
            f"animation: the model has axes {axes}; expected a planar (x, z) or a spatial "
            "(x, y, z) model"
        )
    return info


def _bodies_and_masses(
    info: dict[str, Any], result: SimulationResult, ceiling: float | None
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Rigid bodies (a bar and the centre of mass; a spatial body: the outline of its
    basic points) and point masses (a disc, or a trolley when the point stays on the
    ceiling for the whole run)."""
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
        elif b.get("type") == "RigidBody3D":
            bodies.append(
                {
                    "name": b["name"],
                    "outline": list(b["points"]),
                    "com": f"{b['name']}.C",
                    "mass": b.get("mass"),
                }
            )
        elif b.get("type") == "PointMass":
            z = result.points[b["point"]][:, -1]  # the vertical: z, the last axis
            on_rail = ceiling is not None and bool(np.all(np.abs(z - ceiling) < ON_RAIL_TOL))
            masses.append(
                {"name": b["name"], "point": b["point"], "mass": b["mass"], "on_rail": on_rail}
            )
    return bodies, masses


def _thruster_arrow(
    a: dict[str, Any],
    body: dict[str, Any],
    pts: dict[str, np.ndarray],
    u: np.ndarray,
    rotation: np.ndarray | None = None,
) -> dict[str, Any]:
    """A thruster's force along its body-fixed direction, at its point on the body; on a
    spatial body the direction is turned by the body's rotation matrices ``rotation``
    ``(frames, 3, 3)`` (``result.orientations``)."""
    if body.get("type") == "RigidBody3D":
        d3 = rotation @ np.asarray(a["local_direction"], dtype=float)
        return {
            "name": a["name"],
            "kind": a["type"],
            "point": f"{a['body']}.{a['local_point']}",
            "vector": u[:, None] * d3,
        }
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
            e = np.zeros(len(comps))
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
    rotations: dict[str, np.ndarray] | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Cables (the unilateral inputs ``cable_names``: lines between their attachment
    points) and the arrows of thrusters and linear drives, for the actuators whose input
    the result records (a thruster on a spatial body: if ``rotations`` has the body's
    rotation matrices)."""
    rotations = rotations or {}
    cables, arrows = [], []
    body_of = {b["name"]: b for b in info.get("bodies", [])}
    for a in info.get("actuators", []):
        kind, name = a.get("type"), a.get("name")
        if name not in inputs:
            continue
        if name in cable_names:
            cables.append({"name": name, "a": a["a"], "b": a["b"]})
        elif kind == "Thruster" and a["body"] in body_of:
            body = body_of[a["body"]]
            if body.get("type") == "RigidBody3D":
                if a["body"] in rotations:
                    arrows.append(_thruster_arrow(a, body, pts, inputs[name], rotations[a["body"]]))
            else:
                arrows.append(_thruster_arrow(a, body, pts, inputs[name]))
        elif kind == "LinearDrive":
            arrow = _drive_arrow(a, info.get("points", []), inputs[name])
            if arrow is not None:
                arrows.append(arrow)
    return cables, arrows


def _extent(
    pts: dict[str, np.ndarray], des: dict[str, np.ndarray], ceiling: float | None
) -> tuple[np.ndarray, np.ndarray, float]:
    """Lower and upper corners ``(x, z)`` (spatial: ``(x, y, z)``) of the realised and
    desired points (and the ceiling, on the last axis) over the run, and the drawing's
    size (the largest side, m; 1 if none)."""
    allxy = np.concatenate([v for v in pts.values()] + [v for v in des.values()])
    lo, hi = np.nanmin(allxy, axis=0), np.nanmax(allxy, axis=0)
    if ceiling is not None:
        lo[-1], hi[-1] = min(lo[-1], ceiling), max(hi[-1], ceiling)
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
    info = _model_info(result)
    idx = np.arange(len(result)) if rows is None else np.asarray(rows, dtype=int)
    hints = dict(result.info.plot_hints or {})
    pts = {k: np.asarray(v, dtype=float)[idx] for k, v in result.points.items()}
    des = {k: np.asarray(v, dtype=float)[idx] for k, v in result.points_desired.items()}
    inputs = {nm: result.u[idx, k] for k, nm in enumerate(result.inputs)}
    ceiling = hints.get("ceiling_z")
    ceiling = None if ceiling is None else float(ceiling)
    dim = 3 if len(info.get("axes", ("x", "z"))) == 3 else 2
    bodies, masses = _bodies_and_masses(info, result, ceiling)
    rotations = (
        {k: np.asarray(v, dtype=float)[idx] for k, v in result.orientations.items()}
        if dim == 3
        else None
    )
    cables, arrows = _cables_and_arrows(info, pts, inputs, set(result.unilateral_inputs), rotations)
    lo, hi, size = _extent(pts, des, ceiling)
    _scale_arrows(arrows, size)
    margin = MARGIN_FRACTION * size
    bounds = tuple(float(x) for pair in zip(lo - margin, hi + margin, strict=True) for x in pair)
    outline = None
    if dim == 3 and ceiling is not None:
        (x0, x1), (y0, y1) = (lo[0] - margin, hi[0] + margin), (lo[1] - margin, hi[1] + margin)
        outline = np.array(
            [[x0, y0, ceiling], [x1, y0, ceiling], [x1, y1, ceiling], [x0, y1, ceiling]]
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
        dim=dim,
        view=VIEWS["iso"] if dim == 3 else None,
        axis_labels=("x [m]", "z [m]") if dim == 2 else None,
        ceiling_outline=outline,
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
        """The desired configuration: faint grey cables, bodies and masses."""
        ax, scene = self.ax, self.scene
        self.ghost: dict[str, Line2D] = {}
        for c in scene.cables:
            (self.ghost[c["name"]],) = ax.plot([], [], color=GHOST_COLOR, lw=1.0, alpha=0.5)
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
            + list(self.plates.values())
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
        view=scene.view,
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
