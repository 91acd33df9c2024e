"""A self-contained HTML report of a run (one file, works offline).

``write_report(result, "report.html")`` writes one HTML file holding

* the scenario and its parameters, as recorded in ``result.info.scenario``;
* a summary table (servo errors per phase, constraint violation, inputs against
  their limits, Newton iterations, step times);
* the Fig. 3 panels, the inputs over time with their limits (cables: tension
  >= 0) and the Newton iterations and step times, as inline SVG drawn by
  :mod:`servoctc.output.plotting` (same style as ``figure3.png``);
* an interactive player of the motion (play/pause, time slider, speed) drawn on
  a ``<canvas>`` by a small hand-written script from the recorded point
  positions (:class:`servoctc.output.scene.Scene`, embedded as JSON). A spatial
  run's player is rotatable: it projects the 3D scene through an orthographic camera
  (the projection of :class:`servoctc.output.scene.View`); drag to orbit, wheel to
  zoom, double-click to reset, buttons for the named views.

Nothing is fetched from the network: the style sheet, the script and the data
are inlined (the template files are in ``servoctc/templates/``).
"""

from __future__ import annotations

import datetime as _dt
import html
import io
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np

from .._core.errors import ConfigError
from .._core.jsonsafe import json_safe
from .._version import __version__
from ..simulation.metrics import push_warning
from . import plotting
from .page import fill, player_js, template, view_controls
from .scene import build_scene

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..simulation.result import SimulationResult

__all__ = ["ReportInfo", "report_html", "write_report"]

#: the player embeds at most this many frames (longer runs are decimated evenly)
MAX_PLAYER_FRAMES = 3000


@dataclass(frozen=True)
class ReportInfo:
    """What :func:`write_report` wrote: the file, its size and the time taken."""

    path: Path
    bytes: int
    player_frames: int
    write_time_s: float

    def __str__(self) -> str:
        return (
            f"{self.path}: {self.bytes / 1e6:.2f} MB, player with {self.player_frames} frames, "
            f"written in {self.write_time_s:.1f} s"
        )


def write_report(result: SimulationResult, path: str | Path) -> ReportInfo:
    """Write :func:`report_html` of ``result`` to ``path`` (UTF-8)."""
    start = time.perf_counter()
    path = Path(path)
    text, frames = _render(result)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return ReportInfo(path, path.stat().st_size, frames, time.perf_counter() - start)


def report_html(result: SimulationResult) -> str:
    """The report of ``result`` as one HTML document (a string)."""
    return _render(result)[0]


# -- assembly ------------------------------------------------------------------------
def _render(result: SimulationResult) -> tuple[str, int]:
    if len(result) == 0:
        raise ConfigError(f"report: the result has no rows (status {result.status!r})")
    scenario = dict(result.info.scenario or {})
    name = scenario.get("name") or (result.info.model or {}).get("name", "run")
    title = f"servoctc report: {name}"
    rows = np.arange(len(result))
    if rows.size > MAX_PLAYER_FRAMES:
        rows = np.unique(np.linspace(0, rows.size - 1, MAX_PLAYER_FRAMES).round().astype(int))
    scene = build_scene(result, rows)
    scene_json = json.dumps(json_safe(scene.to_json()), separators=(",", ":"), allow_nan=False)
    parts = {
        "@@VERSION@@": html.escape(__version__),
        "@@TITLE@@": html.escape(title),
        "@@META@@": _meta(result),
        "@@CSS@@": template("report.css"),
        "@@SUMMARY@@": _summary(result),
        "@@FIG_FIGURE3@@": _svg(plotting.plot_figure3(result)),
        "@@INPUT_NOTE@@": _input_note(result),
        "@@FIG_INPUTS@@": _svg(plotting.plot_inputs(result)),
        "@@FIG_SOLVER@@": _svg(plotting.plot_solver(result)),
        "@@SCENARIO@@": _scenario(result),
        # JSON inside <script>: "</" must not appear literally
        "@@SCENE_JSON@@": scene_json.replace("</", "<\\/"),
        "@@PLAYER_JS@@": player_js(scene),
        "@@PLAYER_HINT@@": _PLAYER_HINT_3D if scene.dim == 3 else "",
        "@@PLAYER_NOTE@@": html.escape(player_note(scene)),
        "@@MOTION_FIGURE_NAV@@": "Fig. 3" if _is_paper(result) else "Motion figure",
        "@@MOTION_FIGURE_TITLE@@": (
            "Fig. 3: motion, constraint violation and servo-constraint errors"
            if _is_paper(result)
            else "Motion, constraint violation and servo-constraint errors"
        ),
        "@@VIEW_CONTROLS@@": view_controls(scene),
    }
    return fill("report.html", parts), scene.frames


def _is_paper(result: SimulationResult) -> bool:
    """Whether ``result`` is a run of the paper's scenario (its motion figure is the
    paper's Fig. 3, ``figure3.png``): only then do the report's words name the paper."""
    return (result.info.plot_hints or {}).get("motion_figure") == "figure3.png"


