"""Small validators shared by the elements, options and the API's entry points.

They raise :class:`~servoctc._core.errors.ModelError` (or, with ``error=ConfigError``, the
error for options and user input) with a message naming the element, the key, the value
given and what was expected.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from .errors import ModelError, ServoctcError

Error = type[ServoctcError]


def name(owner: str, key: str, value: object, *, error: Error = ModelError) -> str:
    if not isinstance(value, str) or not value.strip():
        raise error(f"{owner}: {key}={value!r} is invalid; expected a non-empty string")
    return value


def finite(owner: str, key: str, value: object, *, error: Error = ModelError) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise error(f"{owner}: {key}={value!r} is invalid; expected a finite number")
    return float(value)


def positive(owner: str, key: str, value: object, *, error: Error = ModelError) -> float:
    v = finite(owner, key, value, error=error)
    if v <= 0:
        raise error(f"{owner}: {key}={value!r} is invalid; expected a number > 0")
    return v


def non_negative(owner: str, key: str, value: object, *, error: Error = ModelError) -> float:
    v = finite(owner, key, value, error=error)
    if v < 0:
        raise error(f"{owner}: {key}={value!r} is invalid; expected a number >= 0")
    return v


def vector(
    owner: str, key: str, value: object, length: int, *, error: Error = ModelError
) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{owner}: {key}={value!r} is invalid; expected {length} numbers") from None
    if arr.shape != (length,) or not np.all(np.isfinite(arr)):
        raise error(f"{owner}: {key}={value!r} is invalid; expected {length} finite numbers")
    return tuple(float(x) for x in arr)


def choice(
    owner: str, key: str, value: object, allowed: Sequence[str], *, error: Error = ModelError
) -> str:
    if value not in allowed:
        opts = ", ".join(repr(a) for a in allowed)
        raise error(f"{owner}: {key}={value!r} is invalid; expected one of {opts}")
    return str(value)


def integer(
    owner: str,
    key: str,
    value: object,
    minimum: int,
    *,
    maximum: int | None = None,
    error: Error = ModelError,
) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise error(f"{owner}: {key}={value!r} is invalid; expected an integer >= {minimum}")
    if maximum is not None and value > maximum:
        raise error(
            f"{owner}: {key}={value!r} is invalid; expected an integer from {minimum} to {maximum}"
        )
    return int(value)


def named_numbers(
    owner: str,
    key: str,
    value: object,
    *,
    what: str = "name",
    check: Callable[[str, float], None] | None = None,
    error: Error = ModelError,
) -> tuple[tuple[str, float], ...]:
    """A table ``{name: number}`` (or pairs) as a tuple of ``(name, finite float)`` pairs;
    ``check(name, x)`` may reject an entry. ``what`` names the keys in the message."""
    if isinstance(value, Mapping):
        value = tuple(value.items())
    try:
        out = tuple((str(k), float(x)) for k, x in value)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise error(
            f"{owner}: {key}={value!r} is invalid; expected a mapping {what} -> number"
        ) from None
    for k, x in out:
        finite(owner, f"{key}[{k!r}]", x, error=error)
        if check is not None:
            check(k, x)
    return out
