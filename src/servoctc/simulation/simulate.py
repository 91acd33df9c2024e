"""Closed-loop simulation: controller and plant in the loop of the paper's Fig. 2.

Loop, for ``i = 0 .. N`` with ``t_i = i h`` and ``N = t_final / h``::

    measure (q_i, qdot_i)                       -> row i of the result
    z_{i+1} = controller.step(z_i, q_i, qdot_i, p(t_{i+1}))
    (q_{i+1}, qdot_{i+1}) = plant.step(q_i, qdot_i, u_{i+1}, h)    (i < N)

The controller step at ``t_N`` is also computed, so that the last row carries
an input like every other.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError, ConvergenceError, ModelError, SimulationError
from .._core.validate import positive
from ..control import Plant, ServoConstraintCTC, native_closed_loop
from ..control.diagnostics import plant_failure
from ..control.realism import native_real_loop
from ..model import Model
from ..trajectories import Reference
from .limits import InputLimits
from .result import SimulationResult
from .trace import Trace, finish_native

__all__ = ["MAX_STEPS", "simulate", "steps"]


#: the most steps one simulate() call takes (its arrays then need about 3 GB)
MAX_STEPS = int(WORK_BOUNDS["steps"].high)


def steps(t_final: float, h: float) -> int:
    """The number of control steps ``N = t_final / h``, checked to be whole and at most
    :data:`MAX_STEPS` (:class:`~servoctc.ConfigError` otherwise)."""
    t_final = positive("simulate", "t_final", t_final, error=ConfigError)
    ratio = t_final / h
    if ratio > MAX_STEPS:
        raise ConfigError(
            f"simulate: t_final={t_final!r} s with h={h!r} s is {ratio:.3g} steps, more than "
            f"{MAX_STEPS:.0e}; choose a larger step or a shorter run"
        )
    N = round(ratio)
    if N < 1 or abs(N * h - t_final) > 1e-9 * max(1.0, t_final):
        raise ConfigError(
            f"simulate: t_final={t_final!r} s is not a whole number of control steps "
            f"h={h!r} s; choose t_final = N*h"
        )
    return N


def simulate(
    model: Model,
    controller: ServoConstraintCTC,
    plant: Plant,
    reference: Reference,
    *,
    t_final: float,
    q0: Any,
    qdot0: Any | None = None,
    qd0: Any | None = None,
    yd0: Any | None = None,
    constraint_tol: float = 1e-8,
    callback: Callable[[int, int], None] | None = None,
    info: dict[str, Any] | None = None,
    limits: InputLimits | None = None,
) -> SimulationResult:
    """Simulate the closed loop from ``t = 0`` to ``t_final``.

    Parameters
    ----------
    model, controller
        The controller must be built on ``model``.
    plant : Plant
        A :class:`~servoctc.BaumgartePlant`, or any object with ``model`` and
        ``step(q, qdot, u, h) -> (q, qdot)`` (:class:`~servoctc.control.Plant`). Its model
        may differ from the controller's in its parameters only (same coordinates, inputs,
        points). A compiled Baumgarte plant with a compiled controller runs the whole loop
        in one call of the generated code; any other pair is stepped from Python.
    reference : Reference
        ``p(t)``, one profile per model output.
    t_final : float
        Final time, s; a whole number of controller steps ``h``.
    q0, qdot0 : array_like
        Actual initial state (``qdot0`` default zero). It must satisfy the
        geometric constraints within ``constraint_tol``.
    qd0, yd0 : array_like
        Desired start (default ``qd0 = q0``, ``yd0 = 0``); it must satisfy the
        geometric constraints and the servo-constraints at ``t = 0``.
    callback : callable(i, N), optional
        Called after each step, e.g. for a progress bar.
    info : dict, optional
        Metadata stored in ``result.info`` (e.g. the resolved scenario).
    limits : InputLimits, optional
        Input limits. The violations of a completed run are in
        ``result.info.input_limits`` (one pass over the input history); with
        ``on_violation="raise"`` every step is checked and the run stops at the first
        violation with :class:`~servoctc.simulation.limits.InputLimitError` (``exc.result`` has the
        rows up to and including the violating step).

    Raises
    ------
    ConfigError
        On invalid arguments (``t_final``, the plant, the reference object).
    ModelError
        On initial states or references inconsistent with the model.
    ConvergenceError
        If a control step does not converge; ``exc.result`` holds the rows so far.
    SimulationError
        If the plant state becomes non-finite; ``exc.result`` likewise.
    """
    plant_model = _check_args(model, controller, plant, reference)
    reference = reference.ordered_for(model.output_names)
    h = controller.h
    N = steps(t_final, h)
    q, qdot = _initial_state(model, plant_model, q0, qdot0, constraint_tol)
    p_all = _reference_samples(model, reference, N, h)
    loop = controller.loop(
        reference,
        q if qd0 is None else qd0,
        yd0,
        tol=constraint_tol,
        label="desired start qd0"
        if qd0 is not None
        else "desired start qd0 (defaulted to q0; pass qd0=...)",
    )
    native = native_closed_loop(controller, plant)
    if native is None:  # a real loop (sensor, actuators, disturbances) on the backend
        native = native_real_loop(controller, plant, N)
    # described after the choice of the loop (a MuJoCo plant says which loop runs)
    run_info = {"controller": controller.describe(), "plant": _describe(plant), **(info or {})}
    trace = Trace(model, plant_model, reference, np.arange(N + 1) * h, run_info)
    if controller.solver.reports_active_set:
        trace.counters["active_set_changes"] = 0
        trace.bounded = controller.solver.report_spec()
    if native is not None:
        return _run_native(
            native, trace, controller, loop.desired, q, qdot, p_all, N, callback, limits
        )
    return _run_stepped(trace, loop, plant, q, qdot, p_all, N, callback, limits)


def _check_args(model: Model, controller: Any, plant: Any, reference: Any) -> Model:
    """The plant's model, after checking that the arguments fit together."""
    if not isinstance(controller, ServoConstraintCTC):
        raise ConfigError(
            f"simulate: controller must be a ServoConstraintCTC, got {type(controller).__name__}"
        )
    if controller.model is not model:
        raise ConfigError("simulate: the controller must be built on the given model")
    if not isinstance(plant, Plant):
        raise ConfigError(
            f"simulate: plant {type(plant).__name__} is not a plant; expected an object with "
            "model and step(q, qdot, u, h) -> (q, qdot), such as BaumgartePlant"
        )
    plant_model = plant.model
    if plant_model is not model:
        for what in ("coordinates", "input_names", "axes", "point_names"):
            a, b = getattr(model, what), getattr(plant_model, what)
            if tuple(a) != tuple(b):
                raise ModelError(
                    f"simulate: the plant's model {plant_model.name!r} differs from the "
                    f"controller's model {model.name!r} in {what}: {list(b)} vs {list(a)}; "
                    "a plant may differ in parameters only"
                )
    if not isinstance(reference, Reference):
        raise ConfigError(
            f"simulate: reference must be a Reference, got {type(reference).__name__}"
        )
    return plant_model


