r"""The flexible-manipulator case (issue 22 §4; docs/inversion.md, "A flexible arm"): a
two-link arm in the horizontal plane, a motor torque at the shoulder (``JointTorque``
from the ground), a passive elastic elbow (``JointSpringDamper``), the tip's angle
``psi = atan2(z2, x2)`` seen from the shoulder as the output
(``servoctc/model/library/elastic_arm.toml``, ``scenarios/elastic_arm_stable.toml``).

The zero dynamics in closed form
--------------------------------
With ``theta1`` the shoulder angle and ``theta2`` the elbow's deflection, the arm's
equations linearised at the straight arm at rest are, in joint coordinates, ``M theta'' +
[0; d theta2' + k theta2] = [tau; 0]`` with the uniform rods' ``M22 = I2 + m2 c2^2``,
``M21 = M22 + m2 L1 c2``. The tip's direction is ``P2 = L1 e(theta1) + L2 e(theta1 +
theta2)``, so ``psi = theta1 + beta theta2`` to first order, ``beta = L2 / (L1 + L2)``.
Holding ``psi`` sets ``theta1 = psi - beta theta2``, and the elbow's (second) equation
becomes the zero dynamics::

    (M22 - beta M21) theta2'' + d theta2' + k theta2 = 0

Here ``M22 - beta M21 = -0.0208333`` kg m^2 < 0: one root is positive, the task is
non-minimum phase, ``s = +7.4248`` and ``-6.4648`` 1/s. Backward Euler's step turns them
into the rates ``-ln(1 - h s) / h`` (7.7149 and -6.2644 1/s at h = 10 ms) at which the
pre-actuation rises before the move and the post-actuation decays after it (the inverse is
linear there: its deviation from rest is small).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from servoctc import Reference, smoothstep
from servoctc._core.fastcall import mapped
from servoctc.analysis.zero_dynamics import scenario_zero_dynamics
from servoctc.cli import main
from servoctc.control.plant import BaumgartePlant
from servoctc.inversion import TrackingOptions, invert, track
from servoctc.scenario.files import load_scenario

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "scenarios" / "elastic_arm_stable.toml"
STEPS = (0.02, 0.01, 0.005)

# the model's parameters (the scenario's [model.parameters])
L1 = L2 = 0.5
M2, C2, I2 = 1.0, 0.25, 0.0208333
K_ELBOW, D_ELBOW = 1.0, 0.02
M22 = I2 + M2 * C2**2
M21 = M22 + M2 * L1 * C2
A_ZD = M22 - L2 / (L1 + L2) * M21
S_S, S_U = sorted(np.roots([A_ZD, D_ELBOW, K_ELBOW]).real)


def order(errors) -> float:
    return float(np.polyfit(np.log(STEPS), np.log(errors), 1)[0])


def _open_loop(sc, r) -> float:
    """max |psi - p| of the Baumgarte plant (RK4 at h) under the feedforward alone,
    ``u_{i+1}`` held on ``[t_i, t_{i+1}]``, from the inverse's state at ``t = 0``."""
    plant = BaumgartePlant(sc.model, backend="vm")
    q, qd, err = r.q[0].copy(), r.qdot[0].copy(), 0.0
    for i in range(len(r) - 1):
        q, qd = plant.step(q, qd, r.u[i + 1], r.h)
        err = max(err, float(np.max(np.abs(sc.model.g(q) - r.p[i + 1]))))
    return err


def _output_error(sc, res) -> float:
    y = mapped(sc.model.functions["g"], res.q)
    return float(np.max(np.abs(y - sc.reference(res.t))))


@pytest.fixture(scope="module")
def arm():
    return load_scenario(ARM)


@pytest.fixture(scope="module")
def inverses(arm):
    return {h: invert(arm.replace(backend="vm"), h=h) for h in STEPS}


