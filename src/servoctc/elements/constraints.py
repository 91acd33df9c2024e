"""Geometric constraint elements ``phi(q) = 0``."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .._core import validate as v
from .._core.errors import ModelError
from .base import ConstraintElement, Kinematics


@dataclass(frozen=True, slots=True)
class RigidDistance(ConstraintElement):
    """Constant distance ``L`` between two points::

        phi = (x_i - x_j)^2 + (z_i - z_j)^2 - L^2      (m^2)

    the form of the paper's eq. (11). ``name`` defaults to ``"|Pi-Pj|"``.
    """

    first: str
    second: str
    length: float
    name: str = ""

    def __post_init__(self) -> None:
        owner = f"RigidDistance({self.first!r}, {self.second!r})"
        v.name(owner, "first", self.first)
        v.name(owner, "second", self.second)
        if self.first == self.second:
            raise ModelError(f"{owner}: the two points are the same; expected two distinct points")
        object.__setattr__(self, "length", v.positive(owner, "length", self.length))
        if not self.name:
            object.__setattr__(self, "name", f"|{self.first}-{self.second}|")

    def expression(self, kin: Kinematics) -> ca.SX:
        d = kin.position(self.first) - kin.position(self.second)
        return ca.dot(d, d) - self.length**2

    def describe(self) -> dict:
        return {
            "type": "RigidDistance",
            "name": self.name,
            "first": self.first,
            "second": self.second,
            "length": self.length,
        }
