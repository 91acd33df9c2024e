"""MuJoCo in the loop (servoctc.plants): the MJCF export, its refusals, the coordinate
maps, and MuJoCo's dynamics against servoctc's own (independent formulations: MuJoCo in
joint coordinates with its own RK4, servoctc in natural coordinates with Baumgarte)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from servoctc import BaumgartePlant, Model, simulate
from servoctc.analysis.stability import equilibrium
from servoctc.elements import Cable, Gravity, LinearDrive, Point, PointMass, RigidDistance
from servoctc.equations import static_balance
from servoctc.model.library import load_builtin, read_builtin
from servoctc.plants import MjcfExportError, to_mjcf
from tests.helpers import servoctc

try:
    import mujoco  # noqa: F401

    HAVE_MUJOCO = True
except ImportError:
    HAVE_MUJOCO = False
needs_mujoco = pytest.mark.skipif(
    not HAVE_MUJOCO, reason="mujoco is not installed: pip install 'servoctc[mujoco]'"
)


def _consistent_acroboter_state(rng):
    """A random state of the planar ACROBOTER on its constraint |P3 P4| = 0.4 m."""
    q = np.array([0.1, 0.05, -0.7, -0.2, -1.5, 0.0, 0.0]) + rng.normal(0, 0.05, 7)
    phi, w = rng.uniform(-0.5, 0.5), rng.normal(0, 1.0)
    v = rng.normal(0, 0.3, 7)
    q[5], q[6] = q[3] + 0.4 * math.cos(phi), q[4] + 0.4 * math.sin(phi)
    v[5], v[6] = v[3] - 0.4 * math.sin(phi) * w, v[4] + 0.4 * math.cos(phi) * w
    return q, v


def spatial_crane() -> Model:
    """A small spatial model: a cart on the x rail, a trolley on it along y, a load
    hanging on a cable, free in 3-D; drives on the cart and the trolley."""
    return Model(
        coordinates=("xc", "yc", "xL", "yL", "zL"),
        points=(Point("C", ("xc", "yc", 0.0)), Point("L", ("xL", "yL", "zL"))),
        bodies=(PointMass("cart", "C", 10.0), PointMass("load", "L", 5.0)),
        actuators=(LinearDrive("xc", name="Fx"), LinearDrive("yc", name="Fy"), Cable("C", "L")),
        gravity=Gravity(9.81),
        axes=("x", "y", "z"),
        name="spatial_crane",
    )


# -- the export and its refusals (no MuJoCo needed) ---------------------------------------
def four_bar() -> Model:
    """A closed chain O - P1 - P2 - Q (O, Q fixed): no tree of joints represents it."""
    return Model(
        coordinates=("x1", "z1", "x2", "z2"),
        points=(
            Point("O", (0.0, 0.0)),
            Point("P1", ("x1", "z1")),
            Point("P2", ("x2", "z2")),
            Point("Q", (1.0, 0.0)),
        ),
        bodies=(PointMass("m1", "P1", 1.0), PointMass("m2", "P2", 1.0)),
        constraints=(
            RigidDistance("O", "P1", 0.5, name="crank"),
            RigidDistance("P1", "P2", 1.0, name="coupler"),
            RigidDistance("P2", "Q", 0.5, name="rocker"),
        ),
        actuators=(LinearDrive("x1"),),
    )


def test_export_refuses_what_it_cannot_represent():
    with pytest.raises(MjcfExportError, match=r"RigidDistance 'rocker' between 'P2' and 'Q'"):
        to_mjcf(four_bar())
    cp = load_builtin("cart_pole")
    bad = Model(
        coordinates=cp.coordinates,
        points=cp.points,
        bodies=cp.bodies,
        constraints=cp.constraints,
        actuators=(LinearDrive("xb", name="F_bob"),),
    )
    with pytest.raises(MjcfExportError, match=r"LinearDrive 'F_bob': coordinate 'xb'"):
        to_mjcf(bad)
    md = Model(
        coordinates=("x", "z", "x2"),
        points=(Point("P", ("x", "z")), Point("Q", ("x2", "z"))),
        bodies=(PointMass("a", "P", 1.0), PointMass("b", "Q", 1.0)),
        actuators=(LinearDrive("x"),),
    )
    with pytest.raises(MjcfExportError, match=r"PointMass 'b' and PointMass 'a' share .*'z'"):
        to_mjcf(md)


def test_tree_joints_of_the_cart_pole_and_the_arm():
    """The cart-pole's rod and the arm's links become hinges (the rod's at the cart, the
    arm's at the fixed shoulder and at the elbow, link2 a child of link1)."""
    assert to_mjcf(load_builtin("cart_pole")).coordinates.joints == ("xc", "rod.angle")
    arm = to_mjcf(load_builtin("two_link_arm"))
    assert arm.coordinates.joints == ("link1.angle", "link2.angle")
    assert [f.parent for f in arm.coordinates.frames] == [-1, 0]


def test_cli_export_refusal_is_one_line_with_exit_code_2(tmp_path):
    out = tmp_path / "cp.xml"
    model = tmp_path / "four_bar.toml"
    model.write_text(FOUR_BAR_TOML)
    r = servoctc("model", "export", str(model), "--mjcf", str(out))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "RigidDistance 'rocker'" in lines[0]
    assert not out.exists()
    ok = servoctc("model", "export", "crane", "--mjcf", str(out))
    assert ok.returncode == 0 and out.exists()


FOUR_BAR_TOML = """
[model]
name = "four_bar"
coordinates = ["x1", "z1", "x2", "z2"]

[points]
O = [0.0, 0.0]
P1 = ["x1", "z1"]
P2 = ["x2", "z2"]
Q = [1.0, 0.0]

[point_masses.m1]
point = "P1"
mass = 1.0

[point_masses.m2]
point = "P2"
mass = 1.0

[constraints.crank]
type = "distance"
first = "O"
second = "P1"
length = 0.5

[constraints.coupler]
type = "distance"
first = "P1"
second = "P2"
length = 1.0

[constraints.rocker]
type = "distance"
first = "P2"
second = "Q"
length = 0.5

[actuators.F]
type = "linear_drive"
coordinate = "x1"
"""


def test_coordinate_map_round_trip():
    rng = np.random.default_rng(3)
    cmap = to_mjcf(load_builtin("acroboter_planar")).coordinates
    for _ in range(5):
        q, v = _consistent_acroboter_state(rng)
        qpos, qvel = cmap.to_mujoco(q, v)
        q2, v2 = cmap.from_mujoco(qpos, qvel)
        assert np.abs(q2 - q).max() < 1e-14 and np.abs(v2 - v).max() < 1e-14


# -- MuJoCo's model against servoctc's ----------------------------------------------------
def _with_mass_on_p4():
    """The planar ACROBOTER with a 1.3 kg point mass on P4, a basic point of the swinging
    unit: merged into the unit's MuJoCo body (mass, CoG and inertia combined)."""
    md = load_builtin("acroboter_planar")
    return Model(
        coordinates=md.coordinates,
        points=md.points,
        bodies=(*md.bodies, PointMass("extra", "P4", 1.3)),
        actuators=md.actuators,
        outputs=md.outputs,
        gravity=md.gravity,
    )


@needs_mujoco
def test_exported_file_loads(tmp_path):
    import mujoco

    from servoctc.plants import write_mjcf

    path = write_mjcf(load_builtin("acroboter_planar"), tmp_path / "acroboter.xml")
    m = mujoco.MjModel.from_xml_path(str(path))
    assert (m.nq, m.nv, m.nu) == (6, 6, 5)
    assert m.body_mass.sum() == pytest.approx(20.0 + 0.5 + 9.3, abs=1e-12)
    assert m.opt.gravity.tolist() == [0.0, 0.0, -9.81]


@needs_mujoco
@pytest.mark.parametrize(
    "name", ["acroboter_planar", "mass_on_p4", "cart_pole", "two_link_arm", "spatial_crane"]
)
def test_kinetic_energy_and_points_are_servoctcs(name):
    """MuJoCo's kinetic energy (its mass matrix in joint coordinates) and its sites'
    positions equal servoctc's at random states on the constraints."""
    import mujoco

    from servoctc.plants import MujocoPlant

    if name == "mass_on_p4":
        md, q0 = _with_mass_on_p4(), read_builtin("acroboter_planar").reference_pose
    elif name == "spatial_crane":
        md, q0 = spatial_crane(), np.array([0.1, -0.2, 0.4, 0.3, -1.5])
    else:
        mf = read_builtin(name)
        md, q0 = mf.model, mf.reference_pose
    plant = MujocoPlant(md)
    m, rng = plant.mj_model, np.random.default_rng(7)
    for _ in range(3):
        q, v = _state_on_constraints(md, q0, rng)
        sites, ref = plant.site_positions(q), md.positions(q)
        assert max(np.abs(sites[k] - ref[k]).max() for k in ref) < 1e-14
        plant.accelerations(q, v, np.zeros(md.l))
        _, qvel = plant.coordinates.to_mujoco(q, v)
        Mv = np.zeros(m.nv)
        mujoco.mj_mulM(m, plant.mj_data, Mv, qvel)
        assert 0.5 * qvel @ Mv == pytest.approx(0.5 * v @ md.M @ v, rel=1e-10)


def _state_on_constraints(md, q, rng):
    """``q`` and a random velocity projected onto the constraints' tangent space."""
    v = rng.normal(0, 0.5, md.n)
    Pq = md.Phi_q(q)
    return q, (v - np.linalg.pinv(Pq) @ (Pq @ v)) if Pq.size else v


@needs_mujoco
@pytest.mark.parametrize("name", ["acroboter_planar", "crane", "cart_pole", "two_link_arm"])
def test_accelerations_agree_with_the_constrained_equations(name):
    """MuJoCo's qacc (joint coordinates) equals eq. (15)'s qdd (natural coordinates),
    carried to joint coordinates by the map's derivative (central differences along the
    motion), at states on the constraints under inputs of either sign."""
    from servoctc.plants import MujocoPlant

    mf = read_builtin(name)
    md = mf.model
    plant = MujocoPlant(md, unilateral_cables=False)
    bg = BaumgartePlant(md, backend="vm")
    cmap, rng, eps = plant.coordinates, np.random.default_rng(11), 1e-5
    for _ in range(3):
        q, v = _state_on_constraints(md, mf.reference_pose, rng)
        u = rng.normal(0, 20, md.l)
        qdd, _ = bg.acceleration(q, v, u)
        ahead = cmap.to_mujoco(q + eps * v + 0.5 * eps**2 * qdd, v + eps * qdd)[1]
        behind = cmap.to_mujoco(q - eps * v + 0.5 * eps**2 * qdd, v - eps * qdd)[1]
        expected = (ahead - behind) / (2 * eps)
        qacc = plant.accelerations(q, v, u)
        assert np.abs(qacc - expected).max() <= 1e-6 * max(1.0, np.abs(qacc).max())


@needs_mujoco
def test_statics_at_the_planar_start_pose():
    """Under the static inputs servoctc computes at the reference pose, MuJoCo's
    accelerations vanish (<= 1e-9)."""
    from servoctc.plants import MujocoPlant

    mf = read_builtin("acroboter_planar")
    md = mf.model
    eq = equilibrium(md, md.g(mf.reference_pose), mf.reference_pose)
    w = np.concatenate([eq.q, eq.u, eq.lam])
    assert np.abs(np.array(static_balance(md)(w, eq.p)[0])).max() < 1e-10
    q, u = eq.q, eq.u
    assert u[1:4].min() > 0  # cables pull
    qacc = MujocoPlant(md).accelerations(q, np.zeros(md.n), u)
    assert np.abs(qacc).max() <= 1e-9


def _open_loop(case, t0: float, t_len: float = 0.5, dt: float = 1e-3):
    """Largest world-position difference (m) of all points between servoctc's plant and
    MuJoCo's, both given the input history of a servoctc run from its state at t0,
    integrated with RK4 steps of dt."""
    from servoctc.plants import MujocoPlant

    res = case.replace(t_final=t0 + t_len).run()
    h, md = case.h, case.model
    sub, i0 = round(h / dt), round(t0 / h)
    bg = BaumgartePlant(md, case.baumgarte, substeps=sub)
    mj = MujocoPlant(md, substeps=sub)
    q1, v1 = res.q[i0].copy(), res.qdot[i0].copy()
    q2, v2 = q1.copy(), v1.copy()
    worst = 0.0
    for i in range(i0, len(res.t) - 1):
        q1, v1 = bg.step(q1, v1, res.u[i], h)
        q2, v2 = mj.step(q2, v2, res.u[i], h)
        p1, p2 = md.positions(q1), mj.site_positions(q2)
        worst = max(worst, max(float(np.abs(p1[k] - p2[k]).max()) for k in p1))
    moved = float(np.abs(res.q[-1] - res.q[i0]).max())
    return worst, moved


@needs_mujoco
@pytest.mark.slow
@pytest.mark.parametrize(("name", "t0"), [("acroboter_planar", 3.0), ("crane", 2.0)])
def test_open_loop_agrees_to_a_micrometre(name, t0):
    """Issue 14's check 1, in a window where the robot moves (in the paper's first
    0.5 s the motion is a vertical lift, for which both RK4s are exact)."""
    from servoctc.models import crane
    from servoctc.models.acroboter_planar import paper_scenario

    case = paper_scenario() if name == "acroboter_planar" else crane.scenario()
    worst, moved = _open_loop(case, t0)
    assert moved > 0.1  # a real motion
    assert worst <= 1e-6


def _random_open_loop(md, q, v, inputs, steps=50, h=0.01, substeps=10):
    """Largest world-position difference (m) of all points between servoctc's plant and
    MuJoCo's (bilateral cables) under ``inputs(i)``, RK4 steps of h / substeps."""
    from servoctc.plants import MujocoPlant

    bg = BaumgartePlant(md, substeps=substeps, backend="vm")
    mj = MujocoPlant(md, substeps=substeps, unilateral_cables=False)
    q1, v1, q2, v2 = q, v, q.copy(), v.copy()
    worst = 0.0
    for i in range(steps):
        q1, v1 = bg.step(q1, v1, inputs(i), h)
        q2, v2 = mj.step(q2, v2, inputs(i), h)
        p1, p2 = md.positions(q1), mj.site_positions(q2)
        worst = max(worst, max(float(np.abs(p1[k] - p2[k]).max()) for k in p1))
    return worst, float(np.abs(q1 - q).max())


@needs_mujoco
def test_spatial_point_masses_open_loop():
    """A small spatial model: slides along x, y, z, a cable tendon in 3-D; MuJoCo and
    servoctc agree (<= 1e-6 m) over 0.5 s from a swinging state under varying inputs."""
    md = spatial_crane()
    assert 'axis="0.0 1.0 0.0"' in to_mjcf(md).xml  # the trolley's slide along y
    q = np.array([0.0, 0.0, 0.3, -0.2, -1.5])
    v = np.array([0.1, 0.0, 0.0, 0.8, 0.0])
    worst, moved = _random_open_loop(
        md, q, v, lambda i: np.array([20 * math.sin(0.3 * i), 10.0, 60 + 5 * math.cos(0.2 * i)])
    )
    assert moved > 0.1 and worst <= 1e-6


@needs_mujoco
@pytest.mark.parametrize("name", ["cart_pole", "two_link_arm"])
def test_tree_joints_open_loop(name):
    """The hinged models (rod at the cart; shoulder and elbow) agree with servoctc's plant
    to 1e-6 m over 0.5 s from a moving state under random inputs."""
    mf = read_builtin(name)
    rng = np.random.default_rng(5)
    q, v = _state_on_constraints(mf.model, mf.reference_pose, rng)
    u = rng.normal(0, 5, (50, mf.model.l))
    worst, moved = _random_open_loop(mf.model, q, v, lambda i: u[i])
    assert moved > 0.1 and worst <= 1e-6


@needs_mujoco
@pytest.mark.slow
def test_closed_loop_paper_scenario_with_mujoco():
    """Issue 14's check 2: the paper scenario with MuJoCo as the plant. With cables that
    may push (as servoctc's plant's) the servo errors agree with the Baumgarte plant's to
    0.1 mm over the run; with real (unilateral) cables they agree until t = 4 s, where the
    ramps' corners make the controller command negative tensions."""
    from servoctc.models.acroboter_planar import paper_scenario
    from servoctc.plants import MujocoPlant

    case = paper_scenario()
    ref = case.run()
    bil = simulate(
        case.model,
        case.controller(),
        MujocoPlant(case.model, unilateral_cables=False),
        case.reference,
        t_final=case.t_final,
        q0=case.q0,
        qd0=case.qd0,
    )
    assert np.abs(bil.phis - ref.phis).max() <= 1e-4
    uni = case.replace(plant_kind="mujoco").run()
    assert uni.info.plant["type"] == "MujocoPlant"
    assert uni.info.plant["mujoco_version"] == __import__("mujoco").__version__
    assert uni.info.scenario["plant"]["kind"] == "mujoco"
    first_push = int(np.argmax(ref.u[:, 1:4].min(axis=1) < 0))
    assert ref.t[first_push] == pytest.approx(4.0)
    assert np.abs(uni.phis[: first_push + 1] - ref.phis[: first_push + 1]).max() <= 1e-4
    assert np.abs(uni.phi).max() < 1e-12  # on the constraints by construction


@needs_mujoco
@pytest.mark.slow
def test_closed_loop_crane_with_mujoco():
    """The crane's cable never goes slack in its scenario: with real cables MuJoCo's servo
    errors are the Baumgarte plant's to 0.1 mm (in fact to round-off: both plants have
    the same coordinates)."""
    from servoctc.models import crane

    case = crane.scenario()
    ref, mj = case.run(), case.replace(plant_kind="mujoco").run()
    assert ref.u[:, 1].min() > 0
    assert np.abs(mj.phis - ref.phis).max() <= 1e-4
    assert mj.summary()["servo_error_max"]["x_load"]["all"] > 1e-3  # a real task error


def test_plant_mujoco_without_the_package_names_the_extra(monkeypatch):
    from servoctc._core.errors import ConfigError
    from servoctc.plants import MujocoPlant

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco -> ImportError
    with pytest.raises(ConfigError, match=r"pip install 'servoctc\[mujoco\]'"):
        MujocoPlant(load_builtin("crane"))


def test_cli_plant_mujoco_without_the_package_is_one_line(tmp_path):
    hide = tmp_path / "hide"
    hide.mkdir()
    (hide / "mujoco.py").write_text("raise ImportError('hidden by the test')\n")
    r = subprocess.run(
        [sys.executable, "-m", "servoctc", "run", "--plant", "mujoco", "--t-final", "0.2"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(hide)},
        timeout=300,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'servoctc[mujoco]'" in lines[0]


@needs_mujoco
def test_cli_plant_mujoco(tmp_path):
    r = servoctc(
        "run", "--plant", "mujoco", "--t-final", "0.2", "--no-figure", "-q", "--out", str(tmp_path)
    )
    assert r.returncode == 0, r.stderr
    info = json.loads((tmp_path / "result.json").read_text())
    assert info["plant"]["name"] == "mujoco" and info["plant"]["mujoco_version"]
    assert 'kind = "mujoco"' in (tmp_path / "scenario.toml").read_text()
