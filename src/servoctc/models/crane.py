r"""Overhead crane with hoist: the benchmark of a differentially flat, higher-index task.

The model is the built-in model file ``crane.toml`` and the scenario the built-in
scenario file of the same name (:mod:`servoctc.scenario.library`; coordinates
``q = [xc, xL, zL]``, m)::

    rail z = 0  ======[cart]C=(xc, 0)=====>  F (cart force)
                           \
                            \  cable, tension T, variable length
                             o L = (xL, zL)   load

The task is the load's path ``(xL, zL) = p(t)``. Only the cable acts on the load,
so the cable is parallel to ``r''_L - g_vec`` and ``T = m_L |r''_L - g_vec|``; the cart
sits where that line meets the rail, ``xc = xL - zL xL''/(zL'' + g)``, and
``F = m_c xc'' + m_L xL''``. The inputs thus depend on the load path's derivatives
up to the 4th: the servo-constraint DAE has index 5 (the structural matrix of
:mod:`servoctc.model.structure` is singular, the cart force does not reach the load's
acceleration directly) and the reference must be at least C4 -- the scenario uses
the degree-9 smoothstep, ``trajectories.smoothstep(t1, t2, order=4)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..scenario.files import builtin_scenario, builtin_spec
from ..scenario.scenario import Scenario
from ..solvers import StepSolver
from ..trajectories import Reference, smoothstep

__all__ = ["reference", "scenario"]

_SPEC = builtin_spec("crane")  # the scenario file crane.toml: the one definition
_X, _Z = _SPEC["trajectory"]["x_load"], _SPEC["trajectory"]["z_load"]

#: default move (crane.toml): the load travels 2 m and is lifted 0.5 m between t = 0.5 s
#: and 4.5 s
DX, DZ, Z0, T1, T2 = _X["rise"], _Z["rise"], _Z["start"], _X["t1"], _X["t2"]

#: Newton tolerance of the scenario (the default is 1e-10): in this index-5 DAE a
#: residual error delta shows in the cart force as about delta / h^4, so the
#: scenario (``crane.toml``) asks for 1e-12; at h = 0.01 s that costs no more
#: iterations (at most 2 per step)
NEWTON_TOL = _SPEC["newton"]["tol"]


def reference(
    dx: float = DX, dz: float = DZ, z0: float = Z0, t1: float = T1, t2: float = T2
) -> Reference:
    """Rest-to-rest load path: ``xL = dx s(t)``, ``zL = z0 + dz s(t)`` with the C4
    smoothstep ``s`` rising from 0 at ``t1`` to 1 at ``t2`` (m); the defaults are the
    scenario's."""
    s = smoothstep(t1, t2, order=4)
    return Reference({"x_load": dx * s, "z_load": z0 + dz * s})


def scenario(
    *,
    t_final: float | None = None,
    h: float | None = None,
    parameters: Mapping[str, float] | None = None,
    KP: Any = None,
    KD: Any = None,
    solver: StepSolver | None = None,
) -> Scenario:
    """The crane moving its load 2 m across and 0.5 m up in 4 s, from rest below the cart:
    the scenario file ``crane.toml``, with optional overrides (``None``: the file's).

    The plant starts at the desired start (consistent: at rest, the load hanging); the
    PD gains act on the load coordinates only (the cart's desired motion is left to
    the internal dynamics). The servo error during the move is the Backward-Euler lag,
    first order in ``h``: about 12 mm in ``x_load`` at ``h = 0.01 s``, 6 mm at 0.005 s.
    The file's Newton tolerance is :data:`NEWTON_TOL` (1e-12).
    """
    return builtin_scenario(
        "crane", parameters=parameters, t_final=t_final, h=h, KP=KP, KD=KD, solver=solver
    )
