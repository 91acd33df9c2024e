r"""Scenario files: a closed-loop run described in TOML, validated at the boundary.

A scenario file holds everything :class:`~servoctc.scenario.Scenario` needs::

    name = "paper"
    h = 0.01                      # control and plant step, s
    t_final = 6.0                 # s, a whole number of steps
    phases = [0.0, 2.0, 4.0]      # boundaries of the summary's phases, s

    [model]
    name = "acroboter_planar"     # a built-in model: acroboter_planar, crane,
                                  # two_link_arm, cart_pole; or instead
    # file = "robot.toml"         # a model file (docs/models.md), relative to this file
    [model.parameters]            # overrides of the model's physical parameters (SI);
    m_su = 9.3                    # for a model file: entries of its [parameters]

    [gains]                       # K_P, K_D: a number, a diagonal (list or
    KP = { x1 = 150.0, ... }      # {coordinate = value}), a matrix (list of rows),
    KD = [1000.0, 0.5, ...]       # or file = "gains.toml" holding KP and KD

    [trajectory]                  # one profile p_k(t) per model output
    dz_SU = 0.0                                        # a number: constant
    x_CU = { kind = "ramp", t1 = 3.0, t2 = 4.0, start = 0.0, rise = 0.4 }
    # kinds: constant, ramp, quintic, blended_ramp, smoothstep, sum

    [initial_state]               # q0 (required), qdot0, qd0, yd0: lists or tables
    q0 = { x1 = 0.0, ... }

    [newton]                      # tol, max_iter, jacobian, fd_step, linear_solver, min_iter
    [plant]                       # kind = "baumgarte" | "mujoco", substeps,
                                  # unilateral_cables (mujoco), baumgarte = { alpha, beta }
    [inversion]                   # method = "forward" (default) | "stable" | "optimal";
                                  # the LQR weights tracking_q_weight, tracking_v_weight,
                                  # tracking_r (TrackingOptions); method = "optimal"
                                  # only: output_weight, input_weight (InversionOptions)
    [input_limits]                # min_tension, max_abs/lower/upper = { input = N },
                                  # on_violation = "record" | "raise" (InputLimits)
    [plot_hints]                  # trace_point, phase_times, ceiling_z, motion_figure
    [sensor]                      # the real loop (servoctc.control.realism): delay_steps,
                                  # noise_std, velocity_noise_std, quantum, velocity, seed
    [actuator_dynamics]           # time_constant, rate_limit, lower, upper, dead_time_steps
    [[disturbances.forces]]       # point, force, kind = step|pulse|sinusoid|random, start
    [[disturbances.payload]]      # body, mass, time

Unknown keys are errors; so are wrong types, wrong vector lengths, non-finite
numbers and physically meaningless values. All problems of a file are reported
together, one line each, naming the key path, the value and what is expected
(:class:`ScenarioFileError`, a :class:`~servoctc._core.errors.ConfigError` whose
``errors`` list holds the lines).

Overrides ``"key.path=value"`` (the CLI's ``--set``) change any field before
validation (:mod:`servoctc.scenario.overrides`).

The scenario layer is split by concern; this module loads, builds and writes
scenarios, and re-exports the names of the others:

* :mod:`servoctc.scenario.spec` -- the pydantic schemas (:class:`ScenarioSpec`, ...);
* :mod:`servoctc.scenario.errors` -- :class:`ScenarioFileError` and the error lines;
* :mod:`servoctc.scenario.overrides` -- ``--set key.path=value`` overrides
  (:func:`apply_overrides`, :func:`parse_override`, :func:`parse_path`, ...);
* :mod:`servoctc.scenario.registry` -- the seams where other models and profiles plug
  in: :func:`build_model` (the model of a ``[model]`` section: :data:`BUILTIN_MODELS`
  or a model file) and :func:`build_profile` (registry :data:`PROFILE_KINDS`; add a
  kind with :func:`register_profile`);
* :mod:`servoctc.scenario.gains_file` -- gains files;
* :mod:`servoctc.scenario.library` -- the built-in scenario files (``paper.toml``, ...),
  the one definition of each built-in scenario.

:func:`build_scenario` gives the :class:`Scenario` of a validated spec.
"""

