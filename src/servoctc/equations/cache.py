"""Derived functions, owned by the equations layer and built once per model or geometry.

Everything derived from a model (CasADi functions of eq. 8 and eq. 15, a compiled
library, a geometry fingerprint) lives here, not on the model. Two scopes::

    of_model(model)     what depends on M, M^-1 or Q_g (the VM functions embed them)
    of_geometry(model)  what depends on the geometry only: shared by every model that
                        Model.with_inertia makes from the same one (model.geometry)

Both are weak: a cache goes when its model (or the last model of a geometry) goes.
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Callable, Hashable
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:  # pragma: no cover
    from ..model import Model

__all__ = ["DerivedCache", "of_geometry", "of_model"]

T = TypeVar("T")


class DerivedCache:
    """Values derived from one model or geometry, each built on first use by ``build()``.

    Thread-safe; a build may itself use the cache (the lock is reentrant).
    """

    __slots__ = ("_items", "_lock")

    def __init__(self) -> None:
        self._items: dict[Hashable, Any] = {}
        self._lock = threading.RLock()

    def get(self, key: Hashable, build: Callable[[], T]) -> T:
        try:
            return self._items[key]
        except KeyError:
            pass
        with self._lock:
            if key not in self._items:
                self._items[key] = build()
            return self._items[key]

    def __contains__(self, key: Hashable) -> bool:
        return key in self._items

    def __len__(self) -> int:
        return len(self._items)


_MODELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_GEOMETRIES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


def _cache(table: weakref.WeakKeyDictionary, key: Any) -> DerivedCache:
    c = table.get(key)
    if c is None:
        with _LOCK:
            c = table.get(key)
            if c is None:
                c = table[key] = DerivedCache()
    return c


def of_model(model: Model) -> DerivedCache:
    """The cache of what is derived from ``model`` with its masses and inertias."""
    return _cache(_MODELS, model)


def of_geometry(model: Model) -> DerivedCache:
    """The cache of what is derived from ``model``'s geometry alone (``model.geometry``)."""
    return _cache(_GEOMETRIES, model.geometry)
