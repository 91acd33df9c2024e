"""The pydantic schemas of scenario files: the sections of a scenario and the profile tables.

The schemas check shapes, types and value ranges (strict: unknown keys, wrong types and
non-finite numbers are errors); checks against the model (coordinates, outputs, vector
lengths) happen when the scenario is built (:func:`servoctc.scenario.files.build_scenario`).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, Field, create_model, model_validator

from .._core.bounds import MAGNITUDES, WORK_BOUNDS
from .._core.schema import NonNegative, Positive, StrictSpec
from ..solvers.bounded import BoundedSpec, ServoPrioritySpec
from ..solvers.newton import NewtonSpec
from ..solvers.registry import STEP_SOLVERS, solver_tables
from ..trajectories import SMOOTHSTEP_MAX_ORDER

__all__ = [
    "ActuatorDynamicsSpec",
    "BaumgarteSpec",
    "BlendedRampSpec",
    "BoundedSpec",
    "ConstantSpec",
    "DisturbancesSpec",
    "ExternalForceSpec",
    "Gain",
    "GainsSpec",
    "InitialStateSpec",
    "InputLimitsSpec",
    "InversionSpec",
    "ModelSpec",
    "NewtonSpec",
    "NonNegative",
    "PayloadStepSpec",
    "PlantTableSpec",
    "PlotHintsSpec",
    "Positive",
    "ProfileSpecBase",
    "QuinticSpec",
    "RampSpec",
    "ScenarioSpec",
    "SensorSpec",
    "ServoPrioritySpec",
    "SmoothstepSpec",
    "StepSpec",
    "StrictSpec",
    "SumSpec",
    "Vector",
]


#: a vector: a list in coordinate order or a table ``{coordinate = value}``
Vector = list[float] | dict[str, float]
#: a gain: a number, a diagonal (list or table) or a matrix (list of rows)
Gain = float | list[float] | list[list[float]] | dict[str, float]


#: ``[plant] substeps``: bounded (:data:`~servoctc._core.bounds.WORK_BOUNDS`)
_Substeps = WORK_BOUNDS["substeps"].schema
#: an input's value or bound, N (or N m): bounded (:data:`~servoctc._core.bounds.MAGNITUDES`)
_Input = MAGNITUDES["input"].schema


# -- the sections of a scenario file -----------------------------------------------------
class ModelSpec(StrictSpec):
    """``[model]``: a built-in model ``name`` (:func:`~servoctc.scenario.registry.model_names`)
    or a model ``file`` (relative to the scenario file), with ``parameters`` overriding the
    model's physical parameters (see :func:`~servoctc.scenario.registry.build_model`)."""

    name: str | None = None
    file: str | None = None
    parameters: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _one_source(self) -> ModelSpec:
        if (self.name is None) == (self.file is None):
            raise ValueError("expected exactly one of 'name' (a built-in model) and 'file'")
        return self


class GainsSpec(StrictSpec):
    """``[gains]``: ``KP`` and ``KD``, or ``file`` naming a TOML file with them."""

    KP: Gain | None = None
    KD: Gain | None = None
    file: str | None = None
    #: accept a tuned gains file designed for another step h (the loop may be unstable)
    any_h: bool = False

    @model_validator(mode="after")
    def _complete(self) -> GainsSpec:
        if self.file is not None and (self.KP is not None or self.KD is not None):
            raise ValueError("expected either 'file' or 'KP' and 'KD', not both")
        if self.file is None and (self.KP is None or self.KD is None):
            raise ValueError("expected both 'KP' and 'KD' (or 'file')")
        return self


class InitialStateSpec(StrictSpec):
    """``[initial_state]``: actual ``q0`` (m) and ``qdot0`` (m/s, default 0), desired
    start ``qd0`` (default ``q0``) and ``yd0`` (default 0)."""

    q0: Vector
    qdot0: Vector | None = None
    qd0: Vector | None = None
    yd0: Vector | None = None


class BaumgarteSpec(StrictSpec):
    """``[plant.baumgarte]``: ``alpha``, ``beta`` in 1/s (paper: 40, 60)."""

    alpha: NonNegative = 40.0
    beta: NonNegative = 60.0


