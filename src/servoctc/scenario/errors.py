"""Problems in scenario (and sweep) files, collected and reported together, one line each.

Each line reads ``source: key.path = value is invalid; expected ...`` (or ``source:
key.path: message``); pydantic's validation errors are translated into the same words.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from typing import Any, get_args

from pydantic import BaseModel, ValidationError

from .._core.errors import ConfigError, ModelError
from .spec import StrictSpec

__all__ = ["ErrorCollector", "Loc", "ScenarioFileError", "loc_text", "short_repr"]


class ScenarioFileError(ConfigError, ModelError):
    """One or more problems in a scenario (or sweep) file, or in overrides of one.

    ``errors`` holds one line per problem; ``str(exc)`` joins them with newlines.
    The CLI prints each line as ``servoctc: error: ...`` and exits with code 2.

    A :class:`~servoctc._core.errors.ConfigError`. It is also a
    :class:`~servoctc._core.errors.ModelError`, as it was before ConfigError existed, for
    one release, so that ``except ModelError`` handlers keep catching it.
    """

    def __init__(self, errors: Sequence[str]) -> None:
        self.errors = list(errors)
        super().__init__("\n".join(self.errors))


#: a key path into a scenario: names and list indices
Loc = tuple[str | int, ...]


def loc_text(loc: Iterable[str | int]) -> str:
    """``("gains", "KP", 2)`` -> ``"gains.KP[2]"``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def short_repr(value: Any) -> str:
    """``repr(value)``, cut to 80 characters."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class ErrorCollector:
    """Collects problems as ``source: key.path = value is invalid; expected ...``."""

    def __init__(self, source: str) -> None:
        self.source, self.lines = source, []

    def add(self, loc: Loc, message: str, value: Any = ..., prefix: Loc = ()) -> None:
        where = loc_text((*prefix, *loc))
        if value is ...:
            self.lines.append(f"{self.source}: {where}: {message}")
        else:
            self.lines.append(f"{self.source}: {where} = {short_repr(value)} is invalid; {message}")

    def pydantic(self, exc: ValidationError, prefix: Loc = (), model: Any = None) -> None:
        """Record pydantic's errors in their order; a union fails once per member type,
        so errors at one key are merged into one line."""
        order: list[tuple[str, Any]] = []
        merged: dict[Loc, tuple[Any, list[str]]] = {}
        model_level: set[Loc] = set()
        for err in exc.errors(include_url=False):
            loc = tuple(p for p in err["loc"] if not _is_union_tag(p))
            kind, msg = err["type"], err["msg"]
            if kind == "extra_forbidden":
                allowed = _allowed_keys(model, loc[:-1])
                hint = f"; expected one of {', '.join(allowed)}" if allowed else ""
                order.append(("line", ((*prefix, *loc), f"unknown key{hint}")))
            elif kind == "missing":
                order.append(("line", ((*prefix, *loc), "missing; this key is required")))
            elif kind == "value_error":  # a model-level check: the message says it all
                model_level.add(loc)
                order.append(("line", ((*prefix, *loc), msg.removeprefix("Value error, "))))
            else:
                text = msg[0].lower() + msg[1:] if msg else kind
                text = _expectation(text.replace(" after validation", ""))
                if loc not in merged:
                    merged[loc] = (err.get("input"), [])
                    order.append(("merged", loc))
                if text not in merged[loc][1]:
                    merged[loc][1].append(text)
        # a union member that got further (a table whose own key is wrong, a number that
        # fails its own check) says more than the members whose type did not fit at all:
        # one problem, one line
        deeper = {loc[:k] for loc in (*model_level, *merged) for k in range(len(loc))}
        deeper |= {
            tuple(item[0][len(prefix) :][:k])
            for what, item in order
            if what == "line"
            for k in range(len(item[0]) - len(prefix))
        }
        for what, item in order:
            if what == "line":
                self.add(*item)
            elif item not in model_level and item not in deeper:
                value, texts = merged[item]
                self.add(item, "expected " + " or ".join(texts), value, prefix)

    def raise_if_any(self) -> None:
        if self.lines:
            raise ScenarioFileError(self.lines)


def _is_union_tag(p: Any) -> bool:
    """pydantic puts the tried member type of a union into the location."""

    def spec_names(cls: type) -> set[str]:
        return {c.__name__ for c in cls.__subclasses__()}.union(
            *(spec_names(c) for c in cls.__subclasses__())
        )

    return isinstance(p, str) and (
        p in ("float", "int", "str", "bool")
        or p.startswith(("list[", "dict[", "function-", "constrained-", "literal["))
        or p in spec_names(StrictSpec)
    )


_WORDING = (
    (r"a valid dictionary or instance of \w+", "a table"),
    (r"a valid dictionary", "a table"),
    (r"a valid list", "a list"),
    (r"a valid number", "a number"),
    (r"a valid string", "a string"),
    (r"a valid integer", "an integer"),
    (r"a valid boolean", "true or false"),
    (r"list should have at least (\d+) items?, not (\d+)", r"at least \1 entries, got \2"),
    (r"list should have at most (\d+) items?, not (\d+)", r"at most \1 entries, got \2"),
)


def _expectation(text: str) -> str:
    """pydantic's 'input should be X' -> 'X', in the words of a TOML file."""
    for lead in ("input should be ", "value should be "):
        if text.startswith(lead):
            text = text[len(lead) :]
            break
    for pat, rep in _WORDING:
        text = re.sub(pat, rep, text)
    if text.startswith(("greater than", "less than")):
        return "a number " + text
    return text


def _allowed_keys(model: Any, loc: Loc) -> list[str]:
    """The keys a nested pydantic model accepts, found by walking ``loc``."""
    cls = model
    for part in loc:
        if not (isinstance(cls, type) and issubclass(cls, BaseModel)):
            return []
        field = cls.model_fields.get(str(part))
        if field is None:
            return []
        # an optional table (``InversionSpec | None``): its model
        cls = next(
            (
                a
                for a in get_args(field.annotation)
                if isinstance(a, type) and issubclass(a, BaseModel)
            ),
            field.annotation,
        )
    if isinstance(cls, type) and issubclass(cls, BaseModel):
        return list(cls.model_fields)
    return []
