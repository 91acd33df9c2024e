"""The delay and lag margins (issue 27): the augmented linear map against the closed-loop
map, the position of a delay in the loop, and against the nonlinear loop simulated with
the delay and the lag.

Numbers (h = 0.01 s, the paper's gains, pose "start"): the radius with K = 0, 1, 2
samples of delay is 0.999838, 0.999968, 1.000090, so the predicted delay margin is 1
sample; simulated, the run with K = 2 grows (its connector swing) and K = 1 decays.
A first-order lag on every input is stable up to tau = 0.2792 s (the radius crosses 1
between 0.27 and 0.28 s); simulated over 200 s, 0.27 s decays and 0.28 s grows."""

from __future__ import annotations

import json

import numpy as np
import pytest

from servoctc.analysis import analyze
from servoctc.analysis.delay import (
    analyze_delay,
    delay_margin,
    grows,
    lag_margin,
    linearise,
    simulate_at_pose,
    simulated_delay_margin,
    simulated_lag_margin,
)
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.control.realism import ActuatorOptions, SensorOptions
from tests.helpers import servoctc


@pytest.fixture(scope="module")
def paper():
    return paper_scenario()


@pytest.fixture(scope="module")
def paper_start(paper):
    return linearise(paper, "start")


@pytest.fixture(scope="module")
def spatial():
    from servoctc.scenario.files import load_scenario

    return load_scenario("scenarios/spatial.toml")


@pytest.mark.parametrize("pose", ["start", "final"])
def test_without_delay_the_radius_is_the_closed_loop_maps(paper, pose):
    """K = 0, no dead time, no lag: the augmented map's radius is analyze()'s, whose
    Jacobian is the ClosedLoopMap's (an independent assembly of the same derivatives)."""
    lin = linearise(paper, pose)
    assert abs(lin.radius() - analyze(paper, pose).spectral_radius) < 1e-12
    # a lag of zero adds no state; a tiny lag changes the radius continuously
    assert lin.matrix(time_constant=0.0).shape == (28, 28)
    assert abs(lin.radius(time_constant=1e-6) - lin.radius()) < 1e-6


def test_a_delay_anywhere_in_the_loop_has_the_same_spectrum(paper_start):
    """The loop is one feedback loop of two linear systems, so K samples of delay give the
    same non-zero eigenvalues whether the sensor or the actuator holds them: the
    measurement delay's radius equals the dead time's (to round-off), and the spectra
    agree eigenvalue by eigenvalue away from zero (the two maps differ in size: 2n K
    against l K states of the delay line)."""
    for K in (1, 2, 3):
        a = np.linalg.eigvals(paper_start.matrix(delay=K))
        b = np.linalg.eigvals(paper_start.matrix(dead_time=K))
        # the 17 largest (|mu| > 0.6 here); the zero eigenvalues of the delay lines are
        # defective and come out of round-off at ~1e-4, so they are not compared
        big_a, big_b = (np.sort(np.abs(x))[::-1][:17] for x in (a, b))
        assert big_a[-1] > 0.05
        assert np.abs(big_a - big_b).max() < 1e-9
        assert abs(paper_start.radius(delay=K) - paper_start.radius(dead_time=K)) < 1e-10


def test_paper_delay_margin_predicted_and_simulated(paper, paper_start):
    """Predicted: 1 sample (radius 0.999968 at K = 1, 1.000090 at K = 2). Simulated (task
    frozen at the start pose, 40 s): the run with K = 2 grows, K <= 1 do not; the two
    agree (the issue asks within one sample)."""
    r = [paper_start.radius(K) for K in range(3)]
    assert r[1] < 1.0 < r[2]
    assert abs(r[0] - 0.999838) < 1e-6 and abs(r[2] - 1.000090) < 2e-6
    assert delay_margin(paper, "start", linearisation=paper_start) == 1
    assert simulated_delay_margin(paper, "start", max_delay=4) == 1
    # the final pose is unstable already without delay (spectral radius 1.0047)
    assert delay_margin(paper, "final") is None


def test_paper_lag_margin_predicted_and_simulated(paper, paper_start):
    """A lag on every input: predicted margin 0.2792 s (scan and bisection); simulated
    over 200 s the runs with 0.26 and 0.27 s decay, 0.28 s grows: within one 10 ms step
    of the prediction."""
    tau = lag_margin(paper, "start", tau_max=0.5, linearisation=paper_start)
    assert 0.279 < tau < 0.2795
    assert paper_start.radius(time_constant=tau) < 1.0
    assert paper_start.radius(time_constant=tau * 1.002) > 1.0
    sim = simulated_lag_margin(paper, "start", taus=[0.26, 0.27, 0.28, 0.29], t_final=200.0)
    assert sim == 0.27 and abs(sim - tau) < 0.01


