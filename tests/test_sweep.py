"""Sweeps: cases from index and seed, metrics against the result, failures recorded, the
store resumes and refuses what it must, and every executor gives the same rows."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from servoctc._core.errors import ConfigError
from servoctc.simulation.metrics import settling
from servoctc.sweep import (
    DaskExecutor,
    ProcessExecutor,
    SerialExecutor,
    SweepStore,
    case_metrics,
    load_sweep,
    run_sweep,
)

from .helpers import write_sweep


def rows(store: Path) -> pd.DataFrame:
    """The store's rows without the timing columns."""
    df = SweepStore.open(store).read()
    return df.drop(columns=["wall_time_s", "cpu_time_s"])


MC = """
seed = 7
samples = 6
[fixed]
t_final = 0.5
[draws]
model.parameters.m_su = { dist = "uniform", low = -0.2, high = 0.2, mode = "relative" }
initial_state.q0.z2 = { dist = "normal", mean = 0.0, std = 0.01, mode = "offset" }
gains.KP.z3 = { dist = "uniform", low = 1.0, high = 5.0 }
"""


def test_cases_are_reproducible_from_index_and_seed(tmp_path):
    sw = load_sweep(write_sweep(tmp_path, MC))
    assert sw.n_cases == 6 and sw.parameters == (
        "model.parameters.m_su",
        "initial_state.q0.z2",
        "gains.KP.z3",
    )
    for i in (5, 0, 3):  # any order, any process: the same values
        rng = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(i,)))
        m, dz, kp = rng.uniform(-0.2, 0.2), rng.normal(0.0, 0.01), rng.uniform(1.0, 5.0)
        assert sw.case(i) == {
            "model.parameters.m_su": 9.3 * (1 + m),
            "initial_state.q0.z2": -0.73 + dz,
            "gains.KP.z3": kp,
        }
    again = load_sweep(write_sweep(tmp_path / "b", MC))
    assert [again.case(i) for i in range(6)] == [sw.case(i) for i in range(6)]
    assert len({sw.case(i)["gains.KP.z3"] for i in range(6)}) == 6
    s3 = sw.scenario(3)
    assert s3.parameters["m_su"] == sw.case(3)["model.parameters.m_su"]
    assert (
        s3.q0[2] == sw.case(3)["initial_state.q0.z2"] and s3.KP[4, 4] == sw.case(3)["gains.KP.z3"]
    )
    with pytest.raises(ConfigError, match="case index 6 is out of range; the sweep has 6"):
        sw.case(6)


def test_grid_order_ranges_and_samples(tmp_path):
    sw = load_sweep(
        write_sweep(
            tmp_path,
            """
samples = 2
[grid]
gains.KP.x1 = [100.0, 200.0]
h = { start = 0.005, stop = 0.02, step = 0.005 }
model.parameters.m_cc = { start = 0.4, stop = 0.6, num = 3 }
[draws]
initial_state.q0.x1 = { dist = "normal", mean = 0.0, std = 0.001 }
""",
        )
    )
    assert sw.grid_shape == (2, 4, 3) and sw.n_cases == 48
    assert dict(sw.grid_axes)["h"] == (0.005, 0.01, 0.015, 0.02)
    assert dict(sw.grid_axes)["model.parameters.m_cc"] == pytest.approx((0.4, 0.5, 0.6))
    # case i is grid point i // samples in C order (last axis fastest), sample i % samples
    c = sw.case(2 * (1 * 12 + 2 * 3 + 1) + 1)
    assert (c["gains.KP.x1"], c["h"], c["model.parameters.m_cc"]) == (200.0, 0.015, 0.5)
    assert sw.case(0)["initial_state.q0.x1"] != sw.case(1)["initial_state.q0.x1"]


def test_settling_of_an_exponential():
    """e(t) = 0.1 exp(-t): |e| <= 1e-3 from t = ln(100) = 4.605 s on."""
    t = np.arange(0, 601) * 0.01
    e = 0.1 * np.exp(-t)
    ok, T = settling(t, e, 1e-3, 0.5)
    assert ok and T == pytest.approx(4.61)  # the first sample after ln(100)
    assert settling(t, e, 1e-3, 1.5) == (False, pytest.approx(math.nan, nan_ok=True))
    assert settling(t, -e, 1.0, 0.5) == (True, 0.0)  # never outside the band
    ok, T = settling(t, np.cos(t), 1e-3, 0.0)
    assert not ok and math.isnan(T)