def player_note(scene: Any) -> str:
    """What the report's player draws, in the words of the model at hand: its cables (if
    it has any), bodies and point masses by name, thrust and drive arrows, the ghost and
    the trace -- nothing a model does not have."""

    def names(items: Any) -> str:
        got = [str(i.get("name")) for i in items if i.get("name")]
        if not got:
            return ""
        return got[0] if len(got) == 1 else ", ".join(got[:-1]) + " and " + got[-1]

    parts = []
    if scene.cables:
        parts.append(
            "cables coloured by tension (dashed red where the computed tension is negative, "
            "i.e. the cable would have to push)"
        )
    if scene.bodies:
        one = len(scene.bodies) == 1
        parts.append(
            f"the rigid {'body' if one else 'bodies'} {names(scene.bodies)} with "
            f"{'its centre' if one else 'their centres'} of mass"
        )
    if scene.masses:
        one = len(scene.masses) == 1
        parts.append(f"the point {'mass' if one else 'masses'} {names(scene.masses)}")
    if getattr(scene, "links", ()):
        parts.append("rods, ropes and springs as thin lines")
    if scene.arrows:
        parts.append("the inputs' force arrows, scaled by the force")
    parts.append("the desired configuration as a grey ghost")
    if scene.trace_point:
        parts.append(
            f"the path of {scene.trace_point} (red: realised so far, grey dashed: desired)"
        )
    text = ", ".join(parts[:-1]) + (", and " if len(parts) > 2 else " and ") + parts[-1]
    return f"Drawn from the recorded trajectory: {text}."


#: the spatial player's note and its view controls (the script adds a button per view)
_PLAYER_HINT_3D = (
    " The spatial robot is drawn in an orthographic view: <b>drag</b> the drawing to orbit"
    " (azimuth and elevation, z stays up), use the <b>wheel</b> to zoom, double-click to go"
    " back to the first view, or pick a named view below (iso, top: x-y, side: x-z, front:"
    " y-z); with the drawing focused, the arrow keys orbit, + and - zoom and 0 resets. The"
    " plate is translucent; items are drawn in a fixed order, not by depth."
)


def _svg(fig: Figure) -> str:
    """The figure as an inline ``<svg>`` element (text kept as text)."""
    buf = io.StringIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "servoctc"}):
        fig.savefig(buf, format="svg")  # constrained layout: no tight bbox pass needed
    svg = buf.getvalue()
    return svg[svg.index("<svg") :]


# -- formatting ----------------------------------------------------------------------
def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "NaN" if v != v else f"{v:.6g}"
    if isinstance(v, list | tuple):
        return ", ".join(_fmt(x) for x in v) if len(v) <= 12 else f"{len(v)} values"
    return html.escape(str(v))


def _num(v: Any, fmt: str = "{:.4g}") -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return f'<td class="num">{_fmt(v)}</td>'
    return f'<td class="num">{"NaN" if x != x else fmt.format(x)}</td>'


def _table(header: list[str], rows: list[list[str]], caption: str = "") -> str:
    """``rows`` hold ready-made ``<td>`` cells."""
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(r) + "</tr>" for r in rows)
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _kv(d: Any) -> str:
    """A (nested) mapping as a two-column table."""
    if not isinstance(d, dict):
        return _fmt(d)
    if not d:
        return "–"
    rows = []
    for k, v in d.items():
        cell = _kv(v) if isinstance(v, dict) else _list_or_value(v)
        rows.append(f"<tr><th>{html.escape(str(k))}</th><td>{cell}</td></tr>")
    return "<table>" + "".join(rows) + "</table>"


def _list_or_value(v: Any) -> str:
    if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
        keys = list(dict.fromkeys(k for x in v for k in x))
        rows = [
            [
                f"<td>{_kv(x.get(k)) if isinstance(x.get(k), dict) else _fmt(x.get(k))}</td>"
                for k in keys
            ]
            for x in v
        ]
        return _table(keys, rows)
    return _fmt(v)


# -- sections ------------------------------------------------------------------------
def _meta(result: SimulationResult) -> str:
    status = html.escape(result.status)
    loaded_from = result.info.loaded_from
    src = loaded_from.path if loaded_from is not None else None
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    bits = [
        f'status <span class="status-{status}">{status}</span>',
        f"{len(result) - 1} steps of h = {result.h:g} s to t = {result.t[-1]:g} s",
        f"model {html.escape(str((result.info.model or {}).get('name', '?')))}",
        f"written {now}",
    ]
    if src:
        bits.append(f"from {html.escape(str(src))}")
    if result.message:
        bits.append(html.escape(result.message))
    return " · ".join(bits)


