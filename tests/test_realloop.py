"""The real loop (issue 27): sensor, actuator dynamics and disturbances around a plant.

Every check compares with an independent result: a hand-written loop, the closed forms
of the lag and the derivative filter, hand-computed rate-limit and saturation sequences,
a pure-Python splitmix64, confidence bounds of the noise statistics, and a static
balance solved with the external force written into the equations by hand."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

import servoctc as sc
from servoctc import ConfigError
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.control.noise import normals, uniforms
from servoctc.control.realism import (
    ActuatorOptions,
    Actuators,
    DisturbanceOptions,
    Disturbances,
    ExternalForce,
    PayloadStep,
    Sensor,
    SensorOptions,
    payload_model,
    real_plant,
)

try:
    import mujoco  # noqa: F401

    HAVE_MUJOCO = True
except ImportError:  # pragma: no cover - the optional extra
    HAVE_MUJOCO = False


def _run(scenario, plant, t_final=None):
    T = scenario.t_final if t_final is None else t_final
    return sc.simulate(
        scenario.model,
        scenario.controller(),
        plant,
        scenario.reference,
        t_final=T,
        q0=scenario.q0,
        qd0=scenario.qd0,
    )


# -- the noise generator -------------------------------------------------------------------
def _splitmix_reference(seed: int, k: int) -> float:
    """normal(k) of the stream of ``seed`` with Python integers (independent of numpy)."""
    M = 2**64 - 1
    G = 0x9E3779B97F4A7C15

    def mix(z: int) -> int:
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M
        return z ^ (z >> 31)

    key = mix((seed + G) & M)
    b1, b2 = (mix((key + (c + 1) * G) & M) for c in (2 * k, 2 * k + 1))
    u1 = ((b1 >> 11) + 1) * 2.0**-53
    u2 = (b2 >> 11) * 2.0**-53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(6.283185307179586 * u2)


def test_normals_are_the_counter_based_stream():
    """normals(seed, start, count) is normal(k) of the module doc for each k, bit for bit
    (a pure-Python splitmix64 + Box-Muller), and a slice of the stream is the stream's."""
    for seed in (0, 1, 20100607, 2**63 - 1):
        x = normals(seed, 5, 40)
        ref = np.array([_splitmix_reference(seed, k) for k in range(5, 45)])
        assert np.array_equal(x, ref)
    assert np.array_equal(normals(7, 0, 100)[30:60], normals(7, 30, 30))
    assert not np.array_equal(normals(7, 0, 10), normals(8, 0, 10))
    u = uniforms(3, 20000)
    assert u.min() >= 0.0 and u.max() < 1.0 and abs(u.mean() - 0.5) < 3.3 / math.sqrt(12 * 2e4)


def test_noise_statistics_within_confidence_bounds():
    """A long run with noise on every coordinate: the injected noise q_meas - q, per
    coordinate (6001 samples), has sample mean and standard deviation within the 99.9 %
    bounds of N(0, s^2) (|mean| < 3.29 s / sqrt(N), |std / s - 1| < 3.29 / sqrt(2 N)),
    and is uncorrelated between coordinates and from one row to the next."""
    s = paper_scenario(t_final=60.0)
    std = {c: 1e-4 * (k + 1) for k, c in enumerate(s.model.coordinates)}
    noisy = Sensor(s.plant(), SensorOptions(noise_std=std, seed=11))
    # the plant at rest at its start pose (the desired start on the task), so a long run
    # stays bounded: the paper's loop is unstable at its final pose
    s0 = s.replace(
        reference=sc.Reference(dict(zip(s.model.output_names, s.model.g(s.qd0), strict=True)))
    )
    res = _run(s0.replace(q0=s.qd0), noisy)
    assert res.success and len(res) == 6001
    sigma = np.array(list(std.values()))
    e = (res.q_meas - res.q) / sigma
    N = e.shape[0]
    z = 3.29
    assert np.all(np.abs(e.mean(axis=0)) < z / math.sqrt(N))
    assert np.all(np.abs(e.std(axis=0, ddof=1) - 1.0) < z / math.sqrt(2 * N))
    C = np.corrcoef(e.T)
    assert np.abs(C - np.eye(len(sigma))).max() < z / math.sqrt(N)
    lag1 = [np.corrcoef(e[1:, k], e[:-1, k])[0, 1] for k in range(e.shape[1])]
    assert max(np.abs(lag1)) < z / math.sqrt(N)
    # the velocities are measured without noise here
    assert np.array_equal(res.qdot_meas, res.qdot)