from __future__ import annotations

import tomllib
import weakref
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from .._core import tomlsafe as _toml
from .._core.errors import ConfigError, ModelError
from ..backends.base import step_layout
from ..control.controller import describe_gains, gain_matrix
from ..control.options import Baumgarte, TrackingOptions
from ..control.realism import (
    ActuatorOptions,
    DisturbanceOptions,
    ExternalForce,
    PayloadStep,
    SensorOptions,
    problems,
)
from ..model.model import Model
from ..model.structure import redundant_problem
from ..simulation.limits import InputLimits
from ..solvers import TableContext
from ..solvers.registry import solver_tables, step_solver
from ..trajectories import Reference
from .errors import ErrorCollector, Loc, ScenarioFileError, loc_text
from .gains_file import read_gains
from .library import builtin_scenario_path
from .overrides import apply_overrides, get_path, parse_override, parse_path, set_path
from .registry import (
    BUILTIN_MODELS,
    PROFILE_KINDS,
    AcroboterParametersSpec,
    BuiltinModel,
    ProfileKind,
    build_model,
    build_profile,
    file_builtin_models,
    model_names,
    register_profile,
    validate_profile,
)
from .scenario import Scenario
from .spec import (
    BaumgarteSpec,
    BlendedRampSpec,
    ConstantSpec,
    Gain,
    GainsSpec,
    InitialStateSpec,
    InputLimitsSpec,
    InversionSpec,
    ModelSpec,
    NewtonSpec,
    NonNegative,
    PlantTableSpec,
    PlotHintsSpec,
    Positive,
    ProfileSpecBase,
    QuinticSpec,
    RampSpec,
    ScenarioSpec,
    SmoothstepSpec,
    StepSpec,
    SumSpec,
    Vector,
)

__all__ = [
    "BUILTIN_MODELS",
    "PROFILE_KINDS",
    "AcroboterParametersSpec",
    "BaumgarteSpec",
    "BlendedRampSpec",
    "BuiltinModel",
    "ConstantSpec",
    "Gain",
    "GainsSpec",
    "InitialStateSpec",
    "InputLimitsSpec",
    "LoadedSpec",
    "Loc",
    "ModelSpec",
    "NewtonSpec",
    "NonNegative",
    "PlantTableSpec",
    "PlotHintsSpec",
    "Positive",
    "ProfileKind",
    "ProfileSpecBase",
    "QuinticSpec",
    "RampSpec",
    "ScenarioFileError",
    "ScenarioSpec",
    "SmoothstepSpec",
    "StepSpec",
    "SumSpec",
    "Vector",
    "apply_overrides",
    "build_model",
    "build_profile",
    "build_scenario",
    "builtin_scenario",
    "builtin_spec",
    "check_phases",
    "file_builtin_models",
    "get_path",
    "h_mismatch",
    "load_scenario",
    "load_spec",
    "loc_text",
    "model_names",
    "paper_spec",
    "parse_override",
    "parse_path",
    "read_toml",
    "register_profile",
    "resolve_gains",
    "scenario_to_toml",
    "set_path",
    "source_of",
    "spec_to_dict",
    "validate_spec",
]

#: what the layers below raise for a value they reject (ModelError before ConfigError
#: existed): build_scenario reports either as a line of the file
_INVALID = (ConfigError, ModelError)


# -- loading ----------------------------------------------------------------------------------
def read_toml(path: str | Path, what: str = "scenario") -> dict[str, Any]:
    """A TOML file as a dict; syntax errors as one-line :class:`ScenarioFileError`."""
    path = Path(path)
    if path.is_dir():
        raise ScenarioFileError([f"{path}: is a folder; expected a {what} file (TOML)"])
    if not path.is_file():
        raise ScenarioFileError([f"{path}: no such {what} file"])
    try:
        return _toml.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioFileError([f"{path}: not valid TOML: {exc}"]) from None
    except UnicodeDecodeError:
        raise ScenarioFileError([f"{path}: not a text (UTF-8) file"]) from None


