"""Runs of imported MuJoCo models for the joint-drawing tests (tests/test_joint_drawing.py):
MuJoCo steps the original file open loop under a ctrl history; each recorded state is
mapped to natural coordinates (``ImportedMjcf.to_natural``) and made a SimulationResult,
whose recorded ``xanchor`` (MuJoCo's world position of each joint's anchor) is the
independent forward kinematics the scene's joints are checked against."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import servoctc as sc
from servoctc.simulation.result import SimulationResult


def mujoco_run(
    xml: Path, *, qpos0: np.ndarray | None = None, t_final: float = 1.0, every: int = 20
) -> tuple[SimulationResult, dict[str, np.ndarray]]:
    """The result of MuJoCo on ``xml`` from ``qpos0`` (default: the model's ``qpos0``) with
    a sine ctrl on every motor, one row each ``every`` 1 ms steps, and MuJoCo's world
    joint anchors per row (``{joint name: (rows, 3)}``)."""
    import mujoco

    imp = sc.from_mjcf(xml)
    md = imp.model
    m = mujoco.MjModel.from_xml_path(str(xml))
    m.opt.timestep = 1e-3
    d = mujoco.MjData(m)
    if qpos0 is not None:
        d.qpos[:] = qpos0
    mujoco.mj_forward(m, d)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    t, Q, Qd, U = [], [], [], []
    anchors: dict[str, list[np.ndarray]] = {n: [] for n in names}
    steps = round(t_final / m.opt.timestep)
    for k in range(steps + 1):
        if k % every == 0:
            mujoco.mj_kinematics(m, d)  # xanchor of this qpos (mj_step leaves an RK stage's)
            q, qdot = imp.to_natural(d.qpos.copy(), d.qvel.copy())
            t.append(d.time)
            Q.append(q)
            Qd.append(qdot)
            U.append(d.ctrl.copy())
            for j, n in enumerate(names):
                anchors[n].append(d.xanchor[j].copy())
        d.ctrl[:] = 0.3 * np.sin(3.0 * d.time + np.arange(m.nu))
        mujoco.mj_step(m, d)
    rows = len(t)
    Q, Qd = np.array(Q), np.array(Qd)
    res = SimulationResult.from_states(
        md,
        t=np.array(t),
        q=Q,
        qdot=Qd,
        qd=Q,
        yd=Qd,
        u=np.array(U).reshape(rows, md.l),
        lam_d=np.zeros((rows, len(md.output_names))),
        phis=np.zeros((rows, len(md.output_names))),
        newton_iters=np.zeros(rows, dtype=int),
        newton_residual=np.zeros(rows),
        step_time_s=np.zeros(rows),
    )
    return res, {n: np.array(a) for n, a in anchors.items()}
