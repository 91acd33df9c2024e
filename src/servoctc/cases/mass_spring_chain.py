r"""A chain of ``n`` masses on a line joined by springs, the force on the last mass and the
output the first mass's position: the non-collocated benchmark (Seifried & Blajer, Mech.
Sci. 4, 2013)::

      x_1           x_2                    x_n
     [m_1]--/\/\--[m_2]--/\/\-- ... --/\/\--[m_n]--> F
           k, L0         k, L0               k, L0

``q = [x_1, ..., x_n]`` (m), no gravity (a horizontal line). The built-in model file
``mass_spring_chain.toml`` is the case ``n = 2`` (``m = (1, 2) kg``, ``k = 1 N/m``);
:func:`chain_model` builds any ``n`` from the same model-file layout.

Flat inverse (derived here). The first mass sees only the first spring, so the output
``x_1 = p`` fixes the next mass, and so on down the chain::

    x_{i+1} = x_i + L0 + (m_i x_i'' + k (x_i - x_{i-1} - L0)) / k    (no x_0 term for i = 1)
    F       = m_n x_n'' + k (x_n - x_{n-1} - L0)

Each step adds two derivatives: ``F`` needs ``p^(2n)``; the relative degree is ``2n``,
the servo-constraint DAE has index ``2n + 1`` and the reference must be ``C^(2n)``. For
``n = 2``: ``F = (m_1 + m_2) p'' + m_1 m_2 / k p''''``. There are no zero dynamics (the
output is flat).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ServoctcError
from ..model.file import model_from_dict
from ..model.model import Model
from ..scenario.scenario import Scenario
from ..simulation.simulate import steps
from ..solvers import Newton
from ..trajectories import Reference, T, smoothstep
from . import scenario_builder

__all__ = [
    "chain_model",
    "chain_reference",
    "chain_scenario",
    "feedforward_error",
    "flat_inverse",
    "index",
    "scenario",
]


def _masses(n: int, masses: Sequence[float] | None) -> list[float]:
    if masses is None:
        return [1.0, 2.0] if n == 2 else [1.0] * n
    return [float(m) for m in masses]


def chain_model(
    n: int = 2, masses: Sequence[float] | None = None, k: float = 1.0, rest_length: float = 1.0
) -> Model:
    """The chain of ``n >= 1`` masses (default ``(1, 2)`` kg for ``n = 2``, 1 kg each
    otherwise), springs of stiffness ``k`` (N/m) and rest length ``rest_length`` (m),
    built from the model-file layout of ``mass_spring_chain.toml`` (for ``n = 2`` with
    the defaults the two give the same model)."""
    ms = _masses(n, masses)
    if len(ms) != n:
        raise ValueError(f"chain_model: {len(ms)} masses for n = {n}")
    coords = [f"x{i + 1}" for i in range(n)]
    data: dict[str, Any] = {
        "model": {
            "name": "mass_spring_chain" if n == 2 else f"mass_spring_chain_{n}",
            "coordinates": coords,
        },
        "parameters": {**{f"m{i + 1}": m for i, m in enumerate(ms)}, "k": k, "L0": rest_length},
        "gravity": {"g": 0.0},
        "points": {f"P{i + 1}": [c, 0.0] for i, c in enumerate(coords)},
        "point_masses": {
            f"mass{i + 1}": {"point": f"P{i + 1}", "mass": f"m{i + 1}"} for i in range(n)
        },
        "forces": {
            f"spring{i + 1}": {
                "type": "spring_damper",
                "a": f"P{i + 1}",
                "b": f"P{i + 2}",
                "stiffness": "k",
                "rest_length": "L0",
            }
            for i in range(n - 1)
        },
        "actuators": {"F": {"type": "linear_drive", "coordinate": coords[-1]}},
        "outputs": {"x_first": {"type": "coordinate", "coordinate": "x1"}},
    }
    return model_from_dict(data)


def index(n: int) -> int:
    """The differential index ``2n + 1`` of the chain's servo-constraint DAE."""
    return 2 * n + 1


