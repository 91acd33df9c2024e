"""The element registry: every element type, found by the name its description carries.

Each element family's base class (:mod:`servoctc.elements.base`,
:class:`~servoctc.elements.ForceElement`) registers its concrete subclasses here when
they are defined, under the class name that :meth:`describe` writes as ``"type"``
(``"Cable"``, ``"RigidBody2D"``, ...). Layers above (model files, figures, animations,
the report, the MJCF export) iterate this table or look a type up in it instead of
keeping their own lists of element names; an unknown type is an error, never a
fall-through. A new element type is found by defining it (in its own module, imported
by :mod:`servoctc.elements`).
"""

from __future__ import annotations

from typing import Any, ClassVar

from .._core.errors import ModelError

__all__ = [
    "ELEMENT_TYPES",
    "RegisteredElement",
    "element_type",
    "element_types",
    "register_element",
]

#: type name (``describe()["type"]``) -> element class, in definition order
ELEMENT_TYPES: dict[str, type] = {}


def register_element(cls: type) -> type:
    """Register ``cls`` under its class name (a class decorator for elements that have no
    family base, such as :class:`~servoctc.elements.Point`; the family bases call it for
    every concrete subclass). The same class defined again (``dataclass(slots=True)``
    makes a second class; a module reloaded) replaces the earlier one; another class
    under a name already taken is a :class:`~servoctc.ModelError`: the name is the type
    in descriptions and result files, so two types must not share it."""
    if getattr(cls, "__abstractmethods__", None):
        return cls
    old = ELEMENT_TYPES.get(cls.__name__)
    if old is not None and _where(old) != _where(cls):
        raise ModelError(
            f"element type name {cls.__name__!r} is taken by {_where(old)}; give "
            f"{_where(cls)} another name (the name is its type in model descriptions and "
            "result files)"
        )
    ELEMENT_TYPES[cls.__name__] = cls
    return cls


def _where(cls: type) -> str:
    # module and name, not the qualified name: dataclass(slots=True) makes its second
    # class without the first one's ``<locals>`` qualification
    return f"{cls.__module__}.{cls.__name__}"


def element_type(name: Any, *, family: str | None = None) -> type:
    """The element class registered as ``name``; a :class:`~servoctc.ModelError` naming
    the known types of ``family`` (``"inertial"``, ``"constraint"``, ``"actuator"``,
    ``"output"``, ``"force"``, or any) when there is none."""
    cls = ELEMENT_TYPES.get(name) if isinstance(name, str) else None
    if cls is None or (family is not None and getattr(cls, "family", None) != family):
        known = ", ".join(sorted(element_types(family)))
        what = f"{family} element" if family else "element"
        raise ModelError(f"unknown {what} type {name!r}; expected one of: {known}")
    return cls


def element_types(family: str | None = None) -> dict[str, type]:
    """The registered element classes (of one ``family``), by type name."""
    return {
        k: c
        for k, c in ELEMENT_TYPES.items()
        if family is None or getattr(c, "family", None) == family
    }


class RegisteredElement:
    """The root of the element family bases (:class:`~servoctc.elements.InertialElement`,
    ...): every concrete subclass is registered when it is defined; ``family`` names the
    family (set by each base)."""

    family: ClassVar[str]

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        if "family" in cls.__dict__:  # a family base, not an element type
            return
        register_element(cls)
