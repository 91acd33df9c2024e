"""MuJoCo in the loop (servoctc.plants): the MJCF export, its refusals, the coordinate
maps, and MuJoCo's dynamics against servoctc's own (independent formulations: MuJoCo in
joint coordinates with its own RK4, servoctc in natural coordinates with Baumgarte)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from servoctc import BaumgartePlant, Model, simulate
from servoctc.analysis import equilibrium
from servoctc.elements import (
    Cable,
    Gravity,
    LinearDrive,
    Point,
    PointMass,
    RigidBody3D,
    RigidDistance,
    Thruster,
)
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


#: a spatial body whose local frame is no principal frame: basic points not on the axes, a
#: tilted vector, the CoG off the origin, a full inertia tensor (kg m^2, about the CoG)
TUMBLER = {
    "points_local": ((0.1, 0.0, 0.05), (0.5, 0.1, 0.0), (0.05, 0.4, -0.1)),
    "vector_local": (0.2, -0.1, 1.0),
    "com": (0.2, 0.1, -0.05),
    "inertia": ((0.05, 0.004, -0.003), (0.004, 0.07, 0.002), (-0.003, 0.002, 0.09)),
}


def spatial_tumbler() -> Model:
    """A free spatial rigid body (2 kg) with a point mass (0.7 kg) on a basic point, hung
    from a fixed point on two cables, with a thruster along a body-fixed direction."""
    pts = [Point(f"P{k}", (f"x{k}", f"y{k}", f"z{k}")) for k in range(3)]
    body = RigidBody3D(
        name="B",
        points=("P0", "P1", "P2"),
        vector=("ux", "uy", "uz"),
        mass=2.0,
        local_points={"T": (0.3, -0.2, 0.1)},
        **TUMBLER,
    )
    return Model(
        coordinates=(*(f"{c}{k}" for k in range(3) for c in "xyz"), "ux", "uy", "uz"),
        points=(*pts, Point("F", (0.0, 0.0, 1.0))),
        bodies=(body, PointMass("tip", "P1", 0.7)),
        actuators=(
            Cable("F", "P2", name="F_a"),
            Cable("F", "B.T", name="F_b"),
            Thruster("B", "T", (0.3, 0.5, -0.2), name="F_T"),
        ),
        gravity=Gravity(9.81),
        axes=("x", "y", "z"),
        name="spatial_tumbler",
    )


def _rigid_motion(body: RigidBody3D, md: Model, rng, motion=None):
    """Natural coordinates and rates of ``body`` in a random rigid motion (a scipy random
    rotation, random origin, velocity and angular velocity; or ``motion = (R, o, od, w)``,
    ``od`` and ``w`` in world components), the rest of ``q`` zero."""
    R, o, od, w = _random_motion(rng) if motion is None else motion
    q, v = np.zeros(md.n), np.zeros(md.n)
    local = [*body.points_local, body.vector_local]
    declared = {p.name: p for p in md.points}
    names = [declared[p].components for p in body.points]
    names.append(body.vector)
    for k, (xb, cs) in enumerate(zip(local, names, strict=True)):
        r = R @ np.array(xb)
        pos, vel = (o + r, od + np.cross(w, r)) if k < 3 else (r, np.cross(w, r))
        for c, x, xd in zip(cs, pos, vel, strict=True):
            i = md.coordinates.index(c)
            q[i], v[i] = x, xd
    return q, v


def _random_motion(rng):
    from scipy.spatial.transform import Rotation

    R = Rotation.random(random_state=rng).as_matrix()
    return R, rng.normal(0, 0.5, 3), rng.normal(0, 0.5, 3), rng.normal(0, 2.0, 3)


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


def test_spatial_coordinate_map_is_mujocos_free_joint():
    """A spatial body's free joint: qpos = (origin of the local frame, unit quaternion
    w, x, y, z of R), qvel = (the origin's velocity in the world frame, the angular
    velocity in the body frame), checked against scipy's quaternion of the rigid motion
    the natural coordinates were built from; and back, to round-off."""
    from scipy.spatial.transform import Rotation

    md = spatial_tumbler()
    cmap = to_mjcf(md).coordinates
    assert cmap.joints == ("B.free",) and cmap.free_joints == ("B.free",)
    rng = np.random.default_rng(2)
    # half turns about x, y, z and near-half turns: each branch of the quaternion's
    # construction (the largest of w^2, x^2, y^2, z^2 first)
    turns = [
        Rotation.from_rotvec(a * np.eye(3)[k]).as_matrix() for k in range(3) for a in (np.pi, 3.0)
    ]
    rotations = [*turns, *(_random_motion(rng)[0] for _ in range(10))]
    for R in rotations:
        _, o, od, w = motion = (R, *_random_motion(rng)[1:])
        q, v = _rigid_motion(md.bodies[0], md, rng, motion)
        qpos, qvel = cmap.to_mujoco(q, v)
        assert qpos.shape == (7,) and qvel.shape == (6,)
        x, y, z, s = Rotation.from_matrix(R).as_quat()  # scalar last
        quat = np.array([s, x, y, z]) * np.sign(s)
        assert np.abs(qpos[:3] - o).max() < 1e-14 and np.abs(qpos[3:] - quat).max() < 1e-14
        assert np.abs(qvel[:3] - od).max() < 1e-14
        assert np.abs(qvel[3:] - R.T @ w).max() < 1e-14
        q2, v2 = cmap.from_mujoco(qpos, qvel)
        assert np.abs(q2 - q).max() < 1e-14 and np.abs(v2 - v).max() < 1e-14


def test_nearest_rotation():
    """The polar factor: a rotation is itself; a perturbed one is the SVD's U V^T (scipy,
    independent); a mirror (an orthogonal matrix with det -1) gives a proper rotation."""
    import scipy.linalg
    from scipy.spatial.transform import Rotation

    from servoctc.plants.mjcf import nearest_rotation

    rng = np.random.default_rng(6)
    R = Rotation.random(random_state=rng).as_matrix()
    assert np.abs(np.array(nearest_rotation(R)) - R).max() < 1e-15
    for size in (1e-4, 0.05, 0.5):
        A = R + rng.normal(0, size, (3, 3))
        U, _ = scipy.linalg.polar(A)
        assert np.linalg.det(U) > 0
        assert np.abs(np.array(nearest_rotation(A)) - U).max() < 1e-12
    mirror = np.array(nearest_rotation(np.diag([1.0, 1.0, -1.0]) @ R))
    assert np.linalg.det(mirror) == pytest.approx(1.0, abs=1e-14)
    assert np.abs(mirror.T @ mirror - np.eye(3)).max() < 1e-14


def test_spatial_coordinate_map_projects_onto_the_constraints():
    """Natural coordinates off the six constraints map to the nearest rigid placement: back
    in natural coordinates they satisfy the constraints and their tangent-space condition
    to round-off, about as far away as the perturbation (1e-3 and 0.2); a reflected
    vector gives a rotation too."""
    md = spatial_tumbler()
    cmap, rng = to_mjcf(md).coordinates, np.random.default_rng(4)
    for size in (1e-3, 1e-3, 0.2):  # the polar factor by Newton-Schulz steps, by the SVD
        q, v = _rigid_motion(md.bodies[0], md, rng)
        dq, dv = rng.normal(0, size, md.n), rng.normal(0, size, md.n)
        assert np.abs(md.phi(q + dq)).max() > 0.1 * size
        q2, v2 = cmap.from_mujoco(*cmap.to_mujoco(q + dq, v + dv))
        assert np.abs(md.phi(q2)).max() < 1e-14
        assert np.abs(md.Phi_q(q2) @ v2).max() < 1e-13
        assert 0.1 * size < np.abs(q2 - q).max() < 5 * size
    q[md.coordinates.index("ux") :] *= -1  # u reflected: the nearest rotation, not a mirror
    q2, _ = cmap.from_mujoco(*cmap.to_mujoco(q, v))
    assert np.abs(md.phi(q2)).max() < 1e-14


def _floats(text: str) -> np.ndarray:
    return np.array([float(x) for x in text.split()])


def test_spatial_export():
    """The free joint, the combined body (the body and the point mass merged on its basic
    point P1: mass, CoG and the inertia tensor by the parallel-axis theorem), the thruster's
    gear along its body-fixed direction; a basic point that is not the body's own is
    refused."""
    md = spatial_tumbler()
    root = ET.fromstring(to_mjcf(md).xml)
    (body,) = root.find("worldbody").findall("body")
    assert body.get("name") == "B" and body.find("freejoint").get("name") == "B.free"
    assert body.find("joint") is None
    inertial = body.find("inertial")
    m, tip = 2.7, np.array(TUMBLER["points_local"][1])
    com = (2.0 * np.array(TUMBLER["com"]) + 0.7 * tip) / m
    assert float(inertial.get("mass")) == pytest.approx(m, abs=1e-15)
    assert np.abs(_floats(inertial.get("pos")) - com).max() < 1e-15
    tensor = np.array(TUMBLER["inertia"])
    for mi, c in ((2.0, np.array(TUMBLER["com"])), (0.7, tip)):
        d = c - com
        tensor = tensor + mi * (d @ d * np.eye(3) - np.outer(d, d))
    full = _floats(inertial.get("fullinertia"))
    assert np.abs(full - tensor[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]).max() < 1e-15
    gear = _floats(root.find("actuator").find("motor[@name='F_T']").get("gear"))
    d = np.array([0.3, 0.5, -0.2])
    assert np.abs(gear - np.r_[d / np.linalg.norm(d), 0, 0, 0]).max() < 1e-15
    sites = {s.get("name") for s in body.findall("site")}
    assert sites == {"P0", "P1", "P2", "B.C", "B.T"}

    fixed = Model(
        coordinates=("x1", "y1", "z1", "x2", "y2", "z2", "ux", "uy", "uz"),
        points=(
            Point("P0", (0.0, 0.0, 0.0)),
            Point("P1", ("x1", "y1", "z1")),
            Point("P2", ("x2", "y2", "z2")),
        ),
        bodies=(
            RigidBody3D(
                name="B",
                points=("P0", "P1", "P2"),
                vector=("ux", "uy", "uz"),
                mass=1.0,
                **TUMBLER,
            ),
        ),
        actuators=(Cable("P0", "P1"),),
        axes=("x", "y", "z"),
    )
    with pytest.raises(MjcfExportError, match=r"RigidBody3D 'B': basic point 'P0' must have"):
        to_mjcf(fixed)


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


def _model_and_states(name):
    """A model and a function ``rng -> (q, qdot)`` of random states on its constraints."""
    if name == "spatial_tumbler":
        md = spatial_tumbler()
        return md, lambda rng: _rigid_motion(md.bodies[0], md, rng)
    if name == "mass_on_p4":
        md, q0 = _with_mass_on_p4(), read_builtin("acroboter_planar").reference_pose
    elif name == "spatial_crane":
        md, q0 = spatial_crane(), np.array([0.1, -0.2, 0.4, 0.3, -1.5])
    else:
        mf = read_builtin(name)
        md, q0 = mf.model, mf.reference_pose
    return md, lambda rng: _state_on_constraints(md, q0, rng)


@needs_mujoco
@pytest.mark.parametrize(
    "name",
    [
        "acroboter_planar",
        "mass_on_p4",
        "cart_pole",
        "two_link_arm",
        "spatial_crane",
        "acroboter_spatial",
        "spatial_tumbler",
    ],
)
def test_kinetic_energy_and_points_are_servoctcs(name):
    """MuJoCo's kinetic energy (its mass matrix in joint coordinates) and its sites'
    positions equal servoctc's at random states on the constraints (the tumbler: random
    rigid motions, any orientation)."""
    import mujoco

    from servoctc.plants import MujocoPlant

    md, states = _model_and_states(name)
    plant = MujocoPlant(md)
    m, rng = plant.mj_model, np.random.default_rng(7)
    for _ in range(3):
        q, v = states(rng)
        if md.phi(q).size:
            assert np.abs(md.phi(q)).max() < 1e-14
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
@pytest.mark.parametrize(
    "name",
    [
        "acroboter_planar",
        "crane",
        "cart_pole",
        "two_link_arm",
        "acroboter_spatial",
        "spatial_tumbler",
    ],
)
def test_accelerations_agree_with_the_constrained_equations(name):
    """MuJoCo's qacc (joint coordinates) equals eq. (15)'s qdd (natural coordinates),
    carried to joint coordinates by the map's derivative (central differences along the
    motion), at states on the constraints under inputs of either sign. For a free joint
    this is the rate of the world linear velocity and of the body-frame angular velocity:
    a map with the wrong convention fails here."""
    from servoctc.plants import MujocoPlant

    md, states = _model_and_states(name)
    plant = MujocoPlant(md, unilateral_cables=False)
    bg = BaumgartePlant(md, backend="vm")
    cmap, rng, eps = plant.coordinates, np.random.default_rng(11), 1e-5
    for _ in range(3):
        q, v = states(rng)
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


def _open_loop(case, t0: float, t_len: float = 0.5, dt: float = 1e-3, consistent: bool = False):
    """Largest world-position difference (m) of all points between servoctc's plant and
    MuJoCo's, both given the input history of a servoctc run from its state at t0 (made
    consistent first, with ``consistent``: MuJoCo's projection of it onto the
    constraints), integrated with RK4 steps of dt."""
    from servoctc.plants import MujocoPlant

    res = case.replace(t_final=t0 + t_len).run()
    h, md = case.h, case.model
    sub, i0 = round(h / dt), round(t0 / h)
    bg = BaumgartePlant(md, case.baumgarte, substeps=sub)
    mj = MujocoPlant(md, substeps=sub)
    q1, v1 = res.q[i0].copy(), res.qdot[i0].copy()
    if consistent:
        q1, v1 = mj.coordinates.from_mujoco(*mj.coordinates.to_mujoco(q1, v1))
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
@pytest.mark.parametrize(
    ("name", "t0"), [("acroboter_planar", 3.0), ("crane", 2.0), ("acroboter_spatial", 3.0)]
)
def test_open_loop_agrees_to_a_micrometre(name, t0):
    """Issue 14's check 1, in a window where the robot moves (in the paper's first
    0.5 s the motion is a vertical lift, for which both RK4s are exact; the spatial
    task moves from 2 s to 4 s, fastest at 3 s)."""
    from servoctc.cases import acroboter_spatial, crane
    from servoctc.cases.acroboter_planar import paper_scenario

    case = {
        "acroboter_planar": paper_scenario,
        "crane": crane.scenario,
        "acroboter_spatial": acroboter_spatial.scenario,
    }[name]()
    worst, moved = _open_loop(case, t0)
    assert moved > 0.1  # a real motion
    assert worst <= 1e-6


@needs_mujoco
def test_spatial_open_loop_from_a_consistent_state():
    """The spatial ACROBOTER's check 1 from the run's state at 3 s made consistent (the
    run's own plant, at 10 ms steps, leaves it 3e-8 off its constraints, which each plant
    then handles its own way): both plants agree to 1e-10 m over 0.5 s, with the run's
    inputs (measured 2.8e-12 m)."""
    from servoctc.cases import acroboter_spatial

    worst, moved = _open_loop(acroboter_spatial.scenario(), 3.0, consistent=True)
    assert moved > 0.1 and worst <= 1e-10


@needs_mujoco
def test_tumbling_spatial_body_open_loop():
    """A free spatial body tumbling at about 2 rad/s about a random axis, pulled by two
    cables and a thruster with varying inputs: MuJoCo's free joint (quaternion and
    body-frame angular velocity, its RK4) and servoctc's natural coordinates agree to
    1e-6 m over 0.5 s in every point."""
    md = spatial_tumbler()
    q, v = _rigid_motion(md.bodies[0], md, np.random.default_rng(8))
    worst, moved = _random_open_loop(
        md,
        q,
        v,
        lambda i: np.array([20 + 5 * math.sin(0.3 * i), 8.0, 3 * math.cos(0.2 * i)]),
    )
    assert moved > 0.1 and worst <= 1e-6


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
    from servoctc.cases.acroboter_planar import paper_scenario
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
    from servoctc.cases import crane

    case = crane.scenario()
    ref, mj = case.run(), case.replace(plant_kind="mujoco").run()
    assert ref.u[:, 1].min() > 0
    assert np.abs(mj.phis - ref.phis).max() <= 1e-4
    assert mj.summary()["servo_error_max"]["x_load"]["all"] > 1e-3  # a real task error


@needs_mujoco
@pytest.mark.slow
@pytest.mark.parametrize("unilateral", [True, False])
def test_closed_loop_spatial_scenario_with_mujoco(unilateral):
    """Issue 14's check 2 for the spatial scenario: its cables never go slack (the
    smallest tension is 28.6 N), so with real cables or not MuJoCo's servo errors are the
    Baumgarte plant's to 0.1 mm over the run (measured 1.4e-6: the two RK4s' errors at
    10 ms steps, in different coordinates; they fall at fourth order with substeps);
    MuJoCo's measured state is on the constraints by construction."""
    from servoctc.cases import acroboter_spatial

    case = acroboter_spatial.scenario()
    ref = case.run()
    mj = case.replace(plant_kind="mujoco", unilateral_cables=unilateral).run()
    assert ref.u[:, 2:6].min() > 20.0
    assert mj.info.plant["type"] == "MujocoPlant"
    assert mj.info.plant["unilateral_cables"] is unilateral
    assert np.abs(mj.phis - ref.phis).max() <= 1e-4
    assert np.abs(mj.phi).max() < 1e-14
    assert mj.summary()["servo_error_max"]["yaw"]["(2,4]"] > 1e-3  # a real task error


