"""Layer 4: numeric backends that evaluate the equations layer's CasADi functions: the
CasADi virtual machine (:class:`VMBackend`) and generated, compiled C
(:class:`CompiledBackend`, see :mod:`servoctc.backends.compiled`).

Backends are given values (:class:`ControllerSpec`, :class:`PlantSpec`), never controller
or plant objects. Imports equations, solvers, model and _core; never control or above.
"""

from .base import (
    Backend,
    ControllerSpec,
    MujocoLoopSpec,
    PlantRunner,
    PlantSpec,
    RealLoopSpec,
    StepRunner,
)
from .compiled.backend import CompiledBackend, CompilerWarning
from .registry import BACKENDS, resolve_backend
from .vm import VMBackend

__all__ = [
    "BACKENDS",
    "Backend",
    "CompiledBackend",
    "CompilerWarning",
    "ControllerSpec",
    "MujocoLoopSpec",
    "PlantRunner",
    "PlantSpec",
    "RealLoopSpec",
    "StepRunner",
    "VMBackend",
    "resolve_backend",
]
