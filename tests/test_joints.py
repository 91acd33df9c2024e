"""Joint elements (servoctc.elements.joints) against an independent formulation: a planar
double pendulum written in joint angles by hand (its mass matrix from the links' Jacobians,
the Coriolis terms by central differences), and MuJoCo on the MJCF export."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

import servoctc as sc
from servoctc import ModelError
from servoctc.elements import (
    Gravity,
    JointAngle,
    JointArmature,
    JointSpringDamper,
    JointTorque,
    Point,
    RigidBody2D,
)
from servoctc.model.file import model_file_from_dict

L1, L2, M1, M2 = 0.8, 0.6, 1.3, 0.7
COM1, COM2 = (0.35, 0.04), (0.3, -0.05)
IC1, IC2 = 0.07, 0.03
G = 9.81
K, C, REST, ARM, GEAR1, GEAR2 = 3.0, 0.4, 0.2, 0.05, 2.0, -1.5


def _model(armature: bool = True) -> sc.Model:
    bodies = [
        RigidBody2D("link1", "O", "P1", L1, M1, COM1, IC1, "com"),
        RigidBody2D("link2", "P1", "P2", L2, M2, COM2, IC2, "com"),
    ]
    if armature:
        bodies.append(JointArmature("arm1", "link1", inertia=ARM))
    return sc.Model(
        coordinates=("x1", "z1", "x2", "z2"),
        points=(Point("O", (0.0, 0.0)), Point("P1", ("x1", "z1")), Point("P2", ("x2", "z2"))),
        bodies=bodies,
        actuators=(
            JointTorque("link1", name="tau1", gear=GEAR1),
            JointTorque("link2", "link1", name="tau2", gear=GEAR2),
        ),
        outputs=(JointAngle("th2", "link2", "link1"),),
        forces=(JointSpringDamper("spring2", "link2", "link1", K, C, REST),),
        gravity=Gravity(G),
        name="double_pendulum",
    )


def _natural(th: np.ndarray, thd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Natural coordinates of the joint angles (phi1 absolute, th2 relative)."""
    p1, p2 = th[0], th[0] + th[1]
    w1, w2 = thd[0], thd[0] + thd[1]
    P1 = L1 * np.array([math.cos(p1), math.sin(p1)])
    P2 = P1 + L2 * np.array([math.cos(p2), math.sin(p2)])
    V1 = L1 * w1 * np.array([-math.sin(p1), math.cos(p1)])
    V2 = V1 + L2 * w2 * np.array([-math.sin(p2), math.cos(p2)])
    return np.r_[P1, P2], np.r_[V1, V2]


def _rot(a: float, v: tuple[float, float]) -> np.ndarray:
    return np.array(
        [math.cos(a) * v[0] - math.sin(a) * v[1], math.sin(a) * v[0] + math.cos(a) * v[1]]
    )


def _joint_space(th: np.ndarray, thd: np.ndarray, u: np.ndarray) -> np.ndarray:
    """theta_dd of M(th) thdd + c(th, thd) = tau: the textbook Lagrange equations in the
    joint angles, written without natural coordinates."""

    def mass(t: np.ndarray) -> np.ndarray:
        p1, p2 = t[0], t[0] + t[1]
        # Jacobians d r_C / d (phi1, th2) of the two centres of mass
        dc1 = _rot(p1 + math.pi / 2, COM1)
        J1 = np.column_stack([dc1, np.zeros(2)])
        e1 = L1 * np.array([-math.sin(p1), math.cos(p1)])
        dc2 = _rot(p2 + math.pi / 2, COM2)
        J2 = np.column_stack([e1 + dc2, dc2])
        w1, w2 = np.array([1.0, 0.0]), np.array([1.0, 1.0])
        Mj = M1 * J1.T @ J1 + M2 * J2.T @ J2 + IC1 * np.outer(w1, w1) + IC2 * np.outer(w2, w2)
        return Mj + ARM * np.outer(w1, w1)

    def potential(t: np.ndarray) -> float:
        p1, p2 = t[0], t[0] + t[1]
        z1 = _rot(p1, COM1)[1]
        z2 = L1 * math.sin(p1) + _rot(p2, COM2)[1]
        return G * (M1 * z1 + M2 * z2)

    eps = 1e-6
    Mj = mass(th)
    dM = [(mass(th + eps * e) - mass(th - eps * e)) / (2 * eps) for e in np.eye(2)]
    Mdot = sum(dM[k] * thd[k] for k in range(2))
    dT = np.array([0.5 * thd @ dM[k] @ thd for k in range(2)])
    dV = np.array(
        [(potential(th + eps * e) - potential(th - eps * e)) / (2 * eps) for e in np.eye(2)]
    )
    dev = math.atan2(math.sin(th[1] - REST), math.cos(th[1] - REST))
    tau = np.array([GEAR1 * u[0], GEAR2 * u[1] - K * dev - C * thd[1]])
    return np.linalg.solve(Mj, tau - Mdot @ thd + dT - dV)


