r"""The static workspace: where the robot can hold a pose with every input within its limits.

For each pose of a grid over some outputs (by default the swinging unit's position; the
other outputs, its orientation, the climbing unit's place and the connector's height,
stay at the scenario's start values or those ``at`` gives), the static balance of the
constant task ``p`` (:func:`servoctc.equations.static_balance`)::

    g(q) = p,   phi(q) = 0,   Q_g + Q_f(q, 0) + H(q) u - Phi_q(q)^T lambda = 0

is solved for ``(q, u, lambda)``, and the **margin** is the largest ``t`` with a balance
whose inputs keep ``t`` from every finite limit (N)::

    maximise t   subject to   the balance,   lower + t <= u <= upper - t

feasible where ``margin >= 0``. For a square model (as many inputs as outputs) the
balance fixes the inputs and the margin is ``min_k min(u_k - lower_k, upper_k - u_k)``;
for a redundant one (the six-fan robot) it is an LP over the redundant inputs
(:mod:`servoctc.planning.workspace_balance`, vectorised and on the executors).

**The climbing unit free within its reach** (``free``): per pose the best margin over the
climbing unit's places in its reach, and that place
(:mod:`servoctc.planning.workspace_free`: the exact translation invariance along the
ceiling, a lattice search and a refinement by SciPy).

**Executors.** The grid is cut into chunks that run on :mod:`servoctc.sweep`'s executors
(serial, local processes or Dask); each worker builds the model once.

**The feasible volume** is the trapezoidal rule of the feasible set's indicator over the
grid's box: each feasible pose weighs ``prod_k w_k Delta_k``, with ``Delta_k`` the grid's
spacing and ``w_k`` 1 inside and 1/2 on the faces (m^3 for a 3-D grid of positions, m^2 or
m for fewer axes).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._core.errors import ConfigError
from .task import rest_of
from .workspace_balance import (
    CHUNK,
    CONTINUATION,
    MAX_ITER,
    TOL,
    balance_poses,
    chunk_worker,
    margins,
)
from .workspace_free import search_free, translation

if TYPE_CHECKING:
    import pandas as pd

    from ..model import Model
    from ..scenario.scenario import Scenario

__all__ = [
    "CHUNK",
    "CONTINUATION",
    "MAX_ITER",
    "TOL",
    "WorkspaceResult",
    "balance_poses",
    "climbing_outputs",
    "parse_axis",
    "workspace",
]


def parse_axis(text: str) -> tuple[str, np.ndarray]:
    """``"x_SU=-0.5:0.5:11"`` -> ``("x_SU", linspace(-0.5, 0.5, 11))`` (start, stop,
    number of points, at least 1), or ``"yaw=0.1"`` (one value)."""
    name, sep, rng = str(text).partition("=")
    parts = rng.split(":")
    try:
        if not sep or not name.strip() or len(parts) not in (1, 3):
            raise ValueError
        if len(parts) == 1:
            return name.strip(), np.array([float(parts[0])])
        a, b, num = float(parts[0]), float(parts[1]), int(parts[2])
        if num < 1 or not (np.isfinite(a) and np.isfinite(b)) or (num > 1 and b <= a):
            raise ValueError
    except ValueError:
        raise ConfigError(
            f"grid axis {text!r} is invalid; expected OUTPUT=START:STOP:NUM (START < STOP, "
            "NUM >= 1 points, e.g. x_SU=-0.5:0.5:11) or OUTPUT=VALUE"
        ) from None
    return name.strip(), np.linspace(a, b, num)


@dataclass(frozen=True, eq=False)
class WorkspaceResult:
    """The static workspace on a grid (module docstring). Arrays of the grid's shape
    (``len(values[0]) x len(values[1]) x ...``)."""

    scenario: str
    model_name: str
    axes: tuple[str, ...]  #: the gridded outputs
    values: tuple[np.ndarray, ...]  #: their grid values
    at: dict[str, float]  #: the values of the outputs neither gridded nor free
    inputs: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    balanced: np.ndarray  #: a static balance was found
    margin: np.ndarray  #: N; NaN where no balance; feasible where >= 0
    u: np.ndarray  #: grid shape + (l,), N
    wall_time_s: float
    executor: dict[str, Any] = field(default_factory=dict)
    #: the free outputs and their reach in metres, ``{name: (lo, hi)}``; empty: none free
    free: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: the best place of the free outputs per pose in metres: grid shape + (len(free),)
    place: np.ndarray | None = None
    #: the position of ``point_name`` in each pose's balance in metres: grid shape + (dim,)
    points: np.ndarray | None = None
    point_name: str | None = None
    redundant: bool = False  #: the margin is the LP over redundant inputs

    @property
    def feasible(self) -> np.ndarray:
        return self.balanced & (np.nan_to_num(self.margin, nan=-np.inf) >= 0.0)

    @property
    def measure_name(self) -> str:
        return {1: "length", 2: "area", 3: "volume"}.get(len(self.axes), "measure")

    @property
    def measure_unit(self) -> str:
        return {1: "m", 2: "m^2", 3: "m^3"}.get(len(self.axes), "")

    @property
    def feasible_measure(self) -> float:
        """The trapezoidal rule of the feasible indicator over the grid's box."""
        w = np.ones(self.margin.shape)
        for k, vals in enumerate(self.values):
            if vals.size < 2:
                continue
            wk = np.full(vals.size, (vals[-1] - vals[0]) / (vals.size - 1))
            wk[[0, -1]] *= 0.5
            shape = [1] * len(self.values)
            shape[k] = vals.size
            w = w * wk.reshape(shape)
        return float(np.sum(w[self.feasible]))

    def to_dict(self) -> dict[str, Any]:
        f = self.feasible
        M = np.where(self.balanced, self.margin, -np.inf)
        best = np.unravel_index(int(np.argmax(M)), M.shape) if M.size else ()
        lim = {
            n: {
                "lower": float(self.lower[k]) if np.isfinite(self.lower[k]) else None,
                "upper": float(self.upper[k]) if np.isfinite(self.upper[k]) else None,
            }
            for k, n in enumerate(self.inputs)
        }
        found = bool(M.size and np.isfinite(M[best]))
        out = {
            "scenario": self.scenario,
            "model": self.model_name,
            "grid": {
                a: {"start": float(v[0]), "stop": float(v[-1]), "num": int(v.size)}
                for a, v in zip(self.axes, self.values, strict=True)
            },
            "at": self.at,
            "limits": lim,
            "margin": "lp" if self.redundant else "balance",
            "poses": int(self.margin.size),
            "balanced": int(np.count_nonzero(self.balanced)),
            "feasible": int(np.count_nonzero(f)),
            f"feasible_{self.measure_name}": self.feasible_measure,
            "unit": self.measure_unit,
            "max_margin": float(M[best]) if found else None,
            "max_margin_at": (
                {a: float(v[i]) for a, v, i in zip(self.axes, self.values, best, strict=True)}
                if found
                else None
            ),
        }
        if self.free:
            out["free"] = {k: [float(lo), float(hi)] for k, (lo, hi) in self.free.items()}
            if found and self.place is not None:
                out["max_margin_place"] = {
                    k: float(self.place[best][j]) for j, k in enumerate(self.free)
                }
        out["wall_time_s"] = self.wall_time_s
        out.update(self.executor)
        return out

    def to_pandas(self) -> pd.DataFrame:
        import pandas as pd

        G = np.meshgrid(*self.values, indexing="ij")
        cols: dict[str, Any] = {a: g.ravel() for a, g in zip(self.axes, G, strict=True)}
        cols["balanced"] = self.balanced.ravel()
        cols["feasible"] = self.feasible.ravel()
        cols["margin"] = self.margin.ravel()
        if self.free and self.place is not None:
            for j, k in enumerate(self.free):
                cols[f"best_{k}"] = self.place.reshape(-1, len(self.free))[:, j]
        for k, n in enumerate(self.inputs):
            cols[f"u_{n}"] = self.u.reshape(-1, len(self.inputs))[:, k]
        return pd.DataFrame(cols)


