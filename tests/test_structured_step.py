"""The structured Newton step (``Newton(linear_solver="sparse")``, the default "auto" on
large models): the same residual as the dense step of eq. (8), its sparse Jacobian equal
to the dense one entry by entry, its generated Newton direction solving the dense system,
and whole runs equal to the dense step's (VM and compiled, the paper model and the
lumped-mass cable); the paper scenario keeps the dense step."""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import servoctc
from servoctc import ConfigError, Status
from servoctc.backends.base import ControllerSpec, step_structure
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.equations import (
    gain_structure,
    parametric_servo_step,
    parametric_structured_servo_step,
    servo_step,
    structured_servo_step,
    unknowns,
)
from servoctc.model.file import model_file_from_dict
from servoctc.model.library.acroboter_planar import (
    build_lumped_cable_model,
    lumped_cable_definition,
)
from servoctc.solvers import SPARSE_MIN_UNKNOWNS, Newton, StepReport

needs_cc = pytest.mark.skipif(
    not servoctc.backends.compiled.compiler_available(), reason="no C compiler on this machine"
)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


def test_linear_solver_is_validated_and_resolved():
    with pytest.raises(ConfigError, match=r"linear_solver='lu' is invalid; expected 'auto'"):
        Newton(linear_solver="lu")
    assert Newton().linear_solver == "auto"
    assert not Newton().structured(SPARSE_MIN_UNKNOWNS - 1)
    assert Newton().structured(SPARSE_MIN_UNKNOWNS)
    assert Newton(linear_solver="sparse").structured(20)
    assert not Newton(linear_solver="dense").structured(10_000)
    # the finite-difference Jacobian is always solved densely
    assert not Newton(linear_solver="sparse", jacobian="finite-difference").structured(100)
    assert Newton(linear_solver="sparse").to_dict()["linear_solver"] == "sparse"


def test_gain_structure():
    assert gain_structure(np.diag([1.0, 0.0, 2.0]), np.zeros((3, 3))) == "diagonal"
    K = np.eye(3)
    K[0, 2] = 1e-9
    assert gain_structure(np.eye(3), K) == "full"


def test_the_paper_scenarios_keep_the_dense_step():
    """The paper's planar (20 unknowns) and spatial (49) models stay below the threshold:
    their results are those of the dense step, bit for bit."""
    from servoctc.cases.acroboter_spatial import build_model as spatial

    sc = paper_scenario()
    spec = ControllerSpec(sc.model, np.eye(7), np.eye(7), sc.h, sc.solver)
    assert sc.solver.linear_solver == "auto" and step_structure(spec) is None
    assert unknowns(spatial()) < SPARSE_MIN_UNKNOWNS