def test_the_task_is_non_minimum_phase_with_the_closed_form_zeros(arm, capsys):
    assert A_ZD == pytest.approx(-0.0208333, abs=1e-7)
    zd = scenario_zero_dynamics(arm)
    assert zd.recommended_method == "stable"
    np.testing.assert_allclose(sorted(zd.eigenvalues.real), [S_S, S_U], rtol=1e-9)
    assert np.abs(zd.eigenvalues.imag).max() == 0.0
    assert S_U == pytest.approx(7.4248, abs=1e-4) and S_S == pytest.approx(-6.4648, abs=1e-4)
    for pose in ("start", "final"):  # the horizontal plane: the same at both rest poses
        assert main(["analyze", str(ARM), "--zero-dynamics", "--pose", pose]) == 0
        out = capsys.readouterr().out
        assert f"pose {pose}: non-minimum phase; index 3" in out
        assert "+7.42481" in out and "-6.46481" in out
    # the model is what the file says: a joint torque, a joint spring-damper, an angle
    desc = arm.model.describe()
    assert [a["type"] for a in desc["actuators"]] == ["JointTorque"]
    assert [f["type"] for f in desc["forces"]] == ["JointSpringDamper"]


def test_invert_gives_a_bounded_inverse_with_pre_and_post_actuation(arm, inverses):
    r = inverses[0.01]
    assert r.status == "converged" and r.iterations == 4  # Newton on the nonlinear residual
    assert (r.stable_modes, r.unstable_modes) == (1, 1)
    assert r.max_servo_error < 1e-12 and not r.warnings
    assert max(r.boundary_residuals["start_stable"], r.boundary_residuals["end_unstable"]) < 1e-15
    # bounded: 0.574 N m at most, the elbow deflected by 0.186 rad (nonlinear)
    assert 0.57 < np.abs(r.u).max() < 0.58
    elbow = np.arctan2(r.q[:, 3] - r.q[:, 1], r.q[:, 2] - r.q[:, 0])
    assert 0.18 < np.abs(elbow - np.arctan2(r.q[:, 1], r.q[:, 0])).max() < 0.19
    # the shipped 1 s of room: the torque acts from t = 0, before the move at 1 s, and
    # after it to t_final; the inverse starts 4.3e-6 from rest
    assert r.pre_actuation == (0.0, 1.0) and r.post_actuation == (4.0, 5.0)
    assert r.boundary_residuals["start_rest"] < 1e-5
    # with 3 s before and after: the pre-actuation rises at Backward Euler's rate of the
    # unstable zero and starts 1.46 s before the move; the post-actuation decays at the
    # stable zero's rate
    roomy = arm.replace(
        reference=Reference({"psi_tip": smoothstep(3.0, 6.0, order=4)}),
        t_final=9.0,
        backend="vm",
    )
    w = invert(roomy)
    assert w.pre_actuation[0] == pytest.approx(1.54) and w.pre_actuation[1] == 3.0
    assert w.post_actuation[0] == 6.0 and w.boundary_residuals["start_rest"] < 1e-12
    h = w.h
    for t, s, tol in ((2.0, S_U, 1e-8), (7.0, S_S, 1e-5)):
        i = round(t / h)
        assert math.log(w.u[i + 1, 0] / w.u[i, 0]) / h == pytest.approx(
            -math.log(1 - h * s) / h, rel=tol
        )


def test_the_plant_under_the_feedforward_alone_follows_p_at_first_order(arm, inverses):
    errs = [_open_loop(arm, inverses[h]) for h in STEPS]
    # 15.3, 7.68, 3.85 mrad (the tip, 1 m from the shoulder: mm): Backward Euler's error
    assert order(errs) == pytest.approx(1.0, abs=0.01)
    assert errs[1] == pytest.approx(7.682e-3, rel=1e-3)
    # the inputs converge at first order too
    d1 = np.max(np.abs(inverses[0.01].u[::2] - inverses[0.02].u))
    d2 = np.max(np.abs(inverses[0.005].u[::2] - inverses[0.01].u))
    assert d1 / d2 == pytest.approx(2.0, rel=0.02)


