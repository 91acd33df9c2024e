"""The assembled multibody model in natural (descriptor) coordinates.

Equations of motion (Lagrange equations of the first kind, paper eqs. 1-2)::

    M qdd + Phi_q(q)^T lambda = Q_g + H(q) u
    phi(q) = 0

``M`` and ``Q_g`` are constant (natural coordinates), ``phi`` are the
geometric constraints, ``Phi_q = d phi / d q``, ``H(q)`` maps the inputs ``u``
to generalised forces, and ``g(q)`` are the task outputs whose servo-constraints
are ``g(q) - p(t) = 0``.

Every expression is a CasADi ``SX`` of one symbol vector ``q``; ``Phi_q``,
``g_q`` and the convective term ``gamma = d(Phi_q)/dt qdot`` are obtained by
algorithmic differentiation of ``phi`` and ``g``. The numeric functions in
:attr:`Model.functions` (CasADi's virtual machine) are generated from those
expressions, and so is everything built on top (controller residual and
Jacobian, plant right-hand side).
"""

from __future__ import annotations

import copy
import json
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from .._core.errors import ModelError
from ..elements import (
    ActuatorElement,
    ConstraintElement,
    ForceElement,
    Gravity,
    InertialElement,
    Kinematics,
    OutputElement,
    Point,
    RigidDistance,
)
from .structure import StructuralCheck, structural_check

__all__ = ["Model"]


def _as_tuple(owner: str, key: str, value: Any, kind: type | tuple[type, ...]) -> tuple:
    if isinstance(value, str) or not isinstance(value, Sequence):
        raise ModelError(f"{owner}: {key} must be a list or tuple, got {type(value).__name__}")
    for k, item in enumerate(value):
        if not isinstance(item, kind):
            names = (
                kind.__name__ if isinstance(kind, type) else " or ".join(t.__name__ for t in kind)
            )
            raise ModelError(
                f"{owner}: {key}[{k}]={item!r} is a {type(item).__name__}; expected {names}"
            )
    return tuple(value)


def _each(owner: str, label: str, elements: Sequence[Any], build: Any) -> list:
    """``[build(e) for e in elements]``, prefixing any ModelError with the element's name."""
    out = []
    for el in elements:
        try:
            out.append(build(el))
        except ModelError as exc:
            raise ModelError(f"{owner}: {label} {el.name!r}: {exc}") from None
    return out


def _unique(owner: str, key: str, names: Sequence[str]) -> None:
    seen: set[str] = set()
    for nm in names:
        if nm in seen:
            raise ModelError(f"{owner}: duplicate name {nm!r} in {key}; names must be unique")
        seen.add(nm)


