"""Baumgarte/RK4 plant against conservation laws and minimal-coordinate solutions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from servoctc import Baumgarte, BaumgartePlant
from servoctc._core.errors import ConfigError
from servoctc.cases.acroboter_planar import AcroboterParameters, build_model
from servoctc.elements import Gravity, Point, PointMass, RigidBody2D, RigidDistance
from servoctc.model.model import Model

G = 9.81


def pendulum(L=0.8, m=1.3):
    return Model(
        coordinates=("x", "z"),
        points=(Point("A", (0.0, 0.0)), Point("P", ("x", "z"))),
        bodies=(PointMass("bob", "P", m),),
        constraints=(RigidDistance("A", "P", L),),
        actuators=(),
    )


def theta_reference(theta0, omega0, t_end, rhs):
    sol = solve_ivp(
        lambda t, y: [y[1], rhs(y[0])],
        (0.0, t_end),
        [theta0, omega0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-13,
    )
    return sol.y[0, -1], sol.y[1, -1]


def integrate(plant, q, v, h, t_end):
    u = np.zeros(plant.model.l)
    for _ in range(round(t_end / h)):
        q, v = plant.step(q, v, u, h)
    return q, v


@pytest.mark.parametrize("baum", [Baumgarte(0.0, 0.0), Baumgarte(5.0, 5.0)])
def test_rk4_converges_with_order_four_on_the_pendulum(baum):
    L, th0, t_end = 0.8, 1.2, 1.0
    md = pendulum(L)
    plant = BaumgartePlant(md, baum)
    th_ref, _ = theta_reference(th0, 0.0, t_end, lambda th: -G / L * np.sin(th))
    p_ref = L * np.array([np.sin(th_ref), -np.cos(th_ref)])
    hs = np.array([0.01, 0.005, 0.0025, 0.00125])
    errs = []
    for h in hs:
        q, _ = integrate(plant, L * np.array([np.sin(th0), -np.cos(th0)]), np.zeros(2), h, t_end)
        errs.append(np.linalg.norm(q - p_ref))
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 3.8 < slope < 4.2, (slope, errs)
    assert errs[-1] < 1e-10


def test_compound_pendulum_with_offset_centre_of_mass_matches_minimal_coordinates():
    """A rigid body pivoting about its first point: checks M_b and the weight at the CoG."""
    L, m, a, b, Ic = 0.5, 2.0, 0.3, 0.07, 0.02
    body = RigidBody2D(
        "B",
        "A",
        "P",
        length=L,
        mass=m,
        com=(a, b),
        inertia=Ic,
        inertia_about="com",
        zbar_side="left",
    )
    md = Model(
        coordinates=("x", "z"),
        points=(Point("A", (0.0, 0.0)), Point("P", ("x", "z"))),
        bodies=(body,),
        actuators=(),
    )
    IA = Ic + m * (a * a + b * b)
    # theta: angle of x-bar from the downward vertical; z_C = -a cos(th) + b sin(th)
    rhs = lambda th: -m * G * (a * np.sin(th) + b * np.cos(th)) / IA  # noqa: E731
    th0, w0, t_end = 0.4, 1.5, 2.0
    th, w = theta_reference(th0, w0, t_end, rhs)
    q0 = L * np.array([np.sin(th0), -np.cos(th0)])
    v0 = L * w0 * np.array([np.cos(th0), np.sin(th0)])
    q, v = integrate(BaumgartePlant(md, Baumgarte(10, 10)), q0, v0, 1e-3, t_end)
    np.testing.assert_allclose(q, L * np.array([np.sin(th), -np.cos(th)]), atol=1e-10)
    np.testing.assert_allclose(v, L * w * np.array([np.cos(th), np.sin(th)]), atol=1e-9)


def test_free_flight_without_gravity_conserves_energy_and_constraint(rng):
    md = build_model(AcroboterParameters(g=0.0))
    plant = BaumgartePlant(md, Baumgarte(40.0, 60.0))
    q = np.array([0.1, 0.05, -0.7, -0.2, -1.5, 0.2, -1.5])
    v = rng.normal(size=7)
    # consistent velocity: project onto the null space of Phi_q (the SU spins and drifts)
    A = md.Phi_q(q)
    v = v - A.T @ np.linalg.solve(A @ A.T, A @ v)
    E0 = 0.5 * v @ md.M @ v
    u = np.zeros(md.l)
    h, E_dev, phi_max = 1e-3, 0.0, 0.0
    for _ in range(2000):
        q, v = plant.step(q, v, u, h)
        E_dev = max(E_dev, abs(0.5 * v @ md.M @ v - E0) / E0)
        phi_max = max(phi_max, abs(md.phi(q)[0]))
    assert E_dev < 1e-9
    assert phi_max < 1e-10


def chain():
    """Double pendulum: a bob on a rod from a pivot, and a rigid body hung from the bob."""
    body = RigidBody2D(
        "B", "P1", "P2", length=0.6, mass=1.5, com=(0.25, 0.04), inertia=0.05, inertia_about="com"
    )
    return Model(
        coordinates=("x1", "z1", "x2", "z2"),
        points=(Point("A", (0.0, 0.0)), Point("P1", ("x1", "z1")), Point("P2", ("x2", "z2"))),
        bodies=(PointMass("bob", "P1", 0.7), body),
        constraints=(RigidDistance("A", "P1", 0.5),),
        actuators=(),
        gravity=Gravity(G),
    )


def test_chain_conserves_total_energy_with_gravity():
    md = chain()
    plant = BaumgartePlant(md, Baumgarte(20.0, 20.0))
    q = np.array([0.5 * np.sin(1.0), -0.5 * np.cos(1.0), 0.0, 0.0])
    q[2:] = q[:2] + 0.6 * np.array([1.0, 0.0])  # body horizontal
    v = np.zeros(4)

    def energy(q, v):
        return 0.5 * v @ md.M @ v - md.Q_g @ q  # V = -Q_g . q for a constant weight

    E0 = energy(q, v)
    dev = 0.0
    for _ in range(1500):
        q, v = plant.step(q, v, np.zeros(0), 1e-3)
        dev = max(dev, abs(energy(q, v) - E0))
    assert dev < 1e-8
    assert np.abs(md.phi(q)).max() < 1e-9


def test_baumgarte_pulls_a_violated_constraint_back():
    L = 0.8
    md = pendulum(L)
    q = np.array([0.0, -(L + 0.01)])  # 1 cm too long
    plant = BaumgartePlant(md, Baumgarte(20.0, 20.0))
    q, _ = integrate(plant, q, np.zeros(2), 1e-3, 1.0)
    assert abs(np.linalg.norm(q) - L) < 1e-6
    # and without stabilisation the violation stays
    q2, _ = integrate(
        BaumgartePlant(md, Baumgarte(0.0, 0.0)),
        np.array([0.0, -(L + 0.01)]),
        np.zeros(2),
        1e-3,
        1.0,
    )
    assert abs(np.linalg.norm(q2) - L) > 5e-3


def test_acceleration_solves_eq15(paper_model, rng):
    plant = BaumgartePlant(paper_model)
    q = np.array([0.05, 0.02, -0.72, -0.19, -1.52, 0.21, -1.515])
    v = rng.normal(size=7)
    u = rng.normal(size=5) * 50
    qdd, lam = plant.acceleration(q, v, u)
    Pq = paper_model.Phi_q(q)
    np.testing.assert_allclose(
        paper_model.M @ qdd + Pq.T @ lam, paper_model.Q_g + paper_model.H(q) @ u, atol=1e-10
    )
    al, be = 40.0, 60.0
    np.testing.assert_allclose(
        Pq @ qdd, -paper_model.gamma(q, v) - 2 * al * Pq @ v - be**2 * paper_model.phi(q), atol=1e-9
    )


def test_plant_options_are_validated(paper_model):
    with pytest.raises(ConfigError, match="substeps=0 is invalid"):
        BaumgartePlant(paper_model, substeps=0)
    with pytest.raises(ConfigError, match="alpha=-1 is invalid"):
        Baumgarte(alpha=-1)
    with pytest.raises(TypeError):
        Baumgarte(alpha=1, gamma=2)  # type: ignore[call-arg]


def test_elements_work_in_three_dimensions():
    """Points, point masses, distance constraints and gravity are not planar-only: a spherical
    pendulum in (x, y, z) conserves energy and angular momentum about the vertical."""
    md = Model(
        coordinates=("x", "y", "z"),
        axes=("x", "y", "z"),
        points=(Point("A", (0.0, 0.0, 0.0)), Point("P", ("x", "y", "z"))),
        bodies=(PointMass("bob", "P", 0.8),),
        constraints=(RigidDistance("A", "P", 1.2),),
        actuators=(),
    )
    np.testing.assert_allclose(md.Q_g, [0.0, 0.0, -0.8 * G])
    plant = BaumgartePlant(md, Baumgarte(10.0, 10.0))
    th = 0.7
    q = 1.2 * np.array([np.sin(th), 0.0, -np.cos(th)])
    v = np.array([0.0, 1.1, 0.0])

    def energy(q, v):
        return 0.5 * 0.8 * v @ v + 0.8 * G * q[2]

    E0, Lz0 = energy(q, v), np.cross(q, v)[2]
    for _ in range(2000):
        q, v = plant.step(q, v, np.zeros(0), 1e-3)
    assert abs(energy(q, v) - E0) < 1e-9
    assert abs(np.cross(q, v)[2] - Lz0) < 1e-9
    assert abs(np.linalg.norm(q) - 1.2) < 1e-10
