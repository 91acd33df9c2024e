"""Python-side bindings of a compiled library: parameter structs and preallocated buffers.

Every call passes addresses of numpy arrays that live as long as the binding; inputs are
copied into those arrays, so a call costs one ctypes transition and a few small copies.
Not thread-safe (one set of buffers per binding), like the VM backend. Bindings are made
from :class:`~servoctc.backends.base.ControllerSpec` and
:class:`~servoctc.backends.base.PlantSpec` values only.
"""

from __future__ import annotations

import ctypes
from typing import TypeVar

import numpy as np

from ..._core.status import BY_CODE, Status
from ...equations import unknowns
from ...solvers import Newton, StepReport
from ..base import ControllerSpec, PlantSpec, step_structure
from ._interface import ctrl_param_values, plant_param_values, real_param_values
from ._library import (
    CtrlParams,
    Library,
    PlantParams,
    RealParams,
    StepInfo,
    library_for,
    loaded_structures,
)

__all__ = [
    "ClosedLoopBinding",
    "ControllerBinding",
    "PlantBinding",
    "RealLoopBinding",
    "TrackingLoopBinding",
    "address",
    "ctrl_params",
    "plant_params",
    "real_params",
]


_new_report = tuple.__new__
S = TypeVar("S", bound=ctypes.Structure)


def address(obj: ctypes.Structure | ctypes.Array) -> int:
    """The address of a ctypes structure or array, for a call of the runtime."""
    return ctypes.addressof(obj)


def ctrl_params(spec: ControllerSpec, keep: list) -> CtrlParams:
    """The runtime's parameter struct of ``spec`` (its solver one with a C implementation,
    :data:`~._interface.C_METHODS`); the arrays it points to are appended to ``keep``,
    which must outlive the struct."""
    return _struct(CtrlParams, ctrl_param_values(spec), keep)


def plant_params(spec: PlantSpec, keep: list) -> PlantParams:
    """The runtime's parameter struct of ``spec`` (its integrator must be an RK4)."""
    return _struct(PlantParams, plant_param_values(spec), keep)


def real_params(spec, keep: list) -> RealParams:
    """The runtime's struct of a :class:`~servoctc.backends.base.RealLoopSpec`."""
    return _struct(RealParams, real_param_values(spec), keep)


def _struct(cls: type[S], values: dict, keep: list) -> S:
    """``cls`` with its fields set by name from ``values`` (a pointer field from an array,
    whose address it takes and which is appended to ``keep``, or None for NULL)."""
    fields = {}
    for name, value in values.items():
        if isinstance(value, np.ndarray):
            keep.append(value)
            value = value.ctypes.data
        fields[name] = value
    return cls(**fields)


class ControllerBinding:
    """``sv_ctrl_step`` for one controller."""

    def __init__(self, spec: ControllerSpec) -> None:
        self.spec = spec
        self.lib: Library = library_for(spec.model, structure=step_structure(spec))
        md = spec.model
        n, l, nz = md.n, md.l_g, spec.nz  # l: the entries of p (servo-constraints)
        self._keep: list = []
        self.params = ctrl_params(spec, self._keep)
        self.buf = np.zeros(4 * n + l + nz)
        b = self.buf
        self.qd, self.yd = b[0:n], b[n : 2 * n]
        self.q, self.qdot = b[2 * n : 3 * n], b[3 * n : 4 * n]
        self.p, self.z = b[4 * n : 4 * n + l], b[4 * n + l :]
        self._inputs = b[: 4 * n + l]
        self.info = StepInfo()
        base, it = b.ctypes.data, b.itemsize
        self._args = (
            address(self.params),
            base,
            base + n * it,
            base + 2 * n * it,
            base + 3 * n * it,
            base + 4 * n * it,
            base + (4 * n + l) * it,
            address(self.info),
        )
        self._call = self.lib.ctrl_step
        self._evaluations, self._nz = spec.solver.evaluations, spec.nz

    def solve(self, qd, yd, u, lam, q, qdot, p) -> StepReport:
        """Newton from the warm start ``[qd, yd, u, lam]``; ``z`` of the report is a copy."""
        # two copies into the bound buffer (inputs, then the warm start)
        np.concatenate((qd, yd, q, qdot, p), out=self._inputs)
        np.concatenate((qd, yd, u, lam), out=self.z)
        self._call(*self._args)
        info = self.info
        it = info.iterations
        njac, nres = self._evaluations(it, self._nz)
        # tuple.__new__ skips the named tuple's Python-level constructor (real-time path)
        return _new_report(
            StepReport,
            (
                self.z.copy(),
                BY_CODE[info.status],
                it,
                info.residual,
                info.residual0,
                njac,
                nres,
                info.active_changes,
            ),
        )


