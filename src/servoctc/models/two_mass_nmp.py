r"""The two-mass oscillator with an output beyond the second mass: a non-minimum-phase task
with a closed-form zero dynamics (the non-collocated feedforward literature)::

      x1                  x2             y = x1 + alpha (x2 - x1)
  F->[m1]--/\/\/--[=]--[m2] - - - - - - x
          k, d, rest length L0

``q = [x1, x2]`` (m), no gravity. With the spring deflection ``e = x2 - x1 - L0`` and
``y`` held fixed, ``x2'' = (1 - alpha) e''`` and the second mass's equation
``m2 x2'' = -k e - d e'`` leave the zero dynamics ::

    m2 (1 - alpha) e'' + d e' + k e = 0
    s = (-d +- sqrt(d^2 - 4 m2 (1 - alpha) k)) / (2 m2 (1 - alpha))

* ``alpha < 1`` (the output between the masses or at the first): minimum phase (``d > 0``)
  or marginal (``d = 0``, ``s = +-i sqrt(k / (m2 (1 - alpha)))``);
* ``alpha = 1`` (the output at the second mass): flat with relative degree 4 if
  ``d = 0``; with damping the force reaches ``y'''`` through the damper (relative degree
  3) and ``d e' + k e = 0`` is left, ``s = -k/d``;
* ``alpha > 1`` (beyond it): one real eigenvalue ``s > 0``, non-minimum phase.

The built-in model file ``two_mass_nmp.toml`` is ``alpha = 1.5`` with ``m1 = m2 = 1 kg``,
``k = 1 N/m``, ``d = 0.1 N s/m``: ``s = 0.1 +- sqrt(2.01)``, i.e. ``1.5177`` and
``-1.3177`` 1/s.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..model.file import model_from_dict
from ..model.model import Model
from ..scenario.files import builtin_scenario
from ..scenario.scenario import Scenario
from ..solvers import StepSolver

__all__ = ["scenario", "two_mass_model", "zero_dynamics_closed_form"]


def two_mass_model(
    alpha: float = 1.5,
    m1: float = 1.0,
    m2: float = 1.0,
    k: float = 1.0,
    d: float = 0.1,
    rest_length: float = 1.0,
) -> Model:
    """The model of the module docstring for the output ``y = x1 + alpha (x2 - x1)``, from
    the layout of ``two_mass_nmp.toml`` (the defaults give the same model)."""
    data: dict[str, Any] = {
        "model": {"name": "two_mass_nmp", "coordinates": ["x1", "x2"]},
        "parameters": {"m1": m1, "m2": m2, "k": k, "d": d, "L0": rest_length},
        "gravity": {"g": 0.0},
        "points": {"P1": ["x1", 0.0], "P2": ["x2", 0.0]},
        "point_masses": {
            "mass1": {"point": "P1", "mass": "m1"},
            "mass2": {"point": "P2", "mass": "m2"},
        },
        "forces": {
            "spring": {
                "type": "spring_damper",
                "a": "P1",
                "b": "P2",
                "stiffness": "k",
                "rest_length": "L0",
                "damping": "d",
            }
        },
        "actuators": {"F": {"type": "linear_drive", "coordinate": "x1"}},
        "outputs": {"y": {"type": "linear", "terms": {"x1": 1.0 - alpha, "x2": alpha}}},
    }
    return model_from_dict(data)


def zero_dynamics_closed_form(
    alpha: float = 1.5, m2: float = 1.0, k: float = 1.0, d: float = 0.1
) -> np.ndarray:
    """The zero-dynamics eigenvalues ``s`` of the module docstring (1/s, sorted by real
    part). For ``alpha = 1`` the equation is first order, ``d e' + k e = 0``: ``s = -k/d``,
    and none without damping (flat)."""
    a = m2 * (1.0 - alpha)
    if a == 0:
        return np.array([-k / d], dtype=complex) if d else np.zeros(0, dtype=complex)
    roots = np.roots([a, d, k]).astype(complex)
    return np.array(sorted(roots, key=lambda z: (z.real, z.imag)))


def scenario(
    *,
    t_final: float | None = None,
    h: float | None = None,
    parameters: Mapping[str, float] | None = None,
    KP: Any = None,
    KD: Any = None,
    solver: StepSolver | None = None,
) -> Scenario:
    """The output point moving 0.5 m in 4 s: the scenario file ``two_mass_nmp.toml``."""
    return builtin_scenario(
        "two_mass_nmp", parameters=parameters, t_final=t_final, h=h, KP=KP, KD=KD, solver=solver
    )