class PlantTableSpec(StrictSpec):
    """``[plant]``, the plant table of a scenario file (not the backend's
    :class:`~servoctc.backends.base.PlantSpec`, the plant's values): the plant's ``kind``
    (``"baumgarte"``, servoctc's Baumgarte-stabilised
    equations of motion, or ``"mujoco"``, MuJoCo's simulation of the model's MJCF:
    :class:`~servoctc.plants.MujocoPlant`), whether the MuJoCo plant's cables are
    ``unilateral_cables`` (default true), RK4 ``substeps`` per control step (either kind)
    and the Baumgarte parameters (the Baumgarte plant's). ``mjcf``: with ``kind =
    "mujoco"``, MuJoCo runs this file (MJCF or URDF; relative to the scenario file) itself,
    the file the model was imported from (``servoctc model import``:
    :class:`~servoctc.plants.MujocoFilePlant`), instead of the model's MJCF export."""

    kind: Literal["baumgarte", "mujoco"] = "baumgarte"
    mjcf: str | None = None
    #: the MuJoCo plant's cables cannot push (ctrlrange >= 0); false: either sign, like
    #: the Baumgarte plant's
    unilateral_cables: bool = True
    substeps: _Substeps = 1
    baumgarte: BaumgarteSpec = Field(default_factory=BaumgarteSpec)


class InputLimitsSpec(StrictSpec):
    """``[input_limits]``: :class:`~servoctc.InputLimits` (N). Absent: no limits."""

    min_tension: _Input | None = 0.0
    max_abs: dict[str, Annotated[_Input, Field(gt=0)]] = Field(default_factory=dict)
    lower: dict[str, _Input] = Field(default_factory=dict)
    upper: dict[str, _Input] = Field(default_factory=dict)
    on_violation: Literal["record", "raise"] = "record"


class PlotHintsSpec(StrictSpec):
    """``[plot_hints]``: optional figure hints (see :class:`~servoctc.scenario.Scenario`),
    and ``motion_figure``, the file name of the motion figure a run writes (default
    ``motion.png``; the paper scenario's is ``figure3.png``, after the paper's Fig. 3)."""

    trace_point: str | None = None
    phase_times: list[float] | None = None
    ceiling_z: float | None = None
    motion_figure: Annotated[str, Field(pattern=r"^[\w.-]+\.(png|svg|pdf)$")] | None = None


class InversionSpec(StrictSpec):
    """``[inversion]``: how the task is inverted. ``method = "forward"`` (the default): the
    paper's Backward-Euler step, forward in time, in the controller of eq. (8);
    ``"stable"``: the stable inverse over the whole horizon as feedforward with a
    time-varying LQR about it as feedback (:func:`servoctc.inversion.track`,
    docs/inversion.md), for non-minimum-phase tasks; ``"optimal"``: the same loop about
    the optimal-control inverse (servo rows relaxed to least squares, rest at both ends),
    for tasks unstable only in motion. Left out: ``"forward"``.

    The weights of the time-varying LQR of both
    (:class:`~servoctc.inversion.TrackingOptions`; left out: its defaults, 1, 1 and
    1e-3): ``tracking_q_weight`` on the position deviations (the coordinates'
    units^-2), ``tracking_v_weight`` on the velocity deviations ((s/unit)^2),
    ``tracking_r`` on each input (its unit^-2). The forward method does not use them.

    The weights of the optimal method's least-squares cost
    (:class:`~servoctc.inversion.InversionOptions`; left out: its defaults, 1 and 1e-12):
    ``output_weight`` on every output's error (1/output unit^2), ``input_weight`` on
    every input (1/input unit^2); only with ``method = "optimal"`` (the other methods
    have no cost to weight: an error, not weights silently unused)."""

    method: Literal["forward", "stable", "optimal"] = "forward"
    tracking_q_weight: Positive | None = None
    tracking_v_weight: Positive | None = None
    tracking_r: Positive | None = None
    output_weight: Positive | None = None
    input_weight: Positive | None = None

    def tracking(self) -> dict[str, float]:
        """The weights given, as the keywords of ``TrackingOptions``."""
        prefix = "tracking_"
        return {
            key[len(prefix) :]: val
            for key, val in self.model_dump(exclude_none=True).items()
            if key.startswith(prefix)
        }

    def optimal_weights(self) -> dict[str, float]:
        """The optimal method's weights given, as the keywords of ``InversionOptions``."""
        keys = ("output_weight", "input_weight")
        return {key: val for key in keys if (val := getattr(self, key)) is not None}


def _whole(v: Any) -> Any:
    """A float with an integral value as that integer (a sweep's range gives floats)."""
    return int(v) if isinstance(v, float) and v.is_integer() else v


