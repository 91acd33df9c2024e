"""A run's results in a folder: ``result.csv``, ``result.json``, ``result.nc``
(netCDF/HDF5), ``scenario.toml`` (when the scenario came from a spec) and the motion
figure (``motion.png``, or the name the scenario's ``plot_hints.motion_figure`` gives:
the paper scenario's is ``figure3.png``, after the paper's Fig. 3).

:func:`write_run` writes them; :func:`load_run` reads them back into a
:class:`~servoctc.simulation.result.SimulationResult` (for figures, animations and reports made
after the run).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.errors import ConfigError, ModelError
from .._core.fastcall import mapped
from .._core.jsonsafe import json_safe
from .._version import __version__
from ..scenario.files import build_model, builtin_spec, read_toml, validate_spec
from ..scenario.library import builtin_scenarios
from ..scenario.registry import BUILTIN_MODELS
from ..scenario.spec import ModelSpec
from ..simulation.result import SimulationResult
from ..simulation.run_info import LoadedFrom, RunInfo
from .atomic import MANIFEST_KEY, atomic_folder, check_manifest, make_manifest
from .result_file import check_result_json

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["MOTION_FIGURE", "load_run", "result_json", "write_netcdf", "write_run"]

#: the file name of the motion figure when the scenario's plot hints name none
MOTION_FIGURE = "motion.png"


def result_json(result: SimulationResult) -> dict[str, Any]:
    """The content of ``result.json``: version, resolved scenario, summary, counters."""
    return json_safe(
        {
            "servoctc_version": __version__,
            "status": result.status,
            "message": result.message,
            "scenario": result.info.scenario or {},
            "plot_hints": result.info.plot_hints or {},
            "controller": result.info.controller or {},
            "plant": result.info.plant or {},
            "summary": result.summary(),
            "counters": result.counters,
            **({} if result.info.bounded is None else {"bounded": result.info.bounded}),
            "columns": list(result.columns()),
            "conventions": {
                "rows": "row i is t_i = i*h; u in row i is held on [t_i, t_{i+1}] (u_{i+1})",
                "phi_i": "geometric constraint i (1-based) at the measured q_i",
                "phis_i": "servo-constraint error g_i(q_i) - p_i(t_i) (1-based)",
                "units": "SI: m, s, N, kg; phi_i in the constraint's units (m^2 for a "
                "distance constraint); phis_i in the output's unit",
            },
        }
    )


def write_netcdf(result: SimulationResult, path: str | Path) -> Path:
    """Write :meth:`SimulationResult.to_xarray` as netCDF-4 (HDF5), with h5netcdf directly:
    the file xarray's ``to_netcdf(engine="h5netcdf")`` writes (dimensions in order of first
    use, ``_FillValue`` NaN on float variables, variable-length strings for labels), in a
    fraction of the time, since xarray is not imported."""
    import h5netcdf

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lay = result.dataset_layout()
    sizes = {k: len(v) for k, (v, _) in lay.coords.items()}
    dims: dict[str, int] = {}
    for var_dims, _, _ in lay.variables.values():
        for d in var_dims:
            dims.setdefault(d, sizes[d])
    for d, n in sizes.items():
        dims.setdefault(d, n)
    with h5netcdf.File(path, "w") as f:
        f.dimensions = dims
        for name, (dims_, arr, attrs) in lay.variables.items():
            _netcdf_variable(f, name, dims_, arr, attrs)
        for name, (values, attrs) in lay.coords.items():
            _netcdf_variable(f, name, (name,), np.asarray(values), attrs)
        f.attrs.update(lay.attrs)
    return path


def _netcdf_variable(f: Any, name: str, dims: tuple[str, ...], arr: np.ndarray, attrs: dict):
    import h5py

    if arr.dtype.kind in "US":
        v = f.create_variable(name, dims, dtype=h5py.string_dtype(), data=arr.astype(object))
    elif arr.dtype.kind == "f":
        v = f.create_variable(name, dims, dtype=arr.dtype, data=arr, fillvalue=np.nan)
    else:
        v = f.create_variable(name, dims, dtype=arr.dtype, data=arr)
    v.attrs.update(attrs)


def write_run(
    result: SimulationResult,
    out: str | Path,
    *,
    figure: bool = True,
    scenario_toml: str | None = None,
) -> dict[str, Path]:
    """Write ``result.csv``, ``result.json``, ``result.nc``, ``scenario.toml`` (the fully
    resolved scenario, when its TOML text is given) and (optionally) the motion figure
    into ``out``: ``plot_hints["motion_figure"]`` of the run's scenario, default
    :data:`MOTION_FIGURE` (``motion.png``)."""
    out = Path(out)
    name = (result.info.plot_hints or {}).get("motion_figure") or MOTION_FIGURE
    with atomic_folder(out) as tmp:  # the earlier run stays whole until the rename
        result.to_csv(tmp / "result.csv")
        write_netcdf(result, tmp / "result.nc")
        if scenario_toml is not None:
            (tmp / "scenario.toml").write_text(scenario_toml)
        if figure:
            # zlib level 1: the same pixels as the default level 6 in 60 % of the encoding
            # time, the file ~13 % larger
            result.plot("motion").savefig(tmp / name, dpi=130, **_fast_png(name))
        meta = result_json(result)
        meta[MANIFEST_KEY] = make_manifest(tmp, len(result.t))
        (tmp / "result.json").write_text(json.dumps(meta, indent=2) + "\n")
    paths = {"csv": out / "result.csv", "json": out / "result.json", "netcdf": out / "result.nc"}
    if scenario_toml is not None:
        paths["scenario"] = out / "scenario.toml"
    if figure:
        paths["figure"] = out / name
    return paths


def _fast_png(name: str) -> dict[str, Any]:
    """Keyword arguments of ``savefig`` for a quickly encoded figure file ``name``."""
    return {"pil_kwargs": {"compress_level": 1}} if name.lower().endswith(".png") else {}


# -- reading a run back ---------------------------------------------------------------
#: fields of SimulationResult that result.csv does not record; load_run fills them with NaN
NOT_RECORDED = ("yd", "lam_d", "newton_residual")


def load_run(path: str | Path) -> SimulationResult:
    """Read a folder written by :func:`write_run` (``servoctc run --out DIR``) back
    into a :class:`~servoctc.simulation.result.SimulationResult`.

    The model is rebuilt from the folder's ``scenario.toml`` (without it: from the
    parameters recorded in ``result.json``; see :func:`_model_for_run`) and
    checked against the model description recorded in ``result.json``;
    the point trajectories (measured and desired) and the distance errors are
    recomputed from ``q`` and ``q^d`` in ``result.csv`` with that model, and the
    recomputed ``phi(q)`` must match the recorded ``phi_<i>`` columns (else the
    files do not belong to that model and a :class:`ConfigError` says so).

    ``result.csv`` does not record ``y^d``, ``lambda^d`` and the Newton residual:
    those arrays are NaN in the loaded result, and ``info.loaded_from`` names
    them (``not_recorded``) with the folder. Everything else (time, states,
    inputs, constraint and servo errors, Newton iterations, step times, status,
    counters, plot hints; a real loop's measured state ``q_meas``, ``qdot_meas`` and
    applied input ``u_applied``, None where the file has none of their columns) is as
    recorded.

    Raises
    ------
    ConfigError
        The folder or a file is missing, the files are inconsistent, or the model
        cannot be rebuilt.
    """
    import pandas as pd

    folder = Path(path)
    meta = _read_meta(folder)
    model = _model_for_run(folder, meta)
    rows_recorded = check_manifest(folder, meta, content=False)  # every file there
    csv = folder / "result.csv"
    try:
        df = pd.read_csv(csv)
    except (ValueError, UnicodeDecodeError, pd.errors.ParserError) as exc:
        raise ConfigError(f"{csv}: damaged; not a readable CSV table ({_first(exc)})") from None
    if len(df) != rows_recorded:
        raise ConfigError(
            f"{csv}: {len(df)} rows, the manifest in result.json records {rows_recorded}; "
            "the file is truncated or from another run"
        )
    try:
        return _result_from(folder, meta, model, df)
    except ConfigError:
        raise
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"{csv}: damaged; {_first(exc)}") from None


def _first(exc: BaseException) -> str:
    """The first line of an exception's message."""
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _result_from(folder: Path, meta: dict[str, Any], model: Model, df: Any) -> SimulationResult:
    csv = folder / "result.csv"
    recorded = meta.get("columns")
    if recorded is not None and list(df.columns) != list(recorded):
        raise ConfigError(
            f"{csv}: columns {list(df.columns)} differ from those listed in "
            f"result.json {recorded}; the two files are not from the same run"
        )

    def block(prefix: str, names: Any) -> np.ndarray:
        cols = [f"{prefix}_{nm}" for nm in names]
        missing = [c for c in cols if c not in df.columns]
        if missing:
            raise ConfigError(f"{csv}: missing columns {missing} for model {model.name!r}")
        return df[cols].to_numpy(dtype=float).reshape(len(df), len(cols))

    q = block("q", model.coordinates)
    phi = block("phi", range(1, model.m + 1))
    if not np.all(np.isfinite(q)):
        raise ConfigError(f"{csv}: damaged; q columns hold values that are not finite numbers")
    _check_phi(csv, model, q, phi)
    rows = len(df)
    summary = meta.get("summary") or {}
    check_manifest(folder, meta)  # sizes and SHA-256: no file of another run or edited
    result = SimulationResult.from_states(
        model,
        t=df["t"].to_numpy(dtype=float),
        q=q,
        qdot=block("qdot", model.coordinates),
        qd=block("qdes", model.coordinates),
        yd=np.full((rows, model.n), np.nan),
        u=block("u", model.input_names),
        lam_d=np.full((rows, model.m), np.nan),
        newton_iters=df["newton_iters"].to_numpy(dtype=int),
        newton_residual=np.full(rows, np.nan),
        step_time_s=df["step_time_s"].to_numpy(dtype=float),
        phi=phi,
        phis=block("phis", range(1, model.l_g + 1)),
        status=meta.get("status", "success"),
        message=meta.get("message", ""),
        wall_time_s=float(summary.get("wall_time_s") or 0.0),
        counters=dict(meta.get("counters") or {}),
        info=_loaded_info(folder, meta, model),
    )
    # the real loop's measured state and applied input: a column where they differ from
    # q, qdot, u in some row (SimulationResult.columns), those elsewhere
    loop = {}
    for key, base, names in (
        ("q_meas", result.q, model.coordinates),
        ("qdot_meas", result.qdot, model.coordinates),
        ("u_applied", result.u, model.input_names),
    ):
        cols = {k: f"{key}_{nm}" for k, nm in enumerate(names)}
        if any(c in df.columns for c in cols.values()):
            arr = base.copy()
            for k, c in cols.items():
                if c in df.columns:
                    arr[:, k] = df[c].to_numpy(dtype=float)
            loop[key] = arr
    if loop:
        result = dataclasses.replace(result, **loop)
    rec = meta.get("bounded")
    if rec is None:
        return result
    # a run of the bounded step solver: its record and per-step columns
    return dataclasses.replace(
        result,
        info=dataclasses.replace(result.info, bounded=rec),
        bound_active=block("active", rec.get("inputs", [])).astype(np.int8),
        soft_error=block("soft", rec.get("soft", [])),
    )


