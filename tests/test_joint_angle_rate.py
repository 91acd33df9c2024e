"""JointAngleRate, a velocity-level servo-constraint ``J(q) qdot - p(t) = 0``
(servoctc.elements.joints), against closed forms: a single link on a fixed pivot, driven
by a JointTorque, whose rate follows a quintic rate profile. The angle is then the
integral of the profile and the torque the link's inverse dynamics about the pivot, both
in closed form; the Backward-Euler step converges to them at first order in h. The
compiled and VM backends solve the same generated equations (agreement to round-off)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import servoctc as sc
from servoctc import ModelError
from servoctc.elements import (
    Gravity,
    JointAngle,
    JointAngleRate,
    JointTorque,
    Point,
    RigidBody2D,
)
from servoctc.equations import static_balance
from servoctc.model.file import model_file_from_dict
from servoctc.trajectories import Reference, quintic
from tests.helpers import servoctc

L, M, CX, IC, G, W = 0.9, 1.4, 0.4, 0.05, 9.81, 2.0
T_FINAL = 1.5


def _link() -> sc.Model:
    return sc.Model(
        coordinates=("x", "z"),
        points=(Point("O", (0.0, 0.0)), Point("P", ("x", "z"))),
        bodies=(RigidBody2D("link", "O", "P", L, M, (CX, 0.0), IC, "com"),),
        actuators=(JointTorque("link", name="tau"),),
        outputs=(JointAngleRate("w", "link"),),
        gravity=Gravity(G),
        name="link",
    )


def _closed_form(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """theta(t), omega(t) = p(t) and tau(t) of the link from hanging at rest (theta0 =
    -pi/2) under p = W quintic(0, 1): theta = theta0 + int p, tau = I_O p' + m g x_C."""
    s = np.clip(t, 0.0, 1.0)
    integral = np.where(t < 1.0, W * (2.5 * s**4 - 3 * s**5 + s**6), W * (t - 0.5))
    theta = -math.pi / 2 + integral
    omega = W * (10 * s**3 - 15 * s**4 + 6 * s**5)
    pdot = W * np.where(t < 1.0, 30 * s**2 - 60 * s**3 + 30 * s**4, 0.0)
    tau = (IC + M * CX**2) * pdot + M * G * CX * np.cos(theta)
    return theta, omega, tau


def _run(h: float, backend: str = "vm", KP: float = 100.0, KD: float = 20.0):
    md = _link()
    ctrl = sc.ServoConstraintCTC(md, KP=KP, KD=KD, h=h, backend=backend)
    ref = Reference({"w": W * quintic(0.0, 1.0)})
    res = sc.simulate(md, ctrl, sc.BaumgartePlant(md), ref, t_final=T_FINAL, q0=[0.0, -L])
    return md, ctrl, res


def _r2(Q: np.ndarray) -> np.ndarray:
    """``|r_P|^2``: theta = atan2(z, x), d theta / dt = (x z' - z x') / |r_P|^2."""
    return Q[:, 0] ** 2 + Q[:, 1] ** 2


def _errors(res) -> tuple[float, float, float]:
    theta, omega, tau = _closed_form(res.t)
    th = np.arctan2(res.q[:, 1], res.q[:, 0])
    w = (res.q[:, 0] * res.qdot[:, 1] - res.q[:, 1] * res.qdot[:, 0]) / _r2(res.q)
    return (
        float(np.abs(th - theta).max()),
        float(np.abs(w - omega).max()),
        float(np.abs(res.u[:, 0] - tau).max()),
    )


def test_the_step_row_is_the_rate_and_the_desired_motion_meets_it():
    md, _, res = _run(1e-3)
    assert md.output_levels == (1,) and md.rate_outputs == ("w",)
    ref = Reference({"w": W * quintic(0.0, 1.0)})
    # the desired state of every step meets J(q^d) y^d = p(t) to Newton's tolerance
    jd = (res.qd[:, 0] * res.yd[:, 1] - res.qd[:, 1] * res.yd[:, 0]) / _r2(res.qd)
    assert np.abs(jd - ref(res.t)[:, 0]).max() < 1e-9
    # the recorded servo error is the measured rate's: J(q) qdot - p(t), not theta - p
    w = (res.q[:, 0] * res.qdot[:, 1] - res.q[:, 1] * res.qdot[:, 0]) / _r2(res.q)
    np.testing.assert_allclose(res.phis[:, 0], w - ref(res.t)[:, 0], atol=1e-12)
    # g(q) of the row is the angle whose rate is constrained; servo() is the rate
    q, qd = res.q[700], res.qdot[700]
    assert md.g(q)[0] == pytest.approx(math.atan2(q[1], q[0]), abs=1e-12)
    assert md.servo(q, qd)[0] == pytest.approx(w[700], abs=1e-12)


