"""A run's results in a folder: ``result.csv``, ``result.json``, ``result.nc``
(netCDF/HDF5), ``scenario.toml`` (when the scenario came from a spec) and ``figure3.png``.

:func:`write_run` writes them; :func:`load_run` reads them back into a
:class:`~servoctc.simulation.result.SimulationResult` (for figures, animations and reports made
after the run).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.errors import ModelError
from .._core.jsonsafe import json_safe
from .._version import __version__
from ..simulation.result import SimulationResult

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["load_run", "result_json", "write_netcdf", "write_run"]


def result_json(result: SimulationResult) -> dict[str, Any]:
    """The content of ``result.json``: version, resolved scenario, summary, counters."""
    return json_safe(
        {
            "servoctc_version": __version__,
            "status": result.status,
            "message": result.message,
            "scenario": result.info.get("scenario", {}),
            "plot_hints": result.info.get("plot_hints", {}),
            "controller": result.info.get("controller", {}),
            "plant": result.info.get("plant", {}),
            "summary": result.summary(),
            "counters": result.counters,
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
    """Write :meth:`SimulationResult.to_xarray` as netCDF-4 (HDF5, h5netcdf engine)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    result.to_xarray().to_netcdf(path, engine="h5netcdf")
    return path


def write_run(
    result: SimulationResult,
    out: str | Path,
    *,
    figure: bool = True,
    scenario_toml: str | None = None,
) -> dict[str, Path]:
    """Write ``result.csv``, ``result.json``, ``result.nc``, ``scenario.toml`` (the fully
    resolved scenario, when its TOML text is given) and (optionally) ``figure3.png``
    into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"csv": result.to_csv(out / "result.csv"), "json": out / "result.json"}
    paths["json"].write_text(json.dumps(result_json(result), indent=2) + "\n")
    paths["netcdf"] = write_netcdf(result, out / "result.nc")
    if scenario_toml is not None:
        paths["scenario"] = out / "scenario.toml"
        paths["scenario"].write_text(scenario_toml)
    if figure:
        fig = result.plot("figure3")
        paths["figure"] = out / "figure3.png"
        fig.savefig(paths["figure"], dpi=130)
    return paths


# -- reading a run back ---------------------------------------------------------------
#: fields of SimulationResult that result.csv does not record; load_run fills them with NaN
NOT_RECORDED = ("yd", "lam_d", "newton_residual")


def load_run(path: str | Path) -> SimulationResult:
    """Read a folder written by :func:`write_run` (``servoctc run --out DIR``) back
    into a :class:`~servoctc.simulation.result.SimulationResult`.

    The model is rebuilt from the folder's ``scenario.toml`` (older folders: from
    the parameters recorded in ``result.json``; see :func:`_model_for_run`) and
    checked against the model description recorded in ``result.json``;
    the point trajectories (measured and desired) and the distance errors are
    recomputed from ``q`` and ``q^d`` in ``result.csv`` with that model, and the
    recomputed ``phi(q)`` must match the recorded ``phi_<i>`` columns (else the
    files do not belong to that model and a :class:`ModelError` says so).

    ``result.csv`` does not record ``y^d``, ``lambda^d`` and the Newton residual:
    those arrays are NaN in the loaded result, and ``info["loaded_from"]`` names
    them (``"not_recorded"``) with the folder. Everything else (time, states,
    inputs, constraint and servo errors, Newton iterations, step times, status,
    counters, plot hints) is as recorded.

    Raises
    ------
    ModelError
        The folder or a file is missing, the files are inconsistent, or the model
        cannot be rebuilt.
    """
    import pandas as pd

    folder = Path(path)
    if not folder.is_dir():
        raise ModelError(
            f"{str(folder)!r} is not a folder; expected a result folder written by "
            "'servoctc run --out DIR'"
        )
    files = {name: folder / name for name in ("result.csv", "result.json")}
    for name, f in files.items():
        if not f.is_file():
            raise ModelError(
                f"{str(folder)!r} has no {name}; expected a result folder written by "
                "'servoctc run --out DIR'"
            )
    try:
        meta = json.loads(files["result.json"].read_text())
    except json.JSONDecodeError as exc:
        raise ModelError(f"{files['result.json']}: not valid JSON ({exc})") from None
    model = _model_for_run(folder, meta)
    df = pd.read_csv(files["result.csv"])
    recorded = meta.get("columns")
    if recorded is not None and list(df.columns) != list(recorded):
        raise ModelError(
            f"{files['result.csv']}: columns {list(df.columns)} differ from those listed in "
            f"result.json {recorded}; the two files are not from the same run"
        )

    def block(prefix: str, names: Any) -> np.ndarray:
        cols = [f"{prefix}_{nm}" for nm in names]
        missing = [c for c in cols if c not in df.columns]
        if missing:
            raise ModelError(
                f"{files['result.csv']}: missing columns {missing} for model {model.name!r}"
            )
        return df[cols].to_numpy(dtype=float).reshape(len(df), len(cols))

    t = df["t"].to_numpy(dtype=float)
    q = block("q", model.coordinates)
    qd = block("qdes", model.coordinates)
    phi = block("phi", range(1, model.m + 1))
    rows = t.size
    f = model.functions
    phi_model = _mapped_rows(f["phi"], q, model.m)
    scale = 1.0 + float(np.max(np.abs(phi), initial=0.0))
    worst = float(np.max(np.abs(phi_model - phi), initial=0.0))
    if not worst <= 1e-9 * scale:
        raise ModelError(
            f"{files['result.csv']}: phi(q) of the rebuilt model {model.name!r} differs from "
            f"the recorded phi columns by {worst:.3g}; the results were not computed with the "
            "model recorded in result.json"
        )
    dim, npt = len(model.axes), len(model.point_names)

    def points(Q: np.ndarray) -> dict[str, np.ndarray]:
        P = np.array(f["positions"].map(rows)(Q.T), dtype=float).reshape(dim, rows, npt)
        return {nm: P[:, :, j].T.copy() for j, nm in enumerate(model.point_names)}

    nan = np.full((rows, model.n), np.nan)
    scenario = dict(meta.get("scenario") or {})
    info: dict[str, Any] = {
        "model": model.describe(),
        "scenario": scenario,
        "controller": meta.get("controller", {}),
        "plant": meta.get("plant", {}),
        "phases": list(scenario.get("phases", [0.0])),
        "loaded_from": {"path": str(folder), "not_recorded": list(NOT_RECORDED)},
    }
    if "plot_hints" in meta:
        info["plot_hints"] = dict(meta["plot_hints"] or {})
    else:  # written before result.json recorded them: the built-in scenario's, and say so
        info["plot_hints"] = _builtin_plot_hints(scenario)
        info["loaded_from"]["plot_hints"] = "not in result.json; " + (
            "the built-in scenario's" if info["plot_hints"] else "none known"
        )
    if "reference" in scenario:
        info["reference"] = scenario["reference"]
    summary = meta.get("summary") or {}
    return SimulationResult(
        t=t,
        q=q,
        qdot=block("qdot", model.coordinates),
        qd=qd,
        yd=nan.copy(),
        u=block("u", model.input_names),
        lam_d=np.full((rows, model.m), np.nan),
        phi=phi,
        phis=block("phis", range(1, model.l + 1)),
        distance_error=_mapped_rows(f["distance_error"], q, len(model.distance_constraint_names)),
        newton_iters=df["newton_iters"].to_numpy(dtype=int),
        newton_residual=np.full(rows, np.nan),
        step_time_s=df["step_time_s"].to_numpy(dtype=float),
        coordinates=model.coordinates,
        inputs=model.input_names,
        outputs=model.output_names,
        constraints=model.constraint_names,
        distance_constraints=model.distance_constraint_names,
        points=points(q),
        points_desired=points(qd),
        status=meta.get("status", "success"),
        message=meta.get("message", ""),
        wall_time_s=float(summary.get("wall_time_s") or 0.0),
        counters=dict(meta.get("counters") or {}),
        info=info,
    )


def _mapped_rows(fn: Any, Q: np.ndarray, width: int) -> np.ndarray:
    """``fn(q)`` for every row of ``Q`` as a ``(rows, width)`` array."""
    rows = Q.shape[0]
    if not rows or not width:
        return np.zeros((rows, width))
    return np.array(fn.map(rows)(Q.T), dtype=float).reshape(width, rows).T.copy()


def _builtin_plot_hints(scenario: dict[str, Any]) -> dict[str, Any]:
    """Plot hints of the built-in scenario a recorded run names (``{}`` if none)."""
    if scenario.get("name") == "paper" and (scenario.get("model") or {}).get("name") == (
        "acroboter_planar"
    ):
        from ..models.acroboter_planar import paper_scenario

        return dict(paper_scenario().plot_hints)
    return {}


def _model_for_run(path: Path, meta: dict[str, Any]) -> Model:
    """The model a recorded run used, rebuilt for :func:`load_run`.

    The one place that turns a result folder into a model:

    * a folder with ``scenario.toml`` (every ``servoctc run`` writes the fully
      resolved scenario): the model of that scenario
      (:func:`servoctc.scenario.files.load_scenario`), so any model a scenario can
      name -- a built-in model or a model file (recorded by its absolute path, which
      must still exist) -- with the recorded parameters;
    * an older folder without it: the built-in ``acroboter_planar`` from the
      physical parameters recorded in ``result.json``.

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
        from ..scenario.files import load_scenario

        try:
            model = load_scenario(resolved).model
        except ModelError as exc:
            lines = getattr(exc, "errors", None) or [str(exc)]
            raise ModelError(
                f"{resolved}: cannot rebuild the model of this run: {'; '.join(lines)}"
            ) from None
        source = f"{resolved}"
    elif name == "acroboter_planar":
        from ..models.acroboter_planar import AcroboterParameters, build_model

        raw = dict(scenario.get("parameters") or {})
        try:
            params = AcroboterParameters(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()}
            )
        except TypeError as exc:
            raise ModelError(
                f"{where}: scenario.parameters {raw} do not fit AcroboterParameters ({exc})"
            ) from None
        model = build_model(params)
        source = "the recorded parameters"
    else:
        raise ModelError(
            f"{where}: cannot rebuild model {name!r}: the folder has no scenario.toml (the "
            "resolved scenario every 'servoctc run' writes), and without it only "
            "'acroboter_planar' can be rebuilt (from the parameters in result.json)"
        )
    if json_safe(model.describe()) != json_safe(recorded):
        raise ModelError(
            f"{where}: the model rebuilt from {source} differs from the recorded model "
            f"description of {name!r}; the file was written by another version or edited"
        )
    return model
