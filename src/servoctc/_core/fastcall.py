"""Low-overhead calls of CasADi functions through preallocated buffers.

Calling a ``casadi.Function`` with numpy arguments converts every argument to
a ``DM`` and every result back, which costs tens of microseconds per argument.
:class:`FastFunction` instead binds numpy memory to the function's inputs and
outputs with ``Function.buffer()`` and evaluates in place. Outputs are
densified, returned as numpy arrays that are *reused* by the next call (copy
them to keep them).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

__all__ = ["FastFunction", "densified", "mapped"]


def densified(f: ca.Function) -> ca.Function:
    """``f`` with every output made dense (structural zeros stored as zeros)."""
    if all(f.sparsity_out(i).is_dense() for i in range(f.n_out())):
        return f
    sym_in = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    outs = f.call(sym_in)
    return ca.Function(f.name(), sym_in, [ca.densify(o) for o in outs], f.name_in(), f.name_out())


class FastFunction:
    """A CasADi function evaluated through ``Function.buffer()``.

    Parameters
    ----------
    f : casadi.Function
        All inputs must be dense. Outputs are densified.
    """

    def __init__(self, f: ca.Function) -> None:
        for i in range(f.n_in()):
            if not f.sparsity_in(i).is_dense():
                raise ValueError(f"FastFunction: input {f.name_in(i)!r} of {f.name()!r} is sparse")
        self.function = densified(f)
        self._buf, self._trigger = self.function.buffer()
        self._sizes = [f.numel_in(i) for i in range(f.n_in())]
        self._names = f.name_in()
        self._keep: list[np.ndarray | None] = [None] * f.n_in()
        self._out: list[np.ndarray] = []
        for i in range(f.n_out()):
            r, c = f.size_out(i)
            flat = np.zeros(r * c)
            self._buf.set_res(i, memoryview(flat))
            # column-major view of the flat buffer
            self._out.append(flat if c == 1 else flat.reshape((r, c), order="F"))

    def __call__(self, *args: Any) -> list[np.ndarray]:
        if len(args) != len(self._sizes):
            raise TypeError(
                f"{self.function.name()}: expected {len(self._sizes)} arguments "
                f"({', '.join(self._names)}), got {len(args)}"
            )
        for i, a in enumerate(args):
            arr = np.asarray(a, dtype=float)
            if arr.ndim > 1:
                arr = arr.ravel(order="F")
            arr = np.ascontiguousarray(arr).reshape(-1)
            if arr.size != self._sizes[i]:
                raise ValueError(
                    f"{self.function.name()}: argument {self._names[i]!r} has {arr.size} "
                    f"entries; expected {self._sizes[i]}"
                )
            self._keep[i] = arr  # keep the memory alive while bound
            self._buf.set_arg(i, memoryview(arr))
        self._trigger()
        return self._out


_MAPPED: dict[tuple[int, int], tuple[ca.Function, FastFunction]] = {}
_MAPPED_MAX = 64


def mapped(f: ca.Function, X: np.ndarray) -> np.ndarray:
    """``f`` (one input, one output) evaluated on every row of ``X``: the output of row ``i``
    flattened column-major into row ``i`` of the result. The mapped functions and their
    buffers are cached by function and row count."""
    X = np.asarray(X, dtype=float)
    k = X.shape[0]
    key = (id(f), k)
    hit = _MAPPED.get(key)
    if hit is None or hit[0] is not f:
        if len(_MAPPED) >= _MAPPED_MAX:
            _MAPPED.pop(next(iter(_MAPPED)))
        hit = _MAPPED[key] = (f, FastFunction(f.map(k)))
    out = hit[1](X.T)[0]  # rows x (k * cols): one column block per map instance
    flat = out.ravel(order="F") if out.ndim > 1 else out
    return flat.reshape(k, f.numel_out(0)).copy()
