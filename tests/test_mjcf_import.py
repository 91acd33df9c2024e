"""MJCF import (servoctc.plants.mjcf_import) on real third-party models, unmodified:
dm_control's suite/acrobot.xml and suite/cartpole.xml, gymnasium's
envs/mujoco/assets/inverted_double_pendulum.xml, read from the installed packages (the
``test-models`` extra); and its refusals, on small files written here.

* open loop: servoctc's Baumgarte plant of the imported model and MuJoCo on the original
  file, both RK4 at 1 ms, from a state of our choice under a ctrl history, agree on every
  body's and site's world position to <= 1e-6 m over 1 s;
* closed loop: a servo-constraint task on each run with MuJoCo on the original file
  (``[plant] kind = "mujoco"``, ``mjcf = ...``) tracks as with the Baumgarte plant to
  <= 0.1 mm, and its zero dynamics are classified;
* the round trip: the MJCF export of an imported model has the original's masses,
  inertias and motion.
"""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import servoctc as sc  # noqa: E402
from servoctc.analysis.zero_dynamics import scenario_zero_dynamics  # noqa: E402
from servoctc.model.file import read_model_file  # noqa: E402
from servoctc.plants import MujocoFilePlant, from_mjcf, to_mjcf  # noqa: E402
from servoctc.scenario.files import load_scenario  # noqa: E402
from tests.helpers import assert_import_refused  # noqa: E402


