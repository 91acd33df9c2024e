"""Zero dynamics, classification and index against closed forms; the warnings of
``servoctc run``/``check`` and ``servoctc analyze --zero-dynamics``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from servoctc.analysis.zero_dynamics import (
    reference_smoothness,
    scenario_zero_dynamics,
    task_warnings,
    zero_dynamics,
)
from servoctc.cases import (
    cart_pole,
    crane,
    crane_winch,
    mass_spring_chain,
    two_link_arm,
    two_mass_nmp,
)
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.cli import main
from servoctc.model.library import read_builtin
from servoctc.trajectories import Reference, quintic, ramp, smoothstep

G = 9.81


def test_cart_pole_zero_dynamics_is_the_pendulum():
    zd = scenario_zero_dynamics(cart_pole.scenario())
    L = cart_pole.scenario().parameters["L"]
    assert zd.classification == "marginal"
    np.testing.assert_allclose(
        zd.eigenvalues, [-1j * np.sqrt(G / L), 1j * np.sqrt(G / L)], rtol=1e-12, atol=1e-9
    )
    assert zd.frequencies == pytest.approx([np.sqrt(G / L)], rel=1e-12)
    assert zd.index == 3 and zd.relative_degrees == (2,)


@pytest.mark.parametrize(
    ("builder", "index"),
    [
        (crane.scenario, 5),
        (crane_winch.scenario, 5),
        (mass_spring_chain.scenario, 5),
        (two_link_arm.scenario, 3),
    ],
)
def test_flat_tasks_have_no_zero_dynamics(builder, index):
    zd = scenario_zero_dynamics(builder())
    assert zd.classification == "flat" and zd.eigenvalues.size == 0
    assert zd.index == index
    assert not task_warnings(builder())  # C4 references: smooth enough, not NMP


def test_acroboter_connector_swing_frequency():
    """With the climbing unit, the swinging unit and the connector's height held, the
    connector (0.5 kg) swings sideways between the main cable (0.7 m below the ceiling,
    carrying connector and swinging unit) and the two lower cables, whose resultant
    passes through the connector so that the thruster (0.75 m below the connector) must
    balance the weight's moment: omega^2 = g / m_cc ((m_cc + m_su)/0.7 + m_su/0.75)."""
    zd = scenario_zero_dynamics(paper_scenario())
    m_cc, m_su = 0.5, 9.3
    omega = np.sqrt(G / m_cc * ((m_cc + m_su) / 0.7 + m_su / 0.75))
    assert zd.classification == "marginal"
    assert zd.frequencies == pytest.approx([omega], rel=1e-10)  # 22.759 rad/s, 3.62 Hz
    assert omega == pytest.approx(22.7589, abs=1e-4)
    # the internal motion (outputs held) is the connector's sideways motion x2 alone
    from scipy.linalg import null_space

    v = (zd.linear.N @ null_space(zd.linear.G)).ravel()
    coords = paper_scenario().model.coordinates
    assert np.abs(v) == pytest.approx(np.eye(len(coords))[coords.index("x2")], abs=1e-12)


@pytest.mark.parametrize(
    ("alpha", "d", "cls"),
    [
        (1.5, 0.1, "non-minimum phase"),
        (2.5, 0.0, "non-minimum phase"),
        (0.5, 0.1, "minimum phase"),
        (0.0, 0.0, "marginal"),
        (1.0, 0.1, "minimum phase"),
        (1.0, 0.0, "flat"),
    ],
)
def test_two_mass_zero_dynamics_closed_form(alpha, d, cls):
    md = two_mass_nmp.two_mass_model(alpha, d=d)
    zd = zero_dynamics(md, guess=[0.0, 1.0])
    assert zd.classification == cls
    np.testing.assert_allclose(
        zd.eigenvalues, two_mass_nmp.zero_dynamics_closed_form(alpha, d=d), rtol=1e-10, atol=1e-10
    )
    assert zd.index == {(1.0, 0.0): 5, (1.0, 0.1): 4}.get((alpha, d), 3)


def test_two_mass_builtin_is_alpha_1p5_and_warns(capsys):
    mf = read_builtin("two_mass_nmp")
    assert mf.model.describe() == two_mass_nmp.two_mass_model(1.5).describe()
    zd = scenario_zero_dynamics(two_mass_nmp.scenario())
    assert zd.eigenvalues.real == pytest.approx([0.1 - np.sqrt(2.01), 0.1 + np.sqrt(2.01)])
    (w,) = task_warnings(two_mass_nmp.scenario())
    assert w.startswith("non-minimum-phase task") and "+1.518" in w
    # the computed desired motion diverges: the spring deflection grows like exp(s t)
    res = two_mass_nmp.scenario().run()
    e = res.q[:, 1] - res.q[:, 0] - 1.0
    rate = np.log(abs(e[-1] / e[np.argmin(abs(res.t - 4.5))])) / (res.t[-1] - 4.5)
    assert rate == pytest.approx(0.1 + np.sqrt(2.01), rel=0.01)  # 1.5156 (BE) vs 1.5177


