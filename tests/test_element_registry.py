"""The element registry finds every element type by its description's type name."""

import pytest

import servoctc.elements as el
from servoctc import ModelError
from servoctc.elements.registry import ELEMENT_TYPES, element_type, element_types


def test_every_public_element_class_is_registered_under_its_description_type():
    public = [
        getattr(el, n)
        for n in el.__all__
        if isinstance(getattr(el, n), type)
        and not getattr(getattr(el, n), "__abstractmethods__", ())
        and n != "Kinematics"
    ]
    assert public
    for cls in public:
        assert ELEMENT_TYPES[cls.__name__] is cls


def test_descriptions_name_the_registered_type():
    assert element_type(el.Cable("F", "A", "B").describe()["type"]) is el.Cable
    assert element_type(el.Point("A", (0.0, 0.0)).describe()["type"]) is el.Point


def test_families_partition_the_types():
    fams = {c.family for c in ELEMENT_TYPES.values()}
    assert fams == {"inertial", "constraint", "actuator", "output", "force", "point", "gravity"}
    assert set(element_types("actuator")) == {"Cable", "LinearDrive", "Thruster", "JointTorque"}


def test_an_unknown_type_is_an_error_naming_the_known_ones():
    with pytest.raises(ModelError, match=r"unknown actuator element type 'Rocket'.*Cable, "):
        element_type("Rocket", family="actuator")
    with pytest.raises(ModelError, match="unknown output element type 'Cable'"):
        element_type("Cable", family="output")


def test_a_subclass_is_registered_with_or_without_slots():
    """A plain (not slots) dataclass element is registered as a slots one is, and the
    family bases themselves are not element types."""
    from dataclasses import dataclass

    import casadi as ca

    from servoctc.elements.base import ActuatorElement

    @dataclass(frozen=True)
    class PlainDrive(ActuatorElement):
        name: str = "u"

        def column(self, kin):
            return ca.SX.zeros(len(kin.coordinates), 1)

        def describe(self) -> dict:
            return {"type": "PlainDrive", "name": self.name}

    try:
        assert element_type("PlainDrive", family="actuator") is PlainDrive
        assert "ActuatorElement" not in ELEMENT_TYPES  # the family bases are not types
    finally:
        ELEMENT_TYPES.pop("PlainDrive", None)


def test_a_type_name_taken_by_another_class_is_refused():
    from dataclasses import dataclass

    from servoctc.elements.base import ActuatorElement

    with pytest.raises(ModelError, match=r"element type name 'Cable' is taken by "
                       r"servoctc\.elements\.actuators\.Cable; give .*another name"):  # fmt: skip

        @dataclass(frozen=True)
        class Cable(ActuatorElement):  # a user's own "Cable"
            name: str = "c"

            def column(self, kin):  # pragma: no cover - never built
                raise NotImplementedError

            def describe(self) -> dict:  # pragma: no cover
                return {"type": "Cable", "name": self.name}

    assert ELEMENT_TYPES["Cable"] is el.Cable