class PlantBinding:
    """``sv_plant_step`` for one plant."""

    def __init__(self, spec: PlantSpec) -> None:
        md = spec.model
        self.spec = spec
        # a model with task outputs shares the library of its controllers: one already
        # built in this process, else that of the default Newton with diagonal gains
        self.lib: Library = _plant_library(md)
        n, l = md.n, md.l
        self._keep: list = []
        self.params = plant_params(spec, self._keep)
        self.buf = np.zeros(4 * n + l)
        b = self.buf
        self.q1, self.qdot1 = b[2 * n + l : 3 * n + l], b[3 * n + l :]
        self._inputs = b[: 2 * n + l]
        base, it = b.ctypes.data, b.itemsize
        self._pa = address(self.params)
        self._ptrs = (base, base + n * it, base + 2 * n * it)
        self._out = (base + (2 * n + l) * it, base + (3 * n + l) * it)
        self._call = self.lib.plant_step
        self._forced: PlantParams | None = None

    def step(self, q, qdot, u, h: float) -> tuple[Status, np.ndarray, np.ndarray]:
        np.concatenate((q, qdot, u), out=self._inputs)
        status = self._call(self._pa, *self._ptrs, h, *self._out)
        return BY_CODE[status], self.q1, self.qdot1

    def step_forced(self, q, qdot, u, Q_ext, h: float) -> tuple[Status, np.ndarray, np.ndarray]:
        """:meth:`step` with the external generalised force ``Q_ext`` (n) added to ``Q_g``
        (a second parameter struct whose ``Qg`` is a buffer of ``Q_g + Q_ext``)."""
        if self._forced is None:
            values = plant_param_values(self.spec)
            self._qg = values["Qg"]
            self._qg_buf = self._qg.copy()
            self._forced = plant_params(self.spec, self._keep)
            self._forced.Qg = self._qg_buf.ctypes.data
            self._fa = address(self._forced)
        np.add(self._qg, Q_ext, out=self._qg_buf)
        np.concatenate((q, qdot, u), out=self._inputs)
        status = self._call(self._fa, *self._ptrs, h, *self._out)
        return BY_CODE[status], self.q1, self.qdot1


class TrackingLoopBinding:
    """``sv_track`` for one plant: the two-degree-of-freedom loop of the stable inverse
    (feedforward and time-varying LQR gains as tables the C loop reads,
    :func:`servoctc.inversion.track`) in one call."""

    def __init__(self, spec: PlantSpec) -> None:
        self.lib: Library = _plant_library(spec.model)
        self._keep: list = []
        self.params = plant_params(spec, self._keep)
        self.status = ctypes.c_int(0)

    def run(self, N, h, Xd, Uff, K, Q, Qdot, U, tstep) -> tuple[int, Status]:
        """Rows ``0 .. N`` (see ``sv_track`` in ``servoctc_rt.h``); returns ``(rows
        completed, status)``: ``Status.OK``, or the plant's failure."""
        for a in (Xd, Uff, K, Q, Qdot, U, tstep):
            if not (a.flags.c_contiguous and a.dtype == float):
                raise TypeError("compiled tracking loop: arrays must be C-contiguous float64")
        done = self.lib.track(
            address(self.params),
            0,
            N + 1,
            N,
            h,
            *(a.ctypes.data for a in (Xd, Uff, K, Q, Qdot, U, tstep)),
            ctypes.addressof(self.status),
        )
        return int(done), BY_CODE[self.status.value]


def _plant_library(md) -> Library:
    if not md.outputs:
        return library_for(md, controller=False)
    built = loaded_structures(md)
    if built:
        return library_for(md, structure=built[0])
    # a redundant input set has no Newton step (only the bounded solver's dense one)
    square = not md.redundant
    structure = "diagonal" if square and Newton().structured(unknowns(md)) else None
    return library_for(md, structure=structure)


class ClosedLoopBinding:
    """``sv_simulate`` for one controller and plant (possibly on models differing in
    inertia, geometry or Baumgarte parameters)."""

    def __init__(self, cspec: ControllerSpec, pspec: PlantSpec) -> None:
        self.cspec = cspec
        self.lib: Library = library_for(cspec.model, pspec.model, structure=step_structure(cspec))
        self._keep: list = []
        self.cparams = ctrl_params(cspec, self._keep)
        self.pparams = plant_params(pspec, self._keep)
        self.fail = StepInfo()
        self._fixed = (address(self.cparams), address(self.pparams))
        #: active-set changes of the bounded solver over the rows run so far
        self.active_changes = 0

    def run(self, i0, i1, N, p_all, Q, Qdot, Z, iters, resid, tstep):
        """Rows ``i0 <= i < i1``; returns ``(rows completed, None or the failure info)``."""
        _check_arrays(p_all, Q, Qdot, Z, resid, tstep, iters=iters)
        done = self.lib.simulate(
            *self._fixed,
            i0,
            i1,
            N,
            *(a.ctypes.data for a in (p_all, Q, Qdot, Z, iters, resid, tstep)),
            address(self.fail),
        )
        self.active_changes += self.fail.active_changes
        return int(done), (None if self.fail.status == Status.OK else self.fail)


