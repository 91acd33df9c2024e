"""Gain design and gains files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from servoctc._core.errors import ConfigError
from servoctc.analysis.tuning import GainSet, grid_spectral_radii, read_gains, tune, write_gains
from servoctc.cases.acroboter_planar import PAPER_KD, PAPER_KP, paper_scenario
from servoctc.cli import main

SHIPPED = Path(__file__).parents[1] / "docs" / "paper_tuned_gains.toml"
SHIPPED_DIAG = Path(__file__).parents[1] / "docs" / "paper_tuned_gains_diagonal.toml"


def test_round_trip_diagonal_and_full(tmp_path, rng):
    coords = ("a", "b", "c")
    full = rng.normal(size=(3, 3))
    for KP in (np.diag([1.0, 2.0, 3.5]), full):
        gs = GainSet(coords, KP, 2 * KP, 0.01, {"note": "test", "n": 3, "ok": True})
        back = read_gains(write_gains(tmp_path / "g.toml", gs))
        np.testing.assert_array_equal(back.KP, KP)
        np.testing.assert_array_equal(back.KD, 2 * KP)
        assert back.coordinates == coords and back.h == 0.01
        assert back.provenance == {"note": "test", "n": 3, "ok": True}


def test_for_model_reorders_and_checks(paper_model):
    coords = tuple(reversed(paper_model.coordinates))
    gs = GainSet(coords, np.diag(np.arange(7.0)), np.eye(7))
    KP, _ = gs.for_model(paper_model)
    np.testing.assert_array_equal(np.diag(KP), np.arange(7.0)[::-1])
    with pytest.raises(ConfigError, match="coordinates"):
        GainSet(("x",), np.eye(1), np.eye(1)).for_model(paper_model)


@pytest.mark.parametrize(
    ("text", "msg"),
    [
        ("[gains]\ncoordinates = ['a']\nKP = [1.0]\n", "KD"),
        ("[gains]\ncoordinates = ['a', 'b']\nKP = [1.0]\nKD = [1.0, 2.0]\n", "KP has shape"),
        ("[gains]\ncoordinates = ['a']\nKP = [1.0]\nKD = [1.0]\nkp = 3\n", "kp"),
        ("[gains\n", "not valid TOML"),
        ("[gains]\ncoordinates = ['a', 'a']\nKP = [1.0, 1.0]\nKD = [1.0, 1.0]\n", "distinct"),
    ],
)
def test_invalid_files(tmp_path, text, msg):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=msg):
        read_gains(p)


def test_shipped_gains_are_stable_over_the_workspace():
    """The tuned gains in docs/ are stable on the 81-pose grid, the LQR set with the
    margin asked for (<= 0.995 per step); the paper's are not stable everywhere."""
    sc = paper_scenario()
    paper = grid_spectral_radii(sc, levels=3)
    assert paper.size == 81 and paper.max() > 1.006 and (paper >= 1).sum() > 30
    for path, bound in ((SHIPPED, 0.995), (SHIPPED_DIAG, 0.9996)):
        gs = read_gains(path)
        assert gs.provenance["scenario"] == "paper" and gs.h == sc.h
        KP, KD = gs.for_model(sc.model)
        assert grid_spectral_radii(sc, KP, KD, levels=3).max() < bound, path.name


def test_lqr_design_meets_the_target():
    sc = paper_scenario()
    res = tune(sc, levels=2, samples=3, design_poses=("final",), r_values=(1e-3,))
    assert res.evaluations == 2
    assert res.radius_after.max() <= 0.995 < res.radius_before.max()
    assert res.gains.provenance["target_met"] is True
    KP = res.gains.KP
    assert np.count_nonzero(KP - np.diag(np.diag(KP)))  # full matrices
    assert not np.any(KP[1])  # the connector's free x2 row: a force there moves no input


@pytest.mark.slow
def test_tune_lowers_the_largest_radius():
    sc = paper_scenario()
    res = tune(
        sc, method="diagonal", levels=2, samples=0, sweeps=1, values=[0.0, 10.0, 100.0, 300.0]
    )
    assert res.radius_before.max() > 1.006 and res.radius_after.max() < 1.001
    assert res.evaluations == 1 + 14 * 4
    # the recorded radii are those of the returned gains on the same grid
    again = grid_spectral_radii(sc, res.gains.KP, res.gains.KD, levels=2)
    np.testing.assert_allclose(np.sort(again), np.sort(res.radius_after), atol=1e-12)
    assert res.gains.provenance["target_met"] is False  # 0.995 is not reachable here


def test_run_and_analyze_accept_gains(tmp_path, capsys):
    KP, KD = np.array(PAPER_KP), np.array(PAPER_KD)
    KP[4] = KP[6] = 100.0  # stiffer z3, z4
    write_gains(
        tmp_path / "g.toml", GainSet(paper_scenario().model.coordinates, np.diag(KP), np.diag(KD))
    )
    assert main(["analyze", "--pose", "final", "--json", "--gains", str(tmp_path / "g.toml")]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(["analyze", "--pose", "final", "--json"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert a["spectral_radius"] != b["spectral_radius"]
    out = tmp_path / "run"
    args = ["run", "--t-final", "0.1", "--no-figure", "-q", "--out", str(out)]
    assert main([*args, "--gains", str(tmp_path / "g.toml")]) == 0
    gains = json.loads((out / "result.json").read_text())
    assert "100.0" in json.dumps(gains)
    assert main([*args, "--gains", str(tmp_path / "missing.toml")]) == 2


def test_settling_time_and_comparison(paper_result):
    from servoctc.analysis.tuning import compare_runs, settling_time

    assert np.isnan(settling_time(paper_result))  # dz_SU still 3.7 mm off at 6 s
    assert settling_time(paper_result, tol=0.05) == 0.0  # never 5 cm off
    t10 = settling_time(paper_result, tol=0.010)
    e = np.abs(paper_result.phis).max(axis=1)
    assert e[paper_result.t >= t10].max() <= 0.010 < e[paper_result.t < t10].max()
    df = compare_runs({"paper": paper_result})
    assert df.loc["paper", "min_F_1"] == pytest.approx(-105.988, abs=1e-3)
    assert df.loc["paper", "peak_F_L"] == np.abs(paper_result.u[:, 0]).max()
    assert df.loc["paper", "err_max_z_SU"] == pytest.approx(0.03)
    # the residual oscillation over the last phase (4, 6] s: the largest |e| there
    last = paper_result.t >= 4.0
    k = paper_result.outputs.index("h_CC")
    assert df.loc["paper", "resid_h_CC"] == np.abs(paper_result.phis[last, k]).max()
    assert df.loc["paper", "err_final_h_CC"] == paper_result.phis[-1, k]  # signed
