r"""The optimal method's weights in scenario files (``[inversion]`` ``output_weight``,
``input_weight``; docs/inversion.md, "The weights in a scenario file"), on the double
pendulum crane's 2 m move at h = 0.04 s (the shipped scenario's step is 0.01 s; the
coarser step keeps each inverse at 0.1 s).

The checks are independent of the code's Newton solve on the optimality conditions:

* the envelope theorem: at the minimiser, the optimal cost's derivative in the input
  weight ``w_u`` is the partial derivative of ``J = 1/2 sum_i h (w_y e_i^2 + w_u
  (u_i - u_r)^2)`` in ``w_u``, ``1/2 sum_i h (u_i - u_r)^2`` (``u_r`` the crane's static
  input at rest, 0 N), compared with a central difference of the costs of two inverses;
* scaling both weights by the same factor scales the cost and leaves the minimiser
  unchanged (here: bit for bit);
* a larger input weight trades output error for inputs: ``max |e|`` grows (in proportion
  to ``w_u / w_y`` once it is above the tolerance's floor) and ``|u|`` shrinks.

And the plumbing: the file's value, ``--set``'s, ``servoctc invert``'s options and
``InversionOptions`` in Python give identical inverses; the options override the file's;
the defaults reproduce the inverse of the file without the keys; the keys are recorded
(result.json, the written scenario.toml) and rejected with the other methods.
"""

from __future__ import annotations

import itertools
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from servoctc import ConfigError
from servoctc.cli import main
from servoctc.inversion import InversionOptions, invert, track
from servoctc.scenario.files import load_scenario, scenario_to_toml

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "double_pendulum_crane_stable.toml"
H = 0.04


def _crane(*overrides: str):
    return load_scenario(SCENARIO, [f"h={H}", *overrides]).replace(backend="vm")


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("q", "qdot", "u", "lam"))


@pytest.fixture(scope="module")
def by_weight():
    """The inverses for input weights 1e-12 (the default) to 1e-6, from the file's key."""
    return {
        w: invert(_crane(f"inversion.input_weight={w!r}"), "optimal")
        for w in (1e-12, 1e-10, 1e-8, 1e-6)
    }


def test_a_larger_input_weight_trades_output_error_for_smaller_inputs(by_weight):
    ws = sorted(by_weight)
    err = [by_weight[w].max_servo_error for w in ws]
    umax = [float(np.abs(by_weight[w].u).max()) for w in ws]
    urms = [float(np.sqrt(np.mean(by_weight[w].u ** 2))) for w in ws]
    assert all(a < b for a, b in itertools.pairwise(err)), err
    assert all(a > b for a, b in itertools.pairwise(umax)), umax
    assert all(a > b for a, b in itertools.pairwise(urms)), urms
    # the default's error is the relaxation's floor, ~2.4e-9 m; above it e ~ w_u / w_y
    assert 2e-9 < err[0] < 3e-9
    assert err[3] / err[2] == pytest.approx(100.0, rel=0.05)
    assert umax[0] == pytest.approx(9.5849, abs=1e-4) and umax[3] == pytest.approx(9.5745, abs=1e-4)
    for w in ws:
        assert by_weight[w].weights["input_weight"] == w
        assert by_weight[w].weights["output_weight"] == 1.0


def test_the_cost_s_derivative_in_the_input_weight_is_half_the_inputs_square(by_weight):
    """Envelope theorem (module docstring): dJ*/dw_u = 1/2 sum_i h u_i^2 (u_r = 0)."""
    w, d = 1e-8, 1e-3
    up = invert(_crane(f"inversion.input_weight={w * (1 + d)!r}"), "optimal")
    dn = invert(_crane(f"inversion.input_weight={w * (1 - d)!r}"), "optimal")
    slope = (up.weights["cost"] - dn.weights["cost"]) / (2 * w * d)
    ff = by_weight[w]
    assert np.abs(ff.lam).max() > 0  # (a real inverse)
    half_square = 0.5 * ff.h * float(np.sum(ff.u[:, 0] ** 2))
    assert half_square == pytest.approx(103.5799, abs=1e-3)
    assert slope == pytest.approx(half_square, rel=1e-9)


