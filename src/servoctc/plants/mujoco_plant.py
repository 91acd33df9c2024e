"""A plant that servoctc did not write: the robot simulated by MuJoCo.

:class:`MujocoPlant` satisfies :class:`servoctc.control.Plant`. Each ``step(q, qdot, u,
h)``:

1. maps the natural coordinates ``(q, qdot)`` to MuJoCo's ``(qpos, qvel)``
   (:class:`~servoctc.plants.coordinate_map.CoordinateMap`; a state off the geometric
   constraints is projected onto them; a spatial body's free joint takes its position and
   quaternion, its linear velocity in the world frame and its angular velocity in the body
   frame);
2. sets ``ctrl = u`` (the model's input order), held over the step (zero-order hold); a
   cable's negative tension is clamped to zero by its ``ctrlrange`` (:meth:`MujocoPlant.applied`
   says what MuJoCo applies; runs record it where it differs, ``u_applied_<input>``);
3. integrates ``substeps`` steps of MuJoCo's RK4 (``mjINT_RK4``) with time step
   ``h / substeps``;
4. returns the measured ``(q, qdot)`` in natural coordinates, which satisfy the geometric
   constraints exactly (to round-off) by construction.

The MuJoCo model is the MJCF of :func:`~servoctc.plants.mjcf.to_mjcf`, loaded with
``mujoco.MjModel.from_xml_string``. ``mujoco`` is an optional dependency
(``pip install 'servoctc[mujoco]'``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError, SimulationError
from .._core.validate import integer
from ..model import Model
from .mjcf import MjcfExport, to_mjcf

__all__ = ["MUJOCO_EXTRA", "MujocoPlant", "import_mujoco", "mujoco_version"]

#: what to install for the MuJoCo plant
MUJOCO_EXTRA = "pip install 'servoctc[mujoco]'"


def import_mujoco(owner: str = "the MuJoCo plant") -> Any:
    """The ``mujoco`` module, or a :class:`~servoctc.ConfigError` saying which extra to
    install."""
    try:
        import mujoco
    except ImportError:
        raise ConfigError(
            f"{owner} needs the optional package mujoco (>= 4.0), which is not installed; "
            f"install the extra: {MUJOCO_EXTRA}"
        ) from None
    return mujoco


def mujoco_version() -> str | None:
    """The installed MuJoCo's version, or None."""
    try:
        import mujoco
    except ImportError:
        return None
    return str(mujoco.__version__)


