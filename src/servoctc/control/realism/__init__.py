r"""The real loop: a sensor, actuator dynamics and disturbances around any plant.

Three wrappers of the :class:`~servoctc.control.Plant` protocol, each one an object with
``model`` and ``step`` that holds another plant (a :class:`~servoctc.BaumgartePlant`, a
:class:`~servoctc.plants.MujocoPlant`, or another wrapper):

* :class:`Sensor` (options :class:`SensorOptions`, the scenario file's ``[sensor]``): what
  the controller sees. Gaussian noise per coordinate (seeded), quantisation, a delay of
  ``K`` samples, the velocity measured or estimated from the measured positions;
* :class:`Actuators` (:class:`ActuatorOptions`, ``[actuator_dynamics]``): what the plant
  gets of the commanded input. A dead time of ``k`` samples, a first-order lag, a rate
  limit and a saturation at the plant (distinct from the bounded solver's bounds, which
  the controller knows);
* :class:`Disturbances` (:class:`DisturbanceOptions`, ``[disturbances]``): external
  forces on named points (:class:`ExternalForce`: step, pulse, sinusoid, band-limited
  random) and payload steps (:class:`PayloadStep`: a mass added to a body at a time).

:func:`real_plant` composes them in the order ``Sensor(Actuators(Disturbances(plant)))``
(any order works: each forwards what it does not change). The controller sees only
what the sensor gives: :func:`servoctc.simulate` asks the plant for the measurement of
each row (:meth:`Sensor.measure`) and records the true state, the measured state, the
commanded and the applied input (``SimulationResult.q_meas``, ``qdot_meas``,
``u_applied``; the CSV columns ``q_meas_<c>``, ``qdot_meas_<c>``, ``u_applied_<input>``
where they differ from ``q_<c>``, ``qdot_<c>``, ``u_<input>``).

Timing conventions
------------------
Row ``i`` belongs to ``t_i = i h``; ``x_i = (q_i, qdot_i)`` is the true state there.
The controller's causal timing (:mod:`servoctc.control.controller`) is kept; the sensor
and the actuators insert their samples into it::

          t_{i-K}                 t_i                                  t_{i+1}
    ------+------- ... -----------+------------------------------------+------> t
          | reading r_{i-K}       | the controller gets r_{i-K}        |
          | of x_{i-K}            | (delay_steps = K), solves for      |
          |                       | the command c_i (row i's ``u``)    |
          |                       |                                    |
          |                       | actuator: c_{i-k} (dead time k)    |
          |                       |   -> lag, rate limit, saturation   |
          |                       |   -> w_i (row i's ``u_applied``)   |
          |                       |<========== w_i held ==============>|
          |                       |<== F(t_i) on the points, held ====>|
          |                       |   (payload: the masses from t_i)   |

* **Sensor.** The reading of ``x_j`` at ``t_j`` is ``r_j = Q(q_j + s_q n_j)`` with
  ``n_j`` standard normals of the seed's stream (:mod:`servoctc.control.noise`: the
  normals ``2 n j .. 2 n j + n - 1`` for the positions, the next ``n`` for the
  velocities) and ``Q`` the quantisation ``Q(x) = d rint(x / d)`` (round half to even;
  coordinates with ``d = 0`` are not quantised, those with ``s_q = 0`` get no noise).
  The velocity is ``qdot_j + s_v n'_j`` (``"measured"``) or estimated from the readings
  by the first-order filter ``v_j = (tau v_{j-1} + r_j - r_{j-1}) / (tau + h)``
  (backward Euler of ``s / (tau s + 1)``; ``"difference"`` is ``tau = 0``, the backward
  difference), started at ``v_0 = qdot_0`` (the true initial velocity). The controller
  at ``t_i`` gets the reading of ``t_{i-K}``; before ``t_K`` it gets the first reading
  ``r_0`` (the delay line starts filled with it).
* **Actuators.** The command ``c_i`` (computed at ``t_i`` from the reading) enters a
  dead time of ``k`` samples: the actuator sees ``c_{i-k}`` (the controller's initial
  input ``u_0``, the static balance at ``q^d_0``, before ``t_k``). Its output ``y``
  (one per input, starting at ``y_0 = u_0`` clipped to the saturation) follows the
  first-order lag ``tau y' + y = c`` discretised exactly for the command held over the
  step (ZOH), ``y_{i+1} = a y_i + (1 - a) c_{i-k}`` with ``a = exp(-h / tau)``
  (``a = 0``: no lag); a rate limit ``r`` (N/s) then bounds the change to
  ``|y_{i+1} - y_i| <= r h`` and the saturation clips ``y_{i+1}`` to ``[lower, upper]``.
  The plant gets ``w_i = y_{i+1}`` held on ``[t_i, t_{i+1}]``.
* **Disturbances.** A force ``F_k(t) = s_k(t) f_k`` (N, in the model's axes) on the
  point ``P_k`` is sampled at ``t_i`` and held on ``[t_i, t_{i+1}]``. In the Baumgarte
  plant it is the generalised force ``Q_ext = sum_k J_{P_k}(q_i)^T F_k(t_i)`` added to
  ``Q_g + H u`` in eq. (15) (constant over the step: the points of natural coordinates
  are affine in ``q``, so ``J_P`` is constant and the force follows the material
  point); in MuJoCo it is the force at the point's site and its moment about the
  body's centre of mass at ``t_i`` (``xfrc_applied``). A payload step adds the mass
  ``m`` at the body's centre of mass from the first step with ``t_i >= time``.

Each wrapper keeps the state of its delay lines and filters; :func:`servoctc.simulate`
resets them at the start of a run (:meth:`loop_start`). Driving a wrapper from your own
loop: ``plant.loop_start(q0, qdot0, u0, h, N)``, then per row ``plant.measure(q, qdot)``
and ``plant.step(q, qdot, u, h)`` with the *true* state, which the wrapped plant returns.
"""

from __future__ import annotations

from .native import (
    loop_record_of,
    native_real_loop,
    real_loop_spec,
    real_loop_values,
)
from .options import (
    ActuatorOptions,
    DisturbanceOptions,
    ExternalForce,
    PayloadStep,
    SensorOptions,
    problems,
)
from .wrappers import (
    Actuators,
    Disturbances,
    LoopRecord,
    PlantWrapper,
    Sensor,
    payload_model,
    real_plant,
)

__all__ = [
    "ActuatorOptions",
    "Actuators",
    "DisturbanceOptions",
    "Disturbances",
    "ExternalForce",
    "LoopRecord",
    "PayloadStep",
    "PlantWrapper",
    "Sensor",
    "SensorOptions",
    "loop_record_of",
    "native_real_loop",
    "payload_model",
    "problems",
    "real_loop_spec",
    "real_loop_values",
    "real_plant",
]
