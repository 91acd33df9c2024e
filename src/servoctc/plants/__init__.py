"""Plants beyond servoctc's own: MuJoCo in the loop, and the MJCF export.

* :func:`to_mjcf`, :func:`write_mjcf`: a model as MJCF, with the map between its natural
  coordinates and MuJoCo's joint coordinates (:class:`CoordinateMap`);
* :class:`MujocoPlant`: a :class:`servoctc.control.Plant` simulated by MuJoCo (the
  optional extra ``servoctc[mujoco]``);
* :func:`from_mjcf`: a MuJoCo file (MJCF, URDF) as a servoctc model in natural
  coordinates, and :class:`MujocoFilePlant`, MuJoCo simulating that file itself.
"""

from .coordinate_map import CoordinateMap
from .mjcf import MjcfExport, MjcfExportError, to_mjcf, write_mjcf
from .mjcf_import import ImportedMjcf, MjcfImportError, MujocoFilePlant, from_mjcf
from .mujoco_plant import MUJOCO_EXTRA, MujocoPlant, import_mujoco, mujoco_version

__all__ = [
    "MUJOCO_EXTRA",
    "CoordinateMap",
    "ImportedMjcf",
    "MjcfExport",
    "MjcfExportError",
    "MjcfImportError",
    "MujocoFilePlant",
    "MujocoPlant",
    "from_mjcf",
    "import_mujoco",
    "mujoco_version",
    "to_mjcf",
    "write_mjcf",
]
