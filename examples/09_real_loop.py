"""
The real loop: noise, delay, actuator lag and the delay margin
==============================================================

Do the paper's gains survive a real robot? A sensor with noise and a sample of delay,
fans with spin-up lag, a gust: each is a wrapper around the plant
(:mod:`servoctc.control.realism`), and the controller sees only what the sensor gives.
The delay margin is predicted from the sampled loop augmented with the delay line
(:mod:`servoctc.analysis.delay`) and checked by simulation; then a Monte Carlo over noise
seeds on the paper scenario and a sweep over delay and fan lag on the spatial one, both
in the compiled real loop. See ``docs/realloop.md``.
"""

# %%
# A noisy, delayed sensor and lagging fans
# ----------------------------------------
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import servoctc as sc
from servoctc.analysis.delay import (
    delay_margin,
    lag_margin,
    linearise,
    simulated_delay_margin,
)
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.control.realism import ActuatorOptions, SensorOptions
from servoctc.scenario.files import load_scenario
from servoctc.scenario.library import builtin_scenario_path
from servoctc.sweep import SerialExecutor, SweepStore, load_sweep, run_sweep

out = Path("out/examples/09_real_loop")
out.mkdir(parents=True, exist_ok=True)
paper = paper_scenario()
real = paper.replace(
    sensor=SensorOptions(delay_steps=1, noise_std=1e-4, velocity_noise_std=1e-3, seed=7),
    actuator_dynamics=ActuatorOptions(time_constant={"F_T": 0.05}),
)
res = real.run()  # the compiled real loop: one call of sv_simulate_real
print(res.status, [c for c in res.columns() if c.startswith(("q_meas_z3", "u_applied"))])
fig = Figure(figsize=(8, 3.2), layout="constrained")
ax1, ax2 = fig.subplots(1, 2)
k = paper.model.coordinates.index("z3")
ax1.plot(res.t, res.q_meas[:, k], ",", label="measured (the controller's)")
ax1.plot(res.t, res.q[:, k], label="true")
ax1.set(xlabel="t [s]", ylabel="z3 [m]", xlim=(1.8, 3.0), ylim=(-1.54, -1.36))
ax1.legend(fontsize=8)
j = paper.model.input_names.index("F_T")
ax2.plot(res.t, res.u[:, j], label="commanded")
ax2.plot(res.t, res.u_applied[:, j], label="applied (50 ms lag)")
ax2.set(xlabel="t [s]", ylabel="F_T [N]", xlim=(1.5, 4.5))
ax2.legend(fontsize=8)

# %%
# The delay margin, predicted and simulated
# -----------------------------------------
# The spectral radius of the sampled loop with K samples of measurement delay, at the
# start pose; the margin is the largest K that stays stable. The simulation freezes the
# task at the pose, disturbs the robot by 1 mm and reports the first delay whose run
# diverges (its deviation grows, or a step fails).
spatial = load_scenario(builtin_scenario_path("spatial"))
margins = {}
for name, s in (("paper", paper), ("spatial", spatial)):
    lin = linearise(s, "start")
    radii = [lin.radius(K) for K in range(4)]
    margins[name] = {
        "radius": radii,
        "predicted": delay_margin(s, "start", linearisation=lin),
        "simulated": simulated_delay_margin(s, "start", max_delay=4),
        "lag_all_inputs_s": lag_margin(s, "start", tau_max=0.5, linearisation=lin),
    }
    print(name, "radius K=0..3:", np.round(radii, 6), margins[name])