def builtin_spec(name: str) -> dict[str, Any]:
    """The built-in scenario ``name`` (:mod:`servoctc.scenario.library`) as a raw scenario
    dict, a fresh one each call."""
    return read_toml(builtin_scenario_path(name))


def paper_spec() -> dict[str, Any]:
    """The paper's scenario (Sec. 4, Fig. 3) as a raw scenario dict: the built-in scenario
    file ``paper.toml``, which ``scenarios/paper.toml`` links to and
    :func:`~servoctc.cases.acroboter_planar.paper_scenario` reads."""
    return builtin_spec("paper")


def validate_spec(raw: Mapping[str, Any], source: str = "scenario") -> ScenarioSpec:
    """Validate a raw scenario dict; all problems at once as :class:`ScenarioFileError`."""
    errs = ErrorCollector(source)
    try:
        spec = ScenarioSpec.model_validate(dict(raw))
    except ValidationError as exc:
        errs.pydantic(exc, (), ScenarioSpec)
        errs.raise_if_any()
    for out, prof in spec.trajectory.items():
        validate_profile(prof, ("trajectory", out), errs)
    errs.raise_if_any()
    return spec


@dataclass(frozen=True)
class LoadedSpec:
    """A validated scenario spec with where it came from (for relative paths)."""

    spec: ScenarioSpec
    base_dir: Path | None
    source: str


def load_spec(
    path: str | Path | None, overrides: Iterable[str | tuple[Loc | str, Any]] = ()
) -> LoadedSpec:
    """Read, override and validate a scenario file (``None``: the paper scenario)."""
    if path is None:
        raw, base_dir, source = paper_spec(), None, "paper scenario"
    else:
        path = Path(path)
        raw, base_dir, source = read_toml(path), path.parent, str(path)
    spec = validate_spec(apply_overrides(raw, overrides), source)
    own = raw.get("t_final")
    own = own if isinstance(own, int | float) and not isinstance(own, bool) else spec.t_final
    check_phases(spec.phases, max(float(own), spec.t_final), source)
    if spec.phases and spec.phases[-1] > spec.t_final:  # a shorter t_final: the phases cut
        kept = [b for b in spec.phases if b <= spec.t_final] or [0.0]
        spec = spec.model_copy(update={"phases": kept})
    return LoadedSpec(spec, base_dir, source)


def check_phases(phases: Iterable[Any], t_final: float, source: str) -> None:
    """Refuse phase boundaries beyond ``t_final`` (s), the scenario file's own end (a
    shorter ``--t-final`` on the command line cuts the phases instead: the caller passes
    the longer of the two)."""
    phases = list(phases)
    numbers = [b for b in phases if isinstance(b, int | float) and not isinstance(b, bool)]
    if any(b > t_final * (1 + 1e-12) for b in numbers):
        errs = ErrorCollector(source)
        errs.add(
            ("phases",),
            f"expected boundaries <= t_final = {t_final:g} s (the run ends there; a shorter "
            "--t-final on the command line cuts the phases)",
            phases,
        )
        errs.raise_if_any()


def h_mismatch(designed: float | None, h: float, where: str, *, override: str, allow: bool) -> None:
    """Refuse gains designed for another step ``h`` (a gains file records its ``h``):
    the sampled loop's stability depends on ``h``, so such gains are no evidence."""
    if allow or designed is None or abs(designed - h) <= 1e-9 * h:
        return
    raise ScenarioFileError(
        [
            f"{where}; its gains were designed for h = {designed:g} s, the scenario's "
            f"step is h = {h:g} s (design them again with 'servoctc tune', or accept them "
            f"with {override})"
        ]
    )


