"""
Your own robot in three commands: MJCF in, MuJoCo in the loop
=============================================================

A planar arm with a passive third link, as a roboticist has it: a MuJoCo file. Three
commands take it to a servo-constraint run with MuJoCo simulating that very file:

1. ``servoctc model import arm.xml --out arm.toml`` -- MuJoCo reads the file, servoctc
   writes the model in natural coordinates (a point per body, the links as rigid bodies,
   the motors as inputs of MuJoCo's ``ctrl``, the joints' damping);
2. add the task: ``[outputs.wrist_x]`` and ``[outputs.wrist_z]``, the wrist's position;
3. ``servoctc run arm_task.toml`` with ``[plant] kind = "mujoco"``, ``mjcf = "arm.xml"``.

::

    shoulder o====== link1 ======o elbow         motors on the shoulder and the elbow
                                  \\
                                   \\ link2
                                    o wrist       the task: the wrist moves 10 cm
                                    |
                                    | link3       passive: swings under the wrist
                                    o tip         (the zero dynamics of the task)

Needs the ``mujoco`` extra (``pip install 'servoctc[mujoco]'``).
"""

# %%
# The robot, as a MuJoCo file
# ---------------------------
# Hinges about ``-y`` turn counter-clockwise in the x-z view, as servoctc's angles do; the
# masses and inertias come from the capsules (MuJoCo's ``inertiafromgeom``).
import subprocess
import sys
from pathlib import Path

import numpy as np

import servoctc as sc
from servoctc.scenario.files import load_scenario

work = Path("out/examples/08_own_robot")  # the files of this example
work.mkdir(parents=True, exist_ok=True)
(work / "arm.xml").write_text("""
<mujoco model="arm">
  <option><flag contact="disable"/></option>
  <default>
    <joint type="hinge" axis="0 -1 0" damping="0.02"/>
    <geom type="capsule" size="0.03"/>
  </default>
  <worldbody>
    <body name="link1" pos="0 0 1">
      <joint name="shoulder"/>
      <geom fromto="0 0 0 0.5 0 0" mass="1.0"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="elbow"/>
        <geom fromto="0 0 0 0.4 0 0" mass="0.8"/>
        <body name="link3" pos="0.4 0 0">
          <joint name="wrist"/>
          <geom fromto="0 0 0 0.3 0 0" mass="0.3"/>
          <site name="tip" pos="0.3 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau_shoulder" joint="shoulder" ctrlrange="-30 30"/>
    <motor name="tau_elbow" joint="elbow" ctrlrange="-30 30"/>
  </actuator>
</mujoco>
""")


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
servoctc("model", "import", "arm.xml", "--out", "arm.toml")
print((work / "arm.toml").read_text()[:900], "...")

# %%
# 2. The task
# -----------
# The wrist is the origin of MuJoCo's body ``link3``: the point ``link3``.
with (work / "arm.toml").open("a") as f:
    f.write(
        '\n[outputs.wrist_x]\ntype = "component"\npoint = "link3"\naxis = "x"\n'
        '\n[outputs.wrist_z]\ntype = "component"\npoint = "link3"\naxis = "z"\n'
    )

# The start: link1 down at -45 deg, link2 at -90 deg, the passive link hanging (MuJoCo's
# qpos), in natural coordinates by the import's map.
imported = sc.from_mjcf(work / "arm.xml")
q0, _ = imported.to_natural([-np.pi / 4, -np.pi / 4, 0.0], np.zeros(3))
x0, z0 = (float(c) for c in imported.model.positions(q0)["link3"])
coords = imported.model.coordinates
(work / "arm_task.toml").write_text(f"""
name = "arm_wrist"
h = 0.01
t_final = 3.0

[model]
file = "arm.toml"

[gains]
KP = {{ {", ".join(f"{c} = 100.0" for c in coords)} }}
KD = {{ {", ".join(f"{c} = 20.0" for c in coords)} }}

[trajectory]
wrist_x = {{ kind = "smoothstep", t1 = 0.5, t2 = 2.0, order = 4, start = {x0!r}, rise = 0.1 }}
wrist_z = {{ kind = "constant", value = {z0!r} }}

[initial_state]
q0 = {{ {", ".join(f"{c} = {float(x)!r}" for c, x in zip(coords, q0, strict=True))} }}

[plant]
kind = "mujoco"
mjcf = "arm.xml"      # MuJoCo runs this file itself, not a re-export
""")

# %%
# 3. Run with MuJoCo
# ------------------
servoctc("run", "arm_task.toml", "--out", "out/arm", "-q", "--no-figure")

# %%
# Does MuJoCo's robot do what servoctc's model does?
# --------------------------------------------------
# The same scenario with servoctc's own plant: the servo errors agree to the two RK4s'
# difference in their coordinates, far below the tracking error itself (the Backward-Euler
# lag at h = 10 ms).
case = load_scenario(work / "arm_task.toml")
on_mujoco = case.run()
on_servoctc = case.replace(plant_kind="baumgarte", mjcf=None).run()
difference = float(np.abs(on_mujoco.phis - on_servoctc.phis).max())
print(f"largest servo error {np.abs(on_mujoco.phis).max() * 1e3:.2f} mm (MuJoCo plant)")
print(f"largest difference to the Baumgarte plant {difference:.1e} m")
check = case.model.structural_check(case.q0)
print(f"DoF {check.dof}, inputs {check.l}, underactuation {check.underactuation}")
fig = on_mujoco.plot("motion")
