"""The chunked fast path of a sweep: a chunk's cases as arrays, one batch call of the
compiled loop, the metrics vectorised over the chunk.

The per-case path (:func:`servoctc.sweep.runner.run_chunk` without this module) builds
every case's :class:`~servoctc.Scenario` from its scenario dict (a copy of the base
with the case's values set, validated, built), runs the chunk through
:func:`servoctc.simulate_batch` (one :class:`~servoctc.SimulationResult` per case) and
computes each case's metrics row from its result. Where the varied values are numbers
the batch call takes as arrays, this module skips all of that:

* the **template** -- the base scenario with the varied keys at their base values
  (``servoctc.sweep.spec.probe_scenario``), its controller and plant -- is built
  once per process and sweep;
* a case is the template's arrays with its values written in::

      gains.KP.<c>, gains.KD.<c>          ->  KP[c, c], KD[c, c]   (a {coordinate = value} table)
      initial_state.<v>.<c>               ->  v[c], v in q0, qdot0, qd0, yd0 (a table)
      model.parameters.<p>                ->  M, M^-1, Q_g of the model with p (a mass or
                                              moment of inertia of a built-in model:
                                              registry.inertia_variant, Model.with_inertia
                                              on the template's model)
      sensor.<key>[.<c>],                 ->  the case's real loop (RealLoopSpec: the noise
      actuator_dynamics.<key>[.<input>]       seed, the delay, the lags, ...), in the C
                                              real loop (sv_simulate_real_batch)

* the chunk's cases run in one call of the compiled loop
  (:func:`servoctc.scenario.batch.run_arrays`), the desired starts solved once for
  cases that share them (:meth:`ServoConstraintCTC.initial_states`);
* the servo errors and constraint errors are evaluated on all rows of the chunk in one
  mapped call, the metrics by :func:`servoctc.simulation.metrics.chunk_metrics`.

The rows are the per-case path's bit for bit (the same arrays go into the same C loop;
the metrics are maxima, minima and integer sums); wall and CPU times differ as they
do between any two runs. A case the fast path cannot complete -- values that make no
valid scenario, a state off the constraints, a numerical failure, a non-finite result,
a case whose trajectory is kept -- is handed back and runs on the per-case path, so
its row (error type, message, time of failure) is exactly the per-case path's.

A sweep the fast path cannot express at all (another varied key, a MuJoCo plant, the
VM backend, input limits, the bounded solver) runs on the per-case path; :func:`plan`
says why, and the sweep's report records which path ran.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._core.errors import ConfigError, ModelError
from .._core.fastcall import mapped
from .._core.status import Status
from ..control.realism import real_loop_values
from ..scenario.batch import run_arrays
from ..scenario.overrides import get_path, parse_path
from ..scenario.registry import BUILTIN_MODELS, inertia_variant, inertial_fields
from ..scenario.scenario import Scenario
from ..scenario.spec import ModelSpec
from ..simulation.metrics import chunk_metrics, metric_columns
from ..simulation.simulate import steps
from .metrics import ROW_COLUMNS, scalar
from .spec import Sweep, probe_scenario

__all__ = ["FastPlan", "Slot", "plan", "run_fast"]

#: the vectors of ``[initial_state]`` a case may set entries of
STATE_VECTORS = ("q0", "qdot0", "qd0", "yd0")
#: the key paths the fast path takes, for messages
FAST_KEYS = (
    "gains.KP.<coordinate>, gains.KD.<coordinate>, initial_state.<q0|qdot0|qd0|yd0>."
    "<coordinate>, model.parameters.<inertial parameter of a built-in model>, "
    "sensor.<key>[.<coordinate>], actuator_dynamics.<key>[.<input>]"
)
#: the keys of the real loop's tables a case may set (a number, or an entry of a table
#: per coordinate or input); the integers among them
REAL_KEYS = {
    "sensor": (
        "delay_steps",
        "seed",
        "noise_std",
        "velocity_noise_std",
        "quantum",
        "filter_time_constant",
    ),
    "actuator_dynamics": ("time_constant", "rate_limit", "lower", "upper", "dead_time_steps"),
}
REAL_INTEGERS = ("delay_steps", "seed", "dead_time_steps")
REAL_TABLES = (
    "noise_std",
    "velocity_noise_std",
    "quantum",
    "time_constant",
    "rate_limit",
    "lower",
    "upper",
)


@dataclass(frozen=True)
class Slot:
    """Where a varied key goes: ``kind`` is ``"KP"``, ``"KD"``, a state vector or
    ``"param"``; ``index`` the coordinate's index (the parameter's name for
    ``"param"``)."""

    key: str
    kind: str
    index: int | str


@dataclass(eq=False)
class FastPlan:
    """What the fast path needs of a sweep, built once per process."""

    template: Scenario
    ctrl: Any
    plant: Any
    slots: tuple[Slot, ...]
    model_spec: ModelSpec | None  # the template's [model] when parameters vary
    N: int
    t: np.ndarray  # row times, N + 1
    P: np.ndarray  # reference samples p(i h), N + 2 rows
    ref_t: np.ndarray  # p(t), N + 1 rows (as the per-case result computes it)
    qd0_follows_q0: bool  # the base has no qd0: it defaults to q0
    columns: tuple[str, ...]

    @property
    def kinds(self) -> set[str]:
        return {s.kind for s in self.slots}


_PLANS: dict[str, FastPlan | str] = {}
_PLANS_MAX = 8


def plan(sweep: Sweep) -> FastPlan | str:
    """The fast path's plan of ``sweep``, or the reason (a sentence) it cannot run on it.
    Cached per process by the sweep's definition."""
    key = sweep.definition_hash()
    if key not in _PLANS:
        if len(_PLANS) >= _PLANS_MAX:
            _PLANS.pop(next(iter(_PLANS)))
        _PLANS[key] = _make_plan(sweep)
    return _PLANS[key]


