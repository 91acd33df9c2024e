"""Model assembly: AD Jacobians, H(q) by virtual work, and validation messages."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from servoctc._core.errors import ModelError
from servoctc.cases.acroboter_planar import PAPER_QD0, build_model
from servoctc.elements import (
    Cable,
    Coordinate,
    LinearDrive,
    LinearOutput,
    Point,
    PointMass,
    RigidBody2D,
    RigidDistance,
    Thruster,
)
from servoctc.model.model import Model

MODEL = build_model()


def random_pose(draw_offsets: np.ndarray) -> np.ndarray:
    """A generic pose near the paper's start (cables non-degenerate)."""
    return np.asarray(PAPER_QD0) + draw_offsets


poses = arrays(np.float64, 7, elements=st.floats(-0.15, 0.15))
inputs = arrays(np.float64, 5, elements=st.floats(-200, 200))


def central_diff(f, q, eps=1e-6):
    cols = []
    for j in range(q.size):
        dq = np.zeros_like(q)
        dq[j] = eps
        cols.append((np.asarray(f(q + dq)) - np.asarray(f(q - dq))) / (2 * eps))
    return np.stack(cols, axis=-1)


@settings(max_examples=40, deadline=None)
@given(off=poses, u=inputs)
def test_ad_jacobians_match_finite_differences(off, u):
    q = random_pose(off)
    np.testing.assert_allclose(MODEL.Phi_q(q), central_diff(MODEL.phi, q), atol=1e-8)
    np.testing.assert_allclose(MODEL.g_q(q), central_diff(MODEL.g, q), atol=1e-8)
    # d(H(q) u)/dq by AD (casadi jacobian of the same expression) against differences
    import casadi as ca

    sq = MODEL.symbols["q"]
    Hu = ca.mtimes(MODEL.symbols["H"], ca.DM(u))
    jac = ca.Function("dHu", [sq], [ca.jacobian(Hu, sq)])
    np.testing.assert_allclose(
        np.array(jac(q)), central_diff(lambda x: MODEL.H(x) @ u, q), rtol=1e-6, atol=1e-6
    )


