"""
A Monte Carlo sweep on Dask
===========================

How robust is the paper's controller to the payload mass and to the start? A sweep file
names a base scenario and what varies: a grid over the swinging unit's mass and the
climbing unit's gain, and at every grid point Monte Carlo draws of the initial offsets.
``servoctc sweep`` runs the cases on a Dask ``LocalCluster`` and stores one row of
metrics per case (Parquet, crash-safe, resumable); ``servoctc sweep-report`` draws the
figures. Every case draws from its own seed sequence, so the cluster's results are those
of a serial run, case by case.
"""

# %%
# The sweep file
# --------------
import subprocess
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.image import imread

from servoctc.scenario.library import builtin_scenario_path
from servoctc.sweep import SerialExecutor, SweepStore, load_sweep, run_sweep

out = Path("out/examples/04_monte_carlo")
out.mkdir(parents=True, exist_ok=True)
sweep_file = out / "sweep.toml"
sweep_file.write_text(f"""
name = "paper: payload mass x climbing-unit gain, Monte Carlo start"
base = "{builtin_scenario_path("paper").as_posix()}"
seed = 20100607
samples = 3                                   # Monte Carlo draws per grid point

[fixed]
t_final = 6.0                                 # s: the whole motion of Fig. 3

[grid]
model.parameters.m_su = [7.44, 9.3, 11.16]    # kg: the paper's 9.3 kg +-20 %
gains.KP.x1 = [100.0, 150.0]

[draws]
initial_state.q0.z2 = {{ dist = "normal", mean = 0.0, std = 0.01, mode = "offset" }}   # m
initial_state.q0.x1 = {{ dist = "normal", mean = 0.0, std = 0.01, mode = "offset" }}   # m

[store]
trajectories = "failed"
""")
sweep = load_sweep(sweep_file)
print(sweep.n_cases, "cases; case 4:", sweep.case(4))

# %%
# On Dask
# -------
# The command line starts a ``LocalCluster`` of two single-threaded worker processes
# (``--dask-scheduler tcp://HOST:8786`` would use a running cluster instead, whose
# workers need servoctc installed).
store = out / "store"
cmd = [sys.executable, "-m", "servoctc", "sweep", str(sweep_file), "--out", str(store)]
run = subprocess.run([*cmd, "--dask-local", "2", "--overwrite"], capture_output=True, text=True)
print(run.stdout[-1500:])
assert run.returncode == 0, run.stderr
df = SweepStore.open(store).read()
print(df[["model.parameters.m_su", "gains.KP.x1", "status", "servo_error_final"]].head(6))

# %%
# The same cases serially, in this process: the metrics agree case by case.
serial = run_sweep(sweep, out / "store_serial", executor=SerialExecutor(), overwrite=True)
df_serial = SweepStore.open(out / "store_serial").read()
a = df.sort_values("case").reset_index(drop=True)
b = df_serial.sort_values("case").reset_index(drop=True)
difference = float(np.max(np.abs(a["servo_error_final"] - b["servo_error_final"])))
print(f"{serial.computed} cases, {serial.failed} failed; Dask vs serial: {difference:.1e} m")

# %%
# ``sweep-report``
# ----------------
# A heat map for the pair of grid parameters (the worst case of each cell) and the
# metric against every parameter, written as PNG files; failed cases are listed.
report = subprocess.run(
    [sys.executable, "-m", "servoctc", "sweep-report", str(store)],
    capture_output=True,
    text=True,
)
assert report.returncode == 0, report.stderr
pngs = sorted((store / "report").glob("*.png"))
print("\n".join(p.name for p in pngs))
fig = Figure(figsize=(10, 3.2 * ((len(pngs) + 1) // 2)), layout="constrained")
for k, png in enumerate(pngs):
    ax = fig.add_subplot((len(pngs) + 1) // 2, 2, k + 1)
    ax.imshow(imread(png))
    ax.set_axis_off()
