"""
Your own robot from a model file
================================

A double pendulum hanging from a cart on a rail, written as a TOML model file, given a
task (move the cart 0.4 m), run from a scenario file, tuned by a discrete LQR realised
through the servo-constraint controller, and reported as a self-contained HTML page.

::

    rail z = 0  ====[cart C]=======  F on xc
                      |  rod 1, 0.5 m
                      o B1  (0.4 kg)
                      |  rod 2, 0.4 m
                      o B2  (0.3 kg)

Three degrees of freedom, one input: the two links are the zero dynamics of the task.
"""

# %%
# The model file
# --------------
# The elements are those of :mod:`servoctc.elements`, by name; numbers may name the
# file's ``[parameters]``. ``servoctc model show double_pendulum_cart.toml`` prints what
# is built.
from pathlib import Path

import numpy as np

from servoctc.analysis.tuning import tune
from servoctc.model.file import read_model_file
from servoctc.output.report import write_report
from servoctc.scenario.files import load_scenario
from servoctc.scenario.gains_file import write_gains

out = Path("out/examples/02_own_robot")
out.mkdir(parents=True, exist_ok=True)
model_file = out / "double_pendulum_cart.toml"
model_file.write_text("""
[model]
name = "double_pendulum_cart"
description = "a cart on a rail with a double pendulum"
coordinates = ["xc", "x1", "z1", "x2", "z2"]

[parameters]
m_cart = 2.0
m1 = 0.4
m2 = 0.3
L1 = 0.5
L2 = 0.4

[points]
C = ["xc", 0.0]
B1 = ["x1", "z1"]
B2 = ["x2", "z2"]

[point_masses.cart]
point = "C"
mass = "m_cart"

[point_masses.bob1]
point = "B1"
mass = "m1"

[point_masses.bob2]
point = "B2"
mass = "m2"

[constraints.rod1]
type = "distance"
first = "C"
second = "B1"
length = "L1"

[constraints.rod2]
type = "distance"
first = "B1"
second = "B2"
length = "L2"

[actuators.F]
type = "linear_drive"
coordinate = "xc"

[outputs.x_cart]
type = "coordinate"
coordinate = "xc"

[reference_pose]
xc = 0.0
x1 = 0.0
z1 = -0.5
x2 = 0.0
z2 = -0.9
""")
mf = read_model_file(model_file)
model = mf.model
check = model.structural_check(mf.reference_pose)
print(model)
print(f"{check.dof} degrees of freedom, {check.underactuation} not actuated,", end=" ")
print(f"structurally regular: {check.regular}")

# %%
# The task, as a scenario file
# ----------------------------
# The cart moves 0.4 m on 0.5 s < t < 2 s along a C2-smooth profile and stops; the
# pendulum starts at rest, hanging. Gains first by hand: stiff on the cart, soft on the
# links (they pull the desired swing towards the measured one).
scenario_file = out / "scenario.toml"
scenario_file.write_text("""
name = "double_pendulum_cart"
h = 0.01
t_final = 4.0
phases = [0.0, 0.5, 2.0]

[model]
file = "double_pendulum_cart.toml"

[gains]
KP = { xc = 100.0, x1 = 20.0, z1 = 20.0, x2 = 20.0, z2 = 20.0 }
KD = { xc = 20.0, x1 = 5.0, z1 = 5.0, x2 = 5.0, z2 = 5.0 }

[trajectory]
x_cart = { kind = "smoothstep", t1 = 0.5, t2 = 2.0, order = 4, start = 0.0, rise = 0.4 }

[initial_state]
q0 = { xc = 0.0, x1 = 0.0, z1 = -0.5, x2 = 0.0, z2 = -0.9 }

[plot_hints]
trace_point = "B2"
phase_times = [0.5, 2.0]
ceiling_z = 0.0
""")
scenario = load_scenario(scenario_file)
by_hand = scenario.run()
print(by_hand)
print(f"max |x_cart - p(t)| = {1e3 * by_hand.summary()['servo_error_max']['x_cart']['all']:.3f} mm")

# %%
# Tuning
# ------
# ``tune`` designs full gain matrices by a discrete LQR of the sampled plant at a few
# poses of the task, realised through the controller, and keeps the set whose largest
# spectral radius of the exact one-step map over the workspace grid is smallest. A
# radius below 1 means the linearised closed loop contracts at every grid pose.
tuning = tune(scenario, levels=2, samples=3)
before, after = float(np.max(tuning.radius_before)), float(np.max(tuning.radius_after))
print(f"largest spectral radius over the grid: hand gains {before:.5f}, tuned {after:.5f}")
gains_path = write_gains(out / "gains.toml", tuning.gains)
tuned = scenario.replace(KP=tuning.gains.KP, KD=tuning.gains.KD).run()
print(tuned)
print(f"max |x_cart - p(t)| = {1e3 * tuned.summary()['servo_error_max']['x_cart']['all']:.3f} mm")


def late_swing(result) -> float:
    """The lower bob's largest horizontal offset from the cart in the last second, m."""
    last = result.t > result.t[-1] - 1.0
    x = result.q[last]
    return float(np.max(np.abs(x[:, 3] - x[:, 0])))


print(f"swing of B2 in the last second: hand {late_swing(by_hand) * 1e3:.1f} mm,", end=" ")
print(f"tuned {late_swing(tuned) * 1e3:.1f} mm")

# %%
# The hand gains leave the links' swing undamped (radius 1 to 1e-5: the zero dynamics of the
# task). The tuned matrices couple the cart to the links and make the linearised loop
# contract at every grid pose, slowly (a radius of 0.9993 per 0.01 s step is a time
# constant of about 15 s), at the cost of a larger transient error of the cart.

# %%
# The tuned run's figures.
fig_motion = tuned.plot("motion", trace_point="B2")
fig_overview = tuned.plot("overview")

# %%
# A report
# --------
# One HTML file with the figures, the summary tables and a player of the motion; it
# needs no network and no server (``servoctc report FOLDER`` does the same from a result
# folder).
info = write_report(tuned, out / "report.html")
print(info)
