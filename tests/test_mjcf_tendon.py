"""Two-site spatial tendons of the MJCF import (servoctc.plants.mjcf_tendon) as cables,
on MJCF files written here:

* open loop: the Baumgarte plant of the imported model and MuJoCo on the original file
  (RK4, 1 ms, contacts off) agree on every body's and site's position to <= 1e-6 m over
  1 s under a ctrl history with the cable taut (a planar two-link arm hanging from a world
  site by a cable, and a spatial pendulum on a ball joint with a cable and a tendon
  spring-damper);
* the input's sign and gear: the ctrl that holds a pendulum horizontal in MuJoCo is
  servoctc's input for that balance, and both are the analytic moment balance;
* closed loop through ``[plant] kind = "mujoco"``, ``mjcf = ...``: tracking as with the
  Baumgarte plant, the cable taut (``ctrl < 0``) and unclamped, with the loop in C;
* the MJCF export of the imported model writes the cable back as a tendon motor;
* what is refused, by name in one line.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import servoctc as sc  # noqa: E402
from servoctc.elements import Cable  # noqa: E402
from servoctc.elements.actuators import unilateral_names  # noqa: E402
from servoctc.model.file import read_model_file  # noqa: E402
from servoctc.plants import MujocoFilePlant, from_mjcf, to_mjcf  # noqa: E402
from servoctc.scenario.files import load_scenario  # noqa: E402
from tests.helpers import assert_import_refused  # noqa: E402

HEAD = '<mujoco model="{name}"><option gravity="0 0 -9.81"><flag contact="disable"/></option>'

#: a two-link arm hinged at the world origin, held up by a rope from a world site to its tip
ARM = (
    HEAD.format(name="hung")
    + """<worldbody>
    <site name="hook" pos="0.6 0 0.4"/>
    <body name="upper" pos="0 0 0">
      <joint name="shoulder" type="hinge" axis="0 1 0" damping="0.02"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="1.2"/>
      <body name="lower" pos="0.5 0 0">
        <joint name="elbow" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.025" mass="0.8"/>
        <site name="tip" pos="0.4 0 0"/>
      </body>
    </body>
  </worldbody>
  <tendon><spatial name="rope"><site site="hook"/><site site="tip"/></spatial></tendon>
  <actuator>
    <motor name="elbow_motor" joint="elbow" gear="2" ctrlrange="-5 5"/>
    <motor name="winch" tendon="rope" gear="3" ctrlrange="-30 0"/>
  </actuator>
</mujoco>"""
)

#: a rod on a ball joint below the world origin, pulled sideways by a cable and held by a
#: tendon spring-damper (stiffness, springlength, damping)
BALL = (
    HEAD.format(name="ball")
    + """<worldbody>
    <site name="hook" pos="0.3 0.2 0.1"/>
    <site name="post" pos="-0.2 -0.3 -0.2"/>
    <body name="rod" pos="0 0 0">
      <joint name="ball" type="ball"/>
      <geom type="capsule" fromto="0 0 0 0.05 0.02 -0.6" size="0.03" mass="1.5"/>
      <site name="tip" pos="0.05 0.02 -0.6"/>
      <site name="mid" pos="0.02 0.01 -0.3"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="rope"><site site="hook"/><site site="tip"/></spatial>
    <spatial name="spring" stiffness="40" springlength="0.35" damping="0.8">
      <site site="post"/><site site="mid"/></spatial>
  </tendon>
  <actuator><motor name="winch" tendon="rope" gear="1.5"/></actuator>
