"""Python-side bindings of a compiled library: parameter structs and preallocated buffers.

Every call passes addresses of numpy arrays that live as long as the binding; inputs are
copied into those arrays, so a call costs one ctypes transition and a few small copies.
Not thread-safe (one set of buffers per binding), like the VM backend.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ._library import CtrlParams, Library, PlantParams, StepInfo, library_for

if TYPE_CHECKING:  # pragma: no cover
    from ...control.controller import ServoConstraintCTC
    from ...control.plant import BaumgartePlant


def _cm(a: np.ndarray) -> np.ndarray:
    """A matrix as a contiguous column-major buffer (the runtime's storage)."""
    return np.ascontiguousarray(np.asarray(a, dtype=float).T).copy()


def ctrl_params(
    controller: ServoConstraintCTC, keep: list, *, model=None, KP=None, KD=None
) -> CtrlParams:
    """The runtime's parameter struct for ``controller`` (``model``, ``KP``, ``KD``
    replace its inertia and gains, for a batch case); arrays are appended to ``keep``."""
    md, nw = controller.model if model is None else model, controller.newton
    arrays = [
        _cm(md.M_inv),
        np.ascontiguousarray(md.Q_g, dtype=float).copy(),
        _cm(controller.KP if KP is None else KP),
        _cm(controller.KD if KD is None else KD),
    ]
    keep.extend(arrays)
    return CtrlParams(
        *(a.ctypes.data for a in arrays),
        controller.h,
        nw.tol,
        nw.fd_step,
        nw.max_iter,
        1 if nw.jacobian == "exact" else 0,
    )


def plant_params(plant: BaumgartePlant, keep: list, *, model=None) -> PlantParams:
    """The runtime's parameter struct for ``plant`` (``model`` replaces its inertia)."""
    md, bg = plant.model if model is None else model, plant.baumgarte
    arrays = [_cm(md.M), _cm(md.M_inv), np.ascontiguousarray(md.Q_g, dtype=float).copy()]
    keep.extend(arrays)
    return PlantParams(*(a.ctypes.data for a in arrays), bg.alpha, bg.beta, plant.substeps)


class ControllerBinding:
    """``sv_ctrl_step`` for one controller."""

    def __init__(self, controller: ServoConstraintCTC) -> None:
        self.lib: Library = library_for(controller)
        md = controller.model
        n, l, nz = md.n, md.l, controller.nz
        self._keep: list = []
        self.params = ctrl_params(controller, self._keep)
        self.buf = np.zeros(4 * n + l + nz)
        b = self.buf
        self.qd, self.yd = b[0:n], b[n : 2 * n]
        self.q, self.qdot = b[2 * n : 3 * n], b[3 * n : 4 * n]
        self.p, self.z = b[4 * n : 4 * n + l], b[4 * n + l :]
        self._inputs = b[: 4 * n + l]
        self.info = StepInfo()
        base, it = b.ctypes.data, b.itemsize
        self._args = (
            ctypes_addr(self.params),
            base,
            base + n * it,
            base + 2 * n * it,
            base + 3 * n * it,
            base + 4 * n * it,
            base + (4 * n + l) * it,
            ctypes_addr(self.info),
        )
        self._call = self.lib.ctrl_step

    def solve(self, qd, yd, u, lam, q, qdot, p) -> StepInfo:
        """Newton from the warm start ``[qd, yd, u, lam]``; the solution is left in ``self.z``."""
        # two copies into the bound buffer (inputs, then the warm start)
        np.concatenate((qd, yd, q, qdot, p), out=self._inputs)
        np.concatenate((qd, yd, u, lam), out=self.z)
        self._call(*self._args)
        return self.info


class PlantBinding:
    """``sv_plant_step`` for one plant."""

    def __init__(self, plant: BaumgartePlant) -> None:
        from ..._core.errors import ModelError
        from ...control.controller import ServoConstraintCTC

        md = plant.model
        try:  # a controller on the plant's model shares its library (gains are inputs)
            probe = ServoConstraintCTC(md, 0.0, 0.0, 1.0, backend="vm")
        except ModelError:  # no task outputs: the plant part alone
            probe = None
        self.lib: Library = library_for(probe, plant)
        n, l = md.n, md.l
        self._keep: list = []
        self.params = plant_params(plant, self._keep)
        self.buf = np.zeros(4 * n + l)
        b = self.buf
        self.q, self.qdot, self.u = b[0:n], b[n : 2 * n], b[2 * n : 2 * n + l]
        self.q1, self.qdot1 = b[2 * n + l : 3 * n + l], b[3 * n + l :]
        self._inputs = b[: 2 * n + l]
        base, it = b.ctypes.data, b.itemsize
        self._pa = ctypes_addr(self.params)
        self._ptrs = (base, base + n * it, base + 2 * n * it)
        self._out = (base + (2 * n + l) * it, base + (3 * n + l) * it)
        self._call = self.lib.plant_step

    def step(self, q, qdot, u, h: float) -> int:
        np.concatenate((q, qdot, u), out=self._inputs)
        return self._call(self._pa, *self._ptrs, h, *self._out)


class ClosedLoopBinding:
    """``sv_simulate`` for one controller and plant (possibly on models differing in
    inertia, geometry or Baumgarte parameters)."""

    def __init__(self, controller: ServoConstraintCTC, plant: BaumgartePlant) -> None:
        self.lib: Library = library_for(controller, plant)
        self._keep: list = []
        self.cparams = ctrl_params(controller, self._keep)
        self.pparams = plant_params(plant, self._keep)
        self.fail = StepInfo()
        self._fixed = (ctypes_addr(self.cparams), ctypes_addr(self.pparams))

    def run(self, i0, i1, N, p_all, Q, Qdot, Z, iters, resid, tstep):
        """Rows ``i0 <= i < i1``; returns ``(rows completed, None or the failure info)``."""
        for a, dt in (
            (p_all, float),
            (Q, float),
            (Qdot, float),
            (Z, float),
            (resid, float),
            (tstep, float),
            (iters, np.intc),
        ):
            if not (a.flags.c_contiguous and a.dtype == dt):
                raise TypeError("ClosedLoopBinding.run: arrays must be C-contiguous")
        done = self.lib.simulate(
            *self._fixed,
            i0,
            i1,
            N,
            *(a.ctypes.data for a in (p_all, Q, Qdot, Z, iters, resid, tstep)),
            ctypes_addr(self.fail),
        )
        return int(done), (None if self.fail.status == 0 else self.fail)


def ctypes_addr(obj) -> int:
    import ctypes

    return ctypes.addressof(obj)