def test_same_seed_same_run_other_seed_other_run():
    s = paper_scenario(t_final=1.0)
    opts = SensorOptions(noise_std=2e-4, velocity_noise_std=1e-3, seed=5)
    a = _run(s, Sensor(s.plant(), opts))
    b = _run(s, Sensor(s.plant(), opts))
    c = _run(s, Sensor(s.plant(), SensorOptions(noise_std=2e-4, velocity_noise_std=1e-3, seed=6)))
    for name in ("q", "qdot", "u", "q_meas", "qdot_meas"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert not np.array_equal(a.q_meas, c.q_meas)
    # the reading of row j is the true state plus the j-th block of the stream
    n = s.model.n
    Z = normals(5, 0, 2 * n * len(a)).reshape(len(a), 2 * n)
    assert np.array_equal(a.q_meas, a.q + 2e-4 * Z[:, :n])
    assert np.array_equal(a.qdot_meas, a.qdot + 1e-3 * Z[:, n:])


# -- the delay -----------------------------------------------------------------------------
@pytest.mark.parametrize("K", [1, 3])
def test_delay_shifts_the_measured_state_by_K_rows(K):
    """delay_steps = K: the controller's measurement at row i is the true state of row
    i - K (row 0 before t_K), exactly; and a hand-written loop, the controller fed the
    stored state of K rows earlier, gives the same run bit for bit."""
    s = paper_scenario(t_final=2.0)
    res = _run(s, Sensor(s.plant(), SensorOptions(delay_steps=K)))
    src = np.maximum(np.arange(len(res)) - K, 0)
    assert np.array_equal(res.q_meas, res.q[src])
    assert np.array_equal(res.qdot_meas, res.qdot[src])
    # an independent loop
    ctrl, plant = s.controller(), s.plant()
    loop = ctrl.loop(s.reference, s.qd0)
    q, v = s.q0.copy(), np.zeros(s.model.n)
    Q, V, U = [q], [v], []
    for i in range(len(res)):
        sol = loop.step(Q[max(i - K, 0)], V[max(i - K, 0)])
        U.append(sol.u)
        if i < len(res) - 1:
            q, v = plant.step(Q[i], V[i], sol.u, s.h)
            Q.append(q)
            V.append(v)
    assert np.array_equal(np.array(Q), res.q) and np.array_equal(np.array(U), res.u)
    # the CSV has the measured columns; the run without delay has none
    assert "q_meas_x1" in res.columns() and "u_applied_F_L" not in res.columns()
    plain = s.run()
    assert not any("meas" in c for c in plain.columns())


def test_quantisation_and_velocity_estimation_of_a_known_motion():
    """The sensor read on a known motion q(t) = a sin(w t) (per coordinate), fed row by
    row: quantised readings are d rint(q / d); the backward difference is exactly
    (r_j - r_{j-1}) / h and matches the derivative at the mid-step, a w cos(w (t_j -
    h/2)), within the midpoint rule's a w^3 h^2 / 24; the filtered derivative reaches the
    filter's steady-state response to the sinusoid, (1 - z^-1) / (tau (1 - z^-1) + h) at
    z = exp(i w h)."""
    md = paper_scenario().model
    h, w, a = 0.01, 2 * math.pi * 1.5, 0.02 * (1 + np.arange(md.n))
    t = np.arange(0, 4.0 + h / 2, h)
    Q = np.sin(w * t)[:, None] * a
    V = w * np.cos(w * t)[:, None] * a

    class Fixed:  # a plant that is never stepped
        model = md

        def step(self, q, qdot, u, h):  # pragma: no cover - not called
            raise AssertionError

    def read(opts):
        s = Sensor(Fixed(), opts)
        s.loop_start(Q[0], V[0], np.zeros(md.l), h, len(t) - 1)
        return np.array([s.measure(Q[j], V[j]) for j in range(len(t))])

    d = 1e-4
    R = read(SensorOptions(quantum=d, velocity="difference"))
    assert np.array_equal(R[:, 0], d * np.rint(Q / d))
    diff = read(SensorOptions(velocity="difference"))
    assert np.array_equal(diff[1:, 1], (Q[1:] - Q[:-1]) / h)
    assert np.array_equal(diff[0, 1], V[0])  # started at the true initial velocity
    mid = w * np.cos(w * (t[1:] - h / 2))[:, None] * a
    assert np.all(np.abs(diff[1:, 1] - mid) <= a * w**3 * h**2 / 24 * (1 + 1e-9) + 1e-15)
    tau = 0.05
    filt = read(SensorOptions(velocity="filter", filter_time_constant=tau))[:, 1]
    z = np.exp(1j * w * h)
    G = (1 - 1 / z) / (tau * (1 - 1 / z) + h)
    steady = np.real(G * a[None, :] * np.exp(1j * w * t)[:, None] / 1j)  # a sin(w t) in
    late = t > 3.0  # the transient decays as (tau / (tau + h))^j: 1e-24 after 300 rows
    assert np.abs(filt[late] - steady[late]).max() < 1e-12 * np.abs(steady).max()
    # the lag of the filter: its gain and phase against the continuous filter's
    assert abs(abs(G) - w / math.hypot(1, w * tau)) < 0.02 * abs(G)


# -- actuators -----------------------------------------------------------------------------
def _actuator(opts, u0, h=0.01, rows=50):
    md = paper_scenario().model

    class Null:
        model = md

        def step(self, q, qdot, u, h):  # pragma: no cover - not called
            raise AssertionError

    act = Actuators(Null(), opts)
    act.loop_start(np.zeros(md.n), np.zeros(md.n), u0, h, rows)
    return act


def test_lag_step_response_is_the_closed_form():
    """A unit step of the command through tau = 50 ms (the fan's lag): the outputs are the
    exact ZOH discretisation y_{i+1} = a y_i + (1 - a) with a = exp(-h / tau), i.e. the
    continuous response 1 - exp(-t_{i+1} / tau) at the sample times (to round-off); the
    inputs without a lag pass the command unchanged."""
    tau, h = 0.05, 0.01
    act = _actuator(ActuatorOptions(time_constant={"F_T": tau}), np.zeros(5), h)
    Y = np.array([act.actuate(np.ones(5)) for _ in range(40)])
    t_end = h * np.arange(1, 41)
    assert np.abs(Y[:, 4] - (1 - np.exp(-t_end / tau))).max() < 1e-15
    assert np.array_equal(Y[:, :4], np.ones((40, 4)))
    a = math.exp(-h / tau)
    y = 0.0
    for i in range(40):
        y = a * y + (1 - a) * 1.0
        assert Y[i, 4] == y


def test_rate_limit_saturation_and_dead_time_hand_computed():
    """F_L: rate limit 300 N/s (3 N per step of 10 ms) from 0 towards a command of 10 N:
    3, 6, 9, 10, 10; F_1 saturated at [5, 8] N under the commands 0, 2, 9, 7, 12 (start
    u0 = 6): 5, 5, 8, 7, 8; with a dead time of 2 steps everything acts on the command
    of two rows earlier (u0 before)."""
    opts = ActuatorOptions(rate_limit={"F_L": 300.0}, lower={"F_1": 5.0}, upper={"F_1": 8.0})
    u0 = np.array([0.0, 6.0, 0.0, 0.0, 0.0])
    cmd = [np.array([10.0, c, 1.0, 2.0, 3.0]) for c in (0.0, 2.0, 9.0, 7.0, 12.0)]
    act = _actuator(opts, u0)
    Y = np.array([act.actuate(c) for c in cmd])
    assert Y[:, 0].tolist() == [3.0, 6.0, 9.0, 10.0, 10.0]
    assert Y[:, 1].tolist() == [5.0, 5.0, 8.0, 7.0, 8.0]
    assert np.array_equal(Y[:, 2:], np.array([c[2:] for c in cmd]))
    dead = _actuator(ActuatorOptions(dead_time_steps=2), u0)
    D = np.array([dead.actuate(c) for c in cmd])
    assert np.array_equal(D, np.array([u0, u0, cmd[0], cmd[1], cmd[2]]))


def test_actuators_in_the_loop_record_commanded_and_applied():
    """In a run, u is the command and u_applied the lag's output of it, row by row; the
    plant moves under the applied input (a hand loop with the same lag agrees exactly)."""
    s = paper_scenario(t_final=1.0)
    tau = {"F_T": 0.08, "F_1": 0.03}
    res = _run(s, Actuators(s.plant(), ActuatorOptions(time_constant=tau)))
    a = np.array([math.exp(-s.h / tau[nm]) if nm in tau else 0.0 for nm in s.model.input_names])
    ctrl = s.controller()
    y = ctrl.initial_state(s.qd0, p0=s.reference(0.0)).u
    plant = s.plant()
    q, v = s.q0.copy(), np.zeros(s.model.n)
    for i in range(len(res)):
        y = np.where(a > 0, a * y + (1 - a) * res.u[i], res.u[i])
        assert np.array_equal(res.u_applied[i], y)
        assert np.array_equal(res.q[i], q)
        q, v = plant.step(q, v, y, s.h)
    cols = res.columns()
    assert "u_applied_F_T" in cols and "u_applied_F_L" not in cols


# -- disturbances ----------------------------------------------------------------------------
def _forced_equilibrium(md, p, guess, point, F):
    """(q, u, lambda) of g(q) = p, phi(q) = 0, Q_g + H u + J_P^T F - Phi_q^T lambda = 0, the
    force written into the balance here (Newton with CasADi's Jacobian)."""
    q = md.symbols["q"]
    u, lam = ca.SX.sym("u", md.l), ca.SX.sym("lam", md.m)
    J = md.kinematics.point_jacobian(point)
    R = ca.vertcat(
        md.symbols["g"] - p,
        md.symbols["phi"],
        ca.DM(md.Q_g)
        + ca.mtimes(md.symbols["H"], u)
        + ca.mtimes(J.T, ca.DM(F))
        - ca.mtimes(md.symbols["Phi_q"].T, lam),
    )
    w = ca.vertcat(q, u, lam)
    f = ca.Function("r", [w], [R, ca.jacobian(R, w)])
    x = np.concatenate([guess[0], guess[1], guess[2]])
    for _ in range(30):
        r, Jx = (np.array(a, dtype=float) for a in f(x))
        x = x - np.linalg.solve(Jx, r.ravel())
        if np.abs(r).max() < 1e-12:
            break
    assert np.abs(np.array(f(x)[0])).max() < 1e-10
    n, l = md.n, md.l
    return x[:n], x[n : n + l], x[n + l :]


@pytest.fixture(scope="module")
def spatial():
    from servoctc.scenario.files import load_scenario

    return load_scenario("scenarios/spatial.toml")


def test_gust_on_the_spatial_robot_is_in_the_plant_equations(spatial):
    """A force of (4, -3, 2) N on the swinging unit's point O: at the static balance with
    the force written into eq. (15) by hand, the disturbed Baumgarte plant stays at rest
    (|qdot| after a step < 1e-11 m/s on both backends); without the force the same state
    accelerates under the missing force, M qdd = -J^T F on the constraint manifold."""
    from servoctc.analysis import equilibrium

    md, F = spatial.model, np.array([4.0, -3.0, 2.0])
    p = spatial.reference(0.0)
    eq = equilibrium(md, p, spatial.qd0)
    q, u, _ = _forced_equilibrium(md, p, (eq.q, eq.u, eq.lam), "SU.O", F)
    assert np.abs(u - eq.u).max() > 1.0  # the inputs hold the force
    force = DisturbanceOptions(forces=(ExternalForce("SU.O", tuple(F)),))
    h, zero = spatial.h, np.zeros(md.n)
    for backend in ("compiled", "vm"):
        base = spatial.replace(backend=backend).plant()
        dist = Disturbances(base, force)
        dist.loop_start(q, zero, u, h, 10)
        _, v1 = dist.step(q, zero, u, h)
        assert np.abs(v1).max() < 1e-11, backend
        # without it, the state accelerates under exactly the missing force J^T F: on the
        # constraint manifold (null space N of Phi_q) M qdd = -J^T F
        qdd, _ = base.acceleration(q, zero, u)
        JT = np.array(
            ca.Function("J", [md.symbols["q"]], [md.kinematics.point_jacobian("SU.O").T])(q)
        )
        N = scipy.linalg.null_space(md.Phi_q(q))
        assert np.abs(N.T @ (md.M @ qdd + JT @ F)).max() < 1e-10
        assert np.abs(N.T @ JT @ F).max() > 1.0


@pytest.mark.skipif(not HAVE_MUJOCO, reason="mujoco is not installed")
def test_gust_on_the_spatial_robot_in_mujoco(spatial):
    """The same balance in MuJoCo: the force at the site SU.O (as xfrc_applied on the
    swinging unit's body) holds the robot at rest: MuJoCo's velocity after one step is
    below 1e-9 m/s, while without the force it is of the order of h M^-1 J^T F."""
    from servoctc.analysis import equilibrium
    from servoctc.plants import MujocoPlant

    md, F = spatial.model, np.array([4.0, -3.0, 2.0])
    p = spatial.reference(0.0)
    eq = equilibrium(md, p, spatial.qd0)
    q, u, _ = _forced_equilibrium(md, p, (eq.q, eq.u, eq.lam), "SU.O", F)
    assert u[2:6].min() > 0  # the cables pull
    zero, h = np.zeros(md.n), spatial.h
    base = MujocoPlant(md)
    dist = Disturbances(base, DisturbanceOptions(forces=(ExternalForce("SU.O", tuple(F)),)))
    dist.loop_start(q, zero, u, h, 10)
    _, v1 = dist.step(q, zero, u, h)
    assert np.abs(v1).max() < 1e-9
    _, v_free = base.step(q, zero, u, h)
    assert np.abs(v_free).max() > 1e-3


def test_force_profiles():
    """step, pulse, sinusoid from their definitions; the band-limited random force has
    unit standard deviation (over a long time), no spectrum above its cut-off, and is a
    function of its seed."""
    t = np.arange(0, 2.0, 0.01)
    st = ExternalForce("P2", (1.0, 0.0), kind="step", start=0.5).profile(t)
    assert np.array_equal(st, (t >= 0.5).astype(float))
    pu = ExternalForce("P2", (1.0, 0.0), kind="pulse", start=0.5, duration=0.25).profile(t)
    assert np.array_equal(pu, ((t >= 0.5) & (t < 0.75)).astype(float))
    si = ExternalForce("P2", (1.0, 0.0), kind="sinusoid", frequency_hz=2.0, phase=0.3)
    assert np.abs(si.profile(t) - np.sin(2 * np.pi * 2.0 * t + 0.3)).max() < 1e-15
    rnd = ExternalForce("P2", (1.0, 0.0), kind="random", cutoff_hz=2.0, seed=4, components=64)
    tt = np.arange(0, 2000.0, 0.05)
    x = rnd.profile(tt)
    assert abs(x.std() - 1.0) < 0.1 and abs(x.mean()) < 0.1
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size))) ** 2  # Hann: little leakage
    f = np.fft.rfftfreq(x.size, 0.05)
    assert spec[f > 2.1].sum() < 1e-8 * spec.sum()
    other = ExternalForce("P2", (1.0, 0.0), kind="random", cutoff_hz=2.0, seed=5).profile(tt)
    assert not np.allclose(x[:100], other[:100])


