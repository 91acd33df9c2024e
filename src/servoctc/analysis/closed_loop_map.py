r"""The one-step map of the sampled closed loop and its exact Jacobian.

The closed loop of :func:`servoctc.simulate` is a discrete map on the state
``x_i = [q_i, qdot_i, q^d_i, y^d_i]`` (``4 n`` entries)::

    z_{i+1} = z*(x_i, p_{i+1})      root of eq. (8): F(z; q^d_i, y^d_i, q_i, qdot_i, p) = 0
    [q_{i+1}, qdot_{i+1}] = RK4(q_i, qdot_i, u_{i+1}, h)          plant, eq. (15)
    [q^d_{i+1}, y^d_{i+1}] = the first 2n entries of z_{i+1}

(``u_i, lambda^d_i`` of the previous step only warm-start Newton: the root does not
depend on them, so they are not part of the state.) Its Jacobian ``A = dx_{i+1}/dx_i``
is computed exactly from the symbolic model: the controller's root is implicit, so
by the implicit function theorem ``dz*/dx = -F_z^{-1} F_x`` with ``F`` the residual
:attr:`ServoConstraintCTC.residual_function` (differentiated by CasADi), and the
plant's RK4 step :attr:`BaumgartePlant.step_function` is differentiated by AD.
No finite differences are involved. The root itself is :class:`~servoctc.solvers.Newton`'s
(:meth:`ClosedLoopMap.root`).

:meth:`ClosedLoopMap.subspaces` gives the bases of the decomposition of the spectrum
(:mod:`servoctc.analysis.stability`). Units: SI; the map is per control step ``h``.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ConvergenceError, ModelError
from .._core.fastcall import FastFunction
from .._core.status import Status
from ..control.controller import ServoConstraintCTC, gain_matrix
from ..control.plant import BaumgartePlant
from ..solvers import FunctionProblem, Newton
from .equilibrium import Equilibrium, static_balance_function

__all__ = ["ClosedLoopMap"]


class ClosedLoopMap:
    """The one-step map of the closed loop and its exact Jacobian (see the module doc).

    Parameters
    ----------
    controller : ServoConstraintCTC
    plant : BaumgartePlant
        Built on the same coordinates and inputs; the plant steps by ``controller.h``.

    The gains are inputs of the generated Jacobian function, so one map serves a
    whole gain search: :meth:`jacobian` takes ``KP, KD`` (default the controller's).
    """

    def __init__(self, controller: ServoConstraintCTC, plant: BaumgartePlant) -> None:
        if not isinstance(controller, ServoConstraintCTC):
            raise ModelError("ClosedLoopMap: controller must be a ServoConstraintCTC")
        if not isinstance(plant, BaumgartePlant):
            raise ModelError("ClosedLoopMap: plant must be a BaumgartePlant")
        # the linearised loop differentiates Newton's square step
        controller.model.require_square("the stability analysis (ClosedLoopMap)")
        md = controller.model
        if tuple(plant.model.coordinates) != md.coordinates or tuple(
            plant.model.input_names
        ) != tuple(md.input_names):
            raise ModelError(
                "ClosedLoopMap: the plant's model must have the controller's coordinates and inputs"
            )
        self.controller, self.plant, self.model = controller, plant, md
        self.h = controller.h
        n, l = md.n, md.l
        self.nx = 4 * n
        self.state_names = tuple(
            f"{prefix}_{c}" for prefix in ("q", "qdot", "qdes", "ydes") for c in md.coordinates
        )
        X, Z, P = ca.MX.sym("x", 4 * n), ca.MX.sym("z", controller.nz), ca.MX.sym("p", l)
        KP, KD = ca.MX.sym("KP", n, n), ca.MX.sym("KD", n, n)
        q, qdot, qd, yd = X[:n], X[n : 2 * n], X[2 * n : 3 * n], X[3 * n :]
        F = controller.residual_function(Z, qd, yd, q, qdot, P, KP, KD, self.h)
        dz = -ca.solve(ca.jacobian(F, Z), ca.jacobian(F, X))  # implicit function theorem
        u = Z[2 * n : 2 * n + l]
        q1, v1 = plant.step_function(q, qdot, u, self.h)
        plant_next = ca.vertcat(q1, v1)
        A = ca.vertcat(
            ca.jacobian(plant_next, X) + ca.mtimes(ca.jacobian(plant_next, Z), dz),
            dz[: 2 * n, :],
        )
        #: the static problem of the controller's model (:func:`static_balance_function`)
        self.static_function = static_balance_function(md)
        self._fj = FastFunction(controller.residual_jacobian_function)
        solver, default = controller.solver, Newton()
        #: the root finder of :meth:`root`: Newton with the exact Jacobian, to the
        #: tolerance and iteration cap of the controller's solver (Newton's defaults for a
        #: solver without them); the map differentiates the square step's root
        self.root_solver = Newton(
            tol=getattr(solver, "tol", default.tol),
            max_iter=getattr(solver, "max_iter", default.max_iter),
        )
        self._h = np.array([self.h])
        #: ``(x, z*, p, KP, KD) -> (A, F)``: the Jacobian at a root ``z*`` of eq. (8)
        self.jacobian_function = ca.Function(
            "closed_loop_jacobian",
            [X, Z, P, KP, KD],
            [A, F],
            ["x", "z", "p", "KP", "KD"],
            ["A", "F"],
        )

    def _gains(self, KP: Any, KD: Any) -> tuple[np.ndarray, np.ndarray]:
        n = self.model.n
        KP = self.controller.KP if KP is None else gain_matrix(KP, n, "KP")
        KD = self.controller.KD if KD is None else gain_matrix(KD, n, "KD")
        return KP, KD

    def root(self, x: Any, z_guess: Any, p: Any, KP: Any = None, KD: Any = None) -> np.ndarray:
        """``z*(x, p)``: Newton on eq. (8) at state ``x``, started from ``z_guess`` (to the
        controller's solver's ``tol`` and ``max_iter``, with the exact Jacobian)."""
        n = self.model.n
        x = np.asarray(x, dtype=float)
        KP, KD = self._gains(KP, KD)
        args = (x[2 * n : 3 * n], x[3 * n :], x[:n], x[n : 2 * n], np.asarray(p, float), KP, KD)
        problem = FunctionProblem(lambda z: self._fj(z, *args, self._h))
        rep = self.root_solver.solve(problem, np.asarray(z_guess, dtype=float).copy())
        if rep.status is not Status.OK:
            raise ConvergenceError(
                f"ClosedLoopMap.root: Newton did not converge (residual {rep.residual:.3g})",
                t=float("nan"),
                residual=rep.residual,
                iterations=rep.iterations,
            )
        return rep.z

    def step(self, x: Any, z_guess: Any, p: Any, KP: Any = None, KD: Any = None) -> np.ndarray:
        """The nonlinear one-step map ``x_{i+1}`` (for checks of :meth:`jacobian`)."""
        n, l = self.model.n, self.model.l
        x = np.asarray(x, dtype=float)
        z = self.root(x, z_guess, p, KP, KD)
        q1, v1 = self.plant.step(x[:n], x[n : 2 * n], z[2 * n : 2 * n + l], self.h)
        return np.concatenate([q1, v1, z[: 2 * n]])

    def jacobian(self, x: Any, z: Any, p: Any, KP: Any = None, KD: Any = None) -> np.ndarray:
        """``A = dx_{i+1}/dx_i`` at state ``x`` whose controller root is ``z`` (``4n x 4n``).

        Raises :class:`ModelError` if ``z`` is not a root of eq. (8) at ``x`` (``||F||`` >
        1e-6): the implicit-function derivative holds only at the root.
        """
        KP, KD = self._gains(KP, KD)
        A, F = self.jacobian_function(x, z, p, KP, KD)
        F = np.array(F, dtype=float).ravel()
        if not np.max(np.abs(F)) <= 1e-6:
            raise ModelError(
                f"ClosedLoopMap.jacobian: z is not a root of eq. (8) at x (||F||_inf = "
                f"{np.max(np.abs(F)):.3g}); solve the step first (ClosedLoopMap.root)"
            )
        return np.array(A, dtype=float)

    def equilibrium_point(self, eq: Equilibrium) -> tuple[np.ndarray, np.ndarray]:
        """``(x*, z*)`` of the fixed point at the equilibrium ``eq``."""
        n = self.model.n
        x = np.concatenate([eq.q, np.zeros(n), eq.q, np.zeros(n)])
        z = np.concatenate([eq.q, np.zeros(n), eq.u, eq.lam])
        return x, z

    def subspaces(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Orthonormal bases at configuration ``q``: ``W`` of the physical subspace ``V``,
        ``C`` (rows) of the plant's constraint-violation coordinates and ``Gx`` (rows) of
        the desired state's task-normal coordinates (see the module doc)."""
        md, n = self.model, self.model.n
        Phi = md.Phi_q(q)
        G = np.vstack([md.g_q(q), Phi])
        Z = np.zeros
        oP = _orth_rows(Phi)
        oG = _orth_rows(G)
        mp, mg = oP.shape[0], oG.shape[0]
        C = np.block([[oP, Z((mp, 3 * n))], [Z((mp, n)), oP, Z((mp, 2 * n))]])
        Gx = np.block([[Z((mg, 2 * n)), oG, Z((mg, n))], [Z((mg, 3 * n)), oG]])
        E = np.vstack([C, Gx])
        _, s, vt = np.linalg.svd(E)
        rank = int(np.sum(s > 1e-10 * max(1.0, s[0]))) if s.size else 0
        W = vt[rank:].T
        return W, C, Gx


def _orth_rows(M: np.ndarray) -> np.ndarray:
    if M.size == 0:
        return np.zeros((0, M.shape[1]))
    _, s, vt = np.linalg.svd(M, full_matrices=False)
    r = int(np.sum(s > 1e-10 * max(1.0, s[0])))
    return vt[:r]
