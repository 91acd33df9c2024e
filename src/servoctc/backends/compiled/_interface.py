r"""The C interface of the compiled runtime, in one table: the fields of its structs and the
codes of its step solvers.

Everything on either side of the interface is generated from :data:`CTRL_PARAMS`,
:data:`PLANT_PARAMS`, :data:`STEP_INFO` and :data:`C_METHODS`::

    c_header()            -> servoctc_params_types.h   the C typedefs and SV_METHOD_* codes,
                                                        #included by servoctc_rt.h
    CStruct.ctypes_fields -> CtrlParams, PlantParams, StepInfo (servoctc.backends.compiled
                                                        ._library), the same fields in order
    ctrl_param_values(spec), plant_param_values(spec)  the value of every field by name:
                             the bindings build the ctypes structs from them by keyword,
                             write_standalone writes ``P-><field> = ...;`` from them

Storage: a ``const double *`` field points to a contiguous float64 array (matrices
column-major, as :func:`servoctc.backends.base.cm` gives them), a ``const int *`` field to
an ``intc`` array. SI units throughout (the comment of each field says which).

The step solvers that run in C are the rows of :data:`C_METHODS`, found by the solver's
``c_method`` class attribute (its code in ``sv_ctrl_params.method``, ``#define
SV_METHOD_<NAME>``); a solver without one has no C implementation. A field that only one
solver reads (``only``) is 0 (NULL for a pointer) when another solver runs.

To add a field: one :class:`Field` line here, its value in ``ctrl_param_values`` or the
solver's function (:meth:`CStruct.complete` refuses values that leave a field out) and its
use in the runtime's C. To add a C step solver: its ``c_method`` attribute, a
:class:`CMethod` row here with the function that gives its fields (and :class:`Field`
lines, ``only=`` its code, for parameters of its own), and its C in
``runtime/servoctc_ctrl.c`` (dispatched on ``P->method == SV_METHOD_<NAME>``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from ctypes import c_double, c_int, c_ulonglong, c_void_p
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._core.errors import ConfigError
from ...solvers import Bounded, Newton
from ...solvers.qp import QP_TOL
from ..base import ControllerSpec, PlantSpec, cm, step_layout

__all__ = [
    "CTRL_PARAMS",
    "C_METHODS",
    "HEADER",
    "PLANT_PARAMS",
    "REAL_PARAMS",
    "STEP_INFO",
    "CMethod",
    "CStruct",
    "Field",
    "c_header",
    "c_literal",
    "c_method_of",
    "c_number",
    "ctrl_param_values",
    "plant_param_values",
    "real_param_values",
]

#: the generated header's file name
HEADER = "servoctc_params_types.h"

#: C type -> (ctypes type, numpy dtype of the array it points to, or None for a scalar)
_TYPES: dict[str, tuple[Any, Any]] = {
    "double": (c_double, None),
    "int": (c_int, None),
    "unsigned long long": (c_ulonglong, None),
    "const double *": (c_void_p, np.float64),
    "const int *": (c_void_p, np.intc),
    # an address given as an int, of memory owned elsewhere (MuJoCo's, a library's)
    "void *": (c_void_p, None),
    "double *": (c_void_p, None),
}


@dataclass(frozen=True)
class Field:
    """One field of a runtime struct."""

    name: str
    c_type: str  #: ``"double"``, ``"int"``, ``"const double *"`` or ``"const int *"``
    doc: str  #: its meaning and SI unit (the C comment)
    only: int | None = None  #: the ``c_method`` of the one solver that reads it, else None

    def __post_init__(self) -> None:
        if self.c_type not in _TYPES:  # pragma: no cover - a table error
            raise ValueError(f"field {self.name}: C type {self.c_type!r}, expected {_TYPES}")

    @property
    def ctype(self) -> Any:
        """Its ctypes type (``c_void_p`` for a pointer: set from an address or None)."""
        return _TYPES[self.c_type][0]

    @property
    def dtype(self) -> Any:
        """The numpy dtype of the array it points to, or None for a scalar."""
        return _TYPES[self.c_type][1]

    @property
    def unused(self) -> Any:
        """Its value when the running solver does not read it: NULL (None) or 0."""
        return None if self.dtype is not None else 0

    def declaration(self) -> str:
        sep = "" if self.c_type.endswith("*") else " "
        return f"{self.c_type}{sep}{self.name};"


@dataclass(frozen=True)
class CStruct:
    """A runtime struct: its C name and its fields in memory order."""

    c_name: str
    doc: str
    fields: tuple[Field, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    def ctypes_fields(self) -> list[tuple[str, Any]]:
        """``_fields_`` of the matching :class:`ctypes.Structure`."""
        return [(f.name, f.ctype) for f in self.fields]

    def typedef(self, solvers: Mapping[int, str] | None = None) -> str:
        """The C ``typedef struct {...} <c_name>;``, one field a line with its comment;
        a solver's own fields under a line naming it (``solvers``: code -> name)."""
        width = max(len(f.declaration()) for f in self.fields) + 1
        lines = [f"/* {self.doc} */", "typedef struct {"]
        only = None
        for f in self.fields:
            if f.only != only and solvers is not None:
                lines.append(
                    "  /* read by every solver: */"
                    if f.only is None
                    else f"  /* read by {solvers[f.only]} only (0 for the others): */"
                )
            only = f.only
            lines.append(f"  {f.declaration():<{width}}/* {f.doc} */")
        lines.append(f"}} {self.c_name};")
        return "\n".join(lines)

    def complete(self, values: Mapping[str, Any], method: int | None = None) -> dict[str, Any]:
        """``values`` checked against the fields and in their storage: every field given
        (those only another solver than ``method`` reads are filled in unused, and must not
        be given), none unknown; arrays as contiguous copies of the field's dtype (1-D),
        scalars as float or int. In field order."""
        given = dict(values)
        for f in self.fields:
            if f.only is not None and f.only != method:
                if f.name in given:
                    raise ValueError(
                        f"{self.c_name}: field {f.name!r} is read only by the solver of "
                        f"method {f.only}, given for method {method}"
                    )
                given[f.name] = f.unused
        missing = [n for n in self.names if n not in given]
        unknown = [n for n in given if n not in self.names]
        if missing or unknown:
            raise ValueError(
                f"{self.c_name}: values missing {missing} and unknown {unknown}; "
                f"expected the fields {list(self.names)}"
            )
        out: dict[str, Any] = {}
        for f in self.fields:
            v = given[f.name]
            if f.dtype is not None:
                out[f.name] = None if v is None else np.array(v, dtype=f.dtype).reshape(-1)
            elif f.c_type == "double":
                out[f.name] = float(v)
            else:
                out[f.name] = int(v)
        return out


