"""Summary metrics against values computed by hand."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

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


# -- the geometric violation in metres of every constraint element (issue 25) -------------


def _violations(model, q):
    names = model.distance_constraint_names
    return dict(zip(names, np.array(model.functions["distance_error"](q)).ravel(), strict=True))


def test_spatial_body_violation_in_metres_against_positions():
    """The spatial body's quantities in metres, against numpy on the point positions: an
    edge stretched by 1e-5 m, the plate normal lengthened by 1e-4 and tilted out of the
    plane by a component 2e-4 along the A1-A2 edge."""
    from servoctc.model.library import load_builtin

    model = load_builtin("acroboter_spatial")
    idx = {c: k for k, c in enumerate(model.coordinates)}
    q = np.zeros(len(model.coordinates))
    A = {"A1": (0.2, 0.0), "A2": (-0.1, 0.17320508075688773), "A3": (-0.1, -0.17320508075688773)}
    for p, (x, y) in A.items():
        q[idx[f"x{p}"]], q[idx[f"y{p}"]], q[idx[f"z{p}"]] = x, y, -1.5
    q[idx["e3z"]] = 1.0
    q[idx["z2"]] = -0.7
    assert max(abs(v) for v in _violations(model, q).values()) < 1e-15  # the rigid pose
    e12 = np.array([-0.3, 0.17320508075688773, 0.0])
    e12 /= np.linalg.norm(e12)
    q[[idx["xA2"], idx["yA2"], idx["zA2"]]] += 1e-5 * e12  # A2 away from A1 by 10 um
    u = np.array([0.0, 0.0, 1.0 + 1e-4]) + 2e-4 * e12  # longer, tilted towards A2 - A1
    q[[idx["e3x"], idx["e3y"], idx["e3z"]]] = u
    v = _violations(model, q)
    r = {p: q[[idx[f"x{p}"], idx[f"y{p}"], idx[f"z{p}"]]] for p in A}
    L = np.sqrt(3) * 0.2  # every edge of the equilateral plate
    assert list(v) == [
        "SU.rigid |A2-A1|",
        "SU.rigid |A3-A1|",
        "SU.rigid |A3-A2|",
        "SU.rigid |e3|",
        "SU.rigid e3.(A2-A1)",
        "SU.rigid e3.(A3-A1)",
    ]
    assert v["SU.rigid |A2-A1|"] == pytest.approx(1e-5, rel=1e-9)
    assert v["SU.rigid |A3-A1|"] == pytest.approx(0.0, abs=1e-15)
    assert v["SU.rigid |A3-A2|"] == pytest.approx(np.linalg.norm(r["A3"] - r["A2"]) - L, rel=1e-9)
    assert v["SU.rigid |e3|"] == pytest.approx((np.linalg.norm(u) - 1.0) * L, rel=1e-9)
    for p in ("A2", "A3"):
        along = u @ (r[p] - r["A1"]) / np.linalg.norm(u)
        assert v[f"SU.rigid e3.({p}-A1)"] == pytest.approx(along, rel=1e-9)
    assert v["SU.rigid e3.(A2-A1)"] == pytest.approx(2e-4 * (L + 1e-5), rel=1e-3)


def test_winch_rope_violation_is_its_length_error():
    """|C - L| - r beta, also for a negative drum angle (which the squared phi hides)."""
    from servoctc.model.library import load_builtin

    model = load_builtin("crane_winch")
    r = next(b for b in model.describe()["bodies"] if b.get("type") == "Winch")["radius"]
    q = np.array([0.3, 0.3, -1.2, 1.2 / r])  # xc, xL, zL, beta: a rope of 1.2 m, straight
    assert _violations(model, q) == {"hoist.rope": pytest.approx(0.0, abs=1e-15)}
    q[2] = -1.25
    assert _violations(model, q)["hoist.rope"] == pytest.approx(0.05, rel=1e-12)
    q[3] = -1.25 / r
    assert model.phi(q)[0] == pytest.approx(0.0, abs=1e-12)
    assert _violations(model, q)["hoist.rope"] == pytest.approx(2.5, rel=1e-12)


def test_summary_names_the_worst_constraint(paper_result):
    s = paper_result.summary()
    assert s["worst_constraint"] == "SU.length"
    assert paper_result.distance_constraints == ("SU.length",)
    de = np.zeros((len(paper_result), 2))
    de[3, 1], de[5, 0] = -2e-3, 1e-3
    from servoctc.simulation.metrics import worst_constraint

    assert worst_constraint(de, ("a", "b")) == "b"
    assert worst_constraint(np.zeros((4, 0)), ()) is None
    assert worst_constraint(np.full((4, 2), np.nan), ("a", "b")) is None


def test_display_units_of_metric_columns():
    """One table of display units: lengths in mm, angles in mrad, tilts as they are, for
    the run summary, the sweep summary and the sweep figures (issue 25)."""
    from servoctc.simulation.metrics import metric_display, metric_unit

    units = {"x_SU": "m", "yaw": "rad", "tilt_x": "1"}
    assert metric_display("servo_error_max.x_SU", units) == ("servo_error_max.x_SU (mm)", 1e3)
    assert metric_display("servo_error_final.yaw", units) == ("servo_error_final.yaw (mrad)", 1e3)
    assert metric_display("servo_error_max.tilt_x", units) == ("servo_error_max.tilt_x (1)", 1.0)
    assert metric_unit("servo_error_max", units) == "output units"  # mixed: as they are
    assert metric_display("servo_error_max") == ("servo_error_max (mm)", 1e3)  # default m
    assert metric_display("max_constraint_violation_m") == ("max_constraint_violation (mm)", 1e3)
    assert metric_display("min_tension.F_1") == ("min_tension.F_1 (N)", 1.0)
    assert metric_display("wall_time_s") == ("wall_time (s)", 1.0)
    assert metric_display("newton_iterations_max") == ("newton_iterations_max", 1.0)


@pytest.mark.parametrize(
    ("scenario", "line"),
    [
        ("crane_winch", r"max constraint violation: [0-9.e+-]+ mm \(hoist\.rope\)"),
        ("crane", r"max constraint violation: none \(the model has no geometric constraints\)"),
        ("two_link_arm", r"max constraint violation: [0-9.e+-]+ mm \(link[12]\.length\)"),
    ],
)
def test_run_summary_line_names_the_worst_constraint(scenario, line, tmp_path, capsys):
    """The run summary's constraint line: in mm with the constraint where it is worst, or
    that the model has none (the spatial body's line is shown and checked in README.md)."""
    from servoctc.cli import main

    path = Path(__file__).resolve().parents[1] / "scenarios" / f"{scenario}.toml"
    args = ["run", str(path), "--t-final", "0.5", "--no-figure", "--out", str(tmp_path / "o")]
    assert main(args) == 0
    found = [ln for ln in capsys.readouterr().out.splitlines() if "constraint" in ln]
    assert any(re.fullmatch(line, ln) for ln in found), found