def test_closed_form_angle_rate_and_torque_at_first_order_in_h():
    e1 = _errors(_run(1e-3)[2])
    e2 = _errors(_run(5e-4)[2])
    # measured: (3.03e-3 rad, 5.20e-3 rad/s, 1.09e-2 N m) at h = 1 ms, half at 0.5 ms
    assert e1[0] < 3.5e-3 and e1[1] < 6e-3 and e1[2] < 1.2e-2
    for a, b in zip(e1, e2, strict=True):
        assert 1.9 < a / b < 2.1  # first order: the Backward-Euler step's


def test_without_feedback_the_rate_still_follows_at_first_order():
    e1 = _errors(_run(1e-3, KP=0.0, KD=0.0)[2])
    e2 = _errors(_run(5e-4, KP=0.0, KD=0.0)[2])
    assert e1[1] < 1.3e-2 and e1[2] < 1.4e-2
    assert 1.8 < e1[1] / e2[1] < 2.2


def test_the_compiled_and_vm_backends_agree():
    _, ctrl, a = _run(1e-3, backend="compiled")
    if ctrl.backend.name != "compiled":
        pytest.skip("no C compiler")
    _, _, b = _run(1e-3, backend="vm")
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.phis, b.phis, rtol=0, atol=1e-10)


def _double(outputs) -> sc.Model:
    return sc.Model(
        coordinates=("x1", "z1", "x2", "z2"),
        points=(Point("O", (0.0, 0.0)), Point("P1", ("x1", "z1")), Point("P2", ("x2", "z2"))),
        bodies=(
            RigidBody2D("link1", "O", "P1", 0.8, 1.3, (0.35, 0.04), 0.07, "com"),
            RigidBody2D("link2", "P1", "P2", 0.6, 0.7, (0.3, -0.05), 0.03, "com"),
        ),
        actuators=(JointTorque("link1", name="tau1"), JointTorque("link2", "link1", name="tau2")),
        outputs=outputs,
        name="double",
    )


def test_mixed_levels_on_both_backends():
    """A double pendulum: the shoulder angle (position level) and the elbow's rate
    (velocity level, relative to link1), one step of each kind in one residual."""
    md = _double((JointAngle("th1", "link1"), JointAngleRate("w2", "link2", "link1")))
    assert md.output_levels == (0, 1)
    q0 = np.array([0.0, -0.8, 0.0, -1.4])
    chk = md.structural_check(q0)
    assert chk.regular and chk.relative_degrees == (1, 2)
    ref = Reference({"th1": -math.pi / 2 + 0.3 * quintic(0.0, 0.5), "w2": 1.5 * quintic(0.0, 0.5)})
    out = {}
    for be in ("compiled", "vm"):
        ctrl = sc.ServoConstraintCTC(md, KP=50.0, KD=10.0, h=2e-3, backend=be)
        out[ctrl.backend.name] = sc.simulate(
            md, ctrl, sc.BaumgartePlant(md), ref, t_final=0.8, q0=q0
        )
    res = out["vm"]
    # the elbow angle is the integral of its rate: 1.5 (t - 0.25) after the profile's end
    P1, P2 = res.q[-1, :2], res.q[-1, 2:]
    e1, e2 = P1 / np.linalg.norm(P1), (P2 - P1) / np.linalg.norm(P2 - P1)
    elbow = math.atan2(e1[0] * e2[1] - e1[1] * e2[0], e1 @ e2)
    assert elbow == pytest.approx(1.5 * (0.8 - 0.25), abs=5e-3)
    assert math.atan2(P1[1], P1[0]) == pytest.approx(-math.pi / 2 + 0.3, abs=2e-3)
    if "compiled" in out:
        np.testing.assert_allclose(out["compiled"].u, res.u, rtol=0, atol=1e-9)


def test_the_linearised_task_has_a_zero_at_the_origin():
    """Holding a rate leaves the angle free: one invariant zero at s = 0, and the
    relative degree is one (the inputs appear in the first derivative of J qdot)."""
    from servoctc.model.linear import linearize_at_rest

    md = _link()
    q = np.array([0.3, -math.sqrt(L**2 - 0.09)])
    lin = linearize_at_rest(md, q)
    assert lin.infinite_zero_orders() == (1,)
    np.testing.assert_allclose(lin.zeros(), [0.0], atol=1e-9)
    chk = md.structural_check(q)
    assert chk.regular and chk.index == 2 and chk.required_smoothness == 1


