"""Small validators shared by the elements, options and the API's entry points.

They raise :class:`~servoctc._core.errors.ModelError` with a message naming the
element, the key, the value given and what was expected.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np

from .errors import ModelError


def name(owner: str, key: str, value: object) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ModelError(f"{owner}: {key}={value!r} is invalid; expected a non-empty string")
    return value


def finite(owner: str, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ModelError(f"{owner}: {key}={value!r} is invalid; expected a finite number")
    return float(value)


def positive(owner: str, key: str, value: object) -> float:
    v = finite(owner, key, value)
    if v <= 0:
        raise ModelError(f"{owner}: {key}={value!r} is invalid; expected a number > 0")
    return v


def non_negative(owner: str, key: str, value: object) -> float:
    v = finite(owner, key, value)
    if v < 0:
        raise ModelError(f"{owner}: {key}={value!r} is invalid; expected a number >= 0")
    return v


def vector(owner: str, key: str, value: object, length: int) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(
            f"{owner}: {key}={value!r} is invalid; expected {length} numbers"
        ) from None
    if arr.shape != (length,) or not np.all(np.isfinite(arr)):
        raise ModelError(f"{owner}: {key}={value!r} is invalid; expected {length} finite numbers")
    return tuple(float(x) for x in arr)


def choice(owner: str, key: str, value: object, allowed: Sequence[str]) -> str:
    if value not in allowed:
        opts = ", ".join(repr(a) for a in allowed)
        raise ModelError(f"{owner}: {key}={value!r} is invalid; expected one of {opts}")
    return str(value)


def integer(owner: str, key: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ModelError(f"{owner}: {key}={value!r} is invalid; expected an integer >= {minimum}")
    return int(value)