@pytest.mark.slow
def test_the_closed_loop_tracks_on_the_baumgarte_and_the_mujoco_plant(arm, inverses):
    from servoctc.plants import MujocoPlant

    assert arm.tracking == TrackingOptions(q_weight=100.0)  # the scenario file's weight
    errs, defaults = [], []
    for h in STEPS:
        res = track(arm.replace(h=h), inverses[h])
        assert res.success and res.info.controller["loop"] == "compiled"
        errs.append(_output_error(arm, res))
        defaults.append(_output_error(arm, track(arm.replace(h=h), inverses[h],
                                                 options=TrackingOptions())))  # fmt: skip
    # 6.10, 3.03, 1.51 mrad from rest: first order, 0.39 of the feedforward's alone; the
    # default weights 8.49, 4.47, 2.30 mrad
    assert order(errs) == pytest.approx(1.0, abs=0.02)
    assert errs[1] == pytest.approx(3.029e-3, rel=1e-3)
    assert all(e < 0.75 * d for e, d in zip(errs, defaults, strict=True))  # 0.72 to 0.66
    assert defaults[1] == pytest.approx(4.470e-3, rel=1e-3)
    # MuJoCo (the MJCF export: hinges, the elbow's stiffness and damping, the shoulder's
    # motor; its RK4): the same error to 1e-6 rad
    pytest.importorskip("mujoco")
    plant = MujocoPlant(arm.model)
    on_mujoco = track(arm, inverses[0.01], plant=plant)
    assert on_mujoco.success and on_mujoco.info.plant["name"] == "mujoco"
    assert _output_error(arm, on_mujoco) == pytest.approx(errs[1], abs=1e-6)
    baum = track(arm, inverses[0.01])
    assert np.abs(on_mujoco.q - baum.q).max() < 1e-6  # 6.3e-7 m


def test_the_exported_mjcf_has_the_joints_elements():
    pytest.importorskip("mujoco")
    import mujoco

    from servoctc.plants.mjcf import to_mjcf

    model = load_scenario(ARM).model
    m = mujoco.MjModel.from_xml_string(to_mjcf(model).xml)
    assert (m.nq, m.nv, m.nu) == (2, 2, 1)
    stiff = sorted(float(x) for x in m.jnt_stiffness)
    damp = sorted(float(x) for x in m.dof_damping)
    assert stiff == [0.0, K_ELBOW] and damp == [0.0, D_ELBOW]
    assert float(m.actuator_gear[0, 0]) == 1.0


def test_run_and_the_forward_method_on_the_task(tmp_path, capsys):
    out = tmp_path / "stable"
    assert main(["run", str(ARM), "--no-figure", "-q", "--out", str(out)]) == 0
    assert "warning" not in capsys.readouterr().err
    info = json.loads((out / "result.json").read_text())
    assert info["controller"]["feedback"]["weights"]["q_weight"] == 100.0
    assert info["scenario"]["inversion"]["tracking_q_weight"] == 100.0
    ff = info["controller"]["feedforward"]
    assert ff["unstable_modes"] == 1 and ff["pre_actuation"] == [0.0, 1.0]
    # the forward method (the paper's step in the controller) on the same task: its
    # desired motion diverges along the unstable zero dynamics, and Newton stops
    fw = ["run", str(ARM), "--set", "inversion.method=forward", "--no-figure", "-q"]
    assert main([*fw, "--out", str(tmp_path / "forward")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("warning: non-minimum-phase task: a zero-dynamics eigenvalue at "
                             "Re s = +7.425 1/s")  # fmt: skip
    assert err[-1].startswith("servoctc: error: Newton-Raphson did not converge at t = 1.64 s")
    assert "the task's internal dynamics are unstable at the desired state" in err[-1]
    assert '[inversion] method = "stable"' in err[-1]
