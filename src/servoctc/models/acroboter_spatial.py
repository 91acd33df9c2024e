r"""The spatial ACROBOTER: the robot of the paper's Fig. 1 in space, and its task.

The model is the built-in model file ``acroboter_spatial.toml`` (its header has the
conventions: points, frames, inputs, outputs) and the scenarios the built-in scenario
files ``spatial.toml`` (C2 quintic steps) and ``spatial_ramps.toml`` (the paper's ramps),
both with the gains ``spatial_gains.toml`` designed by ``servoctc tune``::

    ceiling z = 0   P1 = (x1, y1, 0)  climbing unit, F_Lx, F_Ly
                     |  F_1
                     o  P2            cable connector
                   / | \   F_2, F_3, F_4 to A1, A2, A3
                  ===O===             swinging unit (RigidBody3D: A1, A2, A3 and e3),
                                      fans F_T1..F_T3 tangential at T1..T3

17 natural coordinates, 6 rigid-body constraints, 11 DoF, 9 inputs: underactuated by 2
(the connector's swing in x and in y).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..model.library import load_builtin
from ..model.model import Model
from ..scenario.files import builtin_scenario
from ..scenario.scenario import Scenario
from ..solvers import StepSolver

__all__ = ["NAME", "build_model", "scenario"]

NAME = "acroboter_spatial"


def build_model(parameters: Mapping[str, float] | None = None) -> Model:
    """The model, with optional overrides of the file's ``[parameters]`` (``m_cu``,
    ``m_cc``, ``m_su``, ``g``)."""
    return load_builtin(NAME, parameters)


def scenario(
    *,
    ramps: bool = False,
    t_final: float | None = None,
    h: float | None = None,
    parameters: Mapping[str, float] | None = None,
    KP: Any = None,
    KD: Any = None,
    solver: StepSolver | None = None,
) -> Scenario:
    """The spatial task (``spatial.toml``, or ``spatial_ramps.toml`` with ``ramps=True``)
    with optional overrides (``None``: the file's)."""
    return builtin_scenario(
        "spatial_ramps" if ramps else "spatial",
        parameters=parameters,
        t_final=t_final,
        h=h,
        KP=KP,
        KD=KD,
        solver=solver,
    )