</mujoco>"""
)


def _write(tmp_path: Path, xml: str, name: str = "robot.xml") -> Path:
    path = tmp_path / name
    path.write_text(xml)
    return path


def _rk4(m):
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.opt.timestep = 1e-3
    return m


def _positions(imp, m, d, axes) -> dict[str, np.ndarray]:
    out = {}
    for table, kind, arr in (
        (imp.body_points, mujoco.mjtObj.mjOBJ_BODY, d.xpos),
        (imp.site_points, mujoco.mjtObj.mjOBJ_SITE, d.site_xpos),
    ):
        for name, ref in table.items():
            out[ref] = np.asarray(arr[mujoco.mj_name2id(m, kind, name)])[axes].copy()
    return out


def test_the_import_reads_the_tendons_as_a_cable_and_a_spring_damper(tmp_path):
    arm = from_mjcf(_write(tmp_path, ARM))
    d = arm.model.describe()
    assert arm.model.input_names == ("elbow_motor", "winch")
    cable = d["actuators"][1]
    # T = -gain gear ctrl: MuJoCo's tendon force lengthens the tendon
    assert cable == {"type": "Cable", "name": "winch", "a": "hook", "b": "tip", "gear": -3.0}
    assert arm.ctrl_range == {"elbow_motor": (-5.0, 5.0), "winch": (-30.0, 0.0)}
    assert arm.model.unilateral_inputs == ()  # its input is ctrl, negative pulling
    assert arm.site_points == {"tip": "tip", "hook": "hook"}
    ball = from_mjcf(_write(tmp_path, BALL, "ball.xml"))
    spring = [f for f in ball.model.describe()["forces"] if f["name"] == "spring"]
    assert spring == [
        {
            "type": "SpringDamper",
            "name": "spring",
            "a": "post",
            "b": "rod_body.mid",
            "stiffness": 40.0,
            "rest_length": 0.35,
            "damping": 0.8,
        }
    ]
    assert ball.model.describe()["actuators"][0]["gear"] == -1.5


def test_a_cable_gear_scales_its_column_and_only_a_positive_one_is_unilateral(tmp_path):
    import casadi as ca

    imp = from_mjcf(_write(tmp_path, ARM))
    md, q0 = imp.model, imp.reference_pose
    c1, c2 = Cable("hook", "tip", name="T"), Cable("hook", "tip", name="T", gear=-2.5)
    assert c1.describe() == {"type": "Cable", "name": "T", "a": "hook", "b": "tip"}
    assert c1.unilateral and not c2.unilateral and Cable.unilateral
    assert unilateral_names([c1.describe(), c2.describe() | {"name": "T2"}]) == ("T",)
    kin = md.kinematics
    f = ca.Function("c", [kin.q], [c1.column(kin), c2.column(kin)])
    a, b = (np.asarray(x).ravel() for x in f(q0))
    np.testing.assert_array_equal(b, -2.5 * a)
    # the imported winch's column is gear -3 times the unit cable's
    np.testing.assert_allclose(md.H(q0)[:, 1], -3.0 * a, rtol=0, atol=1e-15)
    with pytest.raises(sc.ModelError, match="gear=0 is invalid"):
        Cable("hook", "tip", gear=0.0)


def test_open_loop_the_planar_arm_on_a_cable_moves_as_mujoco(tmp_path):
    path = _write(tmp_path, ARM)
    imp = from_mjcf(path)
    m = _rk4(mujoco.MjModel.from_xml_path(str(path)))
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = [0.2, -0.4], [0.3, -0.5]
    q, qd = imp.to_natural(d.qpos, d.qvel)
    plant = sc.BaumgartePlant(imp.model, backend="vm")
    err, pull = 0.0, -np.inf
    for k in range(1000):
        t = 1e-3 * k
        u = np.array([0.5 * math.sin(2 * t), -3.0 - math.sin(3 * t)])  # winch < 0: taut
        d.ctrl[:] = u
        mujoco.mj_step(m, d)
        q, qd = plant.step(q, qd, u, 1e-3)
        pull = max(pull, float(d.actuator_force[1]))
        ours = imp.model.positions(q)
        for ref, x in _positions(imp, m, d, [0, 2]).items():
            err = max(err, float(np.abs(ours[ref] - x).max()))
    assert pull < -1.9  # MuJoCo's tendon force (lengthening): the cable pulled throughout
    assert np.isclose(d.ten_length[0], np.linalg.norm(imp.model.positions(q)["tip"] - [0.6, 0.4]))
    assert err <= 1e-6, err
    print(f"planar arm on a cable: open-loop max position difference over 1 s {err:.2e} m")


def test_open_loop_the_spatial_pendulum_on_a_cable_and_a_spring_moves_as_mujoco(tmp_path):
    path = _write(tmp_path, BALL, "ball.xml")
    imp = from_mjcf(path)
    m = _rk4(mujoco.MjModel.from_xml_path(str(path)))
    d = mujoco.MjData(m)
    quat = np.array([math.cos(0.2), math.sin(0.2) * 0.6, math.sin(0.2) * 0.8, 0.0])
    d.qpos[:], d.qvel[:] = quat, [0.4, -0.3, 0.6]
    q, qd = imp.to_natural(d.qpos, d.qvel)
    imp.model.check_state(q, qd, tol=1e-12)
    plant = sc.BaumgartePlant(imp.model, backend="vm")
    err = 0.0
    for k in range(1000):
        u = np.array([-4.0 - 2.0 * math.sin(5e-3 * k)])
        d.ctrl[:] = u
        mujoco.mj_step(m, d)
        q, qd = plant.step(q, qd, u, 1e-3)
        ours = imp.model.positions(q)
        for ref, x in _positions(imp, m, d, [0, 1, 2]).items():
            err = max(err, float(np.abs(ours[ref] - x).max()))
    assert err <= 1e-6, err
    print(f"spatial pendulum, cable and spring: open-loop max position difference {err:.2e} m")


PENDULUM = (
    HEAD.format(name="pendulum")
    + """<worldbody>
    <site name="hook" pos="0.3 0 0.5"/>
    <body name="rod"><joint name="pivot" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.8 0 0" size="0.02" mass="2"/>
      <site name="tip" pos="0.8 0 0"/></body>
  </worldbody>
  <tendon><spatial name="rope"><site site="hook"/><site site="tip"/></spatial></tendon>
  <actuator><general name="winch" tendon="rope" gear="{gear}" gainprm="{gain}"/></actuator>
