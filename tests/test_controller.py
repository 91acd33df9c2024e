"""The servo-constraint controller: tracking, Backward-Euler order, Jacobians, failures."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from servoctc import (
    Baumgarte,
    BaumgartePlant,
    ConvergenceError,
    Newton,
    Reference,
    ServoConstraintCTC,
    profile,
)
from servoctc._core.errors import ConfigError, ModelError
from servoctc.cases.acroboter_planar import AcroboterParameters, paper_scenario
from servoctc.elements import Coordinate, LinearDrive, Point, PointMass, RigidDistance
from servoctc.model.model import Model
from servoctc.simulation import simulate

G = 9.81


def point_mass(m=2.0):
    return Model(
        coordinates=("x", "z"),
        points=(Point("P", ("x", "z")),),
        bodies=(PointMass("m", "P", m),),
        actuators=(LinearDrive("x"), LinearDrive("z")),
        outputs=(Coordinate("x"), Coordinate("z")),
    )


def circle_reference():
    return Reference(
        {
            "x": profile(lambda t: 0.3 * ca.sin(1.5 * t), "0.3 sin 1.5t"),
            "z": profile(lambda t: -0.2 + 0.1 * ca.cos(2.0 * t), "-0.2+0.1 cos 2t"),
        }
    )


def test_fully_actuated_point_mass_tracks_from_an_initial_error():
    md = point_mass()
    ref = circle_reference()
    ctrl = ServoConstraintCTC(md, KP=40.0, KD=15.0, h=0.005)
    res = simulate(md, ctrl, BaumgartePlant(md), ref, t_final=6.0, q0=[0.05, -0.15], qd0=ref(0.0))
    e0 = np.abs(res.phis[0]).max()
    assert e0 == pytest.approx(0.05, abs=1e-12)
    # exponential decay of the tracking error to the O(h) discretisation floor
    assert np.abs(res.phis[res.t > 4.0]).max() < 5e-3
    assert np.abs(res.phis[-1]).max() < 0.05 * e0
    # the desired motion meets the task exactly at every step
    np.testing.assert_allclose(res.qd, ref(res.t), atol=1e-10)
    assert res.success and res.counters["controller_steps"] == 1201


def pendulum_on_a_rail_task():
    """A bob on a rod from a fixed pivot, pushed horizontally; the task is its x position.

    Exact inverse dynamics for x = p(t), z = -sqrt(L^2 - x^2) (closed form, independent):
    lambda = -(m z'' + m g) / (2 z),  u = m x'' + 2 x lambda.
    """
    L, m = 1.0, 1.5
    md = Model(
        coordinates=("x", "z"),
        points=(Point("A", (0.0, 0.0)), Point("P", ("x", "z"))),
        bodies=(PointMass("bob", "P", m),),
        constraints=(RigidDistance("A", "P", L),),
        actuators=(LinearDrive("x", name="F"),),
        outputs=(Coordinate("x"),),
    )

    def exact(t):
        w, a = 1.5, 0.3
        x, xd, xdd = a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t)
        z = -np.sqrt(L * L - x * x)
        zd = -x * xd / z
        zdd = -(xd * xd + x * xdd + zd * zd) / z
        lam = -(m * zdd + m * G) / (2 * z)
        return x, z, xd, zd, m * xdd + 2 * x * lam

    return md, Reference({"x": profile(lambda t: 0.3 * ca.sin(1.5 * t), "0.3 sin 1.5t")}), exact


@pytest.mark.parametrize("jacobian", ["exact", "finite-difference"])
def test_backward_euler_feedforward_converges_with_order_one(jacobian):
    md, ref, exact = pendulum_on_a_rail_task()
    errs_u, errs_v, hs = [], [], np.array([0.02, 0.01, 0.005, 0.0025])
    for h in hs:
        ctrl = ServoConstraintCTC(
            md, KP=0.0, KD=0.0, h=h, solver=Newton(jacobian=jacobian, tol=1e-11)
        )
        x0, z0, xd0, zd0, _ = exact(0.0)
        q0, v0 = np.array([x0, z0]), np.array([xd0, zd0])
        res = simulate(md, ctrl, BaumgartePlant(md), ref, t_final=2.0, q0=q0, qdot0=v0, yd0=v0)
        t1 = res.t + h  # row i holds u_{i+1}, the BE solution at t_{i+1}
        u = exact(t1)[4]
        errs_u.append(np.abs(res.u[:, 0] - u).max())
        errs_v.append(np.abs(res.yd[1:, 0] - exact(res.t[1:])[2]).max())
        # the desired configuration is exact (algebraic: servo + geometric constraint)
        np.testing.assert_allclose(res.qd[:, 0], exact(res.t)[0], atol=1e-10)
        np.testing.assert_allclose(res.qd[:, 1], exact(res.t)[1], atol=1e-9)
    su = np.polyfit(np.log(hs), np.log(errs_u), 1)[0]
    sv = np.polyfit(np.log(hs), np.log(errs_v), 1)[0]
    assert 0.85 < su < 1.15, (su, errs_u)
    assert 0.85 < sv < 1.15, (sv, errs_v)
    assert errs_u[-1] < 0.02  # N, for inputs of about 2 N


def test_exact_and_finite_difference_jacobians_agree(paper_model):
    sc = paper_scenario()
    ctrl = sc.controller()
    d = ctrl.initial_state(sc.qd0, p0=sc.reference(0.0))
    rng = np.random.default_rng(3)
    z = d.z + rng.normal(scale=1e-2, size=ctrl.nz)
    q, v, p = sc.q0, rng.normal(scale=0.1, size=7), sc.reference(0.01)
    J_ad = ctrl.jacobian(z, d, q, v, p, kind="exact")
    J_fd = ctrl.jacobian(z, d, q, v, p, kind="finite-difference")
    np.testing.assert_allclose(J_fd, J_ad, atol=2e-5 * np.abs(J_ad).max())


def test_paper_inputs_agree_between_exact_and_finite_difference(paper_result, paper_result_fd):
    np.testing.assert_allclose(paper_result_fd.u, paper_result.u, atol=1e-6, rtol=0)
    np.testing.assert_allclose(paper_result_fd.q, paper_result.q, atol=1e-9, rtol=0)


def test_paper_newton_iterations_between_one_and_six(paper_result, paper_result_fd):
    for r in (paper_result, paper_result_fd):
        assert r.newton_iters.min() >= 1
        assert r.newton_iters.max() <= 6
        assert np.all(r.newton_residual <= 1e-10)


def test_unconverged_step_raises_with_time_residual_and_iterations():
    sc = paper_scenario(solver=Newton(max_iter=1))
    with pytest.raises(ConvergenceError) as info:
        sc.run()
    exc = info.value
    assert exc.iterations == 1 and exc.residual > 1e-10
    assert "did not converge at t = " in str(exc) and f"{exc.t:.6g}" in str(exc)
    # steps before the failure are kept, with failed status, never handed out as a success
    part = exc.result
    assert part.status == "failed" and not part.success
    assert len(part) == round(exc.t / 0.01) - 1  # the step solved at t_i for t_{i+1} = exc.t
    assert np.all(np.isfinite(part.u)) and np.all(part.newton_iters == 1)
    assert exc.t > 2.0  # the first 2 s (constant task) need one update per step


def test_literal_inertia_reading_fails_loudly():
    sc = paper_scenario(params=AcroboterParameters(inertia_about="first_point"))
    with pytest.raises(
        ConvergenceError,
        match=r"t = [01]\.\d+ s .*the measured state is already far "
        r"off the geometric constraints .*the closed loop "
        r"diverged before this step",
    ) as info:
        sc.run()
    # the plant drifted off its constraint well before Newton gave up
    assert np.abs(info.value.result.distance_error[-10:]).max() > 1e-3


def test_desired_start_must_meet_the_task(paper_model):
    sc = paper_scenario()
    ctrl = sc.controller()
    qd0 = sc.qd0.copy()
    qd0[2] -= 0.01  # connector 1 cm lower: h_CC = 0.79 instead of 0.8
    with pytest.raises(ModelError, match=r"violates servo-constraint 'h_CC': g - p\(0\) = -0\.01"):
        ctrl.initial_state(qd0, p0=sc.reference(0.0))
    # the projection finds the consistent start nearest to a guess
    q = ctrl.project_desired_start(qd0, sc.reference(0.0))
    np.testing.assert_allclose(q, sc.qd0, atol=1e-9)


def test_static_equilibrium_guess_balances_the_weight(paper_model):
    sc = paper_scenario()
    d = sc.controller().initial_state(sc.qd0)
    md = paper_model
    res = md.H(sc.qd0) @ d.u - md.Phi_q(sc.qd0).T @ d.lam + md.Q_g
    np.testing.assert_allclose(res, 0.0, atol=1e-10)
    # symmetric pose: the main cable carries the whole hanging weight
    assert d.u[1] == pytest.approx((0.5 + 9.3) * G, rel=1e-12)
    assert d.u[2] == pytest.approx(d.u[3], rel=1e-12)


def test_controller_validation(paper_model):
    with pytest.raises(
        ConfigError,
        match=r"KP has shape \(3,\); expected a scalar, a diagonal of "
        r"length 7 or a 7x7 matrix",
    ):
        ServoConstraintCTC(paper_model, KP=[1, 2, 3], KD=1.0, h=0.01)
    with pytest.raises(ConfigError, match=r"h=0 is invalid"):
        ServoConstraintCTC(paper_model, KP=1.0, KD=1.0, h=0)
    with pytest.raises(ConfigError, match=r"jacobian='newton' is invalid"):
        Newton(jacobian="newton")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        Newton(tolerance=1e-8)  # type: ignore[call-arg]
    plantless = Model(
        coordinates=("x",),
        points=(Point("P", ("x", 0.0)),),
        bodies=(PointMass("m", "P", 1.0),),
        actuators=(LinearDrive("x"),),
    )
    with pytest.raises(ModelError, match="has no task outputs"):
        ServoConstraintCTC(plantless, KP=1.0, KD=1.0, h=0.01)


def test_simulate_rejects_inconsistent_arguments(paper_model):
    sc = paper_scenario()
    ctrl, plant = sc.controller(), sc.plant()
    with pytest.raises(ConfigError, match=r"t_final=0\.015 s is not a whole number"):
        simulate(sc.model, ctrl, plant, sc.reference, t_final=0.015, q0=sc.q0, qd0=sc.qd0)
    bad = sc.q0.copy()
    bad[6] += 0.02
    with pytest.raises(
        ModelError,
        match=r"initial state q0 violates geometric constraint "
        r"'SU.length'",
    ):
        simulate(sc.model, ctrl, plant, sc.reference, t_final=0.1, q0=bad, qd0=sc.qd0)
    with pytest.raises(ModelError, match=r"no profile for output\(s\) \['dz_SU'\]"):
        ref = Reference({k: v for k, v in sc.reference.profiles.items() if k != "dz_SU"})
        simulate(sc.model, ctrl, plant, ref, t_final=0.1, q0=sc.q0, qd0=sc.qd0)
    with pytest.raises(ConfigError, match="built on the given model"):
        simulate(paper_model, ctrl, plant, sc.reference, t_final=0.1, q0=sc.q0)


def test_plant_substeps_converge_to_the_same_closed_loop():
    r1 = paper_scenario(t_final=1.0).run()
    sc = paper_scenario(t_final=1.0, baumgarte=Baumgarte(40, 60))
    r4 = sc.replace(substeps=4).run()
    # RK4 at h = 0.01 is already accurate: four substeps change q by far less than the errors
    assert np.abs(r4.q - r1.q).max() < 1e-6
    assert np.abs(r1.phis).max() > 1e-2


def test_nonlinear_output_tracks_a_pendulum_angle():
    """A FunctionOutput: the rod angle from the downward vertical, driven by a horizontal force."""
    from servoctc.elements import FunctionOutput

    def angle(kin):
        x, z = kin.position("P")[0], kin.position("P")[1]
        return ca.atan2(x, -z)

    md = Model(
        coordinates=("x", "z"),
        points=(Point("A", (0.0, 0.0)), Point("P", ("x", "z"))),
        bodies=(PointMass("bob", "P", 1.5),),
        constraints=(RigidDistance("A", "P", 1.0),),
        actuators=(LinearDrive("x", name="F"),),
        outputs=(FunctionOutput("theta", angle, "atan2(x, -z)"),),
    )
    from servoctc import ramp

    ref = Reference({"theta": 0.4 * ramp(0.5, 2.0)})
    ctrl = ServoConstraintCTC(md, KP=[30.0, 0.0], KD=[10.0, 0.0], h=0.01)
    res = simulate(md, ctrl, BaumgartePlant(md), ref, t_final=6.0, q0=[0.0, -1.0])
    theta_d = np.arctan2(res.qd[:, 0], -res.qd[:, 1])
    np.testing.assert_allclose(theta_d, ref(res.t)[:, 0], atol=1e-10)  # desired: exact
    assert abs(res.phis[-1, 0]) < 2e-3  # realised: settled at 0.4 rad
    theta = np.arctan2(res.q[:, 0], -res.q[:, 1])
    assert theta[-1] == pytest.approx(0.4, abs=2e-3)


def test_control_loop_reproduces_simulate_step_by_step():
    """The stateful loop a user drives with their own plant gives the simulate() inputs."""
    sc = paper_scenario(t_final=0.5)
    res = sc.run()
    ctrl, plant = sc.controller(), sc.plant()
    loop = ctrl.loop(sc.reference, sc.qd0)
    q, v = sc.q0.copy(), sc.qdot0.copy()
    for i in range(len(res)):
        assert loop.t == pytest.approx(res.t[i], abs=1e-15)
        u = loop.step(q, v).u
        np.testing.assert_allclose(u, res.u[i], rtol=0, atol=1e-12)
        q, v = plant.step(q, v, u, sc.h)
    assert loop.steps == 51 and loop.newton_iterations == res.newton_iters.sum()
    with pytest.raises(ModelError, match=r"violates servo-constraint 'z_SU': g - p\(0\) = -0\.03"):
        ctrl.loop(sc.reference, sc.q0)  # the actual start is 3 cm off the task


# ---------------------------------------------------------------------------------------------
# failure paths: every one is loud, names the time, and keeps the rows computed so far


def test_unstable_plant_raises_simulation_error_with_partial_result():
    md, ref, _ = pendulum_on_a_rail_task()
    # no feedback: the controller never sees the exploding plant; RK4 with beta h = 100 does
    ctrl = ServoConstraintCTC(md, KP=0.0, KD=0.0, h=0.01)
    from servoctc import SimulationError

    with pytest.raises(
        SimulationError,
        match=r"at t = 0\.\d+ s: the plant state became "
        r"non-finite.*closed loop is unstable",
    ) as info:
        simulate(
            md, ctrl, BaumgartePlant(md, Baumgarte(0.0, 1e4)), ref, t_final=2.0, q0=[0.0, -1.0]
        )
    part = info.value.result
    assert part.status == "failed" and 0 < len(part) < 200
    assert np.all(np.isfinite(part.q))
    assert info.value.t == pytest.approx(part.t[-1] + 0.01)


def test_dependent_servo_constraints_give_a_singular_jacobian_error():
    md = Model(
        coordinates=("x", "z"),
        points=(Point("P", ("x", "z")),),
        bodies=(PointMass("m", "P", 1.0),),
        actuators=(LinearDrive("x"), LinearDrive("z")),
        outputs=(Coordinate("x"), Coordinate("x", name="x_again")),
    )
    ctrl = ServoConstraintCTC(md, KP=1.0, KD=1.0, h=0.01)
    from servoctc import ramp

    ref = Reference({"x": 0.1 * ramp(0, 1), "x_again": 0.1 * ramp(0, 1)})
    with pytest.raises(
        ConvergenceError,
        match=r"t = 0\.01 s after 0 iterations: the Jacobian "
        r"of eq\. \(8\) is singular; the servo-constraints "
        r"may be dependent",
    ) as info:
        simulate(md, ctrl, BaumgartePlant(md), ref, t_final=1.0, q0=[0.0, 0.0])
    part = info.value.result
    assert len(part) == 0 and part.status == "failed"
    s = part.summary()  # an empty failed result still summarises, with NaN values
    assert s["steps"] == 0 and np.isnan(s["max_input"]["F_x"])


def test_non_finite_reference_is_rejected_before_running():
    md, _, _ = pendulum_on_a_rail_task()
    ref = Reference({"x": profile(lambda t: ca.sqrt(t - 0.5), "sqrt(t - 0.5)")})
    ctrl = ServoConstraintCTC(md, KP=1.0, KD=1.0, h=0.01)
    with pytest.raises(
        ModelError,
        match=r"reference for output 'x' is not finite at t = 0 s "
        r"\(sqrt\(t - 0\.5\)\)",
    ):
        simulate(md, ctrl, BaumgartePlant(md), ref, t_final=1.0, q0=[0.0, -1.0])


def test_bad_measurements_are_named():
    sc = paper_scenario()
    loop = sc.controller().loop(sc.reference, sc.qd0)
    bad = sc.q0.copy()
    bad[4] = np.nan
    with pytest.raises(ModelError, match=r"measured q is not finite for \['z3'\]"):
        loop.step(bad, sc.qdot0)
    with pytest.raises(ModelError, match=r"measured qdot has shape \(3,\); expected \(7,\)"):
        loop.step(sc.q0, np.zeros(3))
    assert loop.steps == 0  # a rejected measurement does not advance the loop
    with pytest.raises(
        ConfigError, match=r"t_final=100000\.01 s with h=0\.01 s is 1e\+07 steps, more than"
    ):
        paper_scenario(t_final=1e5 + 0.01).run()


def test_plant_may_differ_from_the_controllers_model_in_parameters(paper_result):
    """Robustness runs: the robot carries 20 % more swinging-unit mass than the controller
    assumes. The run completes, differs from the nominal one, and its constraint figures are
    measured on the plant's own model."""
    from servoctc.cases.acroboter_planar import build_model

    sc = paper_scenario()
    heavy = build_model(AcroboterParameters(m_su=9.3 * 1.2))
    res = simulate(
        sc.model,
        sc.controller(),
        BaumgartePlant(heavy),
        sc.reference,
        t_final=6.0,
        q0=sc.q0,
        qd0=sc.qd0,
        info={"phases": [0, 2, 4]},
    )
    assert res.success and "plant_model" in res.info
    assert np.abs(res.q - paper_result.q).max() > 1e-3
    # the heavier robot hangs lower: the unmodelled weight is taken by the PD terms
    assert res.phis[-1, 3] < paper_result.phis[-1, 3] - 1e-3
    assert res.summary()["max_constraint_violation_m"] < 1e-6
    other = Model(
        coordinates=("x", "z"),
        points=(Point("P", ("x", "z")),),
        bodies=(PointMass("m", "P", 1.0),),
        actuators=(LinearDrive("x"), LinearDrive("z")),
    )
    with pytest.raises(
        ModelError,
        match=r"the plant's model 'model' differs from the "
        r"controller's model 'acroboter_planar' in coordinates",
    ):
        simulate(
            sc.model,
            sc.controller(),
            BaumgartePlant(other),
            sc.reference,
            t_final=1.0,
            q0=sc.q0,
            qd0=sc.qd0,
        )


def test_defaulted_desired_start_is_named_as_such():
    sc = paper_scenario()
    with pytest.raises(
        ModelError,
        match=r"desired start qd0 \(defaulted to q0; pass qd0=\.\.\.\) "
        r"violates servo-constraint 'z_SU'",
    ):
        simulate(sc.model, sc.controller(), sc.plant(), sc.reference, t_final=1.0, q0=sc.q0)
