"""The HTML report in a real browser: headless Chromium driven by playwright-core.

The page must load with no console errors and no network request, pressing Play must
advance the time display and change the canvas, Pause must stop it, the slider must
reach the end and the speed setting must speed it up. Screenshots are kept in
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


@pytest.mark.slow
def test_report_player_in_headless_chromium(tmp_path):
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
    from servoctc.models.acroboter_planar import paper_scenario
    from servoctc.output.io import load_run, write_run
    from servoctc.output.report import write_report

    write_run(paper_scenario().run(), tmp_path / "run", figure=False)
    info = write_report(load_run(tmp_path / "run"), tmp_path / "report.html")
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTIFACTS / "report-player.png"
    for old in ARTIFACTS.glob("report-player*.png"):
        old.unlink()
    env = {**os.environ, "PLAYWRIGHT_CORE": str(driver), "CHROMIUM": chromium}
    p = subprocess.run(
        [node, str(SCRIPT), str(info.path), str(shot)],
        capture_output=True,
        text=True,
        timeout=180,
        env=env,
        cwd=tmp_path,
    )
    assert p.returncode == 0, f"driver failed:\n{p.stderr}"
    obs = json.loads(p.stdout.strip().splitlines()[-1])
    (ARTIFACTS / "report-player.json").write_text(json.dumps(obs, indent=2) + "\n")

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
