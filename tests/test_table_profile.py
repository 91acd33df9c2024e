"""The tabulated profile (``kind = "table"``): against analytic functions, its continuity
class, its schema, and a scenario run on it on both backends."""

from __future__ import annotations

import numpy as np
import pytest

from servoctc._core.errors import ModelError
from servoctc.scenario.errors import ScenarioFileError
from servoctc.scenario.files import build_scenario, load_spec
from servoctc.scenario.registry import PROFILE_KINDS, build_profile
from servoctc.trajectories import quintic, table
from servoctc.trajectories.tables import table_coefficients

EPS = 1e-9


def _sin_table(K: int, order: int):
    t = np.linspace(0.0, 2.0, K + 1)
    cols = [np.sin(t), np.cos(t), -np.sin(t)][: order + 1]
    return table(t, *cols)


@pytest.mark.parametrize(("order", "rate"), [(0, 2.0), (1, 4.0), (2, 6.0)])
def test_table_converges_to_sin_at_the_order_of_its_pieces(order, rate):
    """Interpolation error of sin on [0, 2]: O(H^2) linear, O(H^4) cubic Hermite, O(H^6)
    quintic Hermite (the error of Hermite interpolation with 1, 2, 3 conditions per knot)."""
    tt = np.linspace(0.0, 2.0, 2001)
    errs = [np.abs(_sin_table(K, order)(tt) - np.sin(tt)).max() for K in (8, 16, 32)]
    fitted = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert fitted == pytest.approx([rate, rate], abs=0.15)
    # the bound of Hermite interpolation: max|f^(2r)| H^(2r) / (2^(2r) (2r)!), r conditions
    r = order + 1
    H = 2.0 / 8
    assert errs[0] <= H ** (2 * r) / (2 ** (2 * r) * np.prod(np.arange(1, 2 * r + 1)))


def test_quintic_table_reproduces_a_quintic_polynomial_and_its_derivatives():
    """A degree-5 polynomial is its own quintic Hermite interpolant: the table of the
    minimum-jerk step (values, rates, accelerations at uneven knots) is the step."""
    w = quintic(0.5, 2.0)
    t = np.array([0.5, 0.7, 1.1, 1.15, 1.6, 2.0])
    tab = table(t, w(t), w.derivative()(t), w.derivative(2)(t))
    tt = np.linspace(0.0, 2.5, 1001)
    for k in range(3):
        assert np.abs(tab.derivative(k)(tt) - w.derivative(k)(tt)).max() < 1e-11 * 10**k
    inner = tt[(tt > 0.5) & (tt < 2.0)]  # the jerk jumps at the ends of the step
    assert np.abs(tab.derivative(3)(inner) - w.derivative(3)(inner)).max() < 1e-9
    # exactly the values at the knots (the piece is selected exactly)
    assert np.array_equal(tab(t[:-1]), w(t[:-1]))


@pytest.mark.parametrize(("order", "continuous"), [(0, 1), (1, 2), (2, 3)])
def test_table_is_c_order_and_no_smoother(order, continuous):
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.1, 0.3, 8))
    cols = [rng.normal(size=t.size) for _ in range(order + 1)]
    p = table(t, *cols)
    inner = t[1:-1]
    for k in range(continuous):
        d, slope = p.derivative(k), p.derivative(k + 1)
        # continuous: the difference across a knot is what the next derivative gives
        bound = 3 * EPS * max(abs(slope(x + EPS)) + abs(slope(x - EPS)) for x in inner)
        assert max(abs(d(x + EPS) - d(x - EPS)) for x in inner) < bound + 1e-9, k
    d = p.derivative(continuous)
    assert max(abs(d(x + EPS) - d(x - EPS)) for x in inner) > 1e-3
    # the knot data are met
    for k, col in enumerate(cols):
        assert p.derivative(k)(t[1:-1]) == pytest.approx(col[1:-1], abs=1e-9)


