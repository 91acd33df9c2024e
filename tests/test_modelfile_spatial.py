"""Spatial model files: the built-in acroboter_spatial.toml as a dict, broken one key at a
time, gives one-line messages naming the key, the value and what was expected."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

from servoctc._core.errors import ModelError
from servoctc.elements import RigidBody3D
from servoctc.model.file import model_file_from_dict
from servoctc.model.library import builtin_model_path


@pytest.fixture(scope="module")
def spatial_dict():
    return tomllib.loads(builtin_model_path("acroboter_spatial").read_text())


def test_the_file_builds_the_same_body_as_the_python_constructor(spatial_dict):
    mf = model_file_from_dict(spatial_dict)
    su = next(b for b in mf.model.bodies if b.name == "SU")
    assert isinstance(su, RigidBody3D)
    r3 = 0.1 * np.sqrt(3)
    ref = RigidBody3D(
        "SU",
        ("A1", "A2", "A3"),
        ("e3x", "e3y", "e3z"),
        ((0.2, 0, 0), (-0.1, r3, 0), (-0.1, -r3, 0)),
        (0, 0, 1),
        9.3,
        (0, 0, -0.05),
        np.diag([0.4, 0.4, 0.7]),
        local_points={"O": (0, 0, 0)},
    )
    np.testing.assert_allclose(su.body_mass_matrix(), ref.body_mass_matrix(), atol=1e-12)
    # 3 x 3 tensor and 3 moments are the same inertia
    d = copy.deepcopy(spatial_dict)
    d["spatial_bodies"]["SU"]["inertia"] = [[0.4, 0, 0], [0, 0.4, 0], [0, 0, 0.7]]
    np.testing.assert_array_equal(model_file_from_dict(d).model.M, mf.model.M)


def test_a_spatial_body_in_a_planar_file_is_refused():
    d = {
        "model": {"name": "m", "coordinates": ["x", "z"]},
        "points": {"P": ["x", "z"]},
        "spatial_bodies": {
            "B": {
                "points": ["P", "P", "P"],
                "vector": ["x", "z", "x"],
                "points_local": [[0, 0, 0]] * 3,
                "vector_local": [0, 0, 1],
                "mass": 1.0,
                "com": [0, 0, 0],
                "inertia": [1, 1, 1],
            }
        },
    }
    with pytest.raises(ModelError, match=r"spatial_bodies.B: a spatial rigid body needs axes"):
        model_file_from_dict(d)


def _broken(d, edit):
    d = copy.deepcopy(d)
    edit(d)
    return d


CASES = [
    (
        lambda d: d["model"].update(axes=["x", "z"]),
        r"points.P1: \['x1', 'y1', 0.0\] has 3 components; expected 2 \(one per axis",
    ),
    (
        lambda d: d["spatial_bodies"]["SU"].update(points=["A1", "A2", "A9"]),
        r"spatial_bodies.SU.points\[2\]: point 'A9' is used but never defined",
    ),
    (
        lambda d: d["spatial_bodies"]["SU"].update(vector=["e3x", "e3y", "ez"]),
        r"spatial_bodies.SU.vector\[2\]: 'ez' is not a coordinate",
    ),
    (
        lambda d: d["spatial_bodies"]["SU"].update(points_local=[[0, 0, 0], [1, 0], [0, 1, 0]]),
        r"spatial_bodies.SU.points_local\[1\]: \[1, 0\] has 2 entries; expected 3 numbers",
    ),
    (
        lambda d: d["spatial_bodies"]["SU"].update(inertia=[0.1, 0.1, 0.7]),
        r"spatial_bodies.SU: RigidBody3D 'SU': inertia=.* is not a physical inertia tensor",
    ),
    (
        lambda d: d["spatial_bodies"]["SU"].update(vector_local=[1.0, 0.0, 0.0]),
        r"spatial_bodies.SU: RigidBody3D 'SU': the basic points are collinear or the vector "
        r"lies in their plane",
    ),
    (
        lambda d: d["spatial_bodies"]["SU"].update(mass=-1.0),
        r"spatial_bodies.SU.mass: -1.0 is invalid; expected a mass > 0 \(kg\)",
    ),
    (
        lambda d: d["actuators"]["F_T1"].update(direction=[1.0, 0.0]),
        r"actuators.F_T1.direction: \[1.0, 0.0\] has 2 entries; expected 3 numbers",
    ),
    (
        lambda d: d["outputs"]["yaw"].update(body="CU"),
        r"outputs.yaw.body: 'CU' is not a rigid body; bodies: \['SU'\]",
    ),
    (
        lambda d: d["outputs"]["tilt_x"].update(axis="w"),
        r"outputs.tilt_x.axis: 'w' is not an axis",
    ),
    (
        lambda d: d["spatial_bodies"]["SU"].update(colour="red"),
        r"spatial_bodies.SU.colour: unknown key",
    ),
]


@pytest.mark.parametrize(("edit", "message"), CASES)
def test_spatial_file_errors(spatial_dict, edit, message):
    with pytest.raises(ModelError, match=message):
        model_file_from_dict(_broken(spatial_dict, edit))