</mujoco>"""
)


@pytest.mark.parametrize(("gear", "gain"), [(1.0, 1.0), (2.5, 0.4), (-1.0, 1.0)])
def test_the_ctrl_that_holds_the_rod_horizontal_is_the_input_of_that_balance(tmp_path, gear, gain):
    """The horizontal rod (mass 2 kg, length 0.8 m) from the origin, the rope from its tip
    to the hook (0.3, 0.5): the moment balance about the pivot, T L n_z = m g L / 2, gives
    the tension, and ctrl = -T / (gain gear)."""
    path = _write(tmp_path, PENDULUM.format(gear=gear, gain=gain))
    imp = from_mjcf(path)
    n = np.array([0.3 - 0.8, 0.5]) / math.hypot(0.5, 0.5)
    T = 2.0 * 9.81 / (2 * n[1])
    expected = -T / (gain * gear)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    acc = []
    for c in (0.0, 1.0):
        d.qpos[:], d.qvel[:], d.ctrl[:] = m.qpos0, 0.0, c
        mujoco.mj_forward(m, d)
        acc.append(float(d.qacc[0]))
    ctrl = -acc[0] / (acc[1] - acc[0])
    md, q = imp.model, imp.reference_pose
    null = np.linalg.svd(md.Phi_q(q))[2][-1]  # the one free direction at rest
    u = -float(null @ md.applied_force(q)) / float(null @ md.H(q)[:, 0])
    assert ctrl == pytest.approx(expected, rel=1e-9)
    assert u == pytest.approx(expected, rel=1e-9)
    assert (u < 0) == (gear > 0)  # a pulling cable is a negative ctrl of a positive gear


def _scenarios(tmp_path: Path) -> tuple[Path, Path, Path]:
    path = _write(tmp_path, ARM)
    imp = from_mjcf(path)
    outputs = (
        '[outputs.tip_x]\ntype = "component"\npoint = "tip"\naxis = "x"\n'
        '[outputs.tip_z]\ntype = "component"\npoint = "tip"\naxis = "z"\n'
    )
    (tmp_path / "model.toml").write_text(f"{imp.text}\n{outputs}")
    md = read_model_file(tmp_path / "model.toml").model
    q0, _ = imp.to_natural([0.1, -0.3], [0.0, 0.0])
    x0, z0 = (float(v) for v in md.g(q0))
    coords = md.coordinates
    q0s = ", ".join(f"{c} = {float(x)!r}" for c, x in zip(coords, q0, strict=True))
    kp = ", ".join(f"{c} = 50.0" for c in coords)
    kd = ", ".join(f"{c} = 10.0" for c in coords)
    files = []
    for kind in ("baumgarte", "mujoco"):
        extra = f'mjcf = "{path}"\n' if kind == "mujoco" else ""
        f = tmp_path / f"{kind}.toml"
        f.write_text(
            f'name = "hung"\nh = 0.01\nt_final = 3.0\n[model]\nfile = "model.toml"\n'
            f"[gains]\nKP = {{ {kp} }}\nKD = {{ {kd} }}\n[trajectory]\n"
            f'tip_x = {{ kind = "smoothstep", t1 = 0.5, t2 = 2.0, order = 4, '
            f"start = {x0!r}, rise = -0.1 }}\n"
            f'tip_z = {{ kind = "smoothstep", t1 = 0.5, t2 = 2.0, order = 4, '
            f"start = {z0!r}, rise = 0.15 }}\n"
            f'[initial_state]\nq0 = {{ {q0s} }}\n[plant]\nkind = "{kind}"\n{extra}'
        )
        files.append(f)
    return path, files[0], files[1]


def test_closed_loop_mujoco_on_the_file_with_a_cable_tracks_as_the_baumgarte_plant(tmp_path):
    path, baumgarte, on_file = _scenarios(tmp_path)
    s1, s2 = load_scenario(baumgarte), load_scenario(on_file)
    plant = s2.plant()
    assert isinstance(plant, MujocoFilePlant) and plant.describe()["mjcf"] == str(path.resolve())
    r1, r2 = s1.run(), s2.run()
    assert r1.success and r2.success
    diff = float(np.abs(r1.phis - r2.phis).max())
    assert diff <= 1e-4, diff
    winch = list(s2.model.input_names).index("winch")
    assert -30 < r2.u[:, winch].min() and r2.u[:, winch].max() < -1  # taut, not clamped
    assert r2.info.plant["loop"].startswith("C"), r2.info.plant["loop"]
    assert np.abs(r1.phis).max() > 1e-5  # the task moved the arm: something to track
    print(
        f"arm on a cable: max |servo error| {np.abs(r1.phis).max():.3g} (Baumgarte), "
        f"{np.abs(r2.phis).max():.3g} (MuJoCo on the file), difference {diff:.2e}; winch ctrl "
        f"in [{r2.u[:, winch].min():.3g}, {r2.u[:, winch].max():.3g}]"
    )


def test_the_mjcf_export_writes_the_cable_back_as_a_tendon_motor(tmp_path):
    path = _write(tmp_path, ARM)
    imp = from_mjcf(path)
    ex = to_mjcf(imp.model, pose=imp.reference_pose)
    assert '<motor name="winch" tendon="winch.cable" gear="3.0"' in ex.xml
    assert 'ctrlrange="0 inf"' not in ex.xml  # a cable of negative gear: ctrl of either sign
    m1 = _rk4(mujoco.MjModel.from_xml_path(str(path)))
    m2 = _rk4(mujoco.MjModel.from_xml_string(ex.xml))
    d1, d2 = mujoco.MjData(m1), mujoco.MjData(m2)
    d1.qpos[:], d1.qvel[:] = [0.2, -0.4], [0.5, -1.0]
    q, qd = imp.to_natural(d1.qpos, d1.qvel)
    d2.qpos[:], d2.qvel[:] = ex.coordinates.to_mujoco(q, qd)
    err = 0.0
    for k in range(1000):
        d1.ctrl[:] = d2.ctrl[:] = [0.5 * math.sin(2e-3 * k), -3.0 - math.sin(3e-3 * k)]
        mujoco.mj_step(m1, d1)
        mujoco.mj_step(m2, d2)
        q1 = imp.to_natural(d1.qpos, d1.qvel)[0]
        err = max(err, float(np.abs(q1 - ex.coordinates.from_mujoco(d2.qpos, d2.qvel)[0]).max()))
    assert err <= 1e-9, err


SITES = '<site name="s1" pos="0.6 0 0.4"/><site name="s3" pos="0.1 0 0.5"/>'


def _arm(tendon: str, *, world: str = SITES, extra: str = "", slide: bool = False) -> str:
    joint = (
        '<joint name="j" type="slide" axis="1 0 0"/>'
        if slide
        else '<joint name="j" type="hinge" axis="0 1 0"/>'
    )
    return (
        HEAD.format(name="t") + f'<worldbody>{world}<body name="a">{joint}'
        '<geom name="g" type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="1"/>'
        '<site name="s2" pos="0.5 0 0"/></body>'
        '<body name="w" pos="1 0 0"><geom name="drum" type="sphere" size="0.05" mass="0"/>'
        '<site name="s4" pos="0 0 0.1"/></body>'
        f"</worldbody><tendon>{tendon}</tendon>{extra}</mujoco>"
    )


TWO = '<site site="s1"/><site site="s2"/>'
REFUSED = [
    (_arm('<fixed name="f"><joint joint="j" coef="1"/></fixed>'), "tendon 'f' is a fixed tendon"),
    (
        _arm(
            f'<spatial name="p">{TWO}<pulley divisor="2"/><site site="s3"/><site site="s2"/>'
            "</spatial>"
        ),
        "tendon 'p' goes through a pulley",
    ),
    (
        _arm('<spatial name="r"><site site="s1"/><geom geom="drum"/><site site="s2"/></spatial>'),
        "tendon 'r' wraps around the sphere geom 'drum'",
    ),
    (
        _arm('<spatial name="r"><site site="s1"/><site site="s3"/><site site="s2"/></spatial>'),
        "tendon 'r' has 3 path elements; the import maps a spatial tendon through exactly two",
    ),
    (_arm(f'<spatial name="r" range="0 1">{TWO}</spatial>'), "tendon 'r' is limited to [0, 1]"),
    (_arm(f'<spatial name="r" frictionloss="0.1">{TWO}</spatial>'), "tendon 'r' has frictionloss"),
    (_arm(f'<spatial name="r" armature="0.1">{TWO}</spatial>'), "tendon 'r' has armature"),
    (
        _arm(f'<spatial name="r" stiffness="5" springlength="0.2 0.4">{TWO}</spatial>'),
        "tendon 'r' has a dead-band spring (springlength 0.2 0.4)",
    ),
    (
        _arm(
            f'<spatial name="r">{TWO}</spatial>',
            world='<site name="s1" pos="0.6 0.2 0.4"/>',
            extra='<actuator><motor name="m" tendon="r"/></actuator>',
        ),
        "tendon 'r': its sites 's1' and 's2' are not in one x-z plane",
    ),
    (
        _arm(
            '<spatial name="r"><site site="s1"/><site site="s2"/></spatial>',
            extra='<actuator><motor name="m" tendon="r"/></actuator>',
            slide=True,
        ),
        "tendon 'r': site 's2' is on body 'a', which only translates, away from its origin",
    ),
]


@pytest.mark.parametrize(("xml", "message"), REFUSED)
def test_what_a_tendon_cannot_map_is_refused_by_name_in_one_line(tmp_path, xml, message):
    path = _write(tmp_path, xml)
    assert_import_refused(path, message)


def test_a_tendon_that_exerts_no_force_is_warned_about_and_not_imported(tmp_path):
    imp = from_mjcf(_write(tmp_path, _arm(f'<spatial name="r">{TWO}</spatial>')))
    assert imp.warnings == (
        "tendon 'r' has no motor, stiffness or damping: it exerts no force and is not imported",
    )
    assert "forces" not in imp.data and "actuators" not in imp.data
