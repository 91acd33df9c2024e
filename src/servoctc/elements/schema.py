"""How an element type is written in a model file: its entry's schema and its builder.

An element class that model files can name declares, in its own module
(:mod:`servoctc.model.file` iterates the registry, :mod:`servoctc.elements.registry`, and
keeps no list of element types):

* ``file_types`` -- for the tagged families (constraints, actuators, outputs, forces):
  the ``type`` tags it is written as, each with the schema of the entry's other keys,
  e.g. ``{"cable": Cable.File}`` for ``[actuators.T] type = "cable"``; or
* ``file_section`` -- for an inertial element, the table whose entries it is, e.g.
  ``"point_masses"`` for ``[point_masses.bob]``, with its schema ``File``.

A schema is a :class:`FileEntry` (pydantic, unknown keys rejected); its
:meth:`~FileEntry.element` builds the element from the validated entry with a
:class:`FileContext`, which resolves what only the file knows: parameter names, point,
coordinate, axis and body references, and the key path of every message. The range of a
number is stated where it is resolved (``ctx.positive("mass", self.mass, "a mass > 0
(kg)")``), so that the message can show the parameter's name; the element's own checks
(two distinct points, a positive definite mass matrix) are made once, by its constructor,
and ``ctx.make`` prefixes their message with the key path.

An element type without these attributes is not written in model files.
(:class:`~servoctc.elements.FunctionOutput` takes a Python callable; it declares one tag,
``angle``, the output that model files build as a FunctionOutput of
:class:`~servoctc.elements.outputs.LineAngle`.)

A new type is written in files with no change to :mod:`servoctc.model.file`; the files it
touches are its own module (and :mod:`servoctc.elements` to export it).
"""

from __future__ import annotations

from typing import Any, Protocol

from pydantic import BaseModel, ConfigDict, StrictFloat, StrictInt, StrictStr

from .._core.errors import ModelError

__all__ = ["FileContext", "FileEntry", "Number", "Real", "file_types"]

#: a number, or the name of a ``[parameters]`` entry
Number = StrictFloat | StrictInt | StrictStr
#: a number
Real = StrictFloat | StrictInt


class FileEntry(BaseModel):
    """The schema of one element's entry in a model file (its keys besides ``type``)."""

    model_config = ConfigDict(extra="forbid", strict=False, frozen=True)

    def element(self, ctx: FileContext) -> Any:
        """The element this entry describes, its references resolved by ``ctx``."""
        raise NotImplementedError(f"{type(self).__name__} builds no element")


class FileContext(Protocol):
    """What a :class:`FileEntry` may ask while it builds its element (one entry at a time).

    ``key`` arguments are relative to the entry (``"a"``, ``"points[1]"``); every error is a
    :class:`~servoctc.ModelError` naming the file, the full key path, the value and what
    was expected."""

    #: the element's name (its table key) and key path (``"actuators.T"``)
    name: str
    key: str
    #: the model's axes, ``("x", "z")`` for the vertical plane
    axes: tuple[str, ...]

    def fail(self, message: str, key: str = "") -> ModelError:
        """The error ``<file>: <entry key>[.<key>]: <message>`` (to raise)."""
        ...

    def number(self, key: str, value: Number) -> float:
        """A finite number, or the value of the parameter ``value`` names."""
        ...

    def positive(self, key: str, value: Number, what: str) -> float:
        """:meth:`number`, refused unless > 0 (``what``: e.g. ``"a mass > 0 (kg)"``)."""
        ...

    def nonnegative(self, key: str, value: Number, what: str) -> float:
        """:meth:`number`, refused unless >= 0."""
        ...

    def vector(self, key: str, value: list[Number], length: int) -> tuple[float, ...]:
        """``length`` numbers."""
        ...

    def coordinate(self, key: str, name: str) -> str:
        """A coordinate of the model."""
        ...

    def point(self, key: str, ref: str, *, declared: bool = False) -> str:
        """A point reference (``"P"``, ``"<body>.<local point>"``, ``"<body>.C"``);
        ``declared``: only a point of ``[points]``."""
        ...

    def axis(self, key: str, name: str) -> str:
        """An axis of the model."""
        ...

    def quantity(self, key: str, ref: str) -> str:
        """A coordinate or ``"<point>.<axis>"``."""
        ...

    def ident(self, key: str, name: str) -> str:
        """A name that reaches generated code: an identifier."""
        ...

    def body(self, key: str, name: str) -> tuple[str, ...]:
        """A rigid body of the file (an entry with ``local_points``); its local points."""
        ...

    def make(self, cls: Any, *args: Any, **kwargs: Any) -> Any:
        """``cls(*args, **kwargs)``; its :class:`~servoctc.ModelError` prefixed with the
        entry's key path."""
        ...


def file_types(cls: type) -> dict[str, type[FileEntry]]:
    """The model-file ``type`` tags of an element class with their schemas (``{}`` for one
    that model files do not name)."""
    return dict(getattr(cls, "file_types", None) or {})
