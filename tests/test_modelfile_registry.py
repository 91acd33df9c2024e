"""Model files find the element types in the element registry: a type defined outside
servoctc (here, in this test module) is written in model files with no change to
``servoctc.model.file``, and an unknown ``type`` tag is a one-line error naming the tag
and the known ones."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np
import pytest

from servoctc import ModelError
from servoctc.elements import ActuatorElement, Cable, LinearOutput
from servoctc.elements.registry import ELEMENT_TYPES
from servoctc.elements.schema import FileContext, FileEntry, Number
from servoctc.model import Model
from servoctc.model.file import model_file_from_dict, model_from_dict
from servoctc.model.file.schema import file_schema


def drive_and_bob() -> dict:
    """A cart ``C`` on a rail and a free point mass ``P`` (coordinates xc, x, z)."""
    return {
        "model": {"name": "m", "coordinates": ["xc", "x", "z"]},
        "points": {"C": ["xc", 0.0], "P": ["x", "z"]},
        "point_masses": {"cart": {"point": "C", "mass": 2.0}, "bob": {"point": "P", "mass": 0.5}},
        "actuators": {"F": {"type": "linear_drive", "coordinate": "xc"}},
        "outputs": {"x_cart": {"type": "coordinate", "coordinate": "xc"}},
    }


@pytest.fixture
def point_force():
    """A new actuator type: a force of fixed world direction at a point, with its
    model-file tag ``point_force``; removed from the registry afterwards."""

    @dataclass(frozen=True)
    class PointForce(ActuatorElement):
        """``u`` (N) along the unit vector of ``direction`` (world components) at
        ``point``: ``H[:, k] = J_point^T d``."""

        point: str
        direction: tuple[float, ...]
        name: str = ""

        def __post_init__(self) -> None:
            if not any(self.direction):
                raise ModelError(
                    f"PointForce {self.name!r}: direction={self.direction} is invalid; "
                    "expected a non-zero direction"
                )

        def column(self, kin):
            d = np.asarray(self.direction) / np.linalg.norm(self.direction)
            return ca.mtimes(kin.point_jacobian(self.point).T, ca.DM(d))

        def describe(self) -> dict:
            return {"type": "PointForce", "name": self.name, "point": self.point}

        class File(FileEntry):
            point: str
            direction: list[Number]

            def element(self, ctx: FileContext) -> PointForce:
                d = ctx.vector("direction", self.direction, len(ctx.axes))
                return ctx.make(PointForce, ctx.point("point", self.point), d, name=ctx.name)

        file_types: ClassVar[dict[str, type[FileEntry]]] = {"point_force": File}

    yield PointForce
    del ELEMENT_TYPES["PointForce"]


def test_a_new_actuator_type_is_written_in_model_files(point_force, rng):
    d = drive_and_bob()
    d["actuators"]["push"] = {"type": "point_force", "point": "P", "direction": [3, "k"]}
    d["parameters"] = {"k": 4.0}
    d["outputs"]["z_bob"] = {"type": "component", "point": "P", "axis": "z"}
    mf = model_file_from_dict(d)
    push = mf.model.actuators[1]
    assert type(push) is point_force and (push.name, push.point) == ("push", "P")
    assert push.direction == (3.0, 4.0)  # the parameter resolved by the file layer
    # H = [e_xc, J_P^T d]: the unit vector (0.6, 0.8) on the coordinates (x, z) of P
    for q in rng.normal(size=(3, 3)):
        H = [[1.0, 0.0], [0.0, 0.6], [0.0, 0.8]]
        np.testing.assert_allclose(mf.model.H(q), H, rtol=0, atol=1e-15)
    # the same model written in Python
    py = Model(
        name="m",
        coordinates=("xc", "x", "z"),
        points=mf.model.points,
        bodies=mf.model.bodies,
        actuators=(mf.model.actuators[0], point_force("P", (3.0, 4.0), name="push")),
        outputs=(LinearOutput("x_cart", {"xc": 1.0}), LinearOutput("z_bob", {"P.z": 1.0})),
    )
    assert py.describe() == mf.model.describe()
    # its keys are validated by its schema, its values by the file layer and by the type
    d["actuators"]["push"]["colour"] = "red"
    with pytest.raises(ModelError, match=r"^<dict>: actuators\.push\.colour: unknown key"):
        model_from_dict(d)
    del d["actuators"]["push"]["colour"]
    d["actuators"]["push"]["direction"] = [1.0]
    with pytest.raises(ModelError) as exc:
        model_from_dict(d)
    assert str(exc.value) == (
        "<dict>: actuators.push.direction: [1.0] has 1 entries; expected 2 numbers"
    )
    d["actuators"]["push"]["direction"] = [0.0, 0]
    with pytest.raises(ModelError) as exc:
        model_from_dict(d)
    assert str(exc.value) == (
        "<dict>: actuators.push: PointForce 'push': direction=(0.0, 0.0) is invalid; "
        "expected a non-zero direction"
    )
    # an unknown tag now lists it among the known ones
    d["actuators"]["push"]["type"] = "pointforce"
    with pytest.raises(ModelError) as exc:
        model_from_dict(d)
    assert str(exc.value) == (
        "<dict>: actuators.push.type='pointforce' is invalid; expected one of "
        "'linear_drive', 'cable', 'thruster', 'joint_torque', 'point_force'"
    )


def test_the_schema_follows_the_registry(point_force):
    assert file_schema().section("actuators").entries["point_force"][1] is point_force
    del ELEMENT_TYPES["PointForce"]
    try:
        assert "point_force" not in file_schema().section("actuators").tags
    finally:
        ELEMENT_TYPES["PointForce"] = point_force


@pytest.mark.parametrize(
    ("section", "known"),
    [
        ("constraints", "'distance', 'revolute_joint', 'ball_joint', 'coincidence'"),
        ("actuators", "'linear_drive', 'cable', 'thruster', 'joint_torque'"),
        (
            "outputs",
            "'coordinate', 'component', 'difference', 'linear', 'angle', 'axis_component', 'yaw', "
            "'joint_angle', 'joint_angle_rate'",
        ),
        ("forces", "'spring_damper', 'coordinate_force', 'joint_spring_damper'"),
    ],
)
def test_an_unknown_type_tag_is_one_line_naming_the_known_tags(section, known):
    d = drive_and_bob()
    d.setdefault(section, {})["e"] = {"type": "rope", "a": "C"}
    with pytest.raises(ModelError) as exc:
        model_file_from_dict(d, source="m.toml")
    assert str(exc.value) == f"m.toml: {section}.e.type='rope' is invalid; expected one of {known}"
    d[section]["e"] = {"a": "C"}
    with pytest.raises(ModelError) as exc:
        model_file_from_dict(d, source="m.toml")
    assert str(exc.value) == f"m.toml: {section}.e: key 'type' is missing; expected one of {known}"


def test_a_tag_declared_twice_is_refused():
    @dataclass(frozen=True)
    class Rope(ActuatorElement):  # tagged like Cable
        a: str
        name: str = ""

        def column(self, kin):
            return ca.SX.zeros(kin.q.shape[0])

        def describe(self) -> dict:
            return {"type": "Rope", "name": self.name}

        file_types: ClassVar[dict[str, type[FileEntry]]] = {"cable": Cable.File}

    try:
        with pytest.raises(ModelError) as exc:
            model_from_dict(drive_and_bob())
        assert str(exc.value) == (
            "Rope: model-file type 'cable' of [actuators] is already declared by Cable; "
            "expected a tag or section of its own"
        )
    finally:
        del ELEMENT_TYPES["Rope"]
    assert model_from_dict(drive_and_bob()).input_names == ("F",)
