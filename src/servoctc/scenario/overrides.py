"""Overrides of a raw scenario (the CLI's ``--set key.path=value``), applied before
validation: :func:`apply_overrides` of ``"a.b=v"`` strings or ``(key path, value)`` pairs.

The value is read as a TOML value (``0.02``, ``[1, 2]``, ``true``, ``"text"``) and, if
that fails, taken as a bare string (``first_point``). A key path is names separated by
dots, list entries addressed as ``gains.KD[2]`` (:func:`parse_path`); tables are created
as needed (:func:`set_path`).

>>> apply_overrides({"h": 0.01, "gains": {"KD": [1.0, 2.0]}}, ["h=0.02", "gains.KD[1]=5"])
{'h': 0.02, 'gains': {'KD': [1.0, 5]}}
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Iterable, Mapping
from typing import Any

from .._core import tomlsafe as _toml
from .errors import Loc, ScenarioFileError, loc_text, short_repr

__all__ = ["apply_overrides", "get_path", "parse_override", "parse_path", "set_path"]

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_path(path: str) -> Loc:
    """``"gains.KD[2]"`` -> ``("gains", "KD", 2)``; raises ScenarioFileError if malformed."""
    text = path.strip()
    parts: list[str | int] = []
    pos = 0
    while pos < len(text):
        if text[pos] == "." and parts and pos + 1 < len(text):
            pos += 1
        m = _TOKEN.match(text, pos)
        if not m:
            break
        parts.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
        pos = m.end()
    if pos != len(text) or not parts or isinstance(parts[0], int):
        raise ScenarioFileError(
            [
                f"key path {path!r} is invalid; expected names separated by dots, list "
                "entries as [index], e.g. 'gains.KD[2]' or 'model.parameters.m_su'"
            ]
        )
    return tuple(parts)


def parse_override(text: str) -> tuple[Loc, Any]:
    """``"h=0.02"`` -> ``(("h",), 0.02)``: the value is read as TOML, else a string."""
    if "=" not in text:
        raise ScenarioFileError(
            [f"--set {text!r} is invalid; expected key.path=value, e.g. h=0.02"]
        )
    key, _, value = text.partition("=")
    value = value.strip()
    if not value:
        raise ScenarioFileError([f"--set {text!r} is invalid; expected a value after '='"])
    try:
        parsed = _toml.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value
    return parse_path(key), parsed


def get_path(raw: Any, loc: Loc) -> Any:
    """The value at ``loc`` in a nested dict/list; raises KeyError/IndexError."""
    node = raw
    for part in loc:
        node = node[part]
    return node


def set_path(raw: dict[str, Any], loc: Loc, value: Any, *, what: str = "--set") -> None:
    """Set ``loc`` in the raw (nested dict) scenario, creating tables as needed."""
    node: Any = raw
    for k, part in enumerate(loc):
        last = k == len(loc) - 1
        here = loc_text(loc[:k]) if k else "the scenario"
        if isinstance(part, int):
            if not isinstance(node, list) or not -len(node) <= part < len(node):
                size = f"a list of {len(node)} entries" if isinstance(node, list) else "no list"
                raise ScenarioFileError(
                    [f"{what} {loc_text(loc)}: index [{part}] is invalid; {here} is {size}"]
                )
        elif not isinstance(node, dict):
            raise ScenarioFileError(
                [
                    f"{what} {loc_text(loc)}: {here} is {short_repr(node)}, not a table; "
                    "expected a key path into tables (list entries as [index])"
                ]
            )
        if last:
            node[part] = copy.deepcopy(value)
        else:
            if isinstance(part, str) and part not in node:
                node[part] = {}
            node = node[part]


def apply_overrides(
    raw: Mapping[str, Any], overrides: Iterable[str | tuple[Loc | str, Any]]
) -> dict[str, Any]:
    """A deep copy of ``raw`` with overrides applied (strings ``"a.b=v"`` or pairs)."""
    out = copy.deepcopy(dict(raw))
    for ov in overrides:
        if isinstance(ov, str):
            loc, value = parse_override(ov)
        else:
            key, value = ov
            loc = parse_path(key) if isinstance(key, str) else tuple(key)
        set_path(out, loc, value)
    return out