@needs_mujoco
@pytest.mark.slow
def test_closed_loop_spatial_ramps_with_mujoco():
    """The spatial task on the paper's ramps: cables that may push agree to 0.1 mm; real
    cables part from them where the ramps' corners ask for negative tensions."""
    from servoctc.cases import acroboter_spatial

    case = acroboter_spatial.scenario(ramps=True)
    ref = case.run()
    bil = case.replace(plant_kind="mujoco", unilateral_cables=False).run()
    assert np.abs(bil.phis - ref.phis).max() <= 1e-4
    first_push = int(np.argmax(ref.u[:, 2:6].min(axis=1) < 0))
    assert first_push > 0
    uni = case.replace(plant_kind="mujoco").run()
    k = first_push + 1
    assert np.abs(uni.phis[:k] - ref.phis[:k]).max() <= 1e-4
    assert np.abs(uni.phis - ref.phis).max() > 1e-3


@needs_mujoco
@pytest.mark.parametrize("tilted", [False, True])
def test_statics_of_the_spatial_model(tmp_path, tilted):
    """Issue 14's check 3: the exported MJCF loads with MjModel.from_xml_path; at the
    spatial model's start pose (and at a tilted, yawed, off-centre pose, where every
    input is non-zero), under the static inputs servoctc computes, MuJoCo's accelerations
    are <= 1e-9."""
    import mujoco

    from servoctc.plants import MujocoPlant, write_mjcf

    mf = read_builtin("acroboter_spatial")
    md = mf.model
    p = (
        np.array([0.4, 0.3, 0.6, 0.2, 0.15, -1.1, 0.05, -0.03, math.pi / 6])
        if tilted
        else md.g(mf.reference_pose)
    )
    eq = equilibrium(md, p, mf.reference_pose)
    w = np.concatenate([eq.q, eq.u, eq.lam])
    assert np.abs(np.array(static_balance(md)(w, eq.p)[0])).max() < 1e-10
    assert eq.u[2:6].min() > 0  # cables pull
    assert (np.abs(eq.u[6:]).min() > 1.0) if tilted else (np.abs(eq.u[6:]).max() < 1e-12)
    m = mujoco.MjModel.from_xml_path(str(write_mjcf(md, tmp_path / "spatial.xml")))
    assert (m.nq, m.nv, m.nu) == (7 + 2 + 3, 6 + 2 + 3, 9)
    assert m.body_mass.sum() == pytest.approx(20.0 + 0.5 + 9.3, abs=1e-12)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = MujocoPlant(md).coordinates.to_mujoco(eq.q, np.zeros(md.n))
    d.ctrl[:] = eq.u
    mujoco.mj_forward(m, d)
    assert np.abs(d.qacc).max() <= 1e-9


