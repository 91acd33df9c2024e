"""The variables of a controller or plant FMU: one table, from which both the
``modelDescription.xml`` and the C tables of ``servoctc_fmu_data.c`` are written.

Value references count from 0 in each type (Real, Integer), in table order. Every Real
variable is ``r[vr]`` of the instance's state in C, every Integer ``i[vr]``
(``servoctc_fmu.h``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "CONTROLLER_BLOCKS",
    "PLANT_BLOCKS",
    "Variable",
    "controller_variables",
    "plant_variables",
]

#: C kinds of Real variables (``servoctc_fmu.h``)
INPUT, OUTPUT, PARAMETER, COMPILED = 0, 1, 2, 3


@dataclass(frozen=True)
class Variable:
    """One scalar variable of an FMU (SI units)."""

    name: str
    type: str  #: ``"Real"`` or ``"Integer"``
    causality: str  #: ``"input"``, ``"output"`` or ``"parameter"``
    variability: str  #: ``"continuous"``, ``"discrete"`` or ``"fixed"``
    start: float  #: its value after instantiation (also for outputs: written in C only)
    description: str
    block: str  #: the block of variables it belongs to (``q``, ``u``, ``KP``, ...)
    kind: int = INPUT  #: its C kind (Reals): INPUT, OUTPUT, PARAMETER or COMPILED

    @property
    def initial(self) -> str | None:
        """FMI's ``initial``: ``exact`` for inputs and parameters, ``calculated`` outputs."""
        return "calculated" if self.causality == "output" else "exact"


#: blocks of the controller FMU's variables, in value-reference order
CONTROLLER_BLOCKS = ("q", "qdot", "u", "KP", "KD", "h", "newton_iters", "status")
#: blocks of the plant FMU's variables
PLANT_BLOCKS = ("u", "q", "qdot", "phi", "alpha", "beta")


def _input(name: str, start: float, what: str, block: str) -> Variable:
    return Variable(name, "Real", "input", "continuous", float(start), what, block, INPUT)


def _output(name: str, start: float, what: str, block: str, variability: str) -> Variable:
    return Variable(name, "Real", "output", variability, float(start), what, block, OUTPUT)


def _parameter(name: str, start: float, what: str, block: str, kind: int = PARAMETER) -> Variable:
    return Variable(name, "Real", "parameter", "fixed", float(start), what, block, kind)


def _integer(name: str, what: str) -> Variable:
    return Variable(name, "Integer", "output", "discrete", 0, what, name, OUTPUT)


def controller_variables(
    coordinates: tuple[str, ...],
    inputs: tuple[str, ...],
    q0: np.ndarray,
    qdot0: np.ndarray,
    u0: np.ndarray,
    KP: np.ndarray,
    KD: np.ndarray,
    h: float,
) -> list[Variable]:
    """The controller FMU's variables: inputs ``q_<coord>``, ``qdot_<coord>`` (start: the
    scenario's initial state), outputs ``u_<input>`` (start: ``u_0`` of the desired
    start), ``newton_iters`` and ``status``; parameters ``KP_<coord>``, ``KD_<coord>``
    (diagonal gains only; fixed) and ``h`` (fixed, compiled in)."""
    out = [
        _input(f"q_{c}", v, f"measured coordinate {c} at t_i", "q")
        for c, v in zip(coordinates, q0, strict=True)
    ]
    out += [
        _input(f"qdot_{c}", v, f"measured velocity of {c} at t_i", "qdot")
        for c, v in zip(coordinates, qdot0, strict=True)
    ]
    held = "N, to hold on [t_i, t_i + h] after fmi2DoStep(t_i, h)"
    out += [
        _output(f"u_{nm}", v, f"input {nm}, {held}", "u", "discrete")
        for nm, v in zip(inputs, u0, strict=True)
    ]
    if _diagonal(KP) and _diagonal(KD):
        for name, K, unit in (("KP", KP, "N/m"), ("KD", KD, "N s/m")):
            out += [
                _parameter(f"{name}_{c}", K[j, j], f"diagonal gain {name} of {c}, {unit}", name)
                for j, c in enumerate(coordinates)
            ]
    out.append(
        _parameter("h", h, "control step, s (compiled in: the only step size)", "h", COMPILED)
    )
    out.append(_integer("newton_iters", "iterations of the last step solve"))
    out.append(
        _integer("status", "status of the last step: 0 converged, else servoctc's Status code")
    )
    return out


def plant_variables(
    coordinates: tuple[str, ...],
    inputs: tuple[str, ...],
    q0: np.ndarray,
    qdot0: np.ndarray,
    phi0: np.ndarray,
    u0: np.ndarray,
    alpha: float,
    beta: float,
) -> list[Variable]:
    """The plant FMU's variables: inputs ``u_<input>`` (start: ``u_0`` of the scenario's
    desired start), outputs ``q_<coord>``, ``qdot_<coord>`` and ``phi_<i>`` (1-based,
    start: the scenario's initial state), parameters ``alpha``, ``beta`` (fixed)."""
    out = [
        _input(f"u_{nm}", v, f"input {nm}, N (held)", "u") for nm, v in zip(inputs, u0, strict=True)
    ]
    out += [
        _output(f"q_{c}", v, f"coordinate {c}", "q", "continuous")
        for c, v in zip(coordinates, q0, strict=True)
    ]
    out += [
        _output(f"qdot_{c}", v, f"velocity of {c}", "qdot", "continuous")
        for c, v in zip(coordinates, qdot0, strict=True)
    ]
    out += [
        _output(f"phi_{i}", v, f"geometric constraint {i} at q (0 on it)", "phi", "continuous")
        for i, v in enumerate(phi0, start=1)
    ]
    out.append(_parameter("alpha", alpha, "Baumgarte alpha, 1/s", "alpha"))
    out.append(_parameter("beta", beta, "Baumgarte beta, 1/s", "beta"))
    return out


def _diagonal(K: np.ndarray) -> bool:
    K = np.asarray(K, dtype=float)
    return bool(np.array_equal(K, np.diag(np.diag(K))))


def value_references(variables: list[Variable]) -> dict[str, int]:
    """Each variable's value reference (from 0 in each type, in table order)."""
    count = {"Real": 0, "Integer": 0}
    out = {}
    for v in variables:
        out[v.name] = count[v.type]
        count[v.type] += 1
    return out


def block_starts(variables: list[Variable], blocks: tuple[str, ...]) -> dict[str, int]:
    """The value reference of each block's first variable (-1 for a block it lacks)."""
    vr = value_references(variables)
    first: dict[str, int] = {}
    for v in variables:
        first.setdefault(v.block, vr[v.name])
    return {b: first.get(b, -1) for b in blocks}
