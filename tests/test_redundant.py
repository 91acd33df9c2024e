"""The redundant six-fan ACROBOTER (issue 13, check 4): more inputs than servo-constraints.

``acroboter_spatial_6fans`` splits each fan pair of ``acroboter_spatial`` into two fans that
push in opposite directions (``F_Tkp`` along +t_k, ``F_Tkm`` along -t_k, 0..40 N): 12
inputs for 9 servo-constraints. Only :class:`~servoctc.solvers.Bounded` runs it; its
regularisation ``1/2 eps ||W (u - u_ref)||^2`` (``u_ref = 0``) settles the three redundant
directions. The checks are independent of the solver's parametrisation: the KKT conditions
of the step's problem with the exact Jacobian, an SQP solve of the same step by SciPy, and
the three-signed-fan robot on the same task.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import servoctc as sc
from servoctc import ConfigError, ConvergenceError, ModelError
from servoctc.backends.compiled import compiler_available
from servoctc.backends.vm import VMStepProblem
from servoctc.model.library import load_builtin
from servoctc.scenario.files import load_scenario
from servoctc.solvers import Bounded
from servoctc.solvers.qp import QP_TOL

from .helpers import recorded_steps

requires_compiler = pytest.mark.skipif(not compiler_available(), reason="no C compiler")
ROOT = Path(__file__).resolve().parents[1]
SIX = ROOT / "scenarios" / "spatial_6fans.toml"
THREE = ROOT / "scenarios" / "spatial.toml"
FAST = ROOT / "scenarios" / "spatial_fast_bounded.toml"
FANS = tuple(f"F_T{k}{s}" for k in (1, 2, 3) for s in "pm")
BACKEND = "compiled" if compiler_available() else "vm"

#: a pair never runs both fans: at the QP's solution one fan of every pair sits on its
#: lower bound 0 N exactly (both fans up by c changes only the regularisation, by
#: eps (c (f_kp + f_km) + c^2), which a small c < 0 lowers while both are above 0 N: for
#: every eps > 0); what is left is how exactly the QP meets an active bound row,
#: QP_TOL (1 + |b|) with |b| <= 40 N
PAIR_TOL = QP_TOL * (1.0 + 40.0)
#: net thrust of the six-fan run vs the signed thrust of the three-fan run: both meet the
#: same hard equalities to ||F||_inf <= tol = 1e-10; a velocity row's residual delta is an
#: input error of about delta m / h (m <= 20 kg, h = 0.01 s): 2e-7 N
NET_TOL = 1e-10 * 20.0 / 0.01


def _pairs(model, u):
    names = model.input_names
    return [(u[:, names.index(f"F_T{k}p")], u[:, names.index(f"F_T{k}m")]) for k in (1, 2, 3)]


@pytest.fixture(scope="module")
def six():
    scen = load_scenario(SIX).replace(backend=BACKEND)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no fallback to the VM
        res = scen.run()
    return scen, res


@pytest.fixture(scope="module")
def three():
    scen = load_scenario(THREE).replace(backend=BACKEND)
    return scen, scen.run()


# -- the model ----------------------------------------------------------------------------------
def test_six_fan_model_is_the_three_fan_model_with_split_pairs(rng):
    m6, m3 = load_builtin("acroboter_spatial_6fans"), load_builtin("acroboter_spatial")
    assert (m6.l, m6.l_g, m6.redundant) == (12, 9, True)
    assert (m3.l, m3.l_g, m3.redundant) == (9, 9, False)
    assert m6.input_names[6:] == FANS and m6.output_names == m3.output_names
    np.testing.assert_array_equal(m6.M, m3.M)
    for _ in range(3):
        q = rng.normal(size=m6.n)
        H6, H3 = m6.H(q), m3.H(q)
        np.testing.assert_array_equal(H6[:, :6], H3[:, :6])
        for k in range(3):  # F_Tkp = +F_Tk, F_Tkm = -F_Tk
            np.testing.assert_allclose(H6[:, 6 + 2 * k], H3[:, 6 + k], rtol=0, atol=1e-15)
            np.testing.assert_allclose(H6[:, 7 + 2 * k], -H3[:, 6 + k], rtol=0, atol=1e-15)
    chk = m6.structural_check(read_pose := m6.coordinate_vector(_reference_pose()))
    assert chk.regular and chk.servo_constraints == 9 and chk.matrix.shape == (15, 18)
    assert "redundant input set" in chk.message
    assert read_pose.shape == (17,)


def _reference_pose():
    from servoctc.model.library import read_builtin

    return read_builtin("acroboter_spatial_6fans").reference_pose


def test_more_servo_constraints_than_inputs_stays_an_error():
    from servoctc.elements import Coordinate, LinearDrive, Point, PointMass

    with pytest.raises(ModelError, match=r"at least as many inputs as servo-constraints"):
        sc.Model(
            coordinates=("x", "z"),
            points=(Point("P", ("x", "z")),),
            bodies=(PointMass("m", "P", 1.0),),
            actuators=(LinearDrive("x"),),
            outputs=(Coordinate("x"), Coordinate("z")),
        )


# -- what needs a square step refuses, by name ---------------------------------------------------
def test_newton_refuses_the_redundant_model():
    scen = load_scenario(SIX)
    with pytest.raises(ConfigError, match=r"12 inputs for 9 servo-constraints.*solver='bounded'"):
        sc.ServoConstraintCTC(scen.model, scen.KP, scen.KD, scen.h)


def test_square_only_analyses_refuse_the_redundant_model():
    from servoctc.analysis.stability import analyze
    from servoctc.analysis.tuning import tune
    from servoctc.analysis.zero_dynamics import zero_dynamics

    scen = load_scenario(SIX)
    with pytest.raises(ModelError, match=r"the stability analysis needs as many inputs as"):
        analyze(scen)
    with pytest.raises(ModelError, match=r"gain design \(tune\) needs as many inputs as"):
        tune(scen)
    with pytest.raises(ModelError, match=r"zero dynamics.*12 inputs for 9 servo-constraints"):
        zero_dynamics(scen.model, guess=scen.qd0)


def test_redundant_options_are_checked():
    scen = load_scenario(SIX)
    md = scen.model
    lay = sc.ServoConstraintCTC(md, scen.KP, scen.KD, scen.h, solver=Bounded()).solver
    assert lay.redundant == ("F_T1m", "F_T2m", "F_T3m")  # found from H(q)
    for bad, match in [
        (Bounded(epsilon=0.0), r"needs epsilon > 0 and every input weight > 0"),
        (Bounded(input_weights={"F_T1p": 0.0}), r"needs epsilon > 0 and every input weight"),
        (Bounded(redundant=("F_T1m",)), r"redundant must name 3 input\(s\)"),
        (Bounded(redundant=("F_T1m", "F_T2m", "F_X")), r"redundant names input 'F_X'"),
    ]:
        with pytest.raises(ConfigError, match=match):
            sc.ServoConstraintCTC(md, scen.KP, scen.KD, scen.h, solver=bad)
    with pytest.raises(ConfigError, match=r"expected distinct input names"):
        Bounded(redundant=("F_T1m", "F_T1m"))


# -- the run -------------------------------------------------------------------------------------
def test_six_fan_run_never_runs_both_fans_of_a_pair(six):
    scen, res = six
    assert res.success and res.t[-1] == pytest.approx(8.0)
    for p, m in _pairs(scen.model, res.u):
        assert np.max(np.minimum(p, m)) <= PAIR_TOL
        assert np.min(p) >= -PAIR_TOL and np.min(m) >= -PAIR_TOL
        assert np.max(p) <= 40.0 and np.max(m) <= 40.0
    cables = [scen.model.input_names.index(c) for c in ("F_1", "F_2", "F_3", "F_4")]
    assert res.u[:, cables].min() >= 5.0


def test_six_fan_net_thrust_is_the_three_fan_signed_thrust(six, three):
    """Same task, same hard servo-constraints, no fan bound active beyond 0 N on the idle
    fan: the same dynamics, so the same motion and the same net thrust."""
    (s6, r6), (s3, r3) = six, three
    n3 = s3.model.input_names
    for k, (p, m) in enumerate(_pairs(s6.model, r6.u), start=1):
        signed = r3.u[:, n3.index(f"F_T{k}")]
        assert np.max(np.abs((p - m) - signed)) <= NET_TOL
        # the active fan is the one pushing the signed way
        assert np.all(p[signed > 1e-6] > 0) and np.all(m[signed < -1e-6] > 0)
    for j, nm in enumerate(n3[:6]):  # drives and cables
        assert np.max(np.abs(r6.u[:, j] - r3.u[:, n3.index(nm)])) <= NET_TOL
    assert np.max(np.abs(r6.q - r3.q)) <= 1e-9
    assert np.max(np.abs(r6.phis - r3.phis)) <= 1e-9
    assert r6.counters["newton_iterations"] == r3.counters["newton_iterations"]


def test_six_fan_step_meets_the_kkt_conditions(six):
    """At t = 3 s (every fan pair working, one fan of each on 0 N) the returned z is a KKT
    point of the step's problem, min 1/2 eps ||W (u - u_ref)||^2 s.t. F(z) = 0 and the
    bounds: checked with the exact Jacobian of the non-square F, independently of the
    solver's null-space parametrisation; and SciPy's SLSQP on the same step finds the
    same inputs."""
    from scipy.optimize import minimize

    scen, res = six
    ctrl = scen.controller()
    md, solver = scen.model, ctrl.solver
    i = int(np.argmin(np.abs(res.t - 3.0))) - 1
    n, l = md.n, md.l
    pb = VMStepProblem(ctrl.spec).bind(
        res.qd[i], res.yd[i], res.q[i], res.qdot[i], scen.reference(res.t[i + 1])
    )
    z = np.concatenate([res.qd[i + 1], res.yd[i + 1], res.u[i], res.lam_d[i]])
    F, J = pb.residual_and_jacobian(z)
    assert J.shape == (z.size - 3, z.size)
    assert np.max(np.abs(F)) <= 1e-9
    plan = solver.plan(pb.layout)
    u = z[2 * n : 2 * n + l]
    lo = np.flatnonzero(np.abs(u - plan.lower) <= 1e-8)
    hi = np.flatnonzero(np.abs(u - plan.upper) <= 1e-8)
    at_zero = {md.input_names[k] for k in lo}
    for k in (1, 2, 3):  # exactly one fan of every pair idle
        assert len(at_zero & {f"F_T{k}p", f"F_T{k}m"}) == 1
    grad = np.zeros(z.size)  # the objective over eps
    grad[2 * n : 2 * n + l] = plan.W2 * (u - plan.u_ref)
    E = np.eye(z.size)
    A = np.hstack([J.T, -E[:, 2 * n + lo], E[:, 2 * n + hi]])
    mult, *_ = np.linalg.lstsq(A, -grad, rcond=None)
    assert np.linalg.norm(A @ mult + grad) <= 1e-8 * np.linalg.norm(grad)
    mu = mult[J.shape[0] :]
    assert np.all(mu >= -1e-9)  # the bounds push the right way
    # an independent solve of the same step from its warm start
    z0 = np.concatenate([res.qd[i], res.yd[i], res.u[i - 1], res.lam_d[i - 1]])
    bounds = [(None, None)] * z.size
    for k in range(l):
        lo_k, hi_k = plan.lower[k], plan.upper[k]
        bounds[2 * n + k] = (
            None if not np.isfinite(lo_k) else lo_k,
            None if not np.isfinite(hi_k) else hi_k,
        )
    W2 = plan.W2

    def f(x):
        du = x[2 * n : 2 * n + l] - plan.u_ref
        g = np.zeros_like(x)
        g[2 * n : 2 * n + l] = W2 * du
        return 0.5 * float(du @ (W2 * du)), g

    sol = minimize(
        f,
        z0,
        jac=True,
        method="SLSQP",
        bounds=bounds,
        constraints=[
            {
                "type": "eq",
                "fun": lambda x: pb.residual(x).copy(),
                "jac": lambda x: pb.residual_and_jacobian(x)[1].copy(),
            }
        ],
        options={"ftol": 1e-14, "maxiter": 200},
    )
    assert sol.success, sol.message
    assert np.max(np.abs(sol.x[2 * n : 2 * n + l] - u)) <= 1e-6


def test_six_fan_distribution_does_not_depend_on_the_parametrisation_or_eps():
    """The redundant inputs only parametrise the null space, and eps only scales the one
    term that sees it: other choices give the same inputs (t in [0, 3] s, VM)."""
    base = load_scenario(SIX, ["t_final=3.0"]).replace(backend="vm")
    ref = base.run()
    for over in (
        ["bounded.redundant=['F_T1p', 'F_T2p', 'F_T3p']"],
        ["bounded.redundant=['F_T1p', 'F_T2m', 'F_T3p']"],
        ["bounded.epsilon=1e-6"],
    ):
        r = load_scenario(SIX, ["t_final=3.0", *over]).replace(backend="vm").run()
        assert np.max(np.abs(r.u - ref.u)) <= 1e-8, over
        assert np.max(np.abs(r.q - ref.q)) <= 1e-12, over


@requires_compiler
def test_six_fan_vm_and_compiled_agree(six):
    scen, res = six
    vm = scen.replace(backend="vm").run()
    assert np.max(np.abs(vm.u - res.u)) <= 1e-8
    assert np.max(np.abs(vm.q - res.q)) <= 1e-12
    assert vm.counters == res.counters
    assert res.counters["active_set_changes"] > 0


@pytest.mark.slow
@requires_compiler
def test_six_fans_on_the_fast_task_with_a_soft_constraint_are_the_three_fan_run():
    """spatial_fast_bounded (z_SU soft and released, cables on T_min) on the six-fan robot
    with fans 0..200 N (the fast task needs 107 N from one pair): the QP carries soft
    residuals and null-space coordinates together; the motion and the net thrust are the
    three-fan run's, in both backends."""
    over = ["model.name=acroboter_spatial_6fans"]
    over += [f"input_limits.lower.{f}=0.0" for f in FANS]
    over += [f"input_limits.upper.{f}=200.0" for f in FANS]
    s6 = load_scenario(FAST, over)
    r6, r6v = s6.run(), s6.replace(backend="vm").run()
    s3 = load_scenario(FAST)
    r3 = s3.run()
    assert r6.info.bounded["released"]["z_SU"]["steps"] > 0
    n3 = s3.model.input_names
    for k, (p, m) in enumerate(_pairs(s6.model, r6.u), start=1):
        assert np.max(np.minimum(p, m)) <= PAIR_TOL
        assert np.max(np.abs((p - m) - r3.u[:, n3.index(f"F_T{k}")])) <= NET_TOL
    assert np.max(np.abs(r6.q - r3.q)) <= 1e-9
    assert np.max(np.abs(r6v.u - r6.u)) <= 1e-8 and np.max(np.abs(r6v.q - r6.q)) <= 1e-12
    assert r6v.counters == r6.counters