def test_case_metrics_follow_the_result(paper_result, paper_model):
    m = case_metrics(paper_result, paper_model, settle_tol=1e-2, settle_hold=0.5)
    assert paper_model.unilateral_inputs == ("F_1", "F_2", "F_3")  # not the drive, not the thruster
    for k, o in enumerate(paper_result.outputs):
        assert m[f"servo_error_max.{o}"] == np.abs(paper_result.phis[:, k]).max()
        assert m[f"servo_error_final.{o}"] == abs(paper_result.phis[-1, k])
    s = paper_result.summary()
    assert m["servo_error_max"] == pytest.approx(0.03)  # the 3 cm initial offset
    assert m["min_cable_tension"] == min(s["min_input"][c] for c in ("F_1", "F_2", "F_3"))
    assert m["min_tension.F_2"] == s["min_input"]["F_2"]
    assert m["peak_input.F_L"] == max(abs(s["min_input"]["F_L"]), abs(s["max_input"]["F_L"]))
    assert m["max_constraint_violation_m"] == s["max_constraint_violation_m"]
    assert m["newton_iterations_total"] == s["newton_iterations_total"] and m["steps"] == 600
    # z_SU leaves the 1 cm band last, after the motion ends at t = 4 s
    assert m["settled"] and 4.0 < m["settling_time"] == m["settling_time.z_SU"] < 5.5


def test_failures_are_recorded_and_the_sweep_goes_on(tmp_path):
    sw = write_sweep(
        tmp_path,
        """
[fixed]
t_final = 2.0
[grid]
model.parameters.inertia_about = ["com", "first_point"]
model.parameters.m_su = [9.3, -1.0]
[store]
trajectories = "failed"
""",
    )
    rep = run_sweep(sw, tmp_path / "store", executor=SerialExecutor())
    assert (rep.computed, rep.succeeded, rep.failed) == (4, 1, 3)
    df = SweepStore.open(tmp_path / "store").read()
    assert df["status"].tolist() == ["success", "invalid", "failed", "invalid"]
    bad_mass = df.loc[1, "error"]
    assert "model.parameters.m_su = -1.0 is invalid; expected a number greater than 0" in bad_mass
    assert df.loc[2, "error_type"] == "ConvergenceError"
    # the literal inertia diverges; round-off seeds it, so the CPU decides when Newton gives
    # up (0.48 s on the VM, 0.4-0.8 s compiled on one Intel Xeon, 1.13 s on one AMD EPYC),
    # always with the divergence named
    t_fail = df.loc[2, "failed_at_s"]
    assert 0.3 < t_fail < 1.6 and f"at t = {t_fail:g} s" in df.loc[2, "error"]
    assert "the closed loop diverged before this step" in df.loc[2, "error"]
    assert np.isnan(df.loc[2, "servo_error_final"]) and not df.loc[2, "settled"]
    assert df.loc[0, "servo_error_final"] > 0 and df.loc[0, "min_cable_tension"] > 0
    # the failed run's trajectory up to the failure is kept; invalid cases have none
    traj = SweepStore.open(tmp_path / "store").trajectory(2)
    # rows t = 0 .. t_fail - 2h: each has its solved step; the step to t_fail failed
    assert traj.attrs["status"] == "failed" and traj.sizes["time"] == round(t_fail / 0.01) - 1
    assert sorted(p.name for p in (tmp_path / "store" / "trajectories").iterdir()) == [
        "case-000000002.nc"
    ]


SMALL = """
[fixed]
t_final = 0.2
[grid]
gains.KP.x1 = [100.0, 150.0, 200.0]
gains.KD.x1 = [800.0, 1200.0]
"""