def _slot(key: str, raw: dict[str, Any], coords: tuple[str, ...]) -> Slot | str:
    """The slot of a varied key, or why it has none."""
    try:
        loc = parse_path(key)
    except (ConfigError, ModelError):
        return f"parameter {key!r} is not a key path"
    if loc and loc[0] in REAL_KEYS:
        return _real_slot(key, loc)
    if len(loc) != 3 or not all(isinstance(p, str) for p in loc):
        return f"parameter {key!r} is not one of {FAST_KEYS}"
    section, what, name = loc
    if section in REAL_KEYS:
        return _real_slot(key, loc)
    if (section == "gains" and what in ("KP", "KD")) or section == "initial_state":
        if section == "initial_state" and what not in STATE_VECTORS:
            return f"parameter {key!r} is not one of {FAST_KEYS}"
        try:
            table = get_path(raw, (section, what))
        except (KeyError, IndexError, TypeError):
            table = None
        if not isinstance(table, dict) or name not in table or name not in coords:
            return (
                f"parameter {key!r}: the base scenario's {section}.{what} is not a "
                "{coordinate = value} table with that coordinate"
            )
        return Slot(key, what, coords.index(name))
    if section == "model" and what == "parameters":
        model = raw.get("model", {})
        entry = BUILTIN_MODELS.get(str(model.get("name")))
        if model.get("file") is not None or entry is None:
            return f"parameter {key!r}: the fast path varies parameters of a built-in model only"
        numeric = list(inertial_fields(str(model.get("name"))))
        if name not in numeric:
            return (
                f"parameter {key!r} is not a numeric inertial parameter of "
                f"{model.get('name')!r} ({', '.join(numeric)})"
            )
        return Slot(key, "param", name)
    return f"parameter {key!r} is not one of {FAST_KEYS}"


def _real_slot(key: str, loc: tuple) -> Slot | str:
    """The slot of a key of ``[sensor]`` or ``[actuator_dynamics]`` (kind ``"real"``,
    index ``(table, key, name or None)``)."""
    table, what = loc[0], loc[1] if len(loc) > 1 else None
    name = loc[2] if len(loc) == 3 else None
    if (
        what not in REAL_KEYS[table]
        or len(loc) > 3
        or (name is not None and (not isinstance(name, str) or what not in REAL_TABLES))
    ):
        return f"parameter {key!r} is not one of {FAST_KEYS}"
    return Slot(key, "real", (table, what, name))


