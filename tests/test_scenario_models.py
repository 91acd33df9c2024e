"""Scenario files on every model: the shipped benchmark scenarios are the Python builders'
scenarios (equal runs), the CLI runs them, their result folders load back (the model
rebuilt from the folder's scenario.toml) and report; model files named by path, with
parameter overrides, round-trip through the resolved scenario."""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from servoctc._core.errors import ConfigError
from servoctc.cases import cart_pole, crane, two_link_arm
from servoctc.cli import main
from servoctc.model.library import builtin_model_path
from servoctc.output.io import load_run, write_run
from servoctc.scenario.files import (
    ScenarioFileError,
    file_builtin_models,
    load_scenario,
    model_names,
    scenario_to_toml,
)

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
BUILDERS = {"crane": crane, "two_link_arm": two_link_arm, "cart_pole": cart_pole}
ARRAYS = ("t", "q", "qdot", "qd", "yd", "u", "lam_d", "phi", "phis", "newton_iters")


def test_model_names_are_the_python_model_and_the_model_files():
    # acroboter_planar (built in Python, BUILTIN_MODELS) first, then the other model files
    # of the library folder in name order
    files = tuple(sorted(p.stem for p in builtin_model_path("crane").parent.glob("*.toml")))
    assert files[0] == "acroboter_planar" and {"crane", "cart_pole", "two_link_arm"} < set(files)
    assert model_names() == files
    assert file_builtin_models() == files[1:]


@pytest.fixture(scope="module")
def builder_runs():
    return {name: mod.scenario().run() for name, mod in BUILDERS.items()}


@pytest.mark.parametrize("name", list(BUILDERS))
def test_shipped_scenario_is_the_python_builders(name, builder_runs):
    from_file, from_code = load_scenario(SCENARIOS / f"{name}.toml"), BUILDERS[name].scenario()
    a, b = from_file.to_dict(), from_code.to_dict()
    # the same model, parameters, gains, states, options and hints; the reference is the
    # same function of time (its text may differ in sign form: "0.8 - 0.5*s" / "0.8 + -0.5*s")
    assert {k: v for k, v in a.items() if k != "reference"} == {
        k: v for k, v in b.items() if k != "reference"
    }
    assert dict(from_file.plot_hints) == dict(from_code.plot_hints)
    t = np.linspace(0, from_code.t_final, 2001)
    for order in range(5):
        np.testing.assert_array_equal(
            from_file.reference.derivative(order)(t), from_code.reference.derivative(order)(t)
        )
    ra, rb = from_file.run(), builder_runs[name]
    assert ra.success and rb.success and len(ra) == len(rb)
    for key in ARRAYS:
        np.testing.assert_array_equal(getattr(ra, key), getattr(rb, key), err_msg=key)


def test_every_case_scenario_is_its_file_through_the_one_builder():
    from servoctc.cases import crane_winch, mass_spring_chain, scenario_builder, two_mass_nmp

    cases = {**BUILDERS, "crane_winch": crane_winch, "mass_spring_chain": mass_spring_chain}
    cases["two_mass_nmp"] = two_mass_nmp
    for name, case in cases.items():
        assert case.scenario.__module__ == case.__name__ and f"{name}.toml" in case.scenario.__doc__
        assert case.scenario().to_dict() == load_scenario(SCENARIOS / f"{name}.toml").to_dict()
    # the overrides: model parameters, then fields of the Scenario (None: the file's)
    sc = crane.scenario(t_final=1.0, h=0.005, parameters={"m_load": 8.0}, KP=None, name="x")
    assert (sc.t_final, sc.h, sc.name, sc.parameters["m_load"]) == (1.0, 0.005, "x", 8.0)
    assert sc.model.M.diagonal().tolist() == [10.0, 8.0, 8.0]
    assert scenario_builder("crane")().to_dict() == crane.scenario().to_dict()
    with pytest.raises(ConfigError, match=r"unknown built-in scenario 'crain'; expected one of"):
        scenario_builder("crain")
    with pytest.raises(TypeError):
        crane.scenario(no_such_field=1.0)


