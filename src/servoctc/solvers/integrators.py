r"""Integrators of the plant's second-order system over one control step.

An integrator advances ``(q, v)`` with ``(q', v') = rhs(q, v)`` (the input ``u`` is held
by ``rhs``) by ``h`` in ``substeps`` equal steps. It is built symbolically
(:meth:`symbolic_step`, on CasADi ``MX``), so that the VM backend evaluates it and AD
differentiates it (the stability analysis needs the exact Jacobian of the plant step).
The compiled backend has a C implementation of :class:`RK4`; other integrators run on the
VM backend.

Contract for an integrator author: a frozen, hashable dataclass with ``name``, ``order``
(the global order of accuracy), ``substeps``, ``symbolic_step(rhs, q, v, h)`` and
``to_dict()``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

from .._core import validate as v
from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError

__all__ = ["MAX_SUBSTEPS", "RK4", "Heun", "Integrator"]

#: the most substeps per control step: the step is unrolled symbolically, so a larger
#: count builds an expression graph that takes minutes to generate (use a smaller h)
MAX_SUBSTEPS = int(WORK_BOUNDS["substeps"].high)


class Integrator(Protocol):
    """The protocol of an integrator (see the module docstring)."""

    name: ClassVar[str]
    order: ClassVar[int]
    substeps: int

    def symbolic_step(self, rhs: Any, q: Any, v: Any, h: Any) -> tuple[Any, Any]: ...

    def to_dict(self) -> dict[str, Any]: ...


@dataclass(frozen=True, slots=True)
class RK4:
    """The classical fourth-order Runge-Kutta method (the paper's), ``substeps`` steps of
    ``h / substeps`` per control step with the input held."""

    substeps: int = 1
    name: ClassVar[str] = "RK4"
    order: ClassVar[int] = 4

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "substeps",
            v.integer("RK4", "substeps", self.substeps, 1, maximum=MAX_SUBSTEPS, error=ConfigError),
        )

    def symbolic_step(self, rhs: Any, q: Any, v: Any, h: Any) -> tuple[Any, Any]:
        qq, vv = q, v
        hs = h / self.substeps
        for _ in range(self.substeps):
            k1q, k1v = rhs(qq, vv)
            k2q, k2v = rhs(qq + hs / 2 * k1q, vv + hs / 2 * k1v)
            k3q, k3v = rhs(qq + hs / 2 * k2q, vv + hs / 2 * k2v)
            k4q, k4v = rhs(qq + hs * k3q, vv + hs * k3v)
            qq = qq + hs / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            vv = vv + hs / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        return qq, vv

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.name, "substeps": self.substeps}


@dataclass(frozen=True, slots=True)
class Heun:
    """Heun's second-order method (explicit trapezoidal rule), ``substeps`` steps of
    ``h / substeps`` per control step; for convergence studies and cheap plants."""

    substeps: int = 1
    name: ClassVar[str] = "Heun"
    order: ClassVar[int] = 2

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "substeps",
            v.integer(
                "Heun", "substeps", self.substeps, 1, maximum=MAX_SUBSTEPS, error=ConfigError
            ),
        )

    def symbolic_step(self, rhs: Any, q: Any, v: Any, h: Any) -> tuple[Any, Any]:
        qq, vv = q, v
        hs = h / self.substeps
        for _ in range(self.substeps):
            k1q, k1v = rhs(qq, vv)
            k2q, k2v = rhs(qq + hs * k1q, vv + hs * k1v)
            qq = qq + hs / 2 * (k1q + k2q)
            vv = vv + hs / 2 * (k1v + k2v)
        return qq, vv

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.name, "substeps": self.substeps}