def _make_plan(sweep: Sweep) -> FastPlan | str:
    sel = sweep.spec.store.trajectories
    if sel == "all":
        return "the sweep keeps every case's trajectory ([store] trajectories = 'all')"
    try:
        tpl = probe_scenario(sweep)
    except (ConfigError, ModelError) as exc:
        return f"the base scenario does not build ({type(exc).__name__})"
    if tpl.plant_kind != "baumgarte":
        return f"the plant is {tpl.plant_kind!r}; the compiled batch runs the Baumgarte plant"
    if tpl.limits is not None:
        return "the scenario has [input_limits]; their record is per case"
    if tpl.inversion != "forward":
        return f"the scenario's [inversion] method is {tpl.inversion!r}"
    if tpl.real_loop and getattr(tpl.controller().backend, "simulate_real_batch", None) is None:
        return "the real loop ([sensor], [actuator_dynamics], [disturbances]) has no batch call"
    if tpl.solver.supports_bounds:
        return (
            f"the scenario's solver is {tpl.solver.name!r}; its bounds and priorities are "
            "built per case"
        )
    coords = tpl.model.coordinates
    slots = []
    for key in sweep.parameters:
        s = _slot(key, sweep.base_raw, coords)
        if isinstance(s, str):
            return s
        slots.append(s)
    ctrl, plant = tpl.controller(), tpl.plant()
    if getattr(ctrl.backend, "simulate_batch", None) is None or plant.backend is not ctrl.backend:
        return f"the controller runs on the {ctrl.backend.name} backend, without a batch call"
    raw_model = sweep.base_raw.get("model", {})
    spec = None
    if any(s.kind == "param" for s in slots):
        spec = ModelSpec.model_validate(dict(raw_model))
    if tpl.model.rate_outputs:  # its servo errors are g(q) - p, of position-level outputs
        return f"the model has velocity-level outputs {list(tpl.model.rate_outputs)}"
    N = steps(tpl.t_final, tpl.h)
    t = np.arange(N + 1) * tpl.h
    P = tpl.reference(np.arange(N + 2) * tpl.h)
    if not np.all(np.isfinite(P)):
        return "the reference is not finite"
    state = sweep.base_raw.get("initial_state", {})
    return FastPlan(
        template=tpl,
        ctrl=ctrl,
        plant=plant,
        slots=tuple(slots),
        model_spec=spec,
        N=N,
        t=t,
        P=np.ascontiguousarray(P, dtype=float),
        ref_t=np.asarray(tpl.reference(t), dtype=float),
        qd0_follows_q0=state.get("qd0") is None,
        columns=tuple(metric_columns(tpl.model)),
    )


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    x = float(v)
    return x if math.isfinite(x) else None


@dataclass
class _Case:
    index: int
    values: dict[str, Any]
    model: Any
    KP: np.ndarray
    KD: np.ndarray
    vec: dict[str, np.ndarray]
    real: dict[str, Any] | None = None  # the case's sensor and actuator options


def _real_options(tpl: Scenario, real: dict[tuple, float]) -> dict[str, Any] | None:
    """The case's ``sensor`` and ``actuator_dynamics`` options: the template's with the
    case's values written in (None if they make invalid options)."""
    from ..control.realism import ActuatorOptions, SensorOptions

    out: dict[str, Any] = {"sensor": tpl.sensor, "actuator_dynamics": tpl.actuator_dynamics}
    for table, cls in (("sensor", SensorOptions), ("actuator_dynamics", ActuatorOptions)):
        changes: dict[str, Any] = {}
        base = out[table] if out[table] is not None else cls()
        for (tb, what, name), x in real.items():
            if tb != table:
                continue
            if what in REAL_INTEGERS:
                if not float(x).is_integer():
                    return None
                x = int(x)
            if name is None:
                changes[what] = x
            else:
                cur = changes.get(what, getattr(base, what))
                table_of = dict(cur) if isinstance(cur, Mapping) else {}
                if cur is not None and not isinstance(cur, Mapping):
                    return None  # a number for all, a case entry for one: per case
                table_of[name] = x
                changes[what] = table_of
        if changes:
            try:
                out[table] = dataclasses.replace(base, **changes)
            except (ConfigError, ModelError, TypeError):
                return None
    return out


