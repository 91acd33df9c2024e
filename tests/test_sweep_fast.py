"""The chunked fast path of a sweep (issue 17): its rows are the per-case path's bit for
bit, cases it cannot complete fall back to the per-case path, sweeps it cannot express
run per case with the reason recorded, and its vectorised parts equal their per-case
forms."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from servoctc.scenario.batch import simulate_batch
from servoctc.simulation.metrics import case_metrics, chunk_metrics, settling
from servoctc.sweep import SerialExecutor, SweepStore, load_sweep, run_sweep
from servoctc.sweep.fast import FastPlan, plan
from servoctc.sweep.runner import run_chunk, run_chunk_per_case

from .helpers import write_sweep

TIMES = ("wall_time_s", "cpu_time_s")


def same(a: object, b: object) -> bool:
    """Equal, NaN equal to NaN, and of the same type (the store's dtypes)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float) and math.isnan(a):
        return math.isnan(b)  # type: ignore[arg-type]
    return a == b


# the paper Monte Carlo's draws, wider, so that some masses are negative (invalid cases
# the fast path hands back), with KD and qdot0 too; case 6's trajectory is kept
MC20 = """
seed = 11
samples = 20
[fixed]
t_final = 1.5
[draws]
model.parameters.m_su = { dist = "uniform", low = -1.3, high = 0.2, mode = "relative" }
model.parameters.I_su = { dist = "uniform", low = -0.2, high = 0.2, mode = "relative" }
initial_state.q0.z2 = { dist = "normal", mean = 0.0, std = 0.01, mode = "offset" }
initial_state.q0.x1 = { dist = "normal", mean = 0.0, std = 0.01, mode = "offset" }
gains.KP.z3 = { dist = "uniform", low = -0.3, high = 0.3, mode = "relative" }
gains.KP.z4 = { dist = "uniform", low = -0.3, high = 0.3, mode = "relative" }
gains.KD.x1 = { dist = "uniform", low = -0.3, high = 0.3, mode = "relative" }
[store]
trajectories = [6]
"""


def test_chunked_rows_equal_the_per_case_rows_metric_by_metric(tmp_path):
    sw = load_sweep(write_sweep(tmp_path, MC20))
    assert isinstance(plan(sw), FastPlan)
    idx = list(range(sw.n_cases))
    fast, trajs, info = run_chunk((sw, idx))
    slow, slow_trajs = run_chunk_per_case((sw, idx))
    status = [r["status"] for r in slow]
    n_invalid = status.count("invalid")
    assert 2 <= n_invalid <= 12 and status.count("success") == sw.n_cases - n_invalid
    # the invalid cases and the kept one ran on the per-case path, the rest chunked
    assert info == {
        "chunked": sw.n_cases - n_invalid - 1,
        "per_case": n_invalid + 1,
        "reason": None,
    }
    assert [i for i, _ in trajs] == [i for i, _ in slow_trajs] == [6]
    assert [r["case"] for r in fast] == idx
    for a, b in zip(fast, slow, strict=True):
        assert list(a) == list(b)  # the columns, in order
        for col in a:
            if col not in TIMES:
                assert same(a[col], b[col]), (a["case"], col, a[col], b[col])
    assert all(
        r["wall_time_s"] > 0 and r["cpu_time_s"] >= 0 for r in fast if r["status"] == "success"
    )
    # real runs: the masses and gains changed the responses
    ok = [r for r in fast if r["status"] == "success"]
    assert len({r["servo_error_final.z_SU"] for r in ok}) == len(ok)
    assert len({r["min_cable_tension"] for r in ok}) == len(ok)
    assert all(r["newton_iterations_total"] >= 150 and r["steps"] == 150 for r in ok)


def test_run_sweep_records_the_path_and_resumes_to_identical_rows(tmp_path):
    sw = write_sweep(tmp_path, MC20)
    store = tmp_path / "store"
    rep = run_sweep(sw, store, executor=SerialExecutor(), chunk_size=8)
    assert rep.path["chunked"] + rep.path["per_case"] == 20 and rep.path["reason"] is None
    assert rep.path["chunked"] >= 8
    meta = json.loads((store / "sweep.json").read_text())
    assert meta["runs"][-1]["path"] == rep.path
    reference = SweepStore.open(store).read().drop(columns=list(TIMES))
    parts = SweepStore.open(store).parts()
    assert len(parts) == 3  # a part per chunk
    parts[1].unlink()  # a chunk lost (kill -9 before its part was renamed into place)
    again = run_sweep(sw, store, executor=SerialExecutor(), chunk_size=8)
    assert (again.already_done, again.computed) == (12, 8)
    df = SweepStore.open(store).read().drop(columns=list(TIMES))
    assert df["case"].tolist() == list(range(20))
    import pandas as pd

    pd.testing.assert_frame_equal(df, reference, check_exact=True)


@pytest.mark.parametrize(
    "extra, reason",
    [
        ("[grid]\nh = [0.01, 0.02]\n", "parameter 'h' is not one of"),
        (
            "[grid]\ntrajectory.x_CU.rise = [0.3, 0.4]\n",
            "parameter 'trajectory.x_CU.rise' is not one of",
        ),
        (
            "[grid]\nmodel.parameters.L34 = [0.4, 0.5]\n",
            "'model.parameters.L34' is not a numeric inertial parameter",
        ),
        (
            '[grid]\nmodel.parameters.inertia_about = ["com", "first_point"]\n',
            "'model.parameters.inertia_about' is not a numeric inertial parameter",
        ),
        (
            '[fixed]\nplant.kind = "mujoco"\n[grid]\ngains.KP.x1 = [1.0, 2.0]\n',
            "the plant is 'mujoco'",
        ),
        ('[grid]\ngains.KP.x1 = [1.0, 2.0]\n[store]\ntrajectories = "all"\n', "'all'"),
    ],
)
def test_sweeps_the_fast_path_cannot_express_say_why(tmp_path, extra, reason):
    sw = load_sweep(write_sweep(tmp_path, extra))
    p = plan(sw)
    assert isinstance(p, str) and reason in p


def test_a_sweep_off_the_fast_path_runs_per_case_and_says_so(tmp_path):
    sw = write_sweep(tmp_path, "[fixed]\nt_final = 0.1\n[grid]\nh = [0.01, 0.02]\n")
    rep = run_sweep(sw, tmp_path / "store", executor=SerialExecutor())
    assert rep.path["chunked"] == 0 and rep.path["per_case"] == 2
    assert "parameter 'h'" in rep.path["reason"]
    assert SweepStore.open(tmp_path / "store").read()["steps"].tolist() == [10, 5]


def test_chunk_metrics_equal_case_metrics_bit_for_bit(tmp_path):
    sw = load_sweep(write_sweep(tmp_path, MC20))
    scenarios = [sw.scenario(i) for i in range(sw.n_cases) if _valid(sw, i)][:6]
    results = simulate_batch(scenarios)
    md = scenarios[0].model
    settled = set()
    for tol, hold in ((1e-3, 0.5), (2e-2, 0.0), (1e-9, 0.0), (0.05, 1.4)):
        col = chunk_metrics(
            results[0].t,
            np.stack([r.phis for r in results]),
            np.stack([r.distance_error for r in results]),
            np.stack([r.u for r in results]),
            np.stack([r.newton_iters for r in results]),
            md,
            settle_tol=tol,
            settle_hold=hold,
        )
        for k, r in enumerate(results):
            row = case_metrics(r, md, settle_tol=tol, settle_hold=hold)
            for name, v in row.items():
                if name != "wall_time_s":
                    assert same(col[name].tolist()[k], v), (tol, hold, k, name)
            # the vectorised settling rule against the scalar one, settling()
            for j, o in enumerate(md.output_names):
                ok, T = settling(r.t, r.phis[:, j], tol, hold)
                assert col[f"settled.{o}"].tolist()[k] is ok, (tol, hold, k, o)
                assert same(col[f"settling_time.{o}"].tolist()[k], T), (tol, hold, k, o)
        settled.update(col["settled"].tolist())
    assert settled == {True, False}  # both branches of the settling rule were compared


def _valid(sw, i):
    try:
        sw.scenario(i)
    except Exception:
        return False
    return True


def test_initial_states_equal_initial_state_per_model():
    from servoctc.cases.acroboter_planar import paper_scenario

    case = paper_scenario(t_final=0.1)
    ctrl = case.controller()
    params = case.model.bodies
    models = [case.model] + [
        case.model.with_inertia([type(b)(**{**_fields(b), "mass": b.mass * f}) for b in params])
        for f in (0.8, 1.3)
    ]
    p0 = case.reference(np.array([0.0]))[0]
    many = ctrl.initial_states(case.qd0, case.yd0, models, p0=p0)
    for md, d in zip(models, many, strict=True):
        one = ctrl.initial_state(case.qd0, case.yd0, p0=p0, model=md)
        assert np.array_equal(one.z, d.z)
    assert not np.array_equal(many[0].u, many[1].u)  # the inertia changed the start


def _fields(body):
    import dataclasses

    return {f.name: getattr(body, f.name) for f in dataclasses.fields(body)}


def test_cases_the_fast_path_hands_back_get_the_per_case_rows(tmp_path):
    # the base's desired start is off the task (g(qd0) != p(0)): every case fails to
    # start; the fast path hands them all back and the rows are the per-case path's
    sw = load_sweep(
        write_sweep(
            tmp_path,
            "[fixed]\nt_final = 0.1\ninitial_state.qd0.z2 = -0.75\n"
            "[grid]\ngains.KP.x1 = [100.0, 200.0]\n",
        )
    )
    assert isinstance(plan(sw), FastPlan)
    fast, _, info = run_chunk((sw, [0, 1]))
    slow, _ = run_chunk_per_case((sw, [0, 1]))
    assert info["chunked"] == 0 and info["per_case"] == 2
    assert [r["status"] for r in slow] == ["invalid", "invalid"]
    assert "violates servo-constraint" in slow[0]["error"]
    for a, b in zip(fast, slow, strict=True):
        assert all(same(a[c], b[c]) for c in a if c not in TIMES)


def test_inertia_variant_equals_build_model_bit_for_bit():
    from servoctc._core.errors import ModelError
    from servoctc.scenario.errors import ScenarioFileError
    from servoctc.scenario.registry import build_model, inertia_variant, inertial_fields
    from servoctc.scenario.spec import ModelSpec

    fields = inertial_fields("acroboter_planar")
    assert set(fields) == {"m_cu", "m_cc", "m_su", "I_su"}
    assert fields["m_su"] == (("SU", "mass"),) and fields["I_su"] == (("SU", "inertia"),)
    base = ModelSpec(name="acroboter_planar", parameters={"m_su": 9.3})
    like, _ = build_model(base)
    rng = np.random.default_rng(5)
    for about in ("com", "first_point"):
        for _ in range(4):
            params = {
                "m_cu": float(rng.uniform(15, 25)),
                "m_cc": float(rng.uniform(0.3, 0.7)),
                "m_su": float(rng.uniform(7, 11)),
                "I_su": float(rng.uniform(0.6, 1.0)),
                "inertia_about": about,
            }
            spec = ModelSpec(name="acroboter_planar", parameters=params)
            ref, _ = build_model(spec, cache=False)
            tpl, _ = build_model(
                ModelSpec(name="acroboter_planar", parameters={"inertia_about": about})
            )
            got = inertia_variant(spec, tpl, ["m_cu", "m_cc", "m_su", "I_su"])
            for a in ("M", "M_inv", "Q_g"):
                assert np.array_equal(getattr(got, a), getattr(ref, a)), (about, a)
            assert not np.array_equal(got.M, like.M)
    # refused as build_model refuses: the schema, then the elements
    bad = ModelSpec(name="acroboter_planar", parameters={"m_su": -1.0})
    with pytest.raises(ScenarioFileError, match=r"m_su = -1\.0 is invalid"):
        inertia_variant(bad, like, ["m_su"])
    with pytest.raises(ScenarioFileError, match=r"m_su = -1\.0 is invalid"):
        build_model(bad)
    heavy = ModelSpec(
        name="acroboter_planar", parameters={"I_su": 0.1, "inertia_about": "first_point"}
    )
    tpl, _ = build_model(
        ModelSpec(name="acroboter_planar", parameters={"inertia_about": "first_point"})
    )
    with pytest.raises(ModelError, match="not positive definite"):
        inertia_variant(heavy, tpl, ["I_su"])
