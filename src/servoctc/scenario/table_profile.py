"""The ``kind = "table"`` trajectory profile: its schema and builder, registered in
``servoctc.scenario.registry.PROFILE_KINDS`` (see
:func:`servoctc.trajectories.table`)::

    z_SU = { kind = "table", t = [2.0, 2.05, ...], value = [-1.5, -1.4999, ...],
             rate = [0.0, ...], accel = [0.0, ...] }

``t`` (s, strictly increasing, at least 2 knots) and ``value`` are required; ``rate``
(units/s) makes the interpolation C1 (cubic Hermite), ``rate`` and ``accel`` (units/s^2)
C2 (quintic Hermite). Outside ``[t[0], t[-1]]`` the profile holds the end values.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from ..trajectories import Profile, table
from .spec import ProfileSpecBase

__all__ = ["TableSpec", "table_profile"]


class TableSpec(ProfileSpecBase):
    """``{ kind = "table", t = [...], value = [...], rate = [...], accel = [...] }``: the
    profile through tabulated knots, C0 (``value``), C1 (``rate``) or C2 (``rate`` and
    ``accel``) (:func:`~servoctc.trajectories.table`)."""

    kind: Literal["table"]
    t: list[float] = Field(min_length=2)
    value: list[float] = Field(min_length=2)
    rate: list[float] | None = None
    accel: list[float] | None = None

    @model_validator(mode="after")
    def _check_table(self) -> TableSpec:
        n = len(self.t)
        for key in ("value", "rate", "accel"):
            col = getattr(self, key)
            if col is not None and len(col) != n:
                raise ValueError(
                    f"expected {key} of {n} entries (one per knot of t), got {len(col)}"
                )
        if self.accel is not None and self.rate is None:
            raise ValueError("expected rate with accel (the C2 pieces take both)")
        for k in range(n - 1):
            if not self.t[k + 1] > self.t[k]:
                raise ValueError(
                    f"expected strictly increasing t; t[{k}]={self.t[k]!r}, "
                    f"t[{k + 1}]={self.t[k + 1]!r}"
                )
        return self


def table_profile(s: TableSpec) -> Profile:
    """The profile of a validated ``kind = "table"`` entry."""
    return table(s.t, s.value, s.rate, s.accel)
