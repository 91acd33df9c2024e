"""The bounded, prioritised step solver (issue 13): the inner QP against an enumeration of
its KKT systems, the reduction to Newton, the paper's task with cables that cannot push
(KKT conditions checked on the step's nonlinear problem), infeasible bounds, scenario
files and the reporting of active bounds and released soft servo-constraints."""

from __future__ import annotations

import itertools
import warnings
from pathlib import Path

import numpy as np
import pytest

import servoctc as sc
from servoctc import ConfigError, ConvergenceError
from servoctc.backends.compiled import compiler_available
from servoctc.backends.vm import VMStepProblem
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.scenario.files import load_scenario
from servoctc.solvers import Bounded, Status, dual_active_set

from .helpers import recorded_steps

requires_compiler = pytest.mark.skipif(not compiler_available(), reason="no C compiler")
ROOT = Path(__file__).resolve().parents[1]
PAPER_BOUNDED = ROOT / "scenarios" / "paper_bounded.toml"

SOFT = {"z_SU": {"level": 1, "weight": 1.0}, "h_CC": {"level": 2}, "dz_SU": {"level": 2}}
CABLES_5N = {"F_1": 5.0, "F_2": 5.0, "F_3": 5.0}


# -- the inner QP ----------------------------------------------------------------------------
def _qp_by_enumeration(Q, c, N, b):
    """The solution of min 1/2 e'Qe + c'e s.t. N'e <= b as the one active set whose
    equality-constrained KKT solution is primal and dual feasible (independent of the
    active-set iteration)."""
    k, r = N.shape
    for size in range(0, k + 1):
        for act in itertools.combinations(range(r), size):
            A = N[:, list(act)]
            K = np.block([[Q, A], [A.T, np.zeros((size, size))]])
            try:
                sol = np.linalg.solve(K, np.concatenate([-c, b[list(act)]]))
            except np.linalg.LinAlgError:
                continue
            e, mu = sol[:k], sol[k:]
            if np.all(N.T @ e - b <= 1e-9) and np.all(mu >= -1e-9):
                return e
    return None


@pytest.mark.parametrize("seed", range(12))
def test_dual_active_set_matches_enumeration(seed):
    rng = np.random.default_rng(seed)
    k, r = int(rng.integers(1, 4)), int(rng.integers(1, 7))
    M = rng.normal(size=(k, k))
    Q = M @ M.T + 0.1 * np.eye(k)
    c = rng.normal(size=k) * 3
    N = rng.normal(size=(k, r))
    b = rng.normal(size=r)  # some rows violated at the unconstrained minimum
    ref = _qp_by_enumeration(Q, c, N, b)
    got = dual_active_set(Q, c, N, b)
    if ref is None:
        assert got.status == "infeasible"
    else:
        assert got.status == "ok"
        np.testing.assert_allclose(got.e, ref, atol=1e-9)


def test_dual_active_set_detects_infeasible_rows():
    # e <= -1 and e >= 1
    r = dual_active_set(np.eye(1), np.zeros(1), np.array([[1.0, -1.0]]), np.array([-1.0, -1.0]))
    assert r.status == "infeasible"


# -- options ---------------------------------------------------------------------------------
def test_bounded_options_are_checked():
    with pytest.raises(ConfigError, match=r"bounds of input 'F_1' are infeasible"):
        Bounded(lower={"F_1": 10.0}, upper={"F_1": 5.0})
    with pytest.raises(ConfigError, match="level must be an integer"):
        Bounded(priorities={"h_CC": {"level": 0}})
    with pytest.raises(ConfigError, match=r"expected 'hard'"):
        Bounded(priorities={"h_CC": "soft"})
    case = paper_scenario(t_final=0.1)
    with pytest.raises(ConfigError, match=r"output 'nope'"):
        sc.ServoConstraintCTC(
            case.model, case.KP, case.KD, case.h, solver=Bounded(priorities={"nope": "hard"})
        )
    b = Bounded(priorities=SOFT, lower=CABLES_5N)
    assert hash(b) == hash(Bounded(priorities=dict(SOFT), lower=dict(CABLES_5N)))
    assert b.to_dict()["priorities"]["h_CC"] == {"level": 2, "weight": 1.0}
    assert b.soft_outputs == ("z_SU", "h_CC", "dz_SU")


