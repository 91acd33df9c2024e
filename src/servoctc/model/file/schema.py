"""The schema of a model file (pydantic v2), assembled from the element registry.

The fixed part of the format (``[model]``, ``[parameters]``, ``[gravity]``, ``[points]``,
``[reference_pose]``) is written here; the element sections come from the element types
(:mod:`servoctc.elements.schema`): an inertial type's ``file_section`` is a table of its
entries, and the ``file_types`` of the constraint, actuator, output and force types are
the members of their section's union, discriminated by ``type``. Only shapes and types are
checked here; references, parameters and the elements' own checks are the builder's
(:mod:`.build`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, create_model

from ..._core.errors import ModelError
from ...elements.registry import ELEMENT_TYPES, element_types
from ...elements.schema import FileEntry, Number, Real, file_types

__all__ = [
    "IDENTIFIER",
    "SECTIONS",
    "TAGGED",
    "FileSchema",
    "GravityEntry",
    "Header",
    "Number",
    "Real",
    "Section",
    "Strict",
    "file_schema",
]

#: the names a model file may give (model, coordinates, parameters, points, bodies, ...)
IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

#: the tagged sections and the element family of their entries
TAGGED = {
    "constraints": "constraint",
    "actuators": "actuator",
    "outputs": "output",
    "forces": "force",
}

#: the element sections in the order of the format: the order of the schema's keys (its
#: first error) and of the elements in the model. A section that an inertial element type
#: declares and this tuple does not name follows them, in the order of the registry.
SECTIONS = (
    "point_masses",
    "bodies",
    "spatial_bodies",
    "constraints",
    "actuators",
    "outputs",
    "forces",
    "coordinate_inertias",
    "winches",
)


class Strict(BaseModel):
    """The base of the fixed sections: unknown keys refused, frozen."""

    model_config = ConfigDict(extra="forbid", strict=False, frozen=True)


class Header(Strict):
    name: str = Field(min_length=1)
    coordinates: list[str] = Field(min_length=1)
    axes: list[str] = Field(default_factory=lambda: ["x", "z"], min_length=1)
    description: str = ""


class GravityEntry(Strict):
    g: Number = 9.81
    axis: str = "z"
    #: the acceleration vector, one component per axis (m/s^2), instead of ``g``, ``axis``
    vector: list[Number] | None = None


@dataclass(frozen=True)
class Section:
    """One element section of the format: its table name, the family of its elements and
    its entry schemas by ``type`` tag (``""`` for an untagged, inertial section) with the
    element class of each."""

    name: str
    family: str
    entries: dict[str, tuple[type[FileEntry], type]]

    @property
    def tags(self) -> tuple[str, ...]:
        return tuple(t for t in self.entries if t)


@dataclass(frozen=True)
class FileSchema:
    """The schema of a model file for the element types registered now."""

    #: the pydantic model of a whole file
    model: type[BaseModel]
    #: the element sections, in the order of the format
    sections: tuple[Section, ...]

    def section(self, name: str) -> Section | None:
        return next((s for s in self.sections if s.name == name), None)


def _tagged(tag: str, schema: type[FileEntry]) -> type[FileEntry]:
    """``schema`` with the key ``type = tag`` (the discriminator of its section's union)."""
    return create_model(
        f"{schema.__qualname__.replace('.', '_')}_{tag}",
        __base__=schema,
        __module__=schema.__module__,
        type=(Literal[tag], ...),
    )


def _sections() -> tuple[Section, ...]:
    found: dict[str, Section] = {}

    def add(section: str, family: str, tag: str, schema: type[FileEntry], cls: type) -> None:
        sec = found.setdefault(section, Section(section, family, {}))
        if sec.family != family or tag in sec.entries:
            other = sec.entries[tag][1].__name__ if tag in sec.entries else sec.family
            what = f"type {tag!r} of [{section}]" if tag else f"section [{section}]"
            raise ModelError(
                f"{cls.__name__}: model-file {what} is already declared by {other}; expected "
                "a tag or section of its own"
            )
        sec.entries[tag] = (schema, cls)

    for cls in element_types("inertial").values():
        section = getattr(cls, "file_section", None)
        if section:
            add(section, "inertial", "", cls.File, cls)
    for section, family in TAGGED.items():
        for cls in element_types(family).values():
            for tag, schema in file_types(cls).items():
                add(section, family, tag, _tagged(tag, schema), cls)
    rank = {s: k for k, s in enumerate(SECTIONS)}
    return tuple(sorted(found.values(), key=lambda s: rank.get(s.name, len(rank))))


def _field(sec: Section) -> tuple[Any, Any]:
    if sec.tags:
        members = tuple(schema for schema, _ in sec.entries.values())
        entry: Any = Annotated[Union[members], Field(discriminator="type")]  # noqa: UP007
    else:
        entry = sec.entries[""][0]
    return dict[str, entry], Field(default_factory=dict)


#: (registry state, schema) of the last call
_CACHE: list[tuple[tuple, FileSchema]] = []


def file_schema() -> FileSchema:
    """The schema of a model file for the element types registered now (built when the
    registry changes, e.g. when a module defines a new element type)."""
    state = tuple(ELEMENT_TYPES.items())
    if _CACHE and _CACHE[0][0] == state:
        return _CACHE[0][1]
    sections = _sections()
    model = create_model(
        "ModelFileSchema",
        __base__=Strict,
        __module__=__name__,
        model=(Header, ...),
        parameters=(dict[str, Real], Field(default_factory=dict)),
        gravity=(GravityEntry, Field(default_factory=GravityEntry)),
        points=(dict[str, list[Number]], Field(default_factory=dict)),
        **{s.name: _field(s) for s in sections},
        reference_pose=(dict[str, Real] | None, None),
    )
    schema = FileSchema(model, sections)
    _CACHE[:] = [(state, schema)]
    return schema