def test_payload_step_changes_the_plant_from_its_time():
    """A 2 kg payload on the SU from t = 0.5 s: until then the run is the nominal one
    exactly; the payload model's weight and mass matrix have the SU's mass + 2 kg, its
    geometry is shared; afterwards the run differs."""
    s = paper_scenario(t_final=1.0)
    heavy = payload_model(s.model, (PayloadStep("SU", 2.0, 0.5),))
    assert heavy.geometry is s.model.geometry
    z = [k for k, c in enumerate(s.model.coordinates) if c.startswith("z")]
    assert abs(heavy.Q_g[z].sum() + 9.81 * (0.5 + 9.3 + 2.0)) < 1e-12  # the weight that hangs
    ex = np.array([c.startswith("x") for c in s.model.coordinates], dtype=float)
    assert abs(ex @ (heavy.M - s.model.M) @ ex - 2.0) < 1e-12  # translating: 2 kg more
    res = _run(
        s, Disturbances(s.plant(), DisturbanceOptions(payload=(PayloadStep("SU", 2.0, 0.5),)))
    )
    nominal = s.run()
    k = 51  # row of t = 0.51 s, the first state the payload moved
    assert np.array_equal(res.q[:k], nominal.q[:k])
    assert np.abs(res.q[k] - nominal.q[k]).max() > 0


