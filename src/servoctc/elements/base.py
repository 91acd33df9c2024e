"""Contracts of the model elements and the kinematic context they are built in.

A :class:`~servoctc.Model` is assembled from elements. Each element
family has one base class whose docstring states what a subclass must
implement; the model calls nothing else.

Every symbolic quantity is a CasADi ``SX`` expression of the descriptor
coordinates ``q`` held by the :class:`Kinematics` context, so that all
Jacobians come from algorithmic differentiation of one expression graph.

Point references
----------------
Elements refer to points by name:

* ``"P2"`` -- a point declared with :class:`~servoctc.elements.Point`;
* ``"SU.O"`` -- a named local point ``O`` of the rigid body ``SU``;
* ``"SU.C"`` -- the centre of mass of body ``SU`` (always defined).

Scalar quantities (used by outputs) are a coordinate name (``"x1"``) or a
point reference with an axis (``"P2.z"``, ``"SU.O.x"``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import casadi as ca
import numpy as np

from .._core.errors import ModelError
from .registry import RegisteredElement


class Kinematics:
    """Symbolic context: the coordinates ``q`` and the position of every point.

    Parameters
    ----------
    coordinates : tuple of str
        Names of the descriptor coordinates, in order.
    axes : tuple of str
        Names of the spatial axes, e.g. ``("x", "z")`` for the vertical plane.
    """

    def __init__(self, coordinates: tuple[str, ...], axes: tuple[str, ...]) -> None:
        self.coordinates = coordinates
        self.axes = axes
        self.dim = len(axes)
        self.q = ca.SX.sym("q", len(coordinates))
        self.index = {c: i for i, c in enumerate(coordinates)}
        self._points: dict[str, ca.SX] = {}
        self.bodies: dict[str, InertialElement] = {}
        #: the joints between rigid bodies that constraint elements register
        #: (:meth:`ConstraintElement.register`), by ``(body_a, body_b)`` (``body_b`` None: the
        #: ground): what the joint elements of spatial bodies act about
        self.joints: dict[tuple[str, str | None], ConstraintElement] = {}

    # -- registration (used by Model) --------------------------------------
    def add_point(self, name: str, position: ca.SX) -> None:
        self._points[name] = position

    # -- queries used by elements -------------------------------------------
    def coordinate(self, name: str) -> ca.SX:
        """Symbol of coordinate ``name``."""
        if name not in self.index:
            raise ModelError(
                f"unknown coordinate {name!r}; the model's coordinates are {list(self.coordinates)}"
            )
        return self.q[self.index[name]]

    @property
    def point_names(self) -> tuple[str, ...]:
        """All registered point references, in registration order."""
        return tuple(self._points)

    def has_point(self, ref: str) -> bool:
        return ref in self._points

    def position(self, ref: str) -> ca.SX:
        """Position (``dim`` x 1 SX) of the point ``ref`` (see module docstring)."""
        if ref not in self._points:
            known = ", ".join(sorted(self._points))
            raise ModelError(f"unknown point {ref!r}; the model's points are: {known}")
        return self._points[ref]

    def point_jacobian(self, ref: str) -> ca.SX:
        """``d r_ref / d q`` (``dim`` x n), by algorithmic differentiation."""
        return ca.jacobian(self.position(ref), self.q)

    def quantity(self, ref: str) -> ca.SX:
        """Scalar quantity: a coordinate name or ``"<point>.<axis>"``."""
        if ref in self.index:
            return self.coordinate(ref)
        point, _, axis = ref.rpartition(".")
        if point and axis in self.axes and self.has_point(point):
            return self.position(point)[self.axes.index(axis)]
        raise ModelError(
            f"unknown quantity {ref!r}; expected a coordinate ({', '.join(self.coordinates)}) "
            f"or '<point>.<axis>' with axis in {list(self.axes)}"
        )

    def selection(self, *refs: str) -> np.ndarray:
        """``d [r_ref1; r_ref2; ...] / d q`` of points whose positions are affine in ``q``
        (basic points, body points), as a constant numpy array; cached per ``refs``.
        Inertial elements build their constant mass matrices from it."""
        cache = self.__dict__.setdefault("_selections", {})
        if refs not in cache:
            qb = ca.vertcat(*(self.position(r) for r in refs))
            E = self.constant_matrix(ca.jacobian(qb, self.q))
            E.setflags(write=False)
            cache[refs] = E
        return cache[refs]

    def constant_matrix(self, expr: ca.SX) -> np.ndarray:
        """Evaluate an expression that must not depend on ``q`` (e.g. a Jacobian of
        an affine map) and return it as a numpy array."""
        f = ca.Function("const", [self.q], [expr])
        return np.array(f(np.zeros(self.q.shape[0])), dtype=float)


class InertialElement(RegisteredElement, ABC):
    """Contract for elements that carry mass.

    A subclass implements

    1. ``name`` -- a unique element name;
    2. :meth:`register` -- add the points it defines (body local points) to the
       context, called once before any other method;
    3. :meth:`mass_matrix` -- its constant contribution to ``M`` (n x n); it must
       be positive definite on the coordinates it moves, otherwise raise
       :class:`~servoctc._core.errors.ModelError` naming the element;
    4. :meth:`gravity_force` -- its constant contribution to ``Q_g`` for the
       gravity acceleration vector ``g_vec``;
    5. :meth:`constraints` -- geometric constraints it implies (a rigid body's
       base length), as constraint elements.

    Optionally :meth:`mass_pattern`, the structural nonzeros of its mass matrix for every
    value of its masses and inertias (default: dense among the coordinates it moves).
    """

    name: str
    family: ClassVar[str] = "inertial"

    def register(self, kin: Kinematics) -> None:
        """Add the points this element defines. Default: none."""

    @abstractmethod
    def mass_matrix(self, kin: Kinematics) -> np.ndarray: ...

    @abstractmethod
    def gravity_force(self, kin: Kinematics, g_vec: np.ndarray) -> np.ndarray: ...

    def constraints(self) -> tuple[ConstraintElement, ...]:
        return ()

    def mass_pattern(self, kin: Kinematics) -> np.ndarray:
        """Where :meth:`mass_matrix` may be non-zero, whatever the masses and inertias
        (n x n booleans; a superset is correct). Generated code exploits it (the sparsity of
        ``M^-1``). Default: dense among the coordinates the element moves."""
        moved = np.any(self.mass_matrix(kin) != 0, axis=1)
        return np.outer(moved, moved)

    @abstractmethod
    def describe(self) -> dict: ...


class ConstraintElement(RegisteredElement, ABC):
    """Contract for geometric (holonomic, scleronomic) constraints ``phi(q) = 0``.

    A subclass implements ``name`` and :meth:`expression`, returning the
    constraint's rows as an SX column of the context's ``q``. Its Jacobian and
    the convective term ``dPhi_q/dt qdot`` are derived by the model with
    algorithmic differentiation; a constraint never supplies them by hand.

    Optionally :meth:`violation_m`: what the constraint's violation means in metres, the
    geometric violation that results report (``max_constraint_violation_m`` and
    ``worst_constraint`` of a run's summary; ``SimulationResult.distance_error``).
    """

    name: str
    family: ClassVar[str] = "constraint"

    def register(self, kin: Kinematics) -> None:
        """Make itself known to the context before any expression is built (a spatial
        joint registers in :attr:`Kinematics.joints`). Default: nothing."""

    @abstractmethod
    def expression(self, kin: Kinematics) -> ca.SX: ...

    def violation_m(self, kin: Kinematics) -> tuple[tuple[str, ca.SX], ...]:
        """The geometric violation of the constraint in metres, zero exactly where
        :meth:`expression` is: ``(label, scalar SX of q)`` per quantity, the label saying
        what is measured (a distance error ``|r_i - r_j| - L``, ...). Default: none (a
        constraint whose rows have no length; only its residual ``phi`` is reported)."""
        return ()

    @abstractmethod
    def describe(self) -> dict: ...


class ActuatorElement(RegisteredElement, ABC):
    """Contract for actuators: one scalar input, one column of ``H(q)``.

    A subclass implements ``name`` (the input's name, e.g. ``"F_1"``) and
    :meth:`column`, the generalised force (n x 1 SX) produced by a unit value of
    the input. A force ``f`` applied at point ``P`` contributes
    ``(d r_P / d q)^T f`` (virtual work), so ``H(q) u`` is the generalised
    force of all inputs.

    ``unilateral`` is True for an input that can act in one direction only (a cable pulls
    and never pushes); :attr:`servoctc.Model.unilateral_inputs` lists them.
    """

    name: str
    family: ClassVar[str] = "actuator"

    unilateral: ClassVar[bool] = False

    @abstractmethod
    def column(self, kin: Kinematics) -> ca.SX: ...

    @abstractmethod
    def describe(self) -> dict: ...


class OutputElement(RegisteredElement, ABC):
    """Contract for task outputs ``g_k(q)``, the left side of a servo-constraint
    ``g_k(q) - p_k(t) = 0``.

    A subclass implements ``name`` and :meth:`expression`, a scalar SX of the
    context's ``q``.
    """

    name: str
    family: ClassVar[str] = "output"

    @abstractmethod
    def expression(self, kin: Kinematics) -> ca.SX: ...

    @abstractmethod
    def describe(self) -> dict: ...
