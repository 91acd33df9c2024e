"""The compiled backend: same numbers as the VM, a cache that does not recompile, a VM
fallback without a compiler, batches equal to single runs, and standalone C that
reproduces Python's u."""

from __future__ import annotations

import itertools
import re
import shutil
import subprocess
import sys
import warnings

import numpy as np
import pytest

import servoctc
from servoctc import BaumgartePlant, ConfigError, Newton, ServoConstraintCTC, simulate_batch
from servoctc.backends import registry
from servoctc.backends.compiled import _library, _toolchain
from servoctc.cases.acroboter_planar import AcroboterParameters, build_model, paper_scenario
from servoctc.simulation import simulate

needs_cc = pytest.mark.skipif(
    not servoctc.backends.compiled.compiler_available(), reason="no C compiler on this machine"
)


@pytest.fixture(scope="module")
def vm_results():
    return {
        jac: paper_scenario(solver=Newton(jacobian=jac)).replace(backend="vm").run()
        for jac in ("exact", "finite-difference")
    }


@needs_cc
@pytest.mark.slow
def test_backends_agree_over_the_paper_scenario(paper_result, paper_result_fd, vm_results):
    """compiled vs VM vs finite-difference Jacobian, 6 s: q within 1e-9 (issue 3)."""
    assert paper_result.info["controller"]["backend"] == "compiled"
    assert paper_result.info["plant"]["backend"] == "compiled"
    ref = vm_results["exact"]
    for res in (paper_result, paper_result_fd, vm_results["finite-difference"]):
        assert res.success and len(res) == 601
        assert np.max(np.abs(res.q - ref.q)) < 1e-9
        assert np.max(np.abs(res.u - ref.u)) < 1e-6  # N; inputs up to 1.2 kN
    # same iterations and stopping rule: identical histograms and counters
    assert np.array_equal(paper_result.newton_iters, ref.newton_iters)
    assert paper_result.counters == ref.counters
    assert paper_result_fd.counters == vm_results["finite-difference"].counters


@needs_cc
def test_per_step_api_equals_the_vm():
    sc = paper_scenario(t_final=0.5)
    loops = {}
    for be in ("compiled", "vm"):
        ctrl = sc.replace(backend=be).controller()
        plant = sc.replace(backend=be).plant()
        loops[be] = (ctrl.loop(sc.reference, sc.qd0), plant)
    q, qdot = sc.q0.copy(), sc.qdot0.copy()
    for _ in range(50):
        sols = {be: lp.step(q, qdot) for be, (lp, _) in loops.items()}
        assert sols["compiled"].iterations == sols["vm"].iterations
        np.testing.assert_allclose(sols["compiled"].desired.z, sols["vm"].desired.z, atol=1e-11)
        steps = {be: pl.step(q, qdot, sols[be].u, sc.h) for be, (_, pl) in loops.items()}
        np.testing.assert_allclose(steps["compiled"][0], steps["vm"][0], atol=1e-13)
        q, qdot = steps["compiled"]


@needs_cc
def test_a_cache_hit_does_not_recompile(tmp_path, monkeypatch):
    monkeypatch.setenv("SERVOCTC_CACHE_DIR", str(tmp_path))
    model = build_model()
    first = _library.library_for(ServoConstraintCTC(model, 1.0, 1.0, 0.01).model)
    assert first.info.compiled and first.path.parent.parent == tmp_path
    mtime = first.path.stat().st_mtime_ns
    # a new controller on a model with other masses and gains: same geometry, same library
    other = build_model(AcroboterParameters(m_su=12.0))
    again = _library.library_for(ServoConstraintCTC(other, 5.0, 2.0, 0.02).model)
    assert not again.info.compiled and again.path == first.path
    assert again.path.stat().st_mtime_ns == mtime
    assert len(list(tmp_path.glob("servoctc-*"))) == 1
    # another geometry is another library
    longer = build_model(AcroboterParameters(L34=0.5))
    third = _library.library_for(ServoConstraintCTC(longer, 1.0, 1.0, 0.01).model)
    assert third.info.compiled and third.path != first.path