def _natural_accelerations(model: sc.Model, q, qd, u) -> np.ndarray:
    n, m = model.n, model.m
    A = np.block([[model.M, model.Phi_q(q).T], [model.Phi_q(q), np.zeros((m, m))]])
    rhs = np.r_[model.Q_g + model.Q_f(q, qd) + model.H(q) @ u, -model.gamma(q, qd)]
    return np.linalg.solve(A, rhs)[:n]


def _angle_accelerations(q, qd, qdd) -> np.ndarray:
    d1, v1, a1 = q[:2], qd[:2], qdd[:2]
    d2, v2, a2 = q[2:] - q[:2], qd[2:] - qd[:2], qdd[2:] - qdd[:2]

    def phidd(d, v, a):
        r2 = d @ d
        return (d[0] * a[1] - d[1] * a[0]) / r2 - 2 * (d[0] * v[1] - d[1] * v[0]) * (d @ v) / r2**2

    f1, f2 = phidd(d1, v1, a1), phidd(d2, v2, a2)
    return np.array([f1, f2 - f1])


STATES = [
    (np.array([-1.2, 0.7]), np.array([0.9, -1.4]), np.array([0.6, -0.3])),
    (np.array([0.4, -2.5]), np.array([-2.0, 3.0]), np.array([-1.0, 1.7])),
    (np.array([2.9, 3.0]), np.array([0.1, 0.2]), np.array([0.0, 0.0])),
]


@pytest.mark.parametrize(("th", "thd", "u"), STATES)
def test_joint_elements_match_the_double_pendulum_in_joint_angles(th, thd, u):
    model = _model()
    q, qd = _natural(th, thd)
    model.check_state(q, qd, tol=1e-12)
    qdd = _natural_accelerations(model, q, qd, u)
    np.testing.assert_allclose(
        _angle_accelerations(q, qd, qdd), _joint_space(th, thd, u), rtol=0, atol=2e-7
    )
    wrapped = math.atan2(math.sin(th[1]), math.cos(th[1]))
    assert model.g(q)[0] == pytest.approx(wrapped, abs=1e-14)
    # the torque's column: the work of tau2 on a virtual rotation of joint 2
    J = model.g_q(q)[0]
    np.testing.assert_allclose(model.H(q)[:, 1], GEAR2 * J, rtol=0, atol=1e-14)


def test_the_joint_angle_is_continuous_through_half_a_turn_of_each_body():
    """The relative angle is one atan2 of a cross and a dot product: no jump where an
    absolute angle passes +-pi."""
    model = _model(armature=False)
    vals = []
    for p1 in np.linspace(2.5, 4.0, 31):  # link1 passes pi
        q, _ = _natural(np.array([p1, 0.5]), np.zeros(2))
        vals.append(model.g(q)[0])
    np.testing.assert_allclose(vals, 0.5, rtol=0, atol=1e-13)


