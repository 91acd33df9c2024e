"""``servoctc plan``: the fastest feasible rest-to-rest move.

* a single mass moved a distance d under a force limit F: the bang-bang time 2 sqrt(d m / F),
  exactly for an even number of steps of Backward Euler and with the discretisation error
  N / sqrt(N^2 - 1) for an odd number (derived in the test), converging as N grows;
* the paper's robot with T_min = 5 N (scenarios/paper_bounded.toml): every limit holds at
  every step of the plan, the rows satisfy eq. (8) and rest at both ends, the plan is not
  slower than the bisected smoothstep, and its closed loop keeps every cable >= T_min - 0.5 N;
* the command line: the folder, `servoctc run DIR/scenario.toml`, one-line errors.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from servoctc._core.errors import ConfigError, ConvergenceError
from servoctc.cli import main
from servoctc.inversion import horizon_block, invert
from servoctc.planning import PlanOptions, move_task, plan, planned_spec, smoothstep_time
from servoctc.planning.task import smoothstep_inverse
from servoctc.scenario.files import (
    LoadedSpec,
    build_scenario,
    load_scenario,
    scenario_to_toml,
    validate_spec,
)

ROOT = Path(__file__).resolve().parents[1]
PAPER_BOUNDED = ROOT / "scenarios" / "paper_bounded.toml"

MASS_MODEL = """
[model]
name = "mass"
coordinates = ["x"]
[parameters]
m = 2.0
[gravity]
g = 0.0
[points]
P = ["x", 0.0]
[point_masses.body]
point = "P"
mass = "m"
[actuators.F]
type = "linear_drive"
coordinate = "x"
[outputs.y]
type = "linear"
terms = { x = 1.0 }
[reference_pose]
x = 0.0
"""

MASS_SCENARIO = """
name = "mass"
h = 0.01
t_final = 3.0
[model]
file = "mass.toml"
[gains]
KP = 10.0
KD = 10.0
[trajectory]
y = { kind = "quintic", t1 = 0.5, t2 = 2.5, start = 0.0, rise = 0.5 }
[initial_state]
q0 = [0.0]
[input_limits]
max_abs = { F = 4.0 }
"""

M, D, F = 2.0, 0.5, 4.0  # kg, m, N
#: the transcription alone: no reserve, no closed-loop check
RAW = {"reserve": 0.0, "check": False}
T_BANG = 2 * math.sqrt(D * M / F)  # 1 s


@pytest.fixture(scope="module")
def mass_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("mass")
    (d / "mass.toml").write_text(MASS_MODEL)
    (d / "scenario.toml").write_text(MASS_SCENARIO)
    return d / "scenario.toml"


@pytest.fixture(scope="module")
def mass(mass_file):
    return load_scenario(mass_file).replace(backend="vm")


def _bang_bang_time(N: int) -> float:
    """The minimum time of N Backward-Euler steps, rest to rest over D with |u| <= F.

    With y_i = y_{i-1} + h u_i / M, q_i = q_{i-1} + h y_i and y_N = 0 (sum u_i = 0), the
    distance is q_N = (h^2 / M) sum_j (N - j + 1) u_j. Its largest value under |u_j| <= F
    is F N^2 / 4 for an even N (u = +F then -F) and F (N^2 - 1) / 4 for an odd N (the
    middle step at 0), so h = sqrt(4 D M / (F (N^2 - [N odd]))) and T = N h."""
    return N * math.sqrt(4 * D * M / (F * (N**2 - (N % 2))))


def test_the_scaled_smoothstep_of_a_mass_is_its_quintic_at_the_force_limit(mass):
    """The quintic's peak acceleration is (10 / sqrt(3)) D / T^2; at F / M it is the
    smoothstep that first meets the limit (Backward Euler at h = 10 ms: within 0.1 %)."""
    task = move_task(mass)
    assert task.start.tolist() == [0.0] and task.end.tolist() == [0.5]
    assert (task.t_start, task.t_end) == pytest.approx((0.5, 2.5))
    fit = smoothstep_time(mass, task, rtol=1e-5)
    analytic = math.sqrt(10 / math.sqrt(3) * D * M / F)
    assert fit.move_time_s == pytest.approx(analytic, rel=1e-3)
    assert fit.binding["input"] == "F" and abs(fit.binding["value"]) == pytest.approx(F, rel=1e-4)
    assert fit.infeasible_s < fit.move_time_s <= fit.infeasible_s * (1 + 1e-5)


@pytest.mark.parametrize("N", [4, 10, 20, 5, 11, 21, 41])
def test_a_mass_under_a_force_limit_moves_bang_bang_in_2_sqrt_dm_over_f(mass, N):
    opts = PlanOptions(steps=N, smoothness=0.0, polish=False, tol=1e-10, **RAW)
    r = plan(mass, opts)
    assert r.move_time_s == pytest.approx(_bang_bang_time(N), rel=1e-7)
    # the discretisation error: 0 for an even N, about 1 / (2 N^2) for an odd N
    err = r.move_time_s / T_BANG - 1
    assert err == pytest.approx(0.0 if N % 2 == 0 else 1 / math.sqrt(1 - 1 / N**2) - 1, abs=1e-7)
    u = r.u[1:, 0]
    k = N // 2
    assert np.allclose(u[:k], F, atol=1e-5) and np.allclose(u[N - k :], -F, atol=1e-5)
    assert r.active_limits()["F"]["upper"]["intervals"][0][0] == 0.0
    assert r.q[-1, 0] == pytest.approx(D, abs=1e-9) and abs(r.qdot[-1, 0]) < 1e-9


def test_the_odd_step_error_converges_at_second_order(mass):
    errs = []
    for N in (5, 11, 23):
        r = plan(mass, PlanOptions(steps=N, smoothness=0.0, polish=False, tol=1e-10, **RAW))
        errs.append(r.move_time_s - T_BANG)
    rates = [math.log(errs[k] / errs[k + 1]) / math.log((2 * k + 11) / (2 * k + 5)) for k in (0,)]
    assert errs[0] > errs[1] > errs[2] > 0
    order = math.log(errs[1] / errs[2]) / math.log(23 / 11)
    assert order == pytest.approx(2.0, abs=0.05) and rates[0] == pytest.approx(2.0, abs=0.1)


def test_the_free_path_of_one_output_is_its_line(mass):
    a = plan(mass, PlanOptions(steps=10, smoothness=0.0, polish=False, path="line", **RAW))
    b = plan(mass, PlanOptions(steps=10, smoothness=0.0, polish=False, path="free", **RAW))
    assert a.move_time_s == pytest.approx(b.move_time_s, rel=1e-8)


def test_plan_options_reject_bad_values():
    for kw, msg in [
        ({"dt": 0.0}, "dt"),
        ({"path": "curve"}, "path"),
        ({"smoothness": -1.0}, "smoothness"),
        ({"steps": 1}, "steps"),
        ({"polish": 1}, "polish"),
        ({"reserve": -2.0}, "reserve"),
        ({"reserve": "some"}, "reserve='some' is invalid"),
        ({"reserve": "auto", "check": False}, "needs the closed-loop check"),
        ({"reserve_rounds": 0}, "reserve_rounds"),
        ({"check_tol": -0.1}, "check_tol"),
        ({"check": "yes"}, "check"),
    ]:
        with pytest.raises(ConfigError, match=msg):
            PlanOptions(**kw)


def test_a_task_that_does_not_move_is_refused(mass):
    with pytest.raises(ConfigError, match="does not move"):
        move_task(mass, end={"y": 0.0})
    with pytest.raises(ConfigError, match="names output 'z'"):
        move_task(mass, end={"z": 1.0})


# -- the paper's robot -------------------------------------------------------------------
@pytest.fixture(scope="module")
def paper():
    return load_scenario(PAPER_BOUNDED)


@pytest.fixture(scope="module")
def paper_plan(paper):
    """The plan with a 2 N reserve inside the limits (for the closed loop's feedback)."""
    return plan(paper, PlanOptions(reserve=2.0))


def _paper_controller(text: str):
    """A plan's scenario with the paper's controller: Newton, no soft servo-constraints."""
    d = tomllib.loads(text)
    d["solver"] = "newton"
    d.pop("servo_constraints", None)
    return build_scenario(LoadedSpec(validate_spec(d), None, "plan"))


@pytest.mark.slow
def test_every_limit_holds_at_every_step_of_the_paper_plan(paper, paper_plan):
    r = paper_plan
    md = paper.model
    cab = [md.input_names.index(c) for c in md.unilateral_inputs]
    assert r.u[1:, cab].min() >= 5.0 + 2.0 - 1e-7  # T_min and the reserve
    assert np.all(r.u[1:] >= r.lower - 1e-7) and np.all(r.u[1:] <= r.upper + 1e-7)
    # the rows are eq. (8) with zero gains, evaluated independently of the NLP
    blk = horizon_block(md)
    for i in range(1, r.steps + 1):
        z = np.concatenate([r.q[i], r.qdot[i], r.u[i], r.lam[i]])
        x = np.concatenate([r.q[i - 1], r.qdot[i - 1]])
        assert np.max(np.abs(np.asarray(blk(z, x, r.p[i], r.h)[0]))) < 1e-8
    # rest at both ends
    task = r.task
    assert np.allclose(r.q[0], task.rest_start.q) and np.allclose(r.u[0], task.rest_start.u)
    assert np.abs(r.q[-1] - task.rest_end.q).max() < 1e-8 and np.abs(r.qdot[-1]).max() < 1e-8
    assert np.abs(r.p[-1] - task.end).max() < 1e-8
    # the polish runs on the scenario's step
    assert r.h == pytest.approx(paper.h, rel=1e-12)
    d = r.to_dict()
    assert d["status"] == "Solve_Succeeded" and d["iterations"] > 0
    assert d["active_limits"]  # the move is limited by some input at some step
    for sides in d["active_limits"].values():
        for a in sides.values():
            assert all(0.0 <= x <= y <= r.move_time_s + 1e-12 for x, y in a["intervals"])


@pytest.mark.slow
def test_the_paper_plan_is_not_slower_than_the_bisected_smoothstep(paper, paper_plan):
    fit = paper_plan.smoothstep
    assert paper_plan.move_time_s <= fit.move_time_s
    # the smoothstep is the first to meet the limits: feasible at the top of the bracket,
    # infeasible at its bottom, the bracket 1e-4 wide
    task = move_task(paper)
    cab = [paper.model.input_names.index(c) for c in paper.model.unilateral_inputs]
    assert fit.feedforward.u[:, cab].min() >= 5.0 - 1e-9
    below = smoothstep_inverse(paper, task, fit.infeasible_s, hold=1.0)
    assert below.u[:, cab].min() < 5.0
    assert fit.move_time_s - fit.infeasible_s <= 1e-4 * fit.move_time_s
    assert fit.binding["input"] == "F_3" and fit.binding["side"] == "lower"


@pytest.mark.slow
def test_the_paper_plan_closed_loop_keeps_every_cable_above_t_min_less_half_a_newton(
    paper, paper_plan
):
    text = scenario_to_toml(planned_spec(paper, paper_plan))
    sc = _paper_controller(text)
    # the controller's own feedforward of the table is the plan's (the same rows of eq. 8
    # on the same step): every limit met to round-off
    md = sc.model
    cab = [md.input_names.index(c) for c in md.unilateral_inputs]
    ff = invert(sc, "stable")
    assert ff.u[:, cab].min() >= 7.0 - 1e-6
    res = sc.run()
    assert res.status == "success"
    assert res.u[:, cab].min() >= 5.0 - 0.5
    # the scenario as written (the bounded solver): every cable >= T_min at every step
    bounded = load_scenario_text(text).run()
    assert bounded.u[:, cab].min() >= 5.0 - 1e-6


@pytest.fixture(scope="module")
def paper_auto(paper):
    """The default plan: the reserve found by the closed-loop check."""
    return plan(paper, PlanOptions())


@pytest.mark.slow
def test_the_auto_reserve_raises_the_reserve_of_the_limit_the_closed_loop_passes(paper, paper_auto):
    """Round 1 (no reserve) dips to 3.742 N on F_3 (0.758 N below T_min - 0.5 N, the
    closed loop's feedback on top of the plan's 5 N); round 2 plans F_3 that excess plus
    the 0.25 N margin inside T_min and passes; the move time stays the free-time plan's
    0.52 s, below the bisected smoothstep's 0.5827 s."""
    r = paper_auto
    assert [rd["round"] for rd in r.rounds] == [1, 2]
    first, second = (rd["closed_loop"] for rd in r.rounds)
    assert not first["passed"] and second["passed"]
    assert first["min_cable_tension"]["F_3"] == pytest.approx(3.7422, abs=1e-3)
    excess = first["limits"]["F_3"]["lower"]["excess"]
    assert excess == pytest.approx((5.0 - 0.5) - first["min_cable_tension"]["F_3"], abs=1e-12)
    # only F_3 passed its limit: only F_3 gets a reserve, its excess plus the margin
    assert r.rounds[1]["reserve"] == {
        "F_1": {"lower": 0.0},
        "F_2": {"lower": 0.0},
        "F_3": {"lower": pytest.approx(excess + 0.25, abs=1e-12)},
    }
    assert r.reserve() == r.rounds[1]["reserve"]
    md = paper.model
    cab = [md.input_names.index(c) for c in md.unilateral_inputs]
    k3 = md.input_names.index("F_3")
    assert r.lower[k3] == pytest.approx(5.0 + excess + 0.25, abs=1e-12)
    assert r.u[1:, k3].min() >= r.lower[k3] - 1e-7  # planned inside the reserve
    cl = r.closed_loop
    assert cl is not None and cl.passed and cl.status == "success"
    assert min(cl.min_cable_tension.values()) >= 5.0 - 0.5
    assert cl.min_cable_tension["F_3"] == pytest.approx(4.7546, abs=1e-3)
    assert r.move_time_s == pytest.approx(0.52, abs=1e-12)
    assert r.move_time_s <= r.smoothstep.move_time_s
    assert "holds after 2 round(s)" in r.reserve_note
    # the check is the written scenario run with the paper's controller, independently
    res = _paper_controller(scenario_to_toml(planned_spec(paper, r))).run()
    assert res.status == "success"
    assert res.u[:, cab].min() == pytest.approx(min(cl.min_cable_tension.values()), abs=1e-9)
    d = r.to_dict()
    assert d["reserve_mode"] == "auto" and len(d["rounds"]) == 2
    assert d["closed_loop"]["passed"] and d["closed_loop"]["servo_error_max"]["z_SU"] < 0.03
    assert json.loads(json.dumps(d)) == json.loads(json.dumps(d))  # JSON as it is


@pytest.mark.slow
def test_the_auto_reserve_stops_after_its_rounds_and_says_so(paper, paper_auto):
    """One round allowed: the plan without reserve is kept, its failed check recorded."""
    r = plan(paper, PlanOptions(reserve_rounds=1))
    assert len(r.rounds) == 1 and not r.closed_loop.passed
    assert "still fails after 1 rounds" in r.reserve_note
    assert r.reserve()["F_3"]["lower"] == 0.0
    assert r.closed_loop.to_dict() == paper_auto.rounds[0]["closed_loop"] | {
        "wall_time_s": r.closed_loop.wall_time_s
    }
    # a fixed reserve plans once and checks once
    z = plan(paper, PlanOptions(reserve=0.0))
    assert len(z.rounds) == 1 and "fixed reserve" in z.reserve_note
    assert np.array_equal(z.u, r.u)


@pytest.mark.slow
def test_a_closed_loop_that_fails_is_recorded_and_ends_the_rounds():
    """Newton allowed one iteration: the check's run fails at its first step of the move
    (its rows so far checked, every limit kept), so no reserve can be raised."""
    sc = load_scenario(PAPER_BOUNDED, ["newton.max_iter=1"])
    r = plan(sc, PlanOptions())
    cl = r.closed_loop
    assert cl.status == "failed" and not cl.passed and "did not converge" in cl.message
    assert cl.worst_excess < 0 and len(r.rounds) == 1
    assert "no reserve to raise" in r.reserve_note and r.reserve()["F_3"]["lower"] == 0.0


def load_scenario_text(text: str):
    return build_scenario(LoadedSpec(validate_spec(tomllib.loads(text)), None, "plan"))


# -- the command line --------------------------------------------------------------------
@pytest.mark.slow
def test_servoctc_plan_writes_a_scenario_that_servoctc_run_runs(tmp_path):
    out = tmp_path / "plan"
    assert main(["plan", str(PAPER_BOUNDED), "--out", str(out), "-q"]) == 0
    assert {p.name for p in out.iterdir()} == {"scenario.toml", "plan.csv", "plan.json", "plan.png"}
    js = json.loads((out / "plan.json").read_text())
    assert js["status"] == "Solve_Succeeded" and js["iterations"] > 0
    # the default reserve is auto: two rounds, the closed loop's lowest cable >= 4.5 N
    assert js["reserve_mode"] == "auto" and [rd["round"] for rd in js["rounds"]] == [1, 2]
    assert js["closed_loop"]["passed"] and js["reserve"]["F_3"]["lower"] > 0.75
    assert min(js["closed_loop"]["min_cable_tension"].values()) >= 4.5
    assert js["move_time_s"] <= js["smoothstep"]["move_time_s"]
    assert "F_3" in js["active_limits"]
    spec = tomllib.loads((out / "scenario.toml").read_text())
    assert spec["trajectory"]["z_SU"]["kind"] == "table" and spec["trajectory"]["dz_SU"] == 0.0
    assert spec["trajectory"]["z_SU"]["t"][0] == 2.0
    run = tmp_path / "run"
    assert main(["run", str(out / "scenario.toml"), "--out", str(run), "-q", "--no-figure"]) == 0
    res = json.loads((run / "result.json").read_text())
    assert res["summary"]["steps"] == round(spec["t_final"] / spec["h"])


def test_plan_errors_are_one_line_with_exit_codes(tmp_path, capsys, mass_file):
    bad = tmp_path / "a_file"
    bad.write_text("x")
    assert main(["plan", str(PAPER_BOUNDED), "--out", str(bad)]) == 2
    assert main(["plan", str(PAPER_BOUNDED), "--out", str(tmp_path / "o"), "--end", "q=1"]) == 2
    assert "names output 'q'" in capsys.readouterr().err
    assert main(["plan", str(PAPER_BOUNDED), "--out", str(tmp_path / "o"), "--end", "z"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "OUTPUT=VALUE" in err
    # limits that no motion meets (the orienting cables hold 47 N at rest): exit 2
    args = ["--set", "input_limits.min_tension=60", "--out", str(tmp_path / "o")]
    assert main(["plan", str(PAPER_BOUNDED), *args]) == 2
    err = capsys.readouterr().err
    assert "static balance at the start of the move needs F_3 = 47.0204" in err
    assert err.count("\n") == 1 and not (tmp_path / "o").exists()
    # a force too weak for the move: no smoothstep meets the limit, a failed solve (exit 1)
    for bad in (["--reserve", "much"], ["--reserve", "-1"], ["--no-check"]):
        assert main(["plan", str(mass_file), "--out", str(tmp_path / "o"), *bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and ("--reserve" in err or "--no-check" in err)
    args = ["--set", "input_limits.max_abs.F=1e-9", "--out", str(tmp_path / "o")]
    assert main(["plan", str(mass_file), *args]) == 1
    err = capsys.readouterr().err
    assert err.startswith("servoctc: error: plan: no smoothstep") and err.count("\n") == 1


def test_a_force_too_weak_for_any_smoothstep_is_a_convergence_error(mass):
    sc = mass.replace(limits=type(mass.limits)(max_abs={"F": 1e-9}))
    with pytest.raises(ConvergenceError, match="no smoothstep of up to 256 s"):
        plan(sc, PlanOptions(steps=4, **RAW))