def test_without_a_compiler_the_vm_is_used_with_one_warning(monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setattr(registry, "_warned", set())
    sc = paper_scenario(t_final=0.2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ctrl, plant = sc.controller(), sc.plant()
        res = sc.run()
    assert ctrl.backend.name == "vm" and plant.backend.name == "vm"
    assert res.success and res.info["controller"]["backend"] == "vm"
    hits = [w for w in caught if issubclass(w.category, servoctc.backends.compiled.CompilerWarning)]
    assert len(hits) == 1 and "no C compiler found" in str(hits[0].message)


def test_backend_is_validated():
    with pytest.raises(ConfigError, match=r"backend.*'gpu'.*compiled.*vm"):
        ServoConstraintCTC(build_model(), 1.0, 1.0, 0.01, backend="gpu")


@needs_cc
def test_plant_with_other_parameters_in_the_compiled_loop():
    """A 20 % heavier swinging unit in the plant: the C loop (one library, inertia as
    input) gives the VM's trajectory."""
    sc = paper_scenario(t_final=2.5)
    heavy = build_model(AcroboterParameters(m_su=1.2 * 9.3))
    out = {}
    for be in ("compiled", "vm"):
        ctrl = ServoConstraintCTC(sc.model, sc.KP, sc.KD, sc.h, backend=be)
        plant = BaumgartePlant(heavy, sc.baumgarte, backend=be)
        out[be] = simulate(sc.model, ctrl, plant, sc.reference, t_final=2.5, q0=sc.q0, qd0=sc.qd0)
    assert np.max(np.abs(out["compiled"].q - out["vm"].q)) < 1e-10
    # and the heavier plant really was simulated: it differs from the nominal run
    nominal = sc.run()
    assert np.max(np.abs(out["compiled"].q - nominal.q)) > 1e-4


@needs_cc
def test_progress_callback_in_chunks():
    seen = []
    res = paper_scenario(t_final=1.0).run(callback=lambda i, n: seen.append((i, n)))
    assert res.success and seen[-1] == (100, 100)
    assert all(b[0] > a[0] for a, b in itertools.pairwise(seen)) and len(seen) > 10


@needs_cc
def test_batch_equals_single_runs_and_keeps_going_after_a_failure():
    base = paper_scenario(t_final=3.0)
    cases = [
        base,
        paper_scenario(t_final=3.0, params=AcroboterParameters(m_su=11.0)),
        base.replace(KP=base.KP * 1.5, q0=base.q0, name="stiffer"),
        # the literal inertia reading diverges (same geometry, other M)
        paper_scenario(t_final=3.0, params=AcroboterParameters(inertia_about="first_point")),
        paper_scenario(t_final=3.0, params=AcroboterParameters(m_cu=25.0)),
    ]
    batch = simulate_batch(cases)
    assert [r.status for r in batch] == ["success", "success", "success", "failed", "success"]
    for sc, res in zip(cases, batch, strict=True):
        if res.success:
            single = sc.run()
            np.testing.assert_array_equal(res.q, single.q)
            np.testing.assert_array_equal(res.u, single.u)
            assert res.counters == single.counters
            assert res.info["scenario"] == single.info["scenario"]
            assert res.info["controller"]["gains"] == single.info["controller"]["gains"]
    # round-off seeds the divergence, so the CPU decides when: 0.4-0.5 s on one Intel Xeon,
    # 1.13 s on one AMD EPYC
    assert re.search(r"at t = [01]\.\d+ s", batch[3].message)
    assert 30 < len(batch[3]) < 150 and batch[3].info["batch"] == {"index": 3, "size": 5}


def test_batch_rejects_another_geometry_by_case():
    base = paper_scenario(t_final=1.0)
    other = paper_scenario(t_final=1.0, params=AcroboterParameters(L34=0.5))
    with pytest.raises(ConfigError, match=r"case 1 .*differs from case 0 in its geometry"):
        simulate_batch([base, other])
    with pytest.raises(ConfigError, match=r"case 1 .*h=0.02"):
        simulate_batch([base, paper_scenario(t_final=1.0, h=0.02)])


@needs_cc
def test_standalone_c_reproduces_the_python_input(tmp_path):
    """`servoctc codegen` writes C99 that builds without Python or CasADi and repeats a
    recorded step: u agrees with Python's to 1e-10."""
    out = tmp_path / "cg"
    p = subprocess.run(
        [sys.executable, "-m", "servoctc", "codegen", "--out", str(out), "--t-record", "3.0"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    gen = sorted(f.name for f in out.glob("servoctc_gen_*.c"))
    assert gen == ["servoctc_gen_sv_ctrl_F.c", "servoctc_gen_sv_ctrl_FJ.c"]
    sources = ["test_controller.c", *gen, "servoctc_ctrl.c", "servoctc_params.c"]
    text = "".join((out / f).read_text() for f in sources)
    assert "Python.h" not in text and "casadi/" not in text
    cc = shutil.which("cc") or shutil.which("gcc")
    b = subprocess.run(
        [cc, "-O2", "-std=c99", "-Wall", "-Werror", "-o", "test_controller", *sources, "-lm"],
        cwd=out,
        capture_output=True,
        text=True,
    )
    assert b.returncode == 0, b.stderr
    r = subprocess.run(["./test_controller"], cwd=out, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout
    m = re.search(
        r"status 0 iterations (\d+) .*max\|u - u_python\| (\S+) \(python: (\d+)\)", r.stdout
    )
    assert m and float(m.group(2)) <= 1e-10 and m.group(1) == m.group(3) == "2"


def test_compiler_errors_keep_the_sources(tmp_path, monkeypatch):
    monkeypatch.setenv("SERVOCTC_CACHE_DIR", str(tmp_path))
    cc = _toolchain.find_compiler()
    if cc is None:
        pytest.skip("no C compiler on this machine")
    with pytest.raises(_toolchain.CompilerError, match="failed"):
        _toolchain.build_library({"bad.c": "this is not C"}, cc, ("bad.c",))
    (kept,) = tmp_path.glob(".build-*")
    assert (kept / "bad.c").is_file() and (kept / "build.log").read_text()


@needs_cc
@pytest.mark.parametrize("mode", ["record", "raise"])
def test_input_limits_are_the_same_on_both_backends(mode):
    """The compiled loop checks limits on the input history; it must stop (or record)
    exactly where the step-by-step loop does."""
    from servoctc.simulation.limits import InputLimitError, InputLimits

    limits = InputLimits(min_tension=0.0, on_violation=mode)
    sc = paper_scenario(t_final=4.5)
    out = {}
    for be in ("compiled", "vm"):
        if mode == "raise":
            with pytest.raises(InputLimitError) as info:
                sc.replace(backend=be).run(limits=limits)
            out[be] = (str(info.value), info.value.result)
        else:
            res = sc.replace(backend=be).run(limits=limits)
            out[be] = (res.info["input_limits"], res)
    (a, ra), (b, rb) = out["compiled"], out["vm"]
    assert len(ra) == len(rb) and ra.counters == rb.counters
    if mode == "raise":
        assert a == b and "t = 4 s" in a and "cable would have to push" in a
    else:  # the same rows and intervals; the values agree to round-off
        va, vb = a["violations"], b["violations"]
        assert va.keys() == vb.keys() == {"F_1", "F_2", "F_3"}
        for nm in va:
            assert va[nm]["rows"] == vb[nm]["rows"] and va[nm]["intervals"] == vb[nm]["intervals"]
            np.testing.assert_allclose(va[nm]["values"], vb[nm]["values"], rtol=1e-9)


@needs_cc
def test_batch_applies_each_cases_input_limits():
    from servoctc.simulation.limits import InputLimits

    base = paper_scenario(t_final=4.5)
    strict = base.replace(limits=InputLimits(on_violation="raise"))
    lenient = base.replace(limits=InputLimits())
    out = simulate_batch([base, strict, lenient])
    assert [r.status for r in out] == ["success", "failed", "success"]
    assert out[1].info["error"]["type"] == "InputLimitError" and len(out[1]) == 401
    assert "input_limits" not in out[0].info
    assert set(out[2].info["input_limits"]["violations"]) == {"F_1", "F_2", "F_3"}


@needs_cc
@pytest.mark.slow
def test_bench_json_compares_the_same_problem():
    """`servoctc bench --json` prints one JSON object in the agreed layout, and every
    method solved the same closed loop (same trajectory) -- not a timing test."""
    import json

    from servoctc.benchmark import BOUNDED_METHODS, METHODS, run_benchmark

    res = run_benchmark(repeats=1, t_final=0.3)
    json.dumps(res)
    assert set(METHODS) == {
        "paper_fd",
        "fsolve",
        "casadi_rootfinder",
        "vm",
        "compiled_api",
        "compiled_batch",
    }
    # no bound is active on paper_bounded before t = 4 s: no bounded_active row
    assert set(res["methods"]) == set(METHODS) | set(BOUNDED_METHODS) - {"bounded_active"}
    assert res["bounded_scenario"] == "paper_bounded"
    for name, m in res["methods"].items():
        assert m["step_us"] > 0 and m["max_dq_m"] < 1e-9, name
    assert res["methods"]["paper_fd"]["speedup_vs_paper_fd"] == 1.0
    assert res["floor_us"] > 0 and res["machine"]["cores"] >= 1
    assert res["compile"]["first_compile_compiled"] and not res["compile"]["cache_hit_compiled"]


@needs_cc
@pytest.mark.slow
def test_bench_bounded_rows_time_the_steps_with_bounds_active():
    """The bounded rows of `servoctc bench` on paper_bounded to t = 4.1 s: the steps with a
    cable at its 5 N bound (rows 400-406, from result.info.bounded) are the ones timed
    as bounded_active, and every bounded method solved the same closed loop."""
    from servoctc.benchmark.run import _bounded_rows, _compiled_api
    from servoctc.scenario.files import builtin_scenario

    sc = paper_scenario(t_final=4.1)
    times, iters, dq, name, active = _bounded_rows("acroboter_planar", sc, 1, _compiled_api(sc)[0])
    info = builtin_scenario("paper_bounded", t_final=4.1).run().info.bounded["active"]
    rows = set()
    for sides in info.values():
        for r in sides.values():
            for a, b in r["intervals"]:
                rows |= set(range(round(a / sc.h), round(b / sc.h)))  # [t_first, t_last + h]
    assert name == "paper_bounded" and active == len(rows) == len(times["bounded_active"]) > 3
    assert len(times["bounded_compiled_api"]) == len(times["bounded_vm"]) == 411
    assert all(v < 1e-9 for v in dq.values()), dq
    # the QP adds the bound: the active steps take more iterations than the mean step
    assert np.mean(iters["bounded_active"]) > np.mean(iters["bounded_compiled_api"])
