"""MuJoCo ``connect`` equalities in the MJCF import (servoctc.plants.mjcf_equality): a
four-bar linkage written here as a chain of three hinged links whose last link's end is
connected to the world. The import closes the loop with a PointCoincidence; the
Baumgarte plant of the imported model is compared with MuJoCo on the original file, whose
connect MuJoCo enforces softly (so this file's stiff variant sets solref/solimp: the
agreement is bounded by MuJoCo's softness, not by the map); `model export` writes the
loop back as a connect; what cannot be represented exactly is refused by name."""

from __future__ import annotations

import math

import numpy as np
import pytest

import servoctc as sc
from servoctc.elements import JointAngle, PointCoincidence
from servoctc.model.file import model_file_from_dict, read_model_file
from tests.helpers import servoctc

mujoco = pytest.importorskip("mujoco")

from servoctc.plants import write_mjcf  # noqa: E402
from servoctc.plants.mjcf_import import MjcfImportError, MujocoFilePlant  # noqa: E402

#: the connect as stiff as MuJoCo allows at a 1 ms step: time constant 2 timestep, the
#: largest impedance (0.9999, MuJoCo's mjMAXIMP; a larger one is clamped to it)
STIFF = 'solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"'


def fourbar(connect_extra: str = "", *, equality: str | None = None, world: str = "") -> str:
    """A four-bar: crank (0.4 m) at the world origin, coupler (1 m), rocker (0.7 m), the
    rocker's end connected to the world point it has at qpos0; a motor on the crank."""
    eq = equality or f'<connect name="close" body1="rocker" anchor="0.7 0 0" {connect_extra}/>'
    return f"""<mujoco model="fourbar">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.001" integrator="RK4"><flag contact="disable"/></option>
  <default>
    <joint type="hinge" axis="0 -1 0" damping="0.02"/>
    <geom type="capsule" size="0.02" density="1000"/>
  </default>
  <worldbody>{world}
    <body name="crank" axisangle="0 -1 0 1.0">
      <joint name="j_crank"/>
      <geom fromto="0 0 0 0.4 0 0"/>
      <body name="coupler" pos="0.4 0 0" axisangle="0 -1 0 -1.3">
        <joint name="j_coupler"/>
        <geom fromto="0 0 0 1.0 0 0"/>
        <body name="rocker" pos="1.0 0 0" axisangle="0 -1 0 -1.6">
          <joint name="j_rocker"/>
          <geom fromto="0 0 0 0.7 0 0"/>
          <site name="tip" pos="0.7 0 0"/>
          <site name="mid" pos="0.35 0.0 0.05"/>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>{eq}</equality>
  <actuator><motor name="drive" joint="j_crank" gear="1"/></actuator>
</mujoco>
"""


@pytest.fixture
def files(tmp_path):
    soft, stiff = tmp_path / "fourbar.xml", tmp_path / "fourbar_stiff.xml"
    soft.write_text(fourbar())
    stiff.write_text(fourbar(STIFF))
    return soft, stiff


def _moving_start(md: sc.Model, q: np.ndarray) -> np.ndarray:
    """A velocity on the loop: the null space of Phi_q at q, its largest entry 1 m/s."""
    v = np.linalg.svd(md.Phi_q(q))[2][-1]
    return v / np.abs(v).max()


def test_the_four_bar_imports_as_a_closed_loop(files):
    imp = sc.from_mjcf(files[0])
    md = imp.model
    assert (md.n, md.m, md.dof) == (6, 5, 1)
    close = md.constraints[-1]
    assert isinstance(close, PointCoincidence)
    assert (close.name, close.first) == ("close", "tip")
    # the world point is where MuJoCo's compiler put the anchor at qpos0
    m = mujoco.MjModel.from_xml_path(str(files[0]))
    np.testing.assert_allclose(imp.data["points"][close.second], m.eq_data[0][[3, 5]], atol=1e-15)
    q0 = imp.reference_pose
    assert np.abs(md.phi(q0)).max() < 1e-14
    assert any("MuJoCo enforces it softly (solref 0.02 1" in w for w in imp.warnings)
    # the maps on the loop: q -> qpos -> q
    qd = _moving_start(md, q0)
    qpos, qvel = imp.to_mujoco(q0, qd)
    q1, qd1 = imp.to_natural(qpos, qvel)
    np.testing.assert_allclose(q1, q0, atol=1e-14)
    np.testing.assert_allclose(qd1, qd, atol=1e-14)
    # a site of the rocker off its axis is a local point of the rocker's body
    assert imp.site_points["mid"] == "rocker_body.mid"


