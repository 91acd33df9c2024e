"""The pieces that servoctc's self-contained HTML pages share (the report,
:mod:`servoctc.output.report`, and the workspace view, :mod:`servoctc.output.workspace_view`):
the packaged templates, the player's script and the 3D view's controls for a scene, and the
filling of a template's ``@@KEY@@`` placeholders."""

from __future__ import annotations

from importlib import resources
from typing import TYPE_CHECKING

from .scene import joint_blocks

if TYPE_CHECKING:
    from .scene import Scene

__all__ = ["fill", "player_js", "template", "view_controls"]

#: the named views of a spatial scene's player (filled by player.js)
VIEW_CONTROLS_3D = (
    '\n<div id="views" class="controls" aria-label="view">view'
    '\n<span id="view" class="time"></span>\n</div>'
)


def template(name: str) -> str:
    """The packaged file ``templates/<name>`` (HTML, CSS or the player's script)."""
    path = resources.files("servoctc.output").joinpath("templates", name)
    return path.read_text(encoding="utf-8")


def player_js(scene: Scene) -> str:
    """The player's script for ``scene`` (its joint code only where the scene has joints)."""
    return joint_blocks(template("player.js"), bool(scene.joints))


def view_controls(scene: Scene) -> str:
    """The named views' controls of a spatial scene; nothing for a planar one."""
    return VIEW_CONTROLS_3D if scene.dim == 3 else ""


def fill(name: str, parts: dict[str, str]) -> str:
    """The template ``name`` with each placeholder of ``parts`` replaced, in their order."""
    text = template(name)
    for key, value in parts.items():
        text = text.replace(key, value)
    return text
