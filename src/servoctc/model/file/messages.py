"""A pydantic validation error of a model file as one line: key path, value, expectation."""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from .schema import FileSchema

__all__ = ["pydantic_message"]

#: the member types of a number-or-parameter union, and their errors
_NUMBER_MEMBERS = {"float", "int", "str"}
_MEMBER_ERRORS = {"float_type", "int_type", "string_type", "finite_number"}


def _tags(schema: FileSchema, section: str) -> tuple[str, ...]:
    sec = schema.section(section)
    return sec.tags if sec is not None else ()


def _clean_loc(err: Any, schema: FileSchema) -> tuple[list[str], bool]:
    """The key path of a pydantic error without the labels pydantic inserts: the
    discriminator tag after an element name (``actuators.T.cable.a``) and the member type
    of a number-or-parameter union at the end (``bodies.rod.mass.float``)."""
    loc = [str(x) for x in err["loc"]]
    if len(loc) >= 3 and loc[2] in _tags(schema, loc[0]):
        del loc[2]
    union = False
    if loc and loc[-1] in _NUMBER_MEMBERS and err["type"] in _MEMBER_ERRORS:
        loc.pop()
        union = True
    return loc, union


def pydantic_message(exc: ValidationError, schema: FileSchema) -> str:
    """The first validation error as one line: key path, value, expectation."""
    errs = exc.errors()
    err = errs[0]
    loc, union = _clean_loc(err, schema)
    where = ".".join(loc) or "(top level)"
    kind = err["type"]
    if union:
        numbers_only = loc[0] in ("parameters", "reference_pose")
        expected = "a number" if numbers_only else "a number or the name of a parameter"
        msg = f"{where}={err['input']!r} is invalid; expected {expected}"
    elif kind == "extra_forbidden":
        msg = f"{where}: unknown key; remove it or check its spelling"
    elif kind == "missing":
        msg = f"{where}: required key is missing"
    elif kind == "union_tag_invalid":
        tags = err.get("ctx", {}).get("expected_tags", "")
        msg = f"{where}.type={err['input'].get('type')!r} is invalid; expected one of {tags}"
    elif kind == "union_tag_not_found":
        tags = ", ".join(repr(t) for t in _tags(schema, loc[0] if loc else ""))
        msg = f"{where}: key 'type' is missing; expected one of {tags}"
    else:
        msg = f"{where}={err['input']!r} is invalid; {err['msg'][:1].lower()}{err['msg'][1:]}"
    # one problem per key path (a union reports one error per member)
    n_more = len({tuple(_clean_loc(e, schema)[0]) for e in errs}) - 1
    more = f" (and {n_more} more problem(s))" if n_more > 0 else ""
    return msg + more
