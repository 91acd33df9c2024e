"""Input limits, cable-tension metrics, the feasibility check and a tension-feasible
configuration of the paper task."""

from __future__ import annotations

import json

import numpy as np
import pytest

from servoctc._core.errors import ConfigError
from servoctc.analysis.feasibility import feasibility, ideal_inputs
from servoctc.cases.acroboter_planar import paper_reference, paper_scenario
from servoctc.cli import main
from servoctc.simulation.limits import InputLimitError, InputLimits
from servoctc.simulation.metrics import intervals
from servoctc.trajectories import quintic


def smooth_paper_reference():
    """The paper's task (eq. 13) with the ramps replaced by quintics on the same times."""
    return paper_reference(quintic)


def test_intervals():
    t = np.arange(8) * 0.5
    m = np.array([0, 1, 1, 0, 0, 1, 0, 1], bool)
    assert intervals(t, m) == [[0.5, 1.5], [2.5, 3.0], [3.5, 3.5]]
    assert intervals(t, np.zeros(8, bool)) == []


def test_bounds_and_validation(paper_model):
    lim = InputLimits(min_tension=5.0, max_abs={"F_T": 30.0, "F_L": 500.0}, lower={"F_1": 20.0})
    lo, hi = lim.bounds(paper_model)
    np.testing.assert_array_equal(lo, [-500, 20, 5, 5, -30])
    np.testing.assert_array_equal(hi, [500, np.inf, np.inf, np.inf, 30])
    with pytest.raises(ConfigError, match="'F_X'"):
        InputLimits(max_abs={"F_X": 1.0}).bounds(paper_model)
    with pytest.raises(ConfigError, match="on_violation"):
        InputLimits(on_violation="stop")
    with pytest.raises(ConfigError, match=">= 0"):
        InputLimits(max_abs={"F_T": -1.0})
    with pytest.raises(TypeError):
        InputLimits(tension=1.0)
    hash(lim)  # frozen options are hashable


def test_check_names_input_time_value(paper_model):
    lim = InputLimits(on_violation="raise")
    u = np.array([0.0, 96.0, -3.5, 40.0, 0.0])
    with pytest.raises(InputLimitError, match=r"'F_2' = -3\.5 N at t = 1\.23 s.*push") as ei:
        lim.check(1.23, u, paper_model)
    assert (ei.value.input, ei.value.value, ei.value.t) == ("F_2", -3.5, 1.23)
    assert InputLimits().check(0.0, u, paper_model) == [("F_2", -3.5, 0.0)]


def test_summary_reports_cable_tensions(paper_result):
    s = paper_result.summary()
    assert set(s["min_cable_tension"]) == {"F_1", "F_2", "F_3"}
    k = paper_result.inputs.index("F_1")
    assert s["min_cable_tension"]["F_1"] == paper_result.u[:, k].min() < -100
    for cab, ivs in s["cable_push_intervals"].items():
        u = paper_result.u[:, paper_result.inputs.index(cab)]
        neg = paper_result.t[u < 0]
        assert ivs and all(any(a <= t < b for a, b in ivs) for t in neg)
        assert all(u[(paper_result.t >= a) & (paper_result.t < b)].max() < 0 for a, b in ivs)


def test_record_and_raise_agree():
    sc = paper_scenario(t_final=4.5)
    rec = sc.run(limits=InputLimits())
    viol = rec.info["input_limits"]["violations"]
    first = min(v["intervals"][0][0] for v in viol.values())
    k = rec.inputs.index("F_1")
    assert viol["F_1"]["values"] == rec.u[viol["F_1"]["rows"], k].tolist()
    assert all(x < 0 for x in viol["F_1"]["values"])
    json.dumps(rec.info["input_limits"])  # recorded per step, JSON-ready
    with pytest.raises(InputLimitError) as ei:
        sc.run(limits=InputLimits(on_violation="raise"))
    assert ei.value.t == pytest.approx(first)
    assert ei.value.result.status == "failed"
    assert ei.value.result.t[-1] == pytest.approx(first)


def test_ideal_inputs_are_the_open_loop_inverse_dynamics():
    sc = paper_scenario(t_final=1.0)
    ideal = ideal_inputs(sc)
    # at rest on the task the ideal input is the static balance: F_1 carries CC + SU
    np.testing.assert_allclose(ideal["u"][:, 1], (0.5 + 9.3) * 9.81, rtol=1e-9)
    np.testing.assert_allclose(ideal["qd"], np.tile(sc.qd0, (101, 1)), atol=1e-12)


def test_check_cli_reports_the_ramp_kinks(capsys):
    assert main(["check", "--json", "--max-abs", "F_L=500"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["feasible"] is False
    assert rep["violations"]["F_1"]["intervals"] == [[4.0, 4.01]]
    assert rep["violations"]["F_L"]["worst"] < -1000
    assert main(["check", "--max-abs", "F_L"]) == 2
    assert main(["check", "--strict"]) == 1  # infeasible plan, for scripts
    capsys.readouterr()


def test_smooth_task_is_tension_feasible_before_running():
    rep = feasibility(paper_scenario().replace(reference=smooth_paper_reference()))
    assert rep["feasible"], rep["violations"]
    assert min(rep["min_cable_tension"].values()) > 40.0


@pytest.mark.slow
def test_tension_feasible_configuration_of_the_paper_task():
    """Quintic profiles and the tuned gains: every cable pulls throughout the run."""
    from pathlib import Path

    from servoctc.analysis.tuning import read_gains

    sc = paper_scenario()
    KP, KD = read_gains(Path(__file__).parents[1] / "docs" / "paper_tuned_gains.toml").for_model(
        sc.model
    )
    res = sc.replace(KP=KP, KD=KD, reference=smooth_paper_reference()).run(
        limits=InputLimits(min_tension=1.0, on_violation="raise")
    )
    s = res.summary()
    assert min(s["min_cable_tension"].values()) > 40.0
    assert all(not v for v in s["cable_push_intervals"].values())
    assert max(abs(e) for e in s["servo_error_final"].values()) < 0.5e-3


def test_push_intervals_are_shaded(paper_result):
    from matplotlib.figure import Figure

    from servoctc.output.plotting import shade_push_intervals

    ax = Figure().add_subplot()
    assert shade_push_intervals(ax, paper_result) == 3
    assert len(ax.patches) == 3


def test_run_limits_reach_the_figures():
    """The bounds a run was given are recorded and drawn by the input figures."""
    from servoctc.output.plotting import input_limits

    lim = InputLimits(min_tension=5.0, max_abs={"F_T": 50.0})
    res = paper_scenario(t_final=1.0).run(limits=lim)
    assert res.info["input_limits"]["bounds"]["F_T"] == [-50.0, 50.0]
    drawn = input_limits(res)
    assert drawn["F_1"] == (5.0, None) and drawn["F_T"] == (-50.0, 50.0)
    assert "F_L" not in drawn  # unbounded inputs get no lines
