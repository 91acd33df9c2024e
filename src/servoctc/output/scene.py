r"""The geometry of a run for drawing, frame by frame: :class:`Scene` and its views.

What is drawn comes from the result alone (``result.points``, ``result.points_desired``,
``result.u`` and the model description in ``result.info.model``): :func:`build_scene`
iterates the description's drawables (:func:`servoctc.elements.drawing.model_drawables`,
each element type says how it is drawn) and sorts them by kind and role, never by element
type:

* **cables** (segments of role ``"cable"``) between their ends, coloured by the value of
  their input (the tension, N); a cable whose computed tension is negative (it would
  have to push) is drawn **dashed red**;
* **links**: the other segments (a winch's rope, a spring-damper, a rigid rod), in the
  style of their role (:data:`LINK_STYLES`);
* **rigid bodies** (a ``"body"`` segment: a bar between the basic points; a ``"body"``
  polygon: the outline of a spatial body's basic points) with the centre-of-mass symbol
  at their ``"com"`` marker;
* **point masses** (``"mass"`` markers) as discs (area ~ mass), or as a trolley on the
  rail when the point stays on the ceiling;
* **arrows** of the inputs that are forces at a point (thrusters along their body-fixed
  direction, linear drives along their coordinate's axis), length proportional to the
  force (per role, the largest force of the run is 15 % of the drawing's size);
* **joints** (:class:`~servoctc.elements.drawing.JointSite`): a small circle (a revolute
  joint; a grey sphere for a ball joint, a dotted circle for a loop's coincidence) at the
  joint's point, filled in :data:`JOINT_STYLES` ``"torque"`` colour when a joint torque
  drives it, a spiral around it for a torsion spring (a ring for a damper), and the
  parent's link to it (from ``parent``) where the parent's own drawing does not reach it;
* the **desired configuration** (from ``q^d``) as a faint grey ghost;
* the path of the traced point (``plot_hints["trace_point"]``): realised up to
  now (red) against the whole desired path (grey dashed);
* the ceiling (``plot_hints["ceiling_z"]``), and the time stamp.

A **spatial** model (axes x, y, z) gives a 3D :class:`Scene`; it is drawn through an
orthographic :class:`View` (``view="iso" | "top" | "side" | "front"`` or any azimuth and
elevation): :meth:`Scene.projected` maps it onto the view's screen plane and the same
drawing code as for a planar run draws the result. Items keep a fixed drawing order
(cables over the plate, arrows over both), not a depth order: the plate is translucent so
that nothing hides behind it.

Timing: frame ``j`` shows the result row nearest to ``t = j * speed / fps``
(:func:`frame_rows`), so ``speed = 1`` plays in real time.

The animation (:mod:`servoctc.output.animation`) renders a scene with matplotlib; the
HTML report's player (:mod:`servoctc.output.report`) draws the same scene from its JSON
form (:meth:`Scene.to_json`). This module imports no plotting library.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError
from ..elements.drawing import BodyDirection, WorldDirection, model_drawables
from ..elements.registry import ELEMENT_TYPES

if TYPE_CHECKING:
    from ..elements.drawing import Arrow, JointSite
    from ..simulation.result import SimulationResult

__all__ = [
    "ARROW_COLORS",
    "JOINT_STYLES",
    "LINK_STYLES",
    "MAX_FRAMES",
    "PUSH_COLOR",
    "VIEWS",
    "Scene",
    "View",
    "build_scene",
    "frame_rows",
    "joint_blocks",
    "view_of",
]

#: colour map of cable tension (no red in it: red is kept for pushing cables), and its
#: stops as the report's player interpolates them (matplotlib's "viridis" at 0, 1/8, ...,
#: 1; ``tests/test_animation.py`` checks them against matplotlib)
TENSION_CMAP = "viridis"
TENSION_STOPS = (
    "#440154",
    "#472d7b",
    "#3b528b",
    "#2c728e",
    "#21918c",
    "#28ae80",
    "#5ec962",
    "#addc30",
    "#fde725",
)
PUSH_COLOR = "#d62728"
GHOST_COLOR = "#9a9a9a"
BODY_COLOR = "#4a6fa5"
#: a spatial body's plate and the ceiling plane (RGBA: translucent, nothing hides behind)
PLATE_FILL = (0.85, 0.88, 0.93, 0.55)
CEILING_FILL = (0.5, 0.5, 0.5, 0.12)
TRACE_COLOR = "#d62728"
#: the colour of each arrow role (:data:`servoctc.elements.drawing.ROLES`)
ARROW_COLORS = {"thrust": "#ff7f0e", "drive": "#8c564b", "force": "#9467bd"}
#: the style of each link role (the segments that are neither cables nor bodies): colour,
#: line width (points) and dash pattern (line widths, None: solid)
LINK_STYLES: dict[str, dict[str, Any]] = {
    "rope": {"color": "#333333", "width": 1.5, "dash": None},
    "spring": {"color": "#4c4c4c", "width": 1.5, "dash": [1.5, 1.5]},
    "rod": {"color": "#404040", "width": 2.5, "dash": None},
}
#: the style of the joints: the marker of each joint role (fill, edge colour), the fill of
#: a driven joint (``"torque"``), the spiral of a spring (colour, radii in marker radii,
#: turns) and the ring of a damper (colour),
#: the parent's link (colour, line width in points) and the marker's radius (points)
JOINT_STYLES: dict[str, Any] = {
    "revolute": {"fill": "#ffffff", "edge": "#1a1a1a"},
    "ball": {"fill": "#9aa5b1", "edge": "#1a1a1a"},
    "coincidence": {"fill": "#ffffff", "edge": "#1a1a1a"},
    "torque": {"fill": "#ff7f0e"},
    "spring": {"color": "#2ca02c", "radii": [1.25, 2.2], "turns": 1.75},
    "damper": {"color": "#2ca02c"},
    "link": {"color": BODY_COLOR, "width": 3.0},
    "radius": 4.5,
}
#: the spiral of a torsion spring around a joint: its radii (from, to; in marker radii) and
#: its turns (the report's player draws it from :data:`JOINT_STYLES` too)
SPIRAL_RADII = tuple(JOINT_STYLES["spring"]["radii"])
SPIRAL_TURNS = float(JOINT_STYLES["spring"]["turns"])


def spiral(samples: int = 48) -> np.ndarray:
    """The points ``(samples, 2)`` of a torsion spring's spiral around a joint, in marker
    radii (:data:`SPIRAL_RADII`, :data:`SPIRAL_TURNS`), starting to the right."""
    f = np.linspace(0.0, 1.0, samples)
    r = SPIRAL_RADII[0] + (SPIRAL_RADII[1] - SPIRAL_RADII[0]) * f
    a = 2 * np.pi * SPIRAL_TURNS * f
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


MAX_FRAMES = int(WORK_BOUNDS["animation.frames"].high)
#: the largest force of each arrow role is drawn this fraction of the drawing's size long
ARROW_FRACTION = 0.15
#: free space around everything drawn, as a fraction of the drawing's size
MARGIN_FRACTION = 0.12
#: the tension colour scale ends at this percentile of the positive tensions
TENSION_PERCENTILE = 99
#: N: the least top of the tension colour scale (a scale even when no cable pulls)
MIN_TENSION_SCALE = 1.0
#: m: a point mass within this distance of the ceiling for the whole run rides on the rail
ON_RAIL_TOL = 1e-9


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
    ``bodies``, ``masses``, ``arrows`` and ``links`` list what to draw (names refer to
    points and inputs; see the module docstring); an arrow's ``vector`` is the force per
    frame (N), its ``role`` that of its drawable, ``kind`` its element's type and ``scale``
    the drawn length per newton (m/N). Tension colours run from 0 to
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
    #: segments that are neither cables nor bodies: ``name`` (the element), ``role``
    #: (a key of :data:`LINK_STYLES`), ends ``a`` and ``b``
    links: tuple[dict[str, Any], ...] = ()
    #: the joints: ``name``, ``role`` (``"revolute"``, ``"ball"``, ``"coincidence"``),
    #: ``point``, ``parent`` (the point of the parent's link to it, or None), ``torque``
    #: (the driving input, or None) and ``spring`` (``"spring"``, ``"damper"`` or None)
    joints: tuple[dict[str, Any], ...] = ()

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
            "links": list(self.links),
            "bodies": list(self.bodies),
            "masses": list(self.masses),
            "arrows": [
                {**{k: v for k, v in a.items() if k != "vector"}, "vector": arr(a["vector"], 4)}
                for a in self.arrows
            ],
            "trace_point": self.trace_point,
            "trace_desired": None if self.trace_desired is None else arr(self.trace_desired),
            **({"joints": list(self.joints)} if self.joints else {}),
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
                "links": LINK_STYLES,
                "tension": list(TENSION_STOPS),
                **({"joints": JOINT_STYLES} if self.joints else {}),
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


#: the lines of the report's player that draw joints: between ``//@@joints`` and ``//@@end``
_JOINT_BLOCK = re.compile(r"^[ ]*//@@joints\n(.*?)^[ ]*//@@end\n", re.S | re.M)


def joint_blocks(script: str, keep: bool) -> str:
    """The report's player script (``templates/player.js``) for a scene with joints
    (``keep``: the joint blocks kept, their marker lines dropped) or without (the blocks
    dropped whole: the script, and so the report, of a model without joints is what it
    was before joints were drawn)."""
    return _JOINT_BLOCK.sub(lambda m: m.group(1) if keep else "", script)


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


class _Drawn:
    """The scene's items from the model description's drawables, sorted by kind and role
    (module docstring); the actuators whose input the result does not record are left
    out, as a body-fixed arrow on a body whose directions cannot be drawn (a spatial body
    with no recorded orientation)."""

    def __init__(
        self,
        info: dict[str, Any],
        result: SimulationResult,
        pts: dict[str, np.ndarray],
        inputs: dict[str, np.ndarray],
        ceiling: float | None,
        rotations: dict[str, np.ndarray],
    ) -> None:
        self.info, self.result, self.pts, self.inputs = info, result, pts, inputs
        self.ceiling, self.rotations = ceiling, rotations
        self.bodies_described = {b["name"]: b for b in info.get("bodies", [])}
        self.cables: list[dict[str, Any]] = []
        self.links: list[dict[str, Any]] = []
        self.bodies: dict[str, dict[str, Any]] = {}
        self.masses: list[dict[str, Any]] = []
        self.arrows: list[dict[str, Any]] = []
        self.joints: list[dict[str, Any]] = []
        for owner, d in model_drawables(info, owners=True):
            getattr(self, f"_{d.kind}")(owner, d)

    def _segment(self, owner: dict[str, Any], d: Any) -> None:
        if d.role == "cable":
            if d.input in self.inputs:
                self.cables.append({"name": d.input, "a": d.a, "b": d.b})
        elif d.role == "body":
            self.bodies[d.element] = {"name": d.element, "first": d.a, "second": d.b}
        else:
            self.links.append({"name": d.element, "role": d.role, "a": d.a, "b": d.b})

    def _polygon(self, owner: dict[str, Any], d: Any) -> None:
        self.bodies[d.element] = {"name": d.element, "outline": list(d.points)}

    def _marker(self, owner: dict[str, Any], d: Any) -> None:
        if d.role == "com":  # a body's centre of mass
            if d.element in self.bodies:
                self.bodies[d.element].update(com=d.point, mass=d.size)
            return
        z = self.result.points[d.point][:, -1]  # the vertical: z, the last axis
        ceiling = self.ceiling
        on_rail = ceiling is not None and bool(np.all(np.abs(z - ceiling) < ON_RAIL_TOL))
        self.masses.append(
            {"name": d.element, "point": d.point, "mass": d.size, "on_rail": on_rail}
        )

    def _joint(self, owner: dict[str, Any], d: JointSite) -> None:
        if d.point not in self.pts or (d.parent is not None and d.parent not in self.pts):
            return
        self.joints.append(
            {
                "name": d.element,
                "role": d.role,
                "point": d.point,
                "parent": d.parent,
                "torque": d.torque if d.torque in self.inputs else None,
                "spring": d.spring,
            }
        )

    def _arrow(self, owner: dict[str, Any], d: Arrow) -> None:
        if d.input not in self.inputs:
            return
        placed = self._direction(d)
        if placed is not None:
            point, unit = placed
            self.arrows.append(
                {
                    "name": d.input,
                    "kind": owner.get("type"),
                    "role": d.role,
                    "point": point,
                    "vector": self.inputs[d.input][:, None] * unit,
                }
            )

    def _direction(self, d: Arrow) -> tuple[str, np.ndarray] | None:
        """Where the arrow ``d`` acts and its unit direction (per frame, or one vector)."""
        if isinstance(d.direction, BodyDirection):
            body = self.bodies_described.get(d.direction.body)
            turn = (
                getattr(ELEMENT_TYPES.get(body.get("type")), "drawn_direction", None)
                if body
                else None
            )
            if turn is None or d.point is None:
                return None
            unit = turn(body, d.direction.local, self.pts, self.rotations.get(d.direction.body))
            return None if unit is None else (d.point, unit)
        if isinstance(d.direction, WorldDirection):  # fixed in the world, at its point
            e = np.asarray(d.direction.components, dtype=float)
            norm = float(np.linalg.norm(e))
            if d.point is None or not norm > 0:
                return None
            return d.point, e / norm
        # along a coordinate: at the first point that has it among its components
        for p in self.info.get("points", []):
            comps = p["components"]
            if d.direction.coordinate in comps:
                e = np.zeros(len(comps))
                e[comps.index(d.direction.coordinate)] = 1.0
                return d.point or p["name"], e
        return None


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
    """Set each arrow's ``scale`` (m/N) and ``max_N``: per role, the largest force of the
    run is drawn ``ARROW_FRACTION`` of the drawing's size long."""
    for role in dict.fromkeys(a["role"] for a in arrows):
        group = [a for a in arrows if a["role"] == role]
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
    rotations = (
        {k: np.asarray(v, dtype=float)[idx] for k, v in result.orientations.items()}
        if dim == 3
        else {}
    )
    drawn = _Drawn(info, result, pts, inputs, ceiling, rotations)
    cables, bodies, masses, arrows = drawn.cables, drawn.bodies, drawn.masses, drawn.arrows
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
        bodies=tuple(bodies.values()),
        masses=tuple(masses),
        arrows=tuple(arrows),
        links=tuple(drawn.links),
        joints=tuple(drawn.joints),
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