# %%
# Monte Carlo over noise seeds (paper scenario)
# ---------------------------------------------
# 0.1 mm of position noise, 1 mm/s of velocity noise, 200 seeds: a sweep (the shipped
# ``scenarios/paper_noise_montecarlo.toml``), chunked in the compiled real loop.
mc_file = out / "noise_mc.toml"
mc_file.write_text(f"""
name = "paper: sensor noise, Monte Carlo over seeds"
base = "{builtin_scenario_path("paper").as_posix()}"
[fixed]
"sensor.noise_std" = 1e-4
"sensor.velocity_noise_std" = 1e-3
[grid]
"sensor.seed" = {{ start = 0, stop = 199, step = 1 }}
""")
mc = load_sweep(mc_file)
report = run_sweep(mc, out / "mc_store", executor=SerialExecutor(), overwrite=True)
mc_df = SweepStore.open(out / "mc_store").read()
print(report.path, mc_df["servo_error_max.h_CC"].quantile([0.05, 0.5, 0.95]).to_dict())
# the per-phase quantiles from the same cases in one batch call (each result is the one
# scenario.run() gives)
results = sc.simulate_batch([mc.scenario(i) for i in range(mc.n_cases)])
phases = ("(0,2]", "(2,4]", "(4,6]")
outputs = paper.model.output_names
E = np.array(
    [[[r.summary()["servo_error_max"][o][p] for o in outputs] for p in phases] for r in results]
)  # cases x phases x outputs, m
quantiles = np.quantile(E, [0.05, 0.5, 0.95], axis=0) * 1e3  # mm
nominal = paper.run().summary()["servo_error_max"]
for ip, p in enumerate(phases):
    print(p, {o: np.round(quantiles[:, ip, io], 3).tolist() for io, o in enumerate(outputs)})
    print("  without noise", {o: round(nominal[o][p] * 1e3, 3) for o in outputs})

# %%
# Delay x fan lag on the spatial robot, beside the predicted boundary
# -------------------------------------------------------------------
# 6 delays x 11 lags of the three fan pairs (the shipped ``spatial_delay_lag.toml``); a
# failed case (the loop diverged) has no metric. The prediction: the radius at the start
# pose with the delay line and the fans' lag states.
dl_file = out / "delay_lag.toml"
dl_file.write_text(f"""
name = "spatial: measurement delay x fan lag"
base = "{builtin_scenario_path("spatial").as_posix()}"
[fixed]
"actuator_dynamics.inputs" = ["F_T1", "F_T2", "F_T3"]
[grid]
"sensor.delay_steps" = [0, 1, 2, 3, 4, 5]
"actuator_dynamics.time_constant" = {{ start = 0.0, stop = 0.1, num = 11 }}
""")
dl = load_sweep(dl_file)
run_sweep(dl, out / "dl_store", executor=SerialExecutor(), overwrite=True)
dl_df = SweepStore.open(out / "dl_store").read()
delays, lags = np.arange(6), np.linspace(0.0, 0.1, 11)
simulated = np.full((6, 11), np.nan)
for _, row in dl_df.iterrows():
    i = int(row["sensor.delay_steps"])
    j = int(np.argmin(np.abs(lags - row["actuator_dynamics.time_constant"])))
    simulated[i, j] = row["servo_error_final"] if row["status"] == "success" else np.nan
fans = ("F_T1", "F_T2", "F_T3")
lin = linearise(spatial, "start")
predicted = np.array(
    [[lin.radius(K, time_constant=dict.fromkeys(fans, float(t))) for t in lags] for K in delays]
)
stable_sim = np.isfinite(simulated)
agree = bool(np.array_equal(stable_sim, predicted < 1.0))
print("simulated stable:", stable_sim.sum(), "of 66; prediction agrees cell by cell:", agree)
fig2 = Figure(figsize=(9, 3.4), layout="constrained")
a, b = fig2.subplots(1, 2)
ext = (-0.005e3, 0.105e3, 5.5, -0.5)
im = a.imshow(np.log10(simulated * 1e3), aspect="auto", extent=ext, cmap="viridis")
a.set(title="simulated: log10 final servo error [mm]\n(blank: diverged)", xlabel="fan lag [ms]")
a.set_ylabel("delay [samples]")
fig2.colorbar(im, ax=a)
im2 = b.imshow(predicted, aspect="auto", extent=ext, cmap="RdYlGn_r", vmin=0.95, vmax=1.05)
b.contour(lags * 1e3, delays, predicted, levels=[1.0], colors="k")
b.set(title="predicted: spectral radius per step\n(black: radius 1)", xlabel="fan lag [ms]")
fig2.colorbar(im2, ax=b)