def test_scaling_both_weights_leaves_the_inverse_unchanged(by_weight):
    both = invert(_crane("inversion.output_weight=2.0", "inversion.input_weight=2e-8"), "optimal")
    assert both.weights["output_weight"] == 2.0
    assert _same(both, by_weight[1e-8])
    assert both.weights["cost"] == pytest.approx(2 * by_weight[1e-8].weights["cost"], rel=1e-12)
    # the output weight alone moves the trade the other way: less error, as w_u / w_y
    half = invert(_crane("inversion.output_weight=2.0", "inversion.input_weight=1e-8"), "optimal")
    ratio = by_weight[1e-8].max_servo_error / half.max_servo_error
    assert ratio == pytest.approx(2.0, rel=0.05)


def test_the_file_and_python_give_identical_inverses(by_weight, tmp_path):
    plain = _crane()
    assert dict(plain.optimal_weights) == {}
    assert InversionOptions.for_scenario(plain) == InversionOptions()
    assert _same(invert(plain, "optimal"), by_weight[1e-12])  # the default, written or not
    py = invert(plain, "optimal", options=InversionOptions(input_weight=1e-8))
    assert _same(py, by_weight[1e-8])
    # a file with the key, read back
    text = SCENARIO.read_text().replace(
        'method = "optimal"', 'method = "optimal"\ninput_weight = 1e-8'
    )
    path = tmp_path / "weighted.toml"
    path.write_text(text)
    sc = load_scenario(path, [f"h={H}"]).replace(backend="vm")
    assert dict(sc.optimal_weights) == {"input_weight": 1e-8}
    assert InversionOptions.for_scenario(sc) == InversionOptions(input_weight=1e-8)
    assert _same(invert(sc, "optimal"), by_weight[1e-8])
    # options given are used as they are; for_scenario changes one and keeps the file's
    assert _same(invert(sc, "optimal", options=InversionOptions()), by_weight[1e-12])
    opts = InversionOptions.for_scenario(sc, tol=1e-11, input_weight=None)
    assert opts == InversionOptions(tol=1e-11, input_weight=1e-8)
    # Scenario.optimal_weights in Python is the file's key
    assert _same(invert(plain.replace(optimal_weights={"input_weight": 1e-8}), "optimal"), py)


def test_the_cli_options_override_the_file(tmp_path):
    text = SCENARIO.read_text().replace(
        'method = "optimal"', 'method = "optimal"\ninput_weight = 1e-8'
    )
    weighted = tmp_path / "weighted.toml"
    weighted.write_text(text)
    args = ["invert", "--method", "optimal", "--dt", str(H), "-q"]

    def run(name, *extra):
        assert main([*args, "--out", str(tmp_path / name), *extra]) == 0
        js = json.loads((tmp_path / name / "feedforward.json").read_text())
        return (tmp_path / name / "feedforward.csv").read_bytes(), js["weights"]

    file_csv, file_w = run("file", str(weighted))
    opt_csv, opt_w = run("option", str(SCENARIO), "--input-weight", "1e-8")
    assert file_csv == opt_csv and file_w == opt_w
    assert file_w["input_weight"] == 1e-8 and file_w["output_weight"] == 1.0
    # the option overrides the file's value: the inverse of the option's weight
    over_csv, over_w = run("over", str(weighted), "--input-weight", "1e-6")
    ref_csv, _ = run("ref", str(SCENARIO), "--set", "inversion.input_weight=1e-6")
    assert over_csv == ref_csv and over_w["input_weight"] == 1e-6
    assert over_csv != file_csv
    # --output-weight overrides too, and keeps the file's input weight
    _, out_w = run("out", str(weighted), "--output-weight", "2")
    assert out_w["output_weight"] == 2.0 and out_w["input_weight"] == 1e-8
    # the weights are the optimal method's: with another method, a usage error
    for method in ("stable", "forward"):
        bad = ["invert", str(SCENARIO), "--method", method, "--input-weight", "1e-8"]
        assert main([*bad, "--out", str(tmp_path / f"bad_{method}"), "-q"]) == 2
        assert not (tmp_path / f"bad_{method}").exists()


