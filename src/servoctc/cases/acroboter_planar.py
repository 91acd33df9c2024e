r"""The planar ACROBOTER of Zelei & Stepan (paper Sec. 4, Fig. 1 right) and the paper's case.

Both are defined once, as files: the model is the built-in model file
``acroboter_planar.toml`` (:mod:`servoctc.model.library.acroboter_planar`:
:class:`AcroboterParameters`, :func:`build_model` and the sketch of the robot), the
paper's scenario the built-in scenario file ``paper.toml``
(:mod:`servoctc.scenario.library`). This module re-exports the model's names and reads
the scenario: :func:`paper_scenario`, :func:`paper_reference` and the paper's gains and
states ``PAPER_*``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from ..control.options import Baumgarte
from ..model.library.acroboter_planar import (
    COORDINATES,
    INERTIAL_PARAMETERS,
    INPUTS,
    OUTPUTS,
    AcroboterParameters,
    build_model,
)
from ..scenario.files import builtin_scenario, paper_spec
from ..scenario.registry import step_profile
from ..scenario.scenario import Scenario
from ..solvers import StepSolver
from ..trajectories import Profile, Reference, ramp

__all__ = [
    "COORDINATES",
    "INERTIAL_PARAMETERS",
    "INPUTS",
    "OUTPUTS",
    "PAPER_KD",
    "PAPER_KP",
    "PAPER_Q0",
    "PAPER_QD0",
    "AcroboterParameters",
    "build_model",
    "paper_reference",
    "paper_scenario",
]

_PAPER = paper_spec()


def _in_coordinates(table: Mapping[str, float]) -> tuple[float, ...]:
    return tuple(float(table[c]) for c in COORDINATES)


#: the paper's experimentally tuned gains (diagonals) and its desired start (``paper.toml``)
PAPER_KP = _in_coordinates(_PAPER["gains"]["KP"])
PAPER_KD = _in_coordinates(_PAPER["gains"]["KD"])
PAPER_QD0 = _in_coordinates(_PAPER["initial_state"]["qd0"])
#: actual start: the whole robot 3 cm below the desired start, at rest
PAPER_Q0 = _in_coordinates(_PAPER["initial_state"]["q0"])


def paper_reference(shape: Callable[[float, float], Profile] = ramp) -> Reference:
    """``p(t)`` of eq. (13) as ``paper.toml`` writes it: x_CU = 0.4 w(3,4),
    h_CC = 0.8 - 0.2 w(2,4), x_SU = 0.2 w(2,4), z_SU = -1.5 + 0.4 w(2,4), and level SU (0).

    ``w(t1, t2)`` is the paper's ramp by default (the scenario's reference, bit for bit);
    any transition from 0 to 1 on ``[t1, t2]`` may replace it, e.g.
    :func:`~servoctc.trajectories.quintic`."""
    profiles: dict[str, Any] = {}
    for out, entry in _PAPER["trajectory"].items():
        if isinstance(entry, Mapping):  # the file's ramps
            w = shape(entry["t1"], entry["t2"])
            profiles[out] = step_profile(entry["start"], entry["rise"], w)
        else:
            profiles[out] = entry
    return Reference(profiles)


def paper_scenario(
    *,
    t_final: float | None = None,
    h: float | None = None,
    solver: StepSolver | None = None,
    baumgarte: Baumgarte | None = None,
    params: AcroboterParameters | None = None,
    KP: Any = None,
    KD: Any = None,
    q0: Any = None,
    qd0: Any = None,
) -> Scenario:
    """The paper's simulation case (Sec. 4, Fig. 3): the scenario file ``paper.toml``,
    with optional overrides (``None``: the file's).

    The file's values: the paper's gains ``K_P = diag(150, 0, 10, 1, 3, 1, 3)``,
    ``K_D = diag(1000, 0.5, 10, 15, 20, 15, 20)``, Baumgarte ``alpha = 40``,
    ``beta = 60``, ``h = 0.01 s``, ``t_final = 6 s``, desired start
    ``q^d_0 = [0, 0, -0.7, -0.2, -1.5, 0.2, -1.5]``, ``y^d_0 = 0``, and the
    actual start 3 cm below it (``z2 = -0.73``, ``z3 = z4 = -1.53``) at rest.
    """
    return builtin_scenario(
        "paper",
        parameters=None if params is None else params.to_dict(),
        t_final=t_final,
        h=h,
        solver=solver,
        baumgarte=baumgarte,
        KP=KP,
        KD=KD,
        q0=q0,
        qd0=qd0,
    )