def resolve_gains(
    loaded: LoadedSpec, coordinates: tuple[str, ...] | None = None
) -> tuple[Any, Any]:
    """``(KP, KD)`` as given in the file or read from the gains file.

    A gains file is either a table of ``KP`` and ``KD`` in any of the scenario's forms,
    or a file written by ``servoctc tune`` (a ``[gains]`` table with ``coordinates``, the
    matrices and ``[provenance]``; :func:`servoctc.scenario.gains_file.read_gains`), whose
    matrices are reordered to ``coordinates``."""
    g = loaded.spec.gains
    if g.file is None:
        return g.KP, g.KD
    path = Path(g.file) if loaded.base_dir is None else loaded.base_dir / g.file
    where = f"{loaded.source}: gains.file = {g.file!r} is invalid"
    if not path.is_file():
        why = "is a folder" if path.is_dir() else "does not exist"
        raise ScenarioFileError([f"{where}; expected a TOML file with KP and KD ({path} {why})"])
    raw = read_toml(path, "gains")
    if "gains" in raw:  # a tuned gains file (servoctc tune)
        gs = read_gains(path)
        h_mismatch(gs.h, loaded.spec.h, where, override="gains.any_h = true", allow=g.any_h)
        if coordinates is None:
            return gs.KP, gs.KD
        if set(gs.coordinates) != set(coordinates):
            raise ScenarioFileError(
                [
                    f"{where}; its gains are for coordinates {list(gs.coordinates)}, the "
                    f"model has {list(coordinates)}"
                ]
            )
        idx = [gs.coordinates.index(c) for c in coordinates]
        return gs.KP[np.ix_(idx, idx)], gs.KD[np.ix_(idx, idx)]
    errs = ErrorCollector(str(path))
    try:
        gf = GainsSpec.model_validate(raw)
    except ValidationError as exc:
        errs.pydantic(exc, (), GainsSpec)
        errs.raise_if_any()
    if gf.file is not None:
        errs.add(("file",), "expected KP and KD; a gains file cannot name another", gf.file)
        errs.raise_if_any()
    return gf.KP, gf.KD


# -- building ---------------------------------------------------------------------------------
def _vector(value: Any, names: tuple[str, ...], loc: Loc, errs: ErrorCollector) -> Any:
    if isinstance(value, dict):
        unknown = [k for k in value if k not in names]
        missing = [k for k in names if k not in value]
        if unknown or missing:
            parts = [f"unknown {unknown}"] if unknown else []
            parts += [f"missing {missing}"] if missing else []
            errs.add(
                loc, f"expected one entry per coordinate {list(names)} ({'; '.join(parts)})", value
            )
            return None
        return [float(value[k]) for k in names]
    if len(value) != len(names):
        errs.add(
            loc,
            f"expected {len(names)} numbers (one per coordinate {list(names)}), got {len(value)}",
            value,
        )
        return None
    return value


def _gain(value: Any, names: tuple[str, ...], loc: Loc, errs: ErrorCollector) -> Any:
    n = len(names)
    if isinstance(value, dict):
        value = _vector(value, names, loc, errs)
        if value is None:
            return None
    try:
        return gain_matrix(value, n, loc_text(loc))
    except _INVALID:
        shape = (
            np.shape(value)
            if not isinstance(value, list) or not value
            else ((len(value), *(len(r) for r in value[:1] if isinstance(r, list))))
        )
        errs.add(
            loc,
            f"expected a number, {n} numbers (diagonal), a {{coordinate = value}} table or "
            f"a {n}x{n} matrix; got shape {tuple(shape)}",
            value,
        )
        return None


def _limits(spec: InputLimitsSpec | None, model: Model, errs: ErrorCollector) -> Any:
    """The :class:`~servoctc.simulation.limits.InputLimits` of ``[input_limits]``, its input
    names checked against the model (errors name the key)."""
    if spec is None:
        return None
    for key in ("max_abs", "lower", "upper"):
        for name in getattr(spec, key):
            if name not in model.input_names:
                errs.add(
                    ("input_limits", key, name),
                    f"unknown input; the model's inputs are {list(model.input_names)}",
                )
    try:
        return InputLimits(**spec.model_dump())
    except _INVALID as exc:
        errs.add(("input_limits",), str(exc))
        return None


