"""The joints are drawn (servoctc.elements.drawing.Joint / JointSite, the scene, the
animation, the motion figure): a marker at each revolute, ball and coincidence joint, filled
where a JointTorque drives it, a spiral for a JointSpringDamper with a stiffness (a ring for
a damper alone), and the parent's link to a branch's joint. The scenes of imported MuJoCo
models hold their joints at MuJoCo's own world anchors (``MjData.xanchor``, MuJoCo's
forward kinematics of the original file, frame by frame of an open-loop run); the elastic
arm's at its analytic forward kinematics; a model without joints (the ACROBOTER) draws
exactly what it drew before."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from servoctc import ModelError
from servoctc.elements.drawing import Joint, JointSite, model_drawables
from servoctc.model.library import load_builtin
from servoctc.output.scene import JOINT_STYLES, build_scene, joint_blocks
from servoctc.simulation.result import SimulationResult

ROOT = Path(__file__).resolve().parents[1]
mujoco = pytest.importorskip("mujoco")

from tests.joint_runs import mujoco_run  # noqa: E402
from tests.test_mjcf_connect import fourbar  # noqa: E402

#: the ball joint and the second branch of a spatial tree: the torso (driven about z at
#: the world point (0, 0, 1)) carries two legs, the left one on a hinge at a basic point of
#: the torso, the right one on a ball joint at a local point of it
BRANCHED = """<mujoco model="branched">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.001" integrator="RK4"><flag contact="disable"/></option>
  <default><geom type="capsule" size="0.02" density="1000"/></default>
  <worldbody>
    <body name="torso" pos="0 0 1">
      <joint name="hip" type="hinge" axis="0 0 1"/>
      <geom fromto="0 0 0 0.4 0 0"/>
      <body name="left" pos="0.4 0.1 0">
        <joint name="jl" type="hinge" axis="1 0 0"/>
        <geom fromto="0 0 0 0 0 -0.5"/>
      </body>
      <body name="right" pos="0.4 -0.1 0">
        <joint name="jr" type="ball"/>
        <geom fromto="0 0 0 0 0 -0.5"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor name="m_hip" joint="hip"/></actuator>
</mujoco>
"""


def _acrobot() -> Path:
    dm_control = pytest.importorskip("dm_control")
    return Path(os.path.dirname(dm_control.__file__)) / "suite" / "acrobot.xml"


def _joints(scene) -> dict[str, dict]:
    return {j["name"]: j for j in scene.joints}


def _check_at_anchors(scene, anchors, where: dict[str, str], axes: list[int]) -> None:
    """Each joint of the scene (by name) at MuJoCo's anchor of its joint, every frame."""
    for name, mj_joint in where.items():
        p = scene.points[_joints(scene)[name]["point"]]
        np.testing.assert_allclose(p, anchors[mj_joint][:, axes], atol=1e-9, rtol=0)


def test_furuta_joints_at_mujoco_anchors():
    res, anchors = mujoco_run(ROOT / "examples" / "furuta.xml", qpos0=np.array([0.4, 2.5]))
    scene = build_scene(res)
    assert scene.dim == 3 and scene.frames == 51
    assert scene.joints == (
        {"name": "base", "role": "revolute", "point": "arm", "parent": None,
         "torque": "tau", "spring": "damper"},
        {"name": "swing", "role": "revolute", "point": "pendulum", "parent": None,
         "torque": None, "spring": "damper"},
    )  # fmt: skip
    _check_at_anchors(scene, anchors, {"base": "base", "swing": "swing"}, [0, 1, 2])
    # the pendulum's hinge moves on a circle of 0.2 m about the base's axis
    r = np.linalg.norm(scene.points["pendulum"][:, :2], axis=1)
    np.testing.assert_allclose(r, 0.2, atol=1e-9)
    assert np.ptp(scene.points["pendulum"][:, 0]) > 1e-3  # the arm turns under the motor
    js = scene.to_json()
    assert js["joints"] == [dict(j) for j in scene.joints]
    assert js["colors"]["joints"] == JOINT_STYLES


def test_acrobot_joints_driven_elbow_damped_shoulder():
    res, anchors = mujoco_run(_acrobot(), qpos0=np.array([0.5, 0.8]))
    scene = build_scene(res)
    j = _joints(scene)
    assert scene.dim == 2 and list(j) == ["upper_arm", "lower_arm"]
    assert j["upper_arm"]["torque"] is None and j["upper_arm"]["spring"] == "damper"
    assert j["lower_arm"]["torque"] == "elbow" and j["lower_arm"]["spring"] == "damper"
    _check_at_anchors(scene, anchors, {"upper_arm": "shoulder", "lower_arm": "elbow"}, [0, 2])
    # the shoulder is the world point (0, 2); the elbow 1 m from it
    np.testing.assert_array_equal(scene.points["upper_arm"], [[0.0, 2.0]] * scene.frames)
    d = scene.points["lower_arm"] - [0.0, 2.0]
    np.testing.assert_allclose(np.hypot(d[:, 0], d[:, 1]), 1.0, atol=1e-12)


