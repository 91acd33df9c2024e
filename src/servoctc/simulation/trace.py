"""The time series of one closed-loop run, and how a backend's whole-loop arrays become
its result (the same result, or the same error, as the stepped loop gives)."""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from .._core.errors import SimulationError
from .._core.status import Status
from ..control import ServoConstraintCTC
from ..control.diagnostics import plant_failure
from ..model import Model
from ..trajectories import Reference
from .limits import InputLimits
from .result import SimulationResult

__all__ = ["Trace", "finish_native"]


def finish_native(
    trace: Trace,
    controller: ServoConstraintCTC,
    Z: np.ndarray,
    iters: np.ndarray,
    rows: int,
    fail: Any,
    N: int,
    limits: InputLimits | None = None,
    applied: Any = None,
) -> SimulationResult:
    """Copy a backend's closed-loop arrays into ``trace``; the result, or the error with
    it, as the stepped loop would give them (input limits are checked on the input history: a run
    with ``on_violation="raise"`` stops at the first violating row, as it does step by
    step). ``applied(U)``: the inputs the plant applied for the rows of commands ``U``
    (a plant with ``applied``, as the stepped loop records them); a failure with a
    ``message`` is a plant's own (as its step would have raised it)."""
    model = controller.model
    n, l, h = model.n, model.l, controller.h
    k = rows
    trace.Qd[:k], trace.Yd[:k] = Z[:k, :n], Z[:k, n : 2 * n]
    trace.U[:k], trace.Lam[:k] = Z[1 : k + 1, 2 * n : 2 * n + l], Z[1 : k + 1, 2 * n + l :]
    trace.iters[:k] = iters[:k]
    if applied is not None:
        trace.Ua = np.full_like(trace.U, np.nan)
        trace.Ua[:k] = applied(trace.U[:k])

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
    status = Status.OK if fail is None else Status(fail.status)
    if status is Status.OK:
        count(k, N)
        if limits is not None:
            trace.info["input_limits"] = limits.record(trace.t, trace.U, model, h)
        return trace.result(N + 1, "success", f"completed {N} steps of h = {h:g} s")
    if status.is_plant:
        count(k, k - 1)
        err = plant_failure(getattr(fail, "message", None) or status, k * h)
        err.result = trace.result(k, "failed", str(err))
        raise err
    count(k, k)
    t_next = (k + 1) * h
    exc = controller.failure(
        status,
        t_next,
        fail.iterations,
        fail.residual,
        fail.residual0,
        trace.Q[k],
        context=(Z[k].copy(), trace.Qdot[k], np.array(trace.reference(t_next))),
    )
    exc.result = trace.result(k, "failed", str(exc))
    raise exc


class Trace:
    """Preallocated time series of one run, turned into a SimulationResult at the end.

    Filled row by row by the stepped loop (:meth:`state`, :meth:`step`), or in place by
    a backend's closed loop (then :func:`finish_native` turns the arrays into the result,
    or the error, exactly as the stepped loop would).
    """

    def __init__(
        self,
        model: Model,
        plant_model: Model,
        reference: Reference,
        t: np.ndarray,
        info: dict[str, Any],
        bounded: dict[str, Any] | None = None,
    ) -> None:
        rows, n = t.size, model.n
        #: the bounded step solver's record (Bounded.report_spec()), None for others
        self.bounded = bounded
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
        #: the inputs the plant applied, per row (a plant with ``applied(u)``), or None
        self.Ua: np.ndarray | None = None
        #: a plant in a real loop (it has ``loop_record``), and its record once complete
        self.loop_plant: Any = None
        self.record: Any = None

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
        if "active_set_changes" in c:
            c["active_set_changes"] += sol.active_set_changes

    def applied(self, i: int, u_applied: np.ndarray) -> None:
        """Row ``i``'s inputs as the plant applied them (its ``applied(u)``)."""
        if self.Ua is None:
            self.Ua = np.full_like(self.U, np.nan)
        self.Ua[i] = u_applied

    def result(self, rows: int, status: str, message: str) -> SimulationResult:
        """The first ``rows`` rows (those with a solved step) as a result; with the
        applied inputs where the plant applied other inputs than the commanded ones."""
        k = rows
        res = self._result(k, status, message)
        if self.Ua is not None and np.any(self.Ua[:k] != self.U[:k]):
            res = dataclasses.replace(res, u_applied=self.Ua[:k].copy())
        return res

    def _result(self, k: int, status: str, message: str) -> SimulationResult:
        rec = self.record
        if rec is None and self.loop_plant is not None:
            rec = self.loop_plant.loop_record(None)
        meas = {}
        if rec is not None:
            rec = rec.rows(k)
            meas = {"q_meas": rec.q_meas, "qdot_meas": rec.qdot_meas, "u_applied": rec.u_applied}
        return SimulationResult.from_states(
            self.model,
            plant_model=self.plant_model,
            reference=self.reference,
            t=self.t[:k],
            q=self.Q[:k],
            qdot=self.Qdot[:k],
            qd=self.Qd[:k],
            yd=self.Yd[:k],
            u=self.U[:k],
            lam_d=self.Lam[:k],
            newton_iters=self.iters[:k],
            newton_residual=self.resid[:k],
            step_time_s=self.tstep[:k],
            status=status,  # type: ignore[arg-type]
            message=message,
            wall_time_s=time.perf_counter() - self.wall0,
            counters=self.counters,
            info=self.info,
            bounded=self.bounded,
            **meas,
        )