def _open_loop(path, seconds: float = 1.0, h: float = 1e-3):
    """Max over every point of the model of |Baumgarte - MuJoCo| (m), and MuJoCo's largest
    violation of the loop (m), from the reference pose moving, under ctrl 0.3 sin(5 t)."""
    imp = sc.from_mjcf(path)
    md = imp.model
    q = imp.reference_pose.copy()
    v = _moving_start(md, q)
    bg, mj = sc.BaumgartePlant(md), MujocoFilePlant(md, path)
    (qa, va), (qb, vb) = (q, v), (q, v)
    err = viol = 0.0
    for i in range(round(seconds / h)):
        u = np.array([0.3 * math.sin(5 * i * h)])
        qa, va = bg.step(qa, va, u, h)
        qb, vb = mj.step(qb, vb, u, h)
        pa, pb = md.positions(qa), md.positions(qb)
        err = max(err, max(float(np.abs(pa[k] - pb[k]).max()) for k in pa))
        viol = max(viol, float(np.abs(md.phi(qb)[-2:]).max()))
    return err, viol


def test_the_baumgarte_plant_moves_like_mujoco_on_the_original_file(files):
    """Stiff connect: 9.9e-7 m over 1 s (MuJoCo's own violation of the loop 2.7e-7 m);
    MuJoCo's default softness (solref 0.02, solimp 0.9-0.95): 3.2 mm, with the loop
    opening by up to 0.70 mm in MuJoCo: the bound is MuJoCo's softness, not the map."""
    err_stiff, viol_stiff = _open_loop(files[1])
    assert err_stiff < 1.5e-6 and viol_stiff < 5e-7
    err_soft, viol_soft = _open_loop(files[0])
    assert 1e-3 < err_soft < 5e-3 and 3e-4 < viol_soft < 1.5e-3


def test_closed_loop_on_both_plants(files):
    """The crank angle raised by 0.3 rad in 1 s, on the Baumgarte plant and on MuJoCo
    running the (stiff) original file: both track to 0.661 mrad, and agree to 2.1e-9 rad
    (3.3e-9 m in q); with MuJoCo's default softness they differ by 6.3e-5 rad."""
    imp = sc.from_mjcf(files[1])
    data = {**imp.data, "outputs": {"th": {"type": "joint_angle", "body_a": "crank_body"}}}
    md = model_file_from_dict(data, source="fourbar.toml").model
    assert isinstance(md.outputs[0], JointAngle)
    q0 = imp.reference_pose
    th0 = float(md.g(q0)[0])
    ref = sc.Reference({"th": th0 + 0.3 * sc.quintic(0.0, 1.0)})
    runs = {}
    for kind, plant in (("bg", sc.BaumgartePlant(md)), ("mj", MujocoFilePlant(md, files[1]))):
        ctrl = sc.ServoConstraintCTC(md, KP=50.0, KD=10.0, h=1e-3)
        runs[kind] = sc.simulate(md, ctrl, plant, ref, t_final=1.5, q0=q0)
    e_bg, e_mj = (np.abs(r.phis[:, 0]).max() for r in runs.values())
    assert 6e-4 < e_bg < 7e-4 and abs(e_mj - e_bg) < 1e-8
    np.testing.assert_allclose(runs["mj"].phis, runs["bg"].phis, rtol=0, atol=1e-8)
    np.testing.assert_allclose(runs["mj"].q, runs["bg"].q, rtol=0, atol=1e-8)