def test_four_bar_loop_closure_and_hinges(tmp_path):
    xml = tmp_path / "fourbar.xml"
    xml.write_text(fourbar())
    res, anchors = mujoco_run(xml, t_final=0.4)
    scene = build_scene(res)
    j = _joints(scene)
    assert list(j) == ["close", "crank", "coupler", "rocker"]
    assert j["close"]["role"] == "coincidence" and j["close"]["point"] == "tip"
    assert j["crank"]["torque"] == "drive"
    assert all(j[k]["torque"] is None for k in ("close", "coupler", "rocker"))
    _check_at_anchors(
        scene, anchors, {"crank": "j_crank", "coupler": "j_coupler", "rocker": "j_rocker"}, [0, 2]
    )
    # the loop's joint: the rocker's end, 0.7 m from the rocker's hinge, on the world point
    # (MuJoCo's connect is soft: within a millimetre of it)
    d = scene.points["tip"] - scene.points["rocker"]
    np.testing.assert_allclose(np.hypot(d[:, 0], d[:, 1]), 0.7, atol=1e-12)
    assert np.abs(scene.points["tip"] - scene.points["tip"][0]).max() < 1e-3


def test_branched_tree_ball_joint_and_the_parents_link(tmp_path):
    xml = tmp_path / "branched.xml"
    xml.write_text(BRANCHED)
    res, anchors = mujoco_run(xml, t_final=0.6)
    scene = build_scene(res)
    j = _joints(scene)
    assert list(j) == ["hip", "jl", "jr"]
    assert (j["hip"]["role"], j["hip"]["torque"], j["hip"]["parent"]) == ("revolute", "m_hip", None)
    assert (j["jl"]["role"], j["jl"]["parent"]) == ("revolute", None)  # on the torso's outline
    # the right leg hangs at a local point of the torso: the torso's link to it is drawn
    assert (j["jr"]["role"], j["jr"]["point"], j["jr"]["parent"]) == ("ball", "right", "torso")
    _check_at_anchors(scene, anchors, {"hip": "hip", "jl": "jl", "jr": "jr"}, [0, 1, 2])
    # the link runs from the torso's origin (the world point (0, 0, 1)) to the ball joint,
    # |(0.4, -0.1, 0)| long, and turns with the hip
    np.testing.assert_allclose(scene.points["torso"], [[0.0, 0.0, 1.0]] * scene.frames, atol=1e-12)
    link = scene.points["right"] - scene.points["torso"]
    np.testing.assert_allclose(np.linalg.norm(link, axis=1), math.hypot(0.4, 0.1), atol=1e-9)
    assert np.ptp(np.arctan2(link[:, 1], link[:, 0])) > 1e-3
    # the old drawing: a zero-length rod from the anchor to the point; no more
    assert all(k["role"] != "rod" for k in scene.links)


def _elastic_arm_result(th1: np.ndarray, th2: np.ndarray) -> SimulationResult:
    """A result of the elastic arm through the shoulder angles ``th1`` and elbow
    deflections ``th2`` (rad), q from the arm's analytic forward kinematics."""
    model = load_builtin("elastic_arm")
    L1 = L2 = 0.5
    x1, z1 = L1 * np.cos(th1), L1 * np.sin(th1)
    x2, z2 = x1 + L2 * np.cos(th1 + th2), z1 + L2 * np.sin(th1 + th2)
    Q = np.column_stack([x1, z1, x2, z2])
    k = len(th1)
    return SimulationResult.from_states(
        model, t=np.arange(k) * 0.1, q=Q, qdot=0 * Q, qd=Q, yd=0 * Q, u=np.ones((k, 1)),
        lam_d=np.zeros((k, 1)), phis=np.zeros((k, 1)), newton_iters=np.zeros(k, dtype=int),
        newton_residual=np.zeros(k), step_time_s=np.zeros(k),
    )  # fmt: skip


def test_elastic_arm_driven_shoulder_and_spring_elbow():
    th1, th2 = np.linspace(0.0, 1.2, 7), np.linspace(0.0, -0.5, 7)
    scene = build_scene(_elastic_arm_result(th1, th2))
    assert scene.joints == (
        {"name": "O", "role": "revolute", "point": "O", "parent": None, "torque": "tau",
         "spring": None},
        {"name": "P1", "role": "revolute", "point": "P1", "parent": None, "torque": None,
         "spring": "spring"},
    )  # fmt: skip
    np.testing.assert_allclose(
        scene.points["P1"], np.column_stack([0.5 * np.cos(th1), 0.5 * np.sin(th1)]), atol=1e-12
    )
    np.testing.assert_array_equal(scene.points["O"], np.zeros((7, 2)))