def _read_meta(folder: Path) -> dict[str, Any]:
    """``result.json`` of a result folder (which must also hold ``result.csv``)."""
    expected = "expected a result folder written by 'servoctc run --out DIR'"
    if not folder.is_dir():
        raise ConfigError(f"{str(folder)!r} is not a folder; {expected}")
    for name in ("result.csv", "result.json"):
        if not (folder / name).is_file():
            raise ConfigError(f"{str(folder)!r} has no {name}; {expected}")
    try:
        meta = json.loads((folder / "result.json").read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{folder / 'result.json'}: not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ConfigError(
            f"{folder / 'result.json'}: a JSON {type(meta).__name__}; expected an object"
        )
    check_result_json(meta, folder / "result.json")
    return meta


def _check_phi(csv: Path, model: Model, q: np.ndarray, phi: np.ndarray) -> None:
    """The rebuilt model's ``phi(q)`` must be the recorded ``phi`` columns."""
    phi_model = mapped(model.functions["phi"], q) if len(q) and model.m else phi
    scale = 1.0 + float(np.max(np.abs(phi), initial=0.0))
    worst = float(np.max(np.abs(phi_model - phi), initial=0.0))
    if not worst <= 1e-9 * scale:
        raise ConfigError(
            f"{csv}: phi(q) of the rebuilt model {model.name!r} differs from "
            f"the recorded phi columns by {worst:.3g}; the results were not computed with the "
            "model recorded in result.json"
        )


def _loaded_info(folder: Path, meta: dict[str, Any], model: Model) -> RunInfo:
    """``info`` of a loaded result: what result.json recorded, and where it came from."""
    scenario = dict(meta.get("scenario") or {})
    note = None
    if "plot_hints" in meta:
        hints = dict(meta["plot_hints"] or {})
    else:  # written before result.json recorded them: the built-in scenario's, and say so
        hints = _builtin_plot_hints(scenario)
        note = "not in result.json; " + ("the built-in scenario's" if hints else "none known")
    return RunInfo(
        model=model.describe(),
        scenario=scenario,
        reference=scenario.get("reference"),
        controller=meta.get("controller", {}),
        plant=meta.get("plant", {}),
        phases=tuple(scenario.get("phases", [0.0])),
        plot_hints=hints,
        loaded_from=LoadedFrom(str(folder), NOT_RECORDED, note),
        unilateral_inputs=model.unilateral_inputs,
    )


def _builtin_plot_hints(scenario: dict[str, Any]) -> dict[str, Any]:
    """The plot hints of the built-in scenario (:mod:`servoctc.scenario.library`) a
    recorded run names, if its model is that scenario's (``{}`` otherwise)."""
    name = scenario.get("name")
    if name not in builtin_scenarios():
        return {}
    spec = builtin_spec(name)
    if spec["model"].get("name") != (scenario.get("model") or {}).get("name"):
        return {}
    return dict(spec.get("plot_hints", {}))


def _model_for_run(path: Path, meta: dict[str, Any]) -> Model:
    """The model a recorded run used, rebuilt for :func:`load_run`.

    The one place that turns a result folder into a model:

    * a folder with ``scenario.toml`` (every ``servoctc run`` writes the fully
      resolved scenario): the model of that scenario
      (:func:`servoctc.scenario.files.load_scenario`), so any model a scenario can
      name -- a built-in model or a model file (recorded by its absolute path, which
      must still exist) -- with the recorded parameters;
    * a folder without it (written by :func:`write_run` without ``scenario_toml``, or
      before scenario.toml existed): a model the scenario registry builds from its name
      and parameters alone (:data:`~servoctc.scenario.registry.BUILTIN_MODELS`, e.g.
      ``acroboter_planar``), from those recorded in ``result.json``. A model file, the
      shipped ones included, is named by its path, which only scenario.toml records.

    Either way the rebuilt model's description must equal the one recorded in
    ``result.json``, so an edited model file or another version is reported, not
    silently used.
    """
    scenario = meta.get("scenario") or {}
    recorded = scenario.get("model") or {}
    name = recorded.get("name")
    where = f"{Path(path) / 'result.json'}"
    resolved = Path(path) / "scenario.toml"
    if resolved.is_file():
        try:
            # the model only (the run's own scenario, whatever else it says)
            spec = validate_spec(read_toml(resolved), str(resolved))
            model, _ = build_model(spec.model, resolved.parent, source=str(resolved))
        except (ConfigError, ModelError) as exc:
            lines = getattr(exc, "errors", None) or [str(exc)]
            raise ConfigError(
                f"{resolved}: cannot rebuild the model of this run: {'; '.join(lines)}"
            ) from None
        source = f"{resolved}"
    elif isinstance(name, str) and name in BUILTIN_MODELS:
        raw = dict(scenario.get("parameters") or {})
        try:
            model, _ = build_model(ModelSpec(name=name, parameters=raw), source=where)
        except (ConfigError, ModelError) as exc:
            lines = getattr(exc, "errors", None) or [str(exc)]
            raise ConfigError(
                f"{where}: scenario.parameters {raw} do not fit the parameters of model "
                f"{name!r} ({'; '.join(lines)})"
            ) from None
        source = "the recorded parameters"
    else:
        raise ConfigError(
            f"{where}: cannot rebuild model {name!r}: the folder has no scenario.toml (the "
            "resolved scenario every 'servoctc run' writes), and without it only the models "
            f"built from parameters alone ({', '.join(map(repr, BUILTIN_MODELS))}) can be "
            "rebuilt (from the parameters in result.json)"
        )
    if json_safe(model.describe()) != json_safe(recorded):
        raise ConfigError(
            f"{where}: the model rebuilt from {source} differs from the recorded model "
            f"description of {name!r}; the file was written by another version or edited"
        )
    return model
