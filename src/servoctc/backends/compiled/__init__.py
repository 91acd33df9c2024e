"""The compiled backend: C generated from the symbolic model, compiled once, cached.

What is generated, and from what::

    Model (CasADi SX) -> residual F(z) of eq. (8), dF/dz (AD) -+
                      -> KKT system of eq. (15)               -+-> servoctc_model.c
    runtime/servoctc_ctrl.c  Newton loop, dense LU (partial pivoting), the bounded solver
    runtime/servoctc_sim.c   RK4 step, closed loop, batch of runs, the tracking loop
    _interface.py (the structs' fields, the solvers' codes) -----> servoctc_params_types.h
    all of them, cc -O3 -------------------------------------------> libservoctc_model.so

``M``, ``M^-1``, ``Q_g``, the gains, ``h``, the Newton options and the Baumgarte
parameters are *runtime inputs*, so one library serves every model with the same geometry
(any masses and inertias) and every gain set. The library is compiled with the system C
compiler (``$CC``, else ``cc``/``gcc``/``clang``; flags :data:`CFLAGS`) on first use and
cached in :func:`cache_dir`; without a compiler the controller and plant fall back to the
CasADi virtual machine with one :class:`CompilerWarning`.

The runtime is plain C99 with no allocation and no globals; :func:`write_standalone` writes
the controller step alone, with no Python or CasADi dependency, for a real-time target.
"""

from ._library import Library, compiler_available, library_for
from ._toolchain import (
    CFLAGS,
    BuildInfo,
    CompilerError,
    cache_dir,
    compiler_version,
    find_compiler,
)
from .backend import CompiledBackend, CompilerWarning
from .standalone import write_standalone

__all__ = [
    "CFLAGS",
    "BuildInfo",
    "CompiledBackend",
    "CompilerError",
    "CompilerWarning",
    "Library",
    "cache_dir",
    "compiler_available",
    "compiler_version",
    "find_compiler",
    "library_for",
    "write_standalone",
]
