"""What the planar and the spatial MJCF import share: the error, the name helpers, MuJoCo's
disable flags, and what :func:`servoctc.plants.mjcf_import.from_mjcf` returns."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._core.errors import ModelError
from ..model import Model
from .import_map import ImportMap

__all__ = [
    "EPS",
    "ImportedMjcf",
    "Importer",
    "MjcfImportError",
    "disabled",
    "identifier",
    "import_error",
]

EPS = 1e-9


def disabled(mujoco: Any, m: Any, flag: str) -> bool:
    """Whether MuJoCo's ``<flag {flag}="disable"/>`` is set in ``m``."""
    return bool(m.opt.disableflags & int(getattr(mujoco.mjtDisableBit, f"mjDSBL_{flag}")))


class MjcfImportError(ModelError):
    """An element of an MJCF file that servoctc cannot represent exactly."""


def identifier(name: str, fallback: str, taken: set[str]) -> str:
    """``name`` made an identifier (other characters become ``_``), unique in ``taken``."""
    s = re.sub(r"\W", "_", name or "") or fallback
    if s[0].isdigit():
        s = f"_{s}"
    out, k = s, 2
    while out in taken:
        out, k = f"{s}_{k}", k + 1
    taken.add(out)
    return out


@dataclass(frozen=True)
class ImportedMjcf:
    """What :func:`from_mjcf` returns.

    ``model`` is the :class:`~servoctc.Model` (no outputs), ``data`` its model file as a
    dict (``text`` the TOML written by ``servoctc model import``), ``reference_pose`` the
    natural coordinates of MuJoCo's ``qpos0``, ``body_points`` and ``site_points`` the
    point reference of each MuJoCo body and site (by MuJoCo name), ``ctrl_range`` the
    ``ctrlrange`` of each limited input, ``warnings`` what the import warns about."""

    path: Path
    model: Model
    data: dict[str, Any]
    reference_pose: np.ndarray
    body_points: dict[str, str]
    site_points: dict[str, str]
    ctrl_range: dict[str, tuple[float, float]]
    warnings: tuple[str, ...]
    map: ImportMap

    def to_natural(self, qpos: Any, qvel: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qdot)`` of MuJoCo's ``(qpos, qvel)``."""
        return self.map.to_natural(qpos, qvel)

    def to_mujoco(self, q: Any, qdot: Any) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's ``(qpos, qvel)`` of ``(q, qdot)``."""
        return self.map.to_mujoco(q, qdot)

    @property
    def text(self) -> str:
        """The model file (TOML): a header naming the source, the warnings and the input
        limits, then the model."""
        import tomli_w

        head = [
            f"# servoctc model imported from {self.path.name} (servoctc model import);",
            '# MuJoCo\'s own file runs as the plant with [plant] kind = "mujoco", '
            f'mjcf = "{self.path.name}".',
            "# Add the task as [outputs.NAME] entries.",
            *(f"# warning: {w}" for w in self.warnings),
        ]
        if self.ctrl_range:
            lo = ", ".join(f"{k} = {v[0]!r}" for k, v in self.ctrl_range.items())
            hi = ", ".join(f"{k} = {v[1]!r}" for k, v in self.ctrl_range.items())
            head += [
                "# MuJoCo clamps ctrl to ctrlrange; as a scenario's input limits:",
                f"#   [input_limits]  lower = {{ {lo} }}  upper = {{ {hi} }}",
            ]
        return "\n".join(head) + "\n\n" + tomli_w.dumps(self.data)

    def write(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(self.text, encoding="utf-8")
        return path


def import_error(path: Path, message: str) -> MjcfImportError:
    return MjcfImportError(f"MJCF import: {path.name}: {message}")


class Importer:
    """What the planar and the spatial import share: the file's compiled model posed at
    ``qpos0`` (``self.d``), the names taken in each namespace of the model file written
    (points and inertial elements, coordinates, inputs, forces, constraints), the
    warnings, and the points, coordinates and the bodies' and sites' points so far."""

    def __init__(self, path: Path, mujoco: Any, m: Any, name: Any) -> None:
        self.path, self.mujoco, self.m, self.name = path, mujoco, m, name
        self.d = mujoco.MjData(m)
        self.d.qpos[:] = m.qpos0
        mujoco.mj_kinematics(m, self.d)
        self.taken: set[str] = set()
        self.coords_taken: set[str] = set()
        self.inputs_taken: set[str] = set()
        self.forces_taken: set[str] = set()
        self.constraints_taken: set[str] = set()
        self.warnings: list[str] = []
        self.points: dict[str, list[Any]] = {}
        self.coords: list[str] = []
        self.body_points: dict[str, str] = {}
        self.site_points: dict[str, str] = {}

    def fail(self, message: str) -> MjcfImportError:
        return import_error(self.path, message)
