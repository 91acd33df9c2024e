"""What the rigid bodies share: their local points (named body-fixed points, checked once,
read-only) and the checked eigenvalues of their mass matrices."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .._core import validate as v
from .._core.errors import ModelError

__all__ = ["FrozenDict", "body_eigenvalues", "local_points_of"]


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


def body_eigenvalues(
    owner: str, mass_matrix: Callable[[], np.ndarray], com: tuple[float, ...]
) -> np.ndarray:
    """The eigenvalues of a body's mass matrix (ascending), or a ModelError when it is
    not a finite matrix whose eigenvalues can be computed: its entries (``m |x_C|^2`` and
    the like) overflow for a centre of mass or local points far outside a float's
    square root."""
    with np.errstate(over="ignore", invalid="ignore"):
        M = mass_matrix()
    if np.all(np.isfinite(M)):
        try:
            return np.linalg.eigvalsh(M)
        except np.linalg.LinAlgError:
            pass
    raise ModelError(
        f"{owner}: the mass matrix overflows (com = {[float(x) for x in com]} m: m |x_C|^2 "
        "and the like are not finite numbers); expected a centre of mass and local points "
        "near the body (m)"
    )
