r"""Overhead crane with hoist: the benchmark of a differentially flat, higher-index task.

The model is the built-in file ``crane.toml`` (coordinates ``q = [xc, xL, zL]``, m)::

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

from ..control.options import Baumgarte, NewtonOptions
from ..model.library import read_builtin
from ..scenario.scenario import Scenario
from ..trajectories import Reference, smoothstep

__all__ = ["reference", "scenario"]

#: default move: the load travels 2 m and is lifted 0.5 m between t = 0.5 s and 4.5 s
DX, DZ, Z0, T1, T2 = 2.0, 0.5, -2.0, 0.5, 4.5

#: Newton tolerance of the scenario (the default is 1e-10): in this index-5 DAE a
#: residual error delta shows in the cart force as about delta / h^4, so the
#: scenario (and ``scenarios/crane.toml``) asks for 1e-12; at h = 0.01 s that costs
#: no more iterations (at most 2 per step)
NEWTON_TOL = 1e-12


def reference(
    dx: float = DX, dz: float = DZ, z0: float = Z0, t1: float = T1, t2: float = T2
) -> Reference:
    """Rest-to-rest load path: ``xL = dx s(t)``, ``zL = z0 + dz s(t)`` with the C4
    smoothstep ``s`` rising from 0 at ``t1`` to 1 at ``t2`` (m)."""
    s = smoothstep(t1, t2, order=4)
    return Reference({"x_load": dx * s, "z_load": z0 + dz * s})


def scenario(
    *,
    t_final: float = 6.0,
    h: float = 0.01,
    parameters: Mapping[str, float] | None = None,
    KP: Any = (0.0, 20.0, 20.0),
    KD: Any = (0.0, 10.0, 10.0),
    newton: NewtonOptions | None = None,
) -> Scenario:
    """The crane moving its load 2 m across and 0.5 m up in 4 s, from rest below the cart.

    The plant starts at the desired start (consistent: at rest, the load hanging); the
    PD gains act on the load coordinates only (the cart's desired motion is left to
    the internal dynamics). The servo error during the move is the Backward-Euler lag,
    first order in ``h``: about 12 mm in ``x_load`` at ``h = 0.01 s``, 6 mm at 0.005 s.
    ``newton`` defaults to ``NewtonOptions(tol=NEWTON_TOL)`` (1e-12, see
    :data:`NEWTON_TOL`). ``scenarios/crane.toml`` is this scenario as a file (a test
    checks that the two runs are equal).
    """
    mf = read_builtin("crane", parameters)
    qd0 = (0.0, 0.0, Z0)
    return Scenario(
        name="crane",
        model=mf.model,
        reference=reference(),
        KP=KP,
        KD=KD,
        h=h,
        t_final=t_final,
        q0=qd0,
        qd0=qd0,
        newton=NewtonOptions(tol=NEWTON_TOL) if newton is None else newton,
        baumgarte=Baumgarte(),
        parameters=dict(mf.parameters),
        phases=(0.0, T1, T2),
        plot_hints={"trace_point": "L", "phase_times": [T1, T2], "ceiling_z": 0.0},
    )