def test_spatial_delay_margin_predicted_and_simulated(spatial):
    """The spatial scenario with its LQR gains: radius 0.993551, 0.992320, 1.038205 for
    K = 0, 1, 2: margin 1 sample, and the simulated runs agree (K = 2 diverges)."""
    lin = linearise(spatial, "start")
    assert lin.radius(1) < 1.0 < 1.03 < lin.radius(2)
    assert delay_margin(spatial, "start", max_delay=5, linearisation=lin) == 1
    assert simulated_delay_margin(spatial, "start", max_delay=3) == 1
    # the lag margin of all inputs (19.4 ms) against runs at 19 ms (decays) and 20 ms
    tau = lag_margin(spatial, "start", tau_max=0.1, linearisation=lin)
    assert 0.019 < tau < 0.0195
    assert not grows(simulate_at_pose(spatial, actuators=ActuatorOptions(time_constant=0.019)))
    assert grows(simulate_at_pose(spatial, actuators=ActuatorOptions(time_constant=0.02)))


@pytest.mark.parametrize("K", [3, 4])
def test_simulated_growth_matches_the_predicted_radius(paper, paper_start, K):
    """Beyond the margin the nonlinear loop diverges at the predicted rate: from a
    disturbance of 1e-7 m, the growth per step of the deviation from 1e-6 to 1e-3 m
    (envelopes over 20 steps) is the radius 1.02538 (K = 3) and 1.06125 (K = 4) to 0.1 %."""
    run = simulate_at_pose(paper, sensor=SensorOptions(delay_steps=K), excite=1e-7, t_final=8.0)
    assert grows(run)
    E = np.max(np.abs(run.q - paper_start.equilibrium.q), axis=1)
    i0, i1 = int(np.argmax(E > 1e-6)), int(np.argmax(E > 1e-3))
    assert i1 > i0 + 100
    a, b = E[i0 : i0 + 20].max(), E[i1 : i1 + 20].max()
    rate = (b / a) ** (1.0 / (i1 - i0))
    assert abs(rate - paper_start.radius(K)) < 1e-3 * paper_start.radius(K)


def test_analyze_delay_record_and_errors(paper, paper_start):
    d = analyze_delay(paper, delay=2, time_constant={"F_T": 0.05}, linearisation=paper_start)
    assert d.delay_steps == 2 and d.time_constant == {"F_T": 0.05}
    assert d.size == 28 + 2 * 14 + 1 and not d.stable
    # the size without the matrix: the states of the matrix, for every kind of state
    for K, k, tau in ((0, 0, 0.0), (2, 0, {"F_T": 0.05}), (1, 3, 0.02), (0, 2, {"F_1": 0.1})):
        assert paper_start.size(K, k, tau) == paper_start.matrix(K, k, tau).shape[0]
    assert set(d.to_dict()) >= {"pose", "delay_steps", "spectral_radius", "stable", "states"}
    from servoctc import ConfigError

    with pytest.raises(ConfigError, match="delay"):
        paper_start.matrix(delay=-1)
    with pytest.raises(ConfigError, match="F_X"):
        paper_start.matrix(time_constant={"F_X": 0.1})


def test_cli_analyze_delay_margin_json():
    r = servoctc("analyze", "--delay-margin", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["delay_margin_steps"] == 1 and d["delay_steps"] == 0
    r = servoctc("analyze", "--delay", "2", "--json", "--strict")
    assert r.returncode == 1 and json.loads(r.stdout)["spectral_radius"] > 1.0
    r = servoctc("analyze", "--lag", "F_T=0.1", "--lag-margin", "--lag-inputs", "F_T")
    assert r.returncode == 0 and "lag margin (F_T)" in r.stdout


def test_cli_analyze_takes_the_scenarios_sensor_delay(tmp_path):
    """A scenario with [sensor] delay_steps = 2: analyze reports the loop with that delay
    (the radius of --delay 2 on the scenario without the sensor); --delay 0 the loop
    without it."""
    from servoctc.scenario.files import load_scenario, scenario_to_toml

    path = tmp_path / "delayed.toml"
    path.write_text(scenario_to_toml(load_scenario(None, ["sensor.delay_steps=2"])))
    own = json.loads(servoctc("analyze", str(path), "--json").stdout)
    given = json.loads(servoctc("analyze", "--delay", "2", "--json").stdout)
    assert own["delay_steps"] == 2 and own["spectral_radius"] == given["spectral_radius"] > 1
    plain = servoctc("analyze", "--json").stdout
    zero = servoctc("analyze", str(path), "--delay", "0", "--json").stdout
    assert json.loads(zero)["spectral_radius"] == json.loads(plain)["spectral_radius"] < 1
    r = servoctc("analyze", str(path), "--strict")
    assert r.returncode == 1 and "2 samples of delay" in r.stderr