def _real_loop(spec: ScenarioSpec, model: Model, errs: ErrorCollector) -> dict[str, Any]:
    """The options of ``[sensor]``, ``[actuator_dynamics]`` and ``[disturbances]``
    (:mod:`servoctc.control.realism`), checked against the model (errors name the key)."""
    out: dict[str, Any] = {}
    builders = {
        "sensor": lambda t: SensorOptions(**t.model_dump()),
        "actuator_dynamics": lambda t: ActuatorOptions(**t.model_dump()),
        "disturbances": lambda t: DisturbanceOptions(
            forces=tuple(ExternalForce(**f.model_dump()) for f in t.forces),
            payload=tuple(PayloadStep(**p.model_dump()) for p in t.payload),
        ),
    }
    for key, build in builders.items():
        table = getattr(spec, key)
        if table is None:
            continue
        try:
            out[key] = build(table)
        except _INVALID as exc:
            errs.add((key,), str(exc))
    for loc, msg in problems(model, *(out.get(k) for k in builders)):
        errs.add(loc, msg)
    return out


def _step_solver(
    spec: ScenarioSpec, model: Model, limits: Any, errs: ErrorCollector, source: str
) -> Any:
    """The step solver of ``solver = "..."``, built by its class in
    ``servoctc.solvers.STEP_SOLVERS`` from the file's tables
    (:meth:`~servoctc.solvers.StepSolver.from_tables`); a table that only another solver
    reads is an error (``[servo_constraints]`` without ``solver = "bounded"``)."""
    chosen = step_solver(spec.solver)
    tables = {table: getattr(spec, table) for table in solver_tables()}
    for table, (cls, ft) in solver_tables().items():
        if cls is not chosen and ft.needs_solver and tables[table] != ft.default():
            errs.add((table,), f'{ft.needs_solver} need {cls.label}; add solver = "{cls.name}"')
    errs.raise_if_any()
    bounds = limits.bounds(model) if limits is not None and chosen.supports_bounds else None
    context = TableContext(step_layout(model), spec.h, bounds, errs.add)
    try:
        solver = chosen.from_tables(tables, context)
    except _INVALID as exc:
        raise ScenarioFileError([f"{source}: {exc}"]) from None
    errs.raise_if_any()
    redundant = tuple(getattr(solver, "redundant", ()) or ())
    if model.redundant and chosen.supports_redundant and redundant:
        why = redundant_problem(model, redundant)  # what the controller would refuse
        if why:
            errs.add((chosen.options_table, "redundant"), f"it {why}", list(redundant))
            errs.raise_if_any()
    return solver


def _profiles(spec: ScenarioSpec, outputs: tuple[str, ...], errs: ErrorCollector) -> dict:
    """One profile per model output (unknown and missing outputs are errors)."""
    missing = [o for o in outputs if o not in spec.trajectory]
    for o in spec.trajectory:
        if o not in outputs:
            errs.add(("trajectory", o), f"unknown output; the model's outputs are {list(outputs)}")
    if missing:
        errs.add(
            ("trajectory",), f"no profile for output(s) {missing}; one per output {list(outputs)}"
        )
    profiles = {}
    for o in outputs:
        if o in spec.trajectory:
            try:
                profiles[o] = build_profile(spec.trajectory[o])
            except _INVALID as exc:
                errs.add(("trajectory", o), str(exc).removeprefix("profile: "))
    return profiles


def _gains(loaded: LoadedSpec, coords: tuple[str, ...], errs: ErrorCollector) -> tuple[Any, Any]:
    """``(KP, KD)`` as matrices (None after recording errors)."""
    try:
        KP, KD = resolve_gains(loaded, coords)
    except ScenarioFileError as exc:
        errs.lines += exc.errors
        return None, None
    return _gain(KP, coords, ("gains", "KP"), errs), _gain(KD, coords, ("gains", "KD"), errs)


