"""
The controller and the plant as FMUs, in a co-simulation master
================================================================

``servoctc export fmu`` writes a scenario's controller (and, with ``--plant``, its
Baumgarte plant) as an FMI 2.0 co-simulation FMU: the generated C, built into a shared
library, with its sources, no Python at run time. Any FMI master can step it: Simulink,
OpenModelica, Dymola, or a dozen lines of Python with FMPy, as here. The master below
steps the two FMUs in Gauss-Seidel order, the controller first, and reproduces
``servoctc run`` of the paper scenario.

::

    t_i:  plant FMU --q_i, qdot_i--> controller FMU    fmi2DoStep(t_i, h): solves the
                                                        step for t_{i+1}, p(t_{i+1}) inside
          plant FMU <--u_{i+1}------ controller FMU    u_{i+1} held on [t_i, t_{i+1}]
          plant FMU: fmi2DoStep(t_i, h)                 RK4 to (q_{i+1}, qdot_{i+1})

Needs the ``fmu`` extra (``pip install 'servoctc[fmu]'``): FMPy, whose FMI headers the
build uses.
"""

# %%
# Export the two FMUs
# -------------------
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from matplotlib.figure import Figure

from servoctc.fmu import export_fmu
from servoctc.scenario.files import builtin_scenario

out = Path("out/examples/07_fmu")
scenario = builtin_scenario("paper")
controller_fmu = export_fmu(scenario, out / "paper.fmu")
plant_fmu = export_fmu(scenario, out / "paper_plant.fmu", plant=True)
for path in (controller_fmu, plant_fmu):
    problems = validate_fmu(str(path))
    print(f"{path.name}: {path.stat().st_size / 1024:.0f} KiB, validate_fmu: {problems}")

# %%
# A master in twenty lines
# ------------------------
# Each FMU is instantiated, initialised at t = 0 and then stepped with the scenario's
# ``h``; its variables are found by name in its ``modelDescription.xml``.


def instance(path: Path, name: str):
    md = read_model_description(str(path))
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(path)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


model, h = scenario.model, scenario.h
ctrl, cv = instance(controller_fmu, "controller")
plant, pv = instance(plant_fmu, "plant")
q_c = [cv[f"q_{c}"] for c in model.coordinates]
qdot_c = [cv[f"qdot_{c}"] for c in model.coordinates]
u_c = [cv[f"u_{k}"] for k in model.input_names]
q_p = [pv[f"q_{c}"] for c in model.coordinates]
qdot_p = [pv[f"qdot_{c}"] for c in model.coordinates]
u_p = [pv[f"u_{k}"] for k in model.input_names]

N = round(scenario.t_final / h)
Q, U = np.empty((N + 1, model.n)), np.empty((N + 1, model.l))
iterations = np.empty(N + 1, dtype=int)
for i in range(N + 1):
    q, qdot = plant.getReal(q_p), plant.getReal(qdot_p)  # measure at t_i
    ctrl.setReal(q_c, q)
    ctrl.setReal(qdot_c, qdot)
    ctrl.doStep(i * h, h)  # the controller first: u_{i+1}
    Q[i], U[i] = q, ctrl.getReal(u_c)
    iterations[i] = ctrl.getInteger([cv["newton_iters"]])[0]
    if i < N:  # the run's last row has an input but no plant step after it
        plant.setReal(u_p, list(U[i]))
        plant.doStep(i * h, h)
for fmu in (ctrl, plant):
    fmu.terminate()
    fmu.freeInstance()

# %%
# The same numbers as servoctc run
# --------------------------------
run = scenario.run()
dq, du = np.max(np.abs(Q - run.q)), np.max(np.abs(U - run.u))
print(f"{N} steps of two FMUs against servoctc run: max |dq| = {dq:.1e} m, max |du| = {du:.1e} N")
same_iterations = bool(np.array_equal(iterations, run.newton_iters))
print(f"Newton iterations {iterations.sum()}, the same at every step: {same_iterations}")

# %%
# The swinging unit's height from the FMUs (dots) on the run's, and the main cable's force.
fig = Figure(figsize=(9, 5), layout="constrained")
ax_z, ax_u = fig.subplots(2, 1, sharex=True)
k_z = model.coordinates.index("z2")
ax_z.plot(run.t, run.q[:, k_z], label="servoctc run")
ax_z.plot(run.t[::20], Q[::20, k_z], "k.", ms=4, label="two FMUs in FMPy")
ax_z.set_ylabel("z2, m")
ax_z.legend()
ax_u.plot(run.t, run.u[:, 1], label="F_1, servoctc run")
ax_u.plot(run.t[::20], U[::20, 1], "k.", ms=4, label="F_1, controller FMU")
ax_u.set_ylabel("u, N")
ax_u.set_xlabel("t, s")
ax_u.legend()
