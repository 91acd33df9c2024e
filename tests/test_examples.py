"""The examples gallery runs, and its numbers are the ones the pages claim.

Each script of ``examples/`` runs as ``python examples/NN_*.py`` would (``__main__``, in
an empty folder); the documentation build runs them again for their figures. The checks
use what each script computed: independent formulations where there are two (the
step-by-step model against the built-in file, Dask against a serial run, C against
Python), and the measured numbers of docs/analysis.md where the example re-measures them.
"""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("[0-9][0-9]_*.py"))


def run_example(name: str, tmp_path, monkeypatch) -> dict:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    (path,) = [p for p in EXAMPLES if p.name.startswith(name)]
    return runpy.run_path(str(path), run_name="__main__")


def test_every_example_is_tested():
    tested = {"01", "02", "03", "04", "05", "06", "07", "08", "09", "10"}
    assert {p.name[:2] for p in EXAMPLES} == tested


@pytest.mark.slow
def test_01_paper_step_by_step_equals_the_builtin_model(tmp_path, monkeypatch):
    from servoctc.cases.acroboter_planar import paper_scenario

    ns = run_example("01", tmp_path, monkeypatch)
    result = ns["result"]
    builtin = paper_scenario().run()
    assert result.status == "success" and len(result.t) == 601
    np.testing.assert_allclose(result.q, builtin.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.u, builtin.u, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ns["model"].M, builtin_model_M(), rtol=0, atol=0)
    # Fig. 3: the 3 cm start offset is the largest z_SU error; the ramp kinks make cables push
    assert ns["summary"]["servo_error_max"]["z_SU"]["all"] == pytest.approx(0.03, abs=1e-12)
    assert min(ns["summary"]["min_cable_tension"].values()) < 0
    assert len(ns["fig"].axes) >= 3


def builtin_model_M():
    from servoctc.cases.acroboter_planar import build_model

    return build_model().M


@pytest.mark.slow
def test_02_own_robot_tuned_and_reported(tmp_path, monkeypatch):
    ns = run_example("02", tmp_path, monkeypatch)
    assert (ns["check"].dof, ns["check"].underactuation, ns["check"].regular) == (3, 2, True)
    assert ns["by_hand"].success and ns["tuned"].success
    # hand gains: the links' swing (the task's zero dynamics) is undamped, radius 1
    assert ns["before"] == pytest.approx(1.0, abs=1e-5)
    assert np.all(np.asarray(ns["tuning"].radius_after) < 1.0)
    # the cart follows its task (smoothstep of 0.4 m) to within a few cm, and ends there
    for res in (ns["by_hand"], ns["tuned"]):
        assert res.summary()["servo_error_max"]["x_cart"]["all"] < 0.05
        assert res.q[-1, 0] == pytest.approx(0.4, abs=0.02)
    assert res.summary()["max_constraint_violation_m"] < 1e-5  # Baumgarte: about 1 µm here
    report = tmp_path / "out/examples/02_own_robot/report.html"
    assert report.stat().st_size > 100_000 and "<canvas" in report.read_text()
    assert (tmp_path / "out/examples/02_own_robot/gains.toml").exists()


@pytest.mark.slow
def test_03_paper_gains_against_lqr_on_the_81_poses(tmp_path, monkeypatch):
    ns = run_example("03", tmp_path, monkeypatch)
    paper, lqr = ns["paper"], ns["lqr"]
    assert paper.shape == lqr.shape == (81,)
    # docs/analysis.md, section 3: paper 0.99916 - 1.00655 (39 unstable), LQR 0.98907 - 0.99437
    assert (round(paper.min(), 5), round(paper.max(), 5)) == (0.99916, 1.00655)
    assert int(np.sum(paper > 1)) == 39
    assert (round(lqr.min(), 5), round(lqr.max(), 5)) == (0.98907, 0.99437)
    assert ns["final_paper"].spectral_radius > 1 > 0.995 > ns["final_lqr"].spectral_radius
    assert ns["errors"]["LQR"] < 1e-3 < ns["errors"]["paper"]


@pytest.mark.slow
def test_04_monte_carlo_on_dask_equals_serial(tmp_path, monkeypatch):
    ns = run_example("04", tmp_path, monkeypatch)
    assert len(ns["df"]) == ns["sweep"].n_cases == 18
    assert (ns["df"]["status"] == "success").all()
    assert ns["serial"].computed == 18 and ns["serial"].failed == 0
    assert ns["difference"] <= 1e-12
    for column in ("model.parameters.m_su", "initial_state.q0.z2", "servo_error_final"):
        np.testing.assert_array_equal(ns["a"][column], ns["b"][column])
    names = {p.name for p in ns["pngs"]}
    assert "heatmap_servo_error_final__model.parameters.m_su__gains.KP.x1.png" in names


