"""
A spatial robot from MJCF: the Furuta pendulum, MuJoCo in the loop
==================================================================

The rotary inverted pendulum: an arm turning about the vertical axis and a pendulum
hinged at the arm's tip about the arm's own axis. Its hinges are not parallel, so the
import makes a spatial model: each MuJoCo body a :class:`~servoctc.elements.RigidBody3D`
in natural coordinates, each hinge a :class:`~servoctc.elements.RevoluteJoint3D` (a shared
point and a shared axis), the motor a :class:`~servoctc.elements.JointTorque` about the
arm's hinge. The task: the arm's :class:`~servoctc.elements.JointAngle` through a
rest-to-rest move of 1 rad with the pendulum hanging, run with MuJoCo simulating the
original file and with servoctc's own plant::

                 z
                 |  base (hinge about z, motor tau)
                 o===================o   arm, 0.2 m
                                      \\
                                       \\  swing (hinge about the arm's axis, passive)
                                        o  pendulum, 0.3 m: swings as the arm turns
                                           (the zero dynamics of the task)

Needs the ``mujoco`` extra (``pip install 'servoctc[mujoco]'``).
"""

# %%
# The robot, as a MuJoCo file
# ---------------------------
# ``examples/furuta.xml``, shipped beside this script.
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import tomli_w

import servoctc as sc
from servoctc.analysis.zero_dynamics import scenario_zero_dynamics
from servoctc.model.file import load_model
from servoctc.scenario.files import load_scenario

work = Path("out/examples/10_furuta")  # the files of this example
work.mkdir(parents=True, exist_ok=True)
try:
    here = Path(__file__).resolve().parent
except NameError:  # sphinx-gallery runs an example in its own folder, without __file__
    here = Path.cwd()
shutil.copy(here / "furuta.xml", work / "furuta.xml")
print((work / "furuta.xml").read_text())


def servoctc(*args: str) -> str:
    """Run a servoctc command as a user would, and show what it says."""
    out = subprocess.run(
        [sys.executable, "-m", "servoctc", *args],
        capture_output=True,
        text=True,
        check=True,
        cwd=work,
    )
    print(f"$ servoctc {' '.join(args)}\n{out.stderr}{out.stdout}")
    return out.stdout


# %%
# 1. Import
# ---------
# Eighteen natural coordinates for two degrees of freedom: the arm's origin is a fixed
# point (its hinge is there), the pendulum's origin a point the two bodies share.
servoctc("model", "import", "furuta.xml", "--out", "furuta.toml")
with (work / "furuta.toml").open("a") as f:
    f.write('\n[outputs.arm]\ntype = "joint_angle"\nbody_a = "arm_body"\n')
model = load_model(work / "furuta.toml")
imported = sc.from_mjcf(work / "furuta.xml")
check = model.structural_check(imported.reference_pose)
print(f"n = {model.n}, constraints {model.m}, DoF {check.dof}, inputs {check.l}")

# %%
# 2. The task
# -----------
# Mass-proportional gains, ``KP = w^2 M`` and ``KD = 2 w M``: the natural coordinates'
# masses differ by orders of magnitude (the thin arm's unit vector carries its small
# radial inertia), so one gain for all would be a stiff loop on some and none on others.
w = 10.0
q0 = {c: float(x) for c, x in zip(model.coordinates, imported.reference_pose, strict=True)}
task = {
    "name": "furuta",
    "h": 0.01,
    "t_final": 4.0,
    "model": {"file": "furuta.toml"},
    "gains": {"KP": (w * w * model.M).tolist(), "KD": (2 * w * model.M).tolist()},
    "trajectory": {
        "arm": {"kind": "smoothstep", "t1": 0.5, "t2": 2.0, "order": 4, "start": 0.0, "rise": 1.0}
    },
    "initial_state": {"q0": q0},
    "plant": {"kind": "mujoco", "mjcf": "furuta.xml"},  # MuJoCo runs this very file
}
(work / "furuta_task.toml").write_text(tomli_w.dumps(task))

# %%
# 3. Run with MuJoCo
# ------------------
servoctc("run", "furuta_task.toml", "--out", "out/furuta", "-q", "--no-figure")

# %%
# Does MuJoCo's robot do what servoctc's model does?
# --------------------------------------------------
# The same scenario on servoctc's Baumgarte plant: the arm's servo errors agree to the two
# RK4s' difference, far below the tracking error (the Backward-Euler lag at h = 10 ms);
# the pendulum swings and settles (its swing is the task's zero dynamics: minimum phase,
# damped by the joint's damping).
case = load_scenario(work / "furuta_task.toml")
on_mujoco = case.run()
on_servoctc = case.replace(plant_kind="baumgarte", mjcf=None).run()
difference = float(np.abs(on_mujoco.phis - on_servoctc.phis).max())
swing = np.array([imported.to_mujoco(q, np.zeros(model.n))[0][1] for q in on_mujoco.q])
zd = scenario_zero_dynamics(case)
print(f"largest servo error {np.abs(on_mujoco.phis).max():.4f} rad (MuJoCo plant)")
print(f"largest difference to the Baumgarte plant {difference:.1e} rad")
print(f"the pendulum swings up to {np.abs(swing).max():.3f} rad")
print(f"zero dynamics: {zd.classification}, eigenvalues {np.round(zd.eigenvalues, 3)}")
fig = on_mujoco.plot("motion")
