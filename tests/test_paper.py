"""The paper's planar ACROBOTER scenario end to end, against an independent implementation."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from servoctc.cases.acroboter_planar import COORDINATES, INPUTS
from servoctc.output.io import write_run

from . import independent_acroboter as oracle


@pytest.fixture(scope="module")
def oracle_run():
    return oracle.simulate_paper(6.0, 0.01)


@pytest.mark.slow
def test_trajectory_matches_independent_numpy_implementation(
    paper_result, paper_result_fd, oracle_run
):
    """tests/independent_acroboter.py was written from the paper and the issue's conventions
    alone (hand-derived M, H, Q_g; finite-difference Newton; its own RK4) without the package."""
    np.testing.assert_allclose(oracle_run["M"], _package_M(), atol=1e-13)
    np.testing.assert_allclose(oracle_run["t"], paper_result.t, atol=1e-12)
    for r in (paper_result, paper_result_fd):
        np.testing.assert_allclose(r.q, oracle_run["q"], atol=1e-9, rtol=0)
        np.testing.assert_allclose(r.qdot, oracle_run["qdot"], atol=1e-8, rtol=0)
        np.testing.assert_allclose(r.qd, oracle_run["qd"], atol=1e-9, rtol=0)
        np.testing.assert_allclose(r.u, oracle_run["u"], atol=1e-6, rtol=0)
    np.testing.assert_array_equal(paper_result_fd.newton_iters, oracle_run["iters"])


def _package_M():
    from servoctc.cases.acroboter_planar import build_model

    return build_model().M


def test_constraint_violation_is_below_the_papers_4_mm(paper_result):
    s = paper_result.summary()
    assert s["max_constraint_violation_m"] < 4e-3
    # with a consistent start and RK4 at h = 0.01 s the drift is far smaller still
    assert s["max_constraint_violation_m"] < 1e-9


def test_summary_numbers(paper_result):
    s = paper_result.summary()
    assert s["steps"] == 600 and s["status"] == "success"
    assert set(s["servo_error_max"]["z_SU"]) == {"(0,2]", "(2,4]", "(4,6]", "all"}
    hist = s["newton_iterations"]
    assert sum(hist.values()) == 601
    assert set(hist) <= {"1", "2", "3", "4", "5", "6"}
    # the 3 cm initial drop is the largest error of the first phase and has decayed by t = 2 s
    z_err = paper_result.phis[:, 3]
    assert s["servo_error_max"]["z_SU"]["(0,2]"] == pytest.approx(0.03, abs=5e-4)
    assert abs(z_err[200]) < abs(z_err[0])
    # when the task stops (t > 4 s) the errors settle: last second smaller than the motion phase
    for name in ("x_CU", "x_SU", "z_SU"):
        k = paper_result.outputs.index(name)
        late = np.abs(paper_result.phis[paper_result.t > 5.0, k]).max()
        assert late < s["servo_error_max"][name]["all"]
    # the mean of the inputs over the last second balances the weight through the main cable
    f1 = paper_result.u[paper_result.t > 5.0, 1].mean()
    assert f1 == pytest.approx((0.5 + 9.3) * 9.81, rel=0.1)


def test_result_files(paper_result, tmp_path):
    paths = write_run(paper_result, tmp_path, figure=True)
    # pandas < 3 parses floats exactly only when asked to; pandas 3 does by default
    exact = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
    df = pd.read_csv(paths["csv"], **exact)
    expected = (
        ["t"]
        + [f"q_{c}" for c in COORDINATES]
        + [f"qdot_{c}" for c in COORDINATES]
        + [f"qdes_{c}" for c in COORDINATES]
        + [f"u_{i}" for i in INPUTS]
        + ["phi_1"]
        + [f"phis_{k}" for k in range(1, 6)]
        + ["newton_iters", "step_time_s"]
        + [f"pos_{p}_{a}" for p in ("P1", "P2", "P3", "P4", "C", "T", "O") for a in "xz"]
        + ["angle_SU"]
    )
    assert list(df.columns) == expected
    # the pose columns against the coordinates: P1 on the ceiling, P3 = (x3, z3), the
    # body angle of P3 -> P4, O midway between P3 and P4
    np.testing.assert_allclose(df["pos_P1_x"], df["q_x1"], rtol=0, atol=0)
    np.testing.assert_array_equal(df["pos_P1_z"], 0.0)
    np.testing.assert_allclose(df["pos_P3_z"], df["q_z3"], rtol=0, atol=0)
    ang = np.arctan2(df["q_z4"] - df["q_z3"], df["q_x4"] - df["q_x3"])
    np.testing.assert_allclose(df["angle_SU"], ang, rtol=0, atol=1e-15)
    np.testing.assert_allclose(df["pos_O_x"], 0.5 * (df["q_x3"] + df["q_x4"]), atol=1e-15)
    assert len(df) == 601 and df["t"].iloc[0] == 0.0 and df["t"].iloc[-1] == pytest.approx(6.0)
    np.testing.assert_allclose(
        df[[f"q_{c}" for c in COORDINATES]].to_numpy(), paper_result.q, rtol=0, atol=0
    )  # full precision round trip
    assert df.loc[0, "q_z2"] == -0.73 and df.loc[0, "qdes_z2"] == -0.7
    js = json.loads(paths["json"].read_text())
    assert js["servoctc_version"]
    sc = js["scenario"]
    assert sc["gains"]["KP"] == [150.0, 0.0, 10.0, 1.0, 3.0, 1.0, 3.0]
    assert sc["gains"]["KD"] == [1000.0, 0.5, 10.0, 15.0, 20.0, 15.0, 20.0]
    assert sc["plant"]["baumgarte"] == {"alpha": 40.0, "beta": 60.0}
    assert sc["h"] == 0.01 and sc["t_final"] == 6.0
    assert sc["parameters"]["inertia_about"] == "com"
    assert sc["reference"]["h_CC"] == "0.8 - 0.2*w(2, 4)"
    # the controller and plant as built for the run, recorded without a scenario too
    assert js["controller"]["gains"]["KD"] == sc["gains"]["KD"]
    assert js["controller"]["newton"] == sc["newton"] and js["controller"]["h"] == 0.01
    assert js["plant"]["baumgarte"] == sc["plant"]["baumgarte"]
    assert js["plant"]["integrator"] == "RK4" and js["plant"]["substeps"] == 1
    summ = js["summary"]
    for key in (
        "max_constraint_violation_m",
        "servo_error_max",
        "newton_iterations",
        "min_input",
        "max_input",
        "wall_time_s",
    ):
        assert key in summ
    assert set(summ["min_input"]) == set(INPUTS)
    assert paths["figure"].stat().st_size > 50_000


@settings(max_examples=40, deadline=None)
@given(
    dq=arrays(np.float64, 7, elements=st.floats(-0.05, 0.05)),
    v=arrays(np.float64, 7, elements=st.floats(-0.5, 0.5)),
    t_next=st.floats(0.01, 6.0),
)
def test_each_step_solves_the_independent_residual(dq, v, t_next):
    """At random measured states and times the package's solution z_{i+1} zeroes eq. (8) as
    written independently in tests/independent_acroboter.py."""
    from servoctc.cases.acroboter_planar import paper_scenario

    sc = _SCENARIO.setdefault("sc", paper_scenario())
    ctrl = _SCENARIO.setdefault("ctrl", sc.controller())
    d = ctrl.initial_state(sc.qd0)
    q = sc.q0 + dq
    sol = ctrl.step(d, q, v, sc.reference(t_next), t_next=t_next)
    M_inv = np.linalg.inv(oracle.mass_matrix())
    F = oracle.residual(sol.desired.z, d.z, q, v, t_next, 0.01, M_inv, oracle.gravity())
    assert np.abs(F).max() < 1e-9
    assert 1 <= sol.iterations <= 8


_SCENARIO: dict = {}