def _build(sweep: Sweep, p: FastPlan, index: int) -> _Case | None:
    """Case ``index`` as arrays, or None if only the per-case path can say what it is
    (a value that is not a finite number, or one the model refuses)."""
    tpl = p.template
    values = sweep.case(index)
    KP, KD = tpl.KP, tpl.KD
    vec = {v: getattr(tpl, v) for v in STATE_VECTORS}
    params: dict[str, Any] = {}
    real: dict[tuple, float] = {}
    for s in p.slots:
        x = _number(values[s.key])
        if x is None:
            return None
        if s.kind == "real":
            real[s.index] = x  # type: ignore[index]
        elif s.kind == "param":
            params[str(s.index)] = values[s.key]
        elif s.kind in ("KP", "KD"):
            if s.kind == "KP":
                KP = KP.copy() if KP is tpl.KP else KP
                KP[s.index, s.index] = x
            else:
                KD = KD.copy() if KD is tpl.KD else KD
                KD[s.index, s.index] = x
        else:
            if vec[s.kind] is getattr(tpl, s.kind):
                vec[s.kind] = vec[s.kind].copy()
            vec[s.kind][s.index] = x
    if p.qd0_follows_q0:
        vec["qd0"] = vec["q0"]
    model = tpl.model
    if params:
        assert p.model_spec is not None
        spec = p.model_spec.model_copy(update={"parameters": {**p.model_spec.parameters, **params}})
        try:
            model = inertia_variant(
                spec, tpl.model, list(params), source=f"{sweep.source} case {index}"
            )
        except (ConfigError, ModelError):
            return None
    options = None
    if real or tpl.real_loop:
        options = _real_options(tpl, real)
        if options is None:
            return None
    return _Case(index, values, model, KP, KD, vec, options)


def run_fast(
    sweep: Sweep, p: FastPlan, indices: Sequence[int]
) -> tuple[list[dict[str, Any]], list[int]]:
    """The rows of the cases of ``indices`` the fast path completes, and the indices it
    hands back to the per-case path (in order)."""
    t0, c0 = time.perf_counter(), time.process_time()
    tpl, ctrl = p.template, p.ctrl
    sel = sweep.spec.store.trajectories
    kept = set(sel) if isinstance(sel, list) else set()
    cases: list[_Case] = []
    rest: list[int] = []
    for i in map(int, indices):
        c = None if i in kept else _build(sweep, p, i)
        if c is None:
            rest.append(i)
        else:
            cases.append(c)
    kinds = p.kinds
    # initial states: checked per case where they vary (the template's were checked)
    if kinds & {"q0", "qdot0"}:
        ok = []
        for c in cases:
            try:
                c.model.check_state(c.vec["q0"], c.vec["qdot0"], tol=1e-8, label="q0")
            except ModelError:
                rest.append(c.index)
                continue
            ok.append(c)
        cases = ok
    # desired starts: once for all cases where qd0 and yd0 are the template's
    P0 = p.P[0]
    if cases and not kinds & {"qd0", "yd0"} and not (p.qd0_follows_q0 and "q0" in kinds):
        try:
            starts = ctrl.initial_states(tpl.qd0, tpl.yd0, [c.model for c in cases], p0=P0)
        except ModelError:  # the base's desired start: every case says so on its own
            rest.extend(c.index for c in cases)
            cases, starts = [], []
        Z0 = [d.z for d in starts]
    else:
        ok, Z0 = [], []
        for c in cases:
            try:
                d = ctrl.initial_state(c.vec["qd0"], c.vec["yd0"], p0=P0, model=c.model)
            except ModelError:
                rest.append(c.index)
                continue
            ok.append(c)
            Z0.append(d.z)
        cases = ok
    rows: list[dict[str, Any]] = []
    rspecs = None
    if cases and cases[0].real is not None:  # the real loop of each case, as values
        keep, rspecs = [], []
        for j, c in enumerate(cases):
            assert c.real is not None
            r = real_loop_values(
                c.model,
                c.real["sensor"],
                c.real["actuator_dynamics"],
                tpl.disturbances,
                tpl.h,
                p.N,
            )
            if r is None:
                rest.append(c.index)
                continue
            keep.append(j)
            rspecs.append(r)
        cases, Z0 = [cases[j] for j in keep], [Z0[j] for j in keep]
    if cases:
        K, N = len(cases), p.N
        P = np.repeat(p.P[None], K, axis=0)
        arrays = run_arrays(
            ctrl,
            p.plant,
            [c.model for c in cases],
            [c.KP for c in cases],
            [c.KD for c in cases],
            P,
            Z0,
            [c.vec["q0"] for c in cases],
            [c.vec["qdot0"] for c in cases],
            N,
            rspecs=rspecs,
        )
        rows = _rows(sweep, p, cases, arrays, rest)
        wall = (time.perf_counter() - t0) / K
        cpu = (time.process_time() - c0) / K
        for r in rows:
            r["wall_time_s"], r["cpu_time_s"] = wall, cpu
    return rows, sorted(rest)