def _initial_state(
    st: InitialStateSpec, coords: tuple[str, ...], errs: ErrorCollector
) -> dict[str, Any]:
    return {
        key: None if val is None else _vector(val, coords, ("initial_state", key), errs)
        for key, val in ((k, getattr(st, k)) for k in ("q0", "qdot0", "qd0", "yd0"))
    }


def _tracking(spec: InversionSpec | None) -> TrackingOptions:
    """The stable method's LQR weights of ``[inversion]`` (its ``tracking_*`` keys)."""
    return TrackingOptions(**({} if spec is None else spec.tracking()))


_SOURCES: weakref.WeakKeyDictionary[Scenario, LoadedSpec] = weakref.WeakKeyDictionary()


def build_scenario(loaded: LoadedSpec, *, cache: bool = True) -> Scenario:
    """The :class:`Scenario` of a validated spec: checks the spec against the model
    (coordinates, outputs, vector lengths, gain shapes) and reports every problem.
    ``cache=False``: on a new model (see :func:`build_model`)."""
    spec, source = loaded.spec, loaded.source
    model, parameters = build_model(spec.model, loaded.base_dir, source=source, cache=cache)
    errs = ErrorCollector(source)
    coords = model.coordinates
    profiles = _profiles(spec, model.output_names, errs)
    KP, KD = _gains(loaded, coords, errs)
    state = _initial_state(spec.initial_state, coords, errs)
    if spec.phases != sorted(set(spec.phases)) or not spec.phases:
        errs.add(("phases",), "expected increasing phase boundaries, s", spec.phases)
    trace = spec.plot_hints.trace_point
    if trace is not None and trace not in model.point_names:
        errs.add(
            ("plot_hints", "trace_point"),
            f"expected a point of model {model.name!r} ({', '.join(model.point_names)})",
            trace,
        )
    mjcf = spec.plant.mjcf
    if mjcf is not None:
        if spec.plant.kind != "mujoco":
            errs.add(("plant", "mjcf"), 'expected it only with kind = "mujoco"', mjcf)
        mjcf = str(Path(mjcf) if loaded.base_dir is None else (loaded.base_dir / mjcf).resolve())
        if not Path(mjcf).is_file():
            errs.add(
                ("plant", "mjcf"),
                f"expected a MuJoCo model file; {mjcf!r} is none",
                spec.plant.mjcf,
            )
    inv = spec.inversion
    for key, val in ({} if inv is None else inv.optimal_weights()).items():
        if inv.method != "optimal":
            errs.add(
                ("inversion", key),
                f'expected it only with method = "optimal" (the {inv.method} method has no '
                "cost to weight)",
                val,
            )
    errs.raise_if_any()
    limits = _limits(spec.input_limits, model, errs)
    real = _real_loop(spec, model, errs)
    errs.raise_if_any()
    solver = _step_solver(spec, model, limits, errs, source)
    try:
        scenario = Scenario(
            name=spec.name,
            model=model,
            reference=Reference(profiles),
            KP=KP,
            KD=KD,
            h=spec.h,
            t_final=spec.t_final,
            q0=state["q0"],
            qd0=state["qd0"],
            qdot0=state["qdot0"],
            yd0=state["yd0"],
            baumgarte=Baumgarte(**spec.plant.baumgarte.model_dump()),
            substeps=spec.plant.substeps,
            plant_kind=spec.plant.kind,
            unilateral_cables=spec.plant.unilateral_cables,
            mjcf=mjcf,
            phases=tuple(spec.phases),
            parameters=parameters,
            plot_hints=spec.plot_hints.model_dump(exclude_none=True),
            limits=limits,
            solver=solver,
            inversion="forward" if spec.inversion is None else spec.inversion.method,
            tracking=_tracking(spec.inversion),
            optimal_weights={} if spec.inversion is None else spec.inversion.optimal_weights(),
            sensor=real.get("sensor"),
            actuator_dynamics=real.get("actuator_dynamics"),
            disturbances=real.get("disturbances"),
        )
        # the same check simulate() makes, reported now and naming the file's key
        model.check_state(scenario.q0, scenario.qdot0, tol=1e-8, label="initial_state q0")
        model.check_pose(scenario.qd0, label="initial_state qd0")  # its task: the controller's
    except _INVALID as exc:
        raise ScenarioFileError([f"{source}: {exc}"]) from None
    _SOURCES[scenario] = LoadedSpec(_resolved(loaded, parameters, KP, KD), loaded.base_dir, source)
    return scenario


