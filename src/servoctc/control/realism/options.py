"""The options of the real loop's sensor, actuators and disturbances (frozen, validated;
see :mod:`servoctc.control.realism`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..._core import validate as v
from ..._core.errors import ConfigError
from ...model import Model
from ..noise import uniforms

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


def resolve_per_name(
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


def raise_first(owner: str, found: list[Problem]) -> None:
    if found:
        loc, msg = found[0]
        path = ".".join(str(x) for x in loc[1:])
        raise ConfigError(f"{owner}: {path}: {msg}")


# -- the record of a run -------------------------------------------------------------------