def test_crane_scenario_asks_for_the_tighter_newton_tolerance():
    assert crane.NEWTON_TOL == 1e-12
    assert load_scenario(SCENARIOS / "crane.toml").solver.tol == crane.scenario().solver.tol
    assert crane.scenario().solver.tol == 1e-12


@pytest.mark.parametrize("name", list(BUILDERS))
def test_shipped_scenario_round_trips_through_the_resolved_toml(name, tmp_path):
    s = load_scenario(SCENARIOS / f"{name}.toml")
    text = scenario_to_toml(s)
    resolved = tomllib.loads(text)
    assert resolved["model"] == {
        "name": name,
        "parameters": dict(tomllib.loads(builtin_model_path(name).read_text())["parameters"]),
    }
    (tmp_path / "r.toml").write_text(text)
    back = load_scenario(tmp_path / "r.toml")
    assert back.to_dict() == s.to_dict()
    assert scenario_to_toml(back) == text


@pytest.fixture(scope="module")
def cli_dirs(tmp_path_factory):
    out = {}
    for name in BUILDERS:
        d = tmp_path_factory.mktemp(name) / "run"
        assert main(["run", str(SCENARIOS / f"{name}.toml"), "--out", str(d), "-q"]) == 0
        out[name] = d
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", list(BUILDERS))
def test_cli_runs_the_shipped_scenario_and_the_folder_loads_back(name, cli_dirs, builder_runs):
    d = cli_dirs[name]
    # the motion figure of a scenario that names none (only the paper's is figure3.png)
    assert {"motion.png", "result.csv", "result.json", "result.nc", "scenario.toml"} <= {
        f.name for f in d.iterdir()
    }
    assert (d / "motion.png").stat().st_size > 10_000
    # load_run rebuilds the crane/arm/cart-pole model from scenario.toml: the same run
    back, run = load_run(d), builder_runs[name]
    assert back.info["model"]["name"] == name
    for key in ("t", "q", "qdot", "qd", "u", "phi", "phis"):
        np.testing.assert_array_equal(getattr(back, key), getattr(run, key), err_msg=key)
    for k in run.points:
        np.testing.assert_allclose(back.points[k], run.points[k], atol=1e-14, rtol=0)
    assert back.info["plot_hints"] == dict(run.info["plot_hints"])


@pytest.mark.slow
def test_report_of_a_crane_run(cli_dirs, tmp_path):
    out = tmp_path / "crane.html"
    assert main(["report", str(cli_dirs["crane"]), "-o", str(out)]) == 0
    html = out.read_text()
    assert "<svg" in html and "x_load" in html and "z_load" in html


# -- model files named by path -------------------------------------------------------------
@pytest.fixture
def pendulum_scenario(tmp_path):
    """The cart-pole scenario on a copy of the cart-pole model file, named by a path
    relative to the scenario file, with a longer rod."""
    (tmp_path / "models").mkdir()
    shutil.copy(builtin_model_path("cart_pole"), tmp_path / "models" / "pendulum.toml")
    raw = tomllib.loads((SCENARIOS / "cart_pole.toml").read_text())
    raw["model"] = {"file": "../models/pendulum.toml", "parameters": {"L": 0.8, "m_bob": 1}}
    raw["initial_state"]["q0"]["zb"] = -0.8
    raw["t_final"] = 0.5
    raw["phases"] = [b for b in raw["phases"] if b <= 0.5]  # within the file's own end
    import tomli_w

    (tmp_path / "scen").mkdir()
    path = tmp_path / "scen" / "pendulum.toml"
    path.write_text(tomli_w.dumps(raw))
    return path