@pytest.mark.slow
def test_05_c_step_replays_the_python_loop(tmp_path, monkeypatch):
    ns = run_example("05", tmp_path, monkeypatch)
    assert "max|u - u_python|" in ns["test"].stdout and ns["test"].returncode == 0
    assert ns["steps"] == 600
    assert ns["difference"].max() < 1e-9  # N, inputs of order 1e3 N
    assert ns["same_iterations"]


@pytest.mark.slow
def test_06_mujoco_robot_does_what_servoctcs_does(tmp_path, monkeypatch):
    pytest.importorskip("mujoco", reason="the mujoco extra is not installed")
    ns = run_example("06", tmp_path, monkeypatch)
    own, mujoco = ns["own"], ns["mujoco"]
    assert own.success and mujoco.success and len(own.t) == len(mujoco.t) == 801
    assert mujoco.info.plant["name"] == "mujoco"
    # two RK4s in different coordinates: the servo errors agree to the plant's truncation
    assert ns["difference"].max() < 1e-5
    assert own.u[:, 2:6].min() >= 5.0  # the four cables pull throughout (N)


@pytest.mark.slow
def test_07_two_fmus_in_fmpy_reproduce_the_run(tmp_path, monkeypatch):
    pytest.importorskip("fmpy")
    ns = run_example("07", tmp_path, monkeypatch)
    assert ns["N"] == 600 and ns["Q"].shape == (601, 7)
    assert ns["dq"] <= 1e-9 and ns["du"] <= 1e-9 * np.max(np.abs(ns["run"].u))
    assert ns["same_iterations"]
    assert ns["problems"] == []
    assert (tmp_path / "out/examples/07_fmu/paper.fmu").stat().st_size > 10_000


def test_08_own_robot_from_mjcf_runs_on_its_own_file(tmp_path, monkeypatch):
    pytest.importorskip("mujoco")
    ns = run_example("08", tmp_path, monkeypatch)
    res = ns["on_mujoco"]
    work = tmp_path / "out/examples/08_own_robot"
    assert res.success and res.info.plant["mjcf"] == str(work / "arm.xml")
    assert ns["on_servoctc"].info.plant["type"] == "BaumgartePlant"
    # the two plants agree far below the Backward-Euler lag of the tracking (about 1.4 mm)
    assert ns["difference"] < 1e-5
    assert 5e-4 < np.abs(res.phis).max() < 5e-3
    assert (ns["check"].dof, ns["check"].l, ns["check"].underactuation) == (3, 2, 1)
    assert (work / "out/arm/result.csv").exists()


def test_10_furuta_spatial_from_mjcf_runs_on_its_own_file(tmp_path, monkeypatch):
    pytest.importorskip("mujoco")
    ns = run_example("10", tmp_path, monkeypatch)
    res = ns["on_mujoco"]
    work = tmp_path / "out/examples/10_furuta"
    assert res.success and res.info.plant["mjcf"] == str(work / "furuta.xml")
    assert ns["on_servoctc"].info.plant["type"] == "BaumgartePlant"
    # the two plants agree far below the Backward-Euler lag of the tracking (0.016 rad)
    assert ns["difference"] < 1e-5
    assert 0.01 < np.abs(res.phis).max() < 0.02
    assert (ns["check"].dof, ns["check"].l, ns["check"].underactuation) == (2, 1, 1)
    assert 0.1 < np.abs(ns["swing"]).max() < 0.5  # the passive pendulum swung
    assert ns["zd"].classification == "minimum phase"
    assert (work / "out/furuta/result.csv").exists()


def test_09_real_loop_margins_and_studies(tmp_path, monkeypatch):
    """docs/realloop.md's numbers: the delay margins (1 sample, predicted and simulated,
    for both scenarios), the lag margins, the Monte Carlo on the fast path, and the
    delay x fan-lag map whose stable cells are the predicted ones."""
    ns = run_example("09", tmp_path, monkeypatch)
    for name in ("paper", "spatial"):
        m = ns["margins"][name]
        assert m["predicted"] == m["simulated"] == 1
    assert abs(ns["margins"]["paper"]["lag_all_inputs_s"] - 0.2792) < 1e-3
    assert abs(ns["margins"]["spatial"]["lag_all_inputs_s"] - 0.01936) < 1e-4
    assert ns["report"].path == {"chunked": 200, "per_case": 0, "reason": None}
    assert (ns["mc_df"]["status"] == "success").all()
    assert ns["agree"] and ns["stable_sim"].sum() == 22
    q = ns["quantiles"]  # mm: 5 %, 50 %, 95 % x phases x outputs
    assert np.all(q[0] <= q[1]) and np.all(q[1] <= q[2])
    assert abs(q[1, 0, 3] - 30.0) < 0.01  # the start offset dominates z_SU in (0, 2]