@dataclass(frozen=True)
class CMethod:
    """A step solver with a C implementation in ``runtime/servoctc_ctrl.c``."""

    solver: type  #: its class; ``solver.c_method`` is the code
    name: str  #: the code's ``#define SV_METHOD_<name>``
    values: Callable[[ControllerSpec], dict[str, Any]]  #: its fields of sv_ctrl_params
    detail: str  #: what the standalone README says after the solver's label
    test_tol: float  #: default tolerance on u of the standalone test program

    @property
    def code(self) -> int:
        return int(self.solver.c_method)

    @property
    def define(self) -> str:
        return f"SV_METHOD_{self.name}"

    @property
    def label(self) -> str:
        return str(getattr(self.solver, "label", self.solver.__name__))


#: the fields only the bounded step solver reads
_BND = Bounded.c_method
#: ``sv_ctrl_params.method``: written as its SV_METHOD_* name (c_literal)
_METHOD = Field("method", "int", "the step solver: an SV_METHOD_* code")

CTRL_PARAMS = CStruct(
    "sv_ctrl_params",
    "the parameters of one controller (sv_ctrl_step, sv_simulate)",
    (
        Field("Minv", "const double *", "M^-1, n x n"),
        Field("Qg", "const double *", "generalised gravity force, n"),
        Field("KP", "const double *", "n x n, N/m"),
        Field("KD", "const double *", "n x n, N s/m"),
        Field("h", "double", "control step, s"),
        Field("tol", "double", "Newton tolerance on ||F||_inf"),
        Field("fd_step", "double", "relative finite-difference step (exact == 0 only)"),
        Field("max_iter", "int", "Newton updates at most"),
        Field("min_iter", "int", "Newton updates at least (0: a warm start within tol stands)"),
        Field("exact", "int", "1: exact Jacobian, 0: forward differences"),
        _METHOD,
        Field("nsoft", "int", "soft servo-constraints, 0..SV_L", _BND),
        Field("soft", "const int *", "their indices among the outputs, increasing", _BND),
        Field("omega", "const double *", "their weights, already scaled by 1/h^4", _BND),
        Field("lo", "const double *", "per input lower bound, N (-INFINITY: none)", _BND),
        Field("hi", "const double *", "per input upper bound, N (+INFINITY: none)", _BND),
        Field("W2", "const double *", "per input squared regularisation weight", _BND),
        Field("uref", "const double *", "per input regularisation reference, N", _BND),
        Field("eps", "double", "regularisation weight", _BND),
        Field("step_tol", "double", "||dz||_inf that counts as settled", _BND),
        Field("qp_tol", "double", "relative feasibility tolerance of a bound row", _BND),
        Field("max_qp_changes", "int", "active-set changes per QP at most", _BND),
        Field("nfree", "int", "redundant input set: SV_L - SV_LG (0 for a square step)", _BND),
        Field("free", "const int *", "the inputs that parametrise the redundant directions", _BND),
        Field("wscale", "double", "1/sqrt(eps): the scale of their QP unknowns", _BND),
    ),
)

