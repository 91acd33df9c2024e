r"""Structural conditions of the servo-constraint method at a pose.

Differentiating the servo-constraints ``g(q) - p(t) = 0`` and the geometric
constraints ``phi(q) = 0`` twice and inserting the equations of motion
``qdd = M^-1 (Q_g + H u - Phi_q^T lambda)`` gives, for the unknowns ``u`` and
``lambda``, the linear system::

    [ g_q M^-1 H     -g_q M^-1 Phi_q^T   ] [ u      ]   [ pdd - (d g_q/dt) qdot - g_q M^-1 Q_g ]
    [ Phi_q M^-1 H   -Phi_q M^-1 Phi_q^T ] [ lambda ] = [ -gamma - Phi_q M^-1 Q_g             ]

If this matrix ``A`` (``(l + m) x (l + m)``) is regular, ``u`` and ``lambda``
follow from the accelerations: the servo-constraint DAE has differentiation
index 3, like a mechanical system with geometric constraints only, and the
Backward-Euler step of the controller (eq. 8) computes inputs that converge at
first order in ``h`` from a consistent start.

If ``A`` is singular, some inputs do not appear in the second derivatives of the
constraints: they reach the outputs only through the internal dynamics (e.g. the
cart force of an overhead crane acts on the load only through the cable angle).
The DAE then has a higher index there (5 for the crane), and for the method this
means: the reference must be smoother (``p`` continuous up to its
``index - 1``-th derivative for bounded inputs), the desired start must be
consistent with the higher derivatives (otherwise the computed inputs show an
initial transient over the first steps), the Newton matrix of eq. (8) becomes
ill-conditioned as ``h -> 0`` (its condition number grows like a higher power of
``1/h``), and the desired internal motion is more sensitive to the gains. The
step itself may still be solvable; if ``[g_q; Phi_q]`` is rank-deficient the
Jacobian of eq. (8) is singular and the step fails.

The index itself, and the smoothness the reference needs, come from the task linearised
at rest at the pose (:mod:`servoctc.model.linear`): the inputs appear first in the
``r``-th derivative of the outputs (``r`` the largest relative degree), the DAE has index
``r + 1``, and ``p`` must be ``C^r`` for continuous inputs (``C^(r-1)`` for bounded
ones): 2 and 3 for a regular matrix, 4 and 5 for the crane, ``2n`` and ``2n + 1`` for a
chain of ``n`` masses driven at the far end.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .._core.errors import ModelError
from .linear import linearize_at_rest

__all__ = [
    "StructuralCheck",
    "redundant_inputs",
    "redundant_problem",
    "structural_check",
    "structural_matrix",
]


class Model(Protocol):
    """What the check needs of a :class:`servoctc.Model` (so that this module, which the
    model imports, does not import it back)."""

    name: str
    n: int
    m: int
    l: int
    outputs: tuple
    M_inv: np.ndarray

    def coordinate_vector(self, q: Any, key: str = ...) -> np.ndarray: ...
    def H(self, q: Any) -> np.ndarray: ...
    def Phi_q(self, q: Any) -> np.ndarray: ...
    def g_q(self, q: Any) -> np.ndarray: ...


def structural_matrix(model: Model, q: Any) -> np.ndarray:
    """``A = [[g_q M^-1 H, -g_q M^-1 Phi_q^T], [Phi_q M^-1 H, -Phi_q M^-1 Phi_q^T]]`` at ``q``."""
    q = model.coordinate_vector(q)
    if not model.outputs:
        raise ModelError(
            f"Model {model.name!r} has no servo-constraint outputs; the structural check needs "
            "as many outputs as inputs"
        )
    Minv, H, P, G = model.M_inv, model.H(q), model.Phi_q(q), model.g_q(q)
    return np.block([[G @ Minv @ H, -G @ Minv @ P.T], [P @ Minv @ H, -P @ Minv @ P.T]])


@dataclass(frozen=True)
class StructuralCheck:
    """The counts of a model and its structural condition at a pose ``q``.

    Attributes
    ----------
    q : numpy.ndarray
        The pose, m.
    n, m, l : int
        Coordinates, geometric constraint rows, inputs.
    constraint_rank : int
        Rank of ``Phi_q(q)`` (independent geometric constraints).
    dof : int
        ``n - constraint_rank``.
    underactuation : int
        ``dof - l_g`` (0: fully actuated; ``dof - l`` for a square model).
    matrix : numpy.ndarray
        ``A`` of :func:`structural_matrix`.
    singular_values : numpy.ndarray
        Of ``A``, descending.
    rank : int
        Numerical rank of ``A`` (singular values above ``rtol`` times the largest).
    condition : float
        2-norm condition number of ``A`` (``inf`` if singular).
    regular : bool
        ``rank == l_g + m`` (full row rank; square unless the inputs are redundant).
    output_rank : int
        Rank of ``[g_q; Phi_q]``; below ``l + m`` the servo-constraints are dependent
        on each other or on the geometric constraints at ``q``.
    relative_degrees : tuple of int or None
        Of the outputs, from the task linearised at rest at ``q`` (``None`` if the linear
        task is not invertible there, and for a redundant input set).
    l_g : int or None
        Servo-constraints (``None``: ``l``, a square model; fewer than ``l``: a redundant
        input set, ``A`` has ``l - l_g`` more columns than rows).
    """

    q: np.ndarray
    n: int
    m: int
    l: int
    constraint_rank: int
    dof: int
    underactuation: int
    matrix: np.ndarray
    singular_values: np.ndarray
    rank: int
    condition: float
    regular: bool
    output_rank: int
    relative_degrees: tuple[int, ...] | None = None
    l_g: int | None = None

    @property
    def servo_constraints(self) -> int:
        return self.l if self.l_g is None else self.l_g

    @property
    def index(self) -> int | None:
        """Differentiation index ``r + 1`` of the servo-constraint DAE at this pose."""
        return None if self.relative_degrees is None else max(self.relative_degrees) + 1

    @property
    def required_smoothness(self) -> int | None:
        """``r``: the reference must be ``C^r`` for continuous inputs (``C^(r-1)`` for
        bounded ones, as ``h -> 0``)."""
        return None if self.relative_degrees is None else max(self.relative_degrees)

    @property
    def index_message(self) -> str:
        """The index and the reference's required smoothness, in one sentence."""
        if self.relative_degrees is None and self.servo_constraints < self.l:
            return "index: undetermined (a redundant input set: the linearised task is not square)"
        if self.relative_degrees is None:
            return "index: undetermined (the linearised task is not invertible at this pose)"
        r = self.required_smoothness
        return (
            f"index {self.index} (relative degrees {', '.join(map(str, self.relative_degrees))}): "
            f"the inputs need p^({r}); the reference must be C^{r} for continuous inputs, "
            f"C^{r - 1} for bounded ones, and a residual error delta shows in the inputs as "
            f"about delta/h^{r}"
        )

    @property
    def message(self) -> str:
        """What the check means for the method, in one paragraph."""
        k = self.servo_constraints + self.m
        if self.output_rank < k:
            return (
                f"[g_q; Phi_q] has rank {self.output_rank} < {k}: the servo-constraints are "
                "dependent on each other or on the geometric constraints at this pose; the "
                "Jacobian of eq. (8) is singular here and the control step fails. Choose "
                "independent outputs."
            )
        if self.regular and self.servo_constraints < self.l:
            return (
                f"regular (rank {self.rank} of {k}, condition number {self.condition:.3g}), "
                f"with a redundant input set ({self.l} inputs for {self.servo_constraints} "
                f"servo-constraints): the accelerations fix u and lambda up to "
                f"{self.l - self.servo_constraints} redundant direction(s), which the bounded "
                "solver's regularisation settles (solver='bounded'; Newton needs a square "
                "step)."
            )
        if self.regular:
            return (
                f"regular (rank {self.rank} of {k}, condition number {self.condition:.3g}): "
                "u and lambda follow from the accelerations, the servo-constraint DAE has "
                "index 3 at this pose and the Backward-Euler inputs converge at first order "
                "in h."
            )
        return (
            f"singular (rank {self.rank} of {k}): some inputs do not appear in the second "
            "derivatives of the servo- and geometric constraints, so the servo-constraint DAE "
            "has a higher index than 3 at this pose (the inputs act on the outputs only "
            "through the internal dynamics). For the method this means: the reference p(t) "
            "must be smoother (more continuous derivatives for bounded inputs), the desired "
            "start must be consistent with the higher derivatives or the inputs show a "
            "transient over the first steps, and the Newton matrix of eq. (8) becomes "
            "ill-conditioned as h -> 0. The Backward-Euler step can still be solvable."
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "q": self.q.tolist(),
            "n": self.n,
            "m": self.m,
            "l": self.l,
            "constraint_rank": self.constraint_rank,
            "dof": self.dof,
            "inputs": self.l,
            "servo_constraints": self.servo_constraints,
            "underactuation": self.underactuation,
            "matrix": self.matrix.tolist(),
            "singular_values": self.singular_values.tolist(),
            "rank": self.rank,
            "condition": self.condition if np.isfinite(self.condition) else None,
            "regular": self.regular,
            "output_rank": self.output_rank,
            "relative_degrees": None
            if self.relative_degrees is None
            else list(self.relative_degrees),
            "index": self.index,
            "required_smoothness": self.required_smoothness,
            "message": self.message,
            "index_message": self.index_message,
        }


