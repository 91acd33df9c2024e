r"""Fully actuated two-link arm in natural coordinates: the servo-constraint controller
is computed-torque control here.

The model is the built-in model file ``two_link_arm.toml`` and the scenario the built-in
scenario file of the same name (:mod:`servoctc.scenario.library`; ``q = [x1, z1, x2, z2]``, m; the
shoulder ``O`` fixed at the origin, z up)::

        O
         \  link1 (L1 = 1 m)       F1 at P1, perpendicular to link1
          o P1                     F2 at P2, perpendicular to link2
           \___ link2 (L2 = 0.8 m)
               o P2  tip = the task (x_tip, z_tip)

Two degrees of freedom, two inputs, two outputs: the servo- and geometric
constraints fix the desired configuration ``q^d`` algebraically (inverse kinematics)
at every step, and the inputs are the inverse dynamics of that motion (with
Backward-Euler accelerations) plus the PD terms -- classic computed-torque control.
In joint angles ``theta`` the inputs act as the torques ``tau = B(theta) [F1, F2]``
with ``B = [[L1, L1 cos(theta2) + L2], [0, L2]]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..scenario.files import builtin_scenario, builtin_spec
from ..scenario.scenario import Scenario
from ..solvers import StepSolver
from ..trajectories import Reference, smoothstep

__all__ = ["reference", "scenario"]

_SPEC = builtin_spec("two_link_arm")  # the scenario file two_link_arm.toml: the one definition
_X, _Z = _SPEC["trajectory"]["x_tip"], _SPEC["trajectory"]["z_tip"]

#: the tip moves on a straight line from (0.8, -1.0) to (0.3, -0.4) between t = 0.5 and
#: 2.5 s (two_link_arm.toml)
START, END, T1, T2 = (_X["start"], _Z["start"]), (_X["end"], _Z["end"]), _X["t1"], _X["t2"]


def reference(start=START, end=END, t1: float = T1, t2: float = T2) -> Reference:
    """Rest-to-rest straight tip path from ``start`` to ``end`` (m) with the C4 smoothstep;
    the defaults are the scenario's."""
    s = smoothstep(t1, t2, order=4)
    return Reference(
        {
            "x_tip": start[0] + (end[0] - start[0]) * s,
            "z_tip": start[1] + (end[1] - start[1]) * s,
        }
    )


def scenario(
    *,
    t_final: float | None = None,
    h: float | None = None,
    parameters: Mapping[str, float] | None = None,
    KP: Any = None,
    KD: Any = None,
    solver: StepSolver | None = None,
) -> Scenario:
    """The tip moving 0.78 m up and in, in 2 s; the plant starts with the elbow 3 cm off
    (link2 turned about P1 by ``0.03/L2``), at rest: the scenario file
    ``two_link_arm.toml``, with optional overrides (``None``: the file's; the initial
    state is the file's, written for its parameters)."""
    return builtin_scenario(
        "two_link_arm", parameters=parameters, t_final=t_final, h=h, KP=KP, KD=KD, solver=solver
    )