def _point(md, rng):
    """A step's unknowns and arguments near the model's reference pose."""
    n, l, m = md.n, md.l, md.m
    data = lumped_cable_definition(max(1, (n - 7) // 2 + 1))
    pose = np.asarray(model_file_from_dict(data, None).reference_pose, dtype=float)
    z = np.concatenate(
        [
            pose + 1e-3 * rng.standard_normal(n),
            0.1 * rng.standard_normal(n),
            100 + 10 * rng.standard_normal(l),
            rng.standard_normal(m),
        ]
    )
    args = [pose, np.zeros(n), pose + 1e-3, 0.01 * np.ones(n), rng.standard_normal(l)]
    return z, args


@pytest.mark.parametrize("segments", [1, 4])
@pytest.mark.parametrize("gains", ["diagonal", "full"])
def test_structured_functions_equal_the_dense(segments, gains, rng):
    md = build_lumped_cable_model(segments)
    n = md.n
    z, args = _point(md, rng)
    KP = np.diag(rng.uniform(100, 900, n)) if gains == "diagonal" else rng.uniform(0, 50, (n, n))
    KD = np.diag(rng.uniform(10, 90, n)) if gains == "diagonal" else rng.uniform(0, 5, (n, n))
    assert gain_structure(KP, KD) == gains
    vals = [z, *args, KP, KD, 0.01]
    dense, st = servo_step(md), structured_servo_step(md, gains)
    F, J = (np.asarray(a) for a in dense.FJ_dense(*vals))
    Fs, Js = st.FJ(*vals)
    Fs, Js = np.asarray(Fs), Js
    scale = np.max(np.abs(F))
    assert np.max(np.abs(Fs - F)) <= 1e-14 * scale
    assert np.max(np.abs(np.asarray(ca.densify(Js)) - J)) <= 1e-14 * np.max(np.abs(J))
    if gains == "diagonal":  # the full gains' 2 n^2 entries are gone
        assert Js.nnz() < 6 * unknowns(md)
    _, dz = st.Fdz(*vals)
    dz = np.asarray(dz).ravel()
    # the sparse QR's direction solves the dense system, and is the LU's
    assert np.linalg.norm(J @ dz - F.ravel()) <= 1e-12 * np.linalg.norm(F)
    ref = np.linalg.solve(J, F.ravel())
    assert np.max(np.abs(dz - ref)) <= 1e-9 * np.max(np.abs(ref))
    # the parametric family (M^-1, Q_g as inputs) is the same function
    ps = parametric_structured_servo_step(md, gains)
    pv = [*vals, np.asarray(md.M_inv), np.asarray(md.Q_g)]
    assert np.max(np.abs(np.asarray(ps.Fdz(*pv)[1]).ravel() - dz)) <= 1e-12 * np.max(np.abs(dz))


def test_diagonal_gains_make_the_jacobian_linear_in_the_model():
    """The blow-up of the dense step is the full gains' 2 n^2 entries (M^-1 is sparse in
    natural coordinates): with diagonal gains J has 4-5 nonzeros per unknown at any N."""
    for segments in (4, 16):
        md = build_lumped_cable_model(segments)
        nz = unknowns(md)
        assert np.count_nonzero(md.M_inv_pattern) <= 3 * md.n
        full = parametric_servo_step(md).FJ
        dense_nnz = np.count_nonzero(np.asarray(full.sparsity_out(1)))  # densified: nz^2
        assert dense_nnz == nz * nz
        nnz = parametric_structured_servo_step(md, "diagonal").FJ.sparsity_out(1).nnz()
        assert nnz < 5 * nz
        assert parametric_structured_servo_step(md, "full").FJ.sparsity_out(1).nnz() > 2 * md.n**2


class _SingularProblem:
    """A one-unknown problem whose direction is not finite (a zero pivot)."""

    def residual(self, z):
        return np.array([1.0])

    def residual_and_direction(self, z):
        return np.array([1.0]), np.array([np.inf])


def test_a_zero_pivot_of_the_sparse_direction_is_singular():
    rep = Newton(linear_solver="sparse").solve(_SingularProblem(), np.zeros(1))
    assert isinstance(rep, StepReport) and rep.status is Status.SINGULAR
    assert rep.iterations == 0 and rep.residual == 1.0
    assert (rep.jacobian_evaluations, rep.residual_evaluations) == (1, 1)


def _runs(sc, backends=("vm",)):
    return {
        (be, ls): sc.replace(backend=be, solver=Newton(linear_solver=ls)).run()
        for be in backends
        for ls in ("dense", "sparse")
    }


def _agree(runs, tol):
    ref = runs[next(iter(runs))]
    for (be, ls), res in runs.items():
        assert res.success
        assert np.max(np.abs(res.q - ref.q)) <= tol
        assert np.array_equal(res.newton_iters, ref.newton_iters)
        # the structured step evaluates the direction only where not converged
        it, steps = res.counters["newton_iterations"], res.counters["controller_steps"]
        assert it == int(res.newton_iters.sum()) and steps == len(res.newton_iters)
        njac = it if ls == "sparse" else it + steps
        assert res.counters["jacobian_evaluations"] == njac, (be, ls)
        assert res.counters["residual_evaluations"] == it + steps, (be, ls)


def test_sparse_and_dense_runs_agree_on_the_paper_task_vm():
    runs = _runs(paper_scenario(t_final=2.5))
    assert runs["vm", "sparse"].newton_iters.sum() > 100  # Newton did work
    _agree(runs, 1e-12)


@needs_cc
@pytest.mark.slow
def test_sparse_and_dense_runs_agree_on_the_paper_task_compiled():
    _agree(_runs(paper_scenario(t_final=3.0), ("vm", "compiled")), 1e-10)


@needs_cc
@pytest.mark.slow
def test_sparse_and_dense_runs_agree_on_the_lumped_cable():
    """N = 4 (35 unknowns), the paper's move from 2 s to 3 s: VM and C, dense and sparse."""
    from bench_scaling import scenario

    sc, _ = scenario(4, 100)
    runs = _runs(sc, ("vm", "compiled"))
    assert runs["compiled", "sparse"].info["controller"]["backend"] == "compiled"
    _agree(runs, 1e-10)


@needs_cc
def test_the_structured_library_scatters_the_dense_jacobian():
    """sv_ctrl_FJ of a structured library (what the bounded solver calls) is the dense
    J of eq. (8) of the dense library's function, scattered from sv_ctrl_FJs."""
    from servoctc.backends.compiled import library_for

    md = build_lumped_cable_model(2)
    lib = library_for(md, structure="diagonal")
    rng = np.random.default_rng(3)
    z, args = _point(md, rng)
    n, nz = md.n, unknowns(md)
    KP, KD = np.diag(rng.uniform(100, 900, n)), np.diag(rng.uniform(10, 90, n))
    vals = [z, *args, KP, KD, np.array([0.01]), np.asarray(md.M_inv), np.asarray(md.Q_g)]
    bufs = [np.ascontiguousarray(np.asarray(v, dtype=float).T).ravel() for v in vals]
    P = ctypes.POINTER(ctypes.c_double)
    arg = (P * 64)(*[b.ctypes.data_as(P) for b in bufs])
    F, J = np.zeros(nz), np.zeros(nz * nz)
    res = (P * 64)(F.ctypes.data_as(P), J.ctypes.data_as(P))
    iw = (ctypes.c_longlong * 100_000)()
    w = (ctypes.c_double * 100_000)()
    fj = lib._lib.sv_ctrl_FJ
    fj.restype = ctypes.c_int
    assert fj(arg, res, iw, w, 0) == 0
    F_ref, J_ref = (np.asarray(a) for a in parametric_servo_step(md).FJ(*vals))
    assert np.max(np.abs(F - F_ref.ravel())) <= 1e-12 * np.max(np.abs(F_ref))
    Jc = J.reshape(nz, nz).T  # column-major
    assert np.max(np.abs(Jc - J_ref)) <= 1e-12 * np.max(np.abs(J_ref))


@needs_cc
@pytest.mark.slow
def test_the_lumped_cable_tends_to_the_massless_one_linearly_in_its_mass():
    """The paper's task on the lumped cable (N = 2) before the move ends (t < 4 s, where
    the task asks the cable to push): the paper's coordinates leave the massless model's
    trajectory by an amount proportional to the cable's mass (measured: 0.03 m per
    kg/m; benchmarks/bench_cable_mass.py)."""
    from bench_scaling import scenario

    def run(segments, mass):
        sc, _ = scenario(segments, 195, "auto", mass)
        res = sc.run()
        assert res.success and res.t[-1] == pytest.approx(3.95)
        return res.q[:, :7]

    paper = run(1, 0.1)
    d = {mu: np.max(np.abs(run(2, mu) - paper)) for mu in (0.01, 0.1)}
    assert 1e-4 < d[0.01] < 5e-4
    assert 8 < d[0.1] / d[0.01] < 13