def _rank(a: np.ndarray, rtol: float) -> tuple[int, np.ndarray]:
    if a.size == 0:
        return 0, np.zeros(0)
    s = np.linalg.svd(a, compute_uv=False)
    return int(np.sum(s > rtol * max(s[0], np.finfo(float).tiny))), s


def structural_check(model: Model, q: Any, *, rtol: float = 1e-10) -> StructuralCheck:
    """Counts and the regularity of the matrix ``A`` (module docstring) at pose ``q``.

    ``rtol`` is the relative singular-value threshold of the numerical ranks.
    """
    q = model.coordinate_vector(q)
    A = structural_matrix(model, q)
    rank, s = _rank(A, rtol)
    k = A.shape[0]
    cond = float(s[0] / s[-1]) if rank == k and k else float("inf")
    P = model.Phi_q(q)
    crank, _ = _rank(P, rtol)
    orank, _ = _rank(np.vstack([model.g_q(q), P]), rtol)
    dof = model.n - crank
    try:
        degrees = None if model.redundant else linearize_at_rest(model, q).infinite_zero_orders()
    except (np.linalg.LinAlgError, ValueError):
        degrees = None
    return StructuralCheck(
        q=q.copy(),
        n=model.n,
        m=model.m,
        l=model.l,
        constraint_rank=crank,
        dof=dof,
        underactuation=dof - model.l_g if model.redundant else dof - model.l,
        matrix=A,
        singular_values=s,
        rank=rank,
        condition=cond,
        regular=rank == k,
        output_rank=orank,
        relative_degrees=None if model.redundant else degrees,
        l_g=model.l_g if model.redundant else None,
    )


