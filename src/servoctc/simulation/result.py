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

import csv
import dataclasses
import datetime
import io
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from .._core.errors import ConfigError
from .._core.fastcall import mapped
from .._core.jsonsafe import json_safe
from .._version import __version__
from .metrics import bound_activity, summarize
from .run_info import RunInfo

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr
    from matplotlib.figure import Figure

    from ..model.model import Model
    from ..trajectories import Reference

__all__ = ["DatasetLayout", "RunInfo", "SimulationResult"]

Status = Literal["success", "failed"]


@dataclass(frozen=True)
class DatasetLayout:
    """A run's netCDF content as numpy: ``variables[name] = (dims, array, attrs)``,
    ``coords[dim] = (values, attrs)``, dataset ``attrs``."""

    variables: dict[str, tuple[tuple[str, ...], np.ndarray, dict[str, str]]]
    coords: dict[str, tuple[Any, dict[str, str]]]
    attrs: dict[str, Any]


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
    ``distance_constraints`` those of ``distance_error``: the geometric violations in
    metres that the constraint elements define (a distance constraint's error
    ``|r_i - r_j| - L``, a spatial body's edges and unit vector;
    :meth:`servoctc.elements.base.ConstraintElement.violation_m`).

    ``info`` is the run's typed metadata, a :class:`~servoctc.simulation.run_info.RunInfo`
    (``result.info.scenario``, ``result.info.plot_hints``, ...); a plain dict given as
    ``info`` is converted (:meth:`RunInfo.from_mapping`). Reading it as a dict
    (``result.info["scenario"]``) works for one more release and is deprecated.

    Build a result from a run's states with :meth:`from_states`, which computes the
    derived columns (constraint values, servo errors, point positions).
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
    info: RunInfo = field(default_factory=RunInfo)
    #: body name -> its orientation per row: ``(rows, 3, 3)`` rotation matrices of a
    #: spatial body, ``(rows,)`` angles (rad) of a planar one (``Model.orientations``)
    orientations: dict[str, np.ndarray] = field(default_factory=dict)
    #: bounded step solver only: per row, -1/0/+1 where the input (``info.bounded["inputs"]``)
    #: sits at its lower bound / between / at its upper bound
    bound_active: np.ndarray | None = None
    #: bounded step solver only: per row, the desired servo errors ``g(q^d_i) - p(t_i)`` of
    #: the soft servo-constraints (``info.bounded["soft"]``), output units
    soft_error: np.ndarray | None = None
    #: a run with a sensor (:mod:`servoctc.control.realism`): per row, the measured state
    #: the controller got (``q``, ``qdot`` are the true state), m and m/s
    q_meas: np.ndarray | None = None
    qdot_meas: np.ndarray | None = None
    #: the inputs the plant applied (``rows x l``; ``u`` is the commanded one), N, when
    #: they differ from ``u`` in some row: a run with actuator dynamics, or the MuJoCo
    #: plant clamping ``ctrl`` to ``ctrlrange`` (a cable's negative tension is 0); None
    #: when the plant applied ``u``
    u_applied: np.ndarray | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.info, RunInfo):
            if not isinstance(self.info, Mapping):
                raise ConfigError(
                    f"SimulationResult: info={self.info!r} is invalid; expected a RunInfo or a dict"
                )
            object.__setattr__(self, "info", RunInfo.from_mapping(self.info))

    @classmethod
    def from_states(
        cls,
        model: Model,
        *,
        t: Any,
        q: Any,
        qdot: Any,
        qd: Any,
        yd: Any,
        u: Any,
        lam_d: Any,
        newton_iters: Any,
        newton_residual: Any,
        step_time_s: Any,
        reference: Reference | None = None,
        plant_model: Model | None = None,
        phi: Any = None,
        phis: Any = None,
        status: Status = "success",
        message: str = "",
        wall_time_s: float = 0.0,
        counters: Mapping[str, int] | None = None,
        info: RunInfo | Mapping[str, Any] | None = None,
        bounded: Mapping[str, Any] | None = None,
        q_meas: Any = None,
        qdot_meas: Any = None,
        u_applied: Any = None,
    ) -> SimulationResult:
        """A result from the rows of a run (arrays with one row per time ``t``; they
        are copied), with the derived columns computed row by row:

        * ``phi`` (constraint values), ``distance_error`` and the measured ``points``
          on ``plant_model`` (default ``model``), the robot that was measured;
        * ``phis = g(q) - p(t)`` (servo errors; ``g_v(q, qdot) - p(t)`` of a velocity-level
          output, ``Model.servo``) on ``model`` with ``reference``, and
          ``points_desired`` of ``qd`` on ``model``.

        ``phi`` and ``phis`` may be given instead (as recorded in a file); ``phis``
        needs either them or ``reference``. The names of the columns are ``model``'s
        (the plant's for the constraints).

        ``info`` (a dict, as ``simulate`` records it, or a :class:`RunInfo`) is
        completed with what the arguments describe: ``model`` (unless given: a batch
        records each case's own), ``reference`` (when given), ``plant_model`` (when it
        is not ``model``) and the unilateral inputs of ``model``.

        ``bounded`` (the record of a bounded step solver,
        :meth:`servoctc.solvers.Bounded.report_spec`) adds the per-row active bounds and
        soft servo errors (:attr:`bound_active`, :attr:`soft_error`) and their intervals
        (``info.bounded``); it needs ``reference``.

        ``q_meas``, ``qdot_meas`` (the measured state of a run with a sensor) and
        ``u_applied`` (the applied input of a run with actuator dynamics) are kept as
        given (one row per ``t``).
        """
        plant = model if plant_model is None else plant_model
        t = np.array(t, dtype=float)
        k = t.size
        Q, Qd = np.array(q, dtype=float), np.array(qd, dtype=float)
        f, fp = model.functions, plant.functions
        dim, npt = len(model.axes), len(model.point_names)
        n_dist = len(plant.distance_constraint_names)
        if phis is None and reference is None:
            raise ConfigError(
                "SimulationResult.from_states: give the servo errors phis or the reference "
                "to compute them"
            )
        if k:
            # measured quantities on the plant's model (the robot), the task on the controller's
            phi = mapped(fp["phi"], Q) if phi is None else phi
            dist = mapped(fp["distance_error"], Q)
            P = mapped(fp["positions"], Q)
            if phis is None:
                phis = (
                    model.servo_rows(Q, qdot) if model.rate_outputs else mapped(f["g"], Q)
                ) - reference(t)
            Pd = mapped(f["positions"], Qd)
            O = mapped(fp["orientations"], Q).reshape(k, -1)
        else:
            phi = np.zeros((0, plant.m)) if phi is None else phi
            phis = np.zeros((0, model.l_g)) if phis is None else phis
            dist = np.zeros((0, n_dist))
            P = Pd = np.zeros((0, dim * npt))
            O = np.zeros((0, sum(plant._orientation_sizes)))

        orientations, j0 = {}, 0
        for nm, size in zip(plant.orientation_names, plant._orientation_sizes, strict=True):
            block = O[:, j0 : j0 + size]
            orientations[nm] = block.reshape(k, 3, 3).copy() if size == 9 else block[:, 0].copy()
            j0 += size

        def split(A: np.ndarray) -> dict[str, np.ndarray]:
            # positions(q) is dim x npt; row i of A is it flattened column-major
            A3 = A.reshape(k, npt, dim)
            return {nm: A3[:, j, :].copy() for j, nm in enumerate(model.point_names)}

        meta = dict(info or {})
        act = soft = None
        if bounded is not None and reference is not None:
            idx = [model.output_names.index(nm) for nm in bounded.get("soft", [])]
            if k:
                gd = model.servo_rows(Qd, yd) if model.rate_outputs else mapped(f["g"], Qd)
                soft = (gd - reference(t))[:, idx]
            else:
                soft = np.zeros((0, len(idx)))
            h = float(t[1] - t[0]) if k > 1 else None
            act, meta["bounded"] = bound_activity(
                t, np.asarray(u, float).reshape(k, model.l), soft, bounded, model.input_names, h
            )
        if reference is not None:
            meta = {"reference": reference.describe(), **meta}
        if "model" not in meta:
            meta = {"model": model.describe(), **meta}
        if plant is not model:
            meta["plant_model"] = plant.describe()
        return cls(
            t=t,
            q=Q,
            qdot=np.array(qdot, dtype=float),
            qd=Qd,
            yd=np.array(yd, dtype=float),
            u=np.array(u, dtype=float),
            lam_d=np.array(lam_d, dtype=float),
            phi=np.array(phi, dtype=float).reshape(k, plant.m),
            phis=np.array(phis, dtype=float).reshape(k, model.l_g),
            distance_error=dist.reshape(k, n_dist),
            newton_iters=np.array(newton_iters),
            newton_residual=np.array(newton_residual, dtype=float),
            step_time_s=np.array(step_time_s, dtype=float),
            coordinates=model.coordinates,
            inputs=model.input_names,
            outputs=model.output_names,
            constraints=plant.constraint_names,
            distance_constraints=plant.distance_constraint_names,
            points=split(P),
            points_desired=split(Pd),
            status=status,
            message=message,
            wall_time_s=float(wall_time_s),
            counters=dict(counters or {}),
            info=RunInfo.from_mapping(meta, unilateral_inputs=model.unilateral_inputs),
            orientations=orientations,
            bound_active=act,
            soft_error=soft,
            q_meas=_rows(q_meas, k, model.n),
            qdot_meas=_rows(qdot_meas, k, model.n),
            u_applied=_rows(u_applied, k, model.l),
        )

    def with_info(self, **fields: Any) -> SimulationResult:
        """A copy with fields of :attr:`info` replaced (the arrays are shared), e.g.
        ``result.with_info(error=RunError.from_exception(exc))``."""
        return dataclasses.replace(self, info=dataclasses.replace(self.info, **fields))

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
        return tuple(nm for nm in self.info.unilateral_inputs or () if nm in self.inputs)

    def columns(self) -> dict[str, np.ndarray]:
        """The tabular view, in the order of ``result.csv``: ``t, q_<c>, qdot_<c>,
        qdes_<c>, u_<input>`` (then ``u_applied_<input>`` for each input the plant applied
        otherwise in some row, :attr:`u_applied`), ``phi_<i>, phis_<i>, newton_iters,
        step_time_s`` (``i`` counts from 1, as the paper's phi_s,1 ... phi_s,5), then the
        measured pose in world coordinates, whatever the model's coordinates:

        * ``pos_<point>_<axis>`` for every named point (axes ``x, y, z`` in space, ``x, z``
          in the vertical plane), m; a body's local point is named without its body
          (``pos_O_x`` for ``SU.O``) unless two bodies share the name (then
          ``pos_SU.O_x``), see :func:`point_column_names`;
        * per rigid body ``R_<body>_<row><col>`` (rows and columns 1..3, the body axes'
          world components in the columns of ``R``) for a spatial body, or
          ``angle_<body>`` (rad) for a planar one.
        * for a run of the bounded step solver, ``active_<input>`` (-1 at the lower bound,
          +1 at the upper, 0 between) for each bounded input and ``soft_<output>``
          (``g(q^d) - p``, the desired servo error) for each soft servo-constraint.
        * for a run in a real loop (:mod:`servoctc.control.realism`), the measured state
          ``q_meas_<c>``, ``qdot_meas_<c>`` and the applied input ``u_applied_<input>``,
          each only where it differs from ``q_<c>``, ``qdot_<c>``, ``u_<input>`` in some row.
        """
        cols: dict[str, np.ndarray] = {"t": self.t}
        for prefix, arr in (("q", self.q), ("qdot", self.qdot), ("qdes", self.qd)):
            cols.update({f"{prefix}_{c}": arr[:, k] for k, c in enumerate(self.coordinates)})
        cols.update({f"u_{c}": self.u[:, k] for k, c in enumerate(self.inputs)})
        if self.u_applied is not None:  # only the inputs the plant did not apply as given
            for k, c in enumerate(self.inputs):
                if np.any(self.u_applied[:, k] != self.u[:, k]):
                    cols[f"u_applied_{c}"] = self.u_applied[:, k]
        cols.update({f"phi_{k + 1}": self.phi[:, k] for k in range(self.phi.shape[1])})
        cols.update({f"phis_{k + 1}": self.phis[:, k] for k in range(self.phis.shape[1])})
        cols["newton_iters"] = self.newton_iters
        cols["step_time_s"] = self.step_time_s
        axes = list((self.info.model or {}).get("axes") or ())
        for ref, col in point_column_names(tuple(self.points)).items():
            P = self.points[ref]
            names = axes if len(axes) == P.shape[1] else _DEFAULT_AXES[P.shape[1]]
            cols.update({f"pos_{col}_{a}": P[:, j] for j, a in enumerate(names)})
        for body, O in self.orientations.items():
            if O.ndim == 3:
                cols.update(
                    {f"R_{body}_{r + 1}{c + 1}": O[:, r, c] for r in range(3) for c in range(3)}
                )
            else:
                cols[f"angle_{body}"] = O
        rec = self.info.bounded or {}
        if self.bound_active is not None:
            for j, nm in enumerate(rec.get("inputs", [])):
                cols[f"active_{nm}"] = self.bound_active[:, j]
        if self.soft_error is not None:
            for j, nm in enumerate(rec.get("soft", [])):
                cols[f"soft_{nm}"] = self.soft_error[:, j]
        for prefix, meas, true, names in (
            ("q_meas", self.q_meas, self.q, self.coordinates),
            ("qdot_meas", self.qdot_meas, self.qdot, self.coordinates),
            ("u_applied", self.u_applied, self.u, self.inputs),
        ):
            if meas is not None:
                differ = np.any(meas != true, axis=0)
                cols.update({f"{prefix}_{c}": meas[:, k] for k, c in enumerate(names) if differ[k]})
        return cols

    def to_pandas(self) -> pd.DataFrame:
        """One row per time step, the columns of :meth:`columns`."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def dataset_layout(self) -> DatasetLayout:
        """The labelled arrays of :meth:`to_xarray` as plain numpy (variables with their
        dimensions and attributes, coordinates, dataset attributes): what the netCDF file
        holds, for writers that do without xarray (:func:`servoctc.output.write_netcdf`)."""
        T, C = ("time",), ("time", "coordinate")
        pts = list(self.points)

        model_axes = (self.info.model or {}).get("axes")

        def stack(d: dict[str, np.ndarray]) -> np.ndarray:
            ax = len(model_axes or []) or 2
            if not d:
                return np.zeros((len(self), 0, ax))
            return np.stack([d[p] for p in pts], axis=1)

        axes = model_axes or ["x", "z"][: stack(self.points).shape[2]]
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
                "geometric constraint violation in metres (distance errors, ...)",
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
        rec = self.info.bounded or {}
        extra_coords: dict[str, tuple[Any, dict[str, str]]] = {}
        if self.bound_active is not None:
            data["bound_active"] = (
                ("time", "bounded_input"),
                self.bound_active,
                "1",
                "active input bound: -1 lower, +1 upper, 0 none",
            )
            extra_coords["bounded_input"] = (list(rec.get("inputs", [])), {})
        for key, arr, dims, unit, what in (
            ("q_meas", self.q_meas, C, "m", "measured coordinates the controller got"),
            ("qdot_meas", self.qdot_meas, C, "m/s", "measured velocities the controller got"),
            ("u_applied", self.u_applied, ("time", "input"), "N", "input applied to the plant"),
        ):
            if arr is not None:
                data[key] = (dims, arr, unit, what)
        if self.soft_error is not None:
            data["soft_error"] = (
                ("time", "soft_output"),
                self.soft_error,
                "output units (m)",
                "desired servo error g(q^d) - p(t) of the soft servo-constraints",
            )
            extra_coords["soft_output"] = (list(rec.get("soft", [])), {})
        return DatasetLayout(
            variables={
                k: (dims, np.asarray(arr), {"units": u, "long_name": ln})
                for k, (dims, arr, u, ln) in data.items()
            },
            coords={
                **extra_coords,
                "time": (np.asarray(self.t), {"units": "s"}),
                "coordinate": (list(self.coordinates), {}),
                "input": (list(self.inputs), {}),
                "output": (list(self.outputs), {}),
                "constraint": (list(self.constraints), {}),
                "multiplier": ([f"lambda_{k + 1}" for k in range(self.lam_d.shape[1])], {}),
                "distance_constraint": (list(self.distance_constraints), {}),
                "point": (pts, {}),
                "axis": (list(axes), {}),
            },
            attrs={
                "servoctc_version": __version__,
                "status": self.status,
                "message": self.message,
                "wall_time_s": float(self.wall_time_s),
                "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                "scenario": json.dumps(json_safe(_or_empty(self.info.scenario))),
                "counters": json.dumps(json_safe(self.counters)),
                "controller": json.dumps(json_safe(_or_empty(self.info.controller))),
                "plant": json.dumps(json_safe(_or_empty(self.info.plant))),
            },
        )

    def to_xarray(self) -> xr.Dataset:
        """A labelled :class:`xarray.Dataset` of the run.

        Dimensions ``time`` (s), ``coordinate``, ``input``, ``output``,
        ``constraint``, ``multiplier`` (the controller's constraint rows),
        ``distance_constraint``, ``point`` and ``axis``; every variable has ``units``
        and ``long_name`` attributes. Dataset attributes: ``servoctc_version``,
        ``status``, ``message``, ``wall_time_s``, ``created`` (UTC, ISO 8601) and, as
        JSON text, ``scenario`` (the resolved scenario), ``counters``, ``controller``
        and ``plant``. The same content as :meth:`dataset_layout`; ``result.nc`` is this
        dataset (written without importing xarray: :func:`servoctc.output.write_netcdf`).
        """
        import xarray as xr

        lay = self.dataset_layout()
        ds = xr.Dataset(
            {k: xr.Variable(dims, arr, attrs=at) for k, (dims, arr, at) in lay.variables.items()},
            coords={k: (k, v, at) if at else v for k, (v, at) in lay.coords.items()},
        )
        ds.attrs = dict(lay.attrs)
        return ds

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`columns` as CSV and return the path: floats as ``%.17g`` (they
        read back to the bit), NaN as an empty field, one header line. The same bytes as
        ``to_pandas().to_csv(path, index=False, float_format="%.17g")``, written without
        importing pandas (a test checks that the two agree)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        cols = self.columns()
        fmts, lists, nan = [], [], False
        for values in cols.values():
            a = np.asarray(values)
            if a.dtype.kind in "iub":
                fmts.append("%s")  # str() of the Python int / bool, as astype(str)
                lists.append(a.tolist())
            else:
                a = a.astype(float)
                nan = nan or bool(np.isnan(a).any())
                fmts.append("%.17g")
                lists.append(a.tolist())
        header = io.StringIO()
        csv.writer(header, lineterminator="\n").writerow(cols)
        # one %-format per row (a tenth of the time of formatting column by column)
        line = ",".join(fmts) + "\n"
        text = "".join(line % row for row in zip(*lists, strict=True)) if lists else ""
        if nan:  # NaN is an empty field ("%.17g" gives "nan"; no other field is "nan")
            text = _NAN_FIELD.sub("", text)
        with path.open("w", newline="") as fh:
            fh.write(header.getvalue())
            fh.write(text)
        return path

    def plot(
        self, kind: Literal["overview", "motion", "figure3"] = "overview", **kwargs: Any
    ) -> Figure:
        """A matplotlib figure of the run: ``"overview"`` (errors, inputs, constraint
        violation, Newton iterations against time) or ``"motion"`` (stroboscopic motion,
        constraint violation, servo errors; ``"figure3"``, after the paper's Fig. 3, is
        the same figure). See :mod:`servoctc.output.plotting`."""
        from ..output import plotting

        figures = {
            "overview": plotting.plot_overview,
            "motion": plotting.plot_motion,
            "figure3": plotting.plot_motion,
        }
        if kind not in figures:
            raise ConfigError(
                f"plot: kind={kind!r} is invalid; expected 'overview', 'motion' or 'figure3'"
            )
        return figures[kind](self, **kwargs)

    def summary(self, phases: tuple[float, ...] | None = None) -> dict[str, Any]:
        """Summary metrics (see :func:`servoctc.simulation.metrics.summarize`)."""
        return summarize(self, phases=phases)


def _rows(a: Any, k: int, width: int) -> np.ndarray | None:
    """An optional per-row array as ``(k, width)`` floats (a copy), or None."""
    return None if a is None else np.array(a, dtype=float).reshape(k, width)


def _or_empty(value: Mapping[str, Any] | None) -> Mapping[str, Any]:
    return {} if value is None else value


#: a CSV field that is NaN as "%.17g" writes it
_NAN_FIELD = re.compile(r"(?m)(?:^|(?<=,))nan(?=,|$)")

_DEFAULT_AXES = {1: ["x"], 2: ["x", "z"], 3: ["x", "y", "z"]}


def point_column_names(refs: tuple[str, ...]) -> dict[str, str]:
    """Point reference -> its name in the ``pos_<point>_<axis>`` columns: a body's local
    point ``"SU.O"`` is ``"O"`` when no other point reference has that short name, else it
    keeps its full reference."""
    short = {r: r.rpartition(".")[2] for r in refs}
    count: dict[str, int] = {}
    for s in short.values():
        count[s] = count.get(s, 0) + 1
    return {r: (short[r] if count[short[r]] == 1 else r) for r in refs}