class Model:
    """A multibody model in natural coordinates, assembled from elements.

    Parameters
    ----------
    coordinates : sequence of str
        Names of the descriptor coordinates ``q`` (m), in order.
    points : sequence of Point
        Points located by coordinates and fixed numbers.
    bodies : sequence of InertialElement
        Point masses and rigid bodies. Every coordinate must carry mass.
    actuators : sequence of ActuatorElement
        The inputs ``u``, in order; each is one column of ``H(q)``.
    outputs : sequence of OutputElement
        The task outputs ``g(q)``, in order. The servo-constraint method needs as many
        outputs as inputs (Newton's square step), or fewer: a *redundant* input set
        (``l > l_g``), which only the bounded solver runs (its regularisation settles the
        redundant inputs; ``docs/bounded.md``). More outputs than inputs is an error. May
        be empty for a plant-only model.
    constraints : sequence of ConstraintElement
        Geometric constraints in addition to those the bodies imply (a rigid
        body adds its base length itself).
    gravity : Gravity
        Default 9.81 m/s^2 along ``-z``.
    forces : sequence of ForceElement
        Applied forces of ``q`` and ``qdot`` (springs, dampers): their sum ``Q_f(q, qdot)``
        joins ``Q_g`` on the right-hand side (:mod:`servoctc.elements.forces`).
    axes : tuple of str
        Spatial axes, default the vertical plane ``("x", "z")`` with z up.
    name : str
        A label used in reports.

    Raises
    ------
    ModelError
        On unknown or duplicate names, a coordinate that carries no mass, a
        body whose mass matrix is not positive definite, duplicate
        constraints, or a number of outputs different from the number of inputs.
    """

    def __init__(
        self,
        *,
        coordinates: Sequence[str],
        points: Sequence[Point],
        bodies: Sequence[InertialElement],
        actuators: Sequence[ActuatorElement],
        outputs: Sequence[OutputElement] = (),
        constraints: Sequence[ConstraintElement] = (),
        gravity: Gravity | None = None,
        axes: tuple[str, ...] = ("x", "z"),
        name: str = "model",
        forces: Sequence[ForceElement] = (),
    ) -> None:
        owner = f"Model {name!r}"
        self.name = name
        self._description: str | None = None
        self._store_elements(
            owner, coordinates, points, bodies, actuators, outputs, gravity, tuple(axes)
        )
        kin = Kinematics(self.coordinates, self.axes)
        self._kin = kin
        #: identity of the geometry: shared by the models that :meth:`with_inertia` makes, so
        #: that functions of the geometry alone are built once for all of them
        self.geometry = Geometry()
        self._add_points(owner, kin)
        _unique(
            owner,
            "points and bodies",
            [p.name for p in self.points] + [b.name for b in self.bodies],
        )
        _each(owner, "body", self.bodies, lambda b: b.register(kin))
        user_constraints = _as_tuple(owner, "constraints", constraints, ConstraintElement)
        # the joints the constraints are (before any mass matrix: an armature turns with one)
        implied = [c for b in self.bodies for c in b.constraints()]
        _each(owner, "constraint", [*implied, *user_constraints], lambda c: c.register(kin))
        self._set_mass_pattern(owner, kin)
        self._set_inertia(owner, self.bodies)
        self.forces: tuple[ForceElement, ...] = _as_tuple(owner, "forces", forces, ForceElement)
        _unique(owner, "forces", [f.name for f in self.forces])
        self._set_task(owner, user_constraints)
        self._build_expressions(owner, kin)

    # -- construction steps -----------------------------------------------------------
    def _store_elements(
        self,
        owner: str,
        coordinates: Sequence[str],
        points: Sequence[Point],
        bodies: Sequence[InertialElement],
        actuators: Sequence[ActuatorElement],
        outputs: Sequence[OutputElement],
        gravity: Gravity | None,
        axes: tuple[str, ...],
    ) -> None:
        """Check the element lists' types and the coordinate names, and keep them."""
        self.gravity = Gravity() if gravity is None else gravity
        if not isinstance(self.gravity, Gravity):
            raise ModelError(f"{owner}: gravity must be a Gravity, got {self.gravity!r}")
        coords = _as_tuple(owner, "coordinates", coordinates, str)
        if not coords:
            raise ModelError(
                f"{owner}: coordinates is empty; expected at least one coordinate name"
            )
        _unique(owner, "coordinates", coords)
        self.axes = axes
        self.coordinates: tuple[str, ...] = coords
        self.points = _as_tuple(owner, "points", points, Point)
        self.bodies = _as_tuple(owner, "bodies", bodies, InertialElement)
        self.actuators = _as_tuple(owner, "actuators", actuators, ActuatorElement)
        self.outputs = _as_tuple(owner, "outputs", outputs, OutputElement)

    def _set_mass_pattern(self, owner: str, kin: Kinematics) -> None:
        """The structural nonzeros of ``M`` (union of the bodies' :meth:`mass_pattern`)
        and of ``M^-1`` (dense on each connected block of ``M``'s pattern): the same for
        every mass and inertia, so functions of the geometry (generated code) may use it."""
        n = len(self.coordinates)
        P = np.zeros((n, n), dtype=bool)
        for pat in _each(owner, "body", self.bodies, lambda b: b.mass_pattern(kin)):
            P |= np.asarray(pat, dtype=bool)
        P |= np.eye(n, dtype=bool)
        label = np.arange(n)  # connected components of the pattern's graph
        changed = True
        while changed:
            new = np.array([label[P[i]].min() for i in range(n)])
            changed = bool(np.any(new != label))
            label = new[new]
        Pinv = label[:, None] == label[None, :]
        P.setflags(write=False)
        Pinv.setflags(write=False)
        #: structural nonzeros of ``M`` and ``M^-1`` (booleans, n x n) for every inertia
        self.mass_pattern: np.ndarray = P
        self.M_inv_pattern: np.ndarray = Pinv

    def _set_inertia(self, owner: str, bodies: tuple[InertialElement, ...]) -> None:
        """The constant mass matrix ``M``, its inverse and the gravity force ``Q_g`` of
        ``bodies`` (the model's own, or those :meth:`with_inertia` is given)."""
        n, kin = len(self.coordinates), self._kin
        g_vec = self.gravity.vector(self.axes)
        parts = _each(
            owner, "body", bodies, lambda b: (b.mass_matrix(kin), b.gravity_force(kin, g_vec))
        )
        M = sum((m for m, _ in parts), np.zeros((n, n)))
        Qg = sum((f for _, f in parts), np.zeros(n))
        self._check_mass_matrix(owner, M)
        M_inv = np.linalg.inv(M)
        if np.any(M[~self.mass_pattern] != 0) or np.any(M_inv[~self.M_inv_pattern] != 0):
            raise ModelError(
                f"{owner}: the mass matrix has entries outside its bodies' mass_pattern(); "
                "an inertial element's mass_pattern() is wrong"
            )
        self.M = _readonly(M)
        self.M_inv = _readonly(M_inv)
        self.Q_g = _readonly(Qg)

    def _set_task(self, owner: str, user_constraints: tuple[ConstraintElement, ...]) -> None:
        """The constraints (implied by bodies, then the user's) and the inputs and outputs,
        checked: unique names, at most as many servo-constraints as inputs."""
        implied = tuple(c for b in self.bodies for c in b.constraints())
        self.constraints: tuple[ConstraintElement, ...] = implied + user_constraints
        self._check_constraints(owner)
        _unique(owner, "actuators", [a.name for a in self.actuators])
        _unique(owner, "outputs", [o.name for o in self.outputs])
        if self.outputs and len(self.outputs) > len(self.actuators):
            raise ModelError(
                f"{owner}: {len(self.actuators)} inputs ({', '.join(self.input_names)}) but "
                f"{len(self.outputs)} servo-constraint outputs ({', '.join(self.output_names)}); "
                "the servo-constraint method needs at least as many inputs as "
                "servo-constraints (as many for Newton; more is a redundant input set, for "
                "solver='bounded')"
            )

    def _build_expressions(self, owner: str, kin: Kinematics) -> None:
        """The symbolic expressions of ``q`` (``phi``, ``Phi_q`` and ``gamma`` by AD, ``H``,
        ``g``) and the CasADi functions generated from them."""
        q, n = kin.q, len(self.coordinates)
        phi_rows = _each(owner, "constraint", self.constraints, lambda c: c.expression(kin))
        # one label per row of phi (a constraint element may have several rows)
        self._phi_labels: tuple[str, ...] = tuple(
            c.name if r.shape[0] == 1 else f"{c.name}[{k}]"
            for c, r in zip(self.constraints, phi_rows, strict=True)
            for k in range(r.shape[0])
        )
        #: the constraint element of each row of phi
        self._phi_owners = tuple(
            c for c, r in zip(self.constraints, phi_rows, strict=True) for _ in range(r.shape[0])
        )
        #: (coordinate, sign, element) of every coordinate whose sign an element fixes
        #: (an element's optional ``coordinate_signs()``: a winch's drum angle, whose rope
        #: length radius * beta must be positive)
        self._signs = tuple(
            (c, sign, e)
            for e in (*self.bodies, *self.constraints, *self.actuators, *self.outputs)
            if callable(getattr(e, "coordinate_signs", None))
            for c, sign in e.coordinate_signs().items()
        )
        cols = _each(owner, "actuator", self.actuators, lambda a: a.column(kin))
        g_rows = _each(owner, "output", self.outputs, lambda o: o.expression(kin))

        qdot = ca.SX.sym("qdot", n)
        phi = ca.vertcat(*phi_rows) if phi_rows else ca.SX(0, 1)
        Phi_q = ca.jacobian(phi, q)
        gamma = ca.mtimes(ca.jacobian(ca.mtimes(Phi_q, qdot), q), qdot)
        H = ca.horzcat(*cols) if cols else ca.SX(n, 0)
        g = ca.vertcat(*g_rows) if g_rows else ca.SX(0, 1)
        # the servo-constraints' left sides: g(q) for position-level outputs, an output's
        # rate_expression(kin, qdot) for velocity-level ones (servo_level = 1)
        self.output_levels: tuple[int, ...] = tuple(
            int(getattr(o, "servo_level", 0)) for o in self.outputs
        )
        servo_rows = [
            o.rate_expression(kin, qdot) if lv else row
            for o, row, lv in zip(self.outputs, g_rows, self.output_levels, strict=True)
        ]
        g_servo = ca.vertcat(*servo_rows) if servo_rows else ca.SX(0, 1)
        # every constraint's geometric violation in metres, as its element defines it
        violations = [
            row
            for rows in _each(owner, "constraint", self.constraints, lambda c: c.violation_m(kin))
            for row in rows
        ]
        dist_rows = [expr for _, expr in violations]
        self._distance_names = tuple(label for label, _ in violations)
        self._point_names = kin.point_names
        pos = ca.horzcat(*[kin.position(p) for p in self._point_names])
        oriented = [b for b in self.bodies if callable(getattr(b, "orientation", None))]
        self._orientation_names = tuple(b.name for b in oriented)
        orient = [b.orientation(kin) for b in oriented]
        self._orientation_sizes = tuple(int(o.numel()) for o in orient)
        orient_col = ca.vertcat(*orient) if orient else ca.SX(0, 1)
        f_cols = _each(owner, "force", self.forces, lambda e: e.generalized_force(kin, qdot))
        Q_f = sum(f_cols[1:], f_cols[0]) if f_cols else ca.SX.zeros(n)
        #: each force element's term of Q_f (columns), to name one undefined at a pose
        self._force_terms = ca.Function("force_terms", [q, qdot], [ca.horzcat(*f_cols)])

        #: symbolic expressions (CasADi SX) of ``q`` and ``qdot``
        self.symbols: dict[str, ca.SX] = {
            "q": q,
            "qdot": qdot,
            "phi": phi,
            "Phi_q": Phi_q,
            "gamma": gamma,
            "H": H,
            "g": g,
            "g_servo": g_servo,
            "Q_f": Q_f,
        }
        F = ca.Function
        #: numeric CasADi functions generated from :attr:`symbols`
        self.functions: dict[str, ca.Function] = {
            "phi": F("phi", [q], [phi], ["q"], ["phi"]),
            "Phi_q": F("Phi_q", [q], [Phi_q], ["q"], ["Phi_q"]),
            "gamma": F("gamma", [q, qdot], [gamma], ["q", "qdot"], ["gamma"]),
            "H": F("H", [q], [H], ["q"], ["H"]),
            "g": F("g", [q], [g], ["q"], ["g"]),
            "g_q": F("g_q", [q], [ca.jacobian(g, q)], ["q"], ["g_q"]),
            "distance_error": F(
                "distance_error", [q], [ca.vertcat(*dist_rows) if dist_rows else ca.SX(0, 1)]
            ),
            "positions": F("positions", [q], [pos], ["q"], ["positions"]),
            "orientations": F("orientations", [q], [orient_col], ["q"], ["orientations"]),
            "Q_f": F("Q_f", [q, qdot], [Q_f], ["q", "qdot"], ["Q_f"]),
            "servo": F("servo", [q, qdot], [g_servo], ["q", "qdot"], ["g_servo"]),
        }

    def with_inertia(self, bodies: Sequence[InertialElement], *, name: str | None = None) -> Model:
        """The same model with other masses and moments of inertia, built in microseconds.

        ``bodies`` must match this model's bodies one to one in everything but ``mass``,
        ``inertia`` and ``inertia_about`` (type, name, points, length, centre of mass,
        local points): the geometry and therefore every symbolic function are shared,
        and only ``M``, ``M^-1`` and ``Q_g`` are recomputed. For studies over masses
        (sweeps, Monte Carlo) where rebuilding the model would dominate the run time.

        Raises ModelError naming the body and the key that differs.
        """
        owner = f"Model {self.name!r}.with_inertia"
        bodies = _as_tuple(owner, "bodies", bodies, InertialElement)
        if len(bodies) != len(self.bodies):
            raise ModelError(
                f"{owner}: {len(bodies)} bodies given; the model has {len(self.bodies)} "
                f"({', '.join(b.name for b in self.bodies)})"
            )
        for old, new in zip(self.bodies, bodies, strict=True):
            a, b = old.describe(), new.describe()
            for key in sorted(set(a) | set(b)):
                if key not in _INERTIAL_KEYS and a.get(key) != b.get(key):
                    raise ModelError(
                        f"{owner}: body {old.name!r} differs in {key!r} ({a.get(key)!r} -> "
                        f"{b.get(key)!r}); only mass and inertia may change: build a new Model"
                    )
        clone = copy.copy(self)
        clone.bodies = bodies
        clone._description = None
        if name is not None:
            clone.name = name
        clone._set_inertia(owner, bodies)
        # ``clone.geometry is self.geometry``: what is derived from the geometry alone is
        # shared (servoctc.equations.cache); anything holding M is the clone's own
        return clone

    # -- construction helpers ---------------------------------------------------
    def _add_points(self, owner: str, kin: Kinematics) -> None:
        _unique(owner, "points", [p.name for p in self.points])
        for p in self.points:
            if len(p.components) != kin.dim:
                raise ModelError(
                    f"{owner}: point {p.name!r} has {len(p.components)} components "
                    f"{p.components}; expected {kin.dim} (axes {self.axes})"
                )
            comps = []
            for axis, c in zip(self.axes, p.components, strict=True):
                if isinstance(c, str):
                    if c not in kin.index:
                        raise ModelError(
                            f"{owner}: point {p.name!r} component {axis}={c!r} is not a "
                            f"coordinate; the model's coordinates are {list(self.coordinates)}"
                        )
                    comps.append(kin.coordinate(c))
                else:
                    comps.append(ca.SX(c))
            kin.add_point(p.name, ca.vertcat(*comps))

    def _check_mass_matrix(self, owner: str, M: np.ndarray) -> None:
        for k, c in enumerate(self.coordinates):
            if M[k, k] <= 0:
                raise ModelError(
                    f"{owner}: coordinate {c!r} carries no mass; attach a PointMass or a body "
                    "to a point that uses it"
                )
        eig = np.linalg.eigvalsh(0.5 * (M + M.T))
        if eig[0] <= 1e-12 * max(1.0, eig[-1]):
            raise ModelError(
                f"{owner}: the assembled mass matrix is not positive definite "
                f"(smallest eigenvalue {eig[0]:.3g}); check the masses and inertias"
            )

    def _check_constraints(self, owner: str) -> None:
        _unique(owner, "constraints", [c.name for c in self.constraints])
        pairs: dict[frozenset, str] = {}
        for c in self.constraints:
            if isinstance(c, RigidDistance):
                key = frozenset((c.first, c.second))
                if key in pairs:
                    raise ModelError(
                        f"{owner}: constraint {c.name!r} repeats {pairs[key]!r} between "
                        f"{c.first!r} and {c.second!r} (a rigid body already implies its base "
                        "length); remove it"
                    )
                pairs[key] = c.name

    # -- sizes and names ----------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of descriptor coordinates."""
        return len(self.coordinates)

    @property
    def m(self) -> int:
        """Number of geometric constraints."""
        return int(self.symbols["phi"].shape[0])

    @property
    def l(self) -> int:  # noqa: E743 - the paper's symbol
        """Number of inputs."""
        return len(self.actuators)

    @property
    def l_g(self) -> int:
        """Number of servo-constraint outputs (``l_g <= l``; ``l_g < l``: redundant inputs)."""
        return len(self.outputs)

    @property
    def redundant(self) -> bool:
        """True if the model has more inputs than servo-constraints (``l > l_g > 0``): the
        step is not square, and only :class:`~servoctc.solvers.Bounded` solves it."""
        return 0 < len(self.outputs) < len(self.actuators)

    def require_square(self, what: str) -> None:
        """Raise a ModelError naming ``what`` if the model has a redundant input set."""
        if self.redundant:
            raise ModelError(
                f"{what} needs as many inputs as servo-constraints; model {self.name!r} has "
                f"{self.l} inputs for {self.l_g} servo-constraints (a redundant input set, "
                "which only solver='bounded' runs)"
            )

    @property
    def dof(self) -> int:
        """Degrees of freedom ``n - m`` (assuming independent constraints)."""
        return self.n - self.m

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.actuators)

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.outputs)

    @property
    def constraint_names(self) -> tuple[str, ...]:
        """One label per row of ``phi`` (the element name, ``name[k]`` for multi-row ones)."""
        return self._phi_labels

    @property
    def distance_constraint_names(self) -> tuple[str, ...]:
        """Labels of the geometric violations in metres that the constraint elements
        define (:meth:`~servoctc.elements.base.ConstraintElement.violation_m`: a
        :class:`~servoctc.elements.RigidDistance`'s name, a spatial body's edges and unit
        vector), the columns of ``SimulationResult.distance_error``."""
        return self._distance_names

    @property
    def point_names(self) -> tuple[str, ...]:
        """All point references, base points first, then body points ``"<body>.<point>"``."""
        return self._point_names

    @property
    def orientation_names(self) -> tuple[str, ...]:
        """The rigid bodies whose orientation :meth:`orientations` reports, in body order."""
        return self._orientation_names

    @property
    def kinematics(self) -> Kinematics:
        """The symbolic context, for building further outputs or expressions."""
        return self._kin

    # -- numeric evaluation (CasADi VM) -------------------------------------------
    def coordinate_vector(self, q: Any, key: str = "q") -> np.ndarray:
        """``q`` as a float array of shape ``(n,)``; raises ModelError naming ``key`` otherwise."""
        arr = np.asarray(q, dtype=float)
        if arr.shape != (self.n,):
            raise ModelError(
                f"Model {self.name!r}: {key} has shape {arr.shape}; expected ({self.n},) "
                f"for coordinates {list(self.coordinates)}"
            )
        return arr

    def _eval(self, fname: str, *args: np.ndarray) -> np.ndarray:
        return np.array(self.functions[fname](*args), dtype=float)

    def phi(self, q: Any) -> np.ndarray:
        """Geometric constraints ``phi(q)``, in each constraint's units (m^2 for a
        :class:`~servoctc.elements.RigidDistance`)."""
        return self._eval("phi", self.coordinate_vector(q)).reshape(-1)

    def Phi_q(self, q: Any) -> np.ndarray:
        """Constraint Jacobian (m x n)."""
        return self._eval("Phi_q", self.coordinate_vector(q)).reshape(self.m, self.n)

    def gamma(self, q: Any, qdot: Any) -> np.ndarray:
        """Convective term ``d(Phi_q)/dt qdot`` (units of phi per s^2)."""
        return self._eval(
            "gamma", self.coordinate_vector(q), self.coordinate_vector(qdot, "qdot")
        ).reshape(-1)

    def H(self, q: Any) -> np.ndarray:
        """Input matrix (n x l)."""
        return self._eval("H", self.coordinate_vector(q)).reshape(self.n, self.l)

    @property
    def has_forces(self) -> bool:
        """True if the model has force elements (``Q_f`` is not identically zero); the
        equations add ``Q_f`` only then, so models without them keep their functions."""
        return bool(self.forces)

    def Q_f(self, q: Any, qdot: Any | None = None) -> np.ndarray:
        """The force elements' generalised force ``Q_f(q, qdot)`` (``qdot = 0`` if omitted)."""
        qd = np.zeros(self.n) if qdot is None else self.coordinate_vector(qdot, "qdot")
        return self._eval("Q_f", self.coordinate_vector(q), qd).reshape(-1)

    def applied_force(self, q: Any, qdot: Any | None = None) -> np.ndarray:
        """``Q_g + Q_f(q, qdot)``: the generalised force besides inputs and constraints."""
        return self.Q_g + self.Q_f(q, qdot) if self.has_forces else self.Q_g

    def g(self, q: Any) -> np.ndarray:
        """Task outputs ``g(q)`` (of a velocity-level output, the quantity whose rate it
        constrains: a :class:`~servoctc.elements.JointAngleRate`'s angle; :meth:`servo`
        gives every servo-constraint's left side)."""
        return self._eval("g", self.coordinate_vector(q)).reshape(-1)

    @property
    def rate_outputs(self) -> tuple[str, ...]:
        """The velocity-level servo-constraint outputs (``output_levels`` 1: a
        :class:`~servoctc.elements.JointAngleRate`), whose servo-constraint is
        ``g_v(q, qdot) - p(t) = 0`` (:meth:`servo`); empty for most models."""
        return tuple(o.name for o, lv in zip(self.outputs, self.output_levels, strict=True) if lv)

    def require_position_outputs(self, what: str) -> None:
        """Raise a ModelError naming ``what`` if the model has velocity-level outputs
        (:attr:`rate_outputs`): ``what`` needs servo-constraints ``g(q) - p = 0``."""
        if self.rate_outputs:
            raise ModelError(
                f"{what} needs position-level servo-constraints g(q) - p = 0; model "
                f"{self.name!r} has the velocity-level output(s) {list(self.rate_outputs)} "
                "(g_v(q, qdot) - p = 0)"
            )

    def servo(self, q: Any, qdot: Any) -> np.ndarray:
        """The servo-constraints' left sides: ``g(q)`` of position-level outputs and
        ``g_v(q, qdot)`` of velocity-level ones (:attr:`output_levels`), in output order."""
        return self._eval(
            "servo", self.coordinate_vector(q), self.coordinate_vector(qdot, "qdot")
        ).reshape(-1)

    def servo_rows(self, Q: Any, Qdot: Any) -> np.ndarray:
        """:meth:`servo` of every row of ``Q``, ``Qdot`` (k x n each): k x ``l_g``."""
        Q, Qd = np.asarray(Q, dtype=float), np.asarray(Qdot, dtype=float)
        if Q.shape[0] == 0:
            return np.zeros((0, self.l_g))
        out = self.functions["servo"].map(Q.shape[0])(Q.T, Qd.T)
        return np.array(out, dtype=float).reshape(self.l_g, Q.shape[0]).T.copy()

    def g_q(self, q: Any) -> np.ndarray:
        """Output Jacobian (l x n)."""
        return self._eval("g_q", self.coordinate_vector(q)).reshape(len(self.outputs), self.n)

    def positions(self, q: Any) -> dict[str, np.ndarray]:
        """Positions of all points (``point_names``), m."""
        P = self._eval("positions", self.coordinate_vector(q)).reshape(len(self.axes), -1)
        return {nm: P[:, k].copy() for k, nm in enumerate(self._point_names)}

    def orientations(self, q: Any) -> dict[str, np.ndarray]:
        """Orientation of every rigid body: its rotation matrix ``R`` (3 x 3, columns the
        body axes in world components) for a spatial body, its angle (rad, shape ``(1,)``)
        for a planar one (see the bodies' ``orientation``)."""
        vals = self._eval("orientations", self.coordinate_vector(q)).ravel()
        out, k = {}, 0
        for nm, size in zip(self._orientation_names, self._orientation_sizes, strict=True):
            block = vals[k : k + size].copy()
            out[nm] = block.reshape(3, 3) if size == 9 else block
            k += size
        return out

    def position(self, ref: str, q: Any) -> np.ndarray:
        """Position of one point, m."""
        if ref not in self._point_names:
            raise ModelError(
                f"unknown point {ref!r}; the model's points are {list(self._point_names)}"
            )
        return self.positions(q)[ref]

    def check_pose(self, q: Any, *, label: str = "state") -> np.ndarray:
        """``q`` as a coordinate vector, or :class:`ModelError` if it is not finite, if a
        coordinate has the wrong sign for an element (an element's ``coordinate_signs()``:
        a winch's rope length ``radius * beta`` must be positive), or if an element is
        undefined there (a non-finite column of ``H(q)``, row of ``phi``, ``Phi_q``, ``g``,
        ``g_q`` or term of ``Q_f``: a cable whose ends coincide has no direction), naming
        the coordinate or the element."""
        q = self.coordinate_vector(q, label)
        if not np.all(np.isfinite(q)):
            raise ModelError(f"{label}: q contains non-finite values: {q}")
        for c, sign, e in self._signs:
            x = float(q[self.coordinates.index(c)])
            if not x * sign > 0:
                raise ModelError(
                    f"{label}: {c} = {x:g} is invalid; expected {c} {'>' if sign > 0 else '<'} 0 "
                    f"for {type(e).__name__} {e.name!r}{_why(e, 'sign_reason')}"
                )
        H, phi, Phi_q = self.H(q), self.phi(q), self.Phi_q(q)
        g, g_q = self.g(q), self.g_q(q)
        terms = np.array(self._force_terms(q, np.zeros(self.n)), dtype=float).reshape(self.n, -1)
        checks = (
            ("input", self.actuators, H.T, "its column of H(q)"),
            ("constraint", self._phi_owners, phi[:, None], "its row of phi(q)"),
            ("constraint", self._phi_owners, Phi_q, "its row of Phi_q(q)"),
            ("output", self.outputs, g[:, None], "its g(q)"),
            ("output", self.outputs, g_q, "its row of g_q(q)"),
            ("force", self.forces, terms.T, "its term of Q_f(q, 0)"),
        )
        for kind, owners, rows, what in checks:
            for e, row in zip(owners, rows, strict=True):
                if not np.all(np.isfinite(row)):
                    bad = row[~np.isfinite(row)][0]
                    raise ModelError(
                        f"{label}: {kind} {e.name!r} ({type(e).__name__}) is undefined at this "
                        f"pose: {what} is {bad}{_why(e, 'undefined_where')}; start where it "
                        "is defined"
                    )
        return q

    def check_state(
        self, q: Any, qdot: Any | None = None, *, tol: float = 1e-8, label: str = "state"
    ) -> None:
        """Raise :class:`ModelError` if ``q`` is not a pose of the model
        (:meth:`check_pose`) or if ``q`` (or ``qdot``) violates a geometric constraint (or
        its velocity form ``Phi_q qdot = 0``) by more than ``tol``, naming the constraint
        and the value."""
        q = self.check_pose(q, label=label)
        dist = dict(zip(self._distance_names, self._eval("distance_error", q).ravel(), strict=True))
        for name, val in zip(self._phi_labels, self.phi(q), strict=True):
            if abs(val) > tol:
                extra = (
                    f" m^2, i.e. a distance error of {dist[name]:+.6g} m" if name in dist else ""
                )
                raise ModelError(
                    f"{label} violates geometric constraint {name!r}: phi = {val:.6g}{extra} "
                    f"(tolerance {tol:g}); correct the initial positions"
                )
        if qdot is not None:
            qd = self.coordinate_vector(qdot, f"{label} velocity")
            for name, val in zip(self._phi_labels, self.Phi_q(q) @ qd, strict=True):
                if abs(val) > tol:
                    raise ModelError(
                        f"{label} velocity violates constraint {name!r}: Phi_q qdot = {val:.6g} "
                        f"(tolerance {tol:g}); correct the initial velocities"
                    )

    def structural_check(self, q: Any, *, rtol: float = 1e-10) -> StructuralCheck:
        """Counts and the structural condition of the servo-constraint method at pose ``q``
        (see :func:`servoctc.model.structure.structural_check`)."""
        return structural_check(self, q, rtol=rtol)

    # -- description ---------------------------------------------------------------
    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the model (elements and sizes); a fresh copy
        of a description made once (the model is immutable)."""
        if self._description is None:
            self._description = json.dumps(self._describe())
        return json.loads(self._description)

    def _describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "axes": list(self.axes),
            "coordinates": list(self.coordinates),
            "points": [p.describe() for p in self.points],
            "bodies": [b.describe() for b in self.bodies],
            "constraints": [c.describe() for c in self.constraints],
            "actuators": [a.describe() for a in self.actuators],
            "outputs": [o.describe() for o in self.outputs],
            "gravity": self.gravity.describe(),
            **({"forces": [f.describe() for f in self.forces]} if self.forces else {}),
            "sizes": {"n": self.n, "m": self.m, "l": self.l, "dof": self.dof},
        }

    def __repr__(self) -> str:
        return (
            f"Model({self.name!r}, n={self.n}, m={self.m}, inputs={list(self.input_names)}, "
            f"outputs={list(self.output_names)})"
        )

    @property
    def unilateral_inputs(self) -> tuple[str, ...]:
        """Names of the inputs that act one way only (cable tensions: an actuator whose
        class sets ``unilateral = True``), in input order."""
        return tuple(a.name for a in self.actuators if a.unilateral)


class Geometry:
    """An identity token of a model's geometry (points, bodies' basic points, constraints,
    actuators, outputs): models that share one share every function of the geometry."""

    __slots__ = ("__weakref__",)

    def __repr__(self) -> str:
        return f"<Geometry {id(self):#x}>"


#: keys of a body's description that are inertia, not geometry (see Model.with_inertia)
_INERTIAL_KEYS = frozenset({"mass", "inertia", "inertia_about", "inertia_com"})


def _why(element: Any, attribute: str) -> str:
    """`` (why)`` from an element's optional text ``attribute`` (``str.format`` with its
    ``describe()``), or ``""``."""
    text = getattr(element, attribute, "")
    return f" ({text.format(**element.describe())})" if text else ""


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a