#: a whole number: an integer, or a float with an integral value (``2.0``)
WholeNumber = Annotated[int, BeforeValidator(_whole)]
#: a number for every coordinate (input), or a table ``{name = number}``
PerName = float | dict[str, float]
#: the same, >= 0
PerNameNonNegative = NonNegative | dict[str, NonNegative]


class SensorSpec(StrictSpec):
    """``[sensor]``: what the controller measures
    (:class:`~servoctc.control.realism.SensorOptions`): ``delay_steps = K`` (the controller
    at ``t_i`` sees the state of ``t_{i-K}``), Gaussian ``noise_std`` (m) and
    ``velocity_noise_std`` (m/s), the ``quantum`` of the positions (m), ``velocity =
    "measured" | "difference" | "filter"`` with ``filter_time_constant`` (s), the noise
    ``seed``. Absent: the exact state."""

    delay_steps: Annotated[WholeNumber, Field(ge=0, le=100_000)] = 0
    noise_std: PerNameNonNegative = 0.0
    velocity_noise_std: PerNameNonNegative = 0.0
    quantum: PerNameNonNegative = 0.0
    velocity: Literal["measured", "difference", "filter"] = "measured"
    filter_time_constant: NonNegative = 0.0
    seed: Annotated[WholeNumber, Field(ge=0, lt=2**63)] = 0


class ActuatorDynamicsSpec(StrictSpec):
    """``[actuator_dynamics]``: what the plant gets of the command
    (:class:`~servoctc.control.realism.ActuatorOptions`): first-order lag
    ``time_constant`` (s), ``rate_limit`` (N/s), saturation ``lower``/``upper`` at the
    plant (N), ``dead_time_steps``; numbers for every input (or for ``inputs``) or tables
    per input."""

    time_constant: PerNameNonNegative = 0.0
    rate_limit: Positive | dict[str, Positive] | None = None
    lower: dict[str, float] = Field(default_factory=dict)
    upper: dict[str, float] = Field(default_factory=dict)
    dead_time_steps: Annotated[WholeNumber, Field(ge=0, le=100_000)] = 0
    #: the inputs a number given as time_constant or rate_limit applies to (default all)
    inputs: list[str] | None = None


class ExternalForceSpec(StrictSpec):
    """One ``[[disturbances.forces]]``: a force on ``point`` (N, along the model's axes;
    :class:`~servoctc.control.realism.ExternalForce`)."""

    point: str
    force: list[float] = Field(min_length=1, max_length=3)
    kind: Literal["step", "pulse", "sinusoid", "random"] = "step"
    start: float = 0.0
    duration: Positive | None = None
    frequency_hz: Positive | None = None
    phase: float = 0.0
    cutoff_hz: Positive | None = None
    seed: Annotated[WholeNumber, Field(ge=0, lt=2**63)] = 0
    components: Annotated[int, Field(ge=1, le=4096)] = 32


class PayloadStepSpec(StrictSpec):
    """One ``[[disturbances.payload]]``: ``mass`` (kg) added to ``body`` at its centre of
    mass from ``time`` (s) on."""

    body: str
    mass: Positive
    time: NonNegative


class DisturbancesSpec(StrictSpec):
    """``[disturbances]``: ``[[disturbances.forces]]`` and ``[[disturbances.payload]]``."""

    forces: list[ExternalForceSpec] = Field(default_factory=list)
    payload: list[PayloadStepSpec] = Field(default_factory=list)


def _solver_fields() -> dict[str, Any]:
    """The step solvers' keys (``servoctc.solvers.STEP_SOLVERS``): the
    default solver's tables (``newton``), ``solver`` (a registry key), then the other
    solvers' tables (``servo_constraints``, ``bounded``), in the registry's order: the
    order of the keys in a written scenario file and in the messages."""
    default = next(iter(STEP_SOLVERS.values()))
    fields: dict[str, Any] = {}
    for table, (cls, spec) in solver_tables().items():
        if cls is not default and "solver" not in fields:
            fields["solver"] = (Literal[tuple(STEP_SOLVERS)], default.name)
        fields[table] = (spec.annotation, Field(default_factory=spec.default))
    fields.setdefault("solver", (Literal[tuple(STEP_SOLVERS)], default.name))
    return fields