def _package_file(package: str, relative: str) -> Path:
    """A file shipped in an installed package, found without importing the package (which
    may need OpenGL); the test is skipped, saying why, when it is absent."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        pytest.skip(f"{package} is not installed (pip install 'servoctc[test-models]')")
    path = Path(next(iter(spec.submodule_search_locations))) / relative
    if not path.is_file():
        pytest.skip(f"{package} has no {relative}")
    return path


#: model -> (package, file, qpos, qvel, ctrl amplitude): a state of our choice and a
#: ctrl history ``amp sin(3 t)`` that keeps the carts inside their slider ranges
OPEN_LOOP = {
    "acrobot": ("dm_control", "suite/acrobot.xml", [2.6, -0.7], [1.5, -2.0], 0.8),
    "cartpole": ("dm_control", "suite/cartpole.xml", [0.1, 2.5], [0.3, 1.0], 0.2),
    "double_pendulum": (
        "gymnasium",
        "envs/mujoco/assets/inverted_double_pendulum.xml",
        [0.05, 2.8, 0.4],
        [0.2, -1.0, 1.5],
        0.02,
    ),
}


def _rk4(m):
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.opt.timestep = 1e-3
    return m


def _world_positions(imp, m, d) -> dict[str, np.ndarray]:
    out = {}
    for table, kind, arr in (
        (imp.body_points, mujoco.mjtObj.mjOBJ_BODY, d.xpos),
        (imp.site_points, mujoco.mjtObj.mjOBJ_SITE, d.site_xpos),
    ):
        for name, ref in table.items():
            out[ref] = np.asarray(arr[mujoco.mj_name2id(m, kind, name)])[[0, 2]].copy()
    return out


def test_what_the_import_reads_from_each_file():
    acro = from_mjcf(_package_file("dm_control", "suite/acrobot.xml"))
    assert acro.model.coordinates == ("x_lower_arm", "z_lower_arm", "x_tip", "z_tip")
    assert acro.model.input_names == ("elbow",)
    assert acro.ctrl_range == {"elbow": (-1.0, 1.0)}
    assert acro.warnings == ()  # constraints (and so contacts) are disabled in the file
    d = acro.model.describe()
    (torque,) = d["actuators"]
    # axis +y turns clockwise in the x-z view: gear 2 becomes -2 on the counter-clockwise angle
    assert (torque["type"], torque["gear"], torque["body_b"]) == (
        "JointTorque",
        -2.0,
        "upper_arm_body",
    )
    assert [f["damping"] for f in d["forces"]] == [0.05, 0.05]
    cart = from_mjcf(_package_file("dm_control", "suite/cartpole.xml"))
    assert cart.warnings == (
        "joint 'slider' is limited to [-1.8, 1.8]; servoctc does not model joint limits "
        "(MuJoCo applies them where the motion reaches them)",
    )
    assert cart.model.input_names == ("slide",) and cart.model.H(cart.reference_pose)[0, 0] == 10
    gym = from_mjcf(_package_file("gymnasium", "envs/mujoco/assets/inverted_double_pendulum.xml"))
    assert gym.model.gravity.vector(("x", "z")).tolist() == [1e-5, -9.81]  # MuJoCo's vector
    assert [f["damping"] for f in gym.model.describe()["forces"]] == [0.05, 0.05, 0.05]
    assert gym.model.H(gym.reference_pose)[0, 0] == 500.0


@pytest.mark.parametrize("key", list(OPEN_LOOP))
def test_open_loop_the_imported_model_moves_as_mujoco_on_the_original_file(key):
    package, rel, qpos, qvel, amp = OPEN_LOOP[key]
    path = _package_file(package, rel)
    imp = from_mjcf(path)
    m = _rk4(mujoco.MjModel.from_xml_path(str(path)))
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = qpos, qvel
    q, qd = imp.to_natural(d.qpos, d.qvel)
    imp.model.check_state(q, qd, tol=1e-12)
    back = imp.to_mujoco(q, qd)
    np.testing.assert_allclose(back[0], qpos, rtol=0, atol=1e-14)
    np.testing.assert_allclose(back[1], qvel, rtol=0, atol=1e-14)
    plant = sc.BaumgartePlant(imp.model, backend="vm")
    err = 0.0
    for k in range(1000):
        u = np.array([amp * math.sin(3e-3 * k)])
        d.ctrl[:] = u
        mujoco.mj_step(m, d)
        q, qd = plant.step(q, qd, u, 1e-3)
        assert d.nefc == 0  # no joint limit reached
        ours = imp.model.positions(q)
        for ref, xz in _world_positions(imp, m, d).items():
            err = max(err, float(np.abs(ours[ref] - xz).max()))
    assert err <= 1e-6, err
    print(f"{key}: open-loop max position difference over 1 s: {err:.2e} m")


#: model -> (package, file, qpos at the start, output entry, output name, rise (m))
CLOSED_LOOP = {
    # the arm hanging, its elbow bent 0.3 rad at a static equilibrium; the tip rises 2 cm
    "acrobot": (
        "dm_control",
        "suite/acrobot.xml",
        [3.0670169114351067, 0.3],
        'type = "component"\npoint = "tip"\naxis = "z"',
        "tip_z",
        0.02,
    ),
    "cartpole": (
        "dm_control",
        "suite/cartpole.xml",
        [0.0, math.pi],
        'type = "coordinate"\ncoordinate = "x_cart"',
        "x_cart",
        0.3,
    ),
    "double_pendulum": (
        "gymnasium",
        "envs/mujoco/assets/inverted_double_pendulum.xml",
        [0.0, math.pi, 0.0],
        'type = "coordinate"\ncoordinate = "x_cart"',
        "x_cart",
        0.2,
    ),
}


def _scenario_files(tmp_path: Path, key: str) -> tuple[Path, Path]:
    package, rel, qpos, output, name, rise = CLOSED_LOOP[key]
    path = _package_file(package, rel)
    imp = from_mjcf(path)
    (tmp_path / "model.toml").write_text(f"{imp.text}\n[outputs.{name}]\n{output}\n")
    q0, _ = imp.to_natural(qpos, np.zeros(len(qpos)))
    md = read_model_file(tmp_path / "model.toml").model
    start = float(md.g(q0)[0])
    coords = md.coordinates
    q0s = ", ".join(f"{c} = {float(x)!r}" for c, x in zip(coords, q0, strict=True))
    kp = ", ".join(f"{c} = 50.0" for c in coords)
    kd = ", ".join(f"{c} = 10.0" for c in coords)
    files = []
    for kind in ("baumgarte", "mujoco"):
        extra = f'mjcf = "{path}"\n' if kind == "mujoco" else ""
        f = tmp_path / f"{kind}.toml"
        f.write_text(
            f'name = "{key}"\nh = 0.01\nt_final = 4.0\n[model]\nfile = "model.toml"\n'
            f"[gains]\nKP = {{ {kp} }}\nKD = {{ {kd} }}\n[trajectory]\n"
            f'{name} = {{ kind = "smoothstep", t1 = 0.5, t2 = 2.0, order = 4, '
            f"start = {start!r}, rise = {rise} }}\n"
            f'[initial_state]\nq0 = {{ {q0s} }}\n[plant]\nkind = "{kind}"\n{extra}'
        )
        files.append(f)
    return files[0], files[1]


@pytest.mark.parametrize("key", list(CLOSED_LOOP))
def test_closed_loop_mujoco_on_the_original_file_tracks_as_the_baumgarte_plant(tmp_path, key):
    baumgarte, on_file = _scenario_files(tmp_path, key)
    s1, s2 = load_scenario(baumgarte), load_scenario(on_file)
    plant = s2.plant()
    assert isinstance(plant, MujocoFilePlant)
    assert plant.describe()["mjcf"] == str(_package_file(*CLOSED_LOOP[key][:2]))
    r1, r2 = s1.run(), s2.run()
    assert r1.success and r2.success
    diff = float(np.abs(r1.phis - r2.phis).max())
    assert diff <= 1e-4, diff
    lo, hi = plant.source.ctrl_range[s2.model.input_names[0]]
    assert lo < r2.u.min() and r2.u.max() < hi  # MuJoCo did not clamp ctrl
    zd = scenario_zero_dynamics(s2)
    # the joints' damping damps the hanging pendulums' swing: minimum phase, barely
    assert zd.classification == "minimum phase"
    assert -0.3 < zd.eigenvalues.real.min() and zd.eigenvalues.real.max() < 0
    print(
        f"{key}: max |servo error| {np.abs(r1.phis).max():.3g} (Baumgarte), "
        f"{np.abs(r2.phis).max():.3g} (MuJoCo on the file), difference {diff:.2e}; "
        f"zero dynamics {zd.classification} {np.round(zd.eigenvalues, 5)}"
    )


@pytest.mark.parametrize("key", list(OPEN_LOOP))
def test_the_mjcf_export_of_an_imported_model_is_the_original(key):
    package, rel, qpos, qvel, amp = OPEN_LOOP[key]
    path = _package_file(package, rel)
    imp = from_mjcf(path)
    ex = to_mjcf(imp.model, pose=imp.reference_pose)
    m1 = _rk4(mujoco.MjModel.from_xml_path(str(path)))
    m2 = _rk4(mujoco.MjModel.from_xml_string(ex.xml))
    d1, d2 = mujoco.MjData(m1), mujoco.MjData(m2)

    def turns(m, b: int) -> bool:
        while b:
            adr, num = m.body_jntadr[b], m.body_jntnum[b]
            if any(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE for j in range(adr, adr + num)):
                return True
            b = m.body_parentid[b]
        return False

    def moving(m, d) -> list[tuple[float, float]]:
        """(mass, inertia about the world y axis through the CoG; 0 for a body that only
        translates, whose inertia enters no equation) of each moving body."""
        mujoco.mj_kinematics(m, d)
        out = []
        for b in range(1, m.nbody):
            if m.body_weldid[b] == 0:
                continue
            R = d.ximat[b].reshape(3, 3)
            iy = float((R @ np.diag(m.body_inertia[b]) @ R.T)[1, 1]) if turns(m, b) else 0.0
            out.append((float(m.body_mass[b]), iy))
        return out

    d1.qpos[:] = m1.qpos0
    d2.qpos[:] = m2.key("reference_pose").qpos
    a, b = moving(m1, d1), moving(m2, d2)
    assert [x[0] for x in a] == pytest.approx([x[0] for x in b], rel=1e-14)
    assert [x[1] for x in a] == pytest.approx([x[1] for x in b], rel=1e-12)
    d1.qpos[:], d1.qvel[:] = qpos, qvel
    q, qd = imp.to_natural(d1.qpos, d1.qvel)
    d2.qpos[:], d2.qvel[:] = ex.coordinates.to_mujoco(q, qd)
    err = 0.0
    for k in range(1000):
        d1.ctrl[:] = d2.ctrl[:] = amp * math.sin(3e-3 * k)
        mujoco.mj_step(m1, d1)
        mujoco.mj_step(m2, d2)
        q1 = imp.to_natural(d1.qpos, d1.qvel)[0]
        err = max(err, float(np.abs(q1 - ex.coordinates.from_mujoco(d2.qpos, d2.qvel)[0]).max()))
    assert err <= 1e-12, err


def test_the_cli_writes_the_model_file_and_the_plant_refuses_another_model(tmp_path):
    path = _package_file("dm_control", "suite/cartpole.xml")
    out = tmp_path / "cp.toml"
    res = subprocess.run(
        [sys.executable, "-m", "servoctc", "model", "import", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    assert res.stderr.startswith("warning: joint 'slider' is limited to [-1.8, 1.8]")
    assert "wrote" in res.stdout and "inputs slide" in res.stdout
    mf = read_model_file(out)
    imp = from_mjcf(path)
    np.testing.assert_array_equal(mf.model.M, imp.model.M)
    np.testing.assert_array_equal(mf.reference_pose, imp.reference_pose)
    assert tomllib.loads(out.read_text())["model"]["coordinates"] == list(imp.model.coordinates)
    other = from_mjcf(_package_file("dm_control", "suite/acrobot.xml")).model
    with pytest.raises(sc.ConfigError, match=r"MujocoFilePlant: model 'acrobot' is not the import"):
        MujocoFilePlant(other, path)


HEAD = '<mujoco model="t"><option><flag contact="disable"/></option><worldbody>'
ARM = (
    '<body name="a" pos="0 0 1"><joint name="j" type="hinge" axis="0 1 0"/>'
    '<geom type="capsule" fromto="0 0 0 0 0 -1" size="0.05" mass="1"/>{inner}</body>'
)
REFUSED = [
    (
        HEAD
        + ARM.format(inner="")
        + '<body name="b" pos="1 0 1"><joint type="hinge" axis="0 1 0"/>'
        '<geom type="sphere" size="0.1"/></body></worldbody><equality><weld name="loop" '
        'body1="a" body2="b"/></equality></mujoco>',
        "equality constraint 'loop' (weld) is not supported",
    ),
    (
        '<mujoco><worldbody><geom name="floor" type="plane" size="2 2 .1"/>'
        + ARM.format(inner="").replace("<geom ", '<geom name="link" ')
        + "</worldbody></mujoco>",
        "contacts are enabled between geoms 'floor' and 'link'; servoctc has no contacts",
    ),
    (
        HEAD + ARM.format(inner="") + '</worldbody><actuator><position name="servo" joint="j" '
        'kp="10"/></actuator></mujoco>',
        "actuator 'servo' is not a motor (a position or velocity servo",
    ),
    (
        HEAD
        + ARM.format(inner='<site name="s1"/><site name="s2" pos="0 0 -1"/>')
        + '</worldbody><tendon><spatial name="rope" range="0 1"><site site="s1"/>'
        '<site site="s2"/></spatial></tendon></mujoco>',
        "tendon 'rope' is limited to [0, 1]; servoctc does not model tendon limits",
    ),
    (  # spatial trees (tests/test_mjcf_spatial.py): what they cannot map
        HEAD
        + ARM.format(inner="").replace('type="hinge" axis="0 1 0"', 'type="ball" damping="0.1"')
        + "</worldbody></mujoco>",
        "ball joint 'j' has damping; not supported",
    ),
    (
        HEAD
        + ARM.format(
            inner='<body name="c" pos="0 0 -1"><joint name="k" type="slide" axis="1 0 0"/>'
            '<geom type="sphere" size="0.1"/></body>'
        ).replace('axis="0 1 0"', 'axis="0 0 1"')
        + "</worldbody></mujoco>",
        "slide 'k' in a spatial tree is not supported",
    ),
    (
        HEAD
        + ARM.format(inner="").replace(
            '<joint name="j" type="hinge" axis="0 1 0"/>',
            '<joint name="j" type="hinge" axis="1 0 0"/>'
            '<joint name="j2" type="hinge" axis="0 1 0"/>',
        )
        + "</worldbody></mujoco>",
        "body 'a' has 2 joints; the spatial import maps one hinge, ball or free joint per body",
    ),
]


@pytest.mark.parametrize(("xml", "message"), REFUSED)
def test_what_cannot_be_represented_is_refused_by_name_in_one_line(tmp_path, xml, message):
    path = tmp_path / "robot.xml"
    path.write_text(xml)
    assert_import_refused(path, message)


def test_stiffness_springref_and_armature_of_a_hinge_are_imported(tmp_path):
    """A pendulum with a torsion spring off its rest angle, an armature and a motor:
    MuJoCo's accelerations equal the imported model's."""
    path = tmp_path / "p.xml"
    path.write_text(
        HEAD + '<body name="a" pos="0 0 1"><joint name="j" type="hinge" axis="0 -1 0" '
        'stiffness="3" springref="0.4" damping="0.2" armature="0.05" ref="0.1"/>'
        '<geom type="capsule" fromto="0 0 0 0.8 0 -0.3" size="0.05" mass="1.5"/>'
        '</body></worldbody><actuator><motor name="tau" joint="j" gear="1.5"/></actuator>'
        "</mujoco>"
    )
    imp = from_mjcf(path)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    for qpos, qvel, u in ((0.7, -1.2, 0.3), (-2.0, 2.5, -1.0)):
        d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, u
        mujoco.mj_forward(m, d)
        q, qd = imp.to_natural([qpos], [qvel])
        md = imp.model
        A = np.block([[md.M, md.Phi_q(q).T], [md.Phi_q(q), np.zeros((md.m, md.m))]])
        rhs = np.r_[md.Q_g + md.Q_f(q, qd) + md.H(q) @ [u], -md.gamma(q, qd)]
        qdd = np.linalg.solve(A, rhs)[: md.n]
        # the natural-coordinate acceleration of MuJoCo's qacc: x = r + R(qpos) x0
        eps = 1e-6
        plus = imp.to_natural(
            [qpos + eps * qvel + 0.5 * eps**2 * d.qacc[0]], [qvel + eps * d.qacc[0]]
        )
        minus = imp.to_natural(
            [qpos - eps * qvel + 0.5 * eps**2 * d.qacc[0]], [qvel - eps * d.qacc[0]]
        )
        np.testing.assert_allclose((plus[1] - minus[1]) / (2 * eps), qdd, rtol=0, atol=1e-7)


def test_the_mujoco_plant_records_the_inputs_it_applied(tmp_path):
    """MuJoCo clamps ctrl to ctrlrange: a cart moved 0.3 m in 0.4 s needs more than the
    cart-pole's ctrl of 1 (10 N). The run records what MuJoCo applied where it differs
    (``u_applied_slide`` = the command clipped to [-1, 1]) and ``servoctc run`` says when,
    in one line (issue 25)."""
    _, on_file = _scenario_files(tmp_path, "cartpole")
    fast = tmp_path / "fast.toml"
    fast.write_text(on_file.read_text().replace("t1 = 0.5, t2 = 2.0", "t1 = 0.5, t2 = 0.9"))
    res = subprocess.run(
        [sys.executable, "-m", "servoctc", "run", str(fast), "--out", "o", "-q", "--no-figure"],
        capture_output=True,
        text=True,
        check=False,
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    lines = res.stderr.splitlines()
    assert lines[-1].startswith(
        "warning: the plant applied other inputs than the controller commanded: slide (t in ["
    ), lines
    assert lines[-1].endswith(
        "s) (MuJoCo clamps ctrl to its ctrlrange); result.csv records them as u_applied_<input>"
    )
    import pandas as pd

    df = pd.read_csv(tmp_path / "o" / "result.csv")
    u, ua = df["u_slide"].to_numpy(), df["u_applied_slide"].to_numpy()
    np.testing.assert_array_equal(ua, np.clip(u, -1.0, 1.0))
    assert np.abs(u).max() > 1.0
    from servoctc.output.io import load_run

    loaded = load_run(tmp_path / "o")
    np.testing.assert_array_equal(loaded.u_applied[:, 0], ua)
    assert list(loaded.columns()) == list(df.columns)
    # the Baumgarte plant applies what it is given: no such column
    r = load_scenario(fast).replace(plant_kind="baumgarte", mjcf=None).run()
    assert r.u_applied is None and "u_applied_slide" not in r.columns()


def _accelerations_agree(imp, path, states) -> None:
    """MuJoCo's qacc, carried into natural coordinates by the import's map, equals the
    imported model's accelerations (its KKT system) at each ``(qpos, qvel, ctrl)``."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    md = imp.model
    for qpos, qvel, u in states:
        d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, u
        mujoco.mj_forward(m, d)
        q, qd = imp.to_natural(d.qpos, d.qvel)
        A = np.block([[md.M, md.Phi_q(q).T], [md.Phi_q(q), np.zeros((md.m, md.m))]])
        rhs = np.r_[md.Q_g + md.Q_f(q, qd) + md.H(q) @ np.atleast_1d(u), -md.gamma(q, qd)]
        qdd = np.linalg.solve(A, rhs)[: md.n]
        eps = 1e-6
        a, v, x = d.qacc.copy(), d.qvel.copy(), d.qpos.copy()
        plus = imp.to_natural(x + eps * v + 0.5 * eps**2 * a, v + eps * a)[1]
        minus = imp.to_natural(x - eps * v + 0.5 * eps**2 * a, v - eps * a)[1]
        np.testing.assert_allclose((plus - minus) / (2 * eps), qdd, rtol=0, atol=1e-6)


