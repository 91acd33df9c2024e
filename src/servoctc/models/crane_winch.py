r"""Overhead crane with a winch: the index-5 flat benchmark of the servo-constraint literature.

The model is the built-in model file ``crane_winch.toml`` (``q = [xc, xL, zL, beta]``: m,
m, m, rad), the scenario the built-in scenario file of the same name::

    rail z = 0  ======[trolley + drum]C=(xc, 0)=====>  F
                          |  drum: radius r, inertia J, angle beta, torque tau
                          |  rope |C - L| = r beta
                          o L = (xL, zL)  load m_L

Flat inverse (derived here; the outputs are the load's coordinates ``p = (xL, zL)``).
Only the rope acts on the load, so the rope is parallel to ``a = (xL'', zL'' + g)`` and
its tension is ``T = m_L |a|``; the trolley is where that line meets the rail and the
rope length follows::

    xc   = xL - zL xL'' / (zL'' + g)
    beta = sqrt((xc - xL)^2 + zL^2) / r
    F    = m_c xc'' + m_L xL''                 (trolley: m_c xc'' = F - T (xc - xL)/L)
    tau  = J beta'' - r T                       (drum:    J beta'' = tau + r T)

``xc''`` needs ``p''''``: the servo-constraint DAE has index 5 and the reference must be
C4 (the scenario's degree-9 smoothstep). At rest ``tau = -r m_L g`` (-98.1 N m for the
scenario's 100 kg load on a 0.1 m drum) and ``F = 0``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from ..scenario.files import builtin_scenario, builtin_spec
from ..scenario.scenario import Scenario
from ..solvers import StepSolver
from ..trajectories import Reference, T, smoothstep

__all__ = ["PARAMETERS", "flat_inverse", "reference", "scenario", "static_torque"]

_SPEC = builtin_spec("crane_winch")
_X, _Z = _SPEC["trajectory"]["x_load"], _SPEC["trajectory"]["z_load"]

#: the scenario's parameters (crane_winch.toml): kg, kg, kg m^2, m, m/s^2
PARAMETERS: dict[str, float] = dict(_SPEC["model"]["parameters"])


def reference(
    dx: float = _X["rise"],
    dz: float = _Z["rise"],
    z0: float = _Z["start"],
    t1: float = _X["t1"],
    t2: float = _X["t2"],
) -> Reference:
    """Rest-to-rest load path ``xL = dx s(t)``, ``zL = z0 + dz s(t)`` with the C4 smoothstep
    (m); the defaults are the scenario's (1 m across, 1 m down in 6 s)."""
    s = smoothstep(t1, t2, order=4)
    return Reference({"x_load": dx * s, "z_load": z0 + dz * s})


def static_torque(parameters: Mapping[str, float] | None = None) -> float:
    """The drum torque that holds the load at rest, ``-r m_L g`` (N m)."""
    p = {**PARAMETERS, **(parameters or {})}
    return -p["r"] * p["m_load"] * p["g"]


def flat_inverse(
    ref: Reference | None = None, parameters: Mapping[str, float] | None = None
) -> ca.Function:
    """``crane_winch_flat: t -> (q, u)`` of the module docstring: ``q = [xc, xL, zL, beta]``,
    ``u = [F, tau]`` along the load path ``ref`` (default :func:`reference`), from the
    closed form with the reference's derivatives by algorithmic differentiation."""
    p = {**PARAMETERS, **(parameters or {})}
    ref = reference() if ref is None else ref
    xL, zL = ref.profiles["x_load"].expr, ref.profiles["z_load"].expr

    def d(e: ca.SX, k: int = 1) -> ca.SX:
        for _ in range(k):
            e = ca.jacobian(e, T)
        return e

    ax, az = d(xL, 2), d(zL, 2) + p["g"]
    tension = p["m_load"] * ca.sqrt(ax**2 + az**2)
    xc = xL - zL * ax / az
    beta = ca.sqrt((xc - xL) ** 2 + zL**2) / p["r"]
    F = p["m_cart"] * d(xc, 2) + p["m_load"] * ax
    tau = p["J"] * d(beta, 2) - p["r"] * tension
    return ca.Function(
        "crane_winch_flat",
        [T],
        [ca.vertcat(xc, xL, zL, beta), ca.vertcat(F, tau)],
        ["t"],
        ["q", "u"],
    )


def flat_inputs(t: Any, ref: Reference | None = None, **kw: Any) -> np.ndarray:
    """The flat inverse's inputs ``[F, tau]`` at the times ``t`` (rows)."""
    fn = flat_inverse(ref, **kw)
    return np.array([np.array(fn(float(ti))[1]).ravel() for ti in np.ravel(t)])


def scenario(
    *,
    t_final: float | None = None,
    h: float | None = None,
    parameters: Mapping[str, float] | None = None,
    KP: Any = None,
    KD: Any = None,
    solver: StepSolver | None = None,
) -> Scenario:
    """The load moving 1 m across and 1 m down in 6 s: the scenario file
    ``crane_winch.toml``, with optional overrides (``None``: the file's)."""
    return builtin_scenario(
        "crane_winch", parameters=parameters, t_final=t_final, h=h, KP=KP, KD=KD, solver=solver
    )