def test_structural_check_reports_index_and_smoothness():
    for name, idx in [
        ("crane", 5),
        ("crane_winch", 5),
        ("cart_pole", 3),
        ("two_link_arm", 3),
        ("mass_spring_chain", 5),
        ("acroboter_planar", 3),
    ]:
        mf = read_builtin(name)
        chk = mf.model.structural_check(mf.reference_pose)
        assert chk.index == idx and chk.required_smoothness == idx - 1
        assert chk.regular == (idx == 3)
        assert f"index {idx}" in chk.index_message
        assert chk.to_dict()["index"] == idx
    for n in (3, 4):
        md = mass_spring_chain.chain_model(n)
        chk = md.structural_check(np.arange(n, dtype=float))
        assert chk.index == 2 * n + 1 == mass_spring_chain.index(n)


def test_reference_smoothness():
    ref = Reference(
        {
            "a": ramp(1.0, 2.0),
            "b": quintic(1.0, 2.0),
            "c": smoothstep(1.0, 2.0, order=4),
            "d": 0.3 * smoothstep(1.0, 2.0, order=6),
        }
    )
    assert reference_smoothness(ref, 3.0, samples=4001) == {"a": 0, "b": 2, "c": 4, "d": 6}


def test_check_warns_when_reference_not_smooth_enough(capsys):
    # the paper's ramps (C0) on an index-3 task: inputs like 1/h at the kinks
    assert main(["check", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    # every ramp of the paper's task, not only the first (issue 25); the constant
    # references are smooth
    assert rep["warnings"] == [
        f"reference {name!r} is C^0 but the task has index 3 and needs C^2 for continuous "
        "inputs: the inputs grow like 1/h where p^(1) jumps"
        for name in ("x_CU", "h_CC", "x_SU", "z_SU")
    ]
    sc = crane.scenario().replace(
        reference=Reference(
            {"x_load": 2.0 * quintic(0.5, 4.5), "z_load": -2.0 + 0.5 * quintic(0.5, 4.5)}
        )
    )
    wx, wz = task_warnings(sc)
    for name, w in (("x_load", wx), ("z_load", wz)):
        assert f"reference {name!r} is C^2 but the task has index 5 and needs C^4" in w
        assert "1/h" in w


def test_cli_zero_dynamics(capsys):
    assert main(["analyze", "scenarios/cart_pole.toml", "--zero-dynamics", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["classification"] == "marginal" and d["index"] == 3
    assert d["frequencies_rad_s"] == pytest.approx([np.sqrt(G / 0.5)])
    assert main(["analyze", "scenarios/two_mass_nmp.toml", "--zero-dynamics"]) == 0
    out = capsys.readouterr().out
    assert "non-minimum phase; index 3" in out and "+1.51774" in out


def test_run_warns_in_one_line_for_a_non_minimum_phase_task(capsys, tmp_path):
    args = ["run", "--no-figure", "-q", "--t-final", "0.5"]
    assert main([*args, "scenarios/two_mass_nmp.toml", "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: non-minimum-phase task")
    assert main([*args, "scenarios/cart_pole.toml", "--out", str(tmp_path / "b")]) == 0
    assert "warning" not in capsys.readouterr().err  # marginal: no warning


def _pencil_zeros(lin) -> np.ndarray:
    """The finite generalised eigenvalues of the Rosenbrock pencil by scipy's QZ: the
    formulation ``LinearTask.zeros`` used before it went numpy-only (an independent one)."""
    import scipy.linalg as sla

    A, B, C = lin.state_space()
    nx, l = A.shape[0], B.shape[1]
    tau = lin.time_scale()
    P = np.block([[A * tau, B], [C, np.zeros((l, l))]])
    E = np.block([[np.eye(nx), np.zeros((nx, l))], [np.zeros((l, nx + l))]])
    alpha, beta = sla.eig(P, E, right=False, homogeneous_eigvals=True)
    finite = np.abs(beta) > np.abs(alpha) / 1e8
    return alpha[finite] / beta[finite] / tau


@pytest.mark.parametrize(
    ("name", "cls", "count"),
    [
        ("paper", "marginal", 2),
        ("spatial", "marginal", 4),
        ("cart_pole", "marginal", 2),
        ("two_mass_nmp", "non-minimum phase", 2),
        ("crane", "flat", 0),
        ("crane_winch", "flat", 0),
        ("two_link_arm", "flat", 0),
        ("mass_spring_chain", "flat", 0),
    ],
)
def test_numpy_zeros_match_the_qz_pencil(name, cls, count):
    """V* (numpy only, what `servoctc run` computes for its warning) against the QZ
    algorithm on the Rosenbrock pencil: the same zeros, hence the same verdict."""
    from servoctc.analysis.zero_dynamics import _classify
    from servoctc.scenario.files import builtin_scenario

    zd = scenario_zero_dynamics(builtin_scenario(name))
    ref = _pencil_zeros(zd.linear)
    assert zd.eigenvalues.size == ref.size == count
    assert zd.classification == _classify(ref, zd.tol) == cls
    for z in ref:  # each QZ zero has a V* zero within 1e-9 relative (multiple ones too)
        assert np.min(np.abs(zd.eigenvalues - z)) <= 1e-9 * max(1.0, abs(z))


def test_run_does_not_import_scipy(tmp_path):
    """The non-minimum-phase check of `servoctc run` costs no scipy import (0.2-0.3 s)."""
    import subprocess
    import sys

    code = (
        "import sys; from servoctc.cli import main; "
        f"rc = main(['run', '--no-figure', '-q', '--t-final', '0.05', '--out', r'{tmp_path}']); "
        "print(rc, sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'matplotlib'}))"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split("\n")[-2] == "0 []"