def test_store_resumes_only_missing_cases_and_refuses_others(tmp_path):
    sw = write_sweep(tmp_path, SMALL)
    store = tmp_path / "store"
    first = run_sweep(sw, store, executor=SerialExecutor(), chunk_size=2)
    parts = SweepStore.open(store).parts()
    assert first.computed == 6 and len(parts) == 3
    reference = rows(store)
    parts[1].unlink()  # as if the run had died before this chunk was written
    (store / "cases" / ".part-x.parquet.abc.tmp").write_bytes(b"half a file")
    resumed = run_sweep(sw, store, executor=SerialExecutor(), chunk_size=2)
    assert (resumed.already_done, resumed.computed) == (4, 2)
    again = rows(store)
    assert again["case"].tolist() == list(range(6))
    pd.testing.assert_frame_equal(again, reference)
    assert not list((store / "cases").glob("*.tmp"))
    nothing = run_sweep(sw, store, executor=SerialExecutor())  # finished: nothing recomputed
    assert nothing.computed == 0 and len(SweepStore.open(store).parts()) == 3
    # a different sweep (or base scenario) is refused, unless --overwrite
    other = write_sweep(tmp_path, SMALL.replace("t_final = 0.2", "t_final = 0.3"), "other.toml")
    with pytest.raises(ConfigError, match="the store holds a different sweep"):
        run_sweep(other, store, executor=SerialExecutor())
    over = run_sweep(other, store, executor=SerialExecutor(), overwrite=True)
    assert over.computed == 6 and SweepStore.open(store).read()["steps"].eq(30).all()
    # never into a folder that is not a store; never two writers at once
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "precious.txt").write_text("x")
    with pytest.raises(ConfigError, match="non-empty folder that is not a sweep store"):
        run_sweep(sw, tmp_path / "data", executor=SerialExecutor(), overwrite=True)
    holder = SweepStore.open(store)
    holder._lock()
    try:
        with pytest.raises(ConfigError, match="another sweep is writing this store"):
            run_sweep(other, store, executor=SerialExecutor())
    finally:
        holder.close()


@pytest.mark.slow
def test_processes_and_dask_local_cluster_equal_serial(tmp_path):
    sw = write_sweep(tmp_path, MC)
    run_sweep(sw, tmp_path / "serial", executor=SerialExecutor())
    with ProcessExecutor(2) as ex:
        rp = run_sweep(sw, tmp_path / "proc", executor=ex, chunk_size=2)
    with DaskExecutor(n_workers=2) as ex:
        assert ex.workers == 2
        rd = run_sweep(sw, tmp_path / "dask", executor=ex, chunk_size=1)
    assert rp.executor == {"executor": "processes", "workers": 2}
    assert rd.executor["executor"] == "dask" and rd.computed == 6
    serial = rows(tmp_path / "serial")
    assert serial["status"].eq("success").all()
    pd.testing.assert_frame_equal(rows(tmp_path / "proc"), serial, check_exact=True)
    pd.testing.assert_frame_equal(rows(tmp_path / "dask"), serial, check_exact=True)


@pytest.mark.slow
def test_kill_minus_9_and_resume(tmp_path):
    sw = write_sweep(
        tmp_path,
        """
seed = 3
samples = 30
[fixed]
t_final = 2.0
[draws]
model.parameters.m_su = { dist = "uniform", low = -0.2, high = 0.2, mode = "relative" }
""",
    )
    store = tmp_path / "store"
    cmd = [sys.executable, "-m", "servoctc", "sweep", str(sw), "--out", str(store)]
    proc = subprocess.Popen([*cmd, "--executor", "serial", "--chunk-size", "1", "-q"])
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list((store / "cases").glob("part-*.parquet"))) >= 4:
                break
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    before = len(SweepStore.open(store).done())
    assert 4 <= before < 30, "the sweep must be killed part way"
    resumed = run_sweep(sw, store, executor=SerialExecutor())
    assert (resumed.already_done, resumed.computed) == (before, 30 - before)
    df = rows(store)
    assert df["case"].tolist() == list(range(30))  # every case exactly once
    run_sweep(sw, tmp_path / "reference", executor=SerialExecutor())
    pd.testing.assert_frame_equal(df, rows(tmp_path / "reference"), check_exact=True)