def test_options_are_validated_naming_the_key():
    with pytest.raises(ConfigError, match="delay_steps"):
        SensorOptions(delay_steps=-1)
    with pytest.raises(ConfigError, match="filter_time_constant"):
        SensorOptions(velocity="filter")
    with pytest.raises(ConfigError, match=r"noise_std\['x1'\]"):
        SensorOptions(noise_std={"x1": -1.0})
    with pytest.raises(TypeError):
        SensorOptions(delay=2)  # unknown keyword
    with pytest.raises(ConfigError, match="rate_limit"):
        ActuatorOptions(rate_limit=0.0)
    with pytest.raises(ConfigError, match="pulse"):
        ExternalForce("P2", (1.0, 0.0), kind="pulse")
    with pytest.raises(ConfigError, match="cutoff_hz"):
        ExternalForce("P2", (1.0, 0.0), kind="random")
    s = paper_scenario(t_final=0.1)
    with pytest.raises(ConfigError, match=r"noise_std\.x9.*unknown coordinate"):
        Sensor(s.plant(), SensorOptions(noise_std={"x9": 1e-3}))
    with pytest.raises(ConfigError, match=r"F_X.*unknown input"):
        Actuators(s.plant(), ActuatorOptions(time_constant={"F_X": 0.1}))
    with pytest.raises(ConfigError, match=r"SU\.Q.*not a point"):
        Disturbances(s.plant(), DisturbanceOptions(forces=(ExternalForce("SU.Q", (1.0, 0.0)),)))
    with pytest.raises(ConfigError, match="2 components"):
        Disturbances(s.plant(), DisturbanceOptions(forces=(ExternalForce("P2", (1.0, 0, 0)),)))


