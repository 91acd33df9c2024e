"""Closed-loop simulation: controller and plant in the loop of the paper's Fig. 2.

Loop, for ``i = 0 .. N`` with ``t_i = i h`` and ``N = t_final / h``::

    measure (q_i, qdot_i)                       -> row i of the result
    z_{i+1} = controller.step(z_i, q_i, qdot_i, p(t_{i+1}))
    (q_{i+1}, qdot_{i+1}) = plant.step(q_i, qdot_i, u_{i+1}, h)    (i < N)

The controller step at ``t_N`` is also computed, so that the last row carries
an input like every other.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ConvergenceError, ModelError, SimulationError
from .._core.fastcall import mapped
from .._core.validate import positive
from ..control.controller import ServoConstraintCTC
from ..control.plant import BaumgartePlant
from ..model.model import Model
from ..trajectories import Reference
from .result import SimulationResult

__all__ = ["simulate"]


#: the most steps one simulate() call takes (its arrays then need about 3 GB)
MAX_STEPS = 10_000_000


def _steps(t_final: float, h: float) -> int:
    t_final = positive("simulate", "t_final", t_final)
    ratio = t_final / h
    if ratio > MAX_STEPS:
        raise ModelError(
            f"simulate: t_final={t_final!r} s with h={h!r} s is {ratio:.3g} steps, more than "
            f"{MAX_STEPS:.0e}; choose a larger step or a shorter run"
        )
    N = round(ratio)
    if N < 1 or abs(N * h - t_final) > 1e-9 * max(1.0, t_final):
        raise ModelError(
            f"simulate: t_final={t_final!r} s is not a whole number of control steps "
            f"h={h!r} s; choose t_final = N*h"
        )
    return N


def _mapped(f: ca.Function, X: np.ndarray) -> np.ndarray:
    """Evaluate a one-input function with a column-vector output on every row of ``X``."""
    return mapped(f, X)


def simulate(
    model: Model,
    controller: ServoConstraintCTC,
    plant: BaumgartePlant,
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
    limits: Any = None,
) -> SimulationResult:
    """Simulate the closed loop from ``t = 0`` to ``t_final``.

    Parameters
    ----------
    model, controller, plant
        The controller and the plant must be built on ``model``.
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
    limits : servoctc.simulation.limits.InputLimits, optional
        Input limits. The violations of a completed run are in
        ``result.info["input_limits"]`` (one pass over the input history); with
        ``on_violation="raise"`` every step is checked and the run stops at the first
        violation with :class:`~servoctc.simulation.limits.InputLimitError` (``exc.result`` has the
        rows up to and including the violating step).

    Raises
    ------
    ModelError
        On inconsistent arguments or initial states.
    ConvergenceError
        If a control step does not converge; ``exc.result`` holds the rows so far.
    SimulationError
        If the plant state becomes non-finite; ``exc.result`` likewise.
    """
    if controller.model is not model:
        raise ModelError("simulate: the controller must be built on the given model")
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
        raise ModelError(f"simulate: reference must be a Reference, got {type(reference).__name__}")
    reference = reference.ordered_for(model.output_names)
    h = controller.h
    N = _steps(t_final, h)
    n = model.n

    q = model.coordinate_vector(q0, "initial state q0").copy()
    qdot = (
        np.zeros(n)
        if qdot0 is None
        else model.coordinate_vector(qdot0, "initial velocity qdot0").copy()
    )
    plant_model.check_state(q, qdot, tol=constraint_tol, label="initial state q0")
    t = np.arange(N + 1) * h
    p_all = reference(np.arange(N + 2) * h)
    if not np.all(np.isfinite(p_all)):
        i, k = np.argwhere(~np.isfinite(p_all))[0]
        raise ModelError(
            f"reference for output {model.output_names[k]!r} is not finite at t = {i * h:.6g} s "
            f"({reference.profiles[model.output_names[k]].text})"
        )
    loop = controller.loop(
        reference,
        q if qd0 is None else qd0,
        yd0,
        tol=constraint_tol,
        label="desired start qd0"
        if qd0 is not None
        else "desired start qd0 (defaulted to q0; pass qd0=...)",
    )

    run_info = {"controller": controller.describe(), "plant": plant.describe(), **(info or {})}
    trace = _Trace(model, plant_model, reference, t, run_info)
    if controller.backend == "compiled" and plant.backend == "compiled":
        return _run_compiled(
            trace, controller, plant, loop.desired, q, qdot, p_all, N, callback, limits
        )
    for i in range(N + 1):
        trace.state(i, q, qdot, loop.desired)
        try:
            sol = loop.step(q, qdot, p_all[i + 1])
        except ConvergenceError as exc:
            exc.result = trace.result(i, "failed", str(exc))
            raise
        trace.step(i, sol)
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
                err = _plant_failure(exc, (i + 1) * h)
                err.result = trace.result(i + 1, "failed", str(err))
                raise err from None
            trace.counters["plant_steps"] += 1
        if callback is not None:
            callback(i, N)
    if limits is not None:
        trace.info["input_limits"] = limits.record(t, trace.U, model, h)
    return trace.result(N + 1, "success", f"completed {N} steps of h = {h:g} s")


def _plant_failure(exc: SimulationError, t: float) -> SimulationError:
    return SimulationError(
        f"at t = {t:.6g} s: {exc}; the closed loop is unstable (check the gains, the step h "
        "and the Baumgarte parameters)",
        t=t,
    )


def _run_compiled(
    trace: _Trace,
    controller: ServoConstraintCTC,
    plant: BaumgartePlant,
    desired: Any,
    q: np.ndarray,
    qdot: np.ndarray,
    p_all: np.ndarray,
    N: int,
    callback: Callable[[int, int], None] | None,
    limits: Any = None,
) -> SimulationResult:
    """The whole closed loop in generated C (``sv_simulate``), in chunks when a callback
    wants progress; fills ``trace`` as the Python loop would."""
    from ..backends.compiled._bind import ClosedLoopBinding

    cl = ClosedLoopBinding(controller, plant)
    Z = np.empty((N + 2, controller.nz))
    Z[0] = desired.z
    trace.Q[0], trace.Qdot[0] = q, qdot
    iters = np.zeros(N + 1, dtype=np.intc)
    p_all = np.ascontiguousarray(p_all, dtype=float)
    chunk = N + 1 if callback is None else max(1, (N + 1) // 100)
    i, rows, fail = 0, N + 1, None
    while i < N + 1:
        i1 = min(N + 1, i + chunk)
        done, fail = cl.run(
            i, i1, N, p_all, trace.Q, trace.Qdot, Z, iters, trace.resid, trace.tstep
        )
        if done < i1:
            rows = done
            break
        i = i1
        if callback is not None:
            callback(i1 - 1, N)
    return _finish_compiled(trace, controller, plant, Z, iters, rows, fail, N, limits)


def _finish_compiled(
    trace: _Trace,
    controller: ServoConstraintCTC,
    plant: BaumgartePlant,
    Z: np.ndarray,
    iters: np.ndarray,
    rows: int,
    fail: Any,
    N: int,
    limits: Any = None,
) -> SimulationResult:
    """Copy a compiled run's arrays into ``trace``; the result, or the error with it, as
    the Python loop would give them (input limits are checked on the input history: a run
    with ``on_violation="raise"`` stops at the first violating row, as it does step by
    step)."""
    model = controller.model
    n, l, h = model.n, model.l, controller.h
    k = rows
    trace.Qd[:k], trace.Yd[:k] = Z[:k, :n], Z[:k, n : 2 * n]
    trace.U[:k], trace.Lam[:k] = Z[1 : k + 1, 2 * n : 2 * n + l], Z[1 : k + 1, 2 * n + l :]
    trace.iters[:k] = iters[:k]

    def count(solved: int, plant_steps: int) -> None:
        c = trace.counters
        njac, nres = controller.evaluations(iters[:solved].astype(int))
        c["newton_iterations"] = int(iters[:solved].sum())
        c["jacobian_evaluations"] = int(np.sum(njac))
        c["residual_evaluations"] = int(np.sum(nres))
        c["controller_steps"], c["plant_steps"] = solved, plant_steps

    # rows 0 .. k-1 have a solved step (a failed controller step is row k; a failed plant
    # step follows row k-1)
    if limits is not None and limits.on_violation == "raise" and k:
        bad = np.flatnonzero(limits.violations(trace.t[:k], trace.U[:k], model, h)["_mask"].any(1))
        if bad.size:
            i = int(bad[0])
            count(i + 1, i)
            try:
                limits.check(trace.t[i], trace.U[i], model)
            except SimulationError as exc:
                exc.result = trace.result(i + 1, "failed", str(exc))
                raise
    if fail is None or fail.status == 0:
        count(k, N)
        if limits is not None:
            trace.info["input_limits"] = limits.record(trace.t, trace.U, model, h)
        return trace.result(N + 1, "success", f"completed {N} steps of h = {h:g} s")
    if fail.status >= 5:
        count(k, k - 1)
        err = _plant_failure(SimulationError(plant.status_message(fail.status), t=k * h), k * h)
        err.result = trace.result(k, "failed", str(err))
        raise err
    count(k, k)
    exc = controller.status_error(
        fail.status, (k + 1) * h, fail.iterations, fail.residual, fail.residual0, trace.Q[k]
    )
    exc.result = trace.result(k, "failed", str(exc))
    raise exc


class _Trace:
    """Preallocated time series of one run, turned into a SimulationResult at the end."""

    def __init__(
        self,
        model: Model,
        plant_model: Model,
        reference: Reference,
        t: np.ndarray,
        info: dict[str, Any],
    ) -> None:
        rows, n = t.size, model.n
        self.model, self.reference, self.t, self.info = model, reference, t, info
        self.plant_model = plant_model
        self.Q, self.Qdot = np.full((rows, n), np.nan), np.full((rows, n), np.nan)
        self.Qd, self.Yd = np.full((rows, n), np.nan), np.full((rows, n), np.nan)
        self.U = np.full((rows, model.l), np.nan)
        self.Lam = np.full((rows, model.m), np.nan)
        self.iters = np.zeros(rows, dtype=int)
        self.resid = np.full(rows, np.nan)
        self.tstep = np.full(rows, np.nan)
        self.counters = dict.fromkeys(
            (
                "newton_iterations",
                "jacobian_evaluations",
                "residual_evaluations",
                "plant_steps",
                "controller_steps",
            ),
            0,
        )
        self.wall0 = time.perf_counter()

    def state(self, i: int, q: np.ndarray, qdot: np.ndarray, desired: Any) -> None:
        self.Q[i], self.Qdot[i], self.Qd[i], self.Yd[i] = q, qdot, desired.qd, desired.yd

    def step(self, i: int, sol: Any) -> None:
        self.U[i], self.Lam[i] = sol.desired.u, sol.desired.lam
        self.iters[i], self.resid[i], self.tstep[i] = sol.iterations, sol.residual, sol.time_s
        c = self.counters
        c["newton_iterations"] += sol.iterations
        c["jacobian_evaluations"] += sol.jacobian_evaluations
        c["residual_evaluations"] += sol.residual_evaluations
        c["controller_steps"] += 1

    def result(self, rows: int, status: str, message: str) -> SimulationResult:
        """The first ``rows`` rows (those with a solved step) as a result."""
        wall = time.perf_counter() - self.wall0
        model, plant, k = self.model, self.plant_model, rows
        t, Q, Qd = self.t[:k], self.Q[:k], self.Qd[:k]
        f, fp = model.functions, plant.functions
        dim, npt = len(model.axes), len(model.point_names)
        n_dist = len(plant.distance_constraint_names)
        if k:
            # measured quantities on the plant's model (the robot), the task on the controller's
            phi = _mapped(fp["phi"], Q)
            dist = _mapped(fp["distance_error"], Q)
            P = mapped(fp["positions"], Q)
            phis = _mapped(f["g"], Q) - self.reference(t)
            Pd = mapped(f["positions"], Qd)
        else:
            phi, phis = np.zeros((0, plant.m)), np.zeros((0, model.l))
            dist = np.zeros((0, n_dist))
            P = Pd = np.zeros((0, dim * npt))

        def split(A: np.ndarray) -> dict[str, np.ndarray]:
            # positions(q) is dim x npt; row i of A is it flattened column-major
            A3 = A.reshape(k, npt, dim)
            return {nm: A3[:, j, :].copy() for j, nm in enumerate(model.point_names)}

        info = {"reference": self.reference.describe(), **self.info}
        if "model" not in info:  # a batch records each case's own model
            info = {"model": model.describe(), **info}
        if plant is not model:
            info["plant_model"] = plant.describe()
        return SimulationResult(
            t=t.copy(),
            q=Q.copy(),
            qdot=self.Qdot[:k].copy(),
            qd=Qd.copy(),
            yd=self.Yd[:k].copy(),
            u=self.U[:k].copy(),
            lam_d=self.Lam[:k].copy(),
            phi=phi.reshape(k, plant.m),
            phis=phis.reshape(k, model.l),
            distance_error=dist.reshape(k, n_dist),
            newton_iters=self.iters[:k].copy(),
            newton_residual=self.resid[:k].copy(),
            step_time_s=self.tstep[:k].copy(),
            coordinates=model.coordinates,
            inputs=model.input_names,
            outputs=model.output_names,
            constraints=plant.constraint_names,
            distance_constraints=plant.distance_constraint_names,
            points=split(P),
            points_desired=split(Pd),
            status=status,  # type: ignore[arg-type]
            message=message,
            wall_time_s=wall,
            counters=dict(self.counters),
            info=info,
        )
