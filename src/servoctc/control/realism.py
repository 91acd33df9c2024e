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

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from .._core import validate as v
from .._core.errors import ConfigError, SimulationError
from .._core.status import Status
from ..backends import PlantSpec, RealLoopSpec
from ..equations.cache import of_geometry
from ..model import Model
from .noise import normals, stream_key, uniforms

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
    "real_loop_spec",
    "real_loop_values",
    "real_plant",
]

#: the sensor's ways to obtain the velocity
VELOCITY_MODES = ("measured", "difference", "filter")
#: the kinds of an external force's time profile
FORCE_KINDS = ("step", "pulse", "sinusoid", "random")

PerName = float | Mapping[str, float]


def _per_name(owner: str, key: str, value: Any, *, minimum: float | None = 0.0) -> PerName:
    """A number, or a table ``{name: number}`` (names checked against the model later)."""
    if isinstance(value, Mapping):
        pairs = v.named_numbers(owner, key, value, error=ConfigError)
        for k, x in pairs:
            if minimum is not None and x < minimum:
                raise ConfigError(
                    f"{owner}: {key}[{k!r}]={x!r} is invalid; expected a number >= {minimum:g}"
                )
        return dict(pairs)
    x = v.finite(owner, key, value, error=ConfigError) if minimum is not None else float(value)
    if minimum is not None and x < minimum:
        raise ConfigError(f"{owner}: {key}={value!r} is invalid; expected a number >= {minimum:g}")
    return x


def _resolve(
    owner: str, key: str, value: PerName, names: Sequence[str], what: str, default: float
) -> np.ndarray:
    """The per-name array of a number or a table (unlisted names get ``default``)."""
    if not isinstance(value, Mapping):
        return np.full(len(names), float(value))
    out = np.full(len(names), float(default))
    for k, x in value.items():
        if k not in names:
            raise ConfigError(
                f"{owner}: {key}[{k!r}] names an unknown {what}; the model's {what}s are "
                f"{list(names)}"
            )
        out[list(names).index(k)] = x
    return out


def _plain(value: PerName) -> Any:
    return dict(value) if isinstance(value, Mapping) else value


