"""The bounds of servoctc's options: how much work one option may ask, and how large a
number may be before the arithmetic that uses it overflows or underflows.

:data:`WORK_BOUNDS` is the one table of the options that set work (iterations, substeps,
steps, cases, poses, frames, ...): every place that takes such an option, the API's
constructors and the file schemas alike, reads its bound here, so that a value beyond it
is refused where it enters (a scenario file's key is named in the message) instead of
running for hours. :data:`MAGNITUDES` bounds the numbers of the step solvers' tables and
of the input limits (forces, weights, ratios), whose products and powers overflow or
underflow long before a float's range ends.

A :class:`Bound` checks a value given in code (:meth:`Bound.check`, a
:class:`~servoctc._core.errors.ConfigError` naming the owner and the key) and is the
pydantic type of a file's key (:attr:`Bound.schema`: the scenario layer's message then
names the key path, the value and the range).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Annotated, Any, NamedTuple

from pydantic import AfterValidator
from pydantic_core import PydanticCustomError

from .errors import ConfigError, ServoctcError

__all__ = ["MAGNITUDES", "WORK_BOUNDS", "Bound"]


class Bound(NamedTuple):
    """The accepted range of an option: ``low <= x <= high`` (``low < x`` with
    ``low_open``), an integer with ``integer``; ``why`` says, in the message, what a value
    beyond it would do."""

    low: float
    high: float
    integer: bool = False
    low_open: bool = False
    why: str = ""

    @property
    def expected(self) -> str:
        """What the message expects: ``"an integer from 1 to 1000"``, ``"a number > 0 and
        <= 1"``, ``"a number from 1 to 1e+08"`` (with ``why`` in parentheses)."""
        if self.integer:
            text = f"an integer from {int(self.low)} to {int(self.high)}"
        elif self.low_open:
            text = f"a number > {self.low:g} and <= {self.high:g}"
        else:
            text = f"a number from {self.low:g} to {self.high:g}"
        return f"{text} ({self.why})" if self.why else text

    def holds(self, x: Any) -> bool:
        """Whether ``x`` is in the range (and of the kind: an integer, a finite number)."""
        if isinstance(x, bool) or not isinstance(x, numbers.Real):
            return False
        if self.integer and not isinstance(x, numbers.Integral):
            return False
        if not math.isfinite(x):
            return False
        above = x > self.low if self.low_open else x >= self.low
        return above and x <= self.high

    def check(
        self, owner: str, key: str, value: Any, *, error: type[ServoctcError] = ConfigError
    ) -> Any:
        """``value`` (an ``int`` or a ``float``) if it is in the range, else ``error``
        ``"{owner}: {key}={value!r} is invalid; expected ..."``."""
        if not self.holds(value):
            raise error(f"{owner}: {key}={value!r} is invalid; expected {self.expected}")
        return int(value) if self.integer else float(value)

    @property
    def schema(self) -> Any:
        """The pydantic type of a file's key in this range (strict: an ``int`` for an
        integer bound, a finite number otherwise)."""

        def check(x: Any) -> Any:
            if not self.holds(x):
                raise PydanticCustomError("out_of_bounds", self.expected)
            return x

        return Annotated[int if self.integer else float, AfterValidator(check)]


#: the options that set work, by name; each site of such an option reads its bound here
WORK_BOUNDS: Mapping[str, Bound] = {
    # the plant's step is unrolled symbolically (RK4, Heun) or run per control step
    # (MuJoCo): a larger count builds a graph that takes minutes, or steps for hours
    "substeps": Bound(1, 1000, integer=True),
    # Newton updates per control step (the paper's 20 converge in 2-3); the bounded
    # solver reads the same [newton] max_iter
    "newton.max_iter": Bound(1, 1000, integer=True),
    # changes of the bounded solver's active set per QP
    "bounded.max_qp_changes": Bound(1, 10_000, integer=True),
    # Newton updates of a whole inverted horizon
    "inversion.max_iter": Bound(1, 1000, integer=True),
    # control steps of one simulate() call (its arrays then need about 3 GB)
    "steps": Bound(1, 10_000_000, integer=True),
    # cases of one sweep
    "sweep.cases": Bound(1, 10_000_000, integer=True),
    # poses of a stability grid (tune, grid_spectral_radii): one equilibrium and one
    # Jacobian each, per candidate gain set
    "tune.poses": Bound(1, 10_000, integer=True),
    # coordinate sweeps of tune's diagonal search
    "tune.sweeps": Bound(1, 100, integer=True),
    # vanishing derivatives of a smoothstep (degree 2 order + 1)
    "smoothstep.order": Bound(1, 10, integer=True),
    # pixel density of the animation (10: 64 x 48 pixels; 1000: 6400 x 4800 per frame)
    "animation.dpi": Bound(10, 1000),
    # frames of one animation
    "animation.frames": Bound(1, 20_000, integer=True),
    # runs of each method of servoctc bench
    "bench.repeats": Bound(1, 1000, integer=True),
}

#: the ranges of numbers whose arithmetic overflows or underflows beyond them (the
#: bounded solver's QP squares the weights and multiplies them with the inputs):
#: ``"input"`` an input value or bound (N, or N m for a torque; 1e9: a giganewton),
#: ``"servo.weight"`` a soft servo-constraint's weight within its level, ``"servo.level"``
#: its level, ``"level_ratio"`` the weight ratio between levels (>= 1: a level outweighs
#: the next), ``"epsilon"`` the regularisation weight, ``"input_weight"`` ``W_k``,
#: ``"step_tol"`` the bounded solver's settling step (SI units of ``z``)
MAGNITUDES: Mapping[str, Bound] = {
    "input": Bound(-1e9, 1e9),
    "servo.weight": Bound(1e-12, 1e12),
    "servo.level": Bound(1, 10, integer=True),
    "level_ratio": Bound(1.0, 1e8),
    "epsilon": Bound(0.0, 1.0),
    "input_weight": Bound(0.0, 1e6),
    "step_tol": Bound(0.0, 1e-3, low_open=True),
}