def test_table_holds_its_end_values_outside():
    p = table([1.0, 2.0], [3.0, 5.0], [0.0, 0.0], [0.0, 0.0])
    assert p(0.0) == 3.0 and p(9.0) == 5.0 and p(1.5) == 4.0
    assert p.derivative()(0.5) == 0.0 and p.derivative()(1.5) == pytest.approx(2 * 15 / 8)
    # the derivative at the first knot is the piece's (if_else clamp: no tie average)
    q = table([0.0, 1.0], [0.0, 1.0])
    assert q.derivative()(0.0) == 1.0 and q.derivative()(1.0) == 1.0


def test_linear_coefficients():
    c = table_coefficients([0.0, 1.0, 3.0], [1.0, 2.0, 0.0])
    assert np.array_equal(c, [[1.0, 1.0], [2.0, -2.0]])


@pytest.mark.parametrize(
    ("args", "msg"),
    [
        (([0.0], [1.0]), "at least 2 knots"),
        (([0.0, 0.0], [1.0, 2.0]), "increase strictly"),
        (([0.0, 1.0], [1.0]), "value is invalid"),
        (([0.0, 1.0], [1.0, np.nan]), "value[1]=nan"),
        (([0.0, 1.0], [1.0, 2.0], None, [0.0, 0.0]), "accel needs rate"),
    ],
)
def test_table_errors(args, msg):
    with pytest.raises(ModelError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        table(*args)


def test_table_kind_is_registered_with_its_schema():
    assert "table" in PROFILE_KINDS
    raw = {"kind": "table", "t": [0, 1, 2], "value": [0.0, 1, 0], "rate": [0, 0, 0]}
    p = build_profile(raw)
    assert p.text == "table(C1, 3 knots, 0..2 s)" and p(1.0) == 1.0
    for bad, msg in [
        ({**raw, "t": [0, 2, 1]}, "strictly increasing t"),
        ({**raw, "rate": [0, 0]}, "rate of 3 entries"),
        ({**raw, "rate": None, "accel": [0, 0, 0]}, "rate with accel"),
        ({**raw, "spline": 1}, "spline"),
        ({**raw, "t": [0]}, "t"),
    ]:
        bad = {k: v for k, v in bad.items() if v is not None}
        with pytest.raises(ScenarioFileError, match=msg):
            build_profile(bad)


def _paper_with(trajectory):
    loaded = load_spec("scenarios/paper.toml")
    spec = loaded.spec.model_copy(update={"trajectory": trajectory, "t_final": 2.5})
    return build_scenario(type(loaded)(spec, loaded.base_dir, loaded.source))


@pytest.mark.slow
def test_a_scenario_on_a_table_runs_as_on_its_polynomial_on_both_backends():
    """The paper's task with quintic steps (1.0 to 2.0 s), once as `quintic` profiles and
    once as C2 tables of them (knots 0.1 s apart): the same run, on the VM and compiled."""
    steps = {
        "x_CU": (0.0, 0.4),
        "h_CC": (0.8, -0.2),
        "x_SU": (0.0, 0.2),
        "z_SU": (-1.5, 0.4),
    }
    poly = {
        o: {"kind": "quintic", "t1": 1.0, "t2": 2.0, "start": a, "rise": b}
        for o, (a, b) in steps.items()
    }
    poly["dz_SU"] = 0.0
    t = np.round(np.arange(0.0, 2.5 + 1e-9, 0.1), 12)
    tab = {}
    for o, (a, b) in steps.items():
        w = quintic(1.0, 2.0)
        tab[o] = {
            "kind": "table",
            "t": t.tolist(),
            "value": (a + b * w(t)).tolist(),
            "rate": (b * w.derivative()(t)).tolist(),
            "accel": (b * w.derivative(2)(t)).tolist(),
        }
    tab["dz_SU"] = 0.0
    runs = {}
    for name, traj in (("poly", poly), ("table", tab)):
        sc = _paper_with(traj)
        for backend in ("vm", "compiled"):
            runs[name, backend] = sc.replace(backend=backend).run()
    ref = runs["poly", "vm"]
    for key, res in runs.items():
        assert res.status == "success", key
        assert np.abs(res.u - ref.u).max() < 1e-6, key
        assert np.abs(res.q - ref.q).max() < 1e-10, key
