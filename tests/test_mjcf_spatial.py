"""The spatial MJCF import (servoctc.plants.mjcf_spatial) and the MJCF export of spatial
chains, on files written here: a Furuta pendulum (examples/furuta.xml: a hinge about z,
then an offset hinge about the arm's axis), a spherical pendulum on a ball joint, a
free-floating body, a free body with a hinged child (the hinge away from the child's
origin, with stiffness, springref, damping and a motor), and a branched tree (hinges about
three axes, a ball joint below one of them, a welded head); and dm_control's
``suite/reacher.xml`` as it is installed (two hinges about z: no planar tree in x-z).

* every state map is MuJoCo's: ``to_natural`` then ``to_mujoco`` gives ``qpos, qvel``
  back, and the natural rates are the derivatives along MuJoCo's own ``mj_integratePos``
  (its ``qvel`` convention for ball and free joints);
* open loop: servoctc's Baumgarte plant of the imported model and MuJoCo on the original
  file (RK4, 1 ms, contacts disabled) agree on every body's and site's world position to
  <= 1e-6 m over 1 s under a ctrl history;
* the round trip: ``model export`` of the imported model, loaded by MuJoCo, has the
  original's masses and inertias and moves as it does;
* closed loop: the Furuta arm's joint angle follows a rest-to-rest move with the pendulum
  hanging, with MuJoCo on the original file and with the Baumgarte plant, alike; its zero
  dynamics (the pendulum's damped swing) are minimum phase.
"""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomli_w

mujoco = pytest.importorskip("mujoco")

import servoctc as sc  # noqa: E402
from servoctc.analysis.zero_dynamics import scenario_zero_dynamics  # noqa: E402
from servoctc.model.file import read_model_file  # noqa: E402
from servoctc.plants import MujocoFilePlant, MujocoPlant, from_mjcf, to_mjcf  # noqa: E402
from servoctc.scenario.files import load_scenario  # noqa: E402

FURUTA = Path(__file__).resolve().parents[1] / "examples" / "furuta.xml"
HEAD = '<mujoco model="{name}"><option><flag contact="disable"/></option><worldbody>'
FILES = {
    "spherical": HEAD.format(name="spherical")
    + """
    <body name="bob" pos="0 0 1">
      <joint name="ball" type="ball"/>
      <geom type="capsule" fromto="0 0 0 0.1 0.05 -0.5" size="0.02" mass="0.5"/>
      <geom type="sphere" pos="0.1 0.05 -0.5" size="0.05" mass="1.0"/>
      <site name="tip" pos="0.1 0.05 -0.5"/>
    </body></worldbody></mujoco>""",
    "free": HEAD.format(name="free")
    + """
    <body name="box" pos="0.1 -0.2 0.5" euler="0.3 -0.2 0.5">
      <freejoint name="float"/>
      <geom type="box" size="0.2 0.1 0.05" mass="2"/>
      <geom type="sphere" pos="0.2 0.1 0" size="0.03" mass="0.3"/>
      <site name="corner" pos="0.2 0.1 0.05"/>
    </body></worldbody></mujoco>""",
    "free_child": HEAD.format(name="free_child")
    + """
    <body name="base" pos="0 0 1" euler="0.1 0.2 0.3">
      <freejoint name="float"/>
      <geom type="box" size="0.15 0.1 0.05" mass="3"/>
      <body name="link" pos="0.15 0 0" euler="0 0.4 0">
        <joint name="hinge" type="hinge" axis="0 1 0.3" pos="0 0 0.02" damping="0.05"
               stiffness="0.3" springref="0.2" ref="0.1"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.4"/>
        <site name="end" pos="0.3 0 0"/>
      </body>
    </body></worldbody>
    <actuator><motor name="m" joint="hinge" gear="2"/></actuator></mujoco>""",
    "branched": HEAD.format(name="branched")
    + """
    <body name="torso" pos="0 0 1">
      <joint name="yaw" type="hinge" axis="0 0 1" armature="0.01"/>
      <geom type="box" size="0.1 0.2 0.05" mass="2"/>
      <body name="left" pos="0 0.2 0">
        <joint name="lhip" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.02" mass="0.5"/>
        <body name="lshin" pos="0 0 -0.4">
          <joint name="lknee" type="ball"/>
          <geom type="capsule" fromto="0 0 0 0.05 0 -0.3" size="0.02" mass="0.3"/>
          <site name="lfoot" pos="0.05 0 -0.3"/>
        </body>
      </body>
      <body name="right" pos="0 -0.2 0">
        <joint name="rhip" type="hinge" axis="1 0 0" damping="0.1"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.02" mass="0.5"/>
      </body>
      <body name="head" pos="0 0 0.1">
        <geom type="sphere" size="0.08" mass="0.5"/>
        <site name="eye" pos="0.08 0 0"/>
      </body>
    </body></worldbody>
    <actuator>
      <motor name="t_yaw" joint="yaw"/>
      <motor name="t_l" joint="lhip" gear="0.5"/>
      <motor name="t_r" joint="rhip"/>
    </actuator></mujoco>""",
}
KEYS = ["furuta", *FILES, "reacher"]


