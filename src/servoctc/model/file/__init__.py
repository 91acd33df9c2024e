r"""Models as data: a declarative TOML model format, validated and built into a Model.

A model file describes the elements of :mod:`servoctc.elements` by name; this
package only validates it (pydantic, unknown keys rejected) and builds the
:class:`~servoctc.Model` from the existing element classes, so a file and
the equivalent Python constructor give the same symbolic model. The element sections
and ``type`` tags are those the element types declare (:mod:`servoctc.elements.schema`),
found in the element registry: a new element type is written in files without a change
here. :mod:`.schema` assembles the schema, :mod:`.messages` turns a validation error into
one line, :mod:`.build` resolves the references and builds the model, :mod:`.read` reads
files. The format is
documented with a full example in ``docs/models.md``; in short::

    [model]                          # required
    name = "pendulum_on_a_drive"
    coordinates = ["x", "z"]         # descriptor coordinates q, m, in order
    axes = ["x", "z"]                # optional, the vertical plane (z up) by default
    description = "..."              # optional

    [parameters]                     # optional named numbers; any numeric field may
    m = 1.5                          # name one instead of giving a number, and
    L = 1.0                          # load_model(..., parameters={"m": 2}) overrides it

    [gravity]                        # optional, default g = 9.81 m/s^2 along -z
    g = 9.81

    [points]                         # name = one component per axis: a coordinate
    A = [0.0, 0.0]                   # name, a number (m) or a parameter name
    P = ["x", "z"]

    [point_masses.bob]               # PointMass
    point = "P"
    mass = "m"

    [bodies.SU]                      # RigidBody2D (adds its constraint "SU.length")
    first = "P3"
    second = "P4"
    length = 0.4
    mass = 9.3
    com = [0.2, 0.05]
    inertia = 0.4
    inertia_about = "com"            # or "first_point"; required
    zbar_side = "right"              # or "left" (default)
    local_points = { T = [0.2, -0.05] }   # referred to as "SU.T"; "SU.C" is the CoG

    [spatial_bodies.SU]              # RigidBody3D (axes x, y, z; adds "SU.rigid", 6 rows)
    points = ["A1", "A2", "A3"]      # three declared points (the basic points)
    vector = ["e3x", "e3y", "e3z"]   # the coordinates of a body-fixed unit vector
    points_local = [[0.2, 0, 0], [-0.1, 0.1732, 0], [-0.1, -0.1732, 0]]
    vector_local = [0, 0, 1]
    mass = 9.3
    com = [0, 0, -0.05]              # local frame, m
    inertia = [0.4, 0.4, 0.7]        # about the CoG, local axes: 3 moments or a 3 x 3 tensor
    local_points = { O = [0, 0, 0] }

    [constraints.rod]                # geometric constraints
    type = "distance"
    first = "A"
    second = "P"
    length = "L"

    [actuators.F]                    # the inputs u, in file order
    type = "linear_drive"            # also "cable" (a, b) and "thruster"
    coordinate = "x"                 #   (body, point, direction: 2 or 3 local components)

    [outputs.x]                      # the servo-constraint outputs g(q), in file order
    type = "coordinate"              # also "component" (point, axis), "difference"
    coordinate = "x"                 #   (first, second, axis), "linear" (terms, offset)
                                     #   and "angle" (first, second); spatial: "axis_component"
                                     #   (body, direction, axis) and "yaw" (body)
    [forces.spring]                  # force elements Q_f(q, qdot), optional
    type = "spring_damper"           # a, b, stiffness, rest_length, damping (default 0)
    a = "A"                          # also "coordinate_force": coordinate, stiffness,
    b = "P"                          #   damping, force, rest (each default 0)
    stiffness = 100.0
    rest_length = 1.0

    [coordinate_inertias.rotor]      # CoordinateInertia: M[k, k] += inertia, optional
    coordinate = "x"
    inertia = 0.1

    [winches.hoist]                  # Winch: drum angle coordinate, rope a -> b of
    drum = "beta"                    #   length radius * beta (constraint "hoist.rope"),
    a = "C"                          #   drum inertia; its torque is a linear_drive on
    b = "L"                          #   the drum coordinate
    radius = 0.1
    inertia = 0.1

    [reference_pose]                 # optional: a pose q (one number per coordinate)
    x = 0.0                          #   used by `servoctc model show`
    z = -1.0

Element names are the table keys. Points are referred to by name, body points
as ``"<body>.<local point>"`` and a body's centre of mass as ``"<body>.C"``.
Every error names the file, the key path, the value and what was expected
(:class:`~servoctc._core.errors.ModelError`).
"""

from .build import ModelFile
from .read import load_model, model_file_from_dict, model_from_dict, read_model_file
from .schema import IDENTIFIER, Number, Real

__all__ = [
    "IDENTIFIER",
    "ModelFile",
    "Number",
    "Real",
    "load_model",
    "model_file_from_dict",
    "model_from_dict",
    "read_model_file",
]