@pytest.mark.parametrize("backend", ["vm", pytest.param("compiled", marks=requires_compiler)])
def test_fans_too_weak_give_a_clear_error(backend):
    """Fans of at most 1 N cannot turn the plate through the yaw step (the signed fan
    needs up to 14 N): the first step that needs more names the step, the bound and a
    servo-constraint it breaks."""
    over = [f"input_limits.upper.{f}=1.0" for f in FANS] + ["t_final=2.5"]
    scen = load_scenario(SIX, over).replace(backend=backend)
    with pytest.raises(ConvergenceError) as info:
        scen.run()
    msg = str(info.value)
    assert "t = 2.08 s" in msg and "F_T3p <= 1 N" in msg and "hard servo-constraint" in msg
    assert "widen the bound or make" in msg


@requires_compiler
def test_batch_of_six_fan_cases_is_the_single_runs(six):
    """The redundant step runs in the batch's one C call too (p has 9 columns, u 12)."""
    scen, res = six
    heavier = load_scenario(SIX, ["model.parameters.m_su=9.8"])
    a, b = sc.simulate_batch([scen, heavier])
    assert np.max(np.abs(a.u - res.u)) == 0.0 and a.counters == res.counters
    assert b.success and np.max(np.abs(b.u - res.u)) > 1.0  # a heavier plate: other inputs
    for p, m in _pairs(scen.model, b.u):
        assert np.max(np.minimum(p, m)) <= PAIR_TOL


