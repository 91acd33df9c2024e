"""Scenario files: the shipped paper.toml is the paper scenario, overrides are typed, the
resolved scenario round-trips, results come as netCDF too, and malformed files give
messages that name the key, the value and what is expected."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from servoctc._core.errors import ConfigError
from servoctc.cases.acroboter_planar import AcroboterParameters, paper_scenario
from servoctc.scenario.files import (
    PROFILE_KINDS,
    ProfileSpecBase,
    ScenarioFileError,
    apply_overrides,
    build_profile,
    load_scenario,
    paper_spec,
    parse_override,
    register_profile,
    scenario_to_toml,
    source_of,
)
from servoctc.sweep import load_sweep
from tests.helpers import servoctc

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.toml"


def test_paper_toml_is_the_paper_scenario():
    assert tomllib.loads(PAPER.read_text()) == paper_spec()
    from_file, from_code = load_scenario(PAPER), paper_scenario()
    assert json.dumps(from_file.to_dict(), sort_keys=True) == json.dumps(
        from_code.to_dict(), sort_keys=True
    )
    for key in ("KP", "KD", "q0", "qd0", "qdot0", "yd0"):
        assert np.array_equal(getattr(from_file, key), getattr(from_code, key))
    t = np.linspace(0, 6, 1201)
    assert np.array_equal(from_file.reference(t), from_code.reference(t))  # bit for bit
    assert dict(from_file.plot_hints) == dict(from_code.plot_hints)


def test_the_parameter_schema_follows_the_dataclass():
    from dataclasses import fields

    from servoctc.scenario.files import AcroboterParametersSpec

    assert list(AcroboterParametersSpec.model_fields) == [
        f.name for f in fields(AcroboterParameters)
    ]
    assert AcroboterParametersSpec().model_dump() == {
        k: list(v) if isinstance(v, tuple) else v
        for k, v in AcroboterParameters().to_dict().items()
    }


@pytest.mark.slow
def test_run_of_paper_toml_equals_plain_run(tmp_path):
    a = servoctc("run", "--out", str(tmp_path / "a"), "-q", "--no-figure")
    b = servoctc("run", str(PAPER), "--out", str(tmp_path / "b"), "-q", "--no-figure")
    assert a.returncode == b.returncode == 0, a.stderr + b.stderr
    import pandas as pd

    ca, cb = (pd.read_csv(tmp_path / x / "result.csv") for x in "ab")
    assert list(ca.columns) == list(cb.columns) and len(ca) == 601
    timing = ["step_time_s"]  # wall-clock solve times are the only difference
    assert ca.drop(columns=timing).equals(cb.drop(columns=timing))
    ja, jb = (json.loads((tmp_path / x / "result.json").read_text()) for x in "ab")
    assert ja["scenario"] == jb["scenario"]
    # the written scenario.toml reproduces the run and reads back to the same spec
    assert (tmp_path / "b" / "scenario.toml").read_text() == (
        tmp_path / "a" / "scenario.toml"
    ).read_text()
    again = load_scenario(tmp_path / "b" / "scenario.toml")
    assert again.to_dict() == load_scenario(PAPER).to_dict()


def test_set_overrides_are_typed_and_recorded(tmp_path):
    assert parse_override("h=0.02") == (("h",), 0.02)
    assert parse_override("newton.max_iter=7") == (("newton", "max_iter"), 7)
    assert parse_override("model.parameters.inertia_about=first_point") == (
        ("model", "parameters", "inertia_about"),
        "first_point",
    )
    assert parse_override("gains.KD[2] = 11.5") == (("gains", "KD", 2), 11.5)
    assert parse_override("phases=[0, 1.5]") == (("phases",), [0, 1.5])
    s = load_scenario(
        PAPER,
        ["t_final=1.5", "gains.KP.x1=120", "model.parameters.m_su=10.5", "newton.tol=1e-9"],
    )
    assert s.t_final == 1.5 and s.KP[0, 0] == 120.0 and s.solver.tol == 1e-9
    assert s.parameters["m_su"] == 10.5
    toml = tomllib.loads(scenario_to_toml(s))
    assert toml["t_final"] == 1.5 and toml["gains"]["KP"]["x1"] == 120.0
    assert toml["model"]["parameters"]["m_su"] == 10.5
    with pytest.raises(ScenarioFileError, match=r"h = 'fast' is invalid; expected a number"):
        load_scenario(PAPER, ["h=fast"])
    with pytest.raises(ConfigError, match=r"expected key\.path=value"):
        load_scenario(PAPER, ["h"])
    with pytest.raises(ConfigError, match=r"index \[9\] is invalid; gains.KD is a list of 7"):
        apply_overrides({"gains": {"KD": [1.0] * 7}}, ["gains.KD[9]=1"])
    # a scenario changed in code is no longer the file's: no silent stale TOML
    assert source_of(s) is not None and source_of(s.replace(h=0.02)) is None


def test_cli_set_and_file_write_resolved_scenario_and_netcdf(tmp_path):
    import xarray as xr

    out = tmp_path / "r"
    p = servoctc(
        "run",
        str(PAPER),
        "--set",
        "t_final=0.3",
        "--set",
        "newton.jacobian=finite-difference",
        "--out",
        str(out),
        "-q",
        "--no-figure",
    )
    assert p.returncode == 0, p.stderr
    assert {f.name for f in out.iterdir()} == {
        "result.csv",
        "result.json",
        "result.nc",
        "scenario.toml",
    }
    sc = tomllib.loads((out / "scenario.toml").read_text())
    assert sc["t_final"] == 0.3 and sc["newton"]["jacobian"] == "finite-difference"
    ds = xr.load_dataset(out / "result.nc", engine="h5netcdf")
    import pandas as pd

    csv = pd.read_csv(out / "result.csv")
    assert ds.sizes["time"] == 31 and list(ds.coordinate.values) == list(sc["gains"]["KP"])
    assert np.array_equal(ds["u"].sel(input="F_1").values, csv["u_F_1"].to_numpy())
    assert np.array_equal(ds["q"].sel(coordinate="z3").values, csv["q_z3"].to_numpy())
    assert ds["u"].attrs["units"] == "N" and ds["time"].attrs["units"] == "s"
    assert ds.attrs["servoctc_version"] and ds.attrs["created"].startswith("20")
    assert json.loads(ds.attrs["scenario"])["t_final"] == 0.3


def test_to_xarray_labels_every_array(paper_result):
    ds = paper_result.to_xarray()
    assert ds["phis"].sel(output="z_SU").values.tolist() == paper_result.phis[:, 3].tolist()
    pos = ds["position"].sel(point="SU.O", axis="z").values
    assert np.array_equal(pos, paper_result.points["SU.O"][:, 1])
    assert ds["distance_error"].dims == ("time", "distance_constraint")
    assert json.loads(ds.attrs["counters"]) == paper_result.counters


def test_gains_file_and_gain_forms(tmp_path):
    (tmp_path / "paper.toml").write_text(PAPER.read_text())
    raw = tomllib.loads(PAPER.read_text())
    (tmp_path / "gains.toml").write_text(
        tomli_w.dumps({"KP": list(raw["gains"]["KP"].values()), "KD": 5.0})
    )
    raw["gains"] = {"file": "gains.toml"}
    (tmp_path / "g.toml").write_text(tomli_w.dumps(raw))
    s = load_scenario(tmp_path / "g.toml")
    assert np.array_equal(s.KP, paper_scenario().KP) and np.array_equal(s.KD, 5.0 * np.eye(7))
    resolved = tomllib.loads(scenario_to_toml(s))["gains"]
    assert "file" not in resolved and resolved["KD"] == [5.0] * 7  # read in, fully resolved
    M = np.arange(49.0).reshape(7, 7)
    s2 = load_scenario(PAPER, [("gains.KP", M.tolist())])
    assert np.array_equal(s2.KP, M)


def test_profile_kinds_register_with_one_function():
    from typing import Literal

    import casadi as ca

    from servoctc.trajectories import profile

    class StepSpec(ProfileSpecBase):
        kind: Literal["test_smoothstep"]
        t1: float
        t2: float
        height: float

    @register_profile("test_smoothstep", StepSpec)
    def _smooth(s):
        def fn(t):
            x = ca.fmin(ca.fmax((t - s.t1) / (s.t2 - s.t1), 0), 1)
            return s.height * (3 * x**2 - 2 * x**3)

        return profile(fn, "smoothstep")

    try:
        p = build_profile({"kind": "test_smoothstep", "t1": 1.0, "t2": 3.0, "height": 2.0})
        assert p(0.5) == 0.0 and p(2.0) == pytest.approx(1.0) and p(4.0) == pytest.approx(2.0)
        s = load_scenario(
            PAPER,
            [
                (
                    "trajectory.x_CU",
                    {"kind": "test_smoothstep", "t1": 3.0, "t2": 4.0, "height": 0.4},
                )
            ],
        )
        assert s.reference.profiles["x_CU"](3.5) == pytest.approx(0.2)
        with pytest.raises(ScenarioFileError, match=r"trajectory.x_CU.height: missing"):
            load_scenario(
                PAPER, [("trajectory.x_CU", {"kind": "test_smoothstep", "t1": 3.0, "t2": 4.0})]
            )
    finally:
        PROFILE_KINDS.pop("test_smoothstep")


def test_ramp_and_sum_profiles():
    r = build_profile({"kind": "ramp", "t1": 1.0, "t2": 3.0, "start": 2.0, "end": 1.0})
    assert r(0.0) == 2.0 and r(2.0) == pytest.approx(1.5) and r(5.0) == pytest.approx(1.0)
    # the paper's h_CC as a sum of a constant and a ramp equals the one-ramp form exactly
    s = build_profile(
        {"kind": "sum", "terms": [0.8, {"kind": "ramp", "t1": 2.0, "t2": 4.0, "rise": -0.2}]}
    )
    one = build_profile({"kind": "ramp", "t1": 2.0, "t2": 4.0, "start": 0.8, "rise": -0.2})
    t = np.linspace(0, 6, 601)
    assert np.allclose(s(t), one(t), rtol=0, atol=1e-15)
    assert one.text == "0.8 - 0.2*w(2, 4)"


# -- malformed files: (edit of the paper spec or raw text, expected message) -------------------
def _set(path, value):
    def edit(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value

    return edit


def _pop(*path):
    def edit(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        node.pop(path[-1])

    return edit


COORDS = "['x1', 'x2', 'z2', 'x3', 'z3', 'x4', 'z4']"

BAD_SCENARIOS = [
    ("unknown key", _set(["speed"], 1), "speed: unknown key; expected one of name, model,"),
    ("h wrong type", _set(["h"], "fast"), "h = 'fast' is invalid; expected a number"),
    (
        "t_final zero",
        _set(["t_final"], 0.0),
        "t_final = 0.0 is invalid; expected a number greater than 0",
    ),
    ("t_final negative", _set(["t_final"], -6.0), "t_final = -6.0 is invalid"),
    ("t_final a list", _set(["t_final"], [6.0]), "t_final = [6.0] is invalid; expected a number"),
    ("h infinite", _set(["h"], float("inf")), "h = inf is invalid; expected a finite number"),
    (
        "negative mass",
        _set(["model", "parameters", "m_su"], -1.0),
        "model.parameters.m_su = -1.0 is invalid; expected a number greater than 0",
    ),
    (
        "unknown parameter",
        _set(["model", "parameters", "mass"], 3.0),
        "model.parameters.mass: unknown key; expected one of m_cu, m_cc, m_su, L34",
    ),
    (
        "unknown model",
        _set(["model", "name"], "quadcopter"),
        "model.name = 'quadcopter' is invalid; expected one of 'acroboter_planar'",
    ),
    (
        "model name and file",
        _set(["model", "file"], "x.toml"),
        "model: expected exactly one of 'name' (a built-in model) and 'file'",
    ),
    (
        "model file missing",
        lambda d: d.update(model={"file": "robot.toml"}),
        "model.file = 'robot.toml' is invalid; expected a model file (TOML, see docs/models.md); ",
    ),
    (
        "model name list",
        lambda d: d.update(model={"name": "quadcopter"}),
        "model.name = 'quadcopter' is invalid; expected one of 'acroboter_planar', "
        "'acroboter_spatial', 'acroboter_spatial_6fans', 'cart_pole', 'crane', ",
    ),
    (
        "file model unknown parameter",
        lambda d: d.update(model={"name": "crane", "parameters": {"m_su": 9.3}}),
        "model.parameters.m_su: unknown parameter; expected one of m_cart, m_load, g (the "
        "[parameters] of the built-in model 'crane')",
    ),
    (
        "file model parameter not a number",
        lambda d: d.update(model={"name": "cart_pole", "parameters": {"L": "long"}}),
        "model.parameters.L = 'long' is invalid; expected a finite number",
    ),
    (
        "file model parameter a boolean",
        lambda d: d.update(model={"name": "cart_pole", "parameters": {"g": True}}),
        "model.parameters.g = True is invalid; expected a finite number",
    ),
    (
        "file model parameter invalid for the model",
        lambda d: d.update(model={"name": "two_link_arm", "parameters": {"m2": -1.5}}),
        "model.parameters = {'m2': -1.5} is invalid; expected parameters giving a valid model; ",
    ),
    (
        "file model with the ACROBOTER's trajectory",
        lambda d: d.update(model={"name": "crane"}),
        "trajectory.x_CU: unknown output; the model's outputs are ['x_load', 'z_load']",
    ),
    (
        "vector of 2",
        _set(["model", "parameters", "r_C"], [0.2]),
        "model.parameters.r_C = [0.2] is invalid; expected at least 2 entries, got 1",
    ),
    (
        "gain diagonal too short",
        _set(["gains", "KP"], [1.0, 2.0, 3.0]),
        "gains.KP = [1.0, 2.0, 3.0] is invalid; expected a number, 7 numbers (diagonal)",
    ),
    (
        "gain matrix wrong shape",
        _set(["gains", "KD"], [[1.0, 2.0], [3.0, 4.0]]),
        "a 7x7 matrix; got shape (2, 2)",
    ),
    (
        "gain table missing coordinates",
        _set(["gains", "KP"], {"x1": 1.0}),
        f"expected one entry per coordinate {COORDS} (missing ['x2', 'z2'",
    ),
    ("gain missing", _pop("gains", "KD"), "gains: expected both 'KP' and 'KD' (or 'file')"),
    (
        "gains file missing",
        lambda d: d.update(gains={"file": "nope.toml"}),
        "gains.file = 'nope.toml' is invalid; expected a TOML file with KP and KD",
    ),
    (
        "q0 wrong length",
        _set(["initial_state", "q0"], [0.0, 0.0, 0.0]),
        f"initial_state.q0 = [0.0, 0.0, 0.0] is invalid; expected 7 numbers (one per coordinate "
        f"{COORDS}), got 3",
    ),
    ("q0 missing", _pop("initial_state", "q0"), "initial_state.q0: missing; this key is required"),
    (
        "q0 unknown coordinate",
        _set(["initial_state", "q0", "z9"], 0.0),
        "(unknown ['z9'])",
    ),
    (
        "q0 off the constraint",
        _set(["initial_state", "q0", "x4"], 0.5),
        "initial_state q0 violates geometric constraint 'SU.length'",
    ),
    (
        "unknown profile kind",
        _set(["trajectory", "x_CU", "kind"], "spline"),
        "trajectory.x_CU.kind = 'spline' is invalid; expected one of 'constant', 'ramp', "
        "'quintic', 'blended_ramp', 'smoothstep', 'sum', 'table'",
    ),
    (
        "smoothstep without order",
        _set(["trajectory", "x_CU"], {"kind": "smoothstep", "t1": 3.0, "t2": 4.0, "rise": 0.4}),
        "trajectory.x_CU.order: missing; this key is required",
    ),
    (
        "smoothstep order too high",
        _set(
            ["trajectory", "x_CU"],
            {"kind": "smoothstep", "t1": 3.0, "t2": 4.0, "order": 11, "rise": 0.4},
        ),
        "trajectory.x_CU.order = 11 is invalid; expected a number less than or equal to 10",
    ),
    (
        "smoothstep order not an integer",
        _set(
            ["trajectory", "x_CU"],
            {"kind": "smoothstep", "t1": 3.0, "t2": 4.0, "order": 4.0, "rise": 0.4},
        ),
        "trajectory.x_CU.order = 4.0 is invalid; expected an integer",
    ),
    (
        "quintic t2 before t1",
        _set(["trajectory", "x_CU"], {"kind": "quintic", "t1": 3.0, "t2": 2.0, "rise": 0.4}),
        "trajectory.x_CU: expected t2 > t1, got t1=3.0, t2=2.0",
    ),
    (
        "blended_ramp blend too long",
        _set(
            ["trajectory", "x_CU"],
            {"kind": "blended_ramp", "t1": 3.0, "t2": 4.0, "blend": 1.5, "rise": 0.4},
        ),
        "trajectory.x_CU: expected 0 < blend <= t2 - t1 = 1, got blend=1.5",
    ),
    (
        "blended_ramp blend zero",
        _set(
            ["trajectory", "x_CU"],
            {"kind": "blended_ramp", "t1": 3.0, "t2": 4.0, "blend": 0.0, "rise": 0.4},
        ),
        "trajectory.x_CU.blend = 0.0 is invalid; expected a number greater than 0",
    ),
    (
        "quintic unknown key",
        _set(["trajectory", "x_CU"], {"kind": "quintic", "t1": 3.0, "t2": 4.0, "blend": 0.2}),
        "trajectory.x_CU.blend: unknown key; expected one of kind, t1, t2, start, rise, end",
    ),
    (
        "ramp t2 before t1",
        _set(["trajectory", "x_CU", "t2"], 1.0),
        "trajectory.x_CU: expected t2 > t1, got t1=3.0, t2=1.0",
    ),
    (
        "ramp rise and end",
        _set(["trajectory", "x_CU", "end"], 1.0),
        "trajectory.x_CU: expected exactly one of 'rise' and 'end'",
    ),
    (
        "ramp unknown key",
        _set(["trajectory", "x_CU", "duration"], 1.0),
        "trajectory.x_CU.duration: unknown key; expected one of kind, t1, t2, start, rise, end",
    ),
    (
        "profile wrong type",
        _set(["trajectory", "dz_SU"], "zero"),
        "trajectory.dz_SU = 'zero' is invalid; expected a number or a table",
    ),
    ("output without profile", _pop("trajectory", "dz_SU"), "no profile for output(s) ['dz_SU']"),
    (
        "profile for unknown output",
        _set(["trajectory", "z_CC"], 0.0),
        "trajectory.z_CC: unknown output; the model's outputs are ['x_CU', 'h_CC'",
    ),
    (
        "unknown jacobian",
        _set(["newton", "jacobian"], "broyden"),
        "newton.jacobian = 'broyden' is invalid; expected 'exact' or 'finite-difference'",
    ),
    (
        "max_iter not an integer",
        _set(["newton", "max_iter"], 2.5),
        "newton.max_iter = 2.5 is invalid; expected an integer",
    ),
    (
        "negative Baumgarte",
        _set(["plant", "baumgarte", "alpha"], -1.0),
        "plant.baumgarte.alpha = -1.0 is invalid; expected a number greater than or equal to 0",
    ),
    (
        "input limits: unknown key",
        _set(["input_limits"], {"F_1": [0.0, 100.0]}),
        "input_limits.F_1: unknown key",
    ),
    (
        "input limits: unknown input",
        _set(["input_limits"], {"max_abs": {"F_X": 10.0}}),
        "input_limits.max_abs.F_X: unknown input; the model's inputs are",
    ),
    (
        "input limits: bad mode",
        _set(["input_limits"], {"on_violation": "warn"}),
        "input_limits.on_violation = 'warn' is invalid",
    ),
    (
        "phases not increasing",
        _set(["phases"], [0.0, 4.0, 2.0]),
        "phases = [0.0, 4.0, 2.0] is invalid; expected increasing phase boundaries",
    ),
    ("name wrong type", _set(["name"], 3), "name = 3 is invalid; expected a string"),
]


@pytest.mark.parametrize(
    ("edit", "message"), [c[1:] for c in BAD_SCENARIOS], ids=[c[0] for c in BAD_SCENARIOS]
)
def test_malformed_scenario_files(tmp_path, edit, message):
    raw = paper_spec()
    edit(raw)
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(raw))
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    text = str(info.value)
    assert message in text
    assert text.startswith(str(path))


BASE = 'base = "paper.toml"\n'
BAD_SWEEPS = [
    ("no base", "seed = 1\n", "base: missing; this key is required"),
    ("unknown key", BASE + "grids = {}\n", "grids: unknown key; expected one of name, base"),
    ("empty grid", BASE + "[grid]\nh = []\n", "grid.h = [] is invalid; expected a non-empty"),
    ("grid not a list", BASE + "[grid]\nh = 0.01\n", "grid.h = 0.01 is invalid; expected a list"),
    (
        "range num and step",
        BASE + "[grid]\nh = { start = 0.01, stop = 0.02, num = 2, step = 0.01 }\n",
        "grid.h: expected exactly one of 'num' and 'step'",
    ),
    (
        "unknown distribution",
        BASE + '[draws]\nh = { dist = "lognormal", mean = 0.0, std = 1.0 }\n',
        "draws.h.dist = 'lognormal' is invalid; expected 'uniform' or 'normal'",
    ),
    (
        "uniform without high",
        BASE + '[draws]\nh = { dist = "uniform", low = 0.0 }\n',
        "draws.h: expected 'low' and 'high' (and no mean/std) for dist = 'uniform'",
    ),
    (
        "negative std",
        BASE + '[draws]\nh = { dist = "normal", mean = 0.0, std = -1.0 }\n',
        "draws.h.std = -1.0 is invalid; expected a number greater than or equal to 0",
    ),
    ("samples zero", BASE + "samples = 0\n", "samples = 0 is invalid"),
    ("samples without draws", BASE + "samples = 5\n", "expected 1 without [draws]"),
    (
        "unknown scenario key",
        BASE + "[grid]\nnewton.tolerance = [1e-8, 1e-10]\n",
        "newton.tolerance: unknown key; expected one of tol, max_iter, jacobian, fd_step, "
        "linear_solver",
    ),
    (
        "relative draw of a string",
        BASE + '[draws]\nmodel.name = { dist = "normal", mean = 0.0, std = 1.0, '
        'mode = "relative" }\n',
        "draws.model.name.mode: expected a number at model.name",
    ),
    ("missing base file", 'base = "missing.toml"\n', "no such base scenario file"),
    (
        "grid and draw on one key",
        BASE + '[grid]\nh = [0.01]\n[draws]\nh = { dist = "normal", mean = 0.0, std = 1.0 }\n',
        "draws.h: is also a grid axis",
    ),
    ("negative seed", BASE + "seed = -1\n", "seed = -1 is invalid"),
    (
        "bad trajectory selection",
        BASE + '[store]\ntrajectories = "some"\n',
        "store.trajectories = 'some' is invalid; expected a list or 'none', 'all' or 'failed'",
    ),
    ("bad key path", BASE + '[grid]\n"gains..KP" = [1.0]\n', "key path 'gains..KP' is invalid"),
    ("not TOML", BASE + "[grid\n", "not valid TOML"),
]


@pytest.mark.parametrize(
    ("text", "message"), [c[1:] for c in BAD_SWEEPS], ids=[c[0] for c in BAD_SWEEPS]
)
def test_malformed_sweep_files(tmp_path, text, message):
    (tmp_path / "paper.toml").write_text(PAPER.read_text())
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    with pytest.raises(ScenarioFileError) as info:
        load_sweep(path)
    assert message in str(info.value)


def test_cli_prints_one_line_per_error_and_exits_2(tmp_path):
    raw = paper_spec()
    raw["h"] = -1.0
    raw["newton"]["bogus"] = 1
    raw["initial_state"]["q0"] = [0.0]
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(raw))
    p = servoctc("run", str(path), "--out", str(tmp_path / "o"))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert lines == [
        f"servoctc: error: {path}: h = -1.0 is invalid; expected a number greater than 0",
        f"servoctc: error: {path}: newton.bogus: unknown key; expected one of tol, max_iter, "
        "jacobian, fd_step, linear_solver, min_iter",
    ]
    missing = servoctc("run", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o"))
    assert missing.returncode == 2
    assert (
        missing.stderr.strip()
        == f"servoctc: error: {tmp_path / 'none.toml'}: no such scenario file"
    )
    badset = servoctc("run", "--set", "model.parameters.m_cc=-0.5", "--out", str(tmp_path / "o"))
    assert badset.returncode == 2
    assert "model.parameters.m_cc = -0.5 is invalid; expected a number greater than 0" in (
        badset.stderr
    )


def test_input_limits_from_the_file_apply_to_the_run(tmp_path):
    """``[input_limits]`` becomes the scenario's InputLimits: recorded, round-tripped by the
    resolved TOML, and a raising limit stops the run at the ramp's kink (t = 4 s)."""
    from servoctc.simulation.limits import InputLimitError, InputLimits

    raw = paper_spec()
    raw["t_final"] = 4.5
    raw["input_limits"] = {"min_tension": 0.0, "max_abs": {"F_T": 500.0}}
    path = tmp_path / "lim.toml"
    path.write_text(tomli_w.dumps(raw))
    sc = load_scenario(path)
    assert sc.limits == InputLimits(min_tension=0.0, max_abs={"F_T": 500.0})
    res = sc.run()
    assert set(res.info["input_limits"]["violations"]) == {"F_1", "F_2", "F_3"}
    again = tmp_path / "again.toml"
    again.write_text(scenario_to_toml(sc))
    assert load_scenario(again).limits == sc.limits
    with pytest.raises(InputLimitError, match=r"'F_1' = -10\d\.\d+ N at t = 4 s"):
        load_scenario(path, ["input_limits.on_violation=raise"]).run()
