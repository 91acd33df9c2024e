r"""The generated maps between natural coordinates and MuJoCo's ``qpos, qvel`` of an
imported file (:mod:`servoctc.plants.mjcf_import`) or of a spatial tree of the export
(:mod:`servoctc.plants.spatial_map`): CasADi functions called through
:class:`~servoctc._core.fastcall.FastFunction` or bound once to fixed arrays
(:meth:`ImportMap.bind`), no per-element Python on the real-time path."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .._core.fastcall import FastFunction, densified

__all__ = ["BoundFunction", "ImportMap"]


class BoundFunction:
    """A CasADi function evaluated into and from fixed arrays (``Function.buffer()`` bound
    once: no allocation per call); ``ins``, ``outs``: contiguous float arrays, kept alive
    here (MuJoCo's ``qpos``, ``qvel`` among them); :meth:`trigger` evaluates."""

    def __init__(self, f: Any, ins: list[np.ndarray], outs: list[np.ndarray]) -> None:
        self.function = densified(f)
        self.arrays = (ins, outs)
        self.buf, self.trigger = self.function.buffer()
        for i, a in enumerate(ins):
            self.buf.set_arg(i, memoryview(a))
        for i, a in enumerate(outs):
            self.buf.set_res(i, memoryview(a))


@dataclass(frozen=True)
class ImportMap:
    """Natural coordinates ``q, qdot`` <-> MuJoCo's ``qpos, qvel`` of an imported file,
    generated from CasADi expressions (:mod:`servoctc.plants.mjcf_import`): ``natural(qpos,
    qvel) -> (q, qdot)`` and ``mujoco(q, qdot, near) -> (qpos, qvel)``, whose hinge angles
    are the ones next to those of ``near`` (a previous ``qpos``: a joint that has turned
    more than half a turn keeps its count of turns; MuJoCo's ``qpos0`` when not given).
    ``hinges``: the indices of the hinge joints in ``qpos``."""

    n: int
    nq: int
    qpos0: np.ndarray
    hinges: np.ndarray
    natural: ca.Function
    mujoco: ca.Function
    _fast: dict[str, FastFunction] = field(default_factory=dict, compare=False)

    def _call(self, key: str, *args: Any) -> tuple[np.ndarray, np.ndarray]:
        f = self._fast.get(key)
        if f is None:
            f = self._fast[key] = FastFunction(self.natural if key == "n" else self.mujoco)
        x, y = f(*(np.asarray(a, dtype=float) for a in args))
        return x.copy(), y.copy()

    def to_natural(self, qpos: Any, qvel: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qdot)`` of MuJoCo's ``(qpos, qvel)``: on the geometric constraints."""
        return self._call("n", qpos, qvel)

    def to_mujoco(
        self, q: Any, qdot: Any, near: Any | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(qpos, qvel)`` of ``(q, qdot)``; the hinge angles next to ``near``'s."""
        return self._call("m", q, qdot, self.qpos0 if near is None else near)

    def bind(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[Any, Any, tuple[np.ndarray, ...]]:
        """Both maps bound to MuJoCo's own ``qpos``, ``qvel`` (MjData's arrays): ``(to_mj,
        to_nat, (q, qdot, near, q_out, qdot_out))``; ``to_mj.trigger()`` maps the arrays
        ``q``, ``qdot`` (hinges next to ``near``) into ``qpos``, ``qvel``,
        ``to_nat.trigger()`` maps those back into ``q_out``, ``qdot_out`` (the plant's step,
        with no allocation)."""
        arrays = tuple(np.zeros(k) for k in (self.n, self.n, self.nq, self.n, self.n))
        q, qd, near, qo, qdo = arrays
        to_mj = BoundFunction(self.mujoco, [q, qd, near], [qpos, qvel])
        to_nat = BoundFunction(self.natural, [qpos, qvel], [qo, qdo])
        return to_mj, to_nat, arrays

    def functions(self) -> tuple[ca.Function, ca.Function]:
        """The maps as CasADi functions, ``(mujoco, natural)`` (the MuJoCo plant's C loop)."""
        return self.mujoco, self.natural

    # the CoordinateMap interface of MujocoPlant
    from_mujoco = to_natural
