"""
The spatial ACROBOTER with MuJoCo in the loop
=============================================

The robot of the paper's Fig. 1 in space (``acroboter_spatial``: a climbing unit in the
ceiling plane, the main cable, three orienting cables to the swinging unit, three signed
fan pairs), on the paper's task carried into space (``scenarios/spatial.toml``), run
twice: once with servoctc's own plant (the Baumgarte-stabilised model, RK4) and once with
MuJoCo simulating the model's MJCF export, a plant servoctc did not write. The controller
is the same object in both runs.

::

    ceiling z = 0 =====[CU] P1 = (x1, y1, 0) ======   F_Lx, F_Ly
                          |  main cable F_1
                          o  P2  cable connector
                        / | \\   orienting cables F_2, F_3, F_4 to A1, A2, A3
                   A1 o---O---o A2    swinging unit: plate A1 A2 A3 (circumradius 0.2 m),
                         A3           task point O, CoG 5 cm below, fans F_T1..F_T3

Needs the ``mujoco`` extra (``pip install 'servoctc[mujoco]'``).
"""

# %%
# The scenario, and its two plants
# --------------------------------
# The scenario file names the model, the task (C2 quintic steps), the tuned gains and the
# plant. ``plant_kind="mujoco"`` swaps the plant; everything else stays.
import numpy as np

from servoctc.scenario.files import builtin_scenario

case = builtin_scenario("spatial")
print(case.model)
own = case.run()
mujoco = case.replace(plant_kind="mujoco").run()
plant = mujoco.info.plant
print(own.info.plant["type"], "against", plant.get("name"), plant.get("mujoco_version"))

# %%
# Do the two robots do the same?
# ------------------------------
# The servo errors of the two runs, output by output: the largest difference over the run
# is the integration error of two RK4s working in different coordinates (natural
# coordinates here, MuJoCo's joint coordinates there), fourth order in the plant step.
difference = np.max(np.abs(own.phis - mujoco.phis), axis=0)
for name, d in zip(own.outputs, difference, strict=True):
    print(f"{name:7s} largest servo-error difference {d:.2e}")
print(f"min cable tension {own.u[:, 2:6].min():.1f} N (cables pull throughout)")

# %%
# The motion, measured on MuJoCo's robot
# --------------------------------------
fig = mujoco.plot("motion")
