"""``servoctc analyze`` takes the scenario's ``[actuator_dynamics]`` (dead time, lags) as it
takes its ``[sensor] delay_steps`` (docs/realloop.md, "The delay margin, predicted and
simulated"): the margins from a scenario with the table equal those with the same values
given as ``--dead-time`` and ``--lag``; ``--dead-time 0`` / ``--lag 0`` give the loop
without them; the output says which values were used and where from.

Independent checks: a delay anywhere in the loop has the same spectrum, so one sample of
actuator dead time gives the radius of one sample of measurement delay (docs/realloop.md's
table: 0.999968 for the paper's start pose), the delay margin falls by one sample, and
the lag margin with one sample of dead time is the lag margin with one sample of delay.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from servoctc.analysis.delay import actuator_lags, lag_margin, linearise
from servoctc.cli import main
from servoctc.control.plant import BaumgartePlant
from servoctc.control.realism import Actuators
from servoctc.scenario.files import load_scenario, scenario_to_toml

SPATIAL = Path(__file__).resolve().parents[1] / "scenarios" / "spatial.toml"
PAPER_ACT = ["actuator_dynamics.dead_time_steps=1", "actuator_dynamics.time_constant.F_T=0.05"]


def _analyze(capsys, *args: str) -> dict:
    capsys.readouterr()
    assert main(["analyze", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("act")
    out = {}
    for name, overrides in (
        ("paper_act", PAPER_ACT),
        ("paper_dead", ["actuator_dynamics.dead_time_steps=1"]),
        ("paper_delay", ["sensor.delay_steps=1"]),
    ):
        out[name] = root / f"{name}.toml"
        out[name].write_text(scenario_to_toml(load_scenario(None, overrides)))
    return out


def test_the_scenario_s_actuators_give_the_margins_of_the_same_options(capsys, files):
    margins = ["--delay-margin", "--lag-margin", "--lag-inputs", "F_T"]
    own = _analyze(capsys, str(files["paper_act"]), *margins)
    given = _analyze(capsys, "--dead-time", "1", "--lag", "F_T=0.05", *margins)
    for key in ("spectral_radius", "delay_margin_steps", "lag_margin_s", "states"):
        assert own[key] == given[key], key
    assert own["dead_time_steps"] == 1 and own["time_constant"] == {"F_T": 0.05}
    assert own["states"] == 28 + 5 + 1  # 4n + l k + one lagged input (n = 7, l = 5)
    assert own["sources"] == {
        "delay_steps": "none (no [sensor] in the scenario)",
        "dead_time_steps": "scenario [actuator_dynamics] dead_time_steps",
        "time_constant": "scenario [actuator_dynamics] time_constant",
    }
    assert given["sources"]["dead_time_steps"] == "option --dead-time"
    assert given["sources"]["time_constant"] == "option --lag"
    # the numbers: the dead time takes the one sample of the paper's delay margin (1)
    assert own["delay_margin_steps"] == 0
    assert own["stable"]


def test_a_dead_time_of_one_sample_is_a_delay_of_one_sample(capsys, files):
    dead = _analyze(capsys, str(files["paper_dead"]), "--delay-margin")
    delay = _analyze(capsys, str(files["paper_delay"]), "--delay-margin")
    assert dead["spectral_radius"] == pytest.approx(0.999968, abs=5e-7)  # docs/realloop.md
    assert dead["spectral_radius"] == pytest.approx(delay["spectral_radius"], abs=1e-12)
    # the margin scans the measurement delay (the sensor's own is replaced), on top of
    # the dead time: one sample fewer with it
    assert delay["delay_margin_steps"] == 1 and dead["delay_margin_steps"] == 0
    assert _analyze(capsys, "--delay-margin")["delay_margin_steps"] == 1  # without either
    sc = load_scenario(files["paper_dead"])
    lin = linearise(sc, "start")
    by_dead = lag_margin(sc, dead_time=1, tau_max=0.5, linearisation=lin)
    by_delay = lag_margin(sc, delay=1, tau_max=0.5, linearisation=lin)
    plain = lag_margin(sc, tau_max=0.5, linearisation=lin)
    assert plain == pytest.approx(0.2792, abs=1e-3)  # docs/realloop.md's 279.2 ms
    assert by_dead == pytest.approx(by_delay, rel=1e-12) and by_dead < plain


def test_the_options_override_the_scenario_and_zero_removes(capsys, files):
    plain = _analyze(capsys)
    assert "sources" not in plain  # no real loop: the analysis as before
    zero = _analyze(capsys, str(files["paper_act"]), "--dead-time", "0", "--lag", "0")
    # (the augmented map's radius against the closed-loop map's: two computations)
    assert zero["spectral_radius"] == pytest.approx(plain["spectral_radius"], abs=1e-12)
    assert plain["spectral_radius"] == pytest.approx(0.999838, abs=5e-7)  # docs/realloop.md
    assert zero["dead_time_steps"] == 0 and zero["time_constant"] == {}
    # each option alone overrides its own value only
    lag_only = _analyze(capsys, str(files["paper_act"]), "--dead-time", "0")
    with_lag = _analyze(capsys, "--lag", "F_T=0.05")
    assert lag_only["spectral_radius"] == with_lag["spectral_radius"]
    assert lag_only["sources"]["time_constant"] == "scenario [actuator_dynamics] time_constant"
    dead_only = _analyze(capsys, str(files["paper_act"]), "--lag", "0")
    assert (
        dead_only["spectral_radius"]
        == _analyze(capsys, str(files["paper_dead"]))["spectral_radius"]
    )
    # the text output names the values and where they are from
    capsys.readouterr()
    assert main(["analyze", str(files["paper_act"]), "--delay", "1"]) == 0
    out = capsys.readouterr().out
    assert "1 samples of measurement delay, 1 of actuator dead time, lag F_T 50 ms" in out
    assert (
        "from: delay: option --delay; dead time: scenario [actuator_dynamics] "
        "dead_time_steps; lag: scenario [actuator_dynamics] time_constant"
    ) in out


def test_a_number_with_inputs_lags_those_inputs_as_the_actuators_do(capsys, tmp_path):
    """spatial's fans lagged by a number with ``inputs`` (the shipped
    spatial_delay_lag.toml's form): the lags the actuator wrapper applies, and the radius
    of docs/realloop.md's ``--lag F_T1=0.05 --lag F_T2=0.05 --lag F_T3=0.05``."""
    fans = ["F_T1", "F_T2", "F_T3"]
    overrides = [
        "actuator_dynamics.time_constant=0.05",
        f"actuator_dynamics.inputs={json.dumps(fans)}",
        "actuator_dynamics.rate_limit=100",
    ]
    sc = load_scenario(SPATIAL, overrides)
    k, tau = actuator_lags(sc)
    wrapper = Actuators(BaumgartePlant(sc.model, backend="vm"), sc.actuator_dynamics)
    applied = dict(zip(sc.model.input_names, wrapper.time_constant, strict=True))
    assert k == 0 and tau == {nm: t for nm, t in applied.items() if t > 0}
    assert tau == dict.fromkeys(fans, 0.05)
    path = tmp_path / "fans.toml"
    path.write_text(scenario_to_toml(sc))
    own = _analyze(capsys, str(path))
    lags = [x for nm in fans for x in ("--lag", f"{nm}=0.05")]
    given = _analyze(capsys, str(SPATIAL), *lags)
    assert own["spectral_radius"] == given["spectral_radius"]
    assert own["spectral_radius"] == pytest.approx(0.993715, abs=5e-7)
    # the rate limit is not linear: said, not analysed
    capsys.readouterr()
    assert main(["analyze", str(path)]) == 0
    err = capsys.readouterr().err
    assert "rate limits and saturation are not linear" in err


def test_the_zero_dynamics_and_the_plot_say_they_leave_them_out(capsys, files):
    capsys.readouterr()
    assert main(["analyze", str(files["paper_act"]), "--zero-dynamics"]) == 0
    err = capsys.readouterr().err
    assert "the scenario's dead time and lag are not in the zero dynamics" in err
    assert actuator_lags(load_scenario(None)) == (0, {})  # the paper has no actuators