# -- reduction to the paper's Newton solution --------------------------------------------------
def _run(case, solver, backend):
    ctrl = sc.ServoConstraintCTC(
        case.model, case.KP, case.KD, case.h, solver=solver, backend=backend
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the compiled backend runs Bounded natively
        return sc.simulate(
            case.model,
            ctrl,
            case.plant(),
            case.reference,
            t_final=case.t_final,
            q0=case.q0,
            qd0=case.qd0,
        )


@pytest.mark.parametrize("backend", ["vm", pytest.param("compiled", marks=requires_compiler)])
def test_all_hard_and_no_bound_active_is_newton(backend):
    """Every servo-constraint hard, as many as inputs, the cable bounds never reached:
    the bounded solver gives the paper's Newton solution (whole paper run)."""
    case = paper_scenario()
    newton = case.run()
    loose = {"F_1": -1e4, "F_2": -1e4, "F_3": -1e4}
    res = _run(case, Bounded(lower=loose, upper={"F_T": 1e4}), backend)
    for a, b in (
        (res.q, newton.q),
        (res.qd, newton.qd),
        (res.yd, newton.yd),
        (res.lam_d, newton.lam_d),
    ):
        assert np.max(np.abs(a - b)) <= 1e-9
    assert np.max(np.abs(res.u - newton.u)) <= 1e-9 * np.max(np.abs(newton.u))
    assert res.counters["active_set_changes"] == 0
    assert not res.info.bounded["active"] and not res.info.bounded["released"]


def test_soft_constraints_met_without_bounds_are_newton():
    """Soft servo-constraints with nothing to stop them: met, and the run is Newton's."""
    case = paper_scenario(t_final=2.0)
    newton = case.run()
    res = _run(case, Bounded(priorities=SOFT), "vm")
    assert np.max(np.abs(res.q - newton.q)) <= 1e-9
    assert np.max(np.abs(res.soft_error)) <= 1e-9
    assert not res.info.bounded["released"]


# -- the paper's task with cables that cannot push --------------------------------------------
@pytest.fixture(scope="module")
def paper_bounded():
    scen = load_scenario(PAPER_BOUNDED)
    return scen, scen.run()


def test_paper_bounded_keeps_every_cable_at_5N(paper_bounded):
    scen, res = paper_bounded
    assert res.success
    md = scen.model
    cables = [md.input_names.index(c) for c in ("F_1", "F_2", "F_3")]
    assert np.min(res.u[:, cables]) >= 5.0 - 1e-6
    # the unbounded run makes F_1 push (-106 N, the number)
    assert paper_scenario().run().u[:, md.input_names.index("F_1")].min() < -100
    rec = res.info.bounded
    assert set(rec["active"]) == {"F_2", "F_3"}
    for out in ("z_SU", "h_CC", "dz_SU"):
        ((a, b),) = rec["released"][out]["intervals"]
        assert 4.0 <= a and b <= 4.1  # the ramps' corner at t = 4 s only
    assert res.counters["active_set_changes"] > 0
    # the hard servo-constraints hold at every step
    g = np.array([md.g(q) for q in res.qd]) - scen.reference(res.t)
    for out in ("x_CU", "x_SU"):
        assert np.max(np.abs(g[:, md.output_names.index(out)])) <= 1e-9
    cols = res.columns()
    assert {"active_F_2", "soft_z_SU"} <= set(cols) and "bounded" in res.summary()


@requires_compiler
def test_paper_bounded_vm_and_compiled_agree(paper_bounded):
    scen, res = paper_bounded
    vm = scen.replace(backend="vm").run()
    assert np.max(np.abs(vm.u - res.u)) <= 1e-7
    assert np.max(np.abs(vm.q - res.q)) <= 1e-10
    assert vm.counters == res.counters


def test_paper_bounded_step_meets_the_kkt_conditions(paper_bounded):
    """At a step with a bound active and the soft servo-constraints released, the returned
    z is a KKT point of the step's nonlinear problem (checked with the exact Jacobian,
    independently of the solver's condensed QP)."""
    scen, res = paper_bounded
    ctrl = scen.controller()
    md, solver = scen.model, ctrl.solver
    rec = res.info.bounded
    i = int(np.argmin(np.abs(res.t - rec["released"]["z_SU"]["t_max"]))) - 1
    n, l = md.n, md.l
    pb = VMStepProblem(ctrl.spec).bind(
        res.qd[i], res.yd[i], res.q[i], res.qdot[i], scen.reference(res.t[i + 1])
    )
    z = np.concatenate([res.qd[i + 1], res.yd[i + 1], res.u[i], res.lam_d[i]])
    F, J = pb.residual_and_jacobian(z)
    plan = solver.plan(pb.layout)
    soft_rows = 2 * n + plan.soft
    eq = np.setdiff1d(np.arange(z.size), soft_rows)
    assert np.max(np.abs(F[eq])) <= 1e-9
    u = z[2 * n : 2 * n + l]
    active = np.flatnonzero(np.abs(u - plan.lower) <= 1e-8 * (1 + np.abs(plan.lower)))
    assert active.size >= 1 and np.max(np.abs(F[soft_rows])) > 1e-6
    grad = J[soft_rows].T @ (solver.omega(plan) * F[soft_rows])
    grad[2 * n : 2 * n + l] += solver.epsilon * plan.W2 * (u - plan.u_ref)
    A = np.hstack([J[eq].T, -np.eye(z.size)[:, 2 * n + active]])
    mult, *_ = np.linalg.lstsq(A, -grad, rcond=None)
    assert np.linalg.norm(A @ mult + grad) <= 1e-8 * np.linalg.norm(grad)
    assert np.all(mult[eq.size :] >= 0)  # the bound pushes the right way


# -- infeasible bounds ------------------------------------------------------------------------
@pytest.mark.parametrize("backend", ["vm", pytest.param("compiled", marks=requires_compiler)])
def test_infeasible_hard_set_names_step_bound_and_constraint(backend):
    scen = load_scenario(PAPER_BOUNDED, ["servo_constraints.z_SU=hard", "t_final=4.1"]).replace(
        backend=backend
    )
    with pytest.raises(ConvergenceError) as info:
        scen.run()
    msg = str(info.value)
    assert "t = 4.01 s" in msg and "F_2 >= 5 N" in msg and "'z_SU'" in msg
    assert info.value.result is not None and info.value.result.t[-1] == pytest.approx(
        3.99
    )  # rows with a solved step


def test_infeasible_bounds_fail_the_first_step():
    """A maximum tension below what must hold the swinging unit (9.3 kg on two cables)."""
    case = paper_scenario(t_final=0.1)
    solver = Bounded(upper={"F_2": 20.0, "F_3": 20.0})
    with pytest.raises(ConvergenceError, match=r"t = 0.01 s.*F_\d <= 20 N") as info:
        _run(case, solver, "vm")
    assert Status.INFEASIBLE.message in str(info.value)


# -- scenario files -----------------------------------------------------------------------------
def test_scenario_file_priorities_are_checked():
    from servoctc.scenario.files import ScenarioFileError

    with pytest.raises(ScenarioFileError, match=r"servo_constraints.nope"):
        load_scenario(PAPER_BOUNDED, ["servo_constraints.nope=hard"])
    with pytest.raises(ScenarioFileError, match=r"solver = \"bounded\""):
        load_scenario(PAPER_BOUNDED, ["solver=newton"])
    with pytest.raises(ScenarioFileError, match="exact Jacobian"):
        load_scenario(PAPER_BOUNDED, ["newton.jacobian=finite-difference"])
    with pytest.raises(ScenarioFileError, match="infeasible"):
        load_scenario(PAPER_BOUNDED, ["input_limits.upper={F_1 = 1.0}"])
    scen = load_scenario(PAPER_BOUNDED)
    assert isinstance(scen.solver, Bounded) and scen.solver.h == scen.h
    assert scen.to_dict()["solver"]["priorities"]["z_SU"] == {"level": 1, "weight": 1.0}


# -- reporting: files, figures, the ideal plan -------------------------------------------------
def test_bounded_record_survives_the_result_files(paper_bounded, tmp_path):
    from servoctc.output.io import load_run, write_run

    _, res = paper_bounded
    write_run(res, tmp_path, figure=False)
    back = load_run(tmp_path)
    np.testing.assert_array_equal(back.bound_active, res.bound_active)
    np.testing.assert_array_equal(back.soft_error, res.soft_error)
    assert back.info.bounded["released"] == res.info.bounded["released"]
    ds = res.to_xarray()
    assert list(ds["bound_active"].coords["bounded_input"].values) == ["F_1", "F_2", "F_3"]
    # rows at a bound are exactly the rows whose input equals it
    j = res.inputs.index("F_2")
    at = np.abs(res.u[:, j] - 5.0) <= 1e-8 * 6
    np.testing.assert_array_equal(res.bound_active[:, 1] == -1, at)


def test_figures_shade_active_bounds_and_released_constraints(paper_bounded):
    from matplotlib.figure import Figure

    from servoctc.output.plotting import shade_bounded_intervals

    _, res = paper_bounded
    ax = Figure().subplots()
    # F_2 twice, F_3 once; z_SU, h_CC, dz_SU once each
    assert shade_bounded_intervals(res, inputs=ax, errors=(ax,)) == 6
    assert shade_bounded_intervals(paper_scenario(t_final=0.1).run(), inputs=ax) == 0


def test_check_reports_the_ideal_plan_of_a_bounded_scenario():
    from servoctc.analysis.feasibility import feasibility

    rep = feasibility(load_scenario(PAPER_BOUNDED))
    assert rep["feasible"] and min(rep["min_cable_tension"].values()) >= 5.0 - 1e-6
    rec = rep["bounded"]
    assert set(rec["active"]) == {"F_2", "F_3"}
    ((a, b),) = rec["released"]["z_SU"]["intervals"]
    assert 4.0 <= a and b <= 4.1


def test_levels_decide_which_soft_constraint_gives_way():
    """Strongly weighted levels: the level-1 servo-constraint is missed by far less than
    when the same constraint is at level 2."""
    case = paper_scenario(t_final=4.2)
    worst = {}
    for first, second in (("z_SU", "dz_SU"), ("dz_SU", "z_SU")):
        pr = {first: {"level": 1}, second: {"level": 2}, "h_CC": {"level": 2}}
        res = _run(case, Bounded(priorities=pr, lower=CABLES_5N), "vm")
        rel = res.info.bounded["released"]
        worst[first] = (rel[first]["max_abs"], rel[second]["max_abs"])
    z_first, dz_first = worst["z_SU"], worst["dz_SU"]
    # z_SU cannot be met at t = 4.01 s (>= 1.15 mm, see the infeasibility test); dz_SU can
    assert 1.5 * z_first[0] < dz_first[1]  # z_SU missed less at level 1 than at level 2
    assert 1.5 * dz_first[0] < z_first[1]  # and dz_SU likewise


@requires_compiler
@pytest.mark.slow
@pytest.mark.parametrize("hard", [False, True])
def test_standalone_c_bounded_step_is_pythons(tmp_path, hard):
    """write_standalone with a Bounded solver: the C project builds with its Makefile and
    its test program repeats steps of Python's bounded solver: u to 1e-9, with cable
    bounds active (paper_bounded at t = 4.00-4.06 s, soft rows released) and with every
    servo-constraint hard (the bounds checked at the root, none binding)."""
    import re
    import shutil
    import subprocess

    from servoctc.backends.compiled import write_standalone

    if hard:  # every servo-constraint hard, the cables' 5 N bounds (feasible before 4 s)
        case = paper_scenario(t_final=3.5).replace(solver=Bounded(lower=CABLES_5N))
        rows = [1, 100, 250, 349]
    else:
        case = load_scenario(PAPER_BOUNDED)
        rows = [200, 400, 401, 402, 404, 406]
    ctrl, records = recorded_steps(case, rows)
    u = np.array([r[4].u for r in records])
    if not hard:  # bounds active in the recorded steps: some cable at 5 N
        assert np.any(np.abs(u - 5.0) < 1e-9)
    paths = write_standalone(ctrl, tmp_path, record=records)
    assert "P->method = SV_METHOD_BOUNDED;" in paths["servoctc_params.c"].read_text()
    make = shutil.which("make")
    if make is None:
        pytest.skip("no make on this machine")
    p = subprocess.run([make, "-s", "test"], cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    pat = r"status (\d+) iterations (\d+) .*max\|u - u_python\| (\S+) \(python: (\d+)\)"
    lines = re.findall(pat, p.stdout)
    assert len(lines) == len(rows)
    assert all(st == "0" and float(err) <= 1e-9 and i == ip for st, i, err, ip in lines), p.stdout


def test_standalone_c_refuses_another_solver(tmp_path):
    from servoctc.backends.compiled import write_standalone
    from servoctc.solvers import StepSolver

    class Other(StepSolver):  # a step solver written outside servoctc (no c_method)
        def solve(self, problem, z0):  # pragma: no cover - never called
            raise AssertionError

        def to_dict(self):
            return {"type": "Other"}

    case = paper_scenario(t_final=0.1)
    ctrl = sc.ServoConstraintCTC(case.model, case.KP, case.KD, case.h, solver=Other(), backend="vm")
    with pytest.raises(ConfigError, match="Newton and the Bounded step solvers"):
        write_standalone(ctrl, tmp_path)


@requires_compiler
def test_batch_of_bounded_cases_is_the_single_runs(paper_bounded):
    scen, res = paper_bounded
    heavier = load_scenario(PAPER_BOUNDED, ["model.parameters.m_su=9.5"])
    a, b = sc.simulate_batch([scen, heavier])
    assert np.max(np.abs(a.u - res.u)) == 0.0 and a.counters == res.counters
    assert b.success and np.min(b.u[:, 1:4]) >= 5.0 - 1e-6
    assert b.info.bounded["released"]


# -- the spatial task, fast, with cables that cannot push (issue 13, check 3) ----------------
SPATIAL_FAST = ROOT / "scenarios" / "spatial_fast_bounded.toml"
SPATIAL_CABLES = ("F_1", "F_2", "F_3", "F_4")


@pytest.fixture(scope="module")
def spatial_fast():
    scen = load_scenario(SPATIAL_FAST)
    unbounded = sc.Newton(tol=scen.solver.tol, max_iter=scen.solver.max_iter)  # [newton]'s
    return scen, scen.run(), scen.replace(solver=unbounded).run()


def _servo_errors(scen, res):
    """|g(q) - p(t)| of the measured motion, per step and output (m or rad)."""
    return np.abs(np.array([scen.model.g(q) for q in res.q]) - scen.reference(res.t))


@pytest.mark.slow
def test_spatial_fast_bounded_keeps_every_cable_at_5N(spatial_fast):
    scen, res, unb = spatial_fast
    md = scen.model
    cables = [md.input_names.index(c) for c in SPATIAL_CABLES]
    # the unbounded (Newton) controller makes cables push on this task: F_2 -9.1 N and
    # F_3 -0.7 N at t = 2.39 s, F_1 0.8 N and F_4 9.7 N there
    assert unb.success and "bounded" not in unb.summary()
    lo = unb.u[:, cables].min(axis=0)
    assert lo[1] < -9.0 and lo[2] < 0.0 and lo[0] < 5.0
    assert unb.t[np.argmin(unb.u[:, cables[1]])] == pytest.approx(2.39)
    # the bounded controller completes the run and keeps every cable >= T_min
    assert res.success and res.t[-1] == pytest.approx(8.0)
    assert np.min(res.u[:, cables]) >= 5.0 - 1e-6
    rec = res.info.bounded
    assert set(rec["active"]) == {"F_2", "F_3", "F_4"}
    for iv in (iv for c in rec["active"].values() for iv in c["lower"]["intervals"]):
        assert 2.3 <= iv[0] and iv[1] <= 2.62  # the deceleration of O's move only
    ((a, b),) = rec["released"]["z_SU"]["intervals"]
    assert 2.3 <= a and b <= 2.65
    assert 0.030 <= rec["released"]["z_SU"]["max_abs"] <= 0.038  # 34 mm at 2.52 s
    # the hard servo-constraints hold at every step of the desired motion
    g = np.array([md.g(q) for q in res.qd]) - scen.reference(res.t)
    hard = [j for j, o in enumerate(md.output_names) if o != "z_SU"]
    assert np.max(np.abs(g[:, hard])) <= 1e-9
    # iterations: about Newton's (1580 against 1560), at most 4 a step
    assert res.counters["newton_iterations"] <= 1.05 * unb.counters["newton_iterations"]
    assert np.max(res.newton_iters) <= 5 and res.counters["active_set_changes"] > 0


@pytest.mark.slow
def test_spatial_fast_bounded_servo_errors_per_phase(spatial_fast):
    """The measured motion's servo errors against the unbounded run: unchanged at rest,
    z_SU gives way during O's deceleration (up to 41 mm), the hold recovers."""
    scen, res, unb = spatial_fast
    eb, eu = _servo_errors(scen, res), _servo_errors(scen, unb)
    out = scen.model.output_names
    phase = {p: (res.t > p[0] + 1e-9) & (res.t <= p[1] + 1e-9) for p in ((0, 2), (2, 4), (4, 8))}
    assert np.max(np.abs(eb[phase[0, 2]] - eu[phase[0, 2]])) <= 1e-12  # no bound before 2.32 s
    z = out.index("z_SU")
    assert 0.035 <= np.max(eb[phase[2, 4], z]) <= 0.045  # unbounded: 6.8 mm
    assert np.max(eu[phase[2, 4], z]) <= 0.008
    # the plate tilts less (the cables do not snap back); the other outputs within 30 %
    for o in ("tilt_x", "tilt_y"):
        assert np.max(eb[phase[2, 4], out.index(o)]) <= 0.6 * np.max(eu[phase[2, 4], out.index(o)])
    others = [out.index(o) for o in out if o not in ("z_SU", "tilt_x", "tilt_y")]
    assert np.all(eb[phase[2, 4]][:, others].max(0) <= 1.3 * eu[phase[2, 4]][:, others].max(0))
    # the hold: within 10 % of (or below) the unbounded errors, and settled to 0.2 mm
    assert np.all(eb[phase[4, 8]].max(0) <= 1.1 * eu[phase[4, 8]].max(0) + 1e-6)
    assert np.max(eb[-1]) <= 2e-4


@requires_compiler
@pytest.mark.slow
def test_spatial_fast_bounded_vm_and_compiled_agree(spatial_fast):
    scen, res, _ = spatial_fast
    vm = scen.replace(backend="vm").run()
    assert np.max(np.abs(vm.u - res.u)) <= 1e-8
    assert np.max(np.abs(vm.q - res.q)) <= 1e-12
    assert vm.counters == res.counters