def test_sweep_cli_and_report(tmp_path):
    sw = write_sweep(tmp_path, SMALL + "model.parameters.m_su = [9.3, -2.0]\n")

    def cli(*args):
        return subprocess.run(
            [sys.executable, "-m", "servoctc", *args], capture_output=True, text=True, timeout=300
        )

    store = tmp_path / "store"
    p = cli("sweep", str(sw), "--out", str(store), "--executor", "serial")
    assert p.returncode == 0, p.stderr
    assert "computed now" in p.stdout and "6 / 6" in p.stdout  # 6 succeeded, 6 invalid
    r = cli("sweep-report", str(store))
    assert r.returncode == 0, r.stderr
    assert "12 of 12 cases in the store; 6 completed, 6 failed" in r.stdout
    assert "invalid" in r.stdout and "ScenarioFileError" in r.stdout
    figs = sorted(p.name for p in (store / "report").iterdir())
    assert "heatmap_servo_error_final__gains.KP.x1__gains.KD.x1.png" in figs
    assert "servo_error_final__vs__model.parameters.m_su.png" in figs
    bad = cli("sweep", str(sw), "--out", str(store), "--executor", "serial", "--dask-local", "2")
    assert bad.returncode == 2
    assert bad.stderr.strip() == (
        "servoctc: error: --dask-local/--dask-scheduler need --executor dask, not 'serial'"
    )
    other = write_sweep(tmp_path, SMALL, "other.toml")
    refused = cli("sweep", str(other), "--out", str(store), "--executor", "serial")
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1
    assert "the store holds a different sweep" in refused.stderr
    nope = cli("sweep-report", str(tmp_path))
    assert nope.returncode == 2 and "not a sweep store" in nope.stderr


