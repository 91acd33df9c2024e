"""Plants beyond servoctc's own: MuJoCo in the loop, and the MJCF export.

* :func:`to_mjcf`, :func:`write_mjcf`: a model as MJCF, with the map between its natural
  coordinates and MuJoCo's joint coordinates (:class:`CoordinateMap`);
* :class:`MujocoPlant`: a :class:`servoctc.control.Plant` simulated by MuJoCo (the
  optional extra ``servoctc[mujoco]``).
"""

from .coordinate_map import CoordinateMap
from .mjcf import MjcfExport, MjcfExportError, to_mjcf, write_mjcf
from .mujoco_plant import MUJOCO_EXTRA, MujocoPlant, import_mujoco, mujoco_version

__all__ = [
    "MUJOCO_EXTRA",
    "CoordinateMap",
    "MjcfExport",
    "MjcfExportError",
    "MujocoPlant",
    "import_mujoco",
    "mujoco_version",
    "to_mjcf",
    "write_mjcf",
]
