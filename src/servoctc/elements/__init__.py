"""Model elements: points, inertial elements, constraints, actuators and outputs.

Each family has a base class in :mod:`servoctc.elements.base` whose
docstring is the contract a new element implements.
"""

from .actuators import Cable, LinearDrive, Thruster
from .base import ActuatorElement, ConstraintElement, InertialElement, Kinematics, OutputElement
from .constraints import NaturalConstraints3D, RigidDistance
from .forces import CoordinateForce, CoordinateInertia, ForceElement, SpringDamper, Winch, WinchRope
from .gravity import Gravity
from .inertia import PointMass
from .outputs import BodyAxisComponent, BodyYaw, Coordinate, FunctionOutput, LinearOutput
from .points import Point
from .rigid_body_2d import RigidBody2D
from .rigid_body_3d import RigidBody3D

# isort: split
# after the bodies: the joints' registration (and so the order of known types in
# messages) follows theirs
from .joints import JointAngle, JointAngleRate, JointArmature, JointSpringDamper, JointTorque
from .joints_3d import BallJoint3D, RevoluteJoint3D

# isort: split
# last: a newer constraint type registers after the older ones (file tags, messages)
from .coincidence import PointCoincidence

__all__ = [
    "ActuatorElement",
    "BallJoint3D",
    "BodyAxisComponent",
    "BodyYaw",
    "Cable",
    "ConstraintElement",
    "Coordinate",
    "CoordinateForce",
    "CoordinateInertia",
    "ForceElement",
    "FunctionOutput",
    "Gravity",
    "InertialElement",
    "JointAngle",
    "JointAngleRate",
    "JointArmature",
    "JointSpringDamper",
    "JointTorque",
    "Kinematics",
    "LinearDrive",
    "LinearOutput",
    "NaturalConstraints3D",
    "OutputElement",
    "Point",
    "PointCoincidence",
    "PointMass",
    "RevoluteJoint3D",
    "RigidBody2D",
    "RigidBody3D",
    "RigidDistance",
    "SpringDamper",
    "Thruster",
    "Winch",
    "WinchRope",
]
