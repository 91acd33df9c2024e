"""Many independent closed-loop runs in one call of the compiled runtime.

``simulate_batch(scenarios)`` runs scenarios that share the model's *geometry* (points,
bodies' basic points, constraints, actuators, outputs), the step ``h``, ``t_final`` and the
numerical options, and may differ in everything the generated code takes as input: masses
and inertias (``M``, ``Q_g``), gains, initial states and references. One controller and
one plant are built (for the first scenario) and the C loop runs every case; each case
comes back as its own :class:`~servoctc.SimulationResult`, as ``scenario.run()`` would
give it. A case that fails numerically comes back with ``status == "failed"`` and the
error's message; it never stops the others.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._core.errors import ConfigError, ConvergenceError, ModelError, SimulationError
from ..backends import RealLoopSpec
from ..control import describe_gains
from ..control.realism import loop_record_of, real_loop_values
from ..equations import of_geometry
from ..simulation import SimulationResult
from ..simulation.run_info import BatchPosition, RunError
from ..simulation.simulate import steps
from ..simulation.trace import Trace, finish_native
from .scenario import Scenario

__all__ = ["batch_groups", "run_arrays", "simulate_batch"]

_SAME = ("h", "t_final", "solver", "baumgarte", "substeps")


def _check_geometry(template: Scenario, case: Scenario, k: int) -> None:
    """Case ``k`` must have the template's structure and geometry (compared numerically at
    the case's initial state: phi, its Jacobian, H, g and the point positions)."""
    a, b = template.model, case.model
    structure = ("coordinates", "input_names", "output_names", "output_levels", "point_names")
    for what in (*structure, "axes"):
        if tuple(getattr(a, what)) != tuple(getattr(b, what)):
            raise ConfigError(
                f"simulate_batch: case {k} ({case.name!r}) differs from case 0 in {what}; "
                "a batch shares one geometry: run it separately"
            )
    for key in _SAME:
        va, vb = getattr(template, key), getattr(case, key)
        if va != vb:
            raise ConfigError(
                f"simulate_batch: case {k} ({case.name!r}) has {key}={vb!r}, case 0 has "
                f"{va!r}; a batch shares {', '.join(_SAME)}"
            )
    if a is b or a.geometry is b.geometry:  # one model, or one geometry (with_inertia)
        return
    fa, fb = _fingerprint(a), _fingerprint(b)
    for fname in _GEOMETRY:
        va, vb = fa[fname], fb[fname]
        if va.shape != vb.shape or not np.allclose(va, vb, rtol=1e-13, atol=1e-13, equal_nan=True):
            raise ConfigError(
                f"simulate_batch: case {k} ({case.name!r}) differs from case 0 in its geometry "
                f"({fname}); a batch may vary masses, inertias, gains, initial states and "
                "references only: run it separately"
            )


_GEOMETRY = ("phi", "Phi_q", "H", "g", "g_q", "positions")


#: seed of the generic states at which geometries are compared
FINGERPRINT_SEED = 20100607


def _fingerprint(model: Any) -> dict[str, np.ndarray]:
    """The geometric functions of ``model`` at two fixed generic states (built once per
    geometry): equal fingerprints mean equal geometry, up to a coincidence of measure zero."""
    return of_geometry(model).get("geometry_fingerprint", lambda: _evaluate_geometry(model))


def _evaluate_geometry(model: Any) -> dict[str, np.ndarray]:
    probes = np.random.default_rng(FINGERPRINT_SEED).standard_normal((2, model.n))
    with np.errstate(all="ignore"):
        return {
            f: np.stack([np.array(model.functions[f](q), dtype=float) for q in probes])
            for f in _GEOMETRY
        }


def batch_groups(scenarios: Sequence[Scenario]) -> list[list[int]]:
    """Indices of ``scenarios`` in groups that :func:`simulate_batch` can run together
    (same geometry and options as the group's first case), in order of first appearance."""
    groups: list[list[int]] = []
    for k, sc in enumerate(scenarios):
        for g in groups:
            try:
                _check_geometry(scenarios[g[0]], sc, k)
            except ConfigError:
                continue
            g.append(k)
            break
        else:
            groups.append([k])
    return groups


