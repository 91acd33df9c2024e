"""Spatial joints between RigidBody3D bodies (servoctc.elements.joints_3d) and the joint
elements about them, on a hand-built spatial tree: an arm hinged on the ground about z, a
pendulum hinged at an offset point of the arm (its own origin made to coincide with the
arm's local point: three rows, and two for the axis), and a branch on a ball joint at
another point of the arm.

* the joint angle against an analytic rotation, and against MuJoCo's hinge angle of the
  MJCF export (its zero and sign: right-handed about the axis, zero where the references
  agree);
* JointTorque, JointSpringDamper and JointArmature by their power and kinetic energy;
* the MJCF export of the tree (a hinge and a ball on offset anchors, a branch) moves as
  servoctc's Baumgarte plant (<= 1e-6 m over 1 s);
* the model file builds the same model; what is not a spatial joint is refused by name.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import servoctc as sc
from servoctc.elements import (
    BallJoint3D,
    JointAngle,
    JointArmature,
    JointSpringDamper,
    JointTorque,
    Point,
    RevoluteJoint3D,
    RigidBody3D,
    RigidDistance,
)
from servoctc.model import Model


def _c(p: str) -> tuple[str, str, str]:
    return (f"x_{p}", f"y_{p}", f"z_{p}")


ARM = RigidBody3D(
    "arm",
    ("O", "A", "A2"),
    ("uxa", "uya", "uza"),
    ((0, 0, 0), (0.25, 0, 0), (0, 0.1, 0)),
    (0, 0, 1),
    0.3,
    (0.12, 0, 0),
    (1e-4, 2e-3, 2e-3),
    local_points={"h1": (0.25, 0.0, 0.02), "h2": (0.1, 0.0, -0.03)},
)
PEND = RigidBody3D(
    "pend",
    ("P", "B", "B2"),
    ("uxp", "uyp", "uzp"),
    ((0, 0, 0), (0, 0, -0.3), (0, 0.05, 0)),
    (1, 0, 0),
    0.1,
    (0, 0.01, -0.15),
    (8e-4, 8e-4, 1e-5),
)
LEG = RigidBody3D(
    "leg",
    ("Q", "C", "C2"),
    ("uxl", "uyl", "uzl"),
    ((0, 0, 0), (0, 0, -0.2), (0.05, 0, 0)),
    (0, 1, 0),
    0.2,
    (0.01, 0, -0.1),
    (7e-4, 7e-4, 2e-5),
)
OWN = ("A", "A2", "P", "B", "B2", "Q", "C", "C2")
COORDS = tuple(c for p in OWN for c in _c(p)) + ARM.vector + PEND.vector + LEG.vector


def tree_model(*, outputs=(), armature: float = 0.002) -> Model:
    return Model(
        name="spatial_tree",
        coordinates=COORDS,
        points=(Point("O", (0.0, 0.0, 0.5)), *(Point(p, _c(p)) for p in OWN)),
        bodies=(ARM, PEND, LEG, JointArmature("rotor", "arm", inertia=armature)),
        constraints=(
            RevoluteJoint3D("base", "arm", None, point="O", axis_a=(0, 0, 1)),
            RevoluteJoint3D("swing", "pend", "arm", point="P", anchor="arm.h1", axis_a=(1, 0, 0)),
            BallJoint3D("knee", "leg", "arm", point="Q", anchor="arm.h2"),
        ),
        actuators=(
            JointTorque("arm", None, name="tau_base"),
            JointTorque("pend", "arm", name="tau_swing", gear=0.5),
        ),
        outputs=outputs,
        forces=(
            JointSpringDamper("k_swing", "pend", "arm", stiffness=0.2, damping=0.01, rest=0.1),
        ),
        axes=("x", "y", "z"),
    )


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def _pose(alpha: float, beta: float, Rleg: np.ndarray) -> np.ndarray:
    """Natural coordinates of the arm turned by ``alpha`` about z, the pendulum by ``beta``
    about the arm's x axis (at its anchor), the leg by ``Rleg`` in the arm's frame."""
    O = np.array([0.0, 0.0, 0.5])
    Ra = _rot("z", alpha)
    pts = {"A": O + Ra @ [0.25, 0, 0], "A2": O + Ra @ [0, 0.1, 0]}
    Rp = Ra @ _rot("x", beta)
    P = O + Ra @ np.array([0.25, 0, 0.02])
    pts.update(P=P, B=P + Rp @ [0, 0, -0.3], B2=P + Rp @ [0, 0.05, 0])
    Rl = Ra @ Rleg
    Q = O + Ra @ np.array([0.1, 0, -0.03])
    pts.update(Q=Q, C=Q + Rl @ [0, 0, -0.2], C2=Q + Rl @ [0.05, 0, 0])
    q = [x for p in OWN for x in pts[p]]
    return np.array(q + list(Ra @ [0, 0, 1]) + list(Rp @ [1, 0, 0]) + list(Rl @ [0, 1, 0]))


def test_the_joint_angle_is_the_rotation_about_the_axis():
    md = tree_model(outputs=(JointAngle("base", "arm"), JointAngle("swing", "pend", "arm")))
    assert (md.n, md.m, md.dof) == (33, 28, 5)
    for alpha, beta in ((0.3, -0.7), (2.9, 1.4), (-2.0, 3.0)):
        q = _pose(alpha, beta, _rot("x", 0.4) @ _rot("z", -0.9))
        assert np.abs(md.phi(q)).max() < 1e-14
        np.testing.assert_allclose(md.g(q), [alpha, beta], rtol=0, atol=1e-14)
    # an offset: the angle less it, wrapped to (-pi, pi]
    md = tree_model(outputs=(JointAngle("s", "pend", "arm", offset=3.0),))
    assert float(md.g(_pose(0.0, -3.0, np.eye(3)))[0]) == pytest.approx(0.283185307, abs=1e-9)


mujoco = pytest.importorskip("mujoco")


def _states(md, seed: int, k: int = 3):
    """States on the constraints: MuJoCo's random poses and velocities of the export,
    through its map."""
    ex = sc.plants.to_mjcf(md)
    m = mujoco.MjModel.from_xml_string(ex.xml)
    rng = np.random.default_rng(seed)
    for _ in range(k):
        qpos = np.array(m.qpos0)
        mujoco.mj_integratePos(m, qpos, rng.normal(size=m.nv), 1.0)
        qvel = rng.normal(size=m.nv)
        q, qd = ex.coordinates.from_mujoco(qpos, qvel)
        yield m, qpos, qvel, q, qd


def test_the_exported_hinges_are_the_joint_angles():
    md = tree_model(outputs=(JointAngle("base", "arm"), JointAngle("swing", "pend", "arm")))
    for m, qpos, qvel, q, qd in _states(md, 0):
        md.check_state(q, qd, tol=1e-12)
        for k, name in enumerate(("base", "swing")):
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            want = math.remainder(qpos[m.jnt_qposadr[j]], 2 * math.pi)
            assert float(md.g(q)[k]) == pytest.approx(want, abs=1e-12)
            assert float((md.g_q(q) @ qd)[k]) == pytest.approx(qvel[m.jnt_dofadr[j]], abs=1e-12)


def test_torque_spring_damper_and_armature_by_power_and_energy():
    md = tree_model(outputs=(JointAngle("base", "arm"), JointAngle("swing", "pend", "arm")))
    bare = tree_model(armature=1e-30)
    for _, _, _, q, qd in _states(md, 1):
        theta, rate = md.g(q), md.g_q(q) @ qd
        # the power of the inputs: gear * u * theta_dot for each joint
        u = np.array([0.7, -1.3])
        assert float(qd @ md.H(q) @ u) == pytest.approx(
            0.7 * rate[0] + 0.5 * -1.3 * rate[1], rel=1e-12
        )
        # the spring-damper's power: -(k (theta - rest) + c theta_dot) theta_dot
        tau = -0.2 * (theta[1] - 0.1) - 0.01 * rate[1]
        assert float(qd @ md.Q_f(q, qd)) == pytest.approx(tau * rate[1], rel=1e-12)
        # the rotor's kinetic energy J theta_dot^2 / 2 on the base's hinge
        extra = 0.5 * qd @ (md.M - bare.M) @ qd
        assert extra == pytest.approx(0.5 * 0.002 * rate[0] ** 2, rel=1e-10)


def test_the_mjcf_export_of_a_spatial_tree_moves_as_servoctc():
    md = tree_model()
    plant = sc.plants.MujocoPlant(md)
    ours = sc.BaumgartePlant(md, backend="vm")
    xml = plant.export.xml
    assert 'type="ball" pos="0.0 0.0 0.0"' in xml and '<joint name="swing" type="hinge"' in xml
    (_, _, _, q, qd), *_ = _states(md, 2, 1)
    qa, qda = q.copy(), qd.copy()
    err = 0.0
    for k in range(1000):
        u = np.array([0.2 * math.sin(3e-3 * k), 0.05 * math.cos(5e-3 * k)])
        q, qd = ours.step(q, qd, u, 1e-3)
        qa, qda = plant.step(qa, qda, u, 1e-3)
        pa, pb = md.positions(q), md.positions(qa)
        err = max(err, max(float(np.abs(pa[r] - pb[r]).max()) for r in md.point_names))
    assert err <= 1e-6, err


def test_the_model_file_builds_the_same_spatial_tree(tmp_path):
    import tomli_w

    from servoctc.model.file import read_model_file

    md = tree_model()
    body = {}
    for b in (ARM, PEND, LEG):
        d = b.describe()
        body[b.name] = {
            k: d[k]
            for k in ("points", "vector", "points_local", "vector_local", "mass", "com", "inertia")
        }
        if d["local_points"]:
            body[b.name]["local_points"] = d["local_points"]
    data = {
        "model": {"name": "spatial_tree", "coordinates": list(COORDS), "axes": ["x", "y", "z"]},
        "points": {"O": [0.0, 0.0, 0.5], **{p: list(_c(p)) for p in OWN}},
        "spatial_bodies": body,
        "joint_armatures": {"rotor": {"body_a": "arm", "inertia": 0.002}},
        "constraints": {
            "base": {"type": "revolute_joint", "body_a": "arm", "point": "O", "axis_a": [0, 0, 1]},
            "swing": {
                "type": "revolute_joint",
                "body_a": "pend",
                "body_b": "arm",
                "point": "P",
                "anchor": "arm.h1",
                "axis_a": [1, 0, 0],
            },
            "knee": {
                "type": "ball_joint",
                "body_a": "leg",
                "body_b": "arm",
                "point": "Q",
                "anchor": "arm.h2",
            },
        },
        "actuators": {
            "tau_base": {"type": "joint_torque", "body_a": "arm"},
            "tau_swing": {"type": "joint_torque", "body_a": "pend", "body_b": "arm", "gear": 0.5},
        },
        "forces": {
            "k_swing": {
                "type": "joint_spring_damper",
                "body_a": "pend",
                "body_b": "arm",
                "stiffness": 0.2,
                "damping": 0.01,
                "rest": 0.1,
            }
        },
    }
    (tmp_path / "tree.toml").write_text(tomli_w.dumps(data))
    mf = read_model_file(tmp_path / "tree.toml").model
    np.testing.assert_array_equal(mf.M, md.M)
    assert mf.describe()["constraints"] == md.describe()["constraints"]
    q = _pose(0.4, -0.3, _rot("z", 0.5))
    np.testing.assert_array_equal(mf.phi(q), md.phi(q))
    np.testing.assert_array_equal(mf.H(q), md.H(q))


def test_what_is_not_a_spatial_joint_is_refused_by_name():
    with pytest.raises(
        sc.ModelError,
        match=r"JointAngle 'x': no revolute joint \(RevoluteJoint3D\) of body 'leg' on 'arm'",
    ):
        tree_model(outputs=(JointAngle("x", "leg", "arm"),))
    with pytest.raises(
        sc.ModelError, match="anchor='A' moves; a joint to the ground needs a fixed point"
    ):
        Model(
            coordinates=COORDS[:6] + ARM.vector,
            points=(Point("O", (0.0, 0.0, 0.5)), Point("A", _c("A")), Point("A2", _c("A2"))),
            bodies=(ARM,),
            constraints=(RevoluteJoint3D("j", "arm", None, point="O", anchor="A"),),
            actuators=(),
            axes=("x", "y", "z"),
        )
    with pytest.raises(
        sc.ModelError, match=r"RevoluteJoint3D .j.: reference_a=.* is along the axis"
    ):
        RevoluteJoint3D("j", "arm", None, point="O", axis_a=(0, 0, 1), reference_a=(0, 0, 2))
    with pytest.raises(sc.ModelError, match="is not a spatial rigid body of the model"):
        Model(
            coordinates=("x", "z"),
            points=(Point("P", ("x", "z")),),
            bodies=(sc.elements.PointMass("m", "P", 1.0),),
            constraints=(RevoluteJoint3D("j", "m", None, point="P"),),
            actuators=(),
        )
    # a loop (the leg also held at its foot by a rod to the ground) is no tree: refused
    md = Model(
        name="loop",
        coordinates=COORDS,
        points=(
            Point("O", (0.0, 0.0, 0.5)),
            Point("F", (0.1, 0.0, 0.0)),
            *(Point(p, _c(p)) for p in OWN),
        ),
        bodies=(ARM, PEND, LEG),
        constraints=(
            RevoluteJoint3D("base", "arm", None, point="O", axis_a=(0, 0, 1)),
            RevoluteJoint3D("swing", "pend", "arm", point="P", anchor="arm.h1", axis_a=(1, 0, 0)),
            BallJoint3D("knee", "leg", "arm", point="Q", anchor="arm.h2"),
            RigidDistance("C", "F", 0.3, name="tether"),
        ),
        actuators=(),
        axes=("x", "y", "z"),
    )
    with pytest.raises(sc.plants.MjcfExportError, match="RigidDistance 'tether'"):
        sc.plants.to_mjcf(md)


def test_a_spatial_tree_is_checked_drawn_animated_and_reported(tmp_path):
    """The structural check counts it; figures, the animation's scene and the report draw
    the bodies' outlines and the joints: the offset hinge and the ball branch at their
    points, with the arm's links to them from its first point O (they sit at local points
    of the arm), the driven, sprung hinge and the driven base."""
    from servoctc.elements.drawing import JointSite, model_drawables
    from servoctc.output.report import write_report
    from servoctc.output.scene import build_scene
    from servoctc.simulation import simulate

    md = tree_model(outputs=(JointAngle("base", "arm"), JointAngle("swing", "pend", "arm")))
    q0 = _pose(0.0, 0.0, np.eye(3))
    check = md.structural_check(q0)
    assert (check.dof, check.l, check.underactuation) == (5, 2, 3)
    drawn = model_drawables(md.describe())
    assert [d for d in drawn if d.kind == "joint"] == [
        JointSite("base", "revolute", "O", None, "tau_base"),
        JointSite("swing", "revolute", "P", "O", "tau_swing", "spring"),
        JointSite("knee", "ball", "Q", "O"),
    ]
    assert not [d for d in drawn if d.kind == "segment"]  # no zero-length rods
    assert {d.element for d in drawn if d.kind == "polygon"} == {"arm", "pend", "leg"}
    w = 10.0
    from servoctc.trajectories.profiles import smoothstep

    ref = sc.Reference({"base": 0.5 * smoothstep(0.1, 0.5, order=4), "swing": 0.0})
    ctrl = sc.ServoConstraintCTC(md, w * w * md.M, 2 * w * md.M, 0.01)
    res = simulate(md, ctrl, sc.BaumgartePlant(md), ref, q0=q0, t_final=0.6)
    assert res.success
    fig = res.plot("motion")
    assert len(fig.axes) >= 3
    scene = build_scene(res)
    assert scene.dim == 3 and scene.frames == len(res.t)
    assert {b["name"] for b in scene.bodies} == {"arm", "pend", "leg"}
    assert scene.links == ()
    assert [(j["name"], j["point"], j["parent"]) for j in scene.joints] == [
        ("base", "O", None),
        ("swing", "P", "O"),
        ("knee", "Q", "O"),
    ]
    # the joints at the arm's local points h1, h2, which P and Q follow
    for name, local in (("P", "arm.h1"), ("Q", "arm.h2")):
        np.testing.assert_allclose(scene.points[name], scene.points[local], atol=1e-6)
    info = write_report(res, tmp_path / "report.html")
    assert (tmp_path / "report.html").stat().st_size > 1000 and info is not None


def test_the_joint_angle_rate_of_a_spatial_hinge_is_mujocos():
    """JointAngleRate (a velocity-level output) about a RevoluteJoint3D: MuJoCo's qvel of
    the exported hinge."""
    from servoctc.elements import JointAngleRate

    md = tree_model(outputs=(JointAngleRate("w", "pend", "arm"),))
    assert md.rate_outputs == ("w",)
    for m, _, qvel, q, qd in _states(md, 5):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "swing")
        assert float(md.servo(q, qd)[0]) == pytest.approx(qvel[m.jnt_dofadr[j]], abs=1e-12)
