"""The workspace in the report's player: ``workspace.html`` of ``servoctc workspace``.

One self-contained HTML file (no network, no library): the robot at its scenario's start
(a one-step run, drawn by :func:`servoctc.output.scene.build_scene`, as in the report of
``servoctc report``) and, in the same player (``templates/player.js``, rotatable for a
spatial robot), the feasible poses of the workspace as points at the position of the
scenario's trace point (``[plot_hints] trace_point``, the swinging unit's ``SU.O``),
coloured by their margin (viridis, 0 N to the largest margin).

The data the player draws is ``scene.workspace`` in the page's JSON::

    {"point": "SU.O", "axes": ["x_SU", ...], "points": [[x, (y,) z], ...],
     "margin": [N, ...], "margin_max": N, "count": feasible poses, "poses": all poses,
     "stops": [hex colours], "measure": ..., "unit": ..., "free": {...}}

``points`` are rounded to 1e-5 m and ``margin`` to 1e-4 N (the CSV keeps every digit).
"""

from __future__ import annotations

import html
import json
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.errors import ConfigError
from .._core.jsonsafe import json_safe
from .._version import __version__
from .page import fill, player_js, template, view_controls
from .scene import build_scene

if TYPE_CHECKING:
    from ..planning.workspace import WorkspaceResult
    from ..scenario.scenario import Scenario

__all__ = ["WORKSPACE_HTML", "workspace_data", "workspace_html"]

WORKSPACE_HTML = "workspace.html"
#: the colour scale of the margin (matplotlib's viridis at 9 stops)
STOPS = 9


def workspace_data(result: WorkspaceResult) -> dict[str, Any]:
    """``scene.workspace`` (module docstring) of ``result``; ConfigError without points."""
    if result.points is None or result.point_name is None:
        raise ConfigError(
            "workspace view: the result has no points (the scenario names no "
            "[plot_hints] trace_point of its model)"
        )
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    f = result.feasible.ravel()
    pts = result.points.reshape(-1, result.points.shape[-1])[f]
    m = result.margin.ravel()[f]
    cmap = colormaps["viridis"]
    d = result.to_dict()
    return {
        "point": result.point_name,
        "axes": list(result.axes),
        "points": np.round(pts, 5).tolist(),
        "margin": np.round(m, 4).tolist(),
        "margin_max": float(np.max(m)) if m.size else 0.0,
        "count": int(f.sum()),
        "poses": int(f.size),
        "stops": [to_hex(cmap(k / (STOPS - 1))) for k in range(STOPS)],
        "measure": result.measure_name,
        "value": result.feasible_measure,
        "unit": result.measure_unit,
        "free": d.get("free", {}),
    }


def workspace_html(result: WorkspaceResult, scenario: Scenario) -> str:
    """The page (module docstring) of ``result``, a workspace of ``scenario``."""
    data = workspace_data(result)
    run = scenario.replace(t_final=scenario.h, backend="vm").run()
    scene = build_scene(run)
    js = scene.to_json()
    pts = np.asarray(data["points"], float).reshape(-1, scene.dim)
    if pts.size:  # the drawing's box holds the workspace too
        b = np.asarray(js["bounds"], float).reshape(-1, 2)
        pad = 0.05 * float(np.max(np.ptp(pts, axis=0))) if pts.shape[0] > 1 else 0.05
        b[:, 0] = np.minimum(b[:, 0], pts.min(axis=0) - pad)
        b[:, 1] = np.maximum(b[:, 1], pts.max(axis=0) + pad)
        js["bounds"] = b.ravel().tolist()
        if js.get("ceiling_outline") is not None:
            z = js["ceiling_outline"][0][2]
            (x0, x1), (y0, y1) = b[0], b[1]
            js["ceiling_outline"] = [[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]
    js["workspace"] = data
    text = json.dumps(json_safe(js), separators=(",", ":"), allow_nan=False)
    d = result.to_dict()
    rows = [
        ("scenario", result.scenario),
        ("model", result.model_name),
        (
            "grid",
            ", ".join(
                f"{a}: {v[0]:g} … {v[-1]:g} m, {v.size} values"
                for a, v in zip(result.axes, result.values, strict=True)
            ),
        ),
        ("poses", f"{d['poses']} ({d['balanced']} with a static balance)"),
        ("feasible poses", str(d["feasible"])),
        (f"feasible {result.measure_name}", f"{result.feasible_measure:.4g} {result.measure_unit}"),
        ("largest margin", "–" if d["max_margin"] is None else f"{d['max_margin']:.4g} N"),
        ("margin", "LP over the redundant inputs" if result.redundant else "of the balance"),
    ]
    if result.free:
        rows.append(
            ("free", ", ".join(f"{k} in [{a:g}, {b:g}] m" for k, (a, b) in result.free.items()))
        )
    table = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows)
    note = (
        f"The feasible poses ({data['count']} of {data['poses']}) as points at "
        f"{html.escape(data['point'])}, coloured by their margin (N, the bar top left), with "
        "the robot at its scenario's start."
    )
    if scene.dim == 3:
        note += " Drag to orbit, wheel to zoom, double-click to reset."
    parts = {
        "@@VERSION@@": html.escape(__version__),
        "@@TITLE@@": html.escape(f"servoctc workspace: {result.scenario}"),
        "@@CSS@@": template("report.css"),
        "@@NOTE@@": note,
        "@@SUMMARY@@": f"<table>{table}</table>",
        "@@VIEW_CONTROLS@@": view_controls(scene),
        "@@SCENE_JSON@@": text.replace("</", "<\\/"),
        "@@PLAYER_JS@@": player_js(scene),
    }
    return fill("workspace.html", parts)
