"""Backends by name, and the one place where ``backend=`` is resolved.

``backend`` is ``"compiled"`` (default), ``"vm"`` or a backend object (anything with the
:class:`~servoctc.backends.base.Backend` protocol). The compiled backend falls back to
the VM, with one :class:`~servoctc.backends.compiled.CompilerWarning` per reason and
process, when no C compiler is found or when a method it is asked to run has no C
implementation (a step solver other than Newton, an integrator other than RK4).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

from .._core.errors import ConfigError
from .base import Backend, ControllerSpec, PlantSpec
from .compiled._library import compiler_available
from .compiled.backend import CompiledBackend, CompilerWarning
from .vm import VMBackend

__all__ = ["BACKENDS", "resolve_backend"]

#: the backends by name
BACKENDS: dict[str, Callable[[], Backend]] = {"compiled": CompiledBackend, "vm": VMBackend}

_INSTANCES: dict[str, Backend] = {}
_warned: set[str] = set()


def _named(name: str) -> Backend:
    be = _INSTANCES.get(name)
    if be is None:
        be = _INSTANCES[name] = BACKENDS[name]()
    return be


def _fallback(reason: str, stacklevel: int) -> Backend:
    if reason not in _warned:
        _warned.add(reason)
        warnings.warn(
            f"servoctc: {reason}; using the CasADi virtual machine, which is about 10x slower "
            "per step",
            CompilerWarning,
            stacklevel=stacklevel,
        )
    return _named("vm")


def resolve_backend(
    backend: str | Backend, owner: str, spec: ControllerSpec | PlantSpec | None = None
) -> Backend:
    """The backend object for ``backend`` (see the module docstring); ``spec`` is what it
    will run, checked against what the backend supports."""
    if isinstance(backend, str):
        if backend not in BACKENDS:
            opts = ", ".join(repr(a) for a in BACKENDS)
            raise ConfigError(f"{owner}: backend={backend!r} is invalid; expected one of {opts}")
        if backend == "compiled" and not compiler_available():
            return _fallback("no C compiler found (set CC or install gcc/clang)", 4)
        be = _named(backend)
        reason = None if spec is None else be.unsupported(spec)
        if reason is not None:
            return _fallback(f"{reason} (backend 'compiled')", 4)
        return be
    if not isinstance(backend, Backend):
        raise ConfigError(
            f"{owner}: backend={backend!r} is invalid; expected 'compiled', 'vm' or a backend "
            "object with name, unsupported(), step_runner() and plant_runner()"
        )
    reason = None if spec is None else backend.unsupported(spec)
    if reason is not None:
        raise ConfigError(f"{owner}: the backend {backend.name!r} cannot run this: {reason}")
    return backend
