"""The optimal-control inversion (``method = "optimal"``, docs/inversion.md) on the double
pendulum crane's 2 m move, where the forward step and the stable inverse cannot run at
h = 0.01 s: the growth of the exact rows that rules them out, the convergence of the
inputs as h halves, independent checks (the crane linearised at rest in closed form, the
plant under the feedforward alone, the stable inverse where both apply), the closed loop
on both plants, and the method's options and commands."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from servoctc import ConfigError, ConvergenceError, Reference, smoothstep
from servoctc.cli import main
from servoctc.control.plant import BaumgartePlant
from servoctc.inversion import InversionOptions, invert, step_growth, track
from servoctc.scenario.files import builtin_scenario, load_scenario
from tests.test_high_index import _linear_flat  # the crane linearised at rest, in closed form
from tests.test_inversion import cart_pole_tip  # a task non-minimum phase at rest

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "double_pendulum_crane_stable.toml"
STEPS = (0.02, 0.01, 0.005)


@pytest.fixture(scope="module")
def crane():
    return load_scenario(SCENARIO).replace(backend="vm")


@pytest.fixture(scope="module")
def runs(crane):
    return {h: invert(crane, "optimal", h=h) for h in STEPS}


def _order(hs, errs):
    return float(np.polyfit(np.log(hs), np.log(errs), 1)[0])


def test_the_scenario_file():
    sc = load_scenario(SCENARIO)
    assert sc.inversion == "optimal" and sc.h == 0.01 and sc.t_final == 8.0
    assert sc.model.name == "double_pendulum_crane"
    assert builtin_scenario("double_pendulum_crane_stable").inversion == "optimal"
    # the shipped forward scenario is unchanged: the paper's step at h = 0.04 s
    old = load_scenario(ROOT / "scenarios" / "double_pendulum_crane.toml")
    assert old.inversion == "forward" and old.h == 0.04


@pytest.mark.slow
def test_the_exact_rows_amplify_beyond_double_precision(crane, runs):
    """Along the inverse, the one-step maps of the exact rows of eq. (8) have a spectral
    radius above 1 in the middle of the move (the zeros that appear in motion), and
    their product grows by exp(17.5) at h = 0.04 s (the forward step runs) but beyond
    1/eps from h = 0.02 s (it fails); the growth rises as h falls."""
    coarse = invert(crane, "optimal", h=0.04)
    windows = {}
    for h, ff in [(0.04, coarse), *runs.items()]:
        g = step_growth(crane.model, ff)
        windows[h] = g.window
        assert 1.3 < g.radius.max() < 1.42, (h, g.radius.max())
        rest = (g.t < 0.5) | (g.t > 7.0)
        # flat at rest: Backward Euler's map is nilpotent (deadbeat); the eigenvalues of
        # its Jordan block of order 6 come out at about eps^(1/6) = 2.5e-3
        assert np.median(g.radius[rest]) < 5e-3 and g.radius[rest].max() < 0.1
    assert 16 < windows[0.04] < 19 < -np.log(np.finfo(float).eps) < 50 < windows[0.02]
    assert windows[0.02] < windows[0.01] < windows[0.005]
    with pytest.raises(ConvergenceError) as exc:
        invert(crane, "forward", h=0.01)
    # round-off grown beyond the step's reach: when depends on the round-off (2.39 s on
    # the compiled backend, 2.72 s on the VM), never before the move's first second
    assert 1.5 < exc.value.t < 3.5


@pytest.mark.slow
def test_the_inputs_converge_at_first_order(runs):
    """Four Newton steps at every h; the output error is the relaxation's, ~2.4e-9 m,
    whatever h; rest at both ends; F converges at first order (successive differences on
    the rows of the coarsest step)."""
    for h, ff in runs.items():
        assert ff.method == "optimal" and ff.status == "converged"
        assert ff.iterations == 4, h
        assert 2e-9 < ff.max_servo_error < 3e-9, (h, ff.max_servo_error)
        assert ff.boundary_residuals["end_rest"] < 1e-12
        assert ff.boundary_residuals["start_rest"] < 2e-6
        assert 9.45 < np.abs(ff.u).max() < 9.52
        assert ff.weights["input_weight"] == 1e-12 and ff.weights["output_weight"] == 1.0
    u = [runs[h].u[:: round(STEPS[0] / h), 0] for h in STEPS]
    d = [float(np.abs(u[0] - u[1]).max()), float(np.abs(u[1] - u[2]).max())]
    assert d[0] == pytest.approx(0.0905, rel=0.01) and d[1] == pytest.approx(0.0452, rel=0.01)
    assert np.log2(d[0] / d[1]) == pytest.approx(1.0, abs=0.01)
    # the move's pre-actuation: the regularisation's, a few mN before the move
    pre = np.abs(runs[0.01].u[runs[0.01].t < 0.45, 0]).max()
    assert 1e-3 < pre < 5e-3


@pytest.mark.slow
def test_the_plant_follows_the_feedforward_alone(crane, runs):
    """An independent check: the Baumgarte plant (RK4) from the inverse's state at t = 0
    under the feedforward alone, ``u_{i+1}`` held on ``[t_i, t_{i+1}]``, follows the load's
    path to Backward Euler's first-order error."""
    errs = []
    for h, ff in runs.items():
        plant = BaumgartePlant(crane.model, crane.baumgarte, substeps=1, backend="vm")
        q, v, err = ff.q[0].copy(), ff.qdot[0].copy(), 0.0
        for i in range(len(ff) - 1):
            q, v = plant.step(q, v, ff.u[i + 1], h)
            err = max(err, abs(q[3] - ff.p[i + 1, 0]))
        errs.append(err)
    assert errs[1] == pytest.approx(3.45e-3, rel=0.02)
    assert _order(STEPS, errs) == pytest.approx(1.0, abs=0.02)


