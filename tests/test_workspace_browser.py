"""``workspace.html`` (servoctc workspace's feasible poses in the report's player) in a real
browser: headless Chromium driven by playwright-core, as tests/test_report_browser.py.

The page must load with no console error and no network request; most feasible poses'
pixels (at the player's projection of their point) must have their own margin colour,
also after the spatial view is orbited by a drag (which must change the drawing).
Screenshots are kept in ``out/test-artifacts/``; where Chromium, playwright-core or node
is missing the test is skipped and says why (``make test`` installs them).
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from servoctc.cli import main
from tests.test_report_browser import ARTIFACTS, ROOT, _tools

SCRIPT = ROOT / "tests" / "browser" / "workspace_check.cjs"


def _drive(page: Path, name: str, cwd: Path) -> dict:
    chromium, driver, node = _tools()
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PLAYWRIGHT_CORE": str(driver), "CHROMIUM": chromium}
    p = subprocess.run(
        [node, str(SCRIPT), str(page), str(ARTIFACTS / f"{name}.png")],
        capture_output=True,
        text=True,
        timeout=180,
        env=env,
        cwd=cwd,
    )
    assert p.returncode == 0, f"driver failed:\n{p.stderr}"
    obs = json.loads(p.stdout.strip().splitlines()[-1])
    (ARTIFACTS / f"{name}.json").write_text(json.dumps(obs, indent=2) + "\n")
    return obs


@pytest.mark.slow
def test_the_workspace_view_draws_the_feasible_poses_by_margin(tmp_path):
    _tools()
    out = tmp_path / "ws"
    args = [
        "workspace",
        str(ROOT / "scenarios" / "spatial.toml"),
        "--out",
        str(out),
        "-q",
        "--grid",
        "x_SU=-1:1:9",
        "--grid",
        "y_SU=-1:1:9",
        "--grid",
        "z_SU=-2.2:-0.9:4",
        "--t-min",
        "5",
        "--max-abs",
        "F_T1=40",
        "--max-abs",
        "F_T2=40",
        "--max-abs",
        "F_T3=40",
    ]
    assert main(args) == 0
    js = json.loads((out / "workspace.json").read_text())
    obs = _drive(out / "workspace.html", "workspace-view", tmp_path)
    assert obs["console_errors"] == [] and obs["page_errors"] == []
    assert obs["requests"] == []  # offline
    assert obs["dim"] == 3 and obs["count"] == js["feasible"] > 0
    assert obs["margin_max"] == pytest.approx(js["max_margin"], abs=1e-9)
    # points drawn far to near at 2.5 px: most show their own colour (the nearer ones and
    # the robot cover some)
    assert obs["on_colour"] > 0.8
    assert obs["pixels_changed_orbit"] > 2000 and obs["on_colour_orbit"] > 0.8
    assert obs["view_orbit"]["azim"] != -60
    for name in ("workspace-view.png", "workspace-view-orbit.png"):
        data = (ARTIFACTS / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name
