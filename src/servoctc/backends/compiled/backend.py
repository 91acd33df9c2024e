"""The compiled backend: the step solver and the integrator run in C generated from the
model (Newton and RK4; see ``runtime/``), with whole closed loops and batches of them in
one call."""

from __future__ import annotations

import numpy as np

from ..base import ControllerSpec, MujocoLoopSpec, PlantSpec, RealLoopSpec, native_methods
from ._bind import (
    ClosedLoopBinding,
    ControllerBinding,
    PlantBinding,
    RealLoopBinding,
    TrackingLoopBinding,
    simulate_batch,
    simulate_real_batch,
)
from ._library import StepInfo
from ._mujoco import MujocoLoopBinding

__all__ = ["CompiledBackend", "CompilerWarning"]


class CompilerWarning(UserWarning):
    """No C compiler was found, or a method has no C implementation: the CasADi virtual
    machine is used instead."""


class CompiledBackend:
    """C generated from the model, compiled on first use and cached on disk (see
    :mod:`servoctc.backends.compiled`). Runs :class:`~servoctc.solvers.Newton` and
    :class:`~servoctc.solvers.RK4`; offers whole closed loops (:meth:`closed_loop`) and
    batches of them (:meth:`simulate_batch`)."""

    name = "compiled"

    def unsupported(self, spec: ControllerSpec | PlantSpec) -> str | None:
        return native_methods(spec)

    def step_runner(self, spec: ControllerSpec) -> ControllerBinding:
        return ControllerBinding(spec)

    def plant_runner(self, spec: PlantSpec) -> PlantBinding:
        return PlantBinding(spec)

    def closed_loop(self, cspec: ControllerSpec, pspec: PlantSpec) -> ClosedLoopBinding:
        """The whole loop of controller and plant in one call per chunk of rows."""
        return ClosedLoopBinding(cspec, pspec)

    def mujoco_loop(self, cspec: ControllerSpec, spec: MujocoLoopSpec) -> MujocoLoopBinding:
        """The whole loop of the controller and a MuJoCo plant (its maps generated as C,
        ``mj_step`` called in the loop) in one call per chunk of rows."""
        return MujocoLoopBinding(cspec, spec)

    def tracking_loop(self, pspec: PlantSpec) -> TrackingLoopBinding:
        """The stable inverse's tracking loop (feedforward and LQR gains as tables) with
        the plant of ``pspec``, in one call (:func:`servoctc.inversion.track`)."""
        return TrackingLoopBinding(pspec)

    def closed_loop_real(
        self, cspec: ControllerSpec, pspec: PlantSpec, rspec: RealLoopSpec, N: int
    ) -> RealLoopBinding:
        """The whole loop with a real loop's sensor, actuators and disturbances
        (:mod:`servoctc.control.realism`) for a run of ``N`` steps, in one call per chunk."""
        return RealLoopBinding(cspec, pspec, rspec, N)

    def simulate_real_batch(
        self,
        cspecs: list[ControllerSpec],
        pspecs: list[PlantSpec],
        rspecs: list[RealLoopSpec],
        N: int,
        arrays: dict[str, np.ndarray],
    ) -> list[StepInfo]:
        """:meth:`simulate_batch` with each case's real loop; ``arrays`` also holds ``Rq``,
        ``Rv`` (readings) and ``W`` (applied inputs), cases along the first axis."""
        return simulate_real_batch(cspecs, pspecs, rspecs, N, arrays)

    def simulate_batch(
        self,
        cspecs: list[ControllerSpec],
        pspecs: list[PlantSpec],
        N: int,
        arrays: dict[str, np.ndarray],
    ) -> list[StepInfo]:
        """Independent closed loops of one geometry in one call; ``arrays`` holds ``P, Q,
        Qdot, Z, iters, resid, tstep, rows`` with the cases along the first axis."""
        a = arrays
        return simulate_batch(
            cspecs,
            pspecs,
            N,
            a["P"],
            a["Q"],
            a["Qdot"],
            a["Z"],
            a["iters"],
            a["resid"],
            a["tstep"],
            a["rows"],
        )

    def __repr__(self) -> str:
        return "CompiledBackend()"
