"""TOML parsing with a bound on nesting: :func:`loads` is :func:`tomllib.loads` that
reports a document nested too deep (``a = [[[[...]]]]`` thousands of levels, which
makes the parser or any later walk of the data raise :class:`RecursionError`) as a
:class:`tomllib.TOMLDecodeError`, the error every reader of TOML already handles."""

from __future__ import annotations

import tomllib
from typing import Any

__all__ = ["MAX_DEPTH", "TOMLDepthError", "loads"]

#: the deepest nesting of tables and arrays accepted (scenario files use about 5)
MAX_DEPTH = 64


class TOMLDepthError(tomllib.TOMLDecodeError):
    """A TOML document nested deeper than :data:`MAX_DEPTH`."""


def _depth(data: Any) -> int:
    """The nesting depth of dicts and lists (iterative: no recursion)."""
    deepest, stack = 0, [(data, 0)]
    while stack:
        value, d = stack.pop()
        if isinstance(value, dict | list):
            d += 1
            deepest = max(deepest, d)
            if d > MAX_DEPTH:
                return d
            stack.extend((v, d) for v in (value.values() if isinstance(value, dict) else value))
    return deepest


def loads(text: str) -> dict[str, Any]:
    """:func:`tomllib.loads`, refusing documents nested deeper than :data:`MAX_DEPTH`."""
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise TOMLDepthError(
            f"nested too deep for the parser; expected at most {MAX_DEPTH} levels of tables "
            "and arrays"
        ) from None
    if _depth(data) > MAX_DEPTH:
        raise TOMLDepthError(
            f"nested more than {MAX_DEPTH} levels deep; expected at most {MAX_DEPTH} levels "
            "of tables and arrays"
        )
    return data
