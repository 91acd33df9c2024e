"""The result of a closed-loop simulation.

Row convention: row ``i`` belongs to ``t_i = i h`` and holds the measured
state ``(q_i, qdot_i)``, the desired state ``(q^d_i, y^d_i)``, the constraint
values ``phi(q_i)`` and servo-constraint errors ``g(q_i) - p(t_i)``, and the
input ``u`` that the controller computed at ``t_i`` and that is held on
``[t_i, t_{i+1}]`` (``u_{i+1}`` in the paper's indexing) with the multipliers
``lambda^d_{i+1}``, Newton iterations, final residual and solve time of that
step. The last row (``t = t_final``) also carries the step computed there, so
every row has an input.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from .._core.jsonsafe import json_safe
from ..elements.actuators import unilateral_names

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr
    from matplotlib.figure import Figure

__all__ = ["SimulationResult"]

Status = Literal["success", "failed"]


@dataclass(frozen=True, eq=False, repr=False)
class SimulationResult:
    """Time series of a closed-loop run, with status and work counters.

    Arrays have one row per time ``t`` (including ``t = 0``); all values in SI
    units. ``status`` is ``"success"`` or ``"failed"`` (a failed result is only
    ever handed out attached to the exception that ended the run, as
    ``exc.result``, and then holds the rows up to the last good step).

    ``"success"`` means the run completed: every control step converged and the
    plant state stayed finite. It says nothing about how well the task was
    tracked: read :meth:`summary` (servo errors, constraint violation, inputs).

    ``constraints`` labels the columns of ``phi`` (one per constraint row) and
    ``distance_constraints`` those of ``distance_error`` (m).
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qd: np.ndarray
    yd: np.ndarray
    u: np.ndarray
    lam_d: np.ndarray
    phi: np.ndarray
    phis: np.ndarray
    distance_error: np.ndarray
    newton_iters: np.ndarray
    newton_residual: np.ndarray
    step_time_s: np.ndarray
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    constraints: tuple[str, ...]
    distance_constraints: tuple[str, ...]
    points: dict[str, np.ndarray]
    points_desired: dict[str, np.ndarray]
    status: Status = "success"
    message: str = ""
    wall_time_s: float = 0.0
    counters: dict[str, int] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def __repr__(self) -> str:
        t_end = float(self.t[-1]) if self.t.size else float("nan")
        return (
            f"SimulationResult(status={self.status!r}, rows={len(self)}, h={self.h:g}, "
            f"t_final={t_end:g}, inputs={list(self.inputs)}, outputs={list(self.outputs)}, "
            f"newton_iterations={int(self.newton_iters.sum())})"
        )

    @property
    def success(self) -> bool:
        return self.status == "success"

    @property
    def h(self) -> float:
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else float("nan")

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def unilateral_inputs(self) -> tuple[str, ...]:
        """Names of the inputs that act one way only (cable tensions), in input order,
        from the run's model (for a result read back from files: its recorded model
        description)."""
        acts = self.info.get("model", {}).get("actuators", [])
        return tuple(nm for nm in unilateral_names(acts) if nm in self.inputs)

    def columns(self) -> dict[str, np.ndarray]:
        """The tabular view, in the order of ``result.csv``: ``t, q_<c>, qdot_<c>,
        qdes_<c>, u_<input>, phi_<i>, phis_<i>, newton_iters, step_time_s`` (``i``
        counts from 1, as the paper's phi_s,1 ... phi_s,5)."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for prefix, arr in (("q", self.q), ("qdot", self.qdot), ("qdes", self.qd)):
            cols.update({f"{prefix}_{c}": arr[:, k] for k, c in enumerate(self.coordinates)})
        cols.update({f"u_{c}": self.u[:, k] for k, c in enumerate(self.inputs)})
        cols.update({f"phi_{k + 1}": self.phi[:, k] for k in range(self.phi.shape[1])})
        cols.update({f"phis_{k + 1}": self.phis[:, k] for k in range(self.phis.shape[1])})
        cols["newton_iters"] = self.newton_iters
        cols["step_time_s"] = self.step_time_s
        return cols

    def to_pandas(self) -> pd.DataFrame:
        """One row per time step, the columns of :meth:`columns`."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def to_xarray(self) -> xr.Dataset:
        """A labelled :class:`xarray.Dataset` of the run.

        Dimensions ``time`` (s), ``coordinate``, ``input``, ``output``,
        ``constraint``, ``multiplier`` (the controller's constraint rows),
        ``distance_constraint``, ``point`` and ``axis``; every variable has ``units``
        and ``long_name`` attributes. Dataset attributes: ``servoctc_version``,
        ``status``, ``message``, ``wall_time_s``, ``created`` (UTC, ISO 8601) and, as
        JSON text, ``scenario`` (the resolved scenario), ``counters``, ``controller``
        and ``plant``. Write it with ``ds.to_netcdf(path, engine="h5netcdf")``.
        """
        import datetime
        import json

        import xarray as xr

        from .._version import __version__

        T, C = ("time",), ("time", "coordinate")
        pts = list(self.points)

        def stack(d: dict[str, np.ndarray]) -> np.ndarray:
            ax = len(self.info.get("model", {}).get("axes", [])) or 2
            if not d:
                return np.zeros((len(self), 0, ax))
            return np.stack([d[p] for p in pts], axis=1)

        axes = self.info.get("model", {}).get("axes") or ["x", "z"][: stack(self.points).shape[2]]
        data = {
            "q": (C, self.q, "m", "measured coordinates q"),
            "qdot": (C, self.qdot, "m/s", "measured velocities"),
            "qd": (C, self.qd, "m", "desired coordinates q^d"),
            "yd": (C, self.yd, "m/s", "desired velocities y^d"),
            "u": (("time", "input"), self.u, "N", "input held on [t_i, t_i+1]"),
            "lam_d": (("time", "multiplier"), self.lam_d, "N/m", "desired multipliers"),
            "phi": (
                ("time", "constraint"),
                self.phi,
                "constraint units (m^2 for distances)",
                "geometric constraints phi(q)",
            ),
            "phis": (
                ("time", "output"),
                self.phis,
                "output units (m)",
                "servo-constraint errors g(q) - p(t)",
            ),
            "distance_error": (
                ("time", "distance_constraint"),
                self.distance_error,
                "m",
                "distance-constraint violation",
            ),
            "newton_iters": (T, self.newton_iters, "1", "Newton iterations of the step"),
            "newton_residual": (T, self.newton_residual, "1", "final residual norm"),
            "step_time_s": (T, self.step_time_s, "s", "controller solve time"),
            "position": (("time", "point", "axis"), stack(self.points), "m", "point positions"),
            "position_desired": (
                ("time", "point", "axis"),
                stack(self.points_desired),
                "m",
                "point positions of the desired motion",
            ),
        }
        ds = xr.Dataset(
            {
                k: xr.Variable(dims, arr, attrs={"units": u, "long_name": ln})
                for k, (dims, arr, u, ln) in data.items()
            },
            coords={
                "time": ("time", self.t, {"units": "s"}),
                "coordinate": list(self.coordinates),
                "input": list(self.inputs),
                "output": list(self.outputs),
                "constraint": list(self.constraints),
                "multiplier": [f"lambda_{k + 1}" for k in range(self.lam_d.shape[1])],
                "distance_constraint": list(self.distance_constraints),
                "point": pts,
                "axis": list(axes),
            },
        )
        ds.attrs = {
            "servoctc_version": __version__,
            "status": self.status,
            "message": self.message,
            "wall_time_s": float(self.wall_time_s),
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "scenario": json.dumps(json_safe(self.info.get("scenario", {}))),
            "counters": json.dumps(json_safe(self.counters)),
            "controller": json.dumps(json_safe(self.info.get("controller", {}))),
            "plant": json.dumps(json_safe(self.info.get("plant", {}))),
        }
        return ds

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`to_pandas` as CSV (full float precision) and return the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.to_pandas().to_csv(path, index=False, float_format="%.17g")
        return path

    def plot(self, kind: Literal["overview", "figure3"] = "overview", **kwargs: Any) -> Figure:
        """A matplotlib figure of the run (see :mod:`servoctc.output.plotting`)."""
        from ..output import plotting

        if kind == "overview":
            return plotting.plot_overview(self, **kwargs)
        if kind == "figure3":
            return plotting.plot_figure3(self, **kwargs)
        raise ValueError(f"plot: kind={kind!r} is invalid; expected 'overview' or 'figure3'")

    def summary(self, phases: tuple[float, ...] | None = None) -> dict[str, Any]:
        """Summary metrics (see :func:`servoctc.metrics.summarize`)."""
        from .metrics import summarize

        return summarize(self, phases=phases)
