"""The real loop's plant wrappers: the sensor, the actuators and the disturbances around any
plant, and the loads they apply (see :mod:`servoctc.control.realism`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from ..._core.errors import ConfigError, SimulationError
from ..._core.status import Status
from ...backends import PlantSpec
from ...equations.cache import of_geometry
from ...model import Model
from ..noise import normals
from .options import (
    ActuatorOptions,
    DisturbanceOptions,
    PayloadStep,
    SensorOptions,
    problems,
    raise_first,
    resolve_per_name,
)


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
        raise_first("Sensor", problems(self.model, sensor=o))
        c = self.model.coordinates
        own = "Sensor"
        self.noise_std = resolve_per_name(own, "noise_std", o.noise_std, c, "coordinate", 0.0)
        self.velocity_noise_std = resolve_per_name(
            own, "velocity_noise_std", o.velocity_noise_std, c, "coordinate", 0.0
        )
        self.quantum = resolve_per_name(own, "quantum", o.quantum, c, "coordinate", 0.0)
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
        raise_first("Actuators", problems(self.model, actuators=o))
        names = self.model.input_names
        own = "Actuators"
        self.time_constant = resolve_per_name(
            own, "time_constant", o.time_constant, names, "input", 0.0
        )
        rate = math.inf if o.rate_limit is None else o.rate_limit
        self.rate_limit = resolve_per_name(own, "rate_limit", rate, names, "input", math.inf)
        if o.inputs is not None:  # a number applies to these inputs only
            off = np.array([nm not in o.inputs for nm in names])
            if not isinstance(o.time_constant, Mapping):
                self.time_constant[off] = 0.0
            if not isinstance(rate, Mapping):
                self.rate_limit[off] = math.inf
        self.lower = resolve_per_name(own, "lower", o.lower, names, "input", -math.inf)
        self.upper = resolve_per_name(own, "upper", o.upper, names, "input", math.inf)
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
        raise_first("Disturbances", problems(self.model, disturbances=o))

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
            ad = BaumgarteLoads(plant)
        elif getattr(plant, "mj_model", None) is not None:
            ad = MujocoLoads(plant)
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


class BaumgarteLoads:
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


class MujocoLoads:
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