def test_scenario_file_tables(tmp_path):
    """[sensor], [actuator_dynamics], [disturbances] in a scenario file: errors name the
    key; the tables reach the run (the delay shows in the measured columns) and are
    written back by scenario_to_toml; a scenario without them is unchanged."""
    from servoctc.scenario.files import ScenarioFileError, load_scenario, scenario_to_toml

    with pytest.raises(ScenarioFileError, match=r"sensor\.noise_std\.x9"):
        load_scenario(None, ["sensor.noise_std.x9=1e-3"])
    with pytest.raises(ScenarioFileError, match=r"actuator_dynamics\.time_constant"):
        load_scenario(None, ["actuator_dynamics.time_constant=-1.0"])
    with pytest.raises(ScenarioFileError, match="delay_steps"):
        load_scenario(None, ["sensor.delay_steps=1.5"])
    s = load_scenario(
        None,
        [
            "t_final=0.5",
            "sensor.delay_steps=2",
            "actuator_dynamics.time_constant.F_T=0.05",
            'disturbances.forces=[{point = "SU.O", force = [2.0, 0.0], kind = "step"}]',
        ],
    )
    assert s.real_loop and s.sensor.delay_steps == 2
    res = s.run()
    assert np.array_equal(res.q_meas[2:], res.q[:-2])
    text = scenario_to_toml(s)
    assert "[sensor]" in text and "[[disturbances.forces]]" in text
    p = tmp_path / "real.toml"
    p.write_text(text)
    again = load_scenario(p).run()
    assert np.array_equal(again.q, res.q) and np.array_equal(again.u_applied, res.u_applied)
    plain = load_scenario(None)
    assert not plain.real_loop and "sensor" not in plain.to_dict()
    assert "[sensor]" not in scenario_to_toml(plain)


