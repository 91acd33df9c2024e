r"""Cart-pole with the cart position as the output: the pendulum is internal dynamics.

The model is the built-in file ``cart_pole.toml`` (``q = [xc, xb, zb]``, m)::

    rail z = 0  ====[cart]C=(xc, 0)====>  F
                         |  rod L = 0.5 m
                         o B = (xb, zb)  bob, 0.5 kg

The task ``xc = p(t)`` fixes the cart; the pendulum is left to its zero dynamics, a
pendulum on a moving (and, once the cart stops, fixed) pivot: hanging down it is
marginally stable and swings at ``omega = sqrt(g/L)`` without damping. The
controller integrates that zero dynamics with Backward Euler inside its desired
motion, which damps it numerically (amplitude factor ``1/sqrt(1 + (omega h)^2)`` per
step); the PD gains on the pendulum coordinates pull the desired pendulum towards the
measured one, so that the cart force accounts for the real swing. An upright
pendulum would make the zero dynamics unstable and the desired motion diverge.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..control.options import Baumgarte, NewtonOptions
from ..model.library import read_builtin
from ..scenario.scenario import Scenario
from ..trajectories import Reference, smoothstep

__all__ = ["reference", "scenario"]

#: the cart moves 0.5 m between t = 0.5 s and 2.0 s and then stands still
DX, T1, T2 = 0.5, 0.5, 2.0


def reference(dx: float = DX, t1: float = T1, t2: float = T2) -> Reference:
    """Rest-to-rest cart move by ``dx`` (m) with the C4 smoothstep."""
    return Reference({"x_cart": dx * smoothstep(t1, t2, order=4)})


def scenario(
    *,
    t_final: float = 6.0,
    h: float = 0.01,
    parameters: Mapping[str, float] | None = None,
    KP: Any = (100.0, 50.0, 50.0),
    KD: Any = (20.0, 10.0, 10.0),
    newton: NewtonOptions | None = None,
) -> Scenario:
    """The cart moving 0.5 m in 1.5 s and stopping; the pendulum keeps swinging."""
    mf = read_builtin("cart_pole", parameters)
    return Scenario(
        name="cart_pole",
        model=mf.model,
        reference=reference(),
        KP=KP,
        KD=KD,
        h=h,
        t_final=t_final,
        q0=mf.reference_pose,
        newton=NewtonOptions() if newton is None else newton,
        baumgarte=Baumgarte(),
        parameters=dict(mf.parameters),
        phases=(0.0, T1, T2),
        plot_hints={"trace_point": "B", "phase_times": [T1, T2], "ceiling_z": 0.0},
    )
