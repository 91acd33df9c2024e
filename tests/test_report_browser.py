"""The HTML report in a real browser: headless Chromium driven by playwright-core.

The page must load with no console errors and no network request, pressing Play must
advance the time display and change the canvas, Pause must stop it, the slider must
reach the end and the speed setting must speed it up. The spatial report's player must
also orbit when the drawing is dragged (the view's angles and the pixels change, the time
does not), zoom on the wheel, show the top view on its button and reset on a double-click;
its projection is checked against :class:`servoctc.output.animation.View`. Screenshots are kept in
``out/test-artifacts/``. ``make test`` installs Debian's chromium and playwright-core
(``tests/browser/setup.sh``); where that was not possible the test is skipped and says
why.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tests" / "browser" / "player_check.cjs"
ARTIFACTS = ROOT / "out" / "test-artifacts"


def _chromium() -> str | None:
    for cand in (
        os.environ.get("SERVOCTC_CHROMIUM"),
        "/usr/bin/chromium",
        shutil.which("chromium"),
    ):
        if cand and Path(cand).is_file() and os.access(cand, os.X_OK):
            return cand
    return None


def _playwright_core() -> Path | None:
    cand = Path(
        os.environ.get("SERVOCTC_PLAYWRIGHT_CORE", ROOT / ".node/node_modules/playwright-core")
    )
    return cand if (cand / "package.json").is_file() else None


def _seconds(text: str) -> float:
    m = re.fullmatch(r"t = (-?\d+\.\d+) s", text.strip())
    assert m, f"time display {text!r} is not 't = <seconds> s'"
    return float(m.group(1))


def _tools() -> tuple[str, Path, str]:
    """Chromium, playwright-core and node, or skip saying what is missing."""
    chromium, driver, node = _chromium(), _playwright_core(), shutil.which("node")
    missing = [
        what
        for what, found in (
            ("Debian's chromium (/usr/bin/chromium)", chromium),
            ("playwright-core in .node/ (npm)", driver),
            ("node", node),
        )
        if not found
    ]
    if missing:
        pytest.skip(
            "browser test not run: missing "
            + ", ".join(missing)
            + "; `make test` installs them (tests/browser/setup.sh, needs root or sudo for apt-get)"
        )
    return chromium, driver, node


def _drive(report: Path, name: str, cwd: Path, *mode: str) -> dict:
    """Run the driver on ``report``; its observations, also kept as ``NAME.json`` beside
    the screenshots ``NAME*.png`` in out/test-artifacts/."""
    chromium, driver, node = _tools()
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTIFACTS / f"{name}.png"
    for old in ARTIFACTS.glob(f"{name}*.png"):
        old.unlink()
    env = {**os.environ, "PLAYWRIGHT_CORE": str(driver), "CHROMIUM": chromium}
    p = subprocess.run(
        [node, str(SCRIPT), str(report), str(shot), *mode],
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


def _check_playback(obs: dict, t_end: float, shot: str) -> None:
    """Play, pause, the slider and 2x, as observed by the driver."""
    assert obs["button_after_play"] == "Pause"
    # about 1.2 s of real time played at 1x (less if the machine is slow, never none)
    assert 0.2 <= _seconds(obs["time_playing"]) < 6.0
    assert obs["pixels_changed"] > 500, "the drawing did not move while playing"
    assert obs["button_after_pause"] == "Play" and obs["time_paused_stays"]
    assert _seconds(obs["time_at_end"]) == t_end
    # played at 2x from t = 0 for fast_wall_s of real time (0.5 s + the clicks): at 1x the
    # display could not pass fast_wall_s, at 2x it cannot pass 2 fast_wall_s; paused
    # before the end
    assert obs["speed_value"] == "2"
    assert obs["button_after_fast_play"] == "Pause" and obs["button_after_fast_pause"] == "Play"
    assert 1.2 * obs["fast_wall_s"] < _seconds(obs["time_fast"]) <= 2.0 * obs["fast_wall_s"] + 0.05
    for name in (f"{shot}.png", f"{shot}-before.png", f"{shot}-player.png"):
        data = (ARTIFACTS / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name


@pytest.mark.slow
def test_report_player_in_headless_chromium(tmp_path):
    _tools()
    from servoctc.cases.acroboter_planar import paper_scenario
    from servoctc.output.io import load_run, write_run
    from servoctc.output.report import write_report

    write_run(paper_scenario().run(), tmp_path / "run", figure=False)
    info = write_report(load_run(tmp_path / "run"), tmp_path / "report.html")
    obs = _drive(info.path, "report-player", tmp_path)

    assert obs["console_errors"] == [] and obs["page_errors"] == []
    assert obs["requests"] == []  # offline: the page asked for nothing but itself
    assert obs["frames"] == 601 and obs["svg_figures"] == 3
    assert _seconds(obs["time_before"]) == 0.0
    assert obs["button_after_play"] == "Pause"
    # about 1.2 s of real time played at 1x (less if the machine is slow, never none)
    assert 0.2 <= _seconds(obs["time_playing"]) < 6.0
    assert obs["pixels_changed"] > 500, "the drawing did not move while playing"
    assert obs["button_after_pause"] == "Play" and obs["time_paused_stays"]
    assert _seconds(obs["time_at_end"]) == 6.0
    # played at 2x from t = 0 for fast_wall_s of real time (0.5 s + the clicks): at 1x the
    # display could not pass fast_wall_s, at 2x it cannot pass 2 fast_wall_s; paused
    # before the end
    assert obs["speed_value"] == "2"
    assert obs["button_after_fast_play"] == "Pause" and obs["button_after_fast_pause"] == "Play"
    assert 1.2 * obs["fast_wall_s"] < _seconds(obs["time_fast"]) <= 2.0 * obs["fast_wall_s"] + 0.05
    for name in ("report-player.png", "report-player-before.png", "report-player-player.png"):
        data = (ARTIFACTS / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name
    assert obs["dim"] == 2


@pytest.mark.slow
def test_spatial_report_player_orbits_zooms_and_plays(tmp_path):
    _tools()
    import numpy as np

    from servoctc.output.animation import VIEWS, View
    from servoctc.output.io import load_run, write_run
    from servoctc.output.report import write_report
    from servoctc.scenario.files import load_scenario, scenario_to_toml

    case = load_scenario(ROOT / "scenarios" / "spatial.toml")
    run = tmp_path / "run"
    write_run(
        case.replace(backend="vm").run(), run, figure=False, scenario_toml=scenario_to_toml(case)
    )
    info = write_report(load_run(run), tmp_path / "report.html")
    obs = _drive(info.path, "report-player-spatial", tmp_path, "spatial")

    assert obs["console_errors"] == [] and obs["page_errors"] == []
    assert obs["requests"] == []  # offline
    assert obs["dim"] == 3 and obs["frames"] == 801 and obs["svg_figures"] == 3
    iso = VIEWS["iso"]
    assert obs["view_start"] == {"azim": iso.azim, "elev": iso.elev, "zoom": 1}
    assert obs["view_text_start"] == "iso view, azim -60°, elev 30°, zoom 1.00x"
    # dragging 120 px right and 60 px down turns the view by 0.4 degree per canvas pixel:
    # azimuth down, elevation up; the time shown stays
    k = 0.4 * obs["canvas_px_per_css_px"]
    dragged = obs["view_dragged"]
    assert dragged["azim"] == pytest.approx(iso.azim - k * 120, abs=1e-9)
    assert dragged["elev"] == pytest.approx(iso.elev + k * 60, abs=1e-9)
    assert dragged["zoom"] == 1 and obs["pixels_changed_drag"] > 2000
    assert obs["time_after_drag"] == obs["orbit_time"] == "t = 3.50 s"
    assert "iso" not in obs["view_text_dragged"]
    # the player's projection is View's: the same basis, right -> +x pixels, up -> -y pixels
    np.testing.assert_allclose(
        obs["basis_dragged"], View(dragged["azim"], dragged["elev"]).basis(), atol=1e-12
    )
    (rx, ry), (ux, uy), (tx, ty) = obs["proj_steps"]
    assert rx > 50 and uy == pytest.approx(-rx) and abs(ry) + abs(ux) + abs(tx) + abs(ty) < 1e-9
    # the wheel zooms in (400 px up: exp(0.6)) and redraws
    assert obs["view_zoomed"]["zoom"] == pytest.approx(np.exp(0.6), rel=1e-9)
    assert obs["pixels_changed_zoom"] > 2000
    # the top view's button: the top view at zoom 1, exactly (x right, y up)
    assert obs["view_top"] == {"azim": -90, "elev": 90, "zoom": 1}
    assert obs["view_text_top"] == "top view, azim -90°, elev 90°, zoom 1.00x"
    np.testing.assert_array_equal(obs["basis_top"], VIEWS["top"].basis())
    # the keyboard from the top view: right arrow -5 degrees azimuth, down arrow +5
    # degrees elevation (kept at 90), "-" zooms out by 1.25
    assert obs["view_keys"] == {"azim": -95, "elev": 90, "zoom": pytest.approx(0.8)}
    # double-click: back to the first view; still at the same time
    assert obs["view_reset"] == obs["view_start"]
    assert obs["time_after_orbit"] == "t = 3.50 s"
    # and the player plays as the planar one
    assert _seconds(obs["time_before"]) == 0.0
    _check_playback(obs, 8.0, "report-player-spatial")
    for name in ("report-player-spatial-dragged.png", "report-player-spatial-top.png"):
        assert (ARTIFACTS / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def _drive_joints(report: Path, name: str, cwd: Path) -> dict:
    """Run tests/browser/joint_check.cjs on ``report`` (screenshot ``NAME.png`` and the
    observations ``NAME.json`` in out/test-artifacts/)."""
    chromium, driver, node = _tools()
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTIFACTS / f"{name}.png"
    env = {**os.environ, "PLAYWRIGHT_CORE": str(driver), "CHROMIUM": chromium}
    p = subprocess.run(
        [node, str(ROOT / "tests" / "browser" / "joint_check.cjs"), str(report), str(shot)],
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
def test_report_player_draws_the_joints(tmp_path):
    """dm_control's acrobot, imported, run open loop by MuJoCo: the player draws the
    shoulder (passive, white) and the elbow (driven: the torque's orange) at their points,
    the vector between them on the canvas along the arm's (equal scales, z up)."""
    _tools()
    pytest.importorskip("mujoco")
    dm_control = pytest.importorskip("dm_control")
    import numpy as np

    from servoctc.output.report import write_report
    from servoctc.output.scene import JOINT_STYLES
    from tests.joint_runs import mujoco_run

    xml = Path(dm_control.__file__).parent / "suite" / "acrobot.xml"
    res, _ = mujoco_run(xml, qpos0=np.array([0.5, 0.8]), t_final=1.0)
    info = write_report(res, tmp_path / "report.html")
    obs = _drive_joints(info.path, "report-player-joints", tmp_path)

    assert obs["console_errors"] == [] and obs["page_errors"] == [] and obs["requests"] == []
    assert [(j["name"], j["torque"], j["spring"]) for j in obs["joints"]] == [
        ("upper_arm", None, "damper"),
        ("lower_arm", "elbow", "damper"),
    ]
    orange = [int(JOINT_STYLES["torque"]["fill"][k : k + 2], 16) for k in (1, 3, 5)]
    for seen, row in ((obs["first"], 0), (obs["last"], -1)):
        assert seen["colors"] == [[255, 255, 255], orange]
        (xs, ys), (xe, ye) = seen["pixels"]
        dx, dz = res.points["lower_arm"][row] - res.points["upper_arm"][row]
        # the canvas' y grows downwards; the scene holds positions to 1e-5 m
        assert np.arctan2(-(ye - ys), xe - xs) == pytest.approx(np.arctan2(dz, dx), abs=1e-4)
        assert np.hypot(xe - xs, ye - ys) > 50
    assert obs["first"]["pixels"][1] != obs["last"]["pixels"][1]  # the elbow moved
    assert "joint driven by a torque" in obs["legend"] and "joint damper" in obs["legend"]
