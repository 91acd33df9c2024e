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

The two maps are CasADi functions generated from the map's own code
(:meth:`~servoctc.plants.coordinate_map.CoordinateMap.functions`), bound once to MjData's
``qpos`` and ``qvel`` (no Python per element, no allocation per step). With a compiled
controller, :func:`servoctc.simulate` runs the whole loop in C (:meth:`MujocoPlant.closed_loop`:
the controller step, the maps as generated C and ``mj_step`` of the libmujoco the
``mujoco`` package loaded, many rows per call), with the same numbers as the loop stepped
from Python; the run's ``info["plant"]["loop"]`` says which loop ran, and why not the C
one when it did not (another backend, ``native_loop = False``, wrappers of
:mod:`servoctc.control.realism` around the plant, no libmujoco or header beside the
``mujoco`` package).

The MuJoCo model is the MJCF of :func:`~servoctc.plants.mjcf.to_mjcf`, loaded with
``mujoco.MjModel.from_xml_string``. ``mujoco`` is an optional dependency
(``pip install 'servoctc[mujoco]'``).
"""

from __future__ import annotations

import ctypes
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from .._core.bounds import WORK_BOUNDS
from .._core.errors import ConfigError, SimulationError
from .._core.validate import integer
from ..backends import MujocoLoopSpec
from ..backends.compiled import CompilerError
from ..model import Model
from .import_map import BoundFunction
from .mjcf import MjcfExport, to_mjcf

__all__ = ["MUJOCO_EXTRA", "BoundFunction", "MujocoPlant", "import_mujoco", "mujoco_version"]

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


_MJ_STEP: dict[str, tuple[int | None, str | None]] = {}
#: mj_step's declaration in mujoco.h, the signature the C loop calls it with
_MJ_STEP_DECL = "MJAPI void mj_step(const mjModel* m, mjData* d);"


def mj_step_address(mujoco: Any) -> tuple[int | None, str | None]:
    """The address of ``mj_step`` in the libmujoco the ``mujoco`` package loaded (its
    folder's ``libmujoco.so*``, ``.dylib`` or ``.dll``, opened only if already loaded: the
    same library as the bindings'), checked against its header ``include/mujoco/mujoco.h``
    (the declaration the C loop calls) and its version; or ``(None, why not)``."""
    folder = Path(mujoco.__file__).parent
    key = str(folder)
    if key in _MJ_STEP:
        return _MJ_STEP[key]
    header = folder / "include" / "mujoco" / "mujoco.h"
    libs = [*sorted(folder.glob("libmujoco.so*")), *sorted(folder.glob("libmujoco*.dylib"))]
    libs += sorted(folder.glob("mujoco.dll"))
    out: tuple[int | None, str | None]
    if not header.is_file():
        out = None, f"MuJoCo's header {header} is absent"
    elif _MJ_STEP_DECL not in header.read_text(errors="replace"):
        out = None, f"{header} does not declare {_MJ_STEP_DECL!r}"
    elif not libs:
        out = None, f"no libmujoco shared library in {folder}"
    else:
        try:
            mode = getattr(os, "RTLD_NOLOAD", 0) | getattr(os, "RTLD_LAZY", 0)
            lib = ctypes.CDLL(str(libs[0]), mode=mode)
            lib.mj_versionString.restype = ctypes.c_char_p
            version = lib.mj_versionString().decode()
        except (OSError, AttributeError) as exc:
            out = None, f"{libs[0].name} is not the library the mujoco package loaded ({exc})"
        else:
            if version != str(mujoco.__version__):
                out = None, f"{libs[0].name} is MuJoCo {version}, the package {mujoco.__version__}"
            else:
                out = ctypes.cast(lib.mj_step, ctypes.c_void_p).value, None
    _MJ_STEP[key] = out
    return out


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
    native_loop : bool
        A class attribute, settable per plant: True (default), with a controller on the
        compiled backend :func:`servoctc.simulate` runs the whole loop in C
        (:meth:`closed_loop`); False: the loop stepped from Python (the same numbers; for
        comparing the two).
    """

    native_loop = True
    #: True: the C loop records the seconds of mj_step, of the maps and of each row
    #: (``loop_runner.times``, the last C loop's runner; for benchmarks)
    record_loop_times = False
    loop_runner: Any = None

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
        # the maps generated from the map's code, bound to MjData's qpos and qvel
        self._near = np.array(m.qpos0, dtype=float)  # not read by the exported model's map
        self._q, self._qd, self._qo, self._qdo = (np.zeros(model.n) for _ in range(4))
        self._ok = np.ones(1)
        self._to_mj: BoundFunction | None = None
        self._to_nat: BoundFunction | None = None
        try:
            self._maps = self.coordinates.functions()
        except Exception:  # a kind of frame written for floats only: the float map
            self._maps = None  # (closed_loop says why there is no C loop)
        else:
            to_mj, to_nat = self._maps
            self._to_mj = BoundFunction(
                to_mj, [self._q, self._qd, self._near], [d.qpos, d.qvel, self._ok]
            )
            self._to_nat = BoundFunction(to_nat, [d.qpos, d.qvel], [self._qo, self._qdo])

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
        to_mj, to_nat = self._to_mj, self._to_nat
        if to_mj is not None:
            self._q[:], self._qd[:] = q, qdot
            to_mj.trigger()  # qpos, qvel of q, qdot
        if to_mj is None or not self._ok[0]:  # the float map (a frame far off a rotation:
            qpos[:], qvel[:] = self.coordinates.to_mujoco(q, qdot)  # its SVD)
        ctrl[:] = u
        self._mj_step(m, self.mj_data, self.substeps)
        if not math.isfinite(float(qpos.sum() + qvel.sum())):
            raise SimulationError("the MuJoCo plant's state is not finite", t=float("nan"))
        if to_nat is None:
            return self.coordinates.from_mujoco(qpos, qvel)
        to_nat.trigger()
        return self._qo.copy(), self._qdo.copy()

    def closed_loop(self, controller: Any) -> Any:
        """The whole loop of ``controller`` and this plant in C (its backend's
        ``mujoco_loop``: the compiled one), or ``None`` (then :func:`servoctc.simulate`
        steps it from Python); :meth:`describe`'s ``loop`` says which, and why."""
        runner, why = None, self._native_reason(controller)
        if why is None:
            mujoco = self._mujoco
            address, why = mj_step_address(mujoco)
        if why is None:
            try:
                to_mj, to_nat = self._functions()
            except Exception as exc:  # a map without a symbolic form
                why = f"the coordinate map has no generated form ({exc})"
        if why is None:
            m, d = self.mj_model, self.mj_data
            if controller.h != self._h:
                m.opt.timestep = controller.h / self.substeps
                self._h = controller.h
            qpos, qvel, ctrl = self._views
            spec = MujocoLoopSpec(
                to_mujoco=to_mj,
                to_natural=to_nat,
                model=int(m._address),
                data=int(d._address),
                qpos=qpos,
                qvel=qvel,
                ctrl=ctrl,
                near=self._near,
                mj_step=int(address),
                substeps=self.substeps,
                python_step=self.step,
                applied=self.applied,
            )
            try:
                runner = controller.backend.mujoco_loop(controller.spec, spec)
            except (CompilerError, OSError) as exc:  # not built or not loadable: said
                why = f"the C loop's library could not be built or loaded ({exc})"
            else:
                runner.record_times(self.record_loop_times)
                self.loop_runner = runner
        self._loop = (
            "C: the controller step, the maps and mj_step in one call"
            if runner is not None
            else f"Python: {why}"
        )
        return runner

    def _native_reason(self, controller: Any) -> str | None:
        """Why the whole loop cannot run in C with ``controller``, or None."""
        if not self.native_loop:
            return "native_loop = False"
        backend = getattr(controller, "backend", None)
        if not callable(getattr(backend, "mujoco_loop", None)):
            name = getattr(backend, "name", type(backend).__name__)
            return f"the controller's backend {name!r} runs no loop with MuJoCo in C"
        return None

    def _functions(self) -> tuple[Any, Any]:
        """The coordinate maps as CasADi functions (``to_mujoco(q, qdot, near) -> (qpos,
        qvel[, ok])``, ``to_natural``)."""
        maps = getattr(self, "_maps", None)
        if maps is None:
            maps = self._maps = self.coordinates.functions()
        return maps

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
            "loop": self._loop_taken(),
            # soft equalities (connects closing loops): MuJoCo violates them a little
            **({"soft_equalities": int(self.mj_model.neq)} if self.mj_model.neq else {}),
        }

    def _loop_taken(self) -> str:
        """Which loop the run being set up takes (:meth:`closed_loop` decides it for a plant
        given to :func:`servoctc.simulate` itself; wrapped, the plant is stepped)."""
        loop, self._loop = getattr(self, "_loop", None), None
        if loop is None:
            return "Python: stepped from Python (wrapped, or not given to simulate)"
        return str(loop)