class RealLoopBinding(ClosedLoopBinding):
    """``sv_simulate_real``: the closed loop with a real loop's sensor, actuators and
    disturbances (``rspec``, a :class:`~servoctc.backends.base.RealLoopSpec` of a run of
    ``N`` steps); :meth:`run` as :class:`ClosedLoopBinding`'s, and the readings and the
    applied inputs in :attr:`Rq`, :attr:`Rv`, :attr:`W`."""

    def __init__(self, cspec: ControllerSpec, pspec: PlantSpec, rspec, N: int) -> None:
        super().__init__(cspec, pspec)
        self.rspec = rspec
        self.rparams = real_params(rspec, self._keep)
        md = cspec.model
        self.Rq = np.full((N + 1, md.n), np.nan)
        self.Rv = np.full((N + 1, md.n), np.nan)
        self.W = np.full((N + 1, md.l), np.nan)
        self._fixed = (address(self.cparams), address(self.pparams), address(self.rparams))

    def run(self, i0, i1, N, p_all, Q, Qdot, Z, iters, resid, tstep):
        _check_arrays(p_all, Q, Qdot, Z, resid, tstep, self.Rq, self.Rv, self.W, iters=iters)
        done = self.lib.simulate_real(
            *self._fixed,
            i0,
            i1,
            N,
            *(a.ctypes.data for a in (p_all, Q, Qdot, Z, iters, resid, tstep)),
            *(a.ctypes.data for a in (self.Rq, self.Rv, self.W)),
            address(self.fail),
        )
        self.active_changes += self.fail.active_changes
        return int(done), (None if self.fail.status == Status.OK else self.fail)


def simulate_real_batch(
    cspecs: list[ControllerSpec],
    pspecs: list[PlantSpec],
    rspecs: list,
    N: int,
    a: dict[str, np.ndarray],
) -> list[StepInfo]:
    """``sv_simulate_real_batch``: :func:`simulate_batch` with case ``k``'s real loop
    ``rspecs[k]``; ``a`` also holds ``Rq``, ``Rv``, ``W`` (cases along the first axis)."""
    K = len(cspecs)
    structures = {step_structure(c) for c in cspecs}
    structure = structures.pop() if len(structures) == 1 else "full"
    lib = library_for(cspecs[0].model, pspecs[0].model, structure=structure)
    cps, pps, rps = (CtrlParams * K)(), (PlantParams * K)(), (RealParams * K)()
    fails = (StepInfo * K)()
    keep: list = []
    for k in range(K):
        cps[k] = ctrl_params(cspecs[k], keep)
        pps[k] = plant_params(pspecs[k], keep)
        rps[k] = real_params(rspecs[k], keep)
    names = ("P", "Q", "Qdot", "Z", "resid", "tstep", "Rq", "Rv", "W")
    _check_arrays(*(a[nm] for nm in names), iters=a["iters"])
    lib.simulate_real_batch(
        K,
        address(cps),
        address(pps),
        address(rps),
        N,
        *(a[nm].ctypes.data for nm in ("P", "Q", "Qdot", "Z", "iters", "resid", "tstep")),
        *(a[nm].ctypes.data for nm in ("Rq", "Rv", "W", "rows")),
        address(fails),
    )
    return list(fails)


def _check_arrays(*floats: np.ndarray, iters: np.ndarray) -> None:
    for a in floats:
        if not (a.flags.c_contiguous and a.dtype == float):
            raise TypeError("compiled closed loop: arrays must be C-contiguous float64")
    if not (iters.flags.c_contiguous and iters.dtype == np.intc):
        raise TypeError("compiled closed loop: iteration counts must be C-contiguous intc")


def simulate_batch(
    cspecs: list[ControllerSpec],
    pspecs: list[PlantSpec],
    N: int,
    P: np.ndarray,
    Q: np.ndarray,
    Qdot: np.ndarray,
    Z: np.ndarray,
    iters: np.ndarray,
    resid: np.ndarray,
    tstep: np.ndarray,
    rows: np.ndarray,
) -> list[StepInfo]:
    """``sv_simulate_batch``: case ``k`` runs ``cspecs[k]`` with ``pspecs[k]`` (one geometry
    for all) over the ``k``-th slices of the arrays; returns each case's failure info."""
    K = len(cspecs)
    # one library for all: the cases' gain patterns differ only if some are full
    structures = {step_structure(c) for c in cspecs}
    structure = structures.pop() if len(structures) == 1 else "full"
    lib = library_for(cspecs[0].model, pspecs[0].model, structure=structure)
    cps, pps, fails = (CtrlParams * K)(), (PlantParams * K)(), (StepInfo * K)()
    keep: list = []
    for k in range(K):
        cps[k] = ctrl_params(cspecs[k], keep)
        pps[k] = plant_params(pspecs[k], keep)
    _check_arrays(P, Q, Qdot, Z, resid, tstep, iters=iters)
    lib.simulate_batch(
        K,
        address(cps),
        address(pps),
        N,
        *(a.ctypes.data for a in (P, Q, Qdot, Z, iters, resid, tstep, rows)),
        address(fails),
    )
    return list(fails)