def test_model_file_with_overrides_round_trips(pendulum_scenario, tmp_path):
    s = load_scenario(pendulum_scenario)
    assert dict(s.parameters) == {"m_cart": 2.0, "m_bob": 1.0, "L": 0.8, "g": 9.81}
    assert (
        s.model.describe()
        == cart_pole.scenario(parameters={"L": 0.8, "m_bob": 1.0}).model.describe()
    )
    resolved = tomllib.loads(scenario_to_toml(s))
    model_file = tmp_path / "models" / "pendulum.toml"
    assert resolved["model"] == {
        "file": str(model_file.resolve()),
        "parameters": dict(s.parameters),
    }
    # the resolved scenario reads back from anywhere (the model file by its absolute path)
    (tmp_path / "elsewhere.toml").write_text(scenario_to_toml(s))
    back = load_scenario(tmp_path / "elsewhere.toml")
    assert back.to_dict() == s.to_dict()
    # an override on the command line is checked against the file's [parameters]
    assert load_scenario(pendulum_scenario, ["model.parameters.g=9.8"]).parameters["g"] == 9.8
    with pytest.raises(
        ScenarioFileError,
        match=r"model\.parameters\.length: unknown parameter; "
        r"expected one of m_cart, m_bob, L, g \(the \[parameters\] of .*pendulum",
    ):
        load_scenario(pendulum_scenario, ["model.parameters.length=1.0"])


def test_load_run_of_a_model_file_run_and_of_an_edited_model_file(pendulum_scenario, tmp_path):
    s = load_scenario(pendulum_scenario)
    result = s.run()
    d = tmp_path / "run"
    write_run(result, d, figure=False, scenario_toml=scenario_to_toml(s))
    back = load_run(d)
    np.testing.assert_array_equal(back.q, result.q)
    assert back.info["scenario"]["parameters"]["L"] == 0.8
    model_file = tmp_path / "models" / "pendulum.toml"
    text = model_file.read_text()
    model_file.write_text(text.replace("m_cart = 2.0", "m_cart = 2.5"))  # edited afterwards
    # parameters are recorded in full, so the edited default does not matter ...
    np.testing.assert_array_equal(load_run(d).q, result.q)
    edited = text.replace('[gravity]\ng = "g"', "[gravity]\ng = 9.0")
    assert edited != text
    model_file.write_text(edited)  # ... but an edited model is caught
    with pytest.raises(ConfigError, match="differs from the recorded model description"):
        load_run(d)
    model_file.unlink()
    with pytest.raises(
        ConfigError,
        match=r"scenario\.toml: cannot rebuild the model of this run: "
        r".*model\.file = .* does not exist",
    ):
        load_run(d)
    # a folder without scenario.toml falls back to the recorded ACROBOTER parameters only
    (d / "scenario.toml").unlink()
    with pytest.raises(
        ConfigError, match=r"cannot rebuild model 'cart_pole': the folder has no scenario\.toml"
    ):
        load_run(d)


def test_errors_of_a_broken_model_file(tmp_path):
    raw = tomllib.loads((SCENARIOS / "cart_pole.toml").read_text())
    import tomli_w

    text = builtin_model_path("cart_pole").read_text()
    (tmp_path / "m.toml").write_text(text.replace('type = "distance"', 'type = "hinge"'))
    raw["model"] = {"file": "m.toml"}
    (tmp_path / "s.toml").write_text(tomli_w.dumps(raw))
    with pytest.raises(ScenarioFileError) as info:
        load_scenario(tmp_path / "s.toml")
    line = str(info.value)
    assert line.startswith(
        f"{tmp_path / 's.toml'}: model.file = 'm.toml' is invalid; expected a "
        f"valid model file; {tmp_path / 'm.toml'}: constraints.rod.type='hinge'"
    )
    assert "\n" not in line
    # an override that makes the model invalid names the override and the file's complaint
    raw["model"] = {"name": "cart_pole", "parameters": {"L": -0.5}}
    (tmp_path / "s.toml").write_text(tomli_w.dumps(raw))
    with pytest.raises(
        ScenarioFileError,
        match=r"model\.parameters = \{'L': -0\.5\} is invalid; "
        r"expected parameters giving a valid model; .*cart_pole\.toml: ",
    ):
        load_scenario(tmp_path / "s.toml")


def test_result_json_of_a_benchmark_run_names_its_model(cli_dirs):
    meta = json.loads((cli_dirs["cart_pole"] / "result.json").read_text())
    assert meta["scenario"]["model"]["name"] == "cart_pole"
    assert meta["scenario"]["parameters"] == {"m_cart": 2.0, "m_bob": 0.5, "L": 0.5, "g": 9.81}