def climbing_outputs(model: Model, q: Any) -> tuple[str, ...]:
    """The outputs that are a coordinate a drive acts on directly (the climbing unit's
    place: ``x_CU``, ``y_CU``): the rows of ``g_q`` that are a unit row ``e_j`` at a
    column ``j`` where some input's column of ``H`` is a multiple of ``e_j``; found from
    the model's own functions at the configuration ``q`` (no element classes asked)."""
    q = np.asarray(model.coordinate_vector(q), float)
    Gq, H = np.asarray(model.g_q(q), float), np.asarray(model.H(q), float)
    driven = {int(np.flatnonzero(col)[0]) for col in H.T if np.count_nonzero(col) == 1}
    out = []
    for k, row in enumerate(Gq):
        nz = np.flatnonzero(row)
        if nz.size == 1 and abs(row[nz[0]]) == 1.0 and int(nz[0]) in driven:
            out.append(model.output_names[k])
    return tuple(out)


def workspace(
    scenario: Scenario,
    grid: Mapping[str, Sequence[float]],
    *,
    at: Mapping[str, float] | None = None,
    lower: Mapping[str, float] | None = None,
    upper: Mapping[str, float] | None = None,
    free: Mapping[str, Sequence[float] | None] | None = None,
    accel: Mapping[str, float] | None = None,
    executor: Any = None,
) -> WorkspaceResult:
    """The static workspace of ``scenario``'s model on ``grid`` (module docstring).

    Parameters
    ----------
    scenario : Scenario
        Its model (square, or redundant: the LP margin), ``[input_limits]`` (cables
        ``>= 0`` without them), its reference's start values (the outputs the grid leaves
        fixed) and desired start ``qd0`` (the guess of the first balance).
    grid : mapping of output name to values
        The gridded outputs (1 to 3 of them for the figures; any number computes).
    at : mapping of output name to float, optional
        Values of outputs that are not gridded (default: the trajectory's start values).
    lower, upper : mapping of input name to float, optional
        Replace the scenario's limits of the named inputs (N).
    free : mapping of output name to ``(lo, hi)`` or None, optional
        Outputs free within their reach, m (:mod:`servoctc.planning.workspace_free`): per
        pose the best margin over them. ``None``: the reach is the grid's range of the
        gridded output it carries along (the ceiling above the grid). Each must carry one
        gridded output along (``x_CU`` carries ``x_SU``).
    accel : mapping of output name to float, optional
        The dynamic variant (m/s^2): the balance of the motion family in which the robot
        translates with these accelerations of the named outputs, at rest at the pose
        (module docstring); default: the static balance.
    executor : servoctc.sweep.executors.Executor, optional
        Where the chunks run (default: in this process). Processes and Dask need a
        scenario read from a file (the workers rebuild its model).
    """
    t0 = time.perf_counter()
    md = scenario.model
    if md.l_g == 0 or md.l_g > md.l:
        md.require_square("the static workspace (servoctc workspace)")
    names = tuple(md.output_names)
    if not grid:
        raise ConfigError(
            f"workspace: the grid names no output; the model's outputs are {list(names)}"
        )
    for key, table in (
        ("grid", grid),
        ("at", at or {}),
        ("free", free or {}),
        ("accel", accel or {}),
    ):
        for k in table:
            if k not in names:
                raise ConfigError(
                    f"workspace: {key} names output {k!r}; the model's outputs are {list(names)}"
                )
    both = sorted(set(grid) & set(free or {}))
    if both:
        raise ConfigError(f"workspace: {both} are both gridded and free; expected one or the other")
    axes = tuple(grid)
    values = tuple(np.asarray(grid[a], float).ravel() for a in axes)
    p0 = np.asarray(scenario.reference(0.0), float)
    base = p0.copy()
    for k, x in (at or {}).items():
        base[names.index(k)] = float(x)
    lo, hi = _limits(scenario, lower, upper)
    G = np.meshgrid(*values, indexing="ij")
    shape = G[0].shape
    rest = rest_of(md, p0, scenario.qd0) if not md.redundant else _rest_redundant(md, p0, scenario)
    w0 = np.concatenate([rest.q, rest.u, rest.lam])
    shift, family = None, {}
    if accel:
        shift, family = _accel_shift(scenario, accel, w0, p0)
        W0, ok0 = balance_poses(md, p0[None], w0, p0, shift)
        if not ok0[0]:
            raise ConfigError(
                f"workspace: no balance of the accelerated motion {dict(accel)} at the start "
                "pose; expected smaller accelerations"
            )
        w0 = W0[0]
    chunks = [0]

    def solve(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        chunks[0] += -(-P.shape[0] // CHUNK)
        if executor is None or getattr(executor, "name", "serial") == "serial":
            return balance_poses(md, P, w0, p0, shift)
        return _on_executor(scenario, P, w0, p0, executor, shift)

    place = None
    reach: dict[str, tuple[float, float]] = {}
    extra: dict[str, Any] = {}
    if free:
        reach = _reach(free, axes, values)
        fs = search_free(md, axes, values, base, reach, lo, hi, w0, p0, solve, shift)
        ok, margin, U, W = fs.ok, fs.margin, fs.U, fs.W
        reach = {k: tuple(v) for k, v in fs.info["free"].items()}  # type: ignore[misc]
        place = fs.place.reshape((*shape, len(reach)))
        extra = {k: v for k, v in fs.info.items() if k != "free"}
    else:
        P = np.tile(base, (G[0].size, 1))
        for a, g in zip(axes, G, strict=True):
            P[:, names.index(a)] = g.ravel()
        W, ok = solve(P)
        margin, U = margins(md, W, ok, P, lo, hi)
    if executor is None or getattr(executor, "name", "serial") == "serial":
        info = {"executor": "serial", "workers": 1, "chunks": chunks[0]}
    else:
        info = {**executor.describe(), "chunks": chunks[0]}
    info.update(extra)
    if accel:
        info["accel"] = {k: float(v) for k, v in accel.items()}
        info["accel_family"] = family
    point = scenario.plot_hints.get("trace_point")
    points = _points(md, W[:, : md.n], point) if point in md.point_names else None
    at_used = {
        k: float(base[names.index(k)]) for k in names if k not in axes and k not in reach
    }
    l = md.l
    return WorkspaceResult(
        scenario=scenario.name,
        model_name=md.name,
        axes=axes,
        values=values,
        at=at_used,
        inputs=tuple(md.input_names),
        lower=lo,
        upper=hi,
        balanced=ok.reshape(shape),
        margin=margin.reshape(shape),
        u=U.reshape((*shape, l)),
        wall_time_s=time.perf_counter() - t0,
        executor=info,
        free=reach,
        place=place,
        points=None if points is None else points.reshape((*shape, -1)),
        point_name=point if points is not None else None,
        redundant=md.redundant,
    )


def _reach(
    free: Mapping[str, Sequence[float] | None],
    axes: Sequence[str],
    values: Sequence[np.ndarray],
) -> dict[str, Any]:
    """The reach of each free output: given, or None (filled in by the search from the
    paired axis's range; here only checked)."""
    out: dict[str, Any] = {}
    for k, r in free.items():
        if r is None:
            out[k] = None
            continue
        try:
            a, b = (float(x) for x in r)
        except (TypeError, ValueError):
            raise ConfigError(
                f"workspace: the reach of {k!r} is {r!r}; expected (lo, hi) in m"
            ) from None
        if not (np.isfinite(a) and np.isfinite(b) and a <= b):
            raise ConfigError(
                f"workspace: the reach of {k!r} is ({a}, {b}); expected finite lo <= hi (m)"
            )
        out[k] = (a, b)
    return out


def _accel_shift(
    scenario: Scenario, accel: Mapping[str, float], w0: np.ndarray, p0: np.ndarray
) -> tuple[np.ndarray, dict[str, list[str]]]:
    """The dynamic variant's residual shift ``[0; 0; M qdd]`` and the outputs each named
    output moves with: ``qdd = sum_k a_k tau_k``, ``tau_k`` the rigid translation of the
    balance when output ``k`` moves, alone or with a climbing-unit output that carries it
    (:func:`servoctc.planning.workspace_free.translation`, checked)."""
    md = scenario.model
    climbing = climbing_outputs(md, scenario.qd0)
    qdd = np.zeros(md.n)
    family: dict[str, list[str]] = {}
    for k, a in accel.items():
        tau = None
        for group in [(k,)] + [(k, f) for f in climbing if f != k]:
            tau = translation(md, group, w0, p0)
            if tau is not None:
                family[k] = list(group)
                break
        if tau is None:
            raise ConfigError(
                f"workspace: accel names {k!r}, but moving it (alone or with the climbing "
                f"unit's {list(climbing)}) does not translate the balance; the dynamic "
                "variant needs a rigid translation (e.g. x_SU, y_SU, z_SU)"
            )
        qdd += float(a) * tau
    shift = np.zeros(md.n + md.l_g + md.m)
    shift[md.l_g + md.m :] = np.asarray(md.M, float) @ qdd
    return shift, family


def _rest_redundant(md: Model, p0: np.ndarray, scenario: Scenario) -> Any:
    """The start balance of a redundant model: the minimum-norm Newton iteration from the
    desired start with zero inputs and multipliers."""
    from types import SimpleNamespace

    w = np.concatenate([np.asarray(scenario.qd0, float), np.zeros(md.l + md.m)])
    W, ok = balance_poses(md, p0[None], w, p0)
    if not ok[0]:
        raise ConfigError(f"workspace: no static balance of {md.name!r} at the start pose")
    n, l = md.n, md.l
    return SimpleNamespace(q=W[0, :n], u=W[0, n : n + l], lam=W[0, n + l :])


def _points(md: Model, Q: np.ndarray, name: str) -> np.ndarray:
    """The position of point ``name`` at the rows of ``Q`` (K x n; NaN rows stay NaN)."""
    fn = md.functions["positions"].map(Q.shape[0], "serial")
    P = np.asarray(fn(np.nan_to_num(Q.T)), float)  # (dim * points) x K
    dim, k = len(md.axes), md.point_names.index(name)
    npts = len(md.point_names)
    out = P.reshape(dim, Q.shape[0], npts)[:, :, k].T.copy()
    out[~np.all(np.isfinite(Q), axis=1)] = np.nan
    return out


def _limits(
    scenario: Scenario, lower: Mapping[str, float] | None, upper: Mapping[str, float] | None
) -> tuple[np.ndarray, np.ndarray]:
    md = scenario.model
    if scenario.limits is not None:
        lo, hi = scenario.limits.bounds(md)
    else:
        lo = np.array([0.0 if n in md.unilateral_inputs else -np.inf for n in md.input_names])
        hi = np.full(md.l, np.inf)
    names = tuple(md.input_names)
    for key, table, arr in (("lower", lower, lo), ("upper", upper, hi)):
        for k, x in (table or {}).items():
            if k not in names:
                raise ConfigError(
                    f"workspace: {key} names input {k!r}; the model's inputs are {list(names)}"
                )
            arr[names.index(k)] = float(x)
    bad = [names[k] for k in range(md.l) if lo[k] > hi[k]]
    if bad:
        raise ConfigError(f"workspace: the lower limit is above the upper limit for {bad}")
    return lo, hi


def _on_executor(
    scenario: Scenario,
    P: np.ndarray,
    w0: np.ndarray,
    p0: np.ndarray,
    executor: Any,
    shift: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    from ..scenario.files import source_of

    spec = source_of(scenario)
    if spec is None:
        raise ConfigError(
            "workspace: processes and Dask need a scenario read from a file (the workers "
            "rebuild its model); use the serial executor for a scenario built in code"
        )
    model_spec = spec.model.model_dump(mode="json", exclude_none=True)
    items = [
        (a, model_spec, None, P[a : a + CHUNK], w0, p0, shift) for a in range(0, P.shape[0], CHUNK)
    ]
    W = np.empty((P.shape[0], w0.size))
    ok = np.zeros(P.shape[0], dtype=bool)
    for a, Wc, okc in executor.imap_unordered(chunk_worker, items):
        W[a : a + Wc.shape[0]], ok[a : a + Wc.shape[0]] = Wc, okc
    return W, ok
