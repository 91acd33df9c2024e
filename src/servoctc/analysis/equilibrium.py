r"""Static equilibria of a constant task: where the sampled closed loop comes to rest.

For a constant task ``p`` the closed loop of :func:`servoctc.simulate` has the fixed point
``q = q^d = q*``, ``qdot = y^d = 0`` where ``q*`` with ``u*, lambda*`` solves the square
static problem (``n + l + m`` equations and unknowns)::

    g(q*) = p,   phi(q*) = 0,   Q_g + H(q*) u* - Phi_q(q*)^T lambda* = 0

(:func:`equilibrium`). The uncontrolled coordinates (for the ACROBOTER the connector's
``x2``) come out of the static balance. Other fixed points with ``q != q^d`` would need
the plant at rest under ``u`` at ``q`` and the controller at rest at ``q^d`` with the PD
force ``K_P (q^d - q)`` balancing the difference; this is again a square system, so such
points are isolated, but they are not searched for here (a continuum of fixed points would
show as an eigenvalue 1 of the one-step map's Jacobian).

The iterations are the step solvers': the start is the guess projected on the task by
the controller's Gauss-Newton (:func:`servoctc.control.controller.project_on_task`) with
``u, lambda`` from the least squares of the static balance
(:func:`servoctc.model.linear.static_multipliers`), and :class:`~servoctc.solvers.Newton`
solves the static problem (:func:`servoctc.equations.static_balance`).

Units: SI.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ConvergenceError, ModelError
from .._core.status import Status
from ..control.controller import project_on_task
from ..equations import static_balance
from ..model.linear import static_multipliers
from ..model.model import Model
from ..solvers import FunctionProblem, Newton, StepReport

__all__ = ["Equilibrium", "equilibrium", "static_balance_function"]


@dataclass(frozen=True)
class Equilibrium:
    """A static equilibrium of a constant task ``p``: configuration ``q`` (m), inputs
    ``u`` (N) and multipliers ``lam``; ``residual`` is ``||R||_inf`` of the static
    problem at the returned point."""

    p: np.ndarray
    q: np.ndarray
    u: np.ndarray
    lam: np.ndarray
    residual: float
    iterations: int


def static_balance_function(model: Model) -> ca.Function:
    """``(w = [q, u, lambda], p) -> (R, dR/dw)`` of the static problem (see :func:`equilibrium`);
    :func:`servoctc.equations.static_balance`."""
    return static_balance(model)


def equilibrium(
    model: Model,
    p: Any,
    guess: Any,
    *,
    tol: float = 1e-10,
    max_iter: int = 50,
    function: ca.Function | None = None,
) -> Equilibrium:
    """The static equilibrium of the constant task ``p`` nearest (by Newton) to ``guess``.

    Solves ``g(q) = p, phi(q) = 0, Q_g + H(q) u - Phi_q^T lambda = 0`` for
    ``(q, u, lambda)``; the start is ``guess`` projected on the task by minimum-norm
    Gauss-Newton with ``u, lambda`` from least squares. ``function`` is a prebuilt
    :func:`static_balance_function` of ``model`` (for many poses). Raises
    :class:`~servoctc._core.errors.ConvergenceError` if it does not converge.
    """
    n, l = model.n, model.l
    p = np.asarray(p, dtype=float).reshape(-1)
    if p.shape != (l,):
        raise ModelError(
            f"equilibrium: p has {p.size} entries; expected {l} ({model.output_names})"
        )
    q = model.coordinate_vector(guess, "equilibrium guess").copy()
    fn = static_balance_function(model) if function is None else function

    def solve(pk: np.ndarray, w0: np.ndarray) -> StepReport:
        def fj(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            R, J = (np.array(a, dtype=float) for a in fn(w, pk))
            return R.ravel(), J

        return Newton(tol=tol, max_iter=max_iter).solve(FunctionProblem(fj), w0)

    rep = solve(p, _start(model, q, p))
    if rep.status is not Status.OK and np.all(np.isfinite(q)):
        rep = _continuation(model, p, q, solve) or rep
    if rep.status is Status.OK:
        w = rep.z
        return Equilibrium(
            p, w[:n].copy(), w[n : n + l].copy(), w[n + l :].copy(), rep.residual, rep.iterations
        )
    raise ConvergenceError(
        f"equilibrium: no static balance found for p = {p.tolist()} (residual "
        f"{rep.residual:.3g}), from the guess nor along the path from its own task value; "
        "the pose may be outside the workspace or statically infeasible, or give a better "
        "guess",
        t=float("nan"),
        residual=rep.residual,
        iterations=max_iter,
    )


def _start(model: Model, q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``w = [q, u, lambda]``: ``q`` projected on the task ``p`` by minimum-norm
    Gauss-Newton, ``u, lambda`` from the least squares of the static balance there."""
    q = project_on_task(model, q, p, tol=1e-13, max_iter=50).z  # the last iterate, met or not
    if not np.all(np.isfinite(model.H(q))):  # an element undefined there: no multipliers
        return np.concatenate([q, np.zeros(model.l + model.m)])
    u, lam = static_multipliers(model, q)
    return np.concatenate([q, u, lam])


#: the continuation's smallest step in the task, as a fraction of the whole path
_MIN_FRACTION = 1.0 / 1024


def _continuation(model: Model, p: np.ndarray, q: np.ndarray, solve: Any) -> StepReport | None:
    """The equilibrium of ``p`` followed from the guess ``q``'s own task value
    ``g(q)`` along the straight path in the task, each step's Newton started at the
    previous equilibrium (steps halved on failure, doubled on success): the minimum-norm
    projection of a guess far from ``p`` moves only the output coordinates (a crane's
    load, not its cart), from where Newton may diverge or meet an undefined element (a
    spring of zero length). ``None`` if the path cannot be followed."""
    p0 = model.g(q)
    rep = solve(p0, _start(model, q, p0))
    if rep.status is not Status.OK:
        return None
    s, ds = 0.0, 0.25
    while s < 1.0:
        s1 = min(1.0, s + ds)
        step = solve(p0 + s1 * (p - p0), rep.z)
        if step.status is Status.OK:
            rep, s, ds = step, s1, 2.0 * ds
        else:
            ds /= 2.0
            if ds < _MIN_FRACTION:
                return None
    return rep
