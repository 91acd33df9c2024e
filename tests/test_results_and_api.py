"""SimulationResult, trajectories, plotting and the API's keyword discipline."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest
from matplotlib.figure import Figure

import servoctc
from servoctc import Baumgarte, Newton, Reference, constant, ramp
from servoctc._core.errors import ConfigError, ModelError


def test_ramp_is_the_papers_modified_ramp():
    w = ramp(2, 4)
    t = np.array([0.0, 2.0, 2.5, 3.0, 4.0, 7.0])
    np.testing.assert_allclose(w(t), [0.0, 0.0, 0.25, 0.5, 1.0, 1.0])
    assert w(3.0) == 0.5
    dw = w.derivative()
    np.testing.assert_allclose(dw(np.array([1.0, 3.0, 5.0])), [0.0, 0.5, 0.0])
    p = 0.8 - 0.2 * w
    assert p(4.0) == pytest.approx(0.6)
    assert p.text == "0.8 - 0.2*w(2, 4)"
    with pytest.raises(ModelError, match="t2=1 must be greater than t1=2"):
        ramp(2, 1)


def test_reference_orders_by_model_outputs(paper_model):
    ref = Reference(
        {"dz_SU": 0.0, "x_CU": 0.4 * ramp(3, 4), "h_CC": constant(0.8), "x_SU": 0.0, "z_SU": -1.5}
    )
    r = ref.ordered_for(paper_model.output_names)
    assert r.names == paper_model.output_names
    np.testing.assert_allclose(r(3.5), [0.2, 0.8, 0.0, -1.5, 0.0])
    assert r(np.array([0.0, 4.0])).shape == (2, 5)
    with pytest.raises(ModelError, match=r"profile\(s\) for unknown output\(s\) \['yaw'\]"):
        Reference({**ref.profiles, "yaw": 0.0}).ordered_for(paper_model.output_names)


def test_result_frame_and_plots(paper_result):
    df = paper_result.to_pandas()
    # + pos_<point>_<x|z> of the 7 points and angle_SU
    assert df.shape == (601, 1 + 7 * 3 + 5 + 1 + 5 + 2 + 7 * 2 + 1)
    np.testing.assert_array_equal(df["newton_iters"].to_numpy(), paper_result.newton_iters)
    assert np.all(df["step_time_s"] > 0)
    for kind in ("overview", "motion", "figure3"):
        fig = paper_result.plot(kind)
        assert isinstance(fig, Figure) and len(fig.axes) == 4
    with pytest.raises(ValueError, match="kind='bode'"):
        paper_result.plot("bode")  # type: ignore[arg-type]
    # positions are carried for plotting without the model: O midway between P3 and P4
    P3, P4, O = (paper_result.points[k] for k in ("P3", "P4", "SU.O"))
    np.testing.assert_allclose(O, 0.5 * (P3 + P4), atol=1e-14)


def test_computation_modules_do_not_import_plotting():
    import subprocess
    import sys

    code = (
        "import sys, servoctc\nfrom servoctc.cases.acroboter_planar import paper_scenario\n"
        "paper_scenario(t_final=0.05).run()\n"
        "bad = [m for m in sys.modules if m.startswith('matplotlib')]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("cls", [Newton, Baumgarte])
def test_options_are_frozen_with_immutable_defaults(cls):
    obj = cls()
    assert dataclasses.is_dataclass(obj)
    with pytest.raises(dataclasses.FrozenInstanceError):
        obj.__setattr__(dataclasses.fields(cls)[0].name, 1.0)
    for f in dataclasses.fields(cls):
        assert f.default_factory is dataclasses.MISSING  # no mutable defaults
    with pytest.raises(TypeError):
        cls(unknown_keyword=1)


PUBLIC_CALLABLES = [
    servoctc.simulate,
    servoctc.ServoConstraintCTC,
    servoctc.BaumgartePlant,
    servoctc.Model,
    servoctc.Scenario,
]


@pytest.mark.parametrize("fn", PUBLIC_CALLABLES, ids=lambda f: f.__name__)
def test_public_api_rejects_unknown_keywords(fn):
    sig = inspect.signature(fn)
    assert not any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    with pytest.raises(TypeError, match="unexpected keyword"):
        fn(not_an_option=1)


@pytest.mark.parametrize("fn", PUBLIC_CALLABLES, ids=lambda f: f.__name__)
def test_public_api_documents_its_parameters(fn):
    doc = inspect.getdoc(fn) or ""
    params = [p for p in inspect.signature(fn).parameters if p not in ("self",)]
    missing = [p for p in params if p not in doc]
    assert not missing, f"{fn.__name__} does not document {missing}"


def test_reprs_are_one_line_summaries(paper_result):
    from servoctc.cases.acroboter_planar import paper_scenario

    r = repr(paper_result)
    assert r.startswith("SimulationResult(status='success', rows=601, h=0.01, t_final=6")
    assert "newton_iterations=1006" in r and "\n" not in r and len(r) < 300
    assert repr(paper_scenario()) == (
        "Scenario('paper', model='acroboter_planar', h=0.01, t_final=6, jacobian='exact')"
    )


def test_profile_arithmetic_records_a_correct_formula():
    w = ramp(0, 1)
    cases = [
        (w / (w * 2), "w(0, 1)/(w(0, 1)*2)", 0.5),
        (1 / (1 + w), "1/(1 + w(0, 1))", 1 / 1.5),
        (2 - (w - 1), "2 - (w(0, 1) - 1)", 2.5),
        (-(w + 1), "-(w(0, 1) + 1)", -1.5),
        ((w + 1) * (w - 1), "(w(0, 1) + 1)*(w(0, 1) - 1)", -0.75),
        (w * np.float32(2), "w(0, 1)*2", 1.0),
    ]
    for p, text, value in cases:
        assert p.text == text
        assert p(0.5) == pytest.approx(value, rel=1e-15)
        # the recorded formula evaluates to the same number
        assert eval(text.replace("w(0, 1)", "0.5")) == pytest.approx(value, rel=1e-15)
    assert Reference({"x": np.int64(2)})(0.0)[0] == 2.0
    with pytest.raises(ModelError, match=r"build time functions with servoctc\.profile"):
        Reference({"x": lambda t: t})


def test_unconstrained_models_and_non_length_outputs_summarise_and_plot():
    import warnings

    import casadi as ca

    from servoctc import BaumgartePlant, ServoConstraintCTC
    from servoctc.elements import Coordinate, FunctionOutput, LinearDrive, Point, PointMass
    from servoctc.model.model import Model
    from servoctc.simulation import simulate

    def angle(kin):
        p = kin.position("P")
        return ca.atan2(p[1], p[0])

    md = Model(
        coordinates=("x", "z"),
        points=(Point("P", ("x", "z")),),
        bodies=(PointMass("m", "P", 1.0),),
        actuators=(LinearDrive("x"), LinearDrive("z")),
        outputs=(Coordinate("x"), FunctionOutput("phi", angle, "atan2(z, x)", unit="rad")),
    )
    ref = Reference({"x": 1.0, "phi": 0.1})
    ctrl = ServoConstraintCTC(md, KP=4.0, KD=4.0, h=0.01)
    q0 = [1.0, np.tan(0.1)]
    res = simulate(md, ctrl, BaumgartePlant(md), ref, t_final=0.5, q0=q0)
    s = res.summary()
    assert s["max_constraint_violation_m"] == 0.0 and s["max_constraint_residual"] == 0.0
    assert res.distance_error.shape == (51, 0) and res.distance_constraints == ()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = res.plot("overview")
    assert fig.axes[0].get_ylabel() == "servo error [output units]"
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["x (m)", "phi (rad)"]


def test_unilateral_inputs_have_one_answer(paper_model, paper_result, tmp_path):
    """Cables are the unilateral inputs: on the element class, the model and the result
    (also when read back from files, through the recorded model description)."""
    from servoctc.elements import Cable, LinearDrive, Thruster
    from servoctc.elements.actuators import unilateral_names
    from servoctc.output.io import load_run, write_run

    assert Cable.unilateral and not LinearDrive.unilateral and not Thruster.unilateral
    assert paper_model.unilateral_inputs == ("F_1", "F_2", "F_3")
    assert paper_result.unilateral_inputs == paper_model.unilateral_inputs
    assert unilateral_names(paper_model.describe()["actuators"]) == ("F_1", "F_2", "F_3")
    write_run(paper_result, tmp_path, figure=False)
    assert load_run(tmp_path).unilateral_inputs == ("F_1", "F_2", "F_3")


def test_run_info_is_typed_frozen_and_reads_as_the_former_dict(paper_result):
    from servoctc.simulation.result import RunInfo
    from servoctc.simulation.run_info import BatchPosition, RunError

    info = paper_result.info
    assert isinstance(info, RunInfo) and info.scenario["name"] == "paper"
    assert info.phases == (0.0, 2.0, 4.0) and info.model["name"] == "acroboter_planar"
    assert info.batch is None and info.error is None and info.input_limits is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        info.scenario = {}  # type: ignore[misc]
    # the deprecated mapping view: the keys that are set, values as the dict had them
    assert info["scenario"] is info.scenario and info["phases"] == [0.0, 2.0, 4.0]
    assert "batch" not in info and info.get("error") is None and set(info) == set(dict(info))
    legacy = {
        "model": {"name": "m", "actuators": [{"type": "Cable", "name": "T"}]},
        "phases": [0, 1.5],
        "batch": {"index": 3, "size": 5},
        "error": {"type": "ConvergenceError", "t": 0.5, "message": "diverged"},
        "loaded_from": {"path": "/x", "not_recorded": ["yd"]},
        "custom": {"anything": 1},
    }
    ri = RunInfo.from_mapping(legacy)
    assert ri.batch == BatchPosition(3, 5) and ri.error == RunError(
        "ConvergenceError", 0.5, "diverged"
    )
    assert ri.loaded_from.not_recorded == ("yd",) and ri.extra == {"custom": {"anything": 1}}
    assert ri.unilateral_inputs == ("T",)  # from the recorded model description
    assert dict(ri) == legacy and ri == legacy
    with pytest.raises(ConfigError, match="model='m' is invalid; expected a mapping"):
        RunInfo.from_mapping({"model": "m"})
    with pytest.raises(ConfigError, match=r"batch=\{'i': 1\} is invalid; expected the keys"):
        RunInfo.from_mapping({"batch": {"i": 1}})
    # a copy with a field replaced; writing into the view still works, deprecated
    failed = paper_result.with_info(error=RunError("SimulationError", 1.0, "nan"))
    assert failed.info.error.t == 1.0 and paper_result.info.error is None
    assert failed.q is paper_result.q and failed.info.scenario is info.scenario
    copy = dataclasses.replace(paper_result)
    with pytest.warns(DeprecationWarning, match="with_info"):
        copy.info["batch"] = {"index": 0, "size": 1}  # type: ignore[index]
    assert copy.info.batch == BatchPosition(0, 1)


def test_from_states_computes_the_derived_columns_as_a_run(paper_model, paper_result):
    from servoctc.cases.acroboter_planar import paper_scenario
    from servoctc.simulation.result import SimulationResult

    r = paper_result
    names = "t q qdot qd yd u lam_d newton_iters newton_residual step_time_s".split()
    states = {k: getattr(r, k) for k in names}
    back = SimulationResult.from_states(
        paper_model,
        reference=paper_scenario().reference,
        **states,
        counters=r.counters,
        info={k: v for k, v in r.info.items() if k not in ("model", "reference")},
    )
    for name in ("phi", "phis", "distance_error"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name), err_msg=name)
    for k in r.points:
        np.testing.assert_array_equal(back.points[k], r.points[k])
        np.testing.assert_array_equal(back.points_desired[k], r.points_desired[k])
    assert back.constraints == r.constraints and back.inputs == r.inputs
    assert back.info.model == r.info.model and back.info.reference == r.info.reference
    assert back.unilateral_inputs == ("F_1", "F_2", "F_3") and back.info.plant_model is None
    # recorded errors instead of a reference (a result read back from files); no rows
    again = SimulationResult.from_states(paper_model, **states, phi=r.phi, phis=r.phis)
    np.testing.assert_array_equal(again.phis, r.phis)
    empty = SimulationResult.from_states(
        paper_model, **{k: v[:0] for k, v in states.items()}, phis=r.phis[:0]
    )
    assert len(empty) == 0 and empty.phi.shape == (0, paper_model.m)
    assert empty.points["P3"].shape == (0, 2)
    with pytest.raises(ConfigError, match="give the servo errors phis or the reference"):
        SimulationResult.from_states(paper_model, **states)
