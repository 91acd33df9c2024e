"""The real loop on a backend: the values the one-call C loop reads, and the record it
fills (see :mod:`servoctc.control.realism`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ...backends import PlantSpec, RealLoopSpec
from ...model import Model
from ..noise import stream_key
from .options import ActuatorOptions, DisturbanceOptions, SensorOptions
from .wrappers import (
    Actuators,
    Disturbances,
    LoopRecord,
    PlantWrapper,
    Sensor,
    payload_model,
    point_force_matrix,
)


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
            if J is not None:  # as BaumgarteLoads.generalized_force computes it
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
