"""The reference ``p(t)`` of a task: one :class:`~servoctc.trajectories.profiles.Profile`
per task output of a model, evaluated as one CasADi function of time.

>>> from servoctc.trajectories import Reference, ramp
>>> ref = Reference({"x": 0.4 * ramp(3, 4), "z": -1.5})
>>> ref(3.5).tolist(), ref.describe()
([0.2, -1.5], {'x': '0.4*w(3, 4)', 'z': '-1.5'})
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ModelError
from .._core.fastcall import FastFunction, mapped
from .profiles import Profile, T, constant

__all__ = ["Reference"]


class Reference:
    """The reference ``p(t)``: one profile per task output, in the model's order.

    Parameters
    ----------
    profiles : mapping of str to Profile or float
        Keys are output names; numbers are constant profiles.
    """

    def __init__(self, profiles: Mapping[str, Profile | float]) -> None:
        if not isinstance(profiles, Mapping) or not profiles:
            raise ModelError("Reference: expected a non-empty mapping output name -> profile")
        self.profiles: dict[str, Profile] = {}
        for k, p in profiles.items():
            if not isinstance(k, str):
                raise ModelError(f"Reference: key {k!r} is not an output name (str)")
            self.profiles[k] = p if isinstance(p, Profile) else constant(p)
        self.names = tuple(self.profiles)
        expr = ca.vertcat(*[p.expr for p in self.profiles.values()])
        self._fn = ca.Function("reference", [T], [expr])
        self._fast: FastFunction | None = None  # buffered calls for scalar t, made on demand
        self._t = np.zeros(1)
        self.expr = expr

    def ordered_for(self, output_names: tuple[str, ...]) -> Reference:
        """The same reference with its profiles in ``output_names`` order.

        Raises :class:`ModelError` naming missing or unknown outputs."""
        missing = [o for o in output_names if o not in self.profiles]
        extra = [k for k in self.profiles if k not in output_names]
        if missing or extra:
            parts = []
            if missing:
                parts.append(f"no profile for output(s) {missing}")
            if extra:
                parts.append(f"profile(s) for unknown output(s) {extra}")
            raise ModelError(
                f"Reference: {'; '.join(parts)}; the model's outputs are {list(output_names)}"
            )
        if tuple(self.names) == tuple(output_names):
            return self
        return Reference({o: self.profiles[o] for o in output_names})

    def __call__(self, t: Any) -> np.ndarray:
        """``p(t)``: shape ``(l,)`` for scalar ``t``, ``(len(t), l)`` for an array."""
        ta = np.asarray(t, dtype=float)
        if ta.ndim == 0:
            if self._fast is None:  # a buffered call with the time bound once
                self._fast = FastFunction(self._fn)
                self._fast(np.zeros(1))
                self._t = self._fast._keep[0]
            self._t[0] = ta
            self._fast._trigger()
            return self._fast._out[0].copy()
        return mapped(self._fn, ta.reshape(-1, 1))

    def derivative(self, order: int = 1) -> Reference:
        return Reference({k: p.derivative(order) for k, p in self.profiles.items()})

    def describe(self) -> dict[str, str]:
        return {k: p.text for k, p in self.profiles.items()}