class MujocoPlant:
    """The robot of ``model`` simulated by MuJoCo with its RK4 integrator.

    Parameters
    ----------
    model : Model
        The servoctc model; its MJCF (:func:`~servoctc.plants.to_mjcf`) is what MuJoCo
        simulates, and its natural coordinates are what :meth:`step` takes and returns.
    substeps : int
        MuJoCo RK4 steps per plant step (default 1): MuJoCo's time step is
        ``h / substeps``.
    unilateral_cables : bool
        Default True: a cable cannot push, MuJoCo clamps a negative commanded tension to
        zero (``ctrlrange = [0, inf]``). False: cables take either sign, as in servoctc's
        :class:`~servoctc.BaumgartePlant` (for comparing the two plants' dynamics alone).

    Attributes
    ----------
    mj_model, mj_data
        MuJoCo's ``MjModel`` and ``MjData``.
    export : MjcfExport
        The MJCF text and the coordinate map.
    """

    def __init__(self, model: Model, *, substeps: int = 1, unilateral_cables: bool = True) -> None:
        owner = "MujocoPlant"
        if not isinstance(model, Model):
            raise ConfigError(f"{owner}: model must be a Model, got {type(model).__name__}")
        self.substeps = integer(
            owner,
            "substeps",
            substeps,
            1,
            maximum=int(WORK_BOUNDS["substeps"].high),
            error=ConfigError,
        )
        mujoco = import_mujoco(f"{owner} (--plant mujoco)")
        self._mujoco = mujoco
        self.model = model
        self.unilateral_cables = bool(unilateral_cables)
        self.export: MjcfExport = to_mjcf(model, unilateral_cables=self.unilateral_cables)
        self.mj_model = mujoco.MjModel.from_xml_string(self.export.xml)
        self.mj_model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        self.mj_data = mujoco.MjData(self.mj_model)
        m = self.mj_model
        # a free joint has 7 entries in qpos and 6 in qvel: the two addresses differ
        qadr = {m.joint(k).name: int(m.jnt_qposadr[k]) for k in range(m.njnt)}
        vadr = {m.joint(k).name: int(m.jnt_dofadr[k]) for k in range(m.njnt)}
        self.coordinates = self.export.coordinates.bind(qadr, vadr)
        act = tuple(m.actuator(k).name for k in range(m.nu))
        if act != tuple(model.input_names):
            raise ConfigError(
                f"{owner}: MuJoCo's actuators {act} are not the model's inputs {model.input_names}"
            )
        self._site_ids = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in self.export.sites]
        )
        self._h: float | None = None
        d = self.mj_data
        #: MjData's arrays (numpy views of MuJoCo's memory, valid as long as mj_data)
        self._views = (d.qpos, d.qvel, d.ctrl)
        self._mj_step = mujoco.mj_step

    @property
    def version(self) -> str:
        """MuJoCo's version."""
        return str(self._mujoco.__version__)

    def step(self, q: Any, qdot: Any, u: Any, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``(q, qdot)`` by ``h`` (s) with ``u`` held: ``substeps`` MuJoCo RK4
        steps. Raises :class:`~servoctc.SimulationError` if MuJoCo's state is not
        finite afterwards."""
        m = self.mj_model
        if h != self._h:
            m.opt.timestep = h / self.substeps
            if m.neq:  # exported connects as stiff as MuJoCo allows at this step (to_mjcf)
                m.eq_solref[:, 0] = 2 * m.opt.timestep
            self._h = h
        qpos, qvel, ctrl = self._views
        qpos[:], qvel[:] = self.coordinates.to_mujoco(q, qdot)
        ctrl[:] = u
        self._mj_step(m, self.mj_data, self.substeps)
        if not math.isfinite(float(qpos.sum() + qvel.sum())):
            raise SimulationError("the MuJoCo plant's state is not finite", t=float("nan"))
        return self.coordinates.from_mujoco(qpos, qvel)

    def applied(self, u: Any) -> np.ndarray:
        """The inputs MuJoCo applies for the command ``u``: ``ctrl`` clamped to each
        actuator's ``ctrlrange`` where it is limited (a cable's ``[0, inf]``: a negative
        tension is 0), as ``mj_step`` does; ``u`` elsewhere."""
        lim = getattr(self, "_ctrl_limits", None)
        if lim is None:
            m = self.mj_model
            clamp = not (m.opt.disableflags & self._mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
            on = np.asarray(m.actuator_ctrllimited, dtype=bool) & clamp
            lo = np.where(on, m.actuator_ctrlrange[:, 0], -np.inf)
            hi = np.where(on, m.actuator_ctrlrange[:, 1], np.inf)
            lim = self._ctrl_limits = (lo, hi)
        return np.clip(np.asarray(u, dtype=float), lim[0], lim[1])

    def site_positions(self, q: Any, qdot: Any | None = None) -> dict[str, np.ndarray]:
        """World positions (m, in the model's axes) of every point of the model as MuJoCo
        computes them (its sites, after ``mj_kinematics``) at the state ``q``."""
        m, d = self.mj_model, self.mj_data
        qd = np.zeros(self.model.n) if qdot is None else qdot
        d.qpos[:], d.qvel[:] = self.coordinates.to_mujoco(q, qd)
        self._mujoco.mj_kinematics(m, d)
        axes = [("x", "y", "z").index(a) for a in self.model.axes]
        xpos = d.site_xpos[self._site_ids][:, axes]
        return {s: xpos[k].copy() for k, s in enumerate(self.export.sites)}

    def accelerations(self, q: Any, qdot: Any, u: Any) -> np.ndarray:
        """MuJoCo's joint accelerations ``qacc`` (m/s^2, rad/s^2) at ``(q, qdot)`` under
        ``u`` (``mj_forward``)."""
        m, d = self.mj_model, self.mj_data
        d.qpos[:], d.qvel[:] = self.coordinates.to_mujoco(q, qdot)
        d.ctrl[:] = u
        self._mujoco.mj_forward(m, d)
        return d.qacc.copy()

    def describe(self) -> dict[str, Any]:
        return {
            "type": "MujocoPlant",
            "name": "mujoco",
            "engine": "MuJoCo",
            "mujoco_version": self.version,
            "integrator": "RK4",
            "substeps": self.substeps,
            "unilateral_cables": self.unilateral_cables,
            "input_hold": "zero-order",
            # soft equalities (connects closing loops): MuJoCo violates them a little
            **({"soft_equalities": int(self.mj_model.neq)} if self.mj_model.neq else {}),
        }
