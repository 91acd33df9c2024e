"""A scenario: everything one closed-loop run needs, resolved and recordable.

``Scenario.run()`` builds the controller and the plant on the scenario's model
and calls :func:`servoctc.simulate`; ``Scenario.to_dict()`` is the fully
resolved description written next to the results.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError
from .._core.validate import integer, positive
from .._version import __version__
from ..control.controller import ServoConstraintCTC, describe_gains, gain_matrix
from ..control.options import Baumgarte, TrackingOptions
from ..control.plant import BaumgartePlant
from ..control.realism import (
    ActuatorOptions,
    DisturbanceOptions,
    SensorOptions,
    problems,
    real_plant,
)
from ..model.model import Model
from ..plants import MujocoFilePlant, MujocoPlant
from ..simulation.limits import InputLimits
from ..simulation.result import SimulationResult
from ..simulation.simulate import simulate
from ..solvers import Newton
from ..solvers.base import check_solver
from ..trajectories import Reference

__all__ = ["INVERSION_METHODS", "OPTIMAL_WEIGHTS", "PLANT_KINDS", "Scenario"]

#: the plants a scenario can run: servoctc's Baumgarte plant, MuJoCo
PLANT_KINDS = ("baumgarte", "mujoco")
#: how a scenario's task is inverted (a scenario file's ``[inversion] method``)
INVERSION_METHODS = ("forward", "stable", "optimal")

#: the optimal method's weights a scenario carries (``InversionOptions``' keywords)
OPTIMAL_WEIGHTS = ("output_weight", "input_weight")


@dataclass(frozen=True, eq=False, repr=False)
class Scenario:
    """A model, its task, gains, initial state and numerical options.

    Shapes, gains, times and phases are validated and converted at construction;
    whether the states satisfy the constraints and the task is checked by
    :meth:`run` (through :func:`~servoctc.simulate`).

    Parameters
    ----------
    name : str
        Label recorded with the results.
    model : Model
    reference : Reference
        ``p(t)``, one profile per model output.
    KP, KD : array_like
        Controller gains: scalar, diagonal (one entry per coordinate) or matrix.
    h : float
        Control and plant step, s.
    t_final : float
        Final time, s (a whole number of steps).
    q0, qdot0 : array_like
        Actual initial state; ``qdot0`` defaults to zero.
    qd0, yd0 : array_like
        Desired start; ``qd0`` defaults to ``q0`` and ``yd0`` to zero.
    solver : step solver
        The controller's step solver (:mod:`servoctc.solvers`; default
        :class:`~servoctc.solvers.Newton`); a scenario file's ``solver = "bounded"`` gives
        a :class:`~servoctc.solvers.Bounded` built from ``[servo_constraints]``, the bounds
        of ``[input_limits]`` and the ``tol``, ``max_iter`` of ``[newton]``.
    baumgarte : Baumgarte
    substeps : int
        RK4 substeps of the plant per control step.
    plant_kind : {"baumgarte", "mujoco"}
        The plant :meth:`plant` builds: servoctc's :class:`~servoctc.BaumgartePlant`
        (default) or MuJoCo (:class:`~servoctc.plants.MujocoPlant`, the optional extra
        ``servoctc[mujoco]``).
    unilateral_cables : bool
        The MuJoCo plant's cables cannot push (default); False: either sign, like the
        Baumgarte plant's.
    mjcf : str, optional
        With ``plant_kind="mujoco"``: MuJoCo runs this file itself, the one the model was
        imported from (:class:`~servoctc.plants.MujocoFilePlant`), not the model's export.
    inversion : {"forward", "stable", "optimal"}
        How the task is inverted: ``"forward"`` (default), the paper's step in the
        controller, run by :meth:`run`; ``"stable"``, the stable inverse as feedforward
        with a time-varying LQR as feedback, run by :func:`servoctc.inversion.track`
        (``servoctc run`` does; :meth:`run` refuses it, docs/inversion.md); ``"optimal"``,
        the same loop about the optimal-control inverse.
    tracking : servoctc.inversion.TrackingOptions, optional
        The weights of that time-varying LQR (a scenario file's ``[inversion]``
        ``tracking_q_weight``, ``tracking_v_weight``, ``tracking_r``); default
        ``TrackingOptions()``. Unused by the forward method.
    optimal_weights : dict, optional
        The optimal method's weights of its least-squares cost given (a scenario file's
        ``[inversion]`` ``output_weight``, ``input_weight``; the keywords of
        :class:`~servoctc.inversion.InversionOptions`, which
        :func:`~servoctc.inversion.invert` takes from here), each > 0; left out:
        ``InversionOptions``' defaults. Only with ``inversion="optimal"``.
    parameters : dict
        Physical parameters of the model, recorded with the results.
    phases : tuple of float
        Boundaries of the phases ``(a, b]`` of the summary's servo errors; default one
        phase ``(0, t_final]``.
    limits : servoctc.simulation.limits.InputLimits, optional
        Input limits checked by :meth:`run` (recorded, or raising, per ``on_violation``).
    backend : {"compiled", "vm"}
        Backend of the controller and the plant (see :class:`ServoConstraintCTC`); not part
        of the scenario's meaning, so :meth:`to_dict` leaves it out (results record it).
    plot_hints : dict
        Optional hints for figures: ``trace_point`` (a point whose path is drawn),
        ``phase_times`` (times marked in the time plots), ``ceiling_z``.
    sensor, actuator_dynamics, disturbances : optional
        The real loop (:mod:`servoctc.control.realism`): what the controller measures
        (:class:`~servoctc.control.realism.SensorOptions`), what the plant gets of the
        command (:class:`~servoctc.control.realism.ActuatorOptions`), external forces
        and payload steps (:class:`~servoctc.control.realism.DisturbanceOptions`);
        :meth:`run` wraps the plant in them (:meth:`loop_plant`). Default: none (the
        exact state, the input applied at once).
    """

    name: str
    model: Model
    reference: Reference
    KP: Any
    KD: Any
    h: float
    t_final: float
    q0: Any
    qd0: Any = None
    qdot0: Any = None
    yd0: Any = None
    solver: Any = field(default_factory=Newton)
    baumgarte: Baumgarte = field(default_factory=Baumgarte)
    substeps: int = 1
    phases: tuple[float, ...] = (0.0,)
    parameters: Mapping[str, Any] = field(default_factory=dict)
    plot_hints: Mapping[str, Any] = field(default_factory=dict)
    backend: str = "compiled"
    limits: Any = None
    plant_kind: str = "baumgarte"
    unilateral_cables: bool = True
    mjcf: str | None = None
    inversion: str = "forward"
    sensor: Any = None
    actuator_dynamics: Any = None
    disturbances: Any = None
    tracking: Any = None
    optimal_weights: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        md = self.model
        if not isinstance(md, Model):
            raise ConfigError(f"Scenario {self.name!r}: model must be a Model")
        if not isinstance(self.reference, Reference):
            raise ConfigError(
                f"Scenario {self.name!r}: reference must be a servoctc.Reference, got "
                f"{type(self.reference).__name__}; wrap profiles as Reference({{...}})"
            )
        try:
            phases = tuple(float(b) for b in self.phases)
        except (TypeError, ValueError):
            raise ConfigError(
                f"Scenario {self.name!r}: phases={self.phases!r} must be numbers"
            ) from None
        if not phases or any(b2 <= b1 for b1, b2 in itertools.pairwise(phases)):
            raise ConfigError(
                f"Scenario {self.name!r}: phases={self.phases!r} must be increasing boundaries"
            )
        object.__setattr__(self, "phases", phases)
        solver = Newton() if self.solver is None else self.solver
        object.__setattr__(self, "solver", check_solver(f"Scenario {self.name!r}", solver))
        if self.limits is not None:
            if not isinstance(self.limits, InputLimits):
                raise ConfigError(
                    f"Scenario {self.name!r}: limits must be servoctc.InputLimits, got "
                    f"{type(self.limits).__name__}"
                )
            self.limits.bounds(md)  # names unknown inputs now
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))
        object.__setattr__(self, "plot_hints", MappingProxyType(dict(self.plot_hints)))
        object.__setattr__(self, "reference", self.reference.ordered_for(md.output_names))
        object.__setattr__(self, "KP", gain_matrix(self.KP, md.n, "KP"))
        object.__setattr__(self, "KD", gain_matrix(self.KD, md.n, "KD"))
        object.__setattr__(self, "q0", md.coordinate_vector(self.q0, "q0"))
        for key, default in (("qd0", self.q0), ("qdot0", np.zeros(md.n)), ("yd0", np.zeros(md.n))):
            val = getattr(self, key)
            object.__setattr__(
                self, key, md.coordinate_vector(default if val is None else val, key)
            )
        for key in ("h", "t_final"):
            object.__setattr__(
                self, key, positive(f"Scenario {self.name!r}", key, getattr(self, key))
            )
        object.__setattr__(
            self,
            "substeps",
            integer(
                f"Scenario {self.name!r}",
                "substeps",
                self.substeps,
                1,
                maximum=int(WORK_BOUNDS["substeps"].high),
            ),
        )
        for key, cls in (
            ("sensor", SensorOptions),
            ("actuator_dynamics", ActuatorOptions),
            ("disturbances", DisturbanceOptions),
        ):
            val = getattr(self, key)
            if val is not None and not isinstance(val, cls):
                raise ConfigError(
                    f"Scenario {self.name!r}: {key} must be servoctc.control.realism."
                    f"{cls.__name__}, got {type(val).__name__}"
                )
        found = problems(md, self.sensor, self.actuator_dynamics, self.disturbances)
        if found:
            loc, msg = found[0]
            raise ConfigError(f"Scenario {self.name!r}: {'.'.join(str(x) for x in loc)}: {msg}")
        if self.plant_kind not in PLANT_KINDS:
            raise ConfigError(
                f"Scenario {self.name!r}: plant_kind={self.plant_kind!r} is invalid; expected "
                f"one of {', '.join(PLANT_KINDS)}"
            )
        if self.inversion not in INVERSION_METHODS:
            raise ConfigError(
                f"Scenario {self.name!r}: inversion={self.inversion!r} is invalid; expected "
                f"one of {', '.join(INVERSION_METHODS)}"
            )
        tracking = TrackingOptions() if self.tracking is None else self.tracking
        if not isinstance(tracking, TrackingOptions):
            raise ConfigError(
                f"Scenario {self.name!r}: tracking={self.tracking!r} is invalid; expected "
                "servoctc.inversion.TrackingOptions (the weights of the stable method's LQR)"
            )
        object.__setattr__(self, "tracking", tracking)
        object.__setattr__(self, "optimal_weights", self._checked_optimal_weights())

    def _checked_optimal_weights(self) -> Mapping[str, float]:
        """:attr:`optimal_weights` validated: known keys, numbers > 0, the optimal method."""
        label = f"Scenario {self.name!r}"
        given = self.optimal_weights
        if not isinstance(given, Mapping) or set(given) - set(OPTIMAL_WEIGHTS):
            raise ConfigError(
                f"{label}: optimal_weights={given!r} is invalid; expected a mapping with "
                f"the keys {', '.join(OPTIMAL_WEIGHTS)} (numbers > 0)"
            )
        weights = {
            k: positive(label, f"optimal_weights.{k}", given[k], error=ConfigError)
            for k in OPTIMAL_WEIGHTS
            if k in given
        }
        if weights and self.inversion != "optimal":
            raise ConfigError(
                f"{label}: optimal_weights={weights!r} with inversion={self.inversion!r}: "
                'the weights are the optimal method\'s cost; expected inversion="optimal" '
                "(the other methods have no cost to weight)"
            )
        return MappingProxyType(weights)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (validated like a new scenario)."""
        return dataclasses.replace(self, **changes)

    def __repr__(self) -> str:
        return (
            f"Scenario({self.name!r}, model={self.model.name!r}, h={self.h:g}, "
            f"t_final={self.t_final:g}, jacobian={getattr(self.solver, 'jacobian', 'exact')!r})"
        )

    def controller(self) -> ServoConstraintCTC:
        return ServoConstraintCTC(
            self.model,
            self.KP,
            self.KD,
            self.h,
            solver=self.solver,
            backend=self.backend,
        )

    def plant(self) -> BaumgartePlant | MujocoPlant:  # MujocoFilePlant is a MujocoPlant
        """The plant of :attr:`plant_kind`."""
        if self.plant_kind == "mujoco" and self.mjcf is not None:
            return MujocoFilePlant(self.model, self.mjcf, substeps=self.substeps)
        if self.plant_kind == "mujoco":
            return MujocoPlant(
                self.model, substeps=self.substeps, unilateral_cables=self.unilateral_cables
            )
        return BaumgartePlant(
            self.model, self.baumgarte, substeps=self.substeps, backend=self.backend
        )

    @property
    def real_loop(self) -> bool:
        """Whether the scenario has a sensor, actuator dynamics or disturbances."""
        return any(x is not None for x in (self.sensor, self.actuator_dynamics, self.disturbances))

    def loop_plant(self) -> Any:
        """:meth:`plant` in the scenario's real loop
        (:func:`~servoctc.control.realism.real_plant`; the plant itself without one)."""
        return real_plant(self.plant(), self.sensor, self.actuator_dynamics, self.disturbances)

    def run(
        self, *, callback: Callable[[int, int], None] | None = None, limits: Any = None
    ) -> SimulationResult:
        """Simulate the scenario; the result's ``info["scenario"]`` is :meth:`to_dict`.
        ``limits`` (:class:`~servoctc.simulation.limits.InputLimits`, default the scenario's) is
        passed to ``simulate``. The forward method only: a scenario of ``inversion =
        "stable"`` runs with :func:`servoctc.inversion.track` (a ConfigError says so)."""
        if self.inversion != "forward":
            raise ConfigError(
                f"Scenario {self.name!r}: inversion={self.inversion!r}: Scenario.run runs the "
                "forward method; run it with servoctc.inversion.track(scenario) (what "
                "servoctc run does)"
            )
        ctrl, plant = self.controller(), self.loop_plant()
        return simulate(
            self.model,
            ctrl,
            plant,
            self.reference,
            t_final=self.t_final,
            q0=self.q0,
            qdot0=self.qdot0,
            qd0=self.qd0,
            yd0=self.yd0,
            callback=callback,
            limits=self.limits if limits is None else limits,
            info={
                "scenario": self.to_dict(),
                "phases": list(self.phases),
                "plot_hints": dict(self.plot_hints),
            },
        )

    def _records_inversion(self) -> bool:
        return (
            self.inversion != "forward"
            or self.tracking != TrackingOptions()
            or bool(self.optimal_weights)
        )

    def _inversion_record(self) -> dict[str, Any]:
        """``[inversion]`` as a scenario file writes it: the method, and the LQR's weights
        (``tracking_<weight>``) when they are not the defaults, and the optimal method's
        weights given (``output_weight``, ``input_weight``; the records of the default
        weights unchanged; the run's ``controller.feedback.weights`` and
        ``controller.feedforward.weights`` have them always)."""
        optimal = dict(self.optimal_weights)
        if self.tracking == TrackingOptions():
            return {"method": self.inversion, **optimal}
        weights = {f"tracking_{k}": val for k, val in self.tracking.to_dict().items()}
        return {"method": self.inversion, **weights, **optimal}

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved scenario (JSON-serialisable)."""

        coords = list(self.model.coordinates)
        real = {
            key: getattr(self, key).to_dict()
            for key in ("sensor", "actuator_dynamics", "disturbances")
            if getattr(self, key) is not None
        }
        return {
            "servoctc_version": __version__,
            "name": self.name,
            "model": self.model.describe(),
            "parameters": dict(self.parameters),
            "reference": self.reference.describe(),
            "gains": describe_gains(self.KP, self.KD, self.model.coordinates),
            "h": self.h,
            "t_final": self.t_final,
            "phases": list(self.phases),
            "initial_state": {
                "q0": dict(zip(coords, self.q0.tolist(), strict=True)),
                "qdot0": dict(zip(coords, self.qdot0.tolist(), strict=True)),
                "qd0": dict(zip(coords, self.qd0.tolist(), strict=True)),
                "yd0": dict(zip(coords, self.yd0.tolist(), strict=True)),
            },
            **self.solver.record(),  # "newton" (and "solver" for other solvers)
            # recorded when it is not the paper's forward step (earlier records unchanged)
            **({"inversion": self._inversion_record()} if self._records_inversion() else {}),
            "input_limits": None if self.limits is None else self.limits.to_dict(),
            "plant": {
                "kind": self.plant_kind,
                **(
                    {"unilateral_cables": self.unilateral_cables}
                    if self.plant_kind == "mujoco"
                    else {}
                ),
                **({"mjcf": self.mjcf} if self.mjcf is not None else {}),
                "integrator": "RK4",
                "baumgarte": self.baumgarte.to_dict(),
                "substeps": self.substeps,
                "input_hold": "zero-order",
            },
            "timing": "causal: e uses the measured (q_i, qdot_i); u_{i+1} held on [t_i, t_{i+1}]",
            **real,
        }