def test_the_sweep_engine_does_not_import_plotting(tmp_path):
    sw = write_sweep(tmp_path, "[fixed]\nt_final = 0.05\n")
    code = (
        "import sys\nfrom servoctc.sweep import SerialExecutor, run_sweep\n"
        f"run_sweep({str(sw)!r}, {str(tmp_path / 'store')!r}, executor=SerialExecutor())\n"
        "bad = [m for m in sys.modules if m.startswith('matplotlib')]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    assert len(SweepStore.open(tmp_path / "store").done()) == 1


ARM_SWEEP = """
[fixed]
t_final = 0.1
[grid]
model.parameters.m1 = [2.0, 2.5]
"""


def test_a_resume_after_editing_the_gains_or_model_file_is_refused_naming_the_file(tmp_path):
    """Every file a case reads is part of the sweep's definition (issue 25): the model file
    and the gains file that the base scenario names, by content."""
    import servoctc

    library = Path(servoctc.__file__).parent / "model" / "library"
    scen = (Path(__file__).parents[1] / "scenarios" / "two_link_arm.toml").read_text()
    scen = scen.replace('name = "two_link_arm"       #', 'file = "arm.toml"       #', 1)
    scen = scen.replace("KP = 400.0 ", 'file = "gains.toml"\n# KP = 400.0 ', 1)
    scen = scen.replace("KD = 40.0 ", "# KD = 40.0 ", 1)
    (tmp_path / "arm.toml").write_text((library / "two_link_arm.toml").read_text())
    (tmp_path / "gains.toml").write_text("KP = 400.0\nKD = 40.0\n")
    (tmp_path / "base.toml").write_text(scen)
    sw = tmp_path / "sweep.toml"
    sw.write_text('base = "base.toml"\n' + ARM_SWEEP)
    store = tmp_path / "store"
    first = run_sweep(sw, store, executor=SerialExecutor())
    assert first.computed == 2 and rows(store)["status"].eq("success").all()
    files = load_sweep(sw).definition()["files"]
    assert set(files) == {"model.file", "gains.file"}
    assert set(files["gains.file"]) == {"gains.toml"}
    # the same files: a resume computes nothing
    assert run_sweep(sw, store, executor=SerialExecutor()).computed == 0
    (tmp_path / "gains.toml").write_text("KP = 500.0\nKD = 40.0\n")
    with pytest.raises(ConfigError, match=r"different sweep .*changed: gains\.file 'gains\.toml'"):
        run_sweep(sw, store, executor=SerialExecutor())
    (tmp_path / "gains.toml").write_text("KP = 400.0\nKD = 40.0\n")
    assert run_sweep(sw, store, executor=SerialExecutor()).computed == 0  # restored: resumes
    text = (tmp_path / "arm.toml").read_text()
    (tmp_path / "arm.toml").write_text(text + "\n# an edit that changes nothing numerically\n")
    with pytest.raises(ConfigError, match=r"changed: model\.file 'arm\.toml'"):
        run_sweep(sw, store, executor=SerialExecutor())


def test_a_store_being_created_by_another_process_is_said_so(tmp_path):
    """Two sweeps creating one store at once: the one that finds the other's lock on the
    half-made store says so (it read "a non-empty folder that is not a sweep store"); a
    creation that died before its sweep.json is simply created again (issue 25)."""
    import fcntl

    sw = write_sweep(tmp_path, SMALL)
    store = tmp_path / "store"
    store.mkdir()
    (store / "cases").mkdir()
    (store / "trajectories").mkdir()
    fd = os.open(store / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # the other process, creating it
        with pytest.raises(ConfigError, match="the store is being created by another sweep"):
            run_sweep(sw, store, executor=SerialExecutor())
        (store / "cases").rmdir()
        (store / "trajectories").rmdir()  # only the lock so far
        with pytest.raises(ConfigError, match="the store is being created by another sweep"):
            run_sweep(sw, store, executor=SerialExecutor())
    finally:
        os.close(fd)  # the other process died: its half-made store is made again
    done = run_sweep(sw, store, executor=SerialExecutor())
    assert done.computed == 6 and rows(store)["status"].eq("success").all()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / ".lock").write_text("")
    (tmp_path / "mine" / "notes.txt").write_text("x")  # a lock among other files: not ours
    with pytest.raises(ConfigError, match="non-empty folder that is not a sweep store"):
        run_sweep(sw, tmp_path / "mine", executor=SerialExecutor())


def test_sweep_report_figures_use_the_sweep_summarys_units(tmp_path, capsys):
    """The summary of `servoctc sweep` and the figures of `sweep-report` show a metric in
    one unit (servo errors and the constraint violation in mm), from one table (issue 25)."""
    import matplotlib

    matplotlib.use("Agg")
    from servoctc.cli import main
    from servoctc.cli.sweep_report import store_output_units
    from servoctc.output.plotting_sweeps import plot_sweep_heatmap, plot_sweep_metric

    grid = "gains.KP.x1 = [100.0, 200.0]\nmodel.parameters.m_su = [9.3, 10.0]\n"
    sw = write_sweep(tmp_path, "[fixed]\nt_final = 0.2\n[grid]\n" + grid)
    store = tmp_path / "store"
    assert main(["sweep", str(sw), "--out", str(store), "--executor", "serial"]) == 0
    labels = [
        ln.split("│")[1].strip()
        for ln in capsys.readouterr().out.splitlines()
        if ln.count("│") == 5
    ]
    st = SweepStore.open(store)
    units = store_output_units(st)
    assert units == {o: "m" for o in ("x_CU", "h_CC", "x_SU", "z_SU", "dz_SU")}
    df = st.read()
    for metric in ("servo_error_final", "max_constraint_violation_m"):
        fig = plot_sweep_metric(df, "gains.KP.x1", metric, units=units)
        ax = fig.axes[0]
        shown = metric.removesuffix("_m") + " (mm)"
        assert ax.get_ylabel() == shown and shown in labels
        np.testing.assert_array_equal(ax.lines[0].get_ydata(), df[metric].to_numpy() * 1e3)
    fig = plot_sweep_heatmap(
        df, "gains.KP.x1", "model.parameters.m_su", "servo_error_max", units=units
    )
    assert fig.axes[1].get_ylabel() == "servo_error_max (mm)"
    cell = fig.axes[0].images[0].get_array()
    assert np.nanmax(cell) == pytest.approx(df["servo_error_max"].max() * 1e3, rel=1e-12)
