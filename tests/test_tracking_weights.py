r"""The weights of the stable method's time-varying LQR in scenario files (``[inversion]``
``tracking_q_weight``, ``tracking_v_weight``, ``tracking_r``; docs/inversion.md, "The
tracking weights in a scenario file").

The gains are checked against the Riccati equation, independently of the code's AD
linearisation and of its backward recursion:

* ``two_mass_nmp`` is linear and has no geometric constraint, so the plant's step (RK4 of
  ``x' = A_c x + B_c u + c`` with the input held) is ``x_{i+1} = Phi x_i + Gamma u +
  const`` with ``Phi = sum_{j=0}^{4} (h A_c)^j / j!`` and ``Gamma = h sum_{j=0}^{3}
  (h A_c)^j / (j + 1)! B_c``, written here from the model's equations. A time-invariant
  system whose final cost is the stationary one stays at it: every ``K_i`` is the gain
  ``(R + Gamma^T P Gamma)^-1 Gamma^T P Phi`` of the discrete algebraic Riccati equation's
  ``P`` (``scipy.linalg.solve_discrete_are``).
* On ``elastic_arm_stable`` (nonlinear, two length constraints) the gains vary along the
  move; before it, backwards in time, the recursion must converge to the stationary gain
  of the start's rest pose, which the code never computes (its final cost is the end's).
  That gain is computed here from a central-difference linearisation of the plant's step
  on the constraint manifold.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from servoctc import ConfigError, Reference, smoothstep
from servoctc.cli import main
from servoctc.control.plant import BaumgartePlant
from servoctc.inversion import TrackingOptions, invert, track, tracking_gains
from servoctc.scenario.files import load_scenario, scenario_to_toml

ROOT = Path(__file__).resolve().parents[1]
TWO_MASS = ROOT / "scenarios" / "two_mass_nmp_stable.toml"
ARM = ROOT / "scenarios" / "elastic_arm_stable.toml"
WEIGHTS = [
    TrackingOptions(),  # the defaults: 1, 1, 1e-3
    TrackingOptions(q_weight=10.0),
    TrackingOptions(v_weight=0.1, r=1e-1),
    TrackingOptions(q_weight=100.0, v_weight=5.0, r=1e-4),
]


def _stationary_gain(A, B, opts: TrackingOptions) -> np.ndarray:
    d = A.shape[0] // 2
    Q = np.diag(np.r_[np.full(d, opts.q_weight), np.full(d, opts.v_weight)])
    R = opts.r * np.eye(B.shape[1])
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


def _two_mass_step(h: float, m1=1.0, m2=1.0, k=1.0, d=0.1):
    """``Phi, Gamma`` of RK4 on ``m1 x1'' = F + k e + d e'``, ``m2 x2'' = -k e - d e'``
    (``e = x2 - x1 - L0``), the state ``[x1, x2, x1', x2']`` (module docstring)."""
    Ac = np.array(
        [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [-k / m1, k / m1, -d / m1, d / m1],
            [k / m2, -k / m2, d / m2, -d / m2],
        ]
    )
    Bc = np.array([[0.0], [0.0], [1.0 / m1], [0.0]])
    hA = h * Ac
    powers = [np.linalg.matrix_power(hA, j) for j in range(5)]
    Phi = sum(p / math.factorial(j) for j, p in enumerate(powers))
    Gamma = h * sum(p / math.factorial(j + 1) for j, p in enumerate(powers[:4])) @ Bc
    return Phi, Gamma


@pytest.fixture(scope="module")
def two_mass():
    sc = load_scenario(TWO_MASS).replace(backend="vm", t_final=6.0)
    return sc, invert(sc)


@pytest.mark.parametrize("opts", WEIGHTS, ids=lambda o: f"{o.q_weight}-{o.v_weight}-{o.r}")
def test_every_gain_of_the_linear_task_is_the_riccati_equations(two_mass, opts):
    sc, ff = two_mass
    Phi, Gamma = _two_mass_step(sc.h)
    K = _stationary_gain(Phi, Gamma, opts)
    gains = tracking_gains(sc, ff, opts)
    assert gains.K.shape == (len(ff) - 1, 1, 4)
    np.testing.assert_allclose(gains.K, np.broadcast_to(K, gains.K.shape), rtol=1e-9, atol=0)
    assert gains.describe()["weights"] == opts.to_dict()


def test_changing_a_weight_changes_the_gain_as_the_riccati_equation_says(two_mass):
    sc, ff = two_mass
    Phi, Gamma = _two_mass_step(sc.h)
    ref = _stationary_gain(Phi, Gamma, TrackingOptions())
    for opts in WEIGHTS[1:]:
        K = tracking_gains(sc, ff, opts).K[0]
        # each change moves the gain by far more than the agreement above
        assert np.abs(K - ref).max() > 0.05 * np.abs(ref).max()
    # more weight on the positions: stiffer position feedback; a dearer input: softer
    stiff = tracking_gains(sc, ff, TrackingOptions(q_weight=10.0)).K[0]
    soft = tracking_gains(sc, ff, TrackingOptions(r=1e-1)).K[0]
    assert np.linalg.norm(stiff[:, :2]) > np.linalg.norm(ref[:, :2]) > np.linalg.norm(soft[:, :2])


def _manifold_linearisation(sc, q, u, eps=1e-6):
    """Central differences of the plant's step at the rest state ``(q, 0)`` with ``u``
    held, along an orthonormal basis ``W = blkdiag(N, N)`` of the constraint manifold's
    tangent space: ``W^T A W``, ``W^T B`` and ``W``."""
    md = sc.model
    plant = BaumgartePlant(md, sc.baumgarte, backend="vm")
    N = scipy.linalg.null_space(md.Phi_q(q))
    W = scipy.linalg.block_diag(N, N)
    n = md.n
    x0 = np.r_[q, np.zeros(n)]

    def f(x, uu):
        q1, v1 = plant.step(x[:n], x[n:], np.atleast_1d(uu), sc.h)
        return np.r_[q1, v1]

    A = np.column_stack([(f(x0 + eps * w, u) - f(x0 - eps * w, u)) / (2 * eps) for w in W.T])
    B = np.column_stack(
        [(f(x0, u + eps * e) - f(x0, u - eps * e)) / (2 * eps) for e in np.eye(md.l)]
    )
    return W.T @ A, W.T @ B, W


@pytest.fixture(scope="module")
def arm():
    """``elastic_arm_stable`` with 3 s before and after the move (the shipped 1 s leave the
    recursion 4.5e-4 from its limit with the default weights: it converges by about a
    factor 10 per second backwards, the rate of the slowest closed-loop mode)."""
    sc = load_scenario(ARM).replace(backend="vm")
    psi = Reference({"psi_tip": smoothstep(3.0, 6.0, order=4)})
    sc = sc.replace(reference=psi, t_final=9.0)
    return sc, invert(sc)


@pytest.mark.parametrize("opts", WEIGHTS, ids=lambda o: f"{o.q_weight}-{o.v_weight}-{o.r}")
def test_the_time_varying_gain_converges_to_the_stationary_gain_before_the_move(arm, opts):
    sc, ff = arm
    gains = tracking_gains(sc, ff, opts)
    A, B, W = _manifold_linearisation(sc, sc.q0, np.zeros(1))
    K = _stationary_gain(A, B, opts) @ W.T  # acting on [q - q^d; qdot - qdot^d]
    err = [np.abs(gains.K[i] - K).max() / np.abs(K).max() for i in (0, 100, 200)]
    # 6.7e-6, 1.4e-10, 1.2e-6 and 1.5e-10 of the gain at t = 0, converging backwards
    assert err[0] < 2e-5 and err[0] < 0.2 * err[1] < 0.2 * err[2]
    # the end (the code's final cost, at the straight arm turned by 1 rad): 1e-8
    c, s, L1, L2 = math.cos(1.0), math.sin(1.0), 0.5, 0.5
    end = np.array([L1 * c, L1 * s, (L1 + L2) * c, (L1 + L2) * s])
    A, B, W = _manifold_linearisation(sc, end, np.zeros(1))
    K_end = _stationary_gain(A, B, opts) @ W.T
    assert np.abs(gains.K[-1] - K_end).max() < 1e-7 * np.abs(K_end).max()
    # the two ends' gains differ (the arm turned: 0.84 of the largest), and in the move the
    # gains vary (0.39 to 0.48 of it at its middle)
    assert np.abs(K_end - K).max() > 0.8 * np.abs(K).max()
    mid = gains.K[len(ff) // 2]
    assert np.abs(mid - gains.K[0]).max() > 0.3 * np.abs(K).max()


# -- the scenario file's keys ---------------------------------------------------------------
def test_the_weights_from_a_scenario_file_and_back(tmp_path):
    sc = load_scenario(TWO_MASS)
    assert sc.tracking == TrackingOptions()  # left out: the defaults
    assert sc.to_dict()["inversion"] == {"method": "stable"}  # recorded as before
    sc = load_scenario(TWO_MASS, ["inversion.tracking_q_weight=10", "inversion.tracking_r=0.01"])
    assert sc.tracking == TrackingOptions(q_weight=10.0, v_weight=1.0, r=0.01)
    assert sc.to_dict()["inversion"] == {
        "method": "stable",
        "tracking_q_weight": 10.0,
        "tracking_v_weight": 1.0,
        "tracking_r": 0.01,
    }
    back = tmp_path / "back.toml"
    back.write_text(scenario_to_toml(sc))
    assert tomllib.loads(back.read_text())["inversion"] == {
        "method": "stable",
        "tracking_q_weight": 10.0,
        "tracking_r": 0.01,
    }
    assert load_scenario(back).tracking == sc.tracking
    # the forward method takes them (a --set of the method keeps the file valid) unused
    fw = load_scenario(TWO_MASS, ["inversion.method=forward", "inversion.tracking_r=0.01"])
    assert fw.inversion == "forward" and fw.tracking.r == 0.01
    assert fw.to_dict()["inversion"]["tracking_r"] == 0.01
    # in Python: a Scenario field, validated
    assert sc.replace(tracking=None).tracking == TrackingOptions()
    with pytest.raises(ConfigError, match=r"tracking=\{'r': 1\} is invalid; expected servoctc"):
        sc.replace(tracking={"r": 1})


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("inversion.tracking_r=-1", r"inversion\.tracking_r = -1 is invalid; expected a number "
         r"greater than 0"),
        ("inversion.tracking_q_weight=0", r"inversion\.tracking_q_weight = 0 is invalid; "
         r"expected a number greater than 0"),
        ("inversion.tracking_v_weight=fast", r"inversion\.tracking_v_weight = 'fast' is "
         r"invalid; expected a number"),
        ("inversion.tracking_v_weight=inf", r"inversion\.tracking_v_weight = inf is invalid; "
         r"expected a finite number"),
        ("inversion.tracking_qweight=1", r"inversion\.tracking_qweight: unknown key; expected "
         r"one of method, tracking_q_weight, tracking_v_weight, tracking_r, output_weight, "
         r"input_weight$"),
    ],
)  # fmt: skip
def test_a_bad_weight_names_the_key_the_value_and_what_was_expected(override, message):
    with pytest.raises(ConfigError, match=message):
        load_scenario(TWO_MASS, [override])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"r": 0.0}, r"TrackingOptions: r=0\.0 is invalid; expected a number > 0"),
        ({"q_weight": -2.0}, r"TrackingOptions: q_weight=-2\.0 is invalid; expected a number > 0"),
        ({"v_weight": float("nan")}, r"TrackingOptions: v_weight=nan is invalid"),
    ],
)
def test_the_options_reject_bad_weights(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        TrackingOptions(**kwargs)
    with pytest.raises(TypeError):
        TrackingOptions(p_weight=1.0)  # unknown keywords


# -- the defaults reproduce the loop as it was ------------------------------------------------
def test_the_defaults_reproduce_the_results_before_the_weights_were_settable():
    """The reference numbers were computed by commit 9bca174 (the weights fixed in code as
    1, 1 and 1e-3): ``servoctc run scenarios/two_mass_nmp_stable.toml`` on both backends
    gave these values in result.csv and result.json (the same result.csv bit for bit as
    after this change, checked when the change was made)."""
    sc = load_scenario(TWO_MASS).replace(backend="vm")
    ff = invert(sc)
    fixed = tracking_gains(sc, ff, TrackingOptions(q_weight=1.0, v_weight=1.0, r=1e-3))
    default = tracking_gains(sc, ff)
    assert np.array_equal(fixed.K, default.K)
    res = track(sc, ff, gains=default)
    assert float(np.abs(res.phis).max()) == pytest.approx(0.002555306020861847, rel=1e-12)
    assert float(res.u[600, 0]) == pytest.approx(-0.05176114461326761, rel=1e-12)
    assert float(res.q[-1, 0]) == pytest.approx(0.4998696496693127, rel=1e-12)
    lo, hi = default.describe()["gain_norm"]
    assert lo == pytest.approx(62.987677292936134, rel=1e-12)
    assert hi == pytest.approx(62.98767729293685, rel=1e-12)


def test_the_weights_are_recorded_with_the_run(tmp_path):
    out = tmp_path / "run"
    args = ["run", str(TWO_MASS), "--no-figure", "-q", "--t-final", "6", "--out", str(out)]
    assert main([*args, "--set", "inversion.tracking_v_weight=4"]) == 0
    info = json.loads((out / "result.json").read_text())
    weights = {"q_weight": 1.0, "v_weight": 4.0, "r": 1e-3}
    assert info["controller"]["feedback"]["weights"] == weights
    assert info["scenario"]["inversion"]["tracking_v_weight"] == 4.0
    # the folder's scenario.toml reruns with them
    again = load_scenario(out / "scenario.toml")
    assert again.tracking == TrackingOptions(**weights)
    # and they are the loop's: a stiffer velocity weight gives other inputs
    plain = tmp_path / "plain"
    assert main(["run", str(TWO_MASS), "--no-figure", "-q", "--t-final", "6", "--out",
                 str(plain)]) == 0  # fmt: skip
    a = np.loadtxt(out / "result.csv", delimiter=",", skiprows=1, usecols=7)
    b = np.loadtxt(plain / "result.csv", delimiter=",", skiprows=1, usecols=7)
    assert np.abs(a - b).max() > 1e-4
