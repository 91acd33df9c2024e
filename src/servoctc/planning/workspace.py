r"""The static workspace: where the robot can hold a pose with every input within its limits.

For each pose of a grid over some outputs (by default the swinging unit's position; the
other outputs, its orientation, the climbing unit's place and the connector's height,
stay at the scenario's start values or those ``at`` gives), the static balance of the
constant task ``p`` (:func:`servoctc.equations.static_balance`)::

    g(q) = p,   phi(q) = 0,   Q_g + Q_f(q, 0) + H(q) u - Phi_q(q)^T lambda = 0

is solved for ``(q, u, lambda)``. The model is square (as many inputs as outputs), so a
balance, where there is one, fixes the inputs: the question "is there a static balance
with every cable within ``[T_min, T_max]`` and every fan within its thrust" is whether
that balance's inputs meet the limits, and the **margin** is the smallest distance of an
input to its limit (N)::

    margin = min_k min(u_k - lower_k, upper_k - u_k)      (over the finite limits)

feasible where ``margin >= 0``. (The small LP this is in general, maximise ``t`` subject
to the balance and ``lower + t <= u <= upper - t``, has the balance's ``u`` as its only
point for a square model, so its optimum is this minimum.)

**Vectorised.** All poses of a chunk are solved at once: Newton's method on the stacked
balances (the model's CasADi function ``map``-ped over the poses, a batched dense solve
of the ``(n + l + m)``-square systems), by continuation from the scenario's start pose
(``CONTINUATION`` stages along the straight line to each pose, so that a far pose starts
from a near one's balance). A pose whose Newton iteration does not converge has no
balance (``balanced`` false, margin NaN): beyond the cables' reach, or a configuration
where the equations are singular.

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
from ..equations import static_balance
from .task import rest_of

if TYPE_CHECKING:
    import pandas as pd

    from ..model import Model
    from ..scenario.scenario import Scenario

__all__ = ["WorkspaceResult", "balance_poses", "parse_axis", "workspace"]

#: the stages of the continuation from the start pose to each pose
CONTINUATION = 4
#: Newton's tolerance on the balance's residual (infinity norm) and its iterations per stage
TOL = 1e-10
MAX_ITER = 30
#: poses per chunk of work
CHUNK = 256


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


def _solve_chunk(md: Model, P: np.ndarray, w0: np.ndarray, p0: np.ndarray) -> tuple:
    """The balances of the rows of ``P`` (K x l) by continuation from ``(w0, p0)``:
    ``(W, ok)``, W K x (n + l + m)."""
    fn = static_balance(md)
    K, nw = P.shape[0], w0.size
    fmap = fn.map(K, "serial")
    W = np.tile(w0, (K, 1))
    ok = np.ones(K, dtype=bool)
    for stage in range(1, CONTINUATION + 1):
        Ps = p0 + (P - p0) * (stage / CONTINUATION)
        conv = np.zeros(K, dtype=bool)
        for it in range(MAX_ITER + 1):
            R, J = fmap(W.T, Ps.T)
            R = np.asarray(R, float).T  # K x nw
            res = np.max(np.abs(R), axis=1)
            conv = np.isfinite(res) & (res <= TOL)
            active = ok & ~conv & np.isfinite(res)
            if not np.any(active) or it == MAX_ITER:
                break
            Jb = np.asarray(J.full(), float).reshape(nw, K, nw).transpose(1, 0, 2)
            idx = np.flatnonzero(active)
            try:
                dW = np.linalg.solve(Jb[idx], R[idx][:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:  # some singular: one by one
                dW = np.zeros((idx.size, nw))
                for j, i in enumerate(idx):
                    try:
                        dW[j] = np.linalg.solve(Jb[i], R[i])
                    except np.linalg.LinAlgError:
                        ok[i] = False
            W[idx] -= dW
        ok &= conv
        W[~ok] = np.nan
    return W, ok


def balance_poses(model: Model, P: np.ndarray, w0: np.ndarray, p0: np.ndarray) -> tuple:
    """The static balances of the poses ``P`` (K x l, the model's output order) by the
    vectorised continuation of the module docstring from the balance ``w0 = [q, u,
    lambda]`` of ``p0``: ``(W, ok)``; rows without a balance are NaN."""
    P = np.atleast_2d(np.asarray(P, float))
    W = np.empty((P.shape[0], w0.size))
    ok = np.zeros(P.shape[0], dtype=bool)
    for a in range(0, P.shape[0], CHUNK):
        W[a : a + CHUNK], ok[a : a + CHUNK] = _solve_chunk(model, P[a : a + CHUNK], w0, p0)
    return W, ok


def _worker(item: tuple) -> tuple:
    """One chunk on an executor: the model built (once per process) from its ``[model]``
    spec, then :func:`_solve_chunk`."""
    from ..scenario.files import build_model
    from ..scenario.spec import ModelSpec

    start, model_spec, base_dir, P, w0, p0 = item
    md, _ = build_model(ModelSpec.model_validate(model_spec), base_dir)
    W, ok = _solve_chunk(md, P, w0, p0)
    return start, W, ok


@dataclass(frozen=True, eq=False)
class WorkspaceResult:
    """The static workspace on a grid (module docstring). Arrays of the grid's shape
    (``len(values[0]) x len(values[1]) x ...``)."""

    scenario: str
    model_name: str
    axes: tuple[str, ...]  #: the gridded outputs
    values: tuple[np.ndarray, ...]  #: their grid values
    at: dict[str, float]  #: the other outputs' values
    inputs: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    balanced: np.ndarray  #: a static balance was found
    margin: np.ndarray  #: N; NaN where no balance; feasible where >= 0
    u: np.ndarray  #: grid shape + (l,), N
    wall_time_s: float
    executor: dict[str, Any] = field(default_factory=dict)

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
        return {
            "scenario": self.scenario,
            "model": self.model_name,
            "grid": {
                a: {"start": float(v[0]), "stop": float(v[-1]), "num": int(v.size)}
                for a, v in zip(self.axes, self.values, strict=True)
            },
            "at": self.at,
            "limits": lim,
            "poses": int(self.margin.size),
            "balanced": int(np.count_nonzero(self.balanced)),
            "feasible": int(np.count_nonzero(f)),
            f"feasible_{self.measure_name}": self.feasible_measure,
            "unit": self.measure_unit,
            "max_margin": float(M[best]) if M.size and np.isfinite(M[best]) else None,
            "max_margin_at": (
                {a: float(v[i]) for a, v, i in zip(self.axes, self.values, best, strict=True)}
                if M.size and np.isfinite(M[best])
                else None
            ),
            "wall_time_s": self.wall_time_s,
            **self.executor,
        }

    def to_pandas(self) -> pd.DataFrame:
        import pandas as pd

        G = np.meshgrid(*self.values, indexing="ij")
        cols: dict[str, Any] = {a: g.ravel() for a, g in zip(self.axes, G, strict=True)}
        cols["balanced"] = self.balanced.ravel()
        cols["feasible"] = self.feasible.ravel()
        cols["margin"] = self.margin.ravel()
        for k, n in enumerate(self.inputs):
            cols[f"u_{n}"] = self.u.reshape(-1, len(self.inputs))[:, k]
        return pd.DataFrame(cols)


def workspace(
    scenario: Scenario,
    grid: Mapping[str, Sequence[float]],
    *,
    at: Mapping[str, float] | None = None,
    lower: Mapping[str, float] | None = None,
    upper: Mapping[str, float] | None = None,
    executor: Any = None,
) -> WorkspaceResult:
    """The static workspace of ``scenario``'s model on ``grid`` (module docstring).

    Parameters
    ----------
    scenario : Scenario
        Its model (square), ``[input_limits]`` (cables ``>= 0`` without them), its
        reference's start values (the outputs the grid leaves fixed) and desired start
        ``qd0`` (the guess of the first balance).
    grid : mapping of output name to values
        The gridded outputs (1 to 3 of them for the figures; any number computes).
    at : mapping of output name to float, optional
        Values of outputs that are not gridded (default: the trajectory's start values).
    lower, upper : mapping of input name to float, optional
        Replace the scenario's limits of the named inputs (N).
    executor : servoctc.sweep.executors.Executor, optional
        Where the chunks run (default: in this process). Processes and Dask need a
        scenario read from a file (the workers rebuild its model).
    """
    t0 = time.perf_counter()
    md = scenario.model
    md.require_square("the static workspace (servoctc workspace)")
    names = tuple(md.output_names)
    if not grid:
        raise ConfigError(
            f"workspace: the grid names no output; the model's outputs are {list(names)}"
        )
    for key, table in (("grid", grid), ("at", at or {})):
        for k in table:
            if k not in names:
                raise ConfigError(
                    f"workspace: {key} names output {k!r}; the model's outputs are {list(names)}"
                )
    axes = tuple(grid)
    values = tuple(np.asarray(grid[a], float).ravel() for a in axes)
    p0 = np.asarray(scenario.reference(0.0), float)
    base = p0.copy()
    for k, x in (at or {}).items():
        base[names.index(k)] = float(x)
    lo, hi = _limits(scenario, lower, upper)
    G = np.meshgrid(*values, indexing="ij")
    shape = G[0].shape
    P = np.tile(base, (G[0].size, 1))
    for a, g in zip(axes, G, strict=True):
        P[:, names.index(a)] = g.ravel()
    rest = rest_of(md, p0, scenario.qd0)
    w0 = np.concatenate([rest.q, rest.u, rest.lam])
    if executor is None or getattr(executor, "name", "serial") == "serial":
        W, ok = balance_poses(md, P, w0, p0)
        info = {"executor": "serial", "workers": 1, "chunks": -(-P.shape[0] // CHUNK)}
    else:
        W, ok = _on_executor(scenario, P, w0, p0, executor)
        info = {**executor.describe(), "chunks": -(-P.shape[0] // CHUNK)}
    n, l = md.n, md.l
    U = W[:, n : n + l]
    with np.errstate(invalid="ignore"):
        gaps = np.concatenate([U - lo, hi - U], axis=1)
    gaps = np.where(np.isfinite(gaps), gaps, np.inf)
    margin = np.min(gaps, axis=1)
    margin = np.where(ok, margin, np.nan)
    margin[np.isinf(margin)] = np.nan  # no finite limit at all: no margin to report
    at_used = {k: float(base[names.index(k)]) for k in names if k not in axes}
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
    )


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
    scenario: Scenario, P: np.ndarray, w0: np.ndarray, p0: np.ndarray, executor: Any
) -> tuple[np.ndarray, np.ndarray]:
    from ..scenario.files import source_of

    spec = source_of(scenario)
    if spec is None:
        raise ConfigError(
            "workspace: processes and Dask need a scenario read from a file (the workers "
            "rebuild its model); use the serial executor for a scenario built in code"
        )
    model_spec = spec.model.model_dump(mode="json", exclude_none=True)
    items = [(a, model_spec, None, P[a : a + CHUNK], w0, p0) for a in range(0, P.shape[0], CHUNK)]
    W = np.empty((P.shape[0], w0.size))
    ok = np.zeros(P.shape[0], dtype=bool)
    for a, Wc, okc in executor.imap_unordered(_worker, items):
        W[a : a + Wc.shape[0]], ok[a : a + Wc.shape[0]] = Wc, okc
    return W, ok