def simulate_batch(scenarios: Sequence[Scenario]) -> list[SimulationResult]:
    """Run ``scenarios`` in one call of the compiled closed loop; results in order.

    Raises
    ------
    ConfigError
        If the scenarios do not share geometry and options (the message names the case).
    ModelError
        If an initial state or a reference is inconsistent with the model. Numerical
        failures do not raise: the case's result has ``status == "failed"`` and the error
        message.
    """
    scenarios = list(scenarios)
    if not scenarios:
        raise ConfigError("simulate_batch: no scenarios given")
    for k, sc in enumerate(scenarios):
        if not isinstance(sc, Scenario):
            raise ConfigError(f"simulate_batch: case {k} is {type(sc).__name__}, not a Scenario")
        if sc.inversion != "forward":  # the batch runs the forward controller's loop
            raise ConfigError(
                f"simulate_batch: case {k} ({sc.name!r}) has inversion={sc.inversion!r}; the "
                "batch runs the forward method (run it with servoctc.inversion.track)"
            )
    t0 = time.perf_counter()
    tpl = scenarios[0]
    for k, sc in enumerate(scenarios[1:], start=1):
        _check_geometry(tpl, sc, k)
    ctrl = tpl.controller()
    plant = tpl.plant()
    run_batch = getattr(ctrl.backend, "simulate_batch", None)
    if (
        run_batch is None
        or any(sc.plant_kind != "baumgarte" for sc in scenarios)
        or plant.backend is not ctrl.backend
    ):  # e.g. no compiler, or another plant: one by one
        return [_run_one(sc) for sc in scenarios]
    md, h = tpl.model, tpl.h
    N = steps(tpl.t_final, h)
    rspecs = None
    if any(sc.real_loop for sc in scenarios):  # sensors, actuators, disturbances
        rspecs = [_real_spec(sc, h, N) for sc in scenarios]
        if getattr(ctrl.backend, "simulate_real_batch", None) is None or any(
            r is None for r in rspecs
        ):
            return [_run_one(sc) for sc in scenarios]
    K, l = len(scenarios), md.l_g  # p has one column per servo-constraint
    t = np.arange(N + 1) * h
    tp = np.arange(N + 2) * h
    P = np.empty((K, N + 2, l))
    Z0, Q0, Qdot0, models, KP, KD = [], [], [], [], [], []
    base_ctrl, base_plant = ctrl.describe(), plant.describe()
    for k, sc in enumerate(scenarios):
        cm = sc.model
        cm.check_state(sc.q0, sc.qdot0, tol=1e-8, label=f"case {k}: initial state q0")
        P[k] = sc.reference(tp)
        if not np.all(np.isfinite(P[k])):
            raise ModelError(f"simulate_batch: case {k}: the reference is not finite")
        d = ctrl.initial_state(
            sc.qd0, sc.yd0, p0=P[k, 0], model=cm, label=f"case {k}: desired start qd0"
        )
        Z0.append(d.z)
        Q0.append(sc.q0)
        Qdot0.append(sc.qdot0)
        models.append(cm)
        KP.append(sc.KP)
        KD.append(sc.KD)
    arrays = run_arrays(ctrl, plant, models, KP, KD, P, Z0, Q0, Qdot0, N, rspecs=rspecs)
    fails = arrays["fails"]
    Q, Qdot, Z = arrays["Q"], arrays["Qdot"], arrays["Z"]
    iters, resid, tstep, rows = arrays["iters"], arrays["resid"], arrays["tstep"], arrays["rows"]
    per_case = (time.perf_counter() - t0) / K
    results = []
    for k, sc in enumerate(scenarios):
        info = {
            "controller": {**base_ctrl, "gains": describe_gains(sc.KP, sc.KD, md.coordinates)},
            "plant": base_plant,
            "scenario": sc.to_dict(),
            "phases": list(sc.phases),
            "plot_hints": dict(sc.plot_hints),
            "batch": BatchPosition(k, K),
            "model": sc.model.describe(),
        }
        # the template's functions (same geometry, checked above) evaluate the derived
        # columns, so their mapped forms are built once for the whole batch
        active = ctrl.solver.reports_active_set
        trace = Trace(md, md, sc.reference, t, info, ctrl.solver.report_spec() if active else None)
        if active:
            trace.counters["active_set_changes"] = int(fails[k].active_changes)
        trace.Q, trace.Qdot, trace.resid, trace.tstep = Q[k], Qdot[k], resid[k], tstep[k]
        if rspecs is not None and sc.real_loop:
            trace.info["plant"] = sc.loop_plant().describe()
            trace.record = loop_record_of(
                rspecs[k], arrays["Rq"][k], arrays["Rv"][k], arrays["W"][k]
            )
        fail = fails[k]
        try:
            res = finish_native(trace, ctrl, Z[k], iters[k], int(rows[k]), fail, N, sc.limits)
        except (ConvergenceError, SimulationError) as exc:
            res = _failed(exc)
        results.append(dataclasses.replace(res, wall_time_s=per_case))
    return results