@requires_compiler
def test_qp_change_cap_is_per_qp_in_both_backends():
    """``max_qp_changes`` caps each QP's active-set changes (three per QP here: the idle
    fans' lower bounds), not the step's total over its iterations: the compiled runtime
    counted the total and stopped steps that the VM solved."""
    import dataclasses

    base = load_scenario(SIX, ["t_final=3.0"])
    runs = {}
    for be in ("vm", "compiled"):
        solver = dataclasses.replace(base.solver, max_qp_changes=3)
        runs[be] = base.replace(backend=be, solver=solver).run()
        assert runs[be].success and runs[be].newton_iters.max() == 3
    assert runs["vm"].counters == runs["compiled"].counters
    assert np.max(np.abs(runs["vm"].u - runs["compiled"].u)) <= 1e-8
    for be in ("vm", "compiled"):
        solver = dataclasses.replace(base.solver, max_qp_changes=2)
        with pytest.raises(ConvergenceError, match=r"t = 2\.01 s after 0 iterations"):
            base.replace(backend=be, solver=solver).run()


def test_six_fans_on_the_mujoco_plant():
    """Nothing in the MJCF export needs a square task: the twelve inputs are twelve MuJoCo
    actuators (the fans site motors), and the controller's pair rule holds on that plant."""
    pytest.importorskip("mujoco")
    scen = load_scenario(SIX, ["plant.kind=mujoco", "t_final=3.0"])
    res = scen.run()
    assert res.success and res.u.shape[1] == 12
    from servoctc.plants import MujocoPlant

    assert isinstance(scen.plant(), MujocoPlant)
    worked = 0
    for p, m in _pairs(scen.model, res.u):
        assert np.max(np.minimum(p, m)) <= PAIR_TOL
        worked += int(np.max(p + m) > 1.0)
    assert worked == 3