def _describe(plant: Any) -> dict[str, Any]:
    describe = getattr(plant, "describe", None)
    return describe() if callable(describe) else {"type": type(plant).__name__}


def _initial_state(
    model: Model, plant_model: Model, q0: Any, qdot0: Any, tol: float
) -> tuple[np.ndarray, np.ndarray]:
    q = model.coordinate_vector(q0, "initial state q0").copy()
    qdot = (
        np.zeros(model.n)
        if qdot0 is None
        else model.coordinate_vector(qdot0, "initial velocity qdot0").copy()
    )
    plant_model.check_state(q, qdot, tol=tol, label="initial state q0")
    return q, qdot


def _reference_samples(model: Model, reference: Reference, N: int, h: float) -> np.ndarray:
    """``p(t_i)`` for ``i = 0 .. N + 1`` (the step at ``t_N`` needs ``p(t_{N+1})``)."""
    p_all = reference(np.arange(N + 2) * h)
    if not np.all(np.isfinite(p_all)):
        i, k = np.argwhere(~np.isfinite(p_all))[0]
        raise ModelError(
            f"reference for output {model.output_names[k]!r} is not finite at t = {i * h:.6g} s "
            f"({reference.profiles[model.output_names[k]].text})"
        )
    return p_all


def _run_stepped(
    trace: Trace,
    loop: Any,
    plant: Plant,
    q: np.ndarray,
    qdot: np.ndarray,
    p_all: np.ndarray,
    N: int,
    callback: Callable[[int, int], None] | None,
    limits: InputLimits | None,
) -> SimulationResult:
    """The loop of Fig. 2 stepped from Python: any plant, any backend. A plant in a real
    loop (:mod:`servoctc.control.realism`: it has ``measure``) gives the controller its
    measurement of the true state, and records it and the applied input."""
    model, h = trace.model, loop.controller.h
    applied = getattr(plant, "applied", None)  # a plant that may apply other inputs
    measure = getattr(plant, "measure", None)
    if callable(measure):
        plant.loop_start(q, qdot, loop.desired.u, h, N)  # type: ignore[attr-defined]
        trace.loop_plant = plant
    else:
        measure = None
    for i in range(N + 1):
        trace.state(i, q, qdot, loop.desired)
        qm, vm = (q, qdot) if measure is None else measure(q, qdot)
        try:
            sol = loop.step(qm, vm, p_all[i + 1])
        except ConvergenceError as exc:
            exc.result = trace.result(i, "failed", str(exc))
            raise
        trace.step(i, sol)
        if callable(applied):
            trace.applied(i, applied(sol.u))
        if limits is not None and limits.on_violation == "raise":
            try:
                limits.check(i * h, sol.u, model)
            except SimulationError as exc:
                exc.result = trace.result(i + 1, "failed", str(exc))
                raise
        if i < N:
            try:
                q, qdot = plant.step(q, qdot, sol.u, h)
            except SimulationError as exc:
                err = plant_failure(str(exc), (i + 1) * h)
                err.result = trace.result(i + 1, "failed", str(err))
                raise err from None
            trace.counters["plant_steps"] += 1
        if callback is not None:
            callback(i, N)
    if measure is not None:
        trace.record = plant.loop_record(sol.u)  # type: ignore[attr-defined]
    if limits is not None:
        trace.info["input_limits"] = limits.record(trace.t, trace.U, model, h)
    _check_tolerance(trace, loop.controller, N)
    return trace.result(N + 1, "success", f"completed {N} steps of h = {h:g} s")