@pytest.mark.parametrize(("th", "thd", "u"), STATES)
def test_the_mjcf_export_of_the_joint_elements_moves_as_servoctc(th, thd, u):
    mujoco = pytest.importorskip("mujoco")
    from servoctc.plants import to_mjcf

    model = _model()
    ex = to_mjcf(model)
    assert 'armature="0.05"' in ex.xml and 'springref="0.2"' in ex.xml
    m = mujoco.MjModel.from_xml_string(ex.xml)
    d = mujoco.MjData(m)
    q, qd = _natural(th, thd)
    d.qpos[:], d.qvel[:] = ex.coordinates.to_mujoco(q, qd)
    d.ctrl[:] = u
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qacc, _joint_space(th, thd, u), rtol=0, atol=2e-7)


def test_joint_elements_in_a_model_file_build_the_same_model():
    text = f"""
[model]
name = "double_pendulum"
coordinates = ["x1", "z1", "x2", "z2"]
[points]
O = [0.0, 0.0]
P1 = ["x1", "z1"]
P2 = ["x2", "z2"]
[bodies.link1]
first = "O"
second = "P1"
length = {L1}
mass = {M1}
com = [{COM1[0]}, {COM1[1]}]
inertia = {IC1}
inertia_about = "com"
[bodies.link2]
first = "P1"
second = "P2"
length = {L2}
mass = {M2}
com = [{COM2[0]}, {COM2[1]}]
inertia = {IC2}
inertia_about = "com"
[joint_armatures.arm1]
body_a = "link1"
inertia = {ARM}
[actuators.tau1]
type = "joint_torque"
body_a = "link1"
gear = {GEAR1}
[actuators.tau2]
type = "joint_torque"
body_a = "link2"
body_b = "link1"
gear = {GEAR2}
[forces.spring2]
type = "joint_spring_damper"
body_a = "link2"
body_b = "link1"
stiffness = {K}
damping = {C}
rest = {REST}
[outputs.th2]
type = "joint_angle"
body_a = "link2"
body_b = "link1"
"""
    data = tomllib.loads(text)
    model, ref = model_file_from_dict(data).model, _model()
    th, thd, _ = STATES[0]
    q, qd = _natural(th, thd)
    np.testing.assert_array_equal(model.M, ref.M)
    np.testing.assert_array_equal(model.H(q), ref.H(q))
    np.testing.assert_array_equal(model.Q_f(q, qd), ref.Q_f(q, qd))
    np.testing.assert_array_equal(model.g(q), ref.g(q))
    chk = model.structural_check(q)
    assert (chk.dof, chk.l, chk.underactuation) == (2, 2, 1)
    data["actuators"]["tau2"]["body_b"] = "link3"
    with pytest.raises(ModelError, match=r"actuators\.tau2\.body_b: 'link3' is not a rigid body"):
        model_file_from_dict(data, source="dp.toml")


def test_an_armature_between_two_moving_bodies_is_refused_by_name():
    with pytest.raises(ModelError, match=r"JointArmature 'arm2': an armature between two moving"):
        sc.Model(
            coordinates=("x1", "z1", "x2", "z2"),
            points=(Point("O", (0.0, 0.0)), Point("P1", ("x1", "z1")), Point("P2", ("x2", "z2"))),
            bodies=(
                RigidBody2D("link1", "O", "P1", L1, M1, COM1, IC1, "com"),
                RigidBody2D("link2", "P1", "P2", L2, M2, COM2, IC2, "com"),
                JointArmature("arm2", "link2", "link1", inertia=ARM),
            ),
            actuators=(),
        )


def test_a_joint_element_on_a_point_mass_is_refused_by_name():
    with pytest.raises(ModelError, match=r"JointTorque 'tau': body='bob' is not a planar rigid"):
        sc.Model(
            coordinates=("x", "z"),
            points=(Point("B", ("x", "z")),),
            bodies=(sc.elements.PointMass("bob", "B", 1.0),),
            actuators=(JointTorque("bob", name="tau"),),
        )
