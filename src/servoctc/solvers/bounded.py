r"""The bounded, prioritised step solver: eq. (8) with input bounds and soft servo-constraints.

Newton solves the paper's square system: every servo-constraint holds exactly, whatever
input that takes (a cable may have to push). :class:`Bounded` solves instead, for
``z = [q^d, y^d, u, lambda^d]`` of one step::

    minimise    1/2 sum_j  omega_j (g_j(q^d) - p_j)^2          soft servo-constraints
              + 1/2 eps sum_k (W_k (u_k - uref_k))^2             regularisation
    subject to  the Backward-Euler rows of eq. (8)             (positions, velocities)
                phi(q^d) = 0                                    geometric constraints
                g_j(q^d) = p_j  for every hard j                hard servo-constraints
                u_min <= u <= u_max                             input bounds (cables: T_min)

Priorities. Every servo-constraint is *hard* (an equality, the default) or *soft* with a
``level`` (1 = most important) and a ``weight``. Between levels the solver is
**strongly weighted**, not lexicographic: a soft row of level ``k`` has
``omega_j = weight_j * level_ratio**-(k-1) / h^4`` (``h^4`` makes the residual an
acceleration, ``r / h^2`` in m/s^2, comparable across outputs and with the input's
effect). One QP per iteration serves every level; with the default ``level_ratio =
1e4`` a level's residual costs 10^4 times its successor's.

Regularisation. ``eps`` (1/kg^2 with the scaling above; default 1e-16) and the weights
``W`` settle what the task leaves free. With the default it moves a met soft
servo-constraint by about ``0.1 eps / (weight level_ratio^-(k-1))`` m on the paper's
robot (1e-17 m at level 1, 1e-13 m at level 2), far below the tolerance; for a
non-redundant robot (as many inputs as servo-constraints) it only keeps the problem
strictly convex.

Algorithm (Gauss-Newton SQP). At the iterate ``z``, with ``J = dF/dz`` (Newton's
Jacobian) the linearised problem is condensed onto the soft rows' residuals ``e``::

    J dz = -F + E_S e      (E_S: the unit columns of the soft rows)
    =>  dz = dz_N + G e,   dz_N = -J^-1 F (the Newton step),  G = J^-1 E_S

so the equalities hold by construction and the soft rows' linearised residuals are ``e``
exactly. What remains is a QP in ``e`` (as many unknowns as soft rows) with the input
bounds as ``2 l`` rows, solved by :func:`~servoctc.solvers.qp.dual_active_set`. With every
servo-constraint hard there is no ``e``: the step is the Newton step and the iteration is
Newton's; with soft rows and no bound active the QP's solution is ``e ~ 0`` and the
iterates are Newton's to the regularisation's bias.

Stopping rule: ``||F||_inf <= tol`` over every row (Newton's rule: every soft constraint
met), or ``||F_E||_inf <= tol`` over the equality rows with the last step
``||dz||_inf <= step_tol`` (a released soft constraint: the iteration has settled on the
compromise). A QP with no solution (the bounds cannot be met with the hard
servo-constraints) ends the step with status ``INFEASIBLE``; with every servo-constraint
hard the iteration is Newton's and the bounds are checked at its root (an intermediate
Newton step may cross a bound that the root respects).

Redundant inputs (``l > l_g``: more inputs than servo-constraints, e.g. the six-fan
ACROBOTER). ``J`` is then ``(nz - r) x nz`` with ``r = l - l_g``: the equality rows leave an
``r``-dimensional null space that only the regularisation sees. The solver squares the
system with ``r`` rows ``C dz = w`` that fix the increments of ``r`` chosen inputs
(``redundant``, a parametrisation of the null space: any ``r`` inputs whose removal leaves
a square step; for the fan pairs, one fan of each pair)::

    [J; C] dz = [-F + E_S e; w]
    =>  dz = dz_N + G e + K w,   K = [J; C]^-1 [0; I_r] (a basis of J's null space)

and the QP's unknowns are ``[e, w]`` (``ns + r``). ``eps > 0`` and every ``W_k > 0`` make
it strictly convex in ``w``; ``K`` is scaled by ``1/sqrt(eps)`` so that the ``w`` block of
the QP's Hessian is of order one. The solution does not depend on the choice of
``redundant`` (it only parametrises the null space), unless that choice makes ``[J; C]``
singular (status ``SINGULAR``). With ``r = 0`` this is the square algorithm above,
unchanged. The redundant directions are linear in ``u`` (``H(q) u``), so every QP meets
the bounds and settles them exactly: with ``u_ref = 0`` a pair of opposed fans never
runs both fans (one sits on its lower bound 0).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from pydantic import Field

from .._core import validate as v
from .._core.bounds import MAGNITUDES, WORK_BOUNDS
from .._core.errors import ConfigError
from .._core.schema import Positive, StrictSpec
from .._core.status import Status
from .base import FileTable, StepLayout, StepProblem, StepReport, TableContext
from .newton import Newton
from .qp import QP_TOL, dual_active_set

__all__ = ["Bounded", "BoundedPlan", "BoundedSpec", "ServoPrioritySpec"]

_OWNER = "Bounded"


def _pairs(key: str, value: Any, bound: str = "input") -> tuple[tuple[str, float], ...]:
    """A table ``{input: number}`` as pairs, each number in ``MAGNITUDES[bound]``."""
    pairs = v.named_numbers(_OWNER, key, value, error=ConfigError)
    for k, x in pairs:
        MAGNITUDES[bound].check(_OWNER, f"{key}[{k!r}]", x)
    return pairs


def effective_weight(weight: float, level: int, level_ratio: float, h: float) -> float:
    """``omega = weight * level_ratio**-(level - 1) / h**4`` (0.0 where it underflows,
    ``inf`` where it overflows): the weight of a soft servo-constraint's squared residual
    in the QP (the module docstring)."""
    try:
        return weight * level_ratio ** (1 - level) / h**4
    except OverflowError:  # h**4 beyond a float
        return 0.0


def weight_problem(name: str, weight: float, level: int, level_ratio: float, h: float) -> str:
    """Why the effective weight of soft servo-constraint ``name`` is unusable (not a
    normal positive float: it underflows to a subnormal or 0, or overflows), or ``""``."""
    omega = effective_weight(weight, level, level_ratio, h)
    if sys.float_info.min <= omega < math.inf:
        return ""
    return (
        f"the effective weight of soft servo-constraint {name!r}, weight * "
        f"level_ratio^-(level - 1) / h^4 = {weight:g} * {level_ratio:g}^-{level - 1} / "
        f"{h:g}^4 = {omega:g}, is not a normal positive number (the constraint would be "
        "ignored or swamp the QP); give it a larger weight or a lower level, or a smaller "
        "level_ratio"
    )


def _priority(name: str, spec: Any) -> tuple[str, int, float]:
    """``(name, level, weight)``; level 0 is hard."""
    where = f"{_OWNER}: priorities[{name!r}]={spec!r} is invalid"
    if isinstance(spec, str):
        if spec == "hard":
            return (name, 0, 0.0)
        raise ConfigError(f"{where}; expected 'hard' or {{level = k, weight = w}}")
    if isinstance(spec, Mapping):
        unknown = set(spec) - {"level", "weight", "hard"}
        if unknown:
            raise ConfigError(f"{where}; unknown key(s) {sorted(unknown)}")
        if spec.get("hard", False):
            return (name, 0, 0.0)
        level, weight = spec.get("level", 1), spec.get("weight", 1.0)
    elif isinstance(spec, tuple | list) and len(spec) == 2:
        level, weight = spec
    else:
        raise ConfigError(f"{where}; expected 'hard' or {{level = k, weight = w}}")
    if not MAGNITUDES["servo.level"].holds(level):
        raise ConfigError(
            f"{where}; the level must be {MAGNITUDES['servo.level'].expected} (1 = most important)"
        )
    w = MAGNITUDES["servo.weight"].check(_OWNER, f"priorities[{name!r}].weight", weight)
    return (name, int(level), w)


class BoundedPlan(NamedTuple):
    """A :class:`Bounded` solver resolved against one step layout (arrays in the model's
    order)."""

    soft: np.ndarray  #: indices (into the outputs) of the soft servo-constraints
    level: np.ndarray  #: their levels
    omega_h: np.ndarray  #: their weights before the 1/h^4 scaling
    lower: np.ndarray  #: per input, -inf where unbounded (N)
    upper: np.ndarray  #: per input, +inf where unbounded (N)
    W2: np.ndarray  #: squared regularisation weights per input
    u_ref: np.ndarray  #: regularisation reference per input (N)
    free: np.ndarray  #: indices of the inputs that parametrise the redundant directions


#: the file schemas of the bounded solver's numbers (their ranges:
#: :data:`~servoctc._core.bounds.MAGNITUDES`)
_Level = MAGNITUDES["servo.level"].schema
_Weight = MAGNITUDES["servo.weight"].schema
_Epsilon = MAGNITUDES["epsilon"].schema
_LevelRatio = MAGNITUDES["level_ratio"].schema
_StepTol = MAGNITUDES["step_tol"].schema
_InputWeight = MAGNITUDES["input_weight"].schema
_InputValue = MAGNITUDES["input"].schema


class ServoPrioritySpec(StrictSpec):
    """A soft servo-constraint of ``[servo_constraints]``: its ``level`` (1 = most
    important) and ``weight`` within the level."""

    level: _Level = 1
    weight: _Weight = 1.0


class BoundedSpec(StrictSpec):
    """``[bounded]``: the options of :class:`~servoctc.solvers.Bounded` beyond ``tol`` and
    ``max_iter`` (which ``[newton]`` gives)."""

    epsilon: _Epsilon = 1e-16
    level_ratio: _LevelRatio = 1e4
    step_tol: _StepTol = 1e-9
    release_tol: Positive = 1e-8
    input_weights: dict[str, _InputWeight] = Field(default_factory=dict)
    u_ref: dict[str, _InputValue] = Field(default_factory=dict)
    #: a redundant input set's parametrising inputs (default: found from the model)
    redundant: list[str] = Field(default_factory=list)


@dataclass(frozen=True, slots=True)
class Bounded:
    """Servo-constraint step with input bounds and priorities (see the module docstring).

    A scenario file selects it with ``solver = "bounded"``: the priorities come from
    ``[servo_constraints]``, the bounds from ``[input_limits]``, ``tol`` and ``max_iter``
    from ``[newton]`` and the rest from ``[bounded]`` (:meth:`from_tables`).

    Parameters
    ----------
    priorities : mapping of output name to ``"hard"`` or ``{"level": k, "weight": w}``
        Unnamed outputs are hard. Levels start at 1 (most important).
    lower, upper : mapping of input name to float
        Input bounds, N (a cable's minimum tension is its ``lower``); unnamed inputs
        are unbounded on that side.
    tol : float
        On ``||F||_inf`` (Newton's meaning) over the equality rows.
    max_iter : int
        Gauss-Newton updates per step at most (status ``MAX_ITER`` beyond).
    h : float or None
        The control step, s, for the ``1/h^4`` scaling of the soft weights; the
        controller fills it in (``for_controller``).
    epsilon : float
        Regularisation weight ``eps`` (default 1e-16).
    input_weights, u_ref : mapping of input name to float
        ``W_k`` (default 1) and ``uref_k`` (default 0 N: the least-weighted-norm inputs).
    level_ratio : float
        Weight ratio between consecutive levels (default 1e4).
    step_tol : float
        ``||dz||_inf`` below which an iteration with a released soft constraint has
        settled (SI units of ``z``; default 1e-9).
    release_tol : float
        A soft servo-constraint counts as released (not met) at a step when
        ``|g_j - p_j| > release_tol`` (the output's unit; default 1e-8).
    max_qp_changes : int
        Active-set changes per QP at most.
    redundant : sequence of input names
        For a model with more inputs ``l`` than servo-constraints ``l_g``: the ``l - l_g``
        inputs whose increments parametrise the redundant directions (any set whose
        removal leaves a square step; the result does not depend on it). The controller
        fills it in from the model when empty (an input whose column of ``H(q)`` is a
        multiple of an earlier input's, such as the second fan of an opposed pair).
    """

    name: ClassVar[str] = "bounded"
    label: ClassVar[str] = "the bounded step solver"
    options_table: ClassVar[str] = "bounded"
    needs_square_step: ClassVar[bool] = False
    supports_redundant: ClassVar[bool] = True
    supports_bounds: ClassVar[bool] = True
    reports_active_set: ClassVar[bool] = True
    c_method: ClassVar[int] = 1
    file_tables: ClassVar[Mapping[str, FileTable]] = {
        "servo_constraints": FileTable(
            dict[str, Literal["hard"] | ServoPrioritySpec], dict, needs_solver="priorities"
        ),
        "bounded": FileTable(BoundedSpec, BoundedSpec),
    }

    priorities: Any = ()
    lower: Any = ()
    upper: Any = ()
    tol: float = 1e-10
    max_iter: int = 20
    h: float | None = None
    epsilon: float = 1e-16
    input_weights: Any = ()
    u_ref: Any = ()
    level_ratio: float = 1e4
    step_tol: float = 1e-9
    release_tol: float = 1e-8
    max_qp_changes: int = 100
    redundant: Any = ()

    def __post_init__(self) -> None:
        pr = self.priorities
        if isinstance(pr, Mapping):
            pr = tuple(pr.items())
        if pr and isinstance(pr[0], tuple) and len(pr[0]) == 3 and isinstance(pr[0][1], int):
            items = tuple(_priority(n, "hard" if lv == 0 else (lv, w)) for n, lv, w in pr)
        else:
            items = tuple(_priority(str(n), s) for n, s in pr)
        object.__setattr__(self, "priorities", items)
        object.__setattr__(self, "lower", _pairs("lower", self.lower))
        object.__setattr__(self, "upper", _pairs("upper", self.upper))
        weights = _pairs("input_weights", self.input_weights, "input_weight")
        object.__setattr__(self, "input_weights", weights)
        object.__setattr__(self, "u_ref", _pairs("u_ref", self.u_ref))
        red = (self.redundant,) if isinstance(self.redundant, str) else self.redundant
        try:
            red = tuple(red)
        except TypeError:
            red = None
        if red is None or not all(isinstance(x, str) for x in red) or len(set(red)) < len(red):
            raise ConfigError(
                f"{_OWNER}: redundant={self.redundant!r} is invalid; expected distinct input names"
            )
        object.__setattr__(self, "redundant", red)
        lo, hi = dict(self.lower), dict(self.upper)
        for k in set(lo) & set(hi):
            if lo[k] > hi[k]:
                raise ConfigError(
                    f"{_OWNER}: the bounds of input {k!r} are infeasible: lower {lo[k]:g} N > "
                    f"upper {hi[k]:g} N"
                )
        for key in ("tol", "release_tol"):
            object.__setattr__(
                self, key, v.positive(_OWNER, key, getattr(self, key), error=ConfigError)
            )
        for key in ("level_ratio", "epsilon", "step_tol"):
            object.__setattr__(self, key, MAGNITUDES[key].check(_OWNER, key, getattr(self, key)))
        if self.h is not None:
            object.__setattr__(self, "h", v.positive(_OWNER, "h", self.h, error=ConfigError))
            for name, lv, w in self.priorities:
                why = lv and weight_problem(name, w, lv, self.level_ratio, self.h)
                if why:
                    raise ConfigError(f"{_OWNER}: {why}")
        for key, bound in (
            ("max_iter", "newton.max_iter"),
            ("max_qp_changes", "bounded.max_qp_changes"),
        ):
            WORK_BOUNDS[bound].check(_OWNER, key, getattr(self, key))

    # -- what the controller and the backends read -------------------------------------
    def with_redundant(self, names: tuple[str, ...]) -> Bounded:
        """The same solver with ``redundant`` filled in (kept if already given)."""
        if self.redundant or not names:
            return self
        return dataclasses.replace(self, redundant=tuple(names))

    def with_step(self, h: float) -> Bounded:
        """The same solver with the control step ``h`` (s) filled in."""
        if self.h == h:
            return self
        return dataclasses.replace(self, h=float(h))

    def for_controller(
        self, h: float, layout: StepLayout, redundant: tuple[str, ...] = ()
    ) -> Bounded:
        """The solver with the control step ``h`` and (for a redundant input set, unless
        given) the controller's ``redundant`` inputs filled in; its names are checked
        against ``layout`` now (a ConfigError names an unknown output or input)."""
        solver = self.with_step(h)
        if layout.l > layout.lg:
            solver = solver.with_redundant(redundant)
        solver.plan(layout)
        return solver

    def structured(self, nz: int) -> bool:
        """Never: the QP needs the dense Jacobian."""
        return False

    @property
    def soft_outputs(self) -> tuple[str, ...]:
        return tuple(n for n, lv, _ in self.priorities if lv > 0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": "bounded",
            "priorities": {
                n: "hard" if lv == 0 else {"level": lv, "weight": w} for n, lv, w in self.priorities
            },
            "lower": dict(self.lower),
            "upper": dict(self.upper),
            "tol": self.tol,
            "max_iter": self.max_iter,
            "epsilon": self.epsilon,
            "input_weights": dict(self.input_weights),
            "u_ref": dict(self.u_ref),
            "level_ratio": self.level_ratio,
            "step_tol": self.step_tol,
            "release_tol": self.release_tol,
            "between_levels": "strongly weighted",
            **({"redundant": list(self.redundant)} if self.redundant else {}),
        }

    def record(self) -> dict[str, dict[str, Any]]:
        """A scenario's record: the ``[newton]`` table it reads (``tol``, ``max_iter``; the
        rest Newton's defaults) as ``"newton"``, and its options as ``"solver"``."""
        newton = {**Newton().to_dict(), "tol": self.tol, "max_iter": self.max_iter}
        return {"newton": newton, "solver": self.to_dict()}

    @classmethod
    def from_tables(cls, tables: Mapping[str, Any], context: TableContext) -> Bounded | None:
        """The solver of a scenario file's ``solver = "bounded"``: priorities from
        ``[servo_constraints]``, bounds from ``[input_limits]`` (``context.bounds``),
        ``tol`` and ``max_iter`` from ``[newton]`` (which must ask for the exact Jacobian,
        and is validated as Newton's table), the rest from ``[bounded]``; names checked
        against the model's outputs and inputs."""
        nw, bd = tables[Newton.options_table], tables[cls.options_table]
        sc = tables["servo_constraints"]
        lay = context.layout
        problems = 0

        def report(loc: tuple, message: str, value: Any = ...) -> None:
            nonlocal problems
            problems += 1
            context.report(loc, message, value)

        if nw.jacobian != "exact":
            report(
                ("newton", "jacobian"),
                'the bounded step solver uses the exact Jacobian; expected "exact"',
                nw.jacobian,
            )
        for name in sc:
            if name not in lay.outputs:
                report(
                    ("servo_constraints", name),
                    f"unknown servo-constraint; the model's outputs are {list(lay.outputs)}",
                )
        for key in ("input_weights", "u_ref", "redundant"):
            for name in getattr(bd, key):
                if name not in lay.inputs:
                    report(
                        ("bounded", key, name),
                        f"unknown input; the model's inputs are {list(lay.inputs)}",
                    )
        if problems:
            return None
        lower, upper = {}, {}
        if context.bounds is not None:
            lo, hi = context.bounds
            for k, nm in enumerate(lay.inputs):
                if np.isfinite(lo[k]):
                    lower[nm] = float(lo[k])
                if np.isfinite(hi[k]):
                    upper[nm] = float(hi[k])
                if lo[k] > hi[k]:
                    report(
                        ("input_limits",),
                        f"the bounds of input {nm!r} are infeasible: lower {lo[k]:g} N > "
                        f"upper {hi[k]:g} N",
                    )
        red = list(bd.redundant)
        r = lay.l - lay.lg
        if len(set(red)) < len(red):
            report(("bounded", "redundant"), "expected distinct input names", red)
        elif red and len(red) != r:
            report(
                ("bounded", "redundant"),
                f"expected {r} input name(s): the model has {lay.l} inputs for {lay.lg} "
                "servo-constraints"
                + (
                    ", so there is no redundant direction to parametrise"
                    if r == 0
                    else "; name the inputs that parametrise the redundant directions, e.g. "
                    "one fan of each opposed pair"
                ),
                red,
            )
        if r > 0:  # the regularisation settles the redundant inputs (_plan's check)
            if bd.epsilon <= 0:
                report(
                    ("bounded", "epsilon"),
                    f"expected a number > 0: a redundant input set ({lay.l} inputs, "
                    f"{lay.lg} servo-constraints) is settled by the regularisation",
                    bd.epsilon,
                )
            for nm, w in bd.input_weights.items():
                if w <= 0:
                    report(
                        ("bounded", "input_weights", nm),
                        "expected a number > 0: a redundant input set is settled by the "
                        "regularisation of every input",
                        w,
                    )
        for nm, p in sc.items():
            if p != "hard":
                why = weight_problem(nm, p.weight, p.level, bd.level_ratio, context.h)
                if why:
                    report(("servo_constraints", nm), why)
        if problems:
            return None
        pr = {
            nm: "hard" if p == "hard" else {"level": p.level, "weight": p.weight}
            for nm, p in sc.items()
        }
        opts = bd.model_dump()
        opts["redundant"] = tuple(opts["redundant"])
        try:
            solver = cls(
                priorities=pr,
                lower=lower,
                upper=upper,
                tol=nw.tol,
                max_iter=nw.max_iter,
                h=context.h,
                **opts,
            )
        except ConfigError as exc:  # what the checks above do not foresee
            report(("bounded",), str(exc))
            return None
        Newton.from_tables(tables, context)  # [newton] is Newton's table: its checks hold
        return solver

    def report_spec(self) -> dict[str, Any]:
        """What a run records to report active bounds and released soft
        servo-constraints (:func:`servoctc.simulation.metrics.bound_activity`)."""
        return {
            "lower": dict(self.lower),
            "upper": dict(self.upper),
            "soft": list(self.soft_outputs),
            "release_tol": self.release_tol,
        }

    def evaluations(self, iterations: Any, nz: int) -> tuple[Any, Any]:
        """Jacobian and residual evaluations of a solve of ``iterations`` updates."""
        return iterations + 1, iterations + 1

    def infeasible_cause(self, problem: StepProblem, z0: np.ndarray) -> dict | None:
        """Why an ``INFEASIBLE`` step had no solution: the step solved again with every
        hard servo-constraint made soft (one level above the soft ones), from the same warm
        start. The nearest bounded solution names the bounds it sits on and the hard
        servo-constraint it misses most (``{"constraint", "miss", "bounds"}``). ``None``
        when that solve fails too."""
        lay = problem.layout
        hard = [nm for nm in lay.outputs if nm not in self.soft_outputs]
        pr = {nm: {"level": 1, "weight": 1.0} for nm in hard}
        for nm, lv, w in self.priorities:
            if lv > 0:
                pr[nm] = {"level": lv + 1, "weight": w}
        elastic = dataclasses.replace(self, priorities=pr, max_iter=max(50, self.max_iter))
        rep = elastic.solve(problem, z0)
        if rep.status is not Status.OK and rep.status is not Status.MAX_ITER:
            return None
        z = rep.z
        F = problem.residual(z).copy()
        servo = F[lay.servo_rows]
        miss = {nm: float(servo[lay.outputs.index(nm)]) for nm in hard}
        worst = max(miss, key=lambda k: abs(miss[k])) if miss else None
        plan = self.plan(lay)
        u = z[lay.u_slice]
        at = []
        for k, nm in enumerate(lay.inputs):
            for side, b in (("lower", plan.lower[k]), ("upper", plan.upper[k])):
                if np.isfinite(b) and abs(u[k] - b) <= 1e-6 * (1 + abs(b)):
                    at.append((nm, side, float(b)))
        return {"constraint": worst, "miss": miss.get(worst, float("nan")), "bounds": at}

    def plan(self, layout: StepLayout) -> BoundedPlan:
        """The solver's arrays for ``layout`` (names checked: a ConfigError names an
        unknown output or input)."""
        return _plan(self, layout)

    def omega(self, plan: BoundedPlan) -> np.ndarray:
        if self.h is None:
            raise ConfigError(
                f"{_OWNER}: the control step h is not set; the controller sets it "
                "(ServoConstraintCTC(..., solver=Bounded(...))) or give h="
            )
        return plan.omega_h / self.h**4

    # -- the iteration ----------------------------------------------------------------
    def solve(self, problem: StepProblem, z0: np.ndarray) -> StepReport:
        lay = problem.layout
        plan = self.plan(lay)
        omega = self.omega(plan)
        z = np.asarray(z0, dtype=float).copy()
        us = lay.u_slice
        rows_s = 2 * lay.n + plan.soft
        eq = np.ones(lay.nz, dtype=bool)
        eq[rows_s] = False
        ns = plan.soft.size
        nf, r = lay.nf, plan.free.size
        eq = eq[:nf]
        # right-hand sides [E_S, [0; I_r]] of the squared system [J; C] (r = 0: E_S)
        E = np.zeros((lay.nz, ns + r))
        E[rows_s, np.arange(ns)] = 1.0
        E[nf + np.arange(r), ns + np.arange(r)] = 1.0
        Fa = np.zeros(lay.nz)
        if r:
            C = np.zeros((r, lay.nz))
            C[np.arange(r), 2 * lay.n + plan.free] = 1.0
            wscale = 1.0 / np.sqrt(self.epsilon)
        res = res0 = float("nan")
        changes = 0
        last_step = np.inf
        nres = njac = 0
        for it in range(self.max_iter + 1):
            F, J = problem.residual_and_jacobian(z)
            nres += 1
            njac += 1
            full = float(np.max(np.abs(F))) if F.size else 0.0
            res = float(np.max(np.abs(F[eq]))) if eq.any() else 0.0
            if it == 0:
                res0 = res
            if not np.isfinite(full):
                return StepReport(z, Status.NONFINITE, it, res, res0, njac, nres, changes)
            if full <= self.tol or (res <= self.tol and last_step <= self.step_tol):
                if ns + r == 0 and not _within(z[us], plan):  # the hard root breaks a bound
                    return StepReport(z, Status.INFEASIBLE, it, res, res0, njac, nres, changes)
                return StepReport(z, Status.OK, it, res, res0, njac, nres, changes)
            if it == self.max_iter:
                break
            if r:
                Fa[:nf] = F
                J = np.vstack([J, C])
            else:
                Fa = F
            try:
                X = np.linalg.solve(J, np.column_stack([Fa, E]))
            except np.linalg.LinAlgError:
                return StepReport(z, Status.SINGULAR, it, res, res0, njac, nres, changes)
            dzN, G = -X[:, 0], X[:, 1:]
            if r:
                G[:, ns:] *= wscale
            uN = z[us] + dzN[us]
            e, status, nchg = self._qp(plan, omega, uN, G[us])
            changes += nchg
            if status != "ok":
                st = {"infeasible": Status.INFEASIBLE, "singular": Status.SINGULAR}.get(
                    status, Status.MAX_ITER
                )
                return StepReport(z, st, it, res, res0, njac, nres, changes)
            dz = dzN + G @ e
            last_step = float(np.max(np.abs(dz)))
            z = z + dz
        return StepReport(z, Status.MAX_ITER, self.max_iter, res, res0, njac, nres, changes)

    def _qp(
        self, plan: BoundedPlan, omega: np.ndarray, uN: np.ndarray, Gu: np.ndarray
    ) -> tuple[np.ndarray, str, int]:
        """The condensed QP in the soft residuals ``e`` (and the scaled null-space
        coordinates ``w`` of a redundant input set, the last ``r`` entries):
        ``(e, status, changes)``."""
        lo, hi = plan.lower, plan.upper
        up, dn = np.isfinite(hi), np.isfinite(lo)
        ns, k = omega.size, Gu.shape[1]
        if k == 0:  # every servo-constraint hard: the Newton step; bounds checked at the root
            return np.zeros(0), "ok", 0
        eps = self.epsilon
        WG = plan.W2[:, None] * Gu
        Q = eps * (Gu.T @ WG)
        Q[np.arange(ns), np.arange(ns)] += omega
        c = eps * (WG.T @ (uN - plan.u_ref))
        N = np.hstack([Gu[up].T, -Gu[dn].T])
        b = np.concatenate([hi[up] - uN[up], uN[dn] - lo[dn]])
        r = dual_active_set(Q, c, N, b, max_changes=self.max_qp_changes)
        return r.e, r.status, r.changes


def _within(u: np.ndarray, plan: BoundedPlan) -> bool:
    lo, hi = plan.lower, plan.upper
    return bool(
        np.all(u <= hi + QP_TOL * (1 + np.abs(hi))) and np.all(u >= lo - QP_TOL * (1 + np.abs(lo)))
    )


@functools.lru_cache(maxsize=64)
def _plan(solver: Bounded, layout: StepLayout) -> BoundedPlan:
    outs, ins = layout.outputs, layout.inputs
    soft, level, om = [], [], []
    for name, lv, w in solver.priorities:
        if name not in outs:
            raise ConfigError(
                f"{_OWNER}: priorities name output {name!r}; the model's outputs are {list(outs)}"
            )
        if lv > 0:
            soft.append(outs.index(name))
            level.append(lv)
            om.append(w * solver.level_ratio ** (-(lv - 1)))
    order = np.argsort(soft, kind="stable")

    def per_input(key: str, pairs: tuple, default: float) -> np.ndarray:
        a = np.full(len(ins), default)
        for name, x in pairs:
            if name not in ins:
                raise ConfigError(
                    f"{_OWNER}: {key} names input {name!r}; the model's inputs are {list(ins)}"
                )
            a[ins.index(name)] = x
        return a

    W = per_input("input_weights", solver.input_weights, 1.0)
    r = len(ins) - len(outs)
    free = []
    for name in solver.redundant:
        if name not in ins:
            raise ConfigError(
                f"{_OWNER}: redundant names input {name!r}; the model's inputs are {list(ins)}"
            )
        free.append(ins.index(name))
    if len(free) != r:
        raise ConfigError(
            f"{_OWNER}: the model has {len(ins)} inputs for {len(outs)} servo-constraints, so "
            f"redundant must name {r} input(s) (got {list(solver.redundant)}): the inputs that "
            "parametrise the redundant directions, e.g. one fan of each opposed pair"
        )
    if r and (solver.epsilon <= 0 or np.any(W <= 0)):
        raise ConfigError(
            f"{_OWNER}: a redundant input set ({len(ins)} inputs, {len(outs)} "
            "servo-constraints) needs epsilon > 0 and every input weight > 0 (the "
            f"regularisation settles the redundant inputs); got epsilon={solver.epsilon!r}, "
            f"input_weights={dict(solver.input_weights)}"
        )
    return BoundedPlan(
        soft=np.asarray(soft, dtype=int)[order],
        level=np.asarray(level, dtype=int)[order],
        omega_h=np.asarray(om, dtype=float)[order],
        lower=per_input("lower", solver.lower, -np.inf),
        upper=per_input("upper", solver.upper, np.inf),
        W2=W * W,
        u_ref=per_input("u_ref", solver.u_ref, 0.0),
        free=np.sort(np.asarray(free, dtype=int)),
    )