def _file(tmp_path: Path, key: str) -> Path:
    if key == "furuta":
        return FURUTA
    if key == "reacher":  # dm_control's, unmodified: two hinges about z (the test-models extra)
        spec = importlib.util.find_spec("dm_control")
        if spec is None or not spec.submodule_search_locations:
            pytest.skip("dm_control is not installed (pip install 'servoctc[test-models]')")
        return Path(next(iter(spec.submodule_search_locations))) / "suite" / "reacher.xml"
    path = tmp_path / f"{key}.xml"
    path.write_text(FILES[key])
    return path


def _rk4(m):
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.opt.timestep = 1e-3
    return m


def _random_state(m, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A state away from qpos0: MuJoCo's own integration of a random velocity."""
    rng = np.random.default_rng(seed)
    qpos = np.array(m.qpos0, dtype=float)
    mujoco.mj_integratePos(m, qpos, 0.6 * rng.normal(size=m.nv), 1.0)
    return qpos, rng.normal(size=m.nv)


def _world(imp, m, d) -> dict[str, np.ndarray]:
    out = {}
    for table, kind, arr in (
        (imp.body_points, mujoco.mjtObj.mjOBJ_BODY, d.xpos),
        (imp.site_points, mujoco.mjtObj.mjOBJ_SITE, d.site_xpos),
    ):
        for name, ref in table.items():
            out[ref] = np.array(arr[mujoco.mj_name2id(m, kind, name)])
    return out


def test_what_the_import_reads_from_the_furuta_pendulum():
    imp = from_mjcf(FURUTA)
    md = imp.model
    assert md.axes == ("x", "y", "z") and md.n == 18 and md.dof == 2
    d = md.describe()
    assert [b["name"] for b in d["bodies"]] == ["arm_body", "pendulum_body"]
    # the arm's second basic point is the pendulum's origin (a point the bodies share), the
    # pendulum's its tip site; the arm's origin on the ground is a fixed point
    assert d["bodies"][0]["points"][:2] == ["arm", "pendulum"]
    assert d["bodies"][1]["points"][:2] == ["pendulum", "tip"]
    assert imp.body_points == {"arm": "arm", "pendulum": "pendulum"}
    assert imp.site_points == {"tip": "tip"}
    joints = {c["name"]: c for c in d["constraints"] if c["type"] == "RevoluteJoint3D"}
    assert joints["base"]["body_b"] is None and joints["base"]["axis_a"] == [0.0, 0.0, 1.0]
    assert (joints["swing"]["body_b"], joints["swing"]["point"]) == ("arm_body", "pendulum")
    (torque,) = d["actuators"]
    assert (torque["type"], torque["gear"], torque["body_b"]) == ("JointTorque", 1.0, None)
    assert [f["damping"] for f in d["forces"]] == [0.01, 0.002]
    assert imp.ctrl_range == {"tau": (-1.0, 1.0)} and imp.warnings == ()
    # inertia from the compiled model: the capsules' tensors in the bodies' frames
    m = mujoco.MjModel.from_xml_path(str(FURUTA))
    assert d["bodies"][0]["mass"] == float(m.body_mass[1])
    np.testing.assert_allclose(np.diag(d["bodies"][1]["inertia"]), m.body_inertia[2], rtol=1e-14)


@pytest.mark.parametrize("key", KEYS)
def test_the_joint_angles_are_mujocos_hinge_angles(tmp_path, key):
    """Each RevoluteJoint3D's angle (what JointAngle, JointTorque and JointSpringDamper act
    on) is MuJoCo's ``qpos - qpos0`` of its hinge, right-handed about the hinge's axis."""
    path = _file(tmp_path, key)
    imp = from_mjcf(path)
    m = mujoco.MjModel.from_xml_path(str(path))
    kin = imp.model.kinematics
    import casadi as ca

    hinges = {j.name: j for j in kin.joints.values() if hasattr(j, "angle")}
    for seed in range(3):
        qpos, qvel = _random_state(m, seed)
        q, qd = imp.to_natural(qpos, qvel)
        for name, joint in hinges.items():
            k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            adr, dof = int(m.jnt_qposadr[k]), int(m.jnt_dofadr[k])
            theta = ca.Function("t", [kin.q], [joint.angle(kin)])
            rate = ca.Function("r", [kin.q], [ca.jacobian(joint.angle(kin), kin.q)])
            want = math.remainder(qpos[adr] - m.qpos0[adr], 2 * math.pi)
            assert float(theta(q)) == pytest.approx(want, abs=1e-12)
            assert float(rate(q) @ qd) == pytest.approx(qvel[dof], abs=1e-12)


@pytest.mark.parametrize("key", KEYS)
def test_the_maps_are_mujocos_state_and_its_qvel_convention(tmp_path, key):
    path = _file(tmp_path, key)
    imp = from_mjcf(path)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    for seed in range(3):
        qpos, qvel = _random_state(m, seed)
        q, qd = imp.to_natural(qpos, qvel)
        imp.model.check_state(q, qd, tol=1e-12)
        back = imp.to_mujoco(q, qd)
        np.testing.assert_allclose(back[0], qpos, rtol=0, atol=1e-14)
        np.testing.assert_allclose(back[1], qvel, rtol=0, atol=1e-13)
        # the rates are the derivative of the positions along MuJoCo's own integration of
        # qvel (central differences: O(eps^2))
        eps = 1e-5
        ahead, behind = qpos.copy(), qpos.copy()
        mujoco.mj_integratePos(m, ahead, qvel, eps)
        mujoco.mj_integratePos(m, behind, qvel, -eps)
        q1 = imp.to_natural(ahead, np.zeros(m.nv))[0]
        q0 = imp.to_natural(behind, np.zeros(m.nv))[0]
        np.testing.assert_allclose((q1 - q0) / (2 * eps), qd, rtol=0, atol=1e-8)
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        ours = imp.model.positions(q)
        for ref, xyz in _world(imp, m, d).items():
            np.testing.assert_allclose(ours[ref], xyz, rtol=0, atol=1e-14)


@pytest.mark.parametrize("key", KEYS)
def test_open_loop_the_imported_model_moves_as_mujoco_on_the_original_file(tmp_path, key):
    path = _file(tmp_path, key)
    imp = from_mjcf(path)
    m = _rk4(mujoco.MjModel.from_xml_path(str(path)))
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = _random_state(m, 7)
    q, qd = imp.to_natural(d.qpos, d.qvel)
    plant = sc.BaumgartePlant(imp.model, backend="vm")
    err = 0.0
    for k in range(1000):
        u = np.array([0.3 * math.sin(3e-3 * k + i) for i in range(m.nu)])
        d.ctrl[:] = u
        mujoco.mj_step(m, d)
        q, qd = plant.step(q, qd, u, 1e-3)
        assert d.nefc == 0  # no contact, no limit
        ours = imp.model.positions(q)
        for ref, xyz in _world(imp, m, d).items():
            err = max(err, float(np.abs(ours[ref] - xyz).max()))
    assert err <= 1e-6, err
    print(f"{key}: open-loop max position difference over 1 s: {err:.2e} m")


@pytest.mark.parametrize("key", KEYS)
def test_the_mjcf_export_of_an_imported_spatial_model_is_the_original(tmp_path, key):
    path = _file(tmp_path, key)
    imp = from_mjcf(path)
    ex = to_mjcf(imp.model, pose=imp.reference_pose)
    m1 = _rk4(mujoco.MjModel.from_xml_path(str(path)))
    m2 = _rk4(mujoco.MjModel.from_xml_string(ex.xml))
    d1, d2 = mujoco.MjData(m1), mujoco.MjData(m2)
    d1.qpos[:] = m1.qpos0
    d2.qpos[:] = m2.key("reference_pose").qpos
    mujoco.mj_kinematics(m1, d1)
    mujoco.mj_kinematics(m2, d2)

    def moving(m, d) -> dict[int, tuple[float, np.ndarray]]:
        """Mass and world inertia tensor about the CoG of each moving weld group (by its
        root body's world origin, in the order of the tree)."""
        out = []
        for w in sorted({int(m.body_weldid[b]) for b in range(1, m.nbody)} - {0}):
            bodies = [b for b in range(1, m.nbody) if m.body_weldid[b] == w]
            mass = sum(float(m.body_mass[b]) for b in bodies)
            c = sum(float(m.body_mass[b]) * d.xipos[b] for b in bodies) / mass
            tensor = np.zeros((3, 3))
            for b in bodies:
                R = d.ximat[b].reshape(3, 3)
                r = d.xipos[b] - c
                tensor += R @ np.diag(m.body_inertia[b]) @ R.T
                tensor += m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
            out.append((mass, tensor))
        return out

    a, b = moving(m1, d1), moving(m2, d2)
    assert [x[0] for x in a] == pytest.approx([x[0] for x in b], rel=1e-14)
    for (_, t1), (_, t2) in zip(a, b, strict=True):
        np.testing.assert_allclose(t1, t2, rtol=0, atol=1e-12 * np.abs(t1).max())
    d1.qpos[:], d1.qvel[:] = _random_state(m1, 3)
    q, qd = imp.to_natural(d1.qpos, d1.qvel)
    d2.qpos[:], d2.qvel[:] = ex.coordinates.to_mujoco(q, qd)
    err = 0.0
    for k in range(1000):
        d1.ctrl[:] = d2.ctrl[:] = [0.3 * math.sin(3e-3 * k + i) for i in range(m1.nu)]
        mujoco.mj_step(m1, d1)
        mujoco.mj_step(m2, d2)
        q1 = imp.to_natural(d1.qpos, d1.qvel)[0]
        err = max(err, float(np.abs(q1 - ex.coordinates.from_mujoco(d2.qpos, d2.qvel)[0]).max()))
    assert err <= 1e-9, err
    # the MuJoCo plant of the model (its own export) steps as MuJoCo on the original file
    plant = MujocoPlant(imp.model)
    d1.qpos[:], d1.qvel[:] = _random_state(m1, 4)
    d1.ctrl[:] = 0.0
    q, qd = imp.to_natural(d1.qpos, d1.qvel)
    for _ in range(100):
        mujoco.mj_step(m1, d1)
        q, qd = plant.step(q, qd, np.zeros(m1.nu), 1e-3)
    np.testing.assert_allclose(q, imp.to_natural(d1.qpos, d1.qvel)[0], rtol=0, atol=1e-9)


def test_the_cli_imports_a_spatial_file(tmp_path):
    out = tmp_path / "furuta.toml"
    res = subprocess.run(
        [sys.executable, "-m", "servoctc", "model", "import", str(FURUTA), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    mf = read_model_file(out)
    imp = from_mjcf(FURUTA)
    np.testing.assert_array_equal(mf.model.M, imp.model.M)
    np.testing.assert_array_equal(mf.reference_pose, imp.reference_pose)
    assert mf.model.describe()["constraints"] == imp.model.describe()["constraints"]


def furuta_scenarios(tmp_path: Path, rise: float = 1.0) -> tuple[Path, Path]:
    """The Furuta arm's JointAngle through a rest-to-rest move of ``rise`` rad, the pendulum
    hanging, on the Baumgarte plant and on MuJoCo running the original file. The gains are
    mass-proportional, ``KP = w^2 M``, ``KD = 2 w M`` (w = 10 rad/s): the natural
    coordinates' masses differ by orders of magnitude (a thin arm's unit vector carries
    its small radial inertia), so one gain for all of them would be a stiff loop on some
    and none on others."""
    imp = from_mjcf(FURUTA)
    model = tmp_path / "furuta.toml"
    model.write_text(f'{imp.text}\n[outputs.arm]\ntype = "joint_angle"\nbody_a = "arm_body"\n')
    md = read_model_file(model).model
    w = 10.0
    q0 = {c: float(x) for c, x in zip(md.coordinates, imp.reference_pose, strict=True)}
    files = []
    for kind in ("baumgarte", "mujoco"):
        scen = {
            "name": "furuta",
            "h": 0.01,
            "t_final": 4.0,
            "model": {"file": model.name},
            "gains": {"KP": (w * w * md.M).tolist(), "KD": (2 * w * md.M).tolist()},
            "trajectory": {
                "arm": {
                    "kind": "smoothstep",
                    "t1": 0.5,
                    "t2": 2.0,
                    "order": 4,
                    "start": 0.0,
                    "rise": rise,
                }
            },
            "initial_state": {"q0": q0},
            "plant": {"kind": kind, **({"mjcf": str(FURUTA)} if kind == "mujoco" else {})},
        }
        f = tmp_path / f"{kind}.toml"
        f.write_text(tomli_w.dumps(scen))
        files.append(f)
    return files[0], files[1]


def test_closed_loop_the_furuta_arm_tracks_alike_on_mujoco_and_on_the_baumgarte_plant(tmp_path):
    baumgarte, on_file = furuta_scenarios(tmp_path)
    s1, s2 = load_scenario(baumgarte), load_scenario(on_file)
    plant = s2.plant()
    assert isinstance(plant, MujocoFilePlant)
    r1, r2 = s1.run(), s2.run()
    assert r1.success and r2.success
    diff = float(np.abs(r1.phis - r2.phis).max())
    assert diff <= 1e-5, diff  # rad: 2 um at the arm's 0.2 m
    # the arm's error: the Backward-Euler lag (h = 10 ms) of the move and of the pendulum's
    # reaction while it swings
    assert np.abs(r2.phis).max() < 0.02
    lo, hi = plant.source.ctrl_range["tau"]
    assert lo < r2.u.min() and r2.u.max() < hi  # MuJoCo did not clamp ctrl
    # the pendulum swung and hangs again (MuJoCo's own hinge angle, from the file's map)
    swing = [plant.source.to_mujoco(q, np.zeros(len(q)))[0][1] for q in r2.q]
    assert 0.01 < np.abs(swing).max() < 0.5
    zd = scenario_zero_dynamics(s2)
    # the hanging pendulum's swing, damped by its joint's damping: minimum phase, barely
    assert zd.classification == "minimum phase"
    assert -1.0 < zd.eigenvalues.real.max() < 0
    print(
        f"furuta: max |servo error| {np.abs(r1.phis).max():.3g} rad (Baumgarte), "
        f"{np.abs(r2.phis).max():.3g} rad (MuJoCo on the file), difference {diff:.2e} rad; "
        f"swing up to {np.abs(swing).max():.3f} rad; zero dynamics {zd.classification} "
        f"{np.round(zd.eigenvalues, 4)}"
    )


def test_the_generated_spatial_maps_run_in_the_mujoco_c_loop(tmp_path):
    """The spatial import's maps (and the export's of a spatial tree) are CasADi functions:
    the whole closed loop with MuJoCo on the file runs in C, as the Python loop does."""
    _, on_file = furuta_scenarios(tmp_path)
    s = load_scenario(on_file)
    in_c = s.replace(backend="compiled").run()
    in_python = s.replace(backend="vm").run()
    assert in_c.info.plant["loop"].startswith("C:"), in_c.info.plant["loop"]
    assert in_python.info.plant["loop"].startswith("Python:")
    np.testing.assert_allclose(in_c.q, in_python.q, rtol=0, atol=1e-12)
    # the export of the imported model: its tree map has a generated form too
    to_mj, to_nat = MujocoPlant(s.model).coordinates.functions()
    assert (to_mj.n_out(), to_nat.n_out()) == (3, 2)
