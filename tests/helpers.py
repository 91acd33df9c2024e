"""Helpers shared by the test modules."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

#: the paper scenario file, the base of the tests' sweep files
PAPER_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper.toml"


def servoctc(*args, cwd=None, timeout=300) -> subprocess.CompletedProcess:
    """Run the command line in a fresh interpreter; text output captured."""
    return subprocess.run(
        [sys.executable, "-m", "servoctc", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
    )


def assert_import_refused(path: Path, message: str) -> None:
    """``from_mjcf(path)`` and ``servoctc model import`` refuse the MJCF file by name, in
    one line starting with ``message``; the command exits with 2 and writes nothing."""
    import pytest

    from servoctc.plants import MjcfImportError, from_mjcf

    with pytest.raises(MjcfImportError) as exc:
        from_mjcf(path)
    assert str(exc.value).startswith(f"MJCF import: {path.name}: {message}")
    assert "\n" not in str(exc.value)
    res = servoctc("model", "import", str(path), "--out", "x.toml", cwd=path.parent)
    assert res.returncode == 2 and len(res.stderr.splitlines()) == 1
    assert message in res.stderr and not (path.parent / "x.toml").exists()


def pendulum_model(mass: float = 1.5, length: float = 1.0):
    """The README's example: a bob on a rod from a fixed pivot, pushed horizontally; the
    task is its x position."""
    from servoctc import Model
    from servoctc.elements import Coordinate, LinearDrive, Point, PointMass, RigidDistance

    return Model(
        coordinates=("x", "z"),
        points=(Point("A", (0.0, 0.0)), Point("P", ("x", "z"))),
        bodies=(PointMass("bob", "P", mass),),
        constraints=(RigidDistance("A", "P", length),),
        actuators=(LinearDrive("x", name="F"),),
        outputs=(Coordinate("x"),),
    )


def browser_tools(root) -> tuple[dict, list[str]]:
    """Headless Chromium, playwright-core and node as the browser tests use them
    (``make test`` installs them: tests/browser/setup.sh): the environment for the
    driver scripts and the list of what is missing."""
    import os
    import shutil
    from pathlib import Path

    chromium = next(
        (
            c
            for c in (
                os.environ.get("SERVOCTC_CHROMIUM"),
                "/usr/bin/chromium",
                shutil.which("chromium"),
            )
            if c and Path(c).is_file() and os.access(c, os.X_OK)
        ),
        None,
    )
    driver = Path(
        os.environ.get(
            "SERVOCTC_PLAYWRIGHT_CORE", Path(root) / ".node/node_modules/playwright-core"
        )
    )
    found = {
        "Debian's chromium (/usr/bin/chromium)": chromium,
        "playwright-core in .node/ (npm)": driver if (driver / "package.json").is_file() else None,
        "node": shutil.which("node"),
    }
    missing = [what for what, path in found.items() if not path]
    env = {**os.environ, "PLAYWRIGHT_CORE": str(driver), "CHROMIUM": str(chromium)}
    return env, missing


def write_sweep(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    """A sweep file ``name`` in ``folder`` whose base is a copy of the paper scenario."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "paper.toml").write_text(PAPER_SCENARIO.read_text())
    path = folder / name
    path.write_text('base = "paper.toml"\n' + text)
    return path


def recorded_steps(case, rows):
    """Steps of a VM run of ``case`` (Python's step solver) repeated from their
    recorded warm starts: ``(desired_i, q_i, qdot_i, p_next, solution)`` per row."""
    from servoctc.control.controller import DesiredState

    res = case.replace(backend="vm").run()
    ctrl = case.replace(backend="vm").controller()
    out = []
    for i in rows:
        desired = DesiredState(res.qd[i], res.yd[i], res.u[i - 1], res.lam_d[i - 1])
        p_next = case.reference((i + 1) * case.h)
        sol = ctrl.step(desired, res.q[i], res.qdot[i], p_next)
        out.append((desired, res.q[i], res.qdot[i], p_next, sol))
    return ctrl, out
