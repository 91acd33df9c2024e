r"""Cart-pole with the cart position as the output: the pendulum is internal dynamics.

The model is the built-in model file ``cart_pole.toml`` and the scenario the built-in
scenario file of the same name (:mod:`servoctc.scenario.library`; ``q = [xc, xb, zb]``, m)::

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

from ..scenario.files import builtin_scenario, builtin_spec
from ..scenario.scenario import Scenario
from ..solvers import StepSolver
from ..trajectories import Reference, smoothstep

__all__ = ["reference", "scenario"]

_X = builtin_spec("cart_pole")["trajectory"]["x_cart"]  # cart_pole.toml: the one definition

#: the cart moves 0.5 m between t = 0.5 s and 2.0 s and then stands still (cart_pole.toml)
DX, T1, T2 = _X["rise"], _X["t1"], _X["t2"]


def reference(dx: float = DX, t1: float = T1, t2: float = T2) -> Reference:
    """Rest-to-rest cart move by ``dx`` (m) with the C4 smoothstep; the defaults are the
    scenario's."""
    return Reference({"x_cart": dx * smoothstep(t1, t2, order=4)})


def scenario(
    *,
    t_final: float | None = None,
    h: float | None = None,
    parameters: Mapping[str, float] | None = None,
    KP: Any = None,
    KD: Any = None,
    solver: StepSolver | None = None,
) -> Scenario:
    """The cart moving 0.5 m in 1.5 s and stopping; the pendulum keeps swinging: the
    scenario file ``cart_pole.toml``, with optional overrides (``None``: the file's)."""
    return builtin_scenario(
        "cart_pole", parameters=parameters, t_final=t_final, h=h, KP=KP, KD=KD, solver=solver
    )