PLANT_PARAMS = CStruct(
    "sv_plant_params",
    "the parameters of one Baumgarte plant (sv_plant_step, sv_plant_acc, sv_simulate)",
    (
        Field("M", "const double *", "mass matrix, n x n"),
        Field("Minv", "const double *", "its inverse, n x n"),
        Field("Qg", "const double *", "generalised gravity force, n"),
        Field("alpha", "double", "Baumgarte alpha, 1/s"),
        Field("beta", "double", "Baumgarte beta, 1/s"),
        Field("substeps", "int", "RK4 steps per control step"),
    ),
)

STEP_INFO = CStruct(
    "sv_step_info",
    "what one controller step reports (written by the runtime)",
    (
        Field("iterations", "int", "Newton updates taken"),
        Field("status", "int", "SV_OK or an error code"),
        Field("residual", "double", "final ||F||_inf"),
        Field("residual0", "double", "||F||_inf at the warm start"),
        Field(
            "active_changes",
            "int",
            "active-set changes of the bounded solver's QPs (sv_simulate: the total over the "
            "rows run)",
        ),
    ),
)


REAL_PARAMS = CStruct(
    "sv_real_params",
    "the real loop of one run (sv_simulate_real; servoctc.control.realism)",
    (
        Field("sense", "int", "1: a sensor between the plant and the controller"),
        Field("delay", "int", "sensor: measurement delay K, samples"),
        Field("velocity", "int", "sensor: 0 measured velocity, 1 filtered difference"),
        Field("noisy", "int", "sensor: 1 if a noise std is > 0"),
        Field("tau_f", "double", "sensor: the derivative filter's time constant, s"),
        Field("key", "unsigned long long", "sensor: the noise stream's key, mix(seed + G)"),
        Field("sq", "const double *", "sensor: position noise std per coordinate, m"),
        Field("sv", "const double *", "sensor: velocity noise std per coordinate, m/s"),
        Field("quantum", "const double *", "sensor: position quantum per coordinate, m"),
        Field("actuate", "int", "1: actuator dynamics between the controller and the plant"),
        Field("dead", "int", "actuators: dead time, samples"),
        Field("lag", "const double *", "actuators: exp(-h / tau) per input (0: no lag)"),
        Field("rate", "const double *", "actuators: rate limit per input, N/s (INFINITY)"),
        Field("lo", "const double *", "actuators: saturation per input, N (-INFINITY)"),
        Field("hi", "const double *", "actuators: saturation per input, N (INFINITY)"),
        Field("disturb", "int", "1: disturbances on the plant"),
        Field("qext", "const double *", "disturbances: generalised force per row, (N+1) x n"),
        Field("stage", "const int *", "disturbances: the payload stage of each row, N+1"),
        Field("stage_M", "const double *", "disturbances: M of each stage, n x n stacked"),
        Field("stage_Minv", "const double *", "disturbances: M^-1 of each stage, n x n stacked"),
        Field("stage_Qg", "const double *", "disturbances: Q_g of each stage, n stacked"),
    ),
)


