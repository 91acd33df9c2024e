"""Summary metrics against values computed by hand."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from servoctc import Baumgarte, BaumgartePlant, ServoConstraintCTC
from servoctc.simulation import simulate

from .test_controller import pendulum_on_a_rail_task


def test_constraint_violation_metric_against_a_known_violation():
    """Start 1 cm too long with no stabilisation: phi'' = 0 keeps the violation constant."""
    md, ref, _ = pendulum_on_a_rail_task()
    ctrl = ServoConstraintCTC(md, KP=[10.0, 0.0], KD=[5.0, 0.0], h=0.01)
    res = simulate(
        md,
        ctrl,
        BaumgartePlant(md, Baumgarte(0.0, 0.0)),
        ref,
        t_final=1.0,
        q0=[0.0, -1.01],
        qd0=[0.0, -1.0],
        constraint_tol=0.05,
    )
    s = res.summary()
    by_hand = np.abs(np.linalg.norm(res.points["P"], axis=1) - 1.0)
    assert s["max_constraint_violation_m"] == pytest.approx(by_hand.max(), rel=1e-12)
    assert s["max_constraint_violation_m"] == pytest.approx(0.01, rel=1e-5)
    assert s["max_constraint_residual"] == pytest.approx(1.01**2 - 1.0, rel=1e-5)
    # the desired motion is on the constraint even though the measured one is not
    np.testing.assert_allclose(np.linalg.norm(res.points_desired["P"], axis=1), 1.0, atol=1e-12)


def test_phase_boundaries_are_half_open(paper_result):
    phis = np.zeros_like(paper_result.phis)
    t = paper_result.t
    phis[0, 3] = 9.0  # t = 0: in no phase, only in "all"
    phis[np.isclose(t, 2.0), 3] = 5.0  # t = 2 belongs to (0, 2]
    phis[np.isclose(t, 2.01), 3] = -7.0  # t = 2.01 belongs to (2, 4]
    phis[np.isclose(t, 4.0), 3] = 3.0  # t = 4 belongs to (2, 4]
    phis[-1, 3] = -1.0  # t = 6 belongs to (4, 6]; final error is signed
    r = dataclasses.replace(paper_result, phis=phis)
    s = r.summary()["servo_error_max"]["z_SU"]
    assert s == {"(0,2]": 5.0, "(2,4]": 7.0, "(4,6]": 1.0, "all": 9.0}
    assert r.summary()["servo_error_final"]["z_SU"] == -1.0
    assert r.summary(phases=(0.0, 3.0))["servo_error_max"]["z_SU"] == {
        "(0,3]": 7.0,
        "(3,6]": 3.0,
        "all": 9.0,
    }


def test_histogram_and_input_extremes(paper_result):
    s = paper_result.summary()
    it = paper_result.newton_iters
    assert s["newton_iterations"] == {str(k): int((it == k).sum()) for k in np.unique(it)}
    assert s["newton_iterations_total"] == int(it.sum())
    assert s["newton_iterations_max"] == int(it.max())
    for k, name in enumerate(paper_result.inputs):
        assert s["min_input"][name] == paper_result.u[:, k].min()
        assert s["max_input"][name] == paper_result.u[:, k].max()


def test_empty_results_do_not_plot(paper_result):
    empty = dataclasses.replace(
        paper_result, t=paper_result.t[:0], status="failed", message="did not converge"
    )
    with pytest.raises(ValueError, match="nothing to plot: the result has no rows"):
        empty.plot()


def test_one_settling_rule_and_one_row_for_sweeps_and_comparisons(paper_result):
    from servoctc.simulation.metrics import (
        case_metrics,
        comparison_row,
        push_intervals,
        settling,
        settling_time,
    )

    r = paper_result
    for tol in (0.05, 0.01, 2e-3):
        m = case_metrics(r, settle_tol=tol)  # no hold: the rule of a comparison
        T = settling_time(r, tol)
        assert T == m["settling_time"] or (np.isnan(T) and np.isnan(m["settling_time"]))
        # over all outputs: the latest of the per-output settling times
        per_output = [settling(r.t, r.phis[:, k], tol)[1] for k in range(len(r.outputs))]
        assert T == max(per_output) or np.isnan(T)
    row = comparison_row(r, settle_tol=0.01, window=(5.0, 6.0))
    m = case_metrics(r, settle_tol=0.01)
    assert row["err_max_z_SU"] == m["servo_error_max.z_SU"] == pytest.approx(0.03)
    assert row["err_final_z_SU"] == r.summary()["servo_error_final"]["z_SU"] < 0  # signed
    assert row["peak_F_L"] == m["peak_input.F_L"] and row["min_F_2"] == m["min_tension.F_2"]
    sel = (r.t >= 5.0) & (r.t <= 6.0)
    assert row["resid_h_CC"] == np.abs(r.phis[sel, 1]).max()
    assert "resid_h_CC" not in comparison_row(r)  # no window, no residual columns
    assert push_intervals(r) == r.summary()["cable_push_intervals"]
    assert set(push_intervals(r)) == set(r.unilateral_inputs) == {"F_1", "F_2", "F_3"}