@pytest.mark.slow
def test_a_small_move_against_the_crane_linearised_at_rest(crane):
    """On a 2 mm move the crane is linear: its flat inverse at rest in closed form. The
    optimal inverse converges to it at first order (1.87, 0.94, 0.47 % of max |F|),
    where the forward step is limited by the rounding of q at 0.005 s."""
    p = 0.002 * smoothstep(0.5, 6.5, order=6)
    small = crane.replace(reference=Reference({"x_load": p}), t_final=7.0)
    exact = _linear_flat(p)
    errs = []
    for h in STEPS:
        ff = invert(small, "optimal", h=h)
        ref = exact(ff.t)
        errs.append(float(np.abs(ff.u[:, 0] - ref).max() / np.abs(ref).max()))
        assert ff.max_servo_error < 3e-12
    assert errs[1] == pytest.approx(0.0094, rel=0.02)
    assert _order(STEPS, errs) == pytest.approx(1.0, abs=0.02)


def test_on_a_task_unstable_at_rest_it_agrees_with_the_stable_inverse():
    """The cart-pole's point beyond the centre of percussion: non-minimum phase at rest,
    3 s of room each side. The optimal inverse (rest imposed at both ends) and the stable
    inverse (split boundary conditions) are the same to 1e-5 of max |F|."""
    sc = cart_pole_tip()
    s, o = invert(sc, "stable"), invert(sc, "optimal")
    assert o.iterations == s.iterations == 4
    rel = np.abs(o.u - s.u).max() / np.abs(s.u).max()
    assert 1e-7 < rel < 1e-5
    assert o.max_servo_error < 1e-9
    assert o.pre_actuation[0] == pytest.approx(s.pre_actuation[0], abs=0.05)