def test_models_without_joints_draw_what_they_drew():
    """The ACROBOTER (one rigid body hanging on cables, no joint): no joint site, and its
    scene's JSON has exactly the keys it had before joints were drawn; the report's player
    script drops its joint blocks whole."""
    for name in ("acroboter_planar", "acroboter_spatial", "acroboter_spatial_6fans"):
        drawn = model_drawables(load_builtin(name).describe())
        assert not [d for d in drawn if d.kind == "joint"], name
    script = (ROOT / "src/servoctc/output/templates/player.js").read_text()
    plain, jointed = joint_blocks(script, False), joint_blocks(script, True)
    assert "//@@" not in plain and "//@@" not in jointed
    assert "drawJoints" not in plain and "joints" not in plain
    assert jointed.count("drawJoints(j);") == 1 and len(jointed) > len(plain)
    # a point two bodies share and a fixed body point are joints without an element: the
    # two-link arm (pushed by thrusters) has its shoulder and elbow drawn, not driven
    sites = [
        d for d in model_drawables(load_builtin("two_link_arm").describe()) if d.kind == "joint"
    ]
    assert sites == [JointSite("O", "revolute", "O"), JointSite("P1", "revolute", "P1")]


def test_acroboter_scene_json_keys_unchanged(paper_result):
    js = build_scene(paper_result, np.arange(3)).to_json()
    assert "joints" not in js and "joints" not in js["colors"]
    assert list(js) == [
        "title", "t", "points", "desired", "inputs", "cables", "links", "bodies", "masses",
        "arrows", "trace_point", "trace_desired", "ceiling_z", "bounds", "tension_max",
        "tension_clipped", "colors",
    ]  # fmt: skip


def test_declared_joints_are_checked():
    with pytest.raises(ModelError, match="a revolute joint needs a point"):
        Joint("J", "revolute")
    with pytest.raises(ModelError, match="a 'torque' needs its input"):
        Joint("J", "torque", body_a="A")
    with pytest.raises(ModelError, match="role='hinge' is not a joint role"):
        Joint("J", "hinge", "P")
    # a spring-damper with neither stiffness nor damping draws nothing
    desc = {"type": "JointSpringDamper", "name": "s", "body_a": "A", "body_b": None,
            "stiffness": 0.0, "damping": 0.0, "rest": 0.0}  # fmt: skip
    from servoctc.elements.drawing import element_drawables

    assert element_drawables(desc) == ()
    assert element_drawables({**desc, "damping": 0.1}) == (
        Joint("s", "damper", body_a="A", body_b=None),
    )


def _pixel(renderer, world) -> np.ndarray:
    """The RGB of the animation frame's pixel at the world point ``world`` (x, z)."""
    x, y = renderer.ax.transData.transform(np.asarray(world, dtype=float))
    img = renderer.draw(renderer._frame)
    h = img.shape[0]
    return img[round(h - y), round(x)].astype(int)


def test_animation_draws_the_joints():
    from servoctc.output.animation import _Renderer

    th1, th2 = np.linspace(0.3, 0.9, 3), np.linspace(-0.2, 0.4, 3)
    scene = build_scene(_elastic_arm_result(th1, th2))
    r = _Renderer(scene, speed=1.0, dpi=100, figsize=(6.4, 4.8))
    r._frame = 2
    # the shoulder's disc in the torque's colour, the elbow's white (the bars under it are
    # blue): the joints are drawn over the links, at their points
    np.testing.assert_array_equal(_pixel(r, scene.points["O"][2]), [255, 127, 14])
    np.testing.assert_array_equal(_pixel(r, scene.points["P1"][2]), [255, 255, 255])
    # the spring's spiral: its colour appears around the elbow, not around the shoulder
    img = r.draw(2)
    h = img.shape[0]
    green = np.array([44, 160, 44])

    def greens(p):
        x, y = r.ax.transData.transform(p)
        box = img[int(h - y) - 15 : int(h - y) + 15, int(x) - 15 : int(x) + 15]
        return int(np.sum(np.all(np.abs(box.astype(int) - green) < 40, axis=2)))

    assert greens(scene.points["P1"][2]) > 20 and greens(scene.points["O"][2]) == 0


def test_motion_figure_marks_the_joints():
    from matplotlib.figure import Figure

    from servoctc.output.plotting import draw_configuration

    th1, th2 = np.array([0.4]), np.array([0.3])
    res = _elastic_arm_result(th1, th2)
    ax = Figure().add_subplot()
    draw_configuration(ax, res.info.model, res.points, 0, color="C0")
    marks = [ln for ln in ax.lines if ln.get_marker() == "o" and ln.get_markersize() > 3]
    at = {tuple(np.round(np.c_[ln.get_xdata(), ln.get_ydata()][0], 12)) for ln in marks}
    assert (0.0, 0.0) in at
    assert tuple(np.round([0.5 * math.cos(0.4), 0.5 * math.sin(0.4)], 12)) in at
