"""The real loop in the one-call C loop (issue 27): the same numbers as the Python-stepped
wrappers bit for bit (the noise generator, the delay line, the filters, the actuators and
the disturbances), in one run, in chunks, in a batch and in a sweep's fast path."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import servoctc as sc
from servoctc.backends.compiled._interface import HEADER, REAL_PARAMS, c_header
from servoctc.backends.compiled._library import RealParams, library_for
from servoctc.backends.compiled._toolchain import find_compiler
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.control.noise import normals, stream_key
from servoctc.control.realism import (
    ActuatorOptions,
    DisturbanceOptions,
    ExternalForce,
    PayloadStep,
    SensorOptions,
    real_plant,
)
from servoctc.scenario.files import load_scenario

from .helpers import write_sweep

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")

SIM = sys.modules["servoctc.simulation.simulate"]
FIELDS = ("q", "qdot", "qd", "yd", "u", "lam_d", "newton_iters", "q_meas", "qdot_meas")


def _run(s, plant, **kw):
    return sc.simulate(
        s.model, s.controller(), plant, s.reference, t_final=s.t_final, q0=s.q0, qd0=s.qd0, **kw
    )


def _stepped(monkeypatch, s, make):
    """The same run stepped from Python (the C loop disabled)."""
    with monkeypatch.context() as m:
        m.setattr(SIM, "native_real_loop", lambda *a: None)
        return _run(s, make())


def _equal(a, b):
    for name in (*FIELDS, "u_applied"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert np.array_equal(x, y), (name, np.abs(x - y).max())


def test_c_normals_are_pythons_bit_for_bit():
    lib = library_for(paper_scenario().model)
    for seed in (0, 3, 2**63 - 5):
        key = stream_key(seed)
        c = np.array([lib.normal(key, k) for k in range(2000)])
        assert np.array_equal(c, normals(seed, 0, 2000))


def test_real_params_layout_is_the_c_compilers(tmp_path):
    """The generated sv_real_params and the ctypes structure agree field by field."""
    cc = find_compiler()
    lines = [f'  printf("%zu\\n", sizeof({REAL_PARAMS.c_name}));']
    lines += [
        f'  printf("%zu\\n", offsetof({REAL_PARAMS.c_name}, {f.name}));' for f in REAL_PARAMS.fields
    ]
    head = ["#include <stddef.h>", "#include <stdio.h>", f'#include "{HEADER}"', "int main(void) {"]
    src = "\n".join([*head, *lines, "  return 0;", "}", ""])
    (tmp_path / HEADER).write_text(c_header())
    (tmp_path / "l.c").write_text(src)
    exe = tmp_path / "l"
    subprocess.run(
        [cc, "-std=c99", "-Wall", "-Werror", "-o", str(exe), str(tmp_path / "l.c")], check=True
    )
    out = [
        int(x) for x in subprocess.run([str(exe)], capture_output=True, text=True).stdout.split()
    ]
    assert out[0] == __import__("ctypes").sizeof(RealParams)
    assert out[1:] == [getattr(RealParams, f.name).offset for f in REAL_PARAMS.fields]


def test_paper_real_loop_in_c_is_the_python_loop_bit_for_bit(monkeypatch):
    """Every wrapper on: a noisy, quantised, delayed sensor with a filtered velocity;
    actuators with dead time, lags, a rate limit and saturation; a band-limited random
    gust and a payload step. The one-call C loop, the same loop in 1 % chunks and the
    Python-stepped loop give the same run bit for bit."""
    s = paper_scenario(t_final=3.0)
    so = SensorOptions(
        delay_steps=2,
        noise_std={"x1": 1e-4, "z3": 2e-4, "x2": 5e-5},
        quantum=1e-5,
        velocity="filter",
        filter_time_constant=0.02,
        seed=3,
    )
    ao = ActuatorOptions(
        time_constant={"F_T": 0.05, "F_1": 0.02},
        rate_limit={"F_L": 3000.0},
        lower={"F_2": 0.0},
        upper={"F_3": 150.0},
        dead_time_steps=1,
    )
    do = DisturbanceOptions(
        forces=(
            ExternalForce("SU.O", (5.0, 1.0), kind="random", cutoff_hz=3.0, seed=9, start=0.5),
            ExternalForce("P2", (0.0, -2.0), kind="pulse", start=1.0, duration=0.3),
        ),
        payload=(PayloadStep("SU", 1.0, 1.5),),
    )

    def make():
        return real_plant(s.plant(), so, ao, do)

    assert SIM.native_real_loop(s.controller(), make(), 300) is not None  # C runs it
    native = _run(s, make())
    chunked = _run(s, make(), callback=lambda i, N: None)
    stepped = _stepped(monkeypatch, s, make)
    _equal(native, stepped)
    _equal(native, chunked)
    assert native.success and native.q_meas is not None and native.u_applied is not None
    # the measured velocity is the filter's, the applied input differs from the command
    assert not np.array_equal(native.qdot_meas, native.qdot)
    assert np.abs(native.u_applied - native.u).max() > 1.0


def test_measured_velocity_noise_and_spatial_gust_in_c(monkeypatch):
    """The spatial robot with measured, noisy velocities and a sinusoidal force on SU.O:
    C and Python agree bit for bit."""
    s = load_scenario("scenarios/spatial.toml").replace(t_final=2.0)
    so = SensorOptions(delay_steps=1, noise_std=5e-5, velocity_noise_std=2e-4, seed=77)
    do = DisturbanceOptions(
        forces=(ExternalForce("SU.O", (2.0, -1.0, 0.5), kind="sinusoid", frequency_hz=1.5),)
    )

    def make():
        return real_plant(s.plant(), so, None, do)

    assert SIM.native_real_loop(s.controller(), make(), 200) is not None
    _equal(_run(s, make()), _stepped(monkeypatch, s, make))


def test_batch_of_real_loops_is_each_run():
    cases = [
        load_scenario(
            None,
            [
                "t_final=1.0",
                "sensor.noise_std=1e-4",
                f"sensor.seed={k}",
                f"sensor.delay_steps={k % 3}",
                "actuator_dynamics.time_constant.F_T=0.05",
            ],
        )
        for k in range(4)
    ] + [load_scenario(None, ["t_final=1.0"])]
    for case, res in zip(cases, sc.simulate_batch(cases), strict=True):
        _equal(res, case.run())
    assert not np.array_equal(
        sc.simulate_batch(cases[:2])[0].q_meas, sc.simulate_batch(cases[:2])[1].q_meas
    )


SEEDS = """
name = "noise seeds x delay"
[fixed]
t_final = 1.5
"sensor.noise_std" = 2e-4
"actuator_dynamics.time_constant.F_T" = 0.05
[grid]
"sensor.seed" = { start = 0, stop = 4, step = 1 }
"sensor.delay_steps" = [0, 1]
"actuator_dynamics.time_constant.F_1" = [0.0, 0.03]
"""


def test_sweep_over_seeds_delays_and_lags_takes_the_fast_path(tmp_path):
    """A sweep over noise seeds, delays and a lag runs chunked in the C real loop and its
    rows are the per-case path's, metric by metric."""
    from servoctc.sweep import load_sweep
    from servoctc.sweep.fast import FastPlan, plan
    from servoctc.sweep.runner import run_chunk, run_chunk_per_case

    sw = load_sweep(write_sweep(tmp_path, SEEDS))
    assert isinstance(plan(sw), FastPlan)
    idx = list(range(sw.n_cases))
    fast, _, info = run_chunk((sw, idx))
    slow, _ = run_chunk_per_case((sw, idx))
    assert info == {"chunked": 20, "per_case": 0, "reason": None}
    for a, b in zip(fast, slow, strict=True):
        assert list(a) == list(b)
        for col in a:
            if col in ("wall_time_s", "cpu_time_s"):
                continue
            x, y = a[col], b[col]
            assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), col
    # the seeds and delays changed the runs
    assert len({r["servo_error_max.h_CC"] for r in fast}) == 20


def test_same_seed_same_noise_on_both_backends():
    """The VM backend draws the same noise from the same seed: the injected noise agrees
    with the compiled run's to round-off and the runs to 1e-9 m."""
    s = paper_scenario(t_final=1.0)
    so = SensorOptions(noise_std=1e-4, velocity_noise_std=1e-3, seed=12)
    c = _run(s, real_plant(s.plant(), so))
    v = _run(s.replace(backend="vm"), real_plant(s.replace(backend="vm").plant(), so))
    assert c.info.plant["backend"] == "compiled" and v.info.plant["backend"] == "vm"
    assert np.abs((c.q_meas - c.q) - (v.q_meas - v.q)).max() < 1e-15
    assert np.abs(c.q - v.q).max() < 1e-9 and np.abs(c.u - v.u).max() < 1e-6