def test_what_needs_position_level_outputs_refuses_by_name():
    md = _link()
    with pytest.raises(ModelError, match=r"velocity-level output\(s\) \['w'\]"):
        static_balance(md)
    with pytest.raises(ModelError, match="project_on_task"):
        from servoctc.control.controller import project_on_task

        project_on_task(md, np.array([0.0, -L]), [0.0])
    ctrl = sc.ServoConstraintCTC(md, KP=0.0, KD=0.0, h=1e-3, backend="vm")
    # the desired start is checked against the rate: J(qd0) yd0 = p(0)
    with pytest.raises(ModelError, match=r"violates servo-constraint .w.*J\(qd0\) yd0 = p\(0\)"):
        ctrl.initial_state([0.0, -L], [0.1, 0.0], p0=[0.0])
    d = ctrl.initial_state([0.0, -L], [0.9, 0.0], p0=[1.0])  # omega = 0.9 * 0.9 / 0.81 = 1
    assert d.u.shape == (1,)


def test_model_file_entry_describe_and_errors():
    data = {
        "model": {"name": "link", "coordinates": ["x", "z"]},
        "points": {"O": [0.0, 0.0], "P": ["x", "z"]},
        "bodies": {
            "link": {
                "first": "O",
                "second": "P",
                "length": L,
                "mass": M,
                "com": [CX, 0.0],
                "inertia": IC,
                "inertia_about": "com",
            }
        },
        "actuators": {"tau": {"type": "joint_torque", "body_a": "link"}},
        "outputs": {"w": {"type": "joint_angle_rate", "body_a": "link"}},
    }
    md = model_file_from_dict(data, source="link.toml").model
    assert md.describe()["outputs"] == [
        {"type": "JointAngleRate", "name": "w", "body_a": "link", "body_b": None, "unit": "rad/s"}
    ]
    q, qd = np.array([0.0, -L]), np.array([0.45, 0.0])
    np.testing.assert_allclose(md.servo(q, qd), _link().servo(q, qd), rtol=0, atol=0)
    bad = {**data, "outputs": {"w": {"type": "joint_angle_rate", "body_a": "nope"}}}
    with pytest.raises(ModelError, match="nope"):
        model_file_from_dict(bad, source="link.toml")
    with pytest.raises(ModelError, match="body_a = body_b"):
        JointAngleRate("w", "link", "link")


SCENARIO = """
name = "link_rate"
h = 0.001
t_final = 1.5
[model]
file = "link.toml"
[gains]
KP = 100.0
KD = 20.0
[trajectory]
w = { kind = "smoothstep", t1 = 0.0, t2 = 1.0, order = 2, start = 0.0, rise = 2.0 }
[initial_state]
q0 = { x = 0.0, z = -0.9 }
"""

MODEL = f"""
[model]
name = "link"
coordinates = ["x", "z"]
[gravity]
g = {G}
[points]
O = [0.0, 0.0]
P = ["x", "z"]
[bodies.link]
first = "O"
second = "P"
length = {L}
mass = {M}
com = [{CX}, 0.0]
inertia = {IC}
inertia_about = "com"
[actuators.tau]
type = "joint_torque"
body_a = "link"
[outputs.w]
type = "joint_angle_rate"
body_a = "link"
"""


def test_a_scenario_file_runs_it_and_records_the_rate_error(tmp_path):
    import pandas as pd

    (tmp_path / "link.toml").write_text(MODEL)
    (tmp_path / "sc.toml").write_text(SCENARIO)
    p = servoctc("run", str(tmp_path / "sc.toml"), "--out", str(tmp_path / "out"), "--no-figure")
    assert p.returncode == 0, p.stderr
    assert "rad/s" in p.stdout
    df = pd.read_csv(tmp_path / "out" / "result.csv")
    w = (df.q_x * df.qdot_z - df.q_z * df.qdot_x) / (df.q_x**2 + df.q_z**2)
    s = np.clip(df.t.to_numpy(), 0.0, 1.0)
    p_t = 2.0 * s**3 * (10 - 15 * s + 6 * s**2)  # smoothstep of order 2 = the quintic
    np.testing.assert_allclose(df.phis_1, w - p_t, atol=1e-12)
    assert np.abs(df.phis_1).max() < 6e-3
    a = servoctc("analyze", str(tmp_path / "sc.toml"))
    assert a.returncode != 0 and "velocity-level output(s) ['w']" in a.stderr