def _summary(result: SimulationResult) -> str:
    s = result.summary()
    scale, _, units = plotting.servo_units(result)
    unit = units[0] if units and len(set(units)) == 1 else "output units"
    keys = [k for k in next(iter(s["servo_error_max"].values()), {}) if k != "all"]
    rows = []
    for k, (name, row) in enumerate(s["servo_error_max"].items()):
        rows.append(
            [f"<td>phi_s,{k + 1} ({html.escape(name)})</td>"]
            + [_num(row[key] * scale, "{:.3f}") for key in keys]
            + [
                _num(row["all"] * scale, "{:.3f}"),
                _num(s["servo_error_final"][name] * scale, "{:+.3f}"),
            ]
        )
    out = []
    warning = push_warning(s)
    if warning:  # as servoctc run says it
        out.append(f'<p class="warning">Warning: {html.escape(warning)}</p>')
    out += [
        "<h3>Servo-constraint errors |g(q) - p(t)|</h3>",
        _table(
            [
                "servo-constraint",
                *[f"max on t in {k} s [{unit}]" for k in keys],
                f"max overall [{unit}]",
                f"final [{unit}]",
            ],
            rows,
        ),
    ]
    limits = plotting.input_limits(result)
    irows = []
    for k, name in enumerate(result.inputs):
        lo, hi = limits.get(name, (None, None))
        u = result.u[:, k]
        viol = int(np.sum(u < lo)) if lo is not None else 0
        viol += int(np.sum(u > hi)) if hi is not None else 0
        cls = ' class="num bad"' if viol else ' class="num"'
        irows.append(
            [
                f"<td>{html.escape(name)}</td>",
                _num(s["min_input"][name], "{:.2f}"),
                _num(s["max_input"][name], "{:.2f}"),
                f"<td>{_fmt(lo)} … {_fmt(hi)}</td>",
                f"<td{cls}>{viol}</td>",
            ]
        )
    out += [
        "<h3>Inputs</h3>",
        _table(["input", "min [N]", "max [N]", "limits [N]", "steps outside the limits"], irows),
    ]
    hist = ", ".join(f"{k}: {v}" for k, v in s["newton_iterations"].items())
    other = [
        [
            "max geometric constraint violation (m)",
            f"{s['max_constraint_violation_m']:.3g} m"
            + (f" ({s['worst_constraint']})" if s.get("worst_constraint") else ""),
        ],
        ["max |phi(q)| (constraint units)", f"{s['max_constraint_residual']:.3g}"],
        ["Newton iterations per step (iterations: steps)", hist],
        ["Newton iterations in all", str(s["newton_iterations_total"])],
        [
            "controller step time, median / max",
            f"{s['step_time_s']['median'] * 1e6:.0f} us / {s['step_time_s']['max'] * 1e6:.0f} us",
        ],
        ["wall time of the simulation", f"{s['wall_time_s']:.3f} s"],
    ]
    out += [
        "<h3>Constraints and solver</h3>",
        _table(
            ["quantity", "value"],
            [
                [f"<td>{html.escape(a)}</td>", f'<td class="num">{html.escape(b)}</td>']
                for a, b in other
            ],
        ),
    ]
    if result.counters:
        out.append(_kv({"work counters": dict(result.counters)}))
    return "\n".join(out)


def _input_note(result: SimulationResult) -> str:
    return (
        '<p class="note">Each input is held on [t_i, t_{i+1}]. A cable cannot push: its '
        "tension must stay at or above zero (dashed line); red bands mark the steps where the "
        "computed tension is below its limit. Further limits are drawn where the scenario "
        "gives them.</p>"
    )


def _scenario(result: SimulationResult) -> str:
    sc = dict(result.info.scenario or {})
    model = dict(sc.pop("model", None) or result.info.model or {})
    out = []
    general = {
        k: sc.pop(k)
        for k in ("name", "servoctc_version", "h", "t_final", "phases", "timing")
        if k in sc
    }
    out += ["<h3>Run</h3>", _kv(general)]
    if "parameters" in sc:
        out += ["<h3>Physical parameters (SI)</h3>", _kv(sc.pop("parameters"))]
    init = sc.pop("initial_state", None)
    if isinstance(init, dict) and init:
        coords = list(next(iter(init.values())).keys())
        rows = [
            [f"<td>{html.escape(c)}</td>"] + [_num(init[k].get(c), "{:.6g}") for k in init]
            for c in coords
        ]
        out += ["<h3>Initial state (m, m/s)</h3>", _table(["coordinate", *init.keys()], rows)]
    if "reference" in sc:
        out += ["<h3>Task p(t)</h3>", _kv(sc.pop("reference"))]
    if "gains" in sc:
        out += ["<h3>Gains</h3>", _kv(sc.pop("gains"))]
    for key in list(sc):
        out += [
            f"<h3>{html.escape(key)}</h3>",
            _kv(sc.pop(key)) if isinstance(sc.get(key), dict) else _fmt(sc.pop(key)),
        ]
    for key, described in (("controller", result.info.controller), ("plant", result.info.plant)):
        if described:
            out += [f"<h3>{key} (as run)</h3>", _kv(described)]
    if model:
        sizes = model.get("sizes", {})
        out += [
            f"<h3>Model {html.escape(str(model.get('name', '')))}: n = {sizes.get('n')}, "
            f"m = {sizes.get('m')}, l = {sizes.get('l')}, dof = {sizes.get('dof')}</h3>",
            _kv({k: v for k, v in model.items() if k not in ("name", "sizes")}),
        ]
    return "\n".join(out)