def _check_tolerance(trace: Trace, controller: Any, N: int) -> None:
    """``success`` implies that every step met the solver's tolerance: a step solver that
    reported OK with a larger residual (a protocol violation) fails the run instead."""
    tol = getattr(controller.solver, "tol", None)
    if tol is None:
        return
    res = trace.resid[: N + 1]
    bad = np.flatnonzero(~(res <= tol) & np.isfinite(res))
    if bad.size:
        i = int(bad[0])
        err = SimulationError(
            f"step solver reported convergence at t = {i * controller.h:.6g} s with "
            f"||F||_inf = {res[i]:.3g} > tol = {tol:g}; the run is not a success",
            t=i * controller.h,
        )
        err.result = trace.result(i, "failed", str(err))
        raise err


def _run_native(
    native: Any,
    trace: Trace,
    controller: ServoConstraintCTC,
    desired: Any,
    q: np.ndarray,
    qdot: np.ndarray,
    p_all: np.ndarray,
    N: int,
    callback: Callable[[int, int], None] | None,
    limits: InputLimits | None,
) -> SimulationResult:
    """The whole closed loop in one call of the backend (in chunks when a callback wants
    progress); fills ``trace`` as the stepped loop would."""
    Z = np.empty((N + 2, controller.nz))
    Z[0] = desired.z
    trace.Q[0], trace.Qdot[0] = q, qdot
    iters = np.zeros(N + 1, dtype=np.intc)
    p_all = np.ascontiguousarray(p_all, dtype=float)
    chunk = N + 1 if callback is None else max(1, (N + 1) // 100)
    i, rows, fail = 0, N + 1, None
    while i < N + 1:
        i1 = min(N + 1, i + chunk)
        done, fail = native.run(
            i, i1, N, p_all, trace.Q, trace.Qdot, Z, iters, trace.resid, trace.tstep
        )
        if done < i1:
            rows = done
            break
        i = i1
        if callback is not None:
            callback(i1 - 1, N)
    if "active_set_changes" in trace.counters:
        trace.counters["active_set_changes"] = int(getattr(native, "active_changes", 0))
    record = getattr(native, "loop_record", None)
    if callable(record):  # a real loop: the measured state and the applied input
        trace.record = record()
    applied = getattr(native, "applied", None)  # a plant that may apply other inputs
    return finish_native(trace, controller, Z, iters, rows, fail, N, limits, applied)
