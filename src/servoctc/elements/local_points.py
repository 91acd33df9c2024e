"""The local points of a rigid body: named body-fixed points, checked once, read-only."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .._core import validate as v
from .._core.errors import ModelError

__all__ = ["FrozenDict", "local_points_of"]


class FrozenDict(dict):
    """A read-only, hashable dict for immutable element fields."""

    def _ro(self, *args, **kwargs):
        raise TypeError("element fields are read-only; build a new element instead")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _ro  # type: ignore[assignment]

    def __hash__(self) -> int:  # type: ignore[override]
        return hash(tuple(sorted(self.items())))


def local_points_of(owner: str, value: Any, dim: int) -> Mapping[str, tuple[float, ...]]:
    """A body's ``local_points`` checked (names, not the reserved ``C``; ``dim`` numbers
    each) as a read-only mapping."""
    if not isinstance(value, Mapping):
        shape = "(a, b)" if dim == 2 else "(x, y, z)"
        raise ModelError(
            f"{owner}: local_points={value!r} is invalid; expected a mapping name -> {shape}"
        )
    pts = {}
    for key, val in value.items():
        v.name(owner, "local_points key", key)
        if key == "C":
            raise ModelError(f"{owner}: local point name 'C' is reserved for the centre of mass")
        pts[key] = v.vector(owner, f"local_points[{key!r}]", val, dim)
    return FrozenDict(pts)