def flat_inverse(
    ref: Reference,
    n: int = 2,
    masses: Sequence[float] | None = None,
    k: float = 1.0,
    rest_length: float = 1.0,
) -> ca.Function:
    """``chain_flat: t -> (q, u)`` of the module docstring along the output profile
    ``ref`` (its ``x_first``), derivatives by algorithmic differentiation."""
    ms = _masses(n, masses)
    x = [ref.profiles["x_first"].expr]

    def dd(e: ca.SX) -> ca.SX:
        return ca.jacobian(ca.jacobian(e, T), T)

    for i in range(n - 1):
        left = k * (x[i] - x[i - 1] - rest_length) if i > 0 else 0.0
        x.append(x[i] + rest_length + (ms[i] * dd(x[i]) + left) / k)
    F = ms[-1] * dd(x[-1]) + (k * (x[-1] - x[-2] - rest_length) if n > 1 else 0.0)
    return ca.Function("chain_flat", [T], [ca.vertcat(*x), F], ["t"], ["q", "u"])


def chain_reference(n: int, rise: float = 1.0, t1: float = 0.5, t2: float = 10.5) -> Reference:
    """``x_1`` moving by ``rise`` from 0 between ``t1`` and ``t2`` along the smoothstep of
    order ``2n`` (C^(2n): what the index ``2n + 1`` needs for a continuous force). The
    default 10 s move keeps every spring within 0.25 m of its rest length for n <= 4 with
    1 kg masses and k = 1 N/m (a faster move compresses a spring of the n = 4 chain to
    zero length, where the springs' direction is undefined)."""
    return Reference({"x_first": rise * smoothstep(t1, t2, order=2 * n)})


def chain_scenario(
    n: int,
    *,
    h: float = 0.01,
    t_final: float = 12.0,
    tol: float = 1e-12,
    max_iter: int = 20,
    masses: Sequence[float] | None = None,
    k: float = 1.0,
    min_iter: int = 0,
) -> Scenario:
    """The scenario of the built-in file for a chain of ``n`` masses: the model of
    :func:`chain_model`, the reference of :func:`chain_reference`, at rest at the start
    (springs relaxed), no feedback gains (the ideal feedforward); Newton with ``tol``,
    ``max_iter`` and ``min_iter`` (:class:`~servoctc.solvers.Newton`)."""
    md = chain_model(n, masses, k)
    q0 = np.arange(n, dtype=float)
    solver = Newton(tol=tol, max_iter=max_iter, min_iter=min_iter)
    base = scenario(h=h, t_final=t_final, solver=solver)
    return base.replace(
        name=f"mass_spring_chain_{n}",
        model=md,
        reference=chain_reference(n),
        q0=q0,
        qd0=q0,
        qdot0=np.zeros(n),
        yd0=np.zeros(n),
        KP=np.zeros((n, n)),
        KD=np.zeros((n, n)),
    )


scenario = scenario_builder(
    "mass_spring_chain",
    """The first mass moving 1 m in 5 s: the scenario file ``mass_spring_chain.toml``,
    with optional overrides (``None``: the file's; :func:`~servoctc.cases.scenario_builder`).""",
)


def feedforward_error(
    n: int,
    h: float,
    tol: float,
    *,
    duration: float = 10.0,
    max_iter: int = 20,
    min_iter: int = 0,
    reference: Reference | None = None,
) -> float:
    """``max_i |F_BE,i - F_flat(t_{i+1})|`` (N): the ideal feedforward of the chain of ``n``
    masses (the controller with the measured state equal to the desired one, no gains:
    ``servoctc.analysis.feasibility.ideal_inputs``)
    against :func:`flat_inverse`, for the move of :func:`chain_reference` lasting
    ``duration`` (s), or ``reference`` (an ``x_first`` starting at rest at 0 by
    ``duration + 2`` s). ``inf`` if a Newton step fails (the residual cannot reach ``tol``).
    ``min_iter = 1`` makes every step take a Newton update (docs/inversion.md)."""
    t1 = 0.5
    ref = chain_reference(n, t1=t1, t2=t1 + duration) if reference is None else reference
    sc = chain_scenario(
        n, h=h, tol=tol, max_iter=max_iter, min_iter=min_iter, t_final=duration + 2.0
    ).replace(reference=ref)
    flat = flat_inverse(ref, n)
    loop = sc.controller().loop(sc.reference, sc.qd0, sc.yd0)
    worst = 0.0
    try:
        for i in range(steps(sc.t_final, h) + 1):
            u = loop.step(loop.desired.qd, loop.desired.yd).u[0]
            worst = max(worst, abs(u - float(flat((i + 1) * h)[1])))
    except ServoctcError:
        return float("inf")
    return worst