def redundant_inputs(model: Model) -> tuple[str, ...]:
    """The inputs of a redundant model whose ``H(q)`` column is a multiple of an earlier
    input's at every pose (an opposed fan, a duplicated drive): fixing their increments
    leaves a square step. Checked at two pseudo-random poses; empty if there are fewer such
    inputs than ``l - l_g`` (then ``Bounded(redundant=...)`` must name them)."""
    rng = np.random.default_rng(20260)
    cols = [model.H(rng.uniform(-1.0, 1.0, model.n)) for _ in range(2)]
    found: list[str] = []
    for j in range(model.l):
        for k in range(j):
            if all(_parallel(H[:, j], H[:, k]) for H in cols):
                found.append(model.input_names[j])
                break
    return tuple(found) if len(found) == model.l - model.l_g else ()


def redundant_problem(model: Model, names: tuple[str, ...]) -> str:
    """Why fixing the increments of the inputs ``names`` does not square the step of a
    redundant model (``"makes the step singular: ..."``), or ``""``: the squared step
    ``[J; C]`` is singular when the fixed inputs leave a combination of the others whose
    forces cancel (``H(q) du = 0``, a redundant direction) free, i.e. when the rows
    ``names`` of a basis of ``H``'s null space are singular. Checked at the poses of
    :func:`redundant_inputs` (structural: at both)."""
    idx = [model.input_names.index(n) for n in names if n in model.input_names]
    if len(idx) != len(names) or len(idx) != model.l - model.l_g:
        return ""  # names checked by the solver
    rng = np.random.default_rng(20260)
    for _ in range(2):
        H = model.H(rng.uniform(-1.0, 1.0, model.n))
        _, s, vt = np.linalg.svd(H)
        rank = int(np.sum(s > 1e-10 * s[0])) if s.size else 0
        null = vt[rank:].T  # l x (l - rank)
        if null.shape[1] != len(idx) or np.linalg.matrix_rank(null[idx]) == len(idx):
            return ""
    hint = redundant_inputs(model)
    return (
        "makes the step singular: with the increments of these "
        "inputs fixed, a combination of the other inputs whose forces cancel (H(q) du = 0) is "
        "left free; name inputs that fix every such combination"
        + (
            f", e.g. {list(hint)} (the inputs whose forces repeat an earlier input's)"
            if hint
            else ""
        )
    )


def _parallel(a: np.ndarray, b: np.ndarray) -> bool:
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0.0 or nb == 0.0:
        return False
    return abs(abs(float(a @ b)) - na * nb) <= 1e-12 * na * nb