@settings(max_examples=40, deadline=None)
@given(off=poses, v=arrays(np.float64, 7, elements=st.floats(-2, 2)))
def test_convective_term_is_time_derivative_of_phi_q_qdot(off, v):
    q = random_pose(off)
    eps = 1e-6
    dPhi = (MODEL.Phi_q(q + eps * v) - MODEL.Phi_q(q - eps * v)) / (2 * eps)
    np.testing.assert_allclose(MODEL.gamma(q, v), dPhi @ v, rtol=1e-6, atol=1e-7)
    # closed form for a distance constraint: 2 |v4 - v3|^2
    dv = v[5:7] - v[3:5]
    assert MODEL.gamma(q, v)[0] == pytest.approx(2 * dv @ dv, rel=1e-12, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(off=poses, u=inputs, dq=arrays(np.float64, 7, elements=st.floats(-1e-3, 1e-3)))
def test_input_matrix_by_virtual_work(off, u, dq):
    """u^T H^T dq equals the work of the physical forces on the attachment points' displacements."""
    q = random_pose(off)
    pos = MODEL.positions(q)
    pos1 = MODEL.positions(q + dq)
    disp = {k: pos1[k] - pos[k] for k in pos}  # points are affine in q: exact displacements
    F_L, F_1, F_2, F_3, F_T = u

    def n(a, b):  # unit vector from a to b
        d = pos[b] - pos[a]
        return d / np.linalg.norm(d)

    work = F_L * dq[0]
    for T, a, b in ((F_1, "P1", "P2"), (F_2, "P2", "P3"), (F_3, "P2", "P4")):
        work += T * n(a, b) @ disp[a] - T * n(a, b) @ disp[b]  # pulls a towards b and b to a
    work += F_T * n("P3", "P4") @ disp["SU.T"]  # thrust along x-bar at T
    assert u @ MODEL.H(q).T @ dq == pytest.approx(work, rel=1e-10, abs=1e-12)


def test_local_points_follow_the_documented_frame(paper_model):
    q = np.array(PAPER_QD0)  # SU level, P3 left of P4 at z = -1.5
    pos = paper_model.positions(q)
    np.testing.assert_allclose(
        pos["SU.C"], [0.0, -1.55], atol=1e-15
    )  # 5 cm below the line: z-bar down
    np.testing.assert_allclose(pos["SU.T"], [0.0, -1.45], atol=1e-15)
    np.testing.assert_allclose(pos["SU.O"], [0.0, -1.5], atol=1e-15)
    np.testing.assert_allclose(pos["P1"], [0.0, 0.0])
    assert paper_model.g(q) == pytest.approx([0.0, 0.8, 0.0, -1.5, 0.0])
    assert paper_model.phi(q) == pytest.approx([0.0], abs=1e-15)


def test_cable_sign_convention_positive_tension_lifts_the_connector(paper_model):
    H = paper_model.H(np.array(PAPER_QD0))
    # F_1 pulls P2 straight up towards P1 and pulls the climbing unit down (fixed z: no x part)
    np.testing.assert_allclose(H[:, 1], [0, 0, 1, 0, 0, 0, 0], atol=1e-15)
    # thrust along +x-bar at T moves both basic points in +x in total
    assert H[3, 4] + H[5, 4] == pytest.approx(1.0)


def test_sizes_and_names(paper_model):
    assert (paper_model.n, paper_model.m, paper_model.l, paper_model.dof) == (7, 1, 5, 6)
    assert paper_model.input_names == ("F_L", "F_1", "F_2", "F_3", "F_T")
    assert paper_model.constraint_names == ("SU.length",)
    assert not paper_model.M.flags.writeable


# ---------------------------------------------------------------------------------------------
# validation: each error names what is wrong


def base_kwargs(**over):
    kw = dict(
        coordinates=("x", "z"),
        points=(Point("A", (0.0, 0.0)), Point("P", ("x", "z"))),
        bodies=(PointMass("m", "P", 1.0),),
        actuators=(LinearDrive("x"), LinearDrive("z")),
        outputs=(Coordinate("x"), Coordinate("z")),
    )
    kw.update(over)
    return kw


BAD_MODELS = [
    (dict(points=(Point("P", ("x", "y")),)), r"point 'P' component z='y' is not a coordinate"),
    (dict(points=(Point("P", ("x",)),)), r"point 'P' has 1 components .* expected 2"),
    (dict(bodies=(PointMass("m", "Q", 1.0),)), r"Model 'model': body 'm': unknown point 'Q'"),
    (dict(coordinates=("x", "z", "w")), r"coordinate 'w' carries no mass"),
    (dict(coordinates=("x", "x")), r"duplicate name 'x' in coordinates"),
    (
        dict(actuators=(LinearDrive("x"),)),
        r"1 inputs \(F_x\) but 2 servo-constraint outputs \(x, z\).*at least as many inputs as "
        r"servo-constraints",
    ),
    (
        dict(actuators=(LinearDrive("y"), LinearDrive("z"))),
        r"LinearDrive 'F_y': coordinate='y' is not a coordinate",
    ),
    (
        dict(outputs=(Coordinate("x"), LinearOutput("bad", {"P.y": 1.0}))),
        r"output 'bad': unknown quantity 'P.y'",
    ),
    (dict(constraints=(RigidDistance("A", "Q", 1.0),)), r"unknown point 'Q'"),
    (dict(bodies=("not an element",)), r"bodies\[0\]='not an element' is a str"),
    (
        dict(actuators=(Thruster("B", "T"), LinearDrive("z"))),
        r"Thruster 'F_B': body='B' is not a rigid body",
    ),
]


@pytest.mark.parametrize(("over", "message"), BAD_MODELS)
def test_model_validation_messages(over, message):
    with pytest.raises(ModelError, match=message):
        Model(**base_kwargs(**over))


BAD_ELEMENTS = [
    (
        lambda: PointMass("m", "P", 0.0),
        r"PointMass 'm': mass=0.0 is invalid; expected a number > 0",
    ),
    (lambda: PointMass("m", "P", -2), r"mass=-2 is invalid"),
    (lambda: Cable("P", "P", name="F"), r"both ends are the same point"),
    (lambda: RigidDistance("A", "A", 1.0), r"the two points are the same"),
    (lambda: RigidDistance("A", "B", -1.0), r"length=-1.0 is invalid"),
    (
        lambda: RigidBody2D(
            "B", "P", "Q", length=1, mass=1, com=(0, 0), inertia=1, inertia_about="cog"
        ),
        r"inertia_about='cog' is invalid; expected one of 'com', 'first_point'",
    ),
    (
        lambda: RigidBody2D(
            "B", "P", "Q", length=1, mass=1, com=(0, 0, 0), inertia=1, inertia_about="com"
        ),
        r"com=\(0, 0, 0\) is invalid; expected 2",
    ),
    (
        lambda: RigidBody2D(
            "B", "P", "P", length=1, mass=1, com=(0, 0), inertia=1, inertia_about="com"
        ),
        r"same point",
    ),
    (lambda: Thruster("B", "T", (0.0, 0.0)), r"local_direction=\(0, 0\) is invalid"),
    (lambda: Point("P.1", ("x", "z")), r"must not contain '\.'"),
]


@pytest.mark.parametrize(("make", "message"), BAD_ELEMENTS)
def test_element_validation_messages(make, message):
    with pytest.raises(ModelError, match=message):
        make()


def test_duplicate_rigid_distance_is_rejected():
    body = RigidBody2D(
        "B", "P", "Q", length=1.0, mass=1.0, com=(0.5, 0), inertia=0.1, inertia_about="com"
    )
    with pytest.raises(ModelError, match=r"constraint '\|P-Q\|' repeats 'B.length'"):
        Model(
            coordinates=("a", "b", "c", "d"),
            points=(Point("P", ("a", "b")), Point("Q", ("c", "d"))),
            bodies=(body,),
            actuators=(),
            constraints=(RigidDistance("P", "Q", 1.0),),
        )


def test_initial_state_off_the_constraint_is_named(paper_model):
    q = np.array(PAPER_QD0)
    q[5] += 0.01
    with pytest.raises(
        ModelError,
        match=r"violates geometric constraint 'SU.length': phi = 0\.0081 m\^2, i\.e\. a "
        r"distance error of \+0\.01 m \(tolerance 1e-08\); correct the initial positions",
    ):
        paper_model.check_state(q)


def test_elements_are_frozen_and_reject_unknown_keywords():
    pm = PointMass("m", "P", 1.0)
    with pytest.raises(AttributeError):
        pm.mass = 2.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        PointMass("m", "P", 1.0, colour="red")  # type: ignore[call-arg]
    body = RigidBody2D(
        "B",
        "P",
        "Q",
        length=1,
        mass=1,
        com=(0.5, 0),
        inertia=1,
        inertia_about="com",
        local_points={"T": (0.1, 0.0)},
    )
    with pytest.raises(TypeError, match="read-only"):
        body.local_points["U"] = (0.0, 0.0)  # type: ignore[index]


def test_with_inertia_equals_a_fresh_build_and_shares_the_geometry():
    from servoctc.cases.acroboter_planar import AcroboterParameters, build_model

    base = build_model()
    P = AcroboterParameters(m_su=11.0, m_cu=25.0, I_su=0.5, inertia_about="first_point")
    fresh, fast = build_model(P), build_model(P, like=base)
    assert np.array_equal(fresh.M, fast.M) and np.array_equal(fresh.Q_g, fast.Q_g)
    assert np.array_equal(fresh.M_inv, fast.M_inv)
    assert fresh.describe() == fast.describe() != base.describe()
    assert fast.functions is base.functions  # one geometry, one set of functions
    with pytest.raises(ModelError, match=r"body 'SU' differs in 'length' \(0.4 -> 0.5\)"):
        build_model(AcroboterParameters(L34=0.5), like=base)
    with pytest.raises(ModelError, match=r"body 'SU' differs in 'com'"):
        build_model(AcroboterParameters(r_C=(0.2, 0.1)), like=base)