ScenarioSpec = create_model(
    "ScenarioSpec",
    __base__=StrictSpec,
    __module__=__name__,
    __doc__="""A whole scenario file (validated; cross-checks against the model happen in
    :func:`~servoctc.scenario.files.build_scenario`). Built from the registry of step
    solvers: between ``phases`` and ``plant`` come the step solver's keys, ``solver`` and
    the tables the solvers of ``servoctc.solvers.STEP_SOLVERS`` define (``[newton]``,
    ``[servo_constraints]``, ``[bounded]``).""",
    name=(str, "scenario"),
    model=(ModelSpec, ...),
    gains=(GainsSpec, ...),
    trajectory=(dict[str, float | dict[str, Any]], ...),
    initial_state=(InitialStateSpec, ...),
    h=(Positive, ...),
    t_final=(Positive, ...),
    phases=(list[float], Field(default_factory=lambda: [0.0])),
    **_solver_fields(),
    plant=(PlantTableSpec, Field(default_factory=PlantTableSpec)),
    inversion=(InversionSpec | None, None),
    input_limits=(InputLimitsSpec | None, None),
    plot_hints=(PlotHintsSpec, Field(default_factory=PlotHintsSpec)),
    sensor=(SensorSpec | None, None),
    actuator_dynamics=(ActuatorDynamicsSpec | None, None),
    disturbances=(DisturbancesSpec | None, None),
)


# -- profile tables ------------------------------------------------------------------------
class ProfileSpecBase(StrictSpec):
    """Base of the profile tables (strict, unknown keys rejected)."""


class ConstantSpec(ProfileSpecBase):
    """``{ kind = "constant", value = v }`` (or just the number ``v``)."""

    kind: Literal["constant"]
    value: float


class StepSpec(ProfileSpecBase):
    """The fields of the steps ``start + rise * w(t1, t2)``: ``start`` before ``t1``,
    ``start + rise`` from ``t2`` on. Give ``rise`` or ``end`` (then ``rise = end -
    start``, rounded in floating point)."""

    kind: str  # each kind narrows it to its Literal (declared first: messages list it first)
    t1: float
    t2: float
    start: float = 0.0
    rise: float | None = None
    end: float | None = None

    @model_validator(mode="after")
    def _check_step(self) -> StepSpec:
        if (self.rise is None) == (self.end is None):
            raise ValueError("expected exactly one of 'rise' and 'end'")
        if self.t2 <= self.t1:
            raise ValueError(f"expected t2 > t1, got t1={self.t1!r}, t2={self.t2!r}")
        return self

    @property
    def step_rise(self) -> float:
        """``rise``, or ``end - start`` when ``end`` is given."""
        return self.rise if self.rise is not None else float(self.end) - self.start


class RampSpec(StepSpec):
    """``start + rise * w(t1, t2)`` with the paper's ramp ``w`` (Fig. 2): a straight line
    from ``start`` at ``t1`` to ``start + rise`` at ``t2``."""

    kind: Literal["ramp"]


class QuinticSpec(StepSpec):
    """``start + rise * quintic(t1, t2)``: the minimum-jerk step (C2,
    :func:`~servoctc.trajectories.quintic`)."""

    kind: Literal["quintic"]


class BlendedRampSpec(StepSpec):
    """``start + rise * blended_ramp(t1, t2, blend)``: the ramp with its corners blended
    over ``blend`` s (C2, :func:`~servoctc.trajectories.blended_ramp`),
    ``0 < blend <= t2 - t1``."""

    kind: Literal["blended_ramp"]
    blend: Positive

    @model_validator(mode="after")
    def _check_blend(self) -> BlendedRampSpec:
        if self.blend > self.t2 - self.t1:
            raise ValueError(
                f"expected 0 < blend <= t2 - t1 = {self.t2 - self.t1:g}, got blend={self.blend!r}"
            )
        return self


class SmoothstepSpec(StepSpec):
    """``start + rise * smoothstep(t1, t2, order)``: the polynomial step whose first
    ``order`` derivatives vanish at both ends (C^order, degree ``2 order + 1``,
    :func:`~servoctc.trajectories.smoothstep`); ``order = 4`` for the crane."""

    kind: Literal["smoothstep"]
    order: Annotated[int, Field(ge=1, le=SMOOTHSTEP_MAX_ORDER)]


class SumSpec(ProfileSpecBase):
    """``{ kind = "sum", terms = [profile, ...] }``: the sum of profiles."""

    kind: Literal["sum"]
    terms: list[float | dict[str, Any]] = Field(min_length=1)
