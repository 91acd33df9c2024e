"""The spatial rigid body in natural coordinates (RigidBody3D) against analytic mechanics:
conservation laws, torque-free precession, a heavy top in Euler angles, RK4's order."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from servoctc import Baumgarte, BaumgartePlant
from servoctc._core.errors import ModelError
from servoctc.elements import Gravity, Point, RigidBody3D
from servoctc.model.model import Model

G = 9.81
A = 0.3  # distance of the basic points P1, P2 from P0, m
LOCAL = ((0.0, 0.0, 0.0), (A, 0.0, 0.0), (0.0, A, 0.0))


def free_body(mass=2.0, inertia=(0.3, 0.5, 0.6), com=(0.05, -0.02, 0.04), g=0.0):
    """A body whose basic points P0, P1, P2 and vector u are all free: 12 coordinates."""
    coords = tuple(f"{p}{a}" for p in ("p0", "p1", "p2", "u") for a in "xyz")
    pts = tuple(Point(f"P{k}", tuple(f"p{k}{a}" for a in "xyz")) for k in range(3))
    body = RigidBody3D(
        "B", ("P0", "P1", "P2"), ("ux", "uy", "uz"), LOCAL, (0, 0, 1), mass, com, inertia
    )
    return Model(
        coordinates=coords,
        axes=("x", "y", "z"),
        points=pts,
        bodies=(body,),
        actuators=(),
        gravity=Gravity(g),
    ), body


def top(mass=1.5, it=0.02, ia=0.03, ell=0.12):
    """A heavy symmetric top: P0 is the fixed tip at the origin, e3 = u the symmetry axis,
    the centre of mass at distance ``ell`` up the axis: 9 coordinates, 3 DoF."""
    coords = tuple(f"{p}{a}" for p in ("p1", "p2", "u") for a in "xyz")
    pts = (
        Point("P0", (0.0, 0.0, 0.0)),
        *tuple(Point(f"P{k}", tuple(f"p{k}{a}" for a in "xyz")) for k in (1, 2)),
    )
    body = RigidBody3D(
        "T",
        ("P0", "P1", "P2"),
        ("ux", "uy", "uz"),
        LOCAL,
        (0, 0, 1),
        mass,
        (0, 0, ell),
        (it, it, ia),
    )
    md = Model(coordinates=coords, axes=("x", "y", "z"), points=pts, bodies=(body,), actuators=())
    return md, body


def natural_state(R, omega, origin=None, vel=None, fixed_tip=False):
    """Natural coordinates and velocities of a body with rotation R, world angular velocity
    omega, and P0 at ``origin`` moving with ``vel`` (basic points of LOCAL, u = e3)."""
    origin = np.zeros(3) if origin is None else origin
    vel = np.zeros(3) if vel is None else vel
    X = [origin + R @ np.array(x) for x in LOCAL] + [R[:, 2]]
    V = [vel + np.cross(omega, R @ np.array(x)) for x in LOCAL] + [np.cross(omega, R[:, 2])]
    if fixed_tip:
        X, V = X[1:], V[1:]
    return np.concatenate(X), np.concatenate(V)


def rotation_of(q, fixed_tip=False):
    X = q.reshape(-1, 3)
    r0 = np.zeros(3) if fixed_tip else X[0]
    r1, r2, u = (X[0], X[1], X[2]) if fixed_tip else (X[1], X[2], X[3])
    return np.column_stack([(r1 - r0) / A, (r2 - r0) / A, u])


def angular_momentum(body, q, v):
    """L about the world origin from the natural coordinates: sum_ij A_ij X_i x dX_j/dt."""
    Am = body.inertia_moments()
    X, V = q.reshape(4, 3), v.reshape(4, 3)
    return sum(Am[i, j] * np.cross(X[i], V[j]) for i in range(4) for j in range(4))


def run(plant, q, v, h, t_end):
    for _ in range(round(t_end / h)):
        q, v = plant.step(q, v, np.zeros(0), h)
    return q, v


def test_mass_matrix_reproduces_mass_com_and_inertia():
    """Independent check of M_b: the kinetic energy of a rigid motion equals
    1/2 m |v_C|^2 + 1/2 w^T I_C w (Koenig), for random rotations and velocities."""
    md, body = free_body()
    rng = np.random.default_rng(3)
    m, xc, Ic = body.mass, np.array(body.com), body.inertia_tensor
    for _ in range(5):
        R = Rotation.random(random_state=rng).as_matrix()
        w, r0, v0 = rng.normal(size=(3, 3))
        q, v = natural_state(R, w, r0, v0)
        T = 0.5 * v @ md.M @ v
        vC = v0 + np.cross(w, R @ xc)
        wb = R.T @ w
        np.testing.assert_allclose(T, 0.5 * m * vC @ vC + 0.5 * wb @ Ic @ wb, rtol=1e-12)
        # the centre of mass and the gravity force
        rC = np.array(md.functions["positions"](q))[:, md.point_names.index("B.C")]
        np.testing.assert_allclose(rC, r0 + R @ xc, atol=1e-14)
        np.testing.assert_allclose(np.array(md.functions["phi"](q)).ravel(), 0, atol=1e-15)
    md_g, _ = free_body(g=G)
    vz = natural_state(np.eye(3), np.zeros(3), np.zeros(3), np.array([0, 0, 1.0]))[1]
    np.testing.assert_allclose(md_g.Q_g @ vz, -body.mass * G, rtol=1e-13)  # virtual power


def test_torque_free_body_conserves_energy_and_angular_momentum():
    md, body = free_body()
    plant = BaumgartePlant(md, Baumgarte(10.0, 10.0), backend="vm")
    R0 = Rotation.from_euler("xyz", [0.3, -0.5, 0.8]).as_matrix()
    q, v = natural_state(
        R0, np.array([1.2, -0.7, 2.5]), np.array([0.1, 0.2, -0.3]), np.array([0.4, -0.1, 0.2])
    )
    E0, L0 = 0.5 * v @ md.M @ v, angular_momentum(body, q, v)
    q, v = run(plant, q, v, 1e-3, 2.0)
    E1, L1 = 0.5 * v @ md.M @ v, angular_momentum(body, q, v)
    assert abs(E1 - E0) <= 1e-9 * abs(E0)
    assert np.linalg.norm(L1 - L0) <= 1e-9 * np.linalg.norm(L0)
    assert np.abs(np.array(md.functions["phi"](q))).max() < 1e-10


def test_torque_free_symmetric_body_precesses_at_the_analytic_rate():
    """I1 = I2 = It: the symmetry axis e3 turns about the fixed L at |L| / It (space cone)."""
    It, Ia = 0.4, 0.7
    md, _body = free_body(inertia=(It, It, Ia), com=(0.0, 0.0, 0.0))
    plant = BaumgartePlant(md, Baumgarte(10.0, 10.0), backend="vm")
    wb = np.array([0.9, 0.0, 3.0])  # body-frame angular velocity
    q, v = natural_state(np.eye(3), wb)
    L = np.diag([It, It, Ia]) @ wb
    rate = np.linalg.norm(L) / It
    t_end = 1.0
    q, v = run(plant, q, v, 1e-3, t_end)
    e3 = rotation_of(q)[:, 2]
    expect = Rotation.from_rotvec(rate * t_end * L / np.linalg.norm(L)).apply([0, 0, 1.0])
    np.testing.assert_allclose(e3, expect, atol=1e-9)
    # the body-frame spin about e3 stays constant and wb turns at (Ia - It)/It w3 in the body
    R = rotation_of(q)
    w_world = np.linalg.norm(L) / It * L / np.linalg.norm(L) + (1 / Ia - 1 / It) * Ia * wb[2] * e3
    w_b = R.T @ w_world
    phase = (Ia - It) / It * wb[2] * t_end
    np.testing.assert_allclose(w_b[:2], 0.9 * np.array([np.cos(phase), np.sin(phase)]), atol=1e-9)


def euler_top(phi, theta, psi, dphi, dtheta, dpsi, m, it, ia, ell, t_end):
    """The heavy symmetric top in z-x-z Euler angles (minimal coordinates), DOP853."""
    i1 = it + m * ell**2  # about the fixed tip

    def rhs(t, y):
        _ph, th, _ps, dph, dth, dps = y
        s, c = np.sin(th), np.cos(th)
        w3 = dps + dph * c
        ddth = (i1 * dph**2 * s * c - ia * w3 * dph * s + m * G * ell * s) / i1
        ddph = (ia * w3 * dth * s - 2 * i1 * dph * dth * s * c) / (i1 * s**2)
        ddps = dph * dth * s - ddph * c
        return [dph, dth, dps, ddph, ddth, ddps]

    sol = solve_ivp(
        rhs,
        (0, t_end),
        [phi, theta, psi, dphi, dtheta, dpsi],
        method="DOP853",
        rtol=1e-13,
        atol=1e-13,
    )
    return sol.y[:, -1]


def zxz(phi, theta, psi):
    return Rotation.from_euler("ZXZ", [phi, theta, psi]).as_matrix()


def top_start(y):
    phi, theta, psi, dphi, dtheta, dpsi = y
    R = zxz(phi, theta, psi)
    n = np.array([np.cos(phi), np.sin(phi), 0.0])
    omega = dphi * np.array([0, 0, 1.0]) + dtheta * n + dpsi * R[:, 2]
    return natural_state(R, omega, fixed_tip=True)


TOP0 = (0.2, 0.5, 0.1, 0.8, 0.3, 25.0)


def test_heavy_symmetric_top_matches_euler_angles():
    m, it, ia, ell = 1.5, 0.02, 0.03, 0.12
    md, _ = top(m, it, ia, ell)
    plant = BaumgartePlant(md, Baumgarte(10.0, 10.0), backend="vm")
    q, v = top_start(TOP0)
    q, v = run(plant, q, v, 2.5e-4, 2.0)
    ref = euler_top(*TOP0, m, it, ia, ell, 2.0)
    R_ref = zxz(*ref[:3])
    np.testing.assert_allclose(rotation_of(q, fixed_tip=True), R_ref, atol=1e-7, rtol=0)


def test_rk4_shows_order_four_on_the_spatial_model():
    md, _ = top()
    plant = BaumgartePlant(md, Baumgarte(10.0, 10.0), backend="vm")
    q0, v0 = top_start(TOP0)
    ref = run(plant, q0, v0, 0.25e-3, 0.4)[0]
    errs = [np.abs(run(plant, q0, v0, h, 0.4)[0] - ref).max() for h in (4e-3, 2e-3, 1e-3)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 3.7) & (orders < 4.3)), (errs, orders)


def test_rigid_body_3d_rejects_bad_input():
    kw = dict(
        name="B",
        points=("P0", "P1", "P2"),
        vector=("ux", "uy", "uz"),
        points_local=LOCAL,
        vector_local=(0, 0, 1),
        mass=1.0,
        com=(0, 0, 0),
        inertia=(0.1, 0.1, 0.1),
    )
    RigidBody3D(**kw)
    with pytest.raises(ModelError, match="triangle"):
        RigidBody3D(**{**kw, "inertia": (0.1, 0.1, 0.5)})
    with pytest.raises(ModelError, match="in their plane"):
        RigidBody3D(**{**kw, "vector_local": (1, 1, 0)})
    with pytest.raises(ModelError, match="collinear"):
        RigidBody3D(**{**kw, "points_local": ((0, 0, 0), (1, 0, 0), (2, 0, 0))})
    with pytest.raises(ModelError, match="three names"):
        RigidBody3D(**{**kw, "vector": ("ux", "uy")})
    with pytest.raises(ModelError, match="axes"):
        Model(
            coordinates=("x", "z", "ux", "uy", "uz"),
            points=(Point("P0", ("x", "z")),),
            bodies=(RigidBody3D(**kw),),
            actuators=(),
        )


def test_structural_pattern_of_the_inverse_mass_matrix_and_the_generated_residual():
    """M^-1 is zero outside Model.M_inv_pattern for any inertia tensor (off-diagonal
    products too), and the parametric residual of generated code, which reads M^-1 only
    on that pattern, equals the VM's residual and Jacobian."""
    from servoctc.cases.acroboter_spatial import build_model
    from servoctc.equations.servo_step import parametric_servo_step, servo_step

    I_full = np.array([[0.3, 0.02, -0.01], [0.02, 0.5, 0.03], [-0.01, 0.03, 0.6]])
    md, _ = free_body(inertia=I_full, com=(0.05, -0.02, 0.04))
    assert md.M_inv_pattern.sum() == 3 * 16  # x, y and z blocks of 4 x 4
    assert np.all(md.M_inv[~md.M_inv_pattern] == 0)
    spatial = build_model()
    rng = np.random.default_rng(1)
    n, nz = spatial.n, 2 * spatial.n + spatial.l + spatial.m
    args = [rng.normal(size=nz), *rng.normal(size=(4, n)), rng.normal(size=spatial.l)]
    args += [rng.normal(size=(n, n)), rng.normal(size=(n, n)), 0.01]
    F_vm, J_vm = servo_step(spatial).FJ(*args)
    F_c, J_c = parametric_servo_step(spatial).FJ(*args, spatial.M_inv, spatial.Q_g)
    np.testing.assert_allclose(np.array(F_c), np.array(F_vm), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(np.array(J_c), np.array(ca_dense(J_vm)), rtol=1e-13, atol=1e-12)


def ca_dense(J):
    import casadi as ca

    return np.array(ca.densify(J))