def real_param_values(spec: Any) -> dict[str, Any]:
    """Every field of ``sv_real_params`` for a :class:`~servoctc.backends.base.RealLoopSpec`
    (absent parts: their flag 0, pointers NULL, the others 0)."""
    v: dict[str, Any] = {f.name: f.unused for f in REAL_PARAMS.fields}
    sen, act, dis = spec.sensor, spec.actuators, spec.disturbances
    if sen is not None:
        noisy = bool(np.any(np.asarray(sen["sq"]) > 0) or np.any(np.asarray(sen["sv"]) > 0))
        v.update(
            sense=1,
            delay=sen["delay"],
            velocity=sen["velocity"],
            noisy=int(noisy),
            tau_f=sen["tau_f"],
            key=sen["key"],
            sq=sen["sq"],
            sv=sen["sv"],
            quantum=sen["quantum"],
        )
    if act is not None:
        v.update(
            actuate=1,
            dead=act["dead"],
            lag=act["lag"],
            rate=act["rate"],
            lo=act["lo"],
            hi=act["hi"],
        )
    if dis is not None:
        stages = dis["stages"]
        v.update(
            disturb=1,
            qext=np.ascontiguousarray(dis["qext"], dtype=float),
            stage=np.asarray(dis["stage"], dtype=np.intc),
            stage_M=np.concatenate([cm(md.M) for md in stages]),
            stage_Minv=np.concatenate([cm(md.M_inv) for md in stages]),
            stage_Qg=np.concatenate([md.Q_g for md in stages]),
        )
    return REAL_PARAMS.complete(v)


def _newton_values(spec: ControllerSpec) -> dict[str, Any]:
    nw = spec.solver
    return {
        "tol": nw.tol,
        "fd_step": nw.fd_step,
        "max_iter": nw.max_iter,
        "min_iter": nw.min_iter,
        "exact": 1 if nw.exact else 0,
    }


def _bounded_values(spec: ControllerSpec) -> dict[str, Any]:
    bd = spec.solver
    plan = bd.plan(step_layout(spec.model))
    return {
        "tol": bd.tol,
        "fd_step": 1e-7,  # not read: the bounded solver takes the exact Jacobian
        "max_iter": bd.max_iter,
        "min_iter": 0,  # not read: the bounded solver's own stopping rule
        "exact": 1,
        "nsoft": plan.soft.size,
        "soft": plan.soft,
        "omega": bd.omega(plan),
        "lo": plan.lower,
        "hi": plan.upper,
        "W2": plan.W2,
        "uref": plan.u_ref,
        "eps": bd.epsilon,
        "step_tol": bd.step_tol,
        "qp_tol": QP_TOL,
        "max_qp_changes": bd.max_qp_changes,
        # a redundant input set (SV_LG < SV_L): the inputs that parametrise the redundant
        # directions, their QP unknowns scaled by 1/sqrt(eps)
        "nfree": plan.free.size,
        "free": plan.free,
        "wscale": 1.0 / np.sqrt(bd.epsilon) if plan.free.size else 1.0,
    }


