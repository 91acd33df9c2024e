"""
The paper's planar case, step by step
=====================================

The planar ACROBOTER of Zelei & Stépán (Sec. 4, Fig. 1 right), built here from the
elements one by one, then controlled by the servo-constraint computed-torque controller
and simulated for the 6 s of the paper's Fig. 3. The built-in model
(``acroboter_planar.toml``) is the same robot; the test suite checks that this script's
run equals the built-in ``paper_scenario().run()`` to round-off.

::

    ceiling z = 0 ====[CU]P1=(x1, 0)========  F_L on x1
                         |  main cable F_1
                         o P2 (cable connector, 0.5 kg)
                       /   \\   cables F_2 (P2-P3), F_3 (P2-P4)
               P3  o=====O=====o  P4     swinging unit, 9.3 kg, L34 = 0.4 m
                   T 5 cm above, C 5 cm below the line P3-P4
"""

# %%
# Elements
# --------
# Natural coordinates: the Cartesian coordinates of four points. The climbing unit
# ``P1`` runs on the ceiling (``z = 0``), so only its ``x1`` is a coordinate.
import numpy as np

import servoctc as sc
from servoctc.elements import (
    Cable,
    Coordinate,
    Gravity,
    LinearDrive,
    LinearOutput,
    Point,
    PointMass,
    RigidBody2D,
    Thruster,
)
from servoctc.output.plotting import plot_inputs

coordinates = ("x1", "x2", "z2", "x3", "z3", "x4", "z4")
points = (
    Point("P1", ("x1", 0.0)),
    Point("P2", ("x2", "z2")),
    Point("P3", ("x3", "z3")),
    Point("P4", ("x4", "z4")),
)

# %%
# Bodies: two point masses and the swinging unit, a planar rigid body on ``P3``-``P4``
# whose centre of mass ``C`` sits 5 cm below the base line (the body's ``zbar`` axis
# points to the right of P3 -> P4, i.e. down). Its inertia, 0.4 kg m², is read about the
# centre of mass (the literal "about P3" of the paper is unstable at h = 0.01 s). The
# body brings its own constraint, the fixed distance ``|P3 P4| = 0.4`` m (``SU.length``).
bodies = (
    PointMass("CU", "P1", 20.0),
    PointMass("CC", "P2", 0.5),
    RigidBody2D(
        "SU",
        "P3",
        "P4",
        length=0.4,
        mass=9.3,
        com=(0.2, 0.05),
        inertia=0.4,
        inertia_about="com",
        zbar_side="right",
        local_points={"T": (0.2, -0.05), "O": (0.2, 0.0)},
    ),
)

# %%
# Five inputs: the climbing unit's drive, three cables (they can only pull) and a
# horizontal thruster on the swinging unit. Five task outputs, eq. (12) of the paper:
# one servo constraint per input.
actuators = (
    LinearDrive("x1", name="F_L"),
    Cable("P1", "P2", name="F_1"),
    Cable("P2", "P3", name="F_2"),
    Cable("P2", "P4", name="F_3"),
    Thruster("SU", "T", (1.0, 0.0), name="F_T"),
)
outputs = (
    Coordinate("x1", name="x_CU"),
    LinearOutput("h_CC", {"z2": 1.0, "z3": -0.5, "z4": -0.5}),
    LinearOutput("x_SU", {"x3": 0.5, "x4": 0.5}),
    LinearOutput("z_SU", {"z3": 0.5, "z4": 0.5}),
    LinearOutput("dz_SU", {"z3": 1.0, "z4": -1.0}),
)
model = sc.Model(
    coordinates=coordinates,
    points=points,
    bodies=bodies,
    actuators=actuators,
    outputs=outputs,
    gravity=Gravity(9.81),
    name="acroboter_planar",
)
print(model)
print("M is constant in natural coordinates:", model.M.shape)

# %%
# The task
# --------
# The paper's motion, eq. (13): the swinging unit rises by 0.4 m and moves 0.2 m to the
# right on 2 s < t < 4 s, the cable connector follows, the climbing unit moves 0.4 m on
# 3 s < t < 4 s. ``ramp(t1, t2)`` goes linearly from 0 to 1 on [t1, t2].
w = sc.ramp
reference = sc.Reference(
    {
        "x_CU": 0.4 * w(3.0, 4.0),
        "h_CC": 0.8 - 0.2 * w(2.0, 4.0),
        "x_SU": 0.2 * w(2.0, 4.0),
        "z_SU": -1.5 + 0.4 * w(2.0, 4.0),
        "dz_SU": sc.constant(0.0),
    }
)

# %%
# Controller, plant, closed loop
# ------------------------------
# The paper's experimentally tuned diagonal gains, the step ``h = 0.01`` s, Newton's
# method on eq. (8) with tolerance 1e-10; the plant integrates eq. (15) with Baumgarte
# stabilisation (alpha = 40, beta = 60) by RK4. The robot starts 3 cm below the desired
# start, at rest.
KP = [150.0, 0.0, 10.0, 1.0, 3.0, 1.0, 3.0]
KD = [1000.0, 0.5, 10.0, 15.0, 20.0, 15.0, 20.0]
h = 0.01
controller = sc.ServoConstraintCTC(model, KP, KD, h, solver=sc.Newton(tol=1e-10, max_iter=20))
plant = sc.BaumgartePlant(model, sc.Baumgarte(alpha=40.0, beta=60.0))
qd0 = np.array([0.0, 0.0, -0.7, -0.2, -1.5, 0.2, -1.5])
q0 = qd0 - np.array([0.0, 0.0, 0.03, 0.0, 0.03, 0.0, 0.03])

result = sc.simulate(model, controller, plant, reference, t_final=6.0, q0=q0, qd0=qd0)
print(result)
summary = result.summary()
for name, err in summary["servo_error_max"].items():
    print(f"max |{name} - p(t)| = {1e3 * err['all']:7.3f} mm")
print("max constraint violation:", summary["max_constraint_violation_m"], "m")

# %%
# Fig. 3
# ------
# The paper's figure: snapshots of the robot (realised solid, desired dashed) with the
# path of the swinging unit's point ``O``, the constraint violation and the servo-
# constraint errors.
fig = result.plot("motion", trace_point="SU.O")

# %%
# The inputs. Cables can only pull, but the paper's linear ramps start and stop with a
# jump in velocity, and at those corners the computed cable tensions turn negative: the
# cables would have to push. ``docs/analysis.md`` plans the same motion with C2-smooth
# profiles instead, which keeps every cable in tension.
print("min cable tension, N:", {k: round(v, 2) for k, v in summary["min_cable_tension"].items()})
print("cable would push on (s):", summary["cable_push_intervals"])
fig_inputs = plot_inputs(result)
