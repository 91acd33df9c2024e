"""The folders of ``servoctc plan`` and ``servoctc workspace``, written atomically
(:mod:`servoctc.output.atomic`): a failure leaves an earlier folder as it was.

A plan's folder::

    scenario.toml   the scenario with the plan as its [trajectory] (kind = "table"):
                    servoctc run DIR/scenario.toml runs it as it is
    plan.csv        the rows (PlanResult.to_pandas(), floats as %.17g)
    plan.png        the planned inputs and outputs against the smoothstep's
    plan.json       PlanResult.to_dict(), written last (it marks the folder)

A workspace's folder::

    workspace.csv   one row per pose: the grid's outputs, feasible, margin, the inputs
    slices.png      slices coloured by margin
    volume.png      the feasible poses and the feasible volume
    workspace.html  the feasible poses coloured by margin in the report's player, with the
                    robot at its start (given the scenario; servoctc.output.workspace_view)
    workspace.json  WorkspaceResult.to_dict(), written last
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .atomic import atomic_folder

if TYPE_CHECKING:
    from ..planning.plan import PlanResult
    from ..planning.workspace import WorkspaceResult

__all__ = ["PLAN_JSON", "WORKSPACE_JSON", "write_plan", "write_workspace"]

PLAN_JSON = "plan.json"
WORKSPACE_JSON = "workspace.json"


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=110)


def write_plan(
    result: PlanResult, scenario_toml: str, out: str | Path, *, figure: bool = True
) -> dict[str, Path]:
    """Write a plan's folder (module docstring); the paths written."""
    out = Path(out)
    with atomic_folder(out, marker=PLAN_JSON) as tmp:
        (tmp / "scenario.toml").write_text(scenario_toml, encoding="utf-8")
        result.to_pandas().to_csv(tmp / "plan.csv", index=False, float_format="%.17g")
        if figure:
            from .plotting_planning import plan_figure

            _save(plan_figure(result), tmp / "plan.png")
        (tmp / PLAN_JSON).write_text(json.dumps(result.to_dict(), indent=2) + "\n")
    paths = {"scenario": out / "scenario.toml", "csv": out / "plan.csv", "json": out / PLAN_JSON}
    if figure:
        paths["figure"] = out / "plan.png"
    return paths


def write_workspace(
    result: WorkspaceResult, out: str | Path, *, figures: bool = True, scenario: Any = None
) -> dict[str, Path]:
    """Write a workspace's folder (module docstring); the paths written. ``scenario``
    (the workspace's): also ``workspace.html`` (with the figures, where the result has
    points)."""
    out = Path(out)
    with atomic_folder(out, marker=WORKSPACE_JSON) as tmp:
        result.to_pandas().to_csv(tmp / "workspace.csv", index=False, float_format="%.17g")
        if figures:
            from .plotting_planning import workspace_slices, workspace_volume

            _save(workspace_slices(result), tmp / "slices.png")
            _save(workspace_volume(result), tmp / "volume.png")
        view = figures and scenario is not None and result.points is not None
        if view:
            from .workspace_view import WORKSPACE_HTML, workspace_html

            (tmp / WORKSPACE_HTML).write_text(workspace_html(result, scenario), encoding="utf-8")
        (tmp / WORKSPACE_JSON).write_text(json.dumps(result.to_dict(), indent=2) + "\n")
    paths = {"csv": out / "workspace.csv", "json": out / WORKSPACE_JSON}
    if figures:
        paths.update(slices=out / "slices.png", volume=out / "volume.png")
    if view:
        paths["html"] = out / "workspace.html"
    return paths