#: the step solvers the runtime runs, by their ``c_method`` code
C_METHODS: tuple[CMethod, ...] = (
    CMethod(Newton, "NEWTON", _newton_values, "", 1e-10),
    CMethod(
        Bounded,
        "BOUNDED",
        _bounded_values,
        " (input bounds, soft servo-constraints; servoctc.solvers.Bounded): Gauss-Newton "
        "with a dual active-set QP per iteration",
        # its stopping rule on a released soft constraint is a step size
        1e-9,
    ),
)
_BY_CODE = {m.code: m for m in C_METHODS}
assert len(_BY_CODE) == len(C_METHODS), "two C step solvers with one c_method"


def c_method_of(solver: Any) -> CMethod | None:
    """The C implementation of ``solver`` (by its class's ``c_method``), or None."""
    code = getattr(type(solver), "c_method", None)
    return None if code is None else _BY_CODE.get(code)


def ctrl_param_values(spec: ControllerSpec) -> dict[str, Any]:
    """Every field of ``sv_ctrl_params`` for ``spec``, by name (see :meth:`CStruct.complete`
    for the storage); a ConfigError if its solver has no C implementation."""
    method = c_method_of(spec.solver)
    if method is None:
        raise ConfigError(f"the step solver {type(spec.solver).__name__} has no C implementation")
    md = spec.model
    common = {
        "Minv": cm(md.M_inv),
        "Qg": md.Q_g,
        "KP": cm(spec.KP),
        "KD": cm(spec.KD),
        "h": spec.h,
        "method": method.code,
    }
    return CTRL_PARAMS.complete({**common, **method.values(spec)}, method.code)


def plant_param_values(spec: PlantSpec) -> dict[str, Any]:
    """Every field of ``sv_plant_params`` for ``spec`` (its integrator an RK4), by name."""
    md = spec.model
    return PLANT_PARAMS.complete(
        {
            "M": cm(md.M),
            "Minv": cm(md.M_inv),
            "Qg": md.Q_g,
            "alpha": spec.alpha,
            "beta": spec.beta,
            "substeps": spec.integrator.substeps,
        }
    )


def c_number(v: float) -> str:
    """A double as C text that reads back to the same value (17 digits; INFINITY)."""
    v = float(v)
    if math.isinf(v):
        return "INFINITY" if v > 0 else "-INFINITY"
    return f"{v:.17g}"


def c_literal(field: Field, value: Any) -> str:
    """A scalar value of ``field`` as C text: the ``SV_METHOD_*`` name for ``method``,
    ``0`` for an unused pointer (None), else the number."""
    if value is None:
        return "0"
    if field is _METHOD:
        return _BY_CODE[int(value)].define
    return c_number(value) if field.c_type == "double" else str(int(value))


def c_header() -> str:
    """``servoctc_params_types.h``: the ``SV_METHOD_*`` codes and the four structs."""
    width = max(len(m.define) for m in C_METHODS) + 1
    lines = [
        "/* Generated by servoctc from servoctc.backends.compiled._interface; do not edit. */",
        "#ifndef SERVOCTC_PARAMS_TYPES_H",
        "#define SERVOCTC_PARAMS_TYPES_H",
        "",
        "/* sv_ctrl_params.method: the step solver sv_ctrl_step runs */",
    ]
    lines += [
        f"#define {m.define:<{width}}{m.code} /* {m.label} (servoctc.solvers."
        f"{m.solver.__name__}) */"
        for m in C_METHODS
    ]
    solvers = {m.code: f"{m.define} ({m.label})" for m in C_METHODS}
    for struct in (CTRL_PARAMS, PLANT_PARAMS, STEP_INFO, REAL_PARAMS):
        lines += ["", struct.typedef(solvers)]
    lines += ["", "#endif", ""]
    return "\n".join(lines)