@pytest.mark.slow
@requires_compiler
def test_standalone_c_six_fan_step_is_pythons(tmp_path):
    """write_standalone on the redundant robot: the C project's sizes (SV_LG = 9 of
    SV_L = 12) and the inputs that parametrise the redundant directions come with it;
    its test program repeats steps of Python's bounded solver, fans at 0 N included,
    u to 1e-9 N with the same iterations."""
    import re
    import shutil
    import subprocess

    from servoctc.backends.compiled import write_standalone

    case = load_scenario(SIX, ["t_final=3.0"])
    ctrl, records = recorded_steps(case, [1, 150, 201, 250, 299])
    paths = write_standalone(ctrl, tmp_path, record=records)
    assert "#define SV_LG 9" in paths["servoctc_model.h"].read_text()
    params = paths["servoctc_params.c"].read_text()
    assert "P->nfree = 3;" in params and "P->free = sv_free;" in params
    make = shutil.which("make")
    if make is None:
        pytest.skip("no make on this machine")
    p = subprocess.run([make, "-s", "test"], cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    pat = r"status (\d+) iterations (\d+) .*max\|u - u_python\| (\S+) \(python: (\d+)\)"
    lines = re.findall(pat, p.stdout)
    assert len(lines) == len(records)
    assert all(st == "0" and float(err) <= 1e-9 and i == ip for st, i, err, ip in lines), p.stdout