def test_model_export_round_trip(files, tmp_path):
    """import -> model file -> `servoctc model export`: MuJoCo loads it with the same
    masses and moments of inertia about y, the loop as a connect between the two points'
    sites (as stiff as MuJoCo allows at the export's step), and the same motion as the
    (stiff) original: 8.3e-9 m over 1 s at 1 ms."""
    toml = tmp_path / "fourbar.toml"
    p = servoctc("model", "import", str(files[1]), "--out", str(toml))
    assert p.returncode == 0, p.stderr
    assert "1 degrees of freedom" in p.stdout and "MuJoCo enforces it softly" in p.stderr
    out = tmp_path / "export.xml"
    p = servoctc("model", "export", str(toml), "--mjcf", str(out))
    assert p.returncode == 0, p.stderr
    b = mujoco.MjModel.from_xml_path(str(out))
    assert b.neq == 1 and int(b.eq_objtype[0]) == int(mujoco.mjtObj.mjOBJ_SITE)
    assert b.eq_solref[0].tolist() == [0.02, 1.0]  # 2 x the export's default 10 ms step
    # the motion: the export written for a 1 ms step, both files run at 1 ms
    mf = read_model_file(toml)
    write_mjcf(mf.model, out, timestep=1e-3, pose=mf.reference_pose)
    a, b = (mujoco.MjModel.from_xml_path(str(f)) for f in (files[1], out))
    np.testing.assert_allclose(b.body_mass, a.body_mass, rtol=1e-14)

    def iyy(m):
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        rot = [d.ximat[k].reshape(3, 3) for k in range(1, m.nbody)]
        return [(R @ np.diag(m.body_inertia[k + 1]) @ R.T)[1, 1] for k, R in enumerate(rot)]

    np.testing.assert_allclose(iyy(b), iyy(a), rtol=1e-12)
    da, db = mujoco.MjData(a), mujoco.MjData(b)
    db.qpos[:] = b.key_qpos[0]
    mujoco.mj_forward(a, da)
    v = np.linalg.svd(da.efc_J.reshape(-1, a.nv))[2][-1]
    da.qvel[:] = db.qvel[:] = v / np.abs(v).max()
    err, tip = 0.0, b.site("tip").id
    for i in range(1000):
        da.ctrl[:] = db.ctrl[:] = 0.3 * math.sin(5e-3 * i)
        mujoco.mj_step(a, da)
        mujoco.mj_step(b, db)
        err = max(err, np.abs(da.xpos[1:] - db.xpos[1:]).max())
        err = max(err, np.abs(da.site_xpos[0] - db.site_xpos[tip]).max())
    assert err < 3e-8


def test_the_export_based_mujoco_plant_runs_the_loop(files):
    """servoctc's MujocoPlant (MuJoCo on the export) keeps the loop closed too."""
    imp = sc.from_mjcf(files[1])
    md = imp.model
    plant = sc.plants.MujocoPlant(md)
    q, v = imp.reference_pose.copy(), _moving_start(md, imp.reference_pose)
    for _ in range(200):
        q, v = plant.step(q, v, np.array([0.2]), 1e-3)
    assert np.abs(md.phi(q)[-2:]).max() < 1e-6


@pytest.mark.parametrize(
    ("equality", "message"),
    [
        (
            '<weld name="w" body1="rocker"/>',
            "equality constraint 'w' (weld) is not supported",
        ),
        (
            '<joint name="jj" joint1="j_crank" joint2="j_rocker"/>',
            "equality constraint 'jj' (joint) is not supported",
        ),
        (
            '<connect name="c" body1="rocker" body2="crank" anchor="0.3 0 0"/>'
            '<weld name="w2" body1="coupler"/>',
            "equality constraint 'w2' (weld) is not supported",
        ),
    ],
)
def test_equalities_that_cannot_be_represented_are_refused_by_name(tmp_path, equality, message):
    path = tmp_path / "robot.xml"
    path.write_text(fourbar(equality=equality))
    with pytest.raises(MjcfImportError, match=message.replace("(", r"\(").replace(")", r"\)")):
        sc.from_mjcf(path)
    p = servoctc("model", "import", str(path), "--out", str(tmp_path / "m.toml"))
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]


