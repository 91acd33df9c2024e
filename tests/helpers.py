"""Helpers shared by the test modules."""

from __future__ import annotations

import subprocess
import sys


def servoctc(*args, cwd=None, timeout=300) -> subprocess.CompletedProcess:
    """Run the command line in a fresh interpreter; text output captured."""
    return subprocess.run(
        [sys.executable, "-m", "servoctc", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
    )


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
