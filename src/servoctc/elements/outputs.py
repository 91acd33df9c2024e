"""Task outputs ``g(q)``: the left sides of the servo-constraints ``g(q) - p(t) = 0``."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import casadi as ca

from .._core import validate as v
from .._core.errors import ModelError
from .base import Kinematics, OutputElement


@dataclass(frozen=True, slots=True)
class LinearOutput(OutputElement):
    """``g = offset + sum_k c_k * quantity_k``.

    Each key of ``terms`` is a coordinate (``"x1"``) or a point component
    (``"P2.z"``, ``"SU.O.x"``); the values are the coefficients. The paper's
    outputs eq. (12) are all of this form, e.g. the connector elevation
    ``z2 - (z3 + z4)/2`` is ``LinearOutput("h_CC", {"z2": 1, "SU.O.z": -1})``
    because ``O`` lies midway between P3 and P4.
    """

    name: str
    terms: Mapping[str, float]
    offset: float = 0.0
    #: natural coordinates and point components are lengths
    unit: str = "m"

    def __post_init__(self) -> None:
        v.name("LinearOutput", "name", self.name)
        owner = f"LinearOutput {self.name!r}"
        if not isinstance(self.terms, Mapping) or not self.terms:
            raise ModelError(
                f"{owner}: terms={self.terms!r} is invalid; expected a non-empty mapping "
                "quantity -> coefficient"
            )
        terms = {
            v.name(owner, "terms key", k): v.finite(owner, f"terms[{k!r}]", c)
            for k, c in self.terms.items()
        }
        object.__setattr__(self, "terms", tuple(terms.items()))
        object.__setattr__(self, "offset", v.finite(owner, "offset", self.offset))

    def expression(self, kin: Kinematics) -> ca.SX:
        expr = ca.SX(self.offset)
        for ref, c in self.terms:  # type: ignore[misc]
            expr = expr + c * kin.quantity(ref)
        return expr

    def describe(self) -> dict:
        return {
            "type": "LinearOutput",
            "name": self.name,
            "terms": dict(self.terms),  # type: ignore[arg-type]
            "offset": self.offset,
            "unit": self.unit,
        }


def Coordinate(coordinate: str, name: str = "") -> LinearOutput:
    """The output ``g = q_coordinate``."""
    return LinearOutput(name or coordinate, {coordinate: 1.0})


@dataclass(frozen=True, slots=True)
class FunctionOutput(OutputElement):
    """A general output given by a function of the kinematic context.

    ``function(kin)`` must return a scalar CasADi SX built from
    ``kin.coordinate(name)``, ``kin.position(point)`` or ``kin.quantity(ref)``.
    For example the angle of the line A -> B from the x axis, in rad::

        def angle(kin):
            d = kin.position("B") - kin.position("A")
            return ca.atan2(d[1], d[0])

        FunctionOutput("theta", angle, "angle of A->B", unit="rad")
    """

    name: str
    function: Callable[[Kinematics], ca.SX] = field(compare=False)
    description: str = ""
    unit: str = ""

    def __post_init__(self) -> None:
        v.name("FunctionOutput", "name", self.name)
        if not callable(self.function):
            raise ModelError(f"FunctionOutput {self.name!r}: function must be callable")

    def expression(self, kin: Kinematics) -> ca.SX:
        expr = self.function(kin)
        if not isinstance(expr, ca.SX) or expr.numel() != 1:
            raise ModelError(
                f"FunctionOutput {self.name!r}: function returned {type(expr).__name__}; "
                "expected a scalar casadi.SX expression"
            )
        return expr

    def describe(self) -> dict:
        return {
            "type": "FunctionOutput",
            "name": self.name,
            "description": self.description or repr(self.function),
            "unit": self.unit,
        }