def _seed(owner: str, key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**63:
        raise ConfigError(
            f"{owner}: {key}={value!r} is invalid; expected an integer from 0 to 2**63 - 1"
        )
    return int(value)


# -- options ------------------------------------------------------------------------------
@dataclass(frozen=True)
class SensorOptions:
    """What the controller measures (``[sensor]``; see the module doc for the timing).

    Parameters
    ----------
    delay_steps : int
        ``K``: the controller at ``t_i`` sees the reading of ``t_{i-K}`` (default 0).
    noise_std : float or {coordinate: float}
        Standard deviation of the Gaussian noise on the positions, m (a number for every
        coordinate, or per coordinate; default 0).
    velocity_noise_std : float or {coordinate: float}
        Standard deviation of the noise on measured velocities, m/s (``velocity =
        "measured"`` only).
    quantum : float or {coordinate: float}
        Quantisation step of the positions, m (0: none).
    velocity : {"measured", "difference", "filter"}
        The velocity is measured (default), the backward difference of the readings, or
        their first-order filtered derivative with ``filter_time_constant``.
    filter_time_constant : float
        ``tau`` of the derivative filter, s (``velocity = "filter"``, > 0).
    seed : int
        The noise stream's seed (0 to 2**63 - 1).
    """

    delay_steps: int = 0
    noise_std: PerName = 0.0
    velocity_noise_std: PerName = 0.0
    quantum: PerName = 0.0
    velocity: str = "measured"
    filter_time_constant: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        o = "SensorOptions"
        set_ = object.__setattr__
        set_(
            self, "delay_steps", v.integer(o, "delay_steps", self.delay_steps, 0, error=ConfigError)
        )
        for key in ("noise_std", "velocity_noise_std", "quantum"):
            set_(self, key, _per_name(o, key, getattr(self, key)))
        v.choice(o, "velocity", self.velocity, VELOCITY_MODES, error=ConfigError)
        tau = v.non_negative(
            o, "filter_time_constant", self.filter_time_constant, error=ConfigError
        )
        if self.velocity == "filter" and tau <= 0:
            raise ConfigError(
                f"{o}: velocity='filter' needs filter_time_constant > 0 (s), got {tau!r}"
            )
        if self.velocity != "filter" and tau != 0:
            raise ConfigError(
                f"{o}: filter_time_constant={tau!r} is read only with velocity='filter' "
                f"(velocity={self.velocity!r})"
            )
        if self.velocity != "measured" and _nonzero(self.velocity_noise_std):
            raise ConfigError(
                f"{o}: velocity_noise_std is for measured velocities; with "
                f"velocity={self.velocity!r} the velocity is estimated from the noisy positions"
            )
        set_(self, "filter_time_constant", tau)
        set_(self, "seed", _seed(o, "seed", self.seed))

    def to_dict(self) -> dict[str, Any]:
        return {
            "delay_steps": self.delay_steps,
            "noise_std": _plain(self.noise_std),
            "velocity_noise_std": _plain(self.velocity_noise_std),
            "quantum": _plain(self.quantum),
            "velocity": self.velocity,
            "filter_time_constant": self.filter_time_constant,
            "seed": self.seed,
        }


def _nonzero(value: PerName) -> bool:
    vals = value.values() if isinstance(value, Mapping) else (value,)
    return any(x != 0 for x in vals)


@dataclass(frozen=True)
class ActuatorOptions:
    """What the plant gets of the commanded input (``[actuator_dynamics]``).

    Parameters
    ----------
    time_constant : float or {input: float}
        First-order lag ``tau`` per input, s (0: none; default 0).
    rate_limit : float or {input: float}, optional
        Largest rate of change of the actuator output, N/s per input (``None`` or an
        unlisted input: none).
    lower, upper : {input: float}
        Saturation of the actuator output at the plant, N (unlisted: none). Distinct from
        the bounded solver's bounds (``[input_limits]``), which the controller knows.
    dead_time_steps : int
        ``k``: the actuator acts on the command of ``k`` samples earlier (default 0).
    inputs : sequence of str, optional
        The inputs a *number* given as ``time_constant`` or ``rate_limit`` applies to
        (default all; a table names its inputs itself): ``time_constant = 0.05, inputs =
        ("F_T1", "F_T2", "F_T3")`` lags the three fans alike.
    """

    time_constant: PerName = 0.0
    rate_limit: PerName | None = None
    lower: Mapping[str, float] = field(default_factory=dict)
    upper: Mapping[str, float] = field(default_factory=dict)
    dead_time_steps: int = 0
    inputs: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        o = "ActuatorOptions"
        set_ = object.__setattr__
        set_(self, "time_constant", _per_name(o, "time_constant", self.time_constant))
        if self.rate_limit is not None:
            rate = _per_name(o, "rate_limit", self.rate_limit)
            vals = rate.values() if isinstance(rate, Mapping) else (rate,)
            if any(x <= 0 for x in vals):
                raise ConfigError(
                    f"{o}: rate_limit={self.rate_limit!r} is invalid; expected N/s > 0"
                )
            set_(self, "rate_limit", rate)
        for key in ("lower", "upper"):
            val = getattr(self, key)
            if not isinstance(val, Mapping):
                raise ConfigError(f"{o}: {key}={val!r} is invalid; expected a table input -> N")
            set_(self, key, dict(v.named_numbers(o, key, val, what="input", error=ConfigError)))
        for k in set(self.lower) & set(self.upper):
            if self.lower[k] > self.upper[k]:
                raise ConfigError(
                    f"{o}: lower[{k!r}]={self.lower[k]!r} > upper[{k!r}]={self.upper[k]!r}"
                )
        set_(
            self,
            "dead_time_steps",
            v.integer(o, "dead_time_steps", self.dead_time_steps, 0, error=ConfigError),
        )
        if self.inputs is not None:
            if isinstance(self.inputs, str) or not all(isinstance(x, str) for x in self.inputs):
                raise ConfigError(f"{o}: inputs={self.inputs!r} is invalid; expected input names")
            set_(self, "inputs", tuple(self.inputs))

    def to_dict(self) -> dict[str, Any]:
        return {
            "time_constant": _plain(self.time_constant),
            "rate_limit": None if self.rate_limit is None else _plain(self.rate_limit),
            "lower": dict(self.lower),
            "upper": dict(self.upper),
            "dead_time_steps": self.dead_time_steps,
            **({} if self.inputs is None else {"inputs": list(self.inputs)}),
        }


@dataclass(frozen=True)
class ExternalForce:
    """A force ``F(t) = s(t) force`` on the point ``point`` (N, in the model's axes).

    ``s(t)`` is 0 before ``start`` (s) and from ``start + duration`` on (``duration``
    ``None``: never ends), and in between, with ``tau = t - start``:

    * ``"step"``: 1 (``"pulse"``: the same, ``duration`` required);
    * ``"sinusoid"``: ``sin(2 pi frequency_hz tau + phase)`` (``phase`` in rad);
    * ``"random"``: band-limited Gaussian noise of unit standard deviation,
      ``sqrt(2 / J) sum_j cos(w_j tau + p_j)`` with ``J = components`` frequencies
      ``w_j`` uniform in ``[0, 2 pi cutoff_hz]`` and phases ``p_j`` uniform in
      ``[0, 2 pi)`` from the stream of ``seed`` (:mod:`servoctc.control.noise`):
      stationary, spectrum flat up to ``cutoff_hz`` and none above, so ``force`` is the
      standard deviation per axis.
    """

    point: str
    force: tuple[float, ...]
    kind: str = "step"
    start: float = 0.0
    duration: float | None = None
    frequency_hz: float | None = None
    phase: float = 0.0
    cutoff_hz: float | None = None
    seed: int = 0
    components: int = 32

    def __post_init__(self) -> None:
        o = f"ExternalForce on {self.point!r}"
        v.name("ExternalForce", "point", self.point, error=ConfigError)
        kind = v.choice(o, "kind", self.kind, FORCE_KINDS, error=ConfigError)
        try:
            f = tuple(float(x) for x in self.force)
        except (TypeError, ValueError):
            raise ConfigError(
                f"{o}: force={self.force!r} is invalid; expected numbers, N"
            ) from None
        if not f or not all(math.isfinite(x) for x in f):
            raise ConfigError(f"{o}: force={self.force!r} is invalid; expected finite numbers, N")
        object.__setattr__(self, "force", f)
        object.__setattr__(self, "start", v.finite(o, "start", self.start, error=ConfigError))
        if self.duration is not None:
            d = v.positive(o, "duration", self.duration, error=ConfigError)
            object.__setattr__(self, "duration", d)
        elif kind == "pulse":
            raise ConfigError(f"{o}: kind='pulse' needs duration (s)")
        needs = {"sinusoid": "frequency_hz", "random": "cutoff_hz"}
        for k2, key in needs.items():
            val = getattr(self, key)
            if kind == k2:
                if val is None:
                    raise ConfigError(f"{o}: kind={k2!r} needs {key} (Hz)")
                object.__setattr__(self, key, v.positive(o, key, val, error=ConfigError))
            elif val is not None:
                raise ConfigError(f"{o}: {key} is read only with kind={k2!r} (kind={kind!r})")
        object.__setattr__(self, "phase", v.finite(o, "phase", self.phase, error=ConfigError))
        object.__setattr__(self, "seed", _seed(o, "seed", self.seed))
        object.__setattr__(
            self,
            "components",
            v.integer(o, "components", self.components, 1, maximum=4096, error=ConfigError),
        )

    def profile(self, t: Any) -> np.ndarray:
        """``s(t)`` at the times ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        tau = t - self.start
        on = tau >= 0
        if self.duration is not None:
            on &= tau < self.duration
        if self.kind in ("step", "pulse"):
            s = np.ones_like(t)
        elif self.kind == "sinusoid":
            s = np.sin(2 * np.pi * float(self.frequency_hz) * tau + self.phase)
        else:
            J = self.components
            u = uniforms(self.seed, 2 * J)
            w = 2 * np.pi * float(self.cutoff_hz) * u[:J]
            p = 2 * np.pi * u[J:]
            s = math.sqrt(2.0 / J) * np.cos(np.multiply.outer(tau, w) + p).sum(axis=-1)
        return np.where(on, s, 0.0)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"point": self.point, "force": list(self.force), "kind": self.kind}
        d["start"] = self.start
        for key in ("duration", "frequency_hz", "cutoff_hz"):
            if getattr(self, key) is not None:
                d[key] = getattr(self, key)
        if self.kind == "sinusoid":
            d["phase"] = self.phase
        if self.kind == "random":
            d["seed"], d["components"] = self.seed, self.components
        return d


@dataclass(frozen=True)
class PayloadStep:
    """A mass ``mass`` (kg) added to the body ``body`` at its centre of mass from ``time``
    (s) on: the body's mass grows, its centre of mass stays, its moment of inertia about
    the centre of mass stays (about its first point it grows by ``mass |r_C|^2``)."""

    body: str
    mass: float
    time: float

    def __post_init__(self) -> None:
        o = f"PayloadStep on {self.body!r}"
        v.name("PayloadStep", "body", self.body, error=ConfigError)
        object.__setattr__(self, "mass", v.positive(o, "mass", self.mass, error=ConfigError))
        object.__setattr__(self, "time", v.non_negative(o, "time", self.time, error=ConfigError))

    def to_dict(self) -> dict[str, Any]:
        return {"body": self.body, "mass": self.mass, "time": self.time}


@dataclass(frozen=True)
class DisturbanceOptions:
    """External forces and payload steps (``[disturbances]``)."""

    forces: tuple[ExternalForce, ...] = ()
    payload: tuple[PayloadStep, ...] = ()

    def __post_init__(self) -> None:
        o = "DisturbanceOptions"
        for key, cls in (("forces", ExternalForce), ("payload", PayloadStep)):
            items = tuple(getattr(self, key))
            for k, item in enumerate(items):
                if not isinstance(item, cls):
                    raise ConfigError(
                        f"{o}: {key}[{k}]={item!r} is invalid; expected a {cls.__name__}"
                    )
            object.__setattr__(self, key, items)

    def to_dict(self) -> dict[str, Any]:
        return {
            "forces": [f.to_dict() for f in self.forces],
            "payload": [p.to_dict() for p in self.payload],
        }


# -- the options against a model ------------------------------------------------------------
Problem = tuple[tuple[Any, ...], str]


def problems(
    model: Model,
    sensor: SensorOptions | None = None,
    actuators: ActuatorOptions | None = None,
    disturbances: DisturbanceOptions | None = None,
) -> list[Problem]:
    """What in the options does not fit ``model``: ``(key path, message)`` per problem,
    the key path as in a scenario file (``("sensor", "noise_std", "x9")``)."""
    out: list[Problem] = []

    def names(table: str, key: str, value: Any, known: Sequence[str], what: str) -> None:
        if isinstance(value, Mapping):
            for k in value:
                if k not in known:
                    out.append(
                        ((table, key, k), f"unknown {what}; the model's {what}s are {list(known)}")
                    )

    if sensor is not None:
        for key in ("noise_std", "velocity_noise_std", "quantum"):
            names("sensor", key, getattr(sensor, key), model.coordinates, "coordinate")
    if actuators is not None:
        for key in ("time_constant", "rate_limit", "lower", "upper"):
            names("actuator_dynamics", key, getattr(actuators, key), model.input_names, "input")
        for k, nm in enumerate(actuators.inputs or ()):
            if nm not in model.input_names:
                out.append(
                    (
                        ("actuator_dynamics", "inputs", k),
                        f"{nm!r} is not an input; the model's inputs are {list(model.input_names)}",
                    )
                )
    if disturbances is not None:
        for k, f in enumerate(disturbances.forces):
            loc = ("disturbances", "forces", k)
            if f.point not in model.point_names:
                out.append(
                    (
                        (*loc, "point"),
                        f"{f.point!r} is not a point of model {model.name!r} "
                        f"({', '.join(model.point_names)})",
                    )
                )
            if len(f.force) != len(model.axes):
                out.append(
                    (
                        (*loc, "force"),
                        f"expected {len(model.axes)} components along the model's axes "
                        f"{list(model.axes)} (N), got {len(f.force)}",
                    )
                )
        bodies = [b.name for b in model.bodies]
        for k, p in enumerate(disturbances.payload):
            if p.body not in bodies:
                out.append(
                    (
                        ("disturbances", "payload", k, "body"),
                        f"{p.body!r} is not a body of model {model.name!r} ({', '.join(bodies)})",
                    )
                )
    return out


def _raise_first(owner: str, found: list[Problem]) -> None:
    if found:
        loc, msg = found[0]
        path = ".".join(str(x) for x in loc[1:])
        raise ConfigError(f"{owner}: {path}: {msg}")


# -- the record of a run -------------------------------------------------------------------
@dataclass(frozen=True)
class LoopRecord:
    """What the wrappers recorded over a run, one row per ``t_i``: the measured state the
    controller got (``None`` without a sensor) and the input applied to the plant on
    ``[t_i, t_{i+1}]`` (``None`` without actuator dynamics)."""

    q_meas: np.ndarray | None = None
    qdot_meas: np.ndarray | None = None
    u_applied: np.ndarray | None = None

    def rows(self, k: int) -> LoopRecord:
        def cut(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[:k].copy()

        return LoopRecord(cut(self.q_meas), cut(self.qdot_meas), cut(self.u_applied))

    def merged(self, other: LoopRecord) -> LoopRecord:
        """This record with the entries it lacks taken from ``other`` (the inner one)."""
        return LoopRecord(
            *(a if a is not None else b for a, b in zip(self._items(), other._items(), strict=True))
        )

    def _items(self) -> tuple[Any, Any, Any]:
        return self.q_meas, self.qdot_meas, self.u_applied


# -- the wrappers ---------------------------------------------------------------------------
class PlantWrapper:
    """The base of the wrappers: a plant around ``plant`` (its ``model``); what a wrapper
    does not change it forwards (the loop's protocol: :meth:`loop_start`, :meth:`measure`,
    :meth:`step`, :meth:`step_loaded`, :meth:`loop_record`)."""

    kind = "wrapper"

    def __init__(self, plant: Any) -> None:
        if not callable(getattr(plant, "step", None)) or not isinstance(
            getattr(plant, "model", None), Model
        ):
            raise ConfigError(
                f"{type(self).__name__}: plant {type(plant).__name__} is not a plant; expected "
                "an object with model and step(q, qdot, u, h) -> (q, qdot)"
            )
        self.plant = plant
        self.model: Model = plant.model
        self._h: float | None = None
        self._N = -1

    # the loop's protocol (servoctc.simulate calls these)
    def loop_start(self, q0: Any, qdot0: Any, u0: Any, h: float, N: int) -> None:
        """Reset delay lines, filters and counters for a run of ``N`` steps of ``h`` (s)
        from the true state ``(q0, qdot0)`` with the controller's initial input ``u0``."""
        self._h, self._N = float(h), int(N)
        inner = getattr(self.plant, "loop_start", None)
        if callable(inner):
            inner(q0, qdot0, u0, h, N)

    def measure(self, q: Any, qdot: Any) -> tuple[np.ndarray, np.ndarray]:
        """The measurement the controller gets at the current row of the true state."""
        inner = getattr(self.plant, "measure", None)
        return inner(q, qdot) if callable(inner) else (np.asarray(q), np.asarray(qdot))

    def step(self, q: Any, qdot: Any, u: Any, h: float) -> tuple[np.ndarray, np.ndarray]:
        return self.step_loaded(q, qdot, u, h, ())

    def step_loaded(
        self, q: Any, qdot: Any, u: Any, h: float, loads: Sequence[Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step` with the loads of outer :class:`Disturbances` passed through."""
        return _step_loaded(self.plant, q, qdot, u, h, loads)

    def loop_record(self, u_last: Any = None) -> LoopRecord:
        """The record of the run (``u_last``: the command of the last row, which no plant
        step applies; the actuators record what they would apply)."""
        inner = getattr(self.plant, "loop_record", None)
        return inner(u_last) if callable(inner) else LoopRecord()

    def describe(self) -> dict[str, Any]:
        inner = getattr(self.plant, "describe", None)
        d = dict(inner()) if callable(inner) else {"type": type(self.plant).__name__}
        d[self.kind] = self.options.to_dict()  # type: ignore[attr-defined]
        return d

    def _require_started(self) -> float:
        if self._h is None:
            raise ConfigError(
                f"{type(self).__name__}: call loop_start(q0, qdot0, u0, h, N) before the "
                "first measure or step (servoctc.simulate does)"
            )
        return self._h


class Sensor(PlantWrapper):
    """The plant measured by a sensor (:class:`SensorOptions`; timing in the module doc)."""

    kind = "sensor"

    def __init__(self, plant: Any, options: SensorOptions | None = None) -> None:
        super().__init__(plant)
        o = SensorOptions() if options is None else options
        if not isinstance(o, SensorOptions):
            raise ConfigError(f"Sensor: options must be SensorOptions, got {o!r}")
        self.options = o
        _raise_first("Sensor", problems(self.model, sensor=o))
        c = self.model.coordinates
        own = "Sensor"
        self.noise_std = _resolve(own, "noise_std", o.noise_std, c, "coordinate", 0.0)
        self.velocity_noise_std = _resolve(
            own, "velocity_noise_std", o.velocity_noise_std, c, "coordinate", 0.0
        )
        self.quantum = _resolve(own, "quantum", o.quantum, c, "coordinate", 0.0)
        self.tau = o.filter_time_constant
        self._noisy = bool(np.any(self.noise_std > 0) or np.any(self.velocity_noise_std > 0))

    def loop_start(self, q0: Any, qdot0: Any, u0: Any, h: float, N: int) -> None:
        super().loop_start(q0, qdot0, u0, h, N)
        n = self.model.n
        rows = N + 1
        self._i = 0
        self._noise = (
            normals(self.options.seed, 0, 2 * n * rows).reshape(rows, 2 * n)
            if self._noisy
            else None
        )
        self._R = np.full((rows, n), np.nan)  # readings r_j
        self._V = np.full((rows, n), np.nan)  # velocity readings
        self.Qm, self.Vm = np.full((rows, n), np.nan), np.full((rows, n), np.nan)
        self._qdot0 = np.array(qdot0, dtype=float)

    def reading(self, j: int, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The reading ``(r_j, v_j)`` of the true state at ``t_j`` (needs ``r_{j-1}``)."""
        h, n = self._require_started(), self.model.n
        r = np.array(q, dtype=float)
        vq = np.array(qdot, dtype=float)
        if self._noise is not None:
            nz = self._noise[j]
            sq, sv = self.noise_std, self.velocity_noise_std
            r = np.where(sq > 0, r + sq * nz[:n], r)
            vq = np.where(sv > 0, vq + sv * nz[n:], vq)
        d = self.quantum
        if np.any(d > 0):
            safe = np.where(d > 0, d, 1.0)
            r = np.where(d > 0, safe * np.rint(r / safe), r)
        if self.options.velocity != "measured":
            if j == 0:
                vq = self._qdot0.copy()
            else:
                vq = (self.tau * self._V[j - 1] + (r - self._R[j - 1])) / (self.tau + h)
        return r, vq

    def measure(self, q: Any, qdot: Any) -> tuple[np.ndarray, np.ndarray]:
        q, qdot = super().measure(q, qdot)
        self._require_started()
        j = self._i
        if j >= self._R.shape[0]:
            raise ConfigError(f"Sensor: more rows measured than the {self._N} steps started")
        self._R[j], self._V[j] = self.reading(j, q, qdot)
        src = max(j - self.options.delay_steps, 0)
        self.Qm[j], self.Vm[j] = self._R[src], self._V[src]
        self._i = j + 1
        return self.Qm[j].copy(), self.Vm[j].copy()

    def loop_record(self, u_last: Any = None) -> LoopRecord:
        own = LoopRecord(self.Qm, self.Vm, None) if self._h is not None else LoopRecord()
        return own.merged(super().loop_record(u_last))


class Actuators(PlantWrapper):
    """The plant driven through actuator dynamics (:class:`ActuatorOptions`)."""

    kind = "actuator_dynamics"

    def __init__(self, plant: Any, options: ActuatorOptions | None = None) -> None:
        super().__init__(plant)
        o = ActuatorOptions() if options is None else options
        if not isinstance(o, ActuatorOptions):
            raise ConfigError(f"Actuators: options must be ActuatorOptions, got {o!r}")
        self.options = o
        _raise_first("Actuators", problems(self.model, actuators=o))
        names = self.model.input_names
        own = "Actuators"
        self.time_constant = _resolve(own, "time_constant", o.time_constant, names, "input", 0.0)
        rate = math.inf if o.rate_limit is None else o.rate_limit
        self.rate_limit = _resolve(own, "rate_limit", rate, names, "input", math.inf)
        if o.inputs is not None:  # a number applies to these inputs only
            off = np.array([nm not in o.inputs for nm in names])
            if not isinstance(o.time_constant, Mapping):
                self.time_constant[off] = 0.0
            if not isinstance(rate, Mapping):
                self.rate_limit[off] = math.inf
        self.lower = _resolve(own, "lower", o.lower, names, "input", -math.inf)
        self.upper = _resolve(own, "upper", o.upper, names, "input", math.inf)
        self.dead_time_steps = o.dead_time_steps

    def coefficients(self, h: float) -> np.ndarray:
        """``a = exp(-h / tau)`` per input (0 where ``tau = 0``; the C library's ``exp``,
        as the compiled loop takes it from here)."""
        return np.array([math.exp(-h / tau) if tau > 0 else 0.0 for tau in self.time_constant])

    def loop_start(self, q0: Any, qdot0: Any, u0: Any, h: float, N: int) -> None:
        super().loop_start(q0, qdot0, u0, h, N)
        u0 = np.array(u0, dtype=float)
        self._a = self.coefficients(h)
        self._y = np.clip(u0, self.lower, self.upper)
        self._line = [u0.copy() for _ in range(self.dead_time_steps)]
        self._i = 0
        self.W = np.full((N + 1, self.model.l), np.nan)

    def actuate(self, c: Any) -> np.ndarray:
        """The output ``w_i`` for the command ``c_i`` of the current row; advances."""
        h = self._require_started()
        c = np.array(c, dtype=float)
        if self.dead_time_steps:
            self._line.append(c)
            c = self._line.pop(0)
        a, y = self._a, self._y
        y1 = np.where(a > 0, a * y + (1.0 - a) * c, c)
        r = self.rate_limit
        limited = np.isfinite(r)
        if np.any(limited):
            dy = y1 - y
            y1 = np.where(limited, y + np.clip(dy, -r * h, r * h), y1)
        y1 = np.clip(y1, self.lower, self.upper)
        self._y = y1
        if self._i < self.W.shape[0]:
            self.W[self._i] = y1
        self._i += 1
        return y1.copy()

    def step_loaded(
        self, q: Any, qdot: Any, u: Any, h: float, loads: Sequence[Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        return _step_loaded(self.plant, q, qdot, self.actuate(u), h, loads)

    def loop_record(self, u_last: Any = None) -> LoopRecord:
        if self._h is None:
            return super().loop_record(u_last)
        if u_last is not None and self._i < self.W.shape[0]:
            self.actuate(u_last)
        return LoopRecord(None, None, self.W).merged(super().loop_record(u_last))


@dataclass(frozen=True)
class _Load:
    """The disturbances of one step: point forces and the payload model in effect."""

    forces: tuple[tuple[str, np.ndarray], ...]
    payload: tuple[PayloadStep, ...]


class Disturbances(PlantWrapper):
    """The plant under external forces and payload steps (:class:`DisturbanceOptions`)."""

    kind = "disturbances"

    def __init__(self, plant: Any, options: DisturbanceOptions | None = None) -> None:
        super().__init__(plant)
        o = DisturbanceOptions() if options is None else options
        if not isinstance(o, DisturbanceOptions):
            raise ConfigError(f"Disturbances: options must be DisturbanceOptions, got {o!r}")
        self.options = o
        _raise_first("Disturbances", problems(self.model, disturbances=o))

    def loop_start(self, q0: Any, qdot0: Any, u0: Any, h: float, N: int) -> None:
        super().loop_start(q0, qdot0, u0, h, N)
        t = np.arange(N + 1) * float(h)
        #: per force, its value F(t_i) at every row (rows x axes), N
        self.F = [np.multiply.outer(f.profile(t), np.array(f.force)) for f in self.options.forces]
        self._t = t
        self._i = 0

    def _load(self, i: int) -> _Load:
        """The loads of row ``i``."""
        forces = tuple((f.point, F[i]) for f, F in zip(self.options.forces, self.F, strict=True))
        ti = self._t[i] if i < self._t.size else i * float(self._h or 0.0)
        payload = tuple(p for p in self.options.payload if ti >= p.time - 1e-9 * max(1.0, p.time))
        return _Load(forces, payload)

    def step_loaded(
        self, q: Any, qdot: Any, u: Any, h: float, loads: Sequence[Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        self._require_started()
        own = self._load(self._i)
        self._i += 1
        return _step_loaded(self.plant, q, qdot, u, h, (*loads, own))


def real_plant(
    plant: Any,
    sensor: SensorOptions | None = None,
    actuators: ActuatorOptions | None = None,
    disturbances: DisturbanceOptions | None = None,
) -> Any:
    """``Sensor(Actuators(Disturbances(plant)))`` with the given options (a wrapper only
    for the options given; ``plant`` itself when none is)."""
    if disturbances is not None:
        plant = Disturbances(plant, disturbances)
    if actuators is not None:
        plant = Actuators(plant, actuators)
    if sensor is not None:
        plant = Sensor(plant, sensor)
    return plant


# -- loads on the wrapped plants -------------------------------------------------------------
def _step_loaded(
    plant: Any, q: Any, qdot: Any, u: Any, h: float, loads: Sequence[_Load]
) -> tuple[np.ndarray, np.ndarray]:
    """One step of ``plant`` under ``loads``: through a wrapper's ``step_loaded``, a plant's
    own ``step_loaded``, or the adapter of a Baumgarte or MuJoCo plant."""
    own = getattr(plant, "step_loaded", None)
    if callable(own):
        return own(q, qdot, u, h, loads)
    if not loads or all(not ld.forces and not ld.payload for ld in loads):
        return plant.step(q, qdot, u, h)
    return _adapter(plant).step(q, qdot, u, h, loads)


_ADAPTERS: dict[int, Any] = {}


def _adapter(plant: Any) -> Any:
    key = id(plant)
    ad = _ADAPTERS.get(key)
    if ad is None or ad.plant is not plant:
        if isinstance(getattr(plant, "spec", None), PlantSpec) and hasattr(plant, "backend"):
            ad = _BaumgarteLoads(plant)
        elif getattr(plant, "mj_model", None) is not None:
            ad = _MujocoLoads(plant)
        else:
            raise ConfigError(
                f"Disturbances: plant {type(plant).__name__} cannot take external forces or "
                "payload steps; expected a Baumgarte or MuJoCo plant, or a plant with "
                "step_loaded(q, qdot, u, h, loads)"
            )
        if len(_ADAPTERS) > 64:
            _ADAPTERS.clear()
        _ADAPTERS[key] = ad
    return ad


def payload_model(model: Model, payload: Sequence[PayloadStep]) -> Model:
    """``model`` with the payload masses added (:meth:`Model.with_inertia`: the geometry is
    shared, only ``M``, ``M^-1`` and ``Q_g`` change)."""
    if not payload:
        return model
    added: dict[str, float] = {}
    for p in payload:
        added[p.body] = added.get(p.body, 0.0) + p.mass
    bodies = []
    for b in model.bodies:
        dm = added.get(b.name, 0.0)
        if dm == 0.0:
            bodies.append(b)
            continue
        change: dict[str, Any] = {"mass": float(b.mass) + dm}
        if getattr(b, "inertia_about", "com") == "first_point":
            change["inertia"] = float(b.inertia) + dm * float(np.dot(b.com, b.com))
        bodies.append(replace(b, **change))
    label = "+".join(f"{p.mass:g} kg on {p.body}" for p in payload)
    return model.with_inertia(bodies, name=f"{model.name} ({label})")


def point_force_matrix(model: Model, points: Sequence[str]) -> Any:
    """``q -> [J_P1^T, J_P2^T, ...]`` (n x dim k): the generalised force of forces on the
    points per unit force (a CasADi function, built once per geometry), and whether it is
    constant (points affine in ``q``, as in natural coordinates)."""
    key = ("point_force_matrix", tuple(points))

    def build() -> tuple[ca.Function, bool]:
        kin = model.kinematics
        J = ca.horzcat(*(kin.point_jacobian(p).T for p in points))
        constant = bool(ca.jacobian(ca.vec(J), kin.q).nnz() == 0)
        return ca.Function("point_force_matrix", [kin.q], [J]), constant

    return of_geometry(model).get(key, build)


class _BaumgarteLoads:
    """External forces and payloads on a Baumgarte plant: the generalised force
    ``sum J_P^T F`` added to ``Q_g`` (its backend's ``step_forced``), the payload by a
    plant of the heavier model (same geometry, same backend)."""

    def __init__(self, plant: Any) -> None:
        self.plant = plant
        self._runners: dict[tuple, Any] = {}
        self._J: dict[tuple[str, ...], tuple[Any, np.ndarray | None]] = {}

    def runner(self, payload: tuple[PayloadStep, ...]) -> Any:
        key = tuple((p.body, p.mass, p.time) for p in payload)
        r = self._runners.get(key)
        if r is None:
            spec = self.plant.spec
            md = payload_model(spec.model, payload)
            r = self.plant.backend.plant_runner(spec.for_case(md))
            if not callable(getattr(r, "step_forced", None)):
                raise ConfigError(
                    f"Disturbances: the {self.plant.backend.name} backend's plant has no "
                    "step_forced (external forces)"
                )
            self._runners[key] = r
        return r

    def generalized_force(self, q: np.ndarray, forces: Sequence[tuple[str, np.ndarray]]) -> Any:
        md = self.plant.model
        if not forces:
            return np.zeros(md.n)
        pts = tuple(p for p, _ in forces)
        if pts not in self._J:
            f, constant = point_force_matrix(md, pts)
            self._J[pts] = (f, np.array(f(q), dtype=float) if constant else None)
        f, J = self._J[pts]
        if J is None:
            J = np.array(f(q), dtype=float)
        return J @ np.concatenate([F for _, F in forces])

    def step(self, q: Any, qdot: Any, u: Any, h: float, loads: Sequence[_Load]) -> Any:
        forces = tuple(f for ld in loads for f in ld.forces)
        payload = tuple(p for ld in loads for p in ld.payload)
        q = np.asarray(q, dtype=float)
        Qe = self.generalized_force(q, forces)
        status, q1, v1 = self.runner(payload).step_forced(q, qdot, u, Qe, h)
        if status is not Status.OK:
            raise SimulationError(status.message, t=float("nan"))
        return q1.copy(), v1.copy()


class _MujocoLoads:
    """External forces and payloads on a MuJoCo plant (duck-typed: ``mj_model``,
    ``mj_data``, ``coordinates``, ``export``): each force at its point's site as
    ``xfrc_applied`` of the site's body (the force and its moment about the body's centre
    of mass at the start of the step); the payload by a MuJoCo plant of the heavier
    model."""

    def __init__(self, plant: Any) -> None:
        import mujoco

        self._mj = mujoco
        self.plant = plant
        self._plants: dict[tuple, Any] = {(): plant}
        self._axes = [("x", "y", "z").index(a) for a in plant.model.axes]

    def variant(self, payload: tuple[PayloadStep, ...]) -> Any:
        key = tuple((p.body, p.mass, p.time) for p in payload)
        p = self._plants.get(key)
        if p is None:
            base = self.plant
            md = payload_model(base.model, payload)
            p = type(base)(md, substeps=base.substeps, unilateral_cables=base.unilateral_cables)
            self._plants[key] = p
        return p

    def step(self, q: Any, qdot: Any, u: Any, h: float, loads: Sequence[_Load]) -> Any:
        mj = self._mj
        payload = tuple(p for ld in loads for p in ld.payload)
        p = self.variant(payload)
        m, d = p.mj_model, p.mj_data
        m.opt.timestep = h / p.substeps
        d.qpos[:], d.qvel[:] = p.coordinates.to_mujoco(q, qdot)
        d.ctrl[:] = u
        mj.mj_kinematics(m, d)  # site_xpos and the bodies' centres of mass xipos
        d.xfrc_applied[:] = 0.0
        for point, F in (f for ld in loads for f in ld.forces):
            sid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, point)
            if sid < 0:
                raise ConfigError(f"Disturbances: the MuJoCo model has no site {point!r}")
            b = int(m.site_bodyid[sid])
            Fw = np.zeros(3)
            Fw[self._axes] = F
            d.xfrc_applied[b, :3] += Fw
            d.xfrc_applied[b, 3:] += np.cross(d.site_xpos[sid] - d.xipos[b], Fw)
        mj.mj_step(m, d, p.substeps)
        d.xfrc_applied[:] = 0.0
        if not math.isfinite(float(d.qpos.sum() + d.qvel.sum())):
            raise SimulationError("the MuJoCo plant's state is not finite", t=float("nan"))
        return p.coordinates.from_mujoco(d.qpos, d.qvel)


# -- the whole loop on a backend ------------------------------------------------------------
def _parts(plant: Any) -> tuple[dict[str, PlantWrapper], Any] | None:
    """The wrappers around the innermost plant by kind, and that plant (None if a kind
    appears twice)."""
    parts: dict[str, PlantWrapper] = {}
    p = plant
    while isinstance(p, PlantWrapper):
        if p.kind in parts:
            return None
        parts[p.kind] = p
        p = p.plant
    return parts, p


def real_loop_spec(plant: Any, h: float, N: int) -> RealLoopSpec | None:
    """The :class:`~servoctc.backends.RealLoopSpec` of the wrappers around ``plant`` for a
    run of ``N`` steps of ``h`` (s): the values a backend's whole-loop call runs, the same
    the wrappers step with. ``None`` if they cannot be given as values (a kind of wrapper
    twice; a force on a point that is not affine in ``q``)."""
    found = _parts(plant)
    if found is None or not found[0]:
        return None
    parts, base = found
    return real_loop_values(
        base.model,
        getattr(parts.get("sensor"), "options", None),
        getattr(parts.get("actuator_dynamics"), "options", None),
        getattr(parts.get("disturbances"), "options", None),
        h,
        N,
    )


class _Stub:
    """A plant that only has a model (to resolve options against it)."""

    def __init__(self, model: Model) -> None:
        self.model = model

    def step(self, q: Any, qdot: Any, u: Any, h: float) -> Any:  # pragma: no cover
        raise AssertionError("a stub plant is never stepped")


def real_loop_values(
    model: Model,
    sensor: SensorOptions | None,
    actuators: ActuatorOptions | None,
    disturbances: DisturbanceOptions | None,
    h: float,
    N: int,
) -> RealLoopSpec | None:
    """:func:`real_loop_spec` from the options and the plant's model (the payload stages
    are that model's). ``None`` for a force on a point that is not affine in ``q``."""
    sen = act = dis = None
    if sensor is not None:
        s = Sensor(_Stub(model), sensor)
        sen = {
            "delay": sensor.delay_steps,
            "velocity": 0 if sensor.velocity == "measured" else 1,
            "tau_f": s.tau,
            "key": stream_key(sensor.seed),
            "sq": s.noise_std,
            "sv": s.velocity_noise_std,
            "quantum": s.quantum,
        }
    if actuators is not None:
        a = Actuators(_Stub(model), actuators)
        act = {
            "dead": a.dead_time_steps,
            "lag": a.coefficients(h),
            "rate": a.rate_limit,
            "lo": a.lower,
            "hi": a.upper,
        }
    if disturbances is not None:
        d = Disturbances(_Stub(model), disturbances)
        t = np.arange(N + 1) * float(h)
        F = [np.multiply.outer(f.profile(t), np.array(f.force)) for f in d.options.forces]
        pts = tuple(f.point for f in d.options.forces)
        J = None
        if pts:
            fn, constant = point_force_matrix(model, pts)
            if not constant:
                return None
            J = np.array(fn(np.zeros(model.n)), dtype=float)
        keys: dict[tuple, int] = {(): 0}
        stages = [model]
        stage = np.zeros(N + 1, dtype=np.intc)
        qext = np.zeros((N + 1, model.n))
        for i in range(N + 1):
            if J is not None:  # as _BaumgarteLoads.generalized_force computes it
                qext[i] = J @ np.concatenate([Fk[i] for Fk in F])
            pay = tuple(p for p in d.options.payload if t[i] >= p.time - 1e-9 * max(1.0, p.time))
            key = tuple((p.body, p.mass, p.time) for p in pay)
            if key not in keys:
                keys[key] = len(stages)
                stages.append(payload_model(model, pay))
            stage[i] = keys[key]
        dis = {"qext": qext, "stage": stage, "stages": stages}
    return RealLoopSpec(sen, act, dis)


def loop_record_of(spec: RealLoopSpec, Rq: Any, Rv: Any, W: Any) -> LoopRecord:
    """The :class:`LoopRecord` of a backend's run of ``spec``: the readings ``Rq``, ``Rv``
    of each row delayed by the sensor (row ``max(i - K, 0)``), the applied inputs ``W``."""
    qm = vm = w = None
    if spec.sensor is not None:
        src = np.maximum(np.arange(np.shape(Rq)[0]) - int(spec.sensor["delay"]), 0)
        qm, vm = np.array(Rq)[src], np.array(Rv)[src]
    if spec.actuators is not None:
        w = np.array(W, dtype=float)
    return LoopRecord(qm, vm, w)


class _NativeRealLoop:
    """A backend's whole-loop runner of the real loop, with the record of the run."""

    def __init__(self, binding: Any, spec: RealLoopSpec) -> None:
        self.binding, self.spec = binding, spec

    def run(self, *args: Any) -> tuple[int, Any]:
        return self.binding.run(*args)

    @property
    def active_changes(self) -> int:
        return int(getattr(self.binding, "active_changes", 0))

    def loop_record(self) -> LoopRecord:
        b = self.binding
        return loop_record_of(self.spec, b.Rq, b.Rv, b.W)


def native_real_loop(controller: Any, plant: Any, N: int) -> Any:
    """The backend's whole-loop runner for ``controller`` and the real loop ``plant``
    (wrappers of this module around a Baumgarte plant on the controller's backend, which
    offers ``closed_loop_real``: the compiled one), else ``None`` (then
    :func:`servoctc.simulate` steps the loop from Python, with the same numbers)."""
    found = _parts(plant)
    if found is None or not found[0]:
        return None
    base = found[1]
    spec = getattr(base, "spec", None)
    if not isinstance(spec, PlantSpec) or getattr(base, "backend", None) is not controller.backend:
        return None
    make = getattr(controller.backend, "closed_loop_real", None)
    if make is None:
        return None
    rspec = real_loop_spec(plant, controller.h, N)
    if rspec is None:
        return None
    return _NativeRealLoop(make(controller.spec, spec, rspec, N), rspec)