def test_wrappers_compose_in_any_order():
    """Sensor(Actuators(Disturbances(plant))) and Disturbances(Sensor(Actuators(plant)))
    give the same run."""
    s = paper_scenario(t_final=0.5)
    so = SensorOptions(delay_steps=1, noise_std=1e-4, seed=2)
    ao = ActuatorOptions(time_constant=0.02)
    do = DisturbanceOptions(forces=(ExternalForce("SU.O", (3.0, 1.0), start=0.1),))
    a = _run(s, real_plant(s.plant(), so, ao, do))
    b = _run(s, Disturbances(Sensor(Actuators(s.plant(), ao), so), do))
    for name in ("q", "u", "q_meas", "u_applied"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.skipif(not HAVE_MUJOCO, reason="mujoco is not installed")
def test_every_wrapper_around_mujoco_matches_the_baumgarte_plant():
    """The same real loop (a delayed noisy sensor, a fan lag, a force pulse and a payload
    step) around MuJoCo (cables of either sign) and around the Baumgarte plant: the two
    runs agree to 1e-8 m over 2 s (they differ by the plants' integration only)."""
    from servoctc.scenario.files import load_scenario

    s = load_scenario(
        None,
        [
            "t_final=2.0",
            'plant.kind="mujoco"',
            "plant.unilateral_cables=false",
            "sensor.delay_steps=1",
            "sensor.noise_std=1e-5",
            "actuator_dynamics.time_constant.F_T=0.02",
            'disturbances.payload=[{body = "SU", mass = 1.0, time = 1.0}]',
            'disturbances.forces=[{point = "SU.O", force = [2.0, 0.0], kind = "pulse", '
            "start = 0.5, duration = 0.2}]",
        ],
    )
    mj = s.run()
    bg = s.replace(plant_kind="baumgarte").run()
    assert mj.info.plant["type"] == "MujocoPlant" and mj.success and bg.success
    assert np.abs(mj.q - bg.q).max() < 1e-8
    assert np.abs(mj.q_meas - bg.q_meas).max() < 1e-8
    # the pulse and the payload moved the robot: against the loop without them
    calm = s.replace(plant_kind="baumgarte", disturbances=None).run()
    assert np.abs(calm.q - bg.q).max() > 1e-3


def test_load_run_reads_the_measured_state_and_the_applied_input_back(tmp_path):
    """A run with a delayed, noisy sensor and a lagged fan, written by write_run and read
    by load_run: q_meas, qdot_meas and u_applied are the run's, bit for bit (the columns
    hold them where they differ from q, qdot, u; elsewhere they are those); a run without
    a real loop reads back without them."""
    from servoctc.output.io import load_run, write_run
    from servoctc.scenario.files import load_scenario, scenario_to_toml

    s = load_scenario(
        None,
        [
            "t_final=0.5",
            "sensor.delay_steps=2",
            "sensor.noise_std=1e-4",
            "actuator_dynamics.time_constant.F_T=0.05",
        ],
    )
    res = s.run()
    write_run(res, tmp_path / "real", figure=False, scenario_toml=scenario_to_toml(s))
    back = load_run(tmp_path / "real")
    for key in ("q_meas", "qdot_meas", "u_applied"):
        assert np.array_equal(getattr(back, key), getattr(res, key)), key
    assert not np.array_equal(back.q_meas, back.q)  # the delay and the noise are there
    plain = load_scenario(None, ["t_final=0.2"])
    r0 = plain.run()
    write_run(r0, tmp_path / "plain", figure=False, scenario_toml=scenario_to_toml(plain))
    b0 = load_run(tmp_path / "plain")
    assert b0.q_meas is None and b0.qdot_meas is None and b0.u_applied is None
