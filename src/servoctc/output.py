"""Writing a run's results to a folder: ``result.csv``, ``result.json``, ``result.nc``
(netCDF/HDF5), ``scenario.toml`` (when the scenario came from a spec) and ``figure3.png``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ._version import __version__
from .result import SimulationResult

__all__ = ["result_json", "write_netcdf", "write_run"]


def _clean(obj: Any) -> Any:
    """JSON-safe copy: numpy to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def result_json(result: SimulationResult) -> dict[str, Any]:
    """The content of ``result.json``: version, resolved scenario, summary, counters."""
    return _clean(
        {
            "servoctc_version": __version__,
            "status": result.status,
            "message": result.message,
            "scenario": result.info.get("scenario", {}),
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