@needs_mujoco
@pytest.mark.parametrize("name", ["acroboter_spatial", "acroboter_planar", "two_link_arm"])
def test_cli_export_writes_the_reference_pose_as_a_keyframe(tmp_path, name):
    """`servoctc model export` writes the file's reference pose as the keyframe
    "reference_pose": reset to it, MuJoCo's sites are the model's points there."""
    import mujoco

    out = tmp_path / f"{name}.xml"
    r = servoctc("model", "export", name, "--mjcf", str(out))
    assert r.returncode == 0, r.stderr
    m = mujoco.MjModel.from_xml_path(str(out))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(
        m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "reference_pose")
    )
    mujoco.mj_kinematics(m, d)
    mf = read_builtin(name)
    axes = [("x", "y", "z").index(a) for a in mf.model.axes]
    ref = mf.model.positions(mf.reference_pose)
    for point, pos in ref.items():
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, point)
        assert np.abs(d.site_xpos[site][axes] - pos).max() < 1e-14, point


def test_joint_order_is_mujocos_depth_first_order():
    """A cart with two pendulums and a pendulum on the first pendulum's bob, whose mass is
    listed first (so it is placed last): the map's joint order, and so its qpos layout, is
    MuJoCo's depth-first order of the bodies (the grandchild right after its parent)."""
    md = Model(
        coordinates=("xa", "x1", "z1", "x2", "z2", "xg", "zg"),
        points=(
            Point("A", ("xa", 0.0)),
            Point("C1", ("x1", "z1")),
            Point("C2", ("x2", "z2")),
            Point("G", ("xg", "zg")),
        ),
        bodies=(
            PointMass("a", "A", 1.0),
            PointMass("g", "G", 1.0),
            PointMass("c1", "C1", 1.0),
            PointMass("c2", "C2", 1.0),
        ),
        constraints=(
            RigidDistance("A", "C1", 0.5, name="r1"),
            RigidDistance("A", "C2", 0.5, name="r2"),
            RigidDistance("C1", "G", 0.5, name="rg"),
        ),
        actuators=(LinearDrive("xa"),),
    )
    ex = to_mjcf(md)
    assert ex.coordinates.joints == ("xa", "r1.angle", "rg.angle", "r2.angle")
    assert [b.get("name") for b in ET.fromstring(ex.xml).iter("body")] == ["a", "c1", "g", "c2"]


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