def test_run_records_the_weights_and_its_scenario_toml_reruns_them(tmp_path):
    out = tmp_path / "run"
    args = ["run", str(SCENARIO), "--dt", str(H), "--no-figure", "-q", "--backend", "vm"]
    assert main([*args, "--out", str(out), "--set", "inversion.input_weight=1e-6"]) == 0
    info = json.loads((out / "result.json").read_text())
    assert info["scenario"]["inversion"] == {"method": "optimal", "input_weight": 1e-6}
    ff = info["controller"]["feedforward"]
    assert ff["weights"]["input_weight"] == 1e-6 and ff["weights"]["output_weight"] == 1.0
    written = tomllib.loads((out / "scenario.toml").read_text())["inversion"]
    assert written == {"method": "optimal", "input_weight": 1e-6}
    again = load_scenario(out / "scenario.toml")
    assert dict(again.optimal_weights) == {"input_weight": 1e-6}
    # the loop's feedforward is that inverse: the same as track() in Python
    sc = _crane("inversion.input_weight=1e-6")
    res = track(sc)
    assert res.info["controller"]["feedforward"]["weights"]["input_weight"] == 1e-6
    u = np.loadtxt(out / "result.csv", delimiter=",", skiprows=1, usecols=16)
    assert np.allclose(u, res.u[:, 0], rtol=0, atol=1e-9)
    # without the keys the record is what it was
    assert load_scenario(SCENARIO).to_dict()["inversion"] == {"method": "optimal"}
    plain = tomllib.loads(scenario_to_toml(load_scenario(SCENARIO)))
    assert plain["inversion"] == {"method": "optimal"}


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["inversion.method=stable", "inversion.input_weight=1e-8"],
         r"inversion\.input_weight = 1e-08 is invalid; expected it only with method = "
         r"\"optimal\" \(the stable method has no cost to weight\)"),
        (["inversion.method=forward", "inversion.output_weight=2"],
         r"inversion\.output_weight = 2\.0 is invalid; expected it only with method = "
         r"\"optimal\" \(the forward method"),
        (["inversion.input_weight=0"],
         r"inversion\.input_weight = 0 is invalid; expected a number greater than 0"),
        (["inversion.output_weight=-1"],
         r"inversion\.output_weight = -1 is invalid; expected a number greater than 0"),
        (["inversion.input_weight=nan"],
         r"inversion\.input_weight = nan is invalid; expected a finite number"),
    ],
)  # fmt: skip
def test_a_bad_weight_names_the_key_the_value_and_what_was_expected(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_scenario(SCENARIO, overrides)


def test_the_scenario_field_is_validated():
    sc = load_scenario(SCENARIO, ["inversion.input_weight=1e-8"])
    with pytest.raises(ConfigError, match=r"optimal_weights=\{'input_weight': 1e-08\} with "
                       r"inversion='stable': .* expected inversion=\"optimal\""):  # fmt: skip
        sc.replace(inversion="stable")
    with pytest.raises(ConfigError, match=r"optimal_weights=\{'r': 1\} is invalid; expected a "
                       "mapping with the keys output_weight, input_weight"):  # fmt: skip
        sc.replace(optimal_weights={"r": 1})
    with pytest.raises(ConfigError, match=r"optimal_weights\.output_weight=0 is invalid; "
                       "expected a number > 0"):  # fmt: skip
        sc.replace(optimal_weights={"output_weight": 0})
    assert sc.replace(inversion="stable", optimal_weights={}).inversion == "stable"