#: cases per mapped call of the derived columns (one mapped function, of a fixed size,
#: serves every chunk: building a map over a whole chunk's rows costs more than it saves)
MAP_BLOCK = 16


def _per_row(f: Any, Q: np.ndarray) -> np.ndarray:
    """``f`` (one input, one output) on every row of ``Q`` (cases x rows x n), as
    :func:`~servoctc._core.fastcall.mapped` evaluates it, in blocks of
    :data:`MAP_BLOCK` cases (the last block padded with NaN rows)."""
    K, R, n = Q.shape
    out = np.empty((K, R, f.numel_out(0)))
    pad = None
    for k0 in range(0, K, MAP_BLOCK):
        blk = Q[k0 : k0 + MAP_BLOCK]
        m = blk.shape[0]
        if m < MAP_BLOCK:
            pad = np.full((MAP_BLOCK, R, n), np.nan) if pad is None else pad
            pad[:m] = blk
            blk = pad
        out[k0 : k0 + m] = mapped(f, blk.reshape(MAP_BLOCK * R, n)).reshape(MAP_BLOCK, R, -1)[:m]
    return out


def _rows(
    sweep: Sweep,
    p: FastPlan,
    cases: list[_Case],
    arrays: dict[str, Any],
    rest: list[int],
) -> list[dict[str, Any]]:
    """The metrics rows of the finished, finite cases (the others go to ``rest``)."""
    md = p.template.model
    n, l, N = md.n, md.l, p.N
    Q, Z = arrays["Q"], arrays["Z"]
    K = len(cases)
    U = Z[:, 1 : N + 2, 2 * n : 2 * n + l]
    f = md.functions
    phis = _per_row(f["g"], Q).reshape(K, N + 1, -1) - p.ref_t[None]
    dist = _per_row(f["distance_error"], Q).reshape(K, N + 1, -1)
    good = np.array(
        [
            fl.status == Status.OK and int(r) == N + 1
            for fl, r in zip(arrays["fails"], arrays["rows"], strict=True)
        ],
        dtype=bool,
    )
    good &= np.isfinite(Q).all(axis=(1, 2)) & np.isfinite(U).all(axis=(1, 2))
    rest.extend(c.index for c, g in zip(cases, good, strict=True) if not g)
    if not good.any():
        return []
    m = sweep.spec.metrics
    col = chunk_metrics(
        p.t,
        phis[good],
        dist[good],
        U[good],
        arrays["iters"][good],
        md,
        settle_tol=m.settle_tol,
        settle_hold=m.settle_hold,
    )
    lists = {c: v.tolist() for c, v in col.items()}
    rows = []
    base = {"status": "success", "error_type": "", "error": "", "failed_at_s": math.nan}
    for j, c in enumerate(k for k, g in zip(cases, good, strict=True) if g):
        row: dict[str, Any] = {"case": c.index, **base}
        row.update({k: scalar(c.values[k]) for k in sweep.parameters})
        for name in p.columns:
            row[name] = lists[name][j] if name in lists else math.nan
        rows.append({k: row[k] for k in (*ROW_COLUMNS, *sweep.parameters, *p.columns)})
    return rows