def run_arrays(
    ctrl: Any,
    plant: Any,
    models: Sequence[Any],
    KP: Sequence[np.ndarray],
    KD: Sequence[np.ndarray],
    P: np.ndarray,
    Z0: Sequence[np.ndarray],
    Q0: Sequence[np.ndarray],
    Qdot0: Sequence[np.ndarray],
    N: int,
    *,
    rspecs: Sequence[Any] | None = None,
) -> dict[str, Any]:
    """Cases given as arrays, in one call of the backend's compiled closed loop.

    ``ctrl`` and ``plant`` are the template's controller and Baumgarte plant (one
    backend that has ``simulate_batch``); case ``k`` runs ``models[k]`` (the template's
    geometry; inertia may differ) with the gains ``KP[k]``, ``KD[k]`` (n x n), the
    reference samples ``P[k]`` (``N + 2`` rows: ``p(i h)``), the desired start ``Z0[k]``
    (``[qd, yd, u, lambda]``) and the initial state ``Q0[k]``, ``Qdot0[k]``. Nothing is
    checked here: the caller has checked the states and built the desired starts
    (:func:`simulate_batch` does so per case; a sweep's chunk once for cases that share
    them).

    Returns the arrays the loop filled, ``K`` cases each: ``Q``, ``Qdot`` (``N + 1``
    rows), ``Z`` (``N + 2`` rows), ``iters``, ``resid``, ``tstep`` (``N + 1``), ``rows``
    (rows completed: ``N + 1`` for a run that finished), ``fails`` (each case's failure
    record, status ``OK`` for a finished run) and ``loop_s``, the wall time of the batch
    call itself.

    ``rspecs`` (one :class:`~servoctc.backends.RealLoopSpec` per case, or None): the cases'
    real loops (the backend's ``simulate_real_batch``); the arrays then also hold the
    sensor's readings ``Rq``, ``Rv`` and the applied inputs ``W``.
    """
    K, md = len(models), ctrl.model
    n, nz = md.n, ctrl.nz
    arrays: dict[str, Any] = {
        "P": np.ascontiguousarray(P, dtype=float),
        "Q": np.full((K, N + 1, n), np.nan),
        "Qdot": np.full((K, N + 1, n), np.nan),
        "Z": np.empty((K, N + 2, nz)),
        "iters": np.zeros((K, N + 1), dtype=np.intc),
        "resid": np.full((K, N + 1), np.nan),
        "tstep": np.full((K, N + 1), np.nan),
        "rows": np.zeros(K, dtype=np.int_),
    }
    arrays["Z"][:, 0] = Z0
    arrays["Q"][:, 0], arrays["Qdot"][:, 0] = Q0, Qdot0
    # the case's inertia and gains, with the template's options
    cspecs = [ctrl.spec.for_case(cm, kp, kd) for cm, kp, kd in zip(models, KP, KD, strict=True)]
    pspecs = [plant.spec.for_case(cm) for cm in models]
    t0 = time.perf_counter()
    if rspecs is None:
        arrays["fails"] = ctrl.backend.simulate_batch(cspecs, pspecs, N, arrays)
    else:
        arrays["Rq"] = np.full((K, N + 1, n), np.nan)
        arrays["Rv"] = np.full((K, N + 1, n), np.nan)
        arrays["W"] = np.full((K, N + 1, md.l), np.nan)
        arrays["fails"] = ctrl.backend.simulate_real_batch(cspecs, pspecs, list(rspecs), N, arrays)
    arrays["loop_s"] = time.perf_counter() - t0
    return arrays


def _real_spec(sc: Scenario, h: float, N: int) -> Any:
    """The real loop of a case as a backend runs it (an empty one for a case without)."""
    if not sc.real_loop:
        return RealLoopSpec()
    return real_loop_values(sc.model, sc.sensor, sc.actuator_dynamics, sc.disturbances, h, N)


def _run_one(sc: Scenario) -> SimulationResult:
    try:
        return sc.run()
    except (ConvergenceError, SimulationError) as exc:
        return _failed(exc)


def _failed(exc: ConvergenceError | SimulationError) -> SimulationResult:
    """The partial result of a failed case, recording what stopped it."""
    return exc.result.with_info(error=RunError.from_exception(exc))
