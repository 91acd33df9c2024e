"""``[inversion]`` in scenario files and ``servoctc run`` of the stable inverse (issue 22
§2 and §4's messages, docs/inversion.md)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from servoctc import ConfigError
from servoctc.analysis.zero_dynamics import scenario_zero_dynamics, task_warnings
from servoctc.cli import main
from servoctc.scenario.files import load_scenario, scenario_to_toml
from servoctc.scenario.scenario import INVERSION_METHODS

ROOT = Path(__file__).resolve().parents[1]
STABLE = ROOT / "scenarios" / "two_mass_nmp_stable.toml"
FORWARD = ROOT / "scenarios" / "two_mass_nmp.toml"
ALPHA = 1.5  # the output y = (1 - alpha) x1 + alpha x2


def _output_error(df: pd.DataFrame, sc) -> float:
    y = (1 - ALPHA) * df["q_x1"] + ALPHA * df["q_x2"]
    return float(np.abs(y - sc.reference(df["t"].to_numpy())[:, 0]).max())


def test_the_inversion_table(tmp_path):
    assert INVERSION_METHODS == ("forward", "stable", "optimal")
    sc = load_scenario(STABLE)
    assert sc.inversion == "stable" and sc.to_dict()["inversion"] == {"method": "stable"}
    # the forward method is the default and is not recorded (records as before)
    fw = load_scenario(FORWARD)
    assert fw.inversion == "forward" and "inversion" not in fw.to_dict()
    assert "[inversion]" not in scenario_to_toml(fw)
    back = tmp_path / "back.toml"
    back.write_text(scenario_to_toml(sc))
    assert tomllib.loads(back.read_text())["inversion"] == {"method": "stable"}
    assert load_scenario(back).inversion == "stable"
    raw = STABLE.read_text().replace('method = "stable"', 'method = "backward"')
    bad = tmp_path / "bad.toml"
    bad.write_text(raw)
    with pytest.raises(ConfigError, match=r"inversion\.method.*'forward', 'stable' or 'optimal'"):
        load_scenario(bad)
    with pytest.raises(ConfigError, match=r"inversion='bogus' is invalid; expected one of"):
        fw.replace(inversion="bogus")
    with pytest.raises(ConfigError, match=r"servoctc\.inversion\.track\(scenario\)"):
        sc.run()


def test_run_of_a_stable_scenario_is_the_tracking_loop(tmp_path, capsys):
    out = tmp_path / "stable"
    assert main(["run", str(STABLE), "--no-figure", "-q", "--out", str(out)]) == 0
    assert "warning" not in capsys.readouterr().err  # the stable inverse: nothing to warn
    fw_out = tmp_path / "forward"
    args = ["run", str(FORWARD), "--no-figure", "-q", "--t-final", "0.5", "--out", str(fw_out)]
    assert main(args) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: non-minimum-phase task")
    assert '[inversion] method = "stable"' in err[0]  # the forward method says what helps
    df, dfw = pd.read_csv(out / "result.csv"), pd.read_csv(fw_out / "result.csv")
    assert list(df.columns) == list(dfw.columns)  # result.csv keeps its columns
    sc = load_scenario(STABLE)
    assert len(df) == 1301 and _output_error(df, sc) < 2.6e-3  # 2.56 mm (docs/inversion.md)
    info = json.loads((out / "result.json").read_text())
    ff = info["controller"]["feedforward"]
    assert info["controller"]["type"] == "TrackingLoop"
    assert ff["method"] == "stable" and ff["status"] == "converged" and ff["h"] == 0.01
    assert ff["stable_modes"] == 1 and ff["unstable_modes"] == 1
    assert ff["pre_actuation"][0] == 0.0 and ff["pre_actuation"][1] == pytest.approx(4.0)
    assert info["scenario"]["inversion"] == {"method": "stable"}
    assert tomllib.loads((out / "scenario.toml").read_text())["inversion"]["method"] == "stable"
    # the forward method on the same task (in 6 s): its desired motion diverges (243 m) and
    # the output misses by 38 mm
    fw = load_scenario(FORWARD)
    res = fw.run()
    q = pd.DataFrame({"t": res.t, "q_x1": res.q[:, 0], "q_x2": res.q[:, 1]})
    assert np.abs(res.qd).max() > 100 and _output_error(q, fw) > 0.03


def test_stable_by_override_and_the_recommendation(tmp_path, capsys):
    # --set inversion.method=stable turns the shipped forward scenario into the stable one
    out = tmp_path / "o"
    args = ["run", str(FORWARD), "--set", "inversion.method=stable", "--no-figure", "-q"]
    assert main([*args, "--out", str(out)]) == 0
    assert json.loads((out / "result.json").read_text())["controller"]["type"] == "TrackingLoop"
    capsys.readouterr()
    assert main(["analyze", str(FORWARD), "--zero-dynamics"]) == 0
    assert 'recommended: [inversion] method = "stable"' in capsys.readouterr().out
    assert main(["analyze", str(FORWARD), "--zero-dynamics", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["recommended_method"] == "stable"
    cart = ROOT / "scenarios" / "cart_pole.toml"
    assert main(["analyze", str(cart), "--zero-dynamics", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["recommended_method"] == "forward"
    assert scenario_zero_dynamics(load_scenario(STABLE)).recommended_method == "stable"
    assert task_warnings(load_scenario(STABLE), smoothness=False) == []


def test_the_tracking_loop_runs_in_c_on_the_compiled_backend():
    """The stable inverse's loop on a compiled plant is one call of ``sv_track`` (tables,
    no Python per step), with the stepped loop's result to round-off."""
    from servoctc.inversion import invert, track, tracking_gains

    for name in ("two_mass_nmp_stable", "cart_pole"):
        sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
        ff = invert(sc.replace(backend="vm"))
        gains = tracking_gains(sc, ff)
        a = track(sc.replace(backend="vm"), ff, gains=gains)
        b = track(sc.replace(backend="compiled"), ff, gains=gains)
        assert a.info.controller["loop"] == "stepped" and b.info.controller["loop"] == "compiled"
        assert a.success and b.success and len(a.t) == len(b.t) == len(ff)
        assert np.abs(a.q - b.q).max() < 1e-12 and np.abs(a.u - b.u).max() < 1e-10
        assert np.array_equal(a.qd, b.qd) and np.array_equal(a.lam_d, b.lam_d)
        assert b.counters["plant_steps"] == len(ff) - 1 == b.counters["controller_steps"] - 1


def test_batches_refuse_a_stable_scenario():
    # the compiled batch runs the forward controller's loop: a stable case is refused, not
    # run with the wrong method
    from servoctc import simulate_batch

    sc = load_scenario(STABLE)
    with pytest.raises(ConfigError, match=r"case 0 \('two_mass_nmp_stable'\) has inversion="):
        simulate_batch([sc])
