"""Mass matrix of the natural-coordinate rigid body against independent formulations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from servoctc._core.errors import ModelError
from servoctc.elements import Point, PointMass, RigidBody2D
from servoctc.model.model import Model


def su_body(**kw):
    args = dict(
        length=0.4,
        mass=9.3,
        com=(0.2, 0.05),
        inertia=0.4,
        inertia_about="com",
        zbar_side="right",
        local_points={"T": (0.2, -0.05), "O": (0.2, 0.0)},
    )
    args.update(kw)
    return RigidBody2D("SU", "P3", "P4", **args)


def closed_form(m, L, a, b, I_com, side):
    """de Jalon & Bayo's planar two-point body, written out element by element."""
    s = 1.0 if side == "left" else -1.0  # z-bar = s * (x-bar rotated +90 deg)
    Ii = I_com + m * (a * a + b * b)
    M = np.zeros((4, 4))
    M[0, 0] = M[1, 1] = m - 2 * m * a / L + Ii / L**2
    M[2, 2] = M[3, 3] = Ii / L**2
    M[0, 2] = M[1, 3] = M[2, 0] = M[3, 1] = m * a / L - Ii / L**2
    # (m b / L) S with S = s * [[0, -1], [1, 0]]
    M[0, 3] = M[3, 0] = -s * m * b / L
    M[1, 2] = M[2, 1] = s * m * b / L
    return M