def test_a_connect_in_a_spatial_tree_is_refused(tmp_path):
    path = tmp_path / "spatial.xml"
    path.write_text(
        """<mujoco><option><flag contact="disable"/></option><worldbody>
        <body name="a"><freejoint/><geom size="0.1"/></body>
        <body name="b" pos="1 0 0"><freejoint/><geom size="0.1"/></body></worldbody>
        <equality><connect name="ab" body1="a" body2="b" anchor="0.5 0 0"/></equality>
        </mujoco>"""
    )
    with pytest.raises(MjcfImportError, match=r"'ab' \(connect\) in a spatial tree"):
        sc.from_mjcf(path)


#: the world position of the rocker's tip at qpos0 (x, z), m
TIP = (0.9451547146684095, -0.6213418741193713)


def test_a_connect_between_sites_imports_the_same_loop(tmp_path, files):
    path = tmp_path / "sites.xml"
    path.write_text(
        fourbar(
            equality='<connect name="close" site1="tip" site2="anchor"/>',
            world=f'<site name="anchor" pos="{TIP[0]!r} 0 {TIP[1]!r}"/>',
        )
    )
    a, b = sc.from_mjcf(path).model, sc.from_mjcf(files[0]).model
    assert a.constraints[-1].describe() == {
        "type": "PointCoincidence",
        "name": "close",
        "first": "tip",
        "second": "anchor",
    }
    q = sc.from_mjcf(files[0]).reference_pose
    np.testing.assert_allclose(a.Phi_q(q), b.Phi_q(q), atol=1e-15)
    assert np.abs(a.phi(q)).max() < 1e-14


def test_connects_that_a_planar_tree_cannot_close_are_refused(tmp_path):
    path = tmp_path / "y.xml"
    path.write_text(
        fourbar(
            equality='<connect name="off" site1="tip" site2="anchor"/>',
            world=f'<site name="anchor" pos="{TIP[0]!r} 0.1 {TIP[1]!r}"/>',
        )
    )
    with pytest.raises(MjcfImportError, match=r"'off' .*differ in y by -0\.1 m"):
        sc.from_mjcf(path)
    path.write_text(fourbar(equality='<connect name="same" site1="tip" site2="mid"/>'))
    with pytest.raises(MjcfImportError, match=r"'same' .*one rigid body \('rocker'\)"):
        sc.from_mjcf(path)


def test_an_inactive_connect_is_left_out_with_a_warning(tmp_path):
    path = tmp_path / "off.xml"
    path.write_text(fourbar('active="false"'))
    imp = sc.from_mjcf(path)
    assert imp.model.m == 3 and any("inactive" in w for w in imp.warnings)


def test_a_scenario_runs_the_loop_on_mujoco_with_the_original_file(files, tmp_path):
    """import, add the task, run with `[plant] kind = "mujoco"` on the original file."""
    import pandas as pd

    toml = tmp_path / "fourbar.toml"
    assert servoctc("model", "import", str(files[1]), "--out", str(toml)).returncode == 0
    toml.write_text(
        toml.read_text() + '\n[outputs.th]\ntype = "joint_angle"\nbody_a = "crank_body"\n'
    )
    imp = sc.from_mjcf(files[1])
    coords = zip(imp.model.coordinates, imp.reference_pose, strict=True)
    state = ", ".join(f"{c} = {float(x)!r}" for c, x in coords)
    (tmp_path / "sc.toml").write_text(
        f"""name = "fourbar"
h = 0.001
t_final = 1.5
[model]
file = "fourbar.toml"
[gains]
KP = 50.0
KD = 10.0
[trajectory]
th = {{ kind = "smoothstep", t1 = 0.0, t2 = 1.0, order = 2, start = 1.0, rise = 0.3 }}
[initial_state]
q0 = {{ {state} }}
[plant]
kind = "mujoco"
mjcf = "{files[1].name}"
"""
    )
    (tmp_path / files[1].name).write_text(files[1].read_text())
    out = tmp_path / "out"
    p = servoctc("run", str(tmp_path / "sc.toml"), "--out", str(out), "--no-figure")
    assert p.returncode == 0, p.stderr
    assert "soft enforcement of its connect" in " ".join(p.stdout.split())
    df = pd.read_csv(out / "result.csv")
    assert np.abs(df.phis_1).max() < 7e-4  # the crank angle, rad (0.661 mrad)
    assert np.abs(df[[c for c in df if c.startswith("phi_")]].to_numpy()).max() < 1e-6