@pytest.mark.slow
def test_the_closed_loop_on_both_plants(crane, runs):
    """Feedforward plus the time-varying LQR at h = 0.01 s from rest: the load follows to
    3.65 mm on the Baumgarte plant (the feedforward's first-order error), the same on
    MuJoCo; 7.3 mm at 0.02 s."""
    ff = runs[0.01]
    ref = crane.reference
    res = {}
    for kind in ("baumgarte", "mujoco"):
        pytest.importorskip("mujoco") if kind == "mujoco" else None
        sc = crane.replace(plant_kind=kind, backend="compiled")
        r = track(sc, ff)
        assert r.status == "success"
        res[kind] = float(np.abs(r.q[:, 3] - ref(r.t)[:, 0]).max())
    assert res["baumgarte"] == pytest.approx(3.645e-3, rel=0.01)
    assert res["mujoco"] == pytest.approx(res["baumgarte"], abs=1e-6)
    coarse = track(crane.replace(h=0.02), runs[0.02])
    err = float(np.abs(coarse.q[:, 3] - ref(coarse.t)[:, 0]).max())
    assert err == pytest.approx(7.315e-3, rel=0.01)


@pytest.mark.slow
def test_servoctc_run_and_invert(tmp_path):
    rc = main(["run", str(SCENARIO), "--out", str(tmp_path / "run"), "--no-figure", "-q"])
    assert rc == 0
    meta = json.loads((tmp_path / "run" / "result.json").read_text())
    ctrl = meta["controller"]
    assert ctrl["type"] == "TrackingLoop" and ctrl["loop"] == "compiled"
    ff = ctrl["feedforward"]
    assert ff["method"] == "optimal" and ff["h"] == 0.01 and ff["iterations"] == 4
    assert ff["weights"]["input_weight"] == 1e-12 and ff["max_servo_error"] < 3e-9
    assert meta["scenario"]["inversion"] == {"method": "optimal"}
    out = tmp_path / "ff"
    rc = main(["invert", str(SCENARIO), "--out", str(out), "-q"])  # the file's own method
    assert rc == 0
    js = json.loads((out / "feedforward.json").read_text())
    assert js["method"] == "optimal" and list(js)[-1] == "weights"
    forward_file = ROOT / "scenarios" / "two_mass_nmp.toml"  # method "forward": inverted stably
    assert main(["invert", str(forward_file), "--out", str(tmp_path / "nmp"), "-q"]) == 0
    assert json.loads((tmp_path / "nmp" / "feedforward.json").read_text())["method"] == "stable"
    import pandas as pd

    df = pd.read_csv(out / "feedforward.csv")
    assert len(df) == 801 and abs(df["u_F"]).max() == pytest.approx(9.4819, abs=1e-4)
    args = ["invert", str(SCENARIO), "--method", "optimal", "--dt", "0.04", "-q"]
    rc = main([*args, "--out", str(tmp_path / "w"), "--input-weight", "1e-8"])
    assert rc == 0
    js = json.loads((tmp_path / "w" / "feedforward.json").read_text())
    assert js["weights"]["input_weight"] == 1e-8 and js["max_servo_error"] > 1e-6
    assert main([*args, "--out", str(tmp_path / "x"), "--input-weight", "0"]) == 2


def test_options_and_method_names(crane):
    for key in ("input_weight", "output_weight"):
        for bad in (0.0, -1.0, float("nan")):
            with pytest.raises(ConfigError, match=rf"InversionOptions: {key}=.* is invalid"):
                InversionOptions(**{key: bad})
    with pytest.raises(ConfigError, match=r"method='optimum' is invalid; expected one of"):
        invert(crane, "optimum")
    with pytest.raises(ConfigError, match=r"inversion='optimum' is invalid"):
        crane.replace(inversion="optimum")
    # a larger input weight trades output error for smaller inputs, monotonically
    short = crane.replace(h=0.04)
    a = invert(short, "optimal", options=InversionOptions(input_weight=1e-8))
    b = invert(short, "optimal")
    assert a.max_servo_error > 100 * b.max_servo_error
    assert a.weights["cost"] > b.weights["cost"]