def test_welded_bodies_and_a_body_free_in_the_plane(tmp_path):
    """A body on slides x and z and a hinge (free in the plane), a welded 'hand' body with
    a site on its child link, a body welded to the world, gravity with an x component."""
    path = tmp_path / "free.xml"
    path.write_text(
        '<mujoco model="free"><option gravity="0.5 0 -9.81"><flag contact="disable"/>'
        '</option><worldbody><body name="post" pos="1 0 0"><geom type="box" size=".1 .1 .1"/>'
        '</body><body name="base" pos="0.2 0 1"><joint name="bx" type="slide" axis="1 0 0"/>'
        '<joint name="bz" type="slide" axis="0 0 1" damping="0.3"/>'
        '<joint name="bth" type="hinge" axis="0 -1 0"/>'
        '<geom type="box" size="0.2 0.05 0.1" mass="2"/>'
        '<body name="arm" pos="0.2 0 0"><joint name="j" type="hinge" axis="0 1 0" '
        'damping="0.05"/><geom type="capsule" fromto="0 0 0 0.4 0 0.1" size="0.02" mass="0.5"/>'
        '<body name="hand" pos="0.4 0 0.1" euler="0 30 0"><geom type="sphere" size="0.05" '
        'mass="0.2" pos="0.05 0 0"/><site name="finger" pos="0.1 0 0.02"/></body></body>'
        '</body></worldbody><actuator><motor name="push_x" joint="bx"/>'
        '<motor name="tau" joint="j" gear="0.5"/></actuator></mujoco>'
    )
    imp = from_mjcf(path)
    md = imp.model
    assert imp.body_points["post"] == "post" and imp.body_points["hand"] == "arm_body.hand"
    assert imp.site_points["finger"] == "finger"  # the arm's second basic point
    assert md.gravity.vector(("x", "z")).tolist() == [0.5, -9.81]
    assert (md.n, md.m, md.dof) == (6, 2, 4)
    _accelerations_agree(
        imp,
        path,
        [
            ([0.1, -0.2, 0.3, 0.8], [0.5, -0.4, 1.0, -2.0], [1.0, -0.3]),
            ([0, 0, -2.5, 2.0], [0, 1.0, 0.2, 3.0], [0.0, 2.0]),
        ],
    )
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    d.qpos[:] = [0.1, -0.2, 0.3, 0.8]
    mujoco.mj_kinematics(m, d)
    q, _ = imp.to_natural(d.qpos, d.qvel)
    pos = md.positions(q)
    for name, ref in imp.body_points.items():
        xz = d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)][[0, 2]]
        np.testing.assert_allclose(pos[ref], xz, rtol=0, atol=1e-14)
    xz = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "finger")][[0, 2]]
    np.testing.assert_allclose(pos["finger"], xz, rtol=0, atol=1e-14)


def test_gravity_as_a_vector_in_a_model_file():
    from servoctc.model.file import model_file_from_dict

    data = {
        "model": {"name": "m", "coordinates": ["x", "z"]},
        "gravity": {"vector": [1.0, -9.0]},
        "points": {"P": ["x", "z"]},
        "point_masses": {"b": {"point": "P", "mass": 2.0}},
    }
    md = model_file_from_dict(data).model
    assert md.Q_g.tolist() == [2.0, -18.0]
    assert md.describe()["gravity"] == {
        "g": math.hypot(1.0, 9.0),
        "axis": "z",
        "vector": [1.0, -9.0],
    }
    data["gravity"]["g"] = 9.81
    with pytest.raises(sc.ModelError, match=r"m.toml: gravity: give either vector or g and axis"):
        model_file_from_dict(data, source="m.toml")
