r"""Fully actuated two-link arm in natural coordinates: the servo-constraint controller
is computed-torque control here.

The model is the built-in file ``two_link_arm.toml`` (``q = [x1, z1, x2, z2]``, m; the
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

from ..control.options import Baumgarte, NewtonOptions
from ..model.library import read_builtin
from ..scenario.scenario import Scenario
from ..trajectories import Reference, smoothstep

__all__ = ["reference", "scenario"]

#: the tip moves on a straight line from (0.8, -1.0) to (0.3, -0.4) between t = 0.5 and 2.5 s
START, END, T1, T2 = (0.8, -1.0), (0.3, -0.4), 0.5, 2.5


def reference(start=START, end=END, t1: float = T1, t2: float = T2) -> Reference:
    """Rest-to-rest straight tip path from ``start`` to ``end`` (m) with the C4 smoothstep."""
    s = smoothstep(t1, t2, order=4)
    return Reference(
        {
            "x_tip": start[0] + (end[0] - start[0]) * s,
            "z_tip": start[1] + (end[1] - start[1]) * s,
        }
    )


def scenario(
    *,
    t_final: float = 3.5,
    h: float = 0.01,
    parameters: Mapping[str, float] | None = None,
    KP: Any = 400.0,
    KD: Any = 40.0,
    newton: NewtonOptions | None = None,
) -> Scenario:
    """The tip moving 0.78 m up and in, in 2 s; the plant starts with the elbow 3 cm off
    (link2 turned about P1), at rest."""
    import numpy as np

    mf = read_builtin("two_link_arm", parameters)
    qd0 = mf.reference_pose
    L2 = mf.parameters["L2"]
    a = 0.03 / L2  # turn link2 by 3 cm at the tip
    q0 = qd0 + np.array([0.0, 0.0, L2 * (np.cos(a) - 1.0), L2 * np.sin(a)])
    return Scenario(
        name="two_link_arm",
        model=mf.model,
        reference=reference(),
        KP=KP,
        KD=KD,
        h=h,
        t_final=t_final,
        q0=q0,
        qd0=qd0,
        newton=NewtonOptions() if newton is None else newton,
        baumgarte=Baumgarte(),
        parameters=dict(mf.parameters),
        phases=(0.0, T1, T2),
        plot_hints={"trace_point": "P2", "phase_times": [T1, T2]},
    )