def _resolved(loaded: LoadedSpec, parameters: dict, KP: np.ndarray, KD: np.ndarray) -> ScenarioSpec:
    """The spec with the gains file read in and the model parameters filled in."""
    spec = loaded.spec
    model = spec.model.model_copy(update={"parameters": dict(parameters)})
    if model.file is not None and loaded.base_dir is not None:
        model = model.model_copy(update={"file": str((loaded.base_dir / model.file).resolve())})
    gains = spec.gains
    if gains.file is not None:
        d = describe_gains(KP, KD, tuple(f"c{k}" for k in range(KP.shape[0])))
        gains = GainsSpec(KP=d["KP"], KD=d["KD"])
    return spec.model_copy(update={"model": model, "gains": gains})


def load_scenario(
    path: str | Path | None, overrides: Iterable[str | tuple[Loc | str, Any]] = ()
) -> Scenario:
    """The :class:`Scenario` of a scenario file (``None``: the built-in paper scenario),
    with ``--set``-style overrides. Raises :class:`ScenarioFileError` listing every
    problem."""
    return build_scenario(load_spec(path, overrides))


def builtin_scenario(
    name: str, /, *, parameters: Mapping[str, Any] | None = None, **changes: Any
) -> Scenario:
    """The built-in scenario ``name`` (its file in :mod:`servoctc.scenario.library`) on a
    new model, with ``parameters`` overriding some of the model's physical parameters and
    ``changes`` replacing fields of the :class:`Scenario` (``None`` values are ignored):
    what the Python builders of :mod:`servoctc.cases` return.

    Without changes the scenario is the file's (:func:`scenario_to_toml` writes it); with
    them it is a scenario built in code (validated like one, states not checked against
    the model until it runs)."""
    scenario = build_scenario(load_spec(builtin_scenario_path(name)), cache=False)
    changes = {k: v for k, v in changes.items() if v is not None}
    if parameters is not None:
        spec = _SOURCES[scenario].spec.model
        merged = spec.model_copy(update={"parameters": {**spec.parameters, **parameters}})
        changes["model"], changes["parameters"] = build_model(
            merged, source=f"{name} scenario", cache=False
        )
    return scenario.replace(**changes) if changes else scenario


def source_of(scenario: Scenario) -> ScenarioSpec | None:
    """The resolved spec a scenario was built from by :func:`build_scenario` (None for
    a scenario built in code, or one changed by ``replace``)."""
    loaded = _SOURCES.get(scenario)
    return None if loaded is None else loaded.spec


# -- writing ----------------------------------------------------------------------------------
def spec_to_dict(spec: ScenarioSpec) -> dict[str, Any]:
    """The spec as plain data (TOML-ready: no None values)."""
    d = spec.model_dump(mode="json", exclude_none=True)
    d["trajectory"] = {
        k: v["value"] if v.get("kind") == "constant" and len(v) == 2 else v
        for k, v in (
            (o, validate_profile(p, (), ErrorCollector("")) or p)
            for o, p in spec.trajectory.items()
        )
    }
    return d


def scenario_to_toml(scenario: Scenario | ScenarioSpec) -> str:
    """The fully resolved scenario as TOML text that :func:`load_scenario` reads back
    into the same scenario. Raises ConfigError for a scenario not built from a spec."""
    import tomli_w

    spec = scenario if isinstance(scenario, ScenarioSpec) else source_of(scenario)
    if spec is None:
        raise ConfigError(
            "scenario_to_toml: this scenario was not built from a scenario file; build it "
            "with servoctc.scenario.files.load_scenario"
        )
    head = "# fully resolved servoctc scenario: servoctc run THIS_FILE reproduces the run\n"
    return head + tomli_w.dumps(spec_to_dict(spec))