@pytest.mark.parametrize("side", ["left", "right"])
def test_su_mass_matrix_closed_form(side):
    body = su_body(zbar_side=side)
    M = body.body_mass_matrix()
    np.testing.assert_allclose(M, closed_form(9.3, 0.4, 0.2, 0.05, 0.4, side), rtol=0, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def _particles(rng, n=4000):
    """A lumpy plate: random particles over an off-centre rectangle with random weights."""
    a = rng.uniform(-0.05, 0.45, n)
    b = rng.uniform(-0.02, 0.12, n)
    w = rng.uniform(0.2, 1.0, n)
    return a, b, w / w.sum() * 7.5


@pytest.mark.parametrize("side", ["left", "right"])
def test_mass_matrix_equals_numerical_integration_over_discretised_body(rng, side):
    a, b, dm = _particles(rng)
    m = dm.sum()
    com = (float(dm @ a / m), float(dm @ b / m))
    I_c = float(dm @ ((a - com[0]) ** 2 + (b - com[1]) ** 2))
    L = 0.4
    body = RigidBody2D(
        "B", "P", "Q", length=L, mass=m, com=com, inertia=I_c, inertia_about="com", zbar_side=side
    )
    # independent: T = 1/2 sum dm |C_k qdot|^2 with C_k built from the frame definition
    S = np.array([[0.0, -1.0], [1.0, 0.0]]) * (1 if side == "left" else -1)
    M_num = np.zeros((4, 4))
    for ak, bk, mk in zip(a, b, dm, strict=True):
        # r = r_i + ak e_x + bk S e_x, e_x = (r_j - r_i)/L
        C = np.hstack([np.eye(2) - (ak * np.eye(2) + bk * S) / L, (ak * np.eye(2) + bk * S) / L])
        M_num += mk * C.T @ C
    np.testing.assert_allclose(body.body_mass_matrix(), M_num, rtol=1e-11, atol=1e-12)


def test_inertia_about_first_point_is_steiner_shifted():
    lit = su_body(inertia_about="first_point")
    assert lit.inertia_com == pytest.approx(0.4 - 9.3 * (0.2**2 + 0.05**2), abs=1e-15)
    assert lit.inertia_com == pytest.approx(0.00475, abs=1e-12)
    com = su_body(inertia=lit.inertia_com, inertia_about="com")
    np.testing.assert_allclose(lit.body_mass_matrix(), com.body_mass_matrix(), atol=1e-13)


def _body_model(body):
    return Model(
        coordinates=("x3", "z3", "x4", "z4"),
        points=(Point("P3", ("x3", "z3")), Point("P4", ("x4", "z4"))),
        bodies=(body,),
        actuators=(),
    )


@settings(max_examples=60, deadline=None)
@given(
    theta=st.floats(-np.pi, np.pi),
    vx=st.floats(-3, 3),
    vz=st.floats(-3, 3),
    omega=st.floats(-5, 5),
    side=st.sampled_from(["left", "right"]),
)
def test_kinetic_energy_equals_translational_plus_rotational(theta, vx, vz, omega, side):
    body = su_body(zbar_side=side)
    md = _body_model(body)
    L = body.length
    r3 = np.array([0.3, -1.2])
    ex = np.array([np.cos(theta), np.sin(theta)])
    r4 = r3 + L * ex
    # rigid motion: velocity of P3 plus rotation omega (about the plane normal, x->z positive)
    perp = np.array([-ex[1], ex[0]])
    v3 = np.array([vx, vz])
    v4 = v3 + omega * L * perp
    qdot = np.concatenate([v3, v4])
    T_nat = 0.5 * qdot @ md.M @ qdot
    # centre of mass velocity from its world position r_C = r3 + a ex + b ez
    S = body.S
    a, b = body.com
    rC_rel = a * ex + b * (S @ ex)
    vC = v3 + omega * np.array([-rC_rel[1], rC_rel[0]])
    T_ref = 0.5 * body.mass * vC @ vC + 0.5 * body.inertia_com * omega**2
    assert T_nat == pytest.approx(T_ref, rel=1e-12, abs=1e-12)
    # and the CoG point of the model moves with that velocity
    q = np.concatenate([r3, r4])
    eps = 1e-6
    dC = (md.position("SU.C", q + eps * qdot) - md.position("SU.C", q - eps * qdot)) / (2 * eps)
    np.testing.assert_allclose(dC, vC, atol=1e-8)


def test_point_mass_on_fixed_component_gets_no_weight():
    md = Model(
        coordinates=("x1", "x2", "z2"),
        points=(Point("P1", ("x1", 0.0)), Point("P2", ("x2", "z2"))),
        bodies=(PointMass("CU", "P1", 20.0), PointMass("CC", "P2", 0.5)),
        actuators=(),
    )
    np.testing.assert_allclose(md.M, np.diag([20.0, 0.5, 0.5]))
    np.testing.assert_allclose(md.Q_g, [0.0, 0.0, -0.5 * 9.81])


def test_paper_gravity_and_mass_totals(paper_model):
    # weights: connector 0.5 kg and SU 9.3 kg act on z-coordinates; the CU rides on the ceiling
    Qg = paper_model.Q_g
    assert Qg[[2, 4, 6]].sum() == pytest.approx(-(0.5 + 9.3) * 9.81, rel=1e-14)
    assert np.allclose(Qg[[0, 1]], 0.0)
    # the CoG hangs b_C = 5 cm off the line P3-P4 (z-bar down): its weight loads x3, x4 with a
    # couple of magnitude m g b_C / L, P4 pushed towards +x for z-bar "right"
    assert Qg[3] + Qg[5] == pytest.approx(0.0, abs=1e-12)
    assert Qg[5] == pytest.approx(9.3 * 9.81 * 0.05 / 0.4, rel=1e-14)
    # SU weight split by the CoG's position along P3-P4 (a_C = L/2): half each
    assert Qg[4] == pytest.approx(-9.3 * 9.81 / 2, rel=1e-14)
    # a uniform translation of the SU carries its whole mass
    e = np.array([0, 0, 0, 1.0, 0, 1.0, 0])
    assert e @ paper_model.M @ e == pytest.approx(9.3, rel=1e-14)


def test_non_positive_definite_body_is_rejected_with_its_name():
    with pytest.raises(
        ModelError,
        match=r"RigidBody2D 'SU': mass matrix is not positive "
        r"definite.*I_C = -0\.0\d+",
    ):
        su_body(inertia=0.3, inertia_about="first_point")
