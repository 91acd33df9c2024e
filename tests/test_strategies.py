"""The seams of the layered design: step solvers, integrators, plants and backends as
objects behind small protocols, and the one table of status codes."""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import servoctc
from servoctc import (
    RK4,
    Baumgarte,
    BaumgartePlant,
    ConfigError,
    ConvergenceError,
    Heun,
    Newton,
    ServoConstraintCTC,
    SimulationError,
    simulate,
)
from servoctc._core.status import Status, c_header
from servoctc.backends import CompiledBackend, VMBackend, resolve_backend
from servoctc.backends.compiled import compiler_available, library_for
from servoctc.backends.compiled._library import runtime_source
from servoctc.cases.acroboter_planar import AcroboterParameters, build_model, paper_scenario
from servoctc.equations import kkt_parametric, of_geometry, of_model, servo_step
from servoctc.solvers import StepReport, StepSolver

from .helpers import pendulum_model
from .test_plant import G, integrate, pendulum, theta_reference

needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler")


# -- status codes --------------------------------------------------------------------------
def test_the_c_status_codes_are_generated_from_the_enum():
    header = c_header()
    defines = dict(re.findall(r"#define (SV_[A-Z_]+)\s+(\d+)", header))
    assert defines == {f"SV_{s.name}": str(int(s)) for s in Status}
    assert runtime_source("servoctc_status.h") == header
    # the runtime has no copy of its own: it includes the generated header
    rt = runtime_source("servoctc_rt.h")
    assert '#include "servoctc_status.h"' in rt
    assert not re.search(r"#define SV_(OK|MAX_ITER|SINGULAR|NONFINITE|BAD_INPUT)\b", rt)
    assert [s for s in Status if s.is_plant] == [Status.PLANT_NONFINITE, Status.PLANT_SINGULAR]
    for s in Status:  # every member carries its text
        assert s.message and s.verb and (s.hint or s is Status.OK)


# -- step solvers --------------------------------------------------------------------------
@dataclass(frozen=True)
class DampedNewton(StepSolver):
    """A step solver written outside servoctc: Newton with a fixed damping factor (it
    converges linearly), to show that a StepSolver with solve(), to_dict() and
    evaluations() plugs in (the capabilities are the protocol's defaults)."""

    name = "damped-newton"
    label = "damped Newton"

    damping: float = 0.5
    tol: float = 1e-10
    max_iter: int = 200

    def solve(self, problem, z0):
        z = np.asarray(z0, dtype=float)
        res0 = None
        for it in range(self.max_iter + 1):
            F, J = problem.residual_and_jacobian(z)
            res = float(np.max(np.abs(F)))
            res0 = res if res0 is None else res0
            if res <= self.tol:
                return StepReport(z, Status.OK, it, res, res0, it + 1, it + 1)
            z = z - self.damping * np.linalg.solve(J, F)
        return StepReport(z, Status.MAX_ITER, self.max_iter, res, res0, it + 1, it + 1)

    def to_dict(self):
        return {"method": "damped-newton", "damping": self.damping, "tol": self.tol}

    def evaluations(self, iterations, nz):
        return iterations + 1, iterations + 1


def test_a_custom_step_solver_plugs_in_and_finds_newtons_root():
    sc = paper_scenario(t_final=0.3)
    ref = sc.run()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ctrl = ServoConstraintCTC(sc.model, sc.KP, sc.KD, sc.h, solver=DampedNewton())
    # no C implementation of this solver: the compiled default falls back, and says why
    assert ctrl.backend.name == "vm"
    assert any("DampedNewton has no C implementation" in str(w.message) for w in caught) or (
        not compiler_available()
    )
    res = simulate(sc.model, ctrl, sc.plant(), sc.reference, t_final=0.3, q0=sc.q0, qd0=sc.qd0)
    assert res.success
    # the same root (both to 1e-10 in F): the trajectories agree to round-off of the tolerance
    assert np.max(np.abs(res.q - ref.q)) < 1e-8
    # damping 0.5 converges linearly: many more iterations than Newton's 1-3
    assert res.newton_iters[1:].mean() > 3 * ref.newton_iters[1:].mean()
    assert res.info["controller"]["newton"]["method"] == "damped-newton"


def test_the_step_solver_is_one_option_and_must_be_a_step_solver():
    md = pendulum_model()
    c = ServoConstraintCTC(md, 1.0, 1.0, 0.01, solver=Newton(tol=1e-9))
    assert c.solver.tol == 1e-9 and not hasattr(c, "newton")
    with pytest.raises(TypeError, match="unexpected keyword argument 'newton'"):
        ServoConstraintCTC(md, 1.0, 1.0, 0.01, newton=Newton())  # the earlier name is gone
    with pytest.raises(ConfigError, match=r"solver='newton' is invalid; expected a step solver"):
        ServoConstraintCTC(md, 1.0, 1.0, 0.01, solver="newton")

    class Bare:  # solve() and to_dict() only: the capabilities are missing, and named
        def solve(self, problem, z0): ...

        def to_dict(self):
            return {}

    with pytest.raises(ConfigError, match=r"it lacks name, label, needs_square_step, .*record"):
        ServoConstraintCTC(md, 1.0, 1.0, 0.01, solver=Bare())


def test_newton_counts_like_the_compiled_runtime():
    nw = Newton(jacobian="finite-difference")
    assert nw.evaluations(3, 10) == (3, 3 + 1 + 3 * 10)
    assert Newton().evaluations(np.array([0, 2]), 10)[0].tolist() == [1, 3]


# -- integrators ---------------------------------------------------------------------------
@pytest.mark.parametrize(("integrator", "order"), [(RK4(), 4), (Heun(), 2)])
def test_integrators_converge_with_their_order(integrator, order):
    L, th0, t_end = 0.8, 1.2, 0.7  # (at 1.0 s Heun's leading position error nearly cancels)
    plant = BaumgartePlant(pendulum(L), Baumgarte(0.0, 0.0), integrator=integrator, backend="vm")
    th_ref, _ = theta_reference(th0, 0.0, t_end, lambda th: -G / L * np.sin(th))
    p_ref = L * np.array([np.sin(th_ref), -np.cos(th_ref)])
    hs = np.array([0.014, 0.007, 0.0035, 0.00175])
    errs = []
    for h in hs:
        q, _ = integrate(plant, L * np.array([np.sin(th0), -np.cos(th0)]), np.zeros(2), h, t_end)
        errs.append(np.linalg.norm(q - p_ref))
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert order - 0.15 < slope < order + 0.15, (slope, errs)
    assert integrator.order == order


def test_substeps_are_rk4s_and_integrator_is_the_general_form():
    md = pendulum()
    a = BaumgartePlant(md, substeps=3, backend="vm")
    b = BaumgartePlant(md, integrator=RK4(substeps=3), backend="vm")
    assert a.integrator == b.integrator and a.substeps == 3
    # same symbolic step: the cache hands out one function
    assert a.step_function is b.step_function
    q0, v0 = np.array([0.8, 0.0]), np.zeros(2)
    np.testing.assert_array_equal(a.step(q0, v0, [], 0.01)[0], b.step(q0, v0, [], 0.01)[0])
    with pytest.raises(ConfigError, match="give integrator= or substeps="):
        BaumgartePlant(md, integrator=RK4(), substeps=2)
    with pytest.raises(ConfigError, match="integrator='rk4' is invalid"):
        BaumgartePlant(md, integrator="rk4")
    with pytest.raises(ConfigError, match=r"Heun: substeps=0 is invalid"):
        Heun(0)
    assert a.describe()["integrator"] == "RK4"
    assert BaumgartePlant(md, integrator=Heun(), backend="vm").describe()["integrator"] == "Heun"


# -- plants --------------------------------------------------------------------------------
class ExternalPlant:
    """A plant servoctc did not write: only ``model`` and ``step`` (it happens to delegate
    to a VM Baumgarte plant, so its trajectory is known)."""

    def __init__(self, model):
        self.model = model
        self._inner = BaumgartePlant(model, backend="vm")
        self.calls = 0

    def step(self, q, qdot, u, h):
        self.calls += 1
        return self._inner.step(q, qdot, u, h)


def test_simulate_accepts_any_plant_and_steps_it_from_python():
    sc = paper_scenario(t_final=0.5)
    ref = sc.run()  # compiled controller and plant: one C call
    plant = ExternalPlant(sc.model)
    res = simulate(
        sc.model, sc.controller(), plant, sc.reference, t_final=0.5, q0=sc.q0, qd0=sc.qd0
    )
    assert plant.calls == 50 and res.counters["plant_steps"] == 50
    assert res.info["plant"] == {"type": "ExternalPlant"}
    np.testing.assert_allclose(res.q, ref.q, rtol=0, atol=1e-12)
    with pytest.raises(ConfigError, match=r"plant str is not a plant; expected an object with"):
        simulate(sc.model, sc.controller(), "mujoco", sc.reference, t_final=0.5, q0=sc.q0)


class FailingPlant(ExternalPlant):
    def step(self, q, qdot, u, h):
        if self.calls >= 3:
            raise SimulationError("the external engine lost its state", t=float("nan"))
        return super().step(q, qdot, u, h)


def test_an_external_plants_failure_is_reported_with_the_time():
    sc = paper_scenario(t_final=0.5)
    with pytest.raises(SimulationError, match=r"at t = 0\.04 s: the external engine lost") as e:
        simulate(
            sc.model,
            sc.controller(),
            FailingPlant(sc.model),
            sc.reference,
            t_final=0.5,
            q0=sc.q0,
            qd0=sc.qd0,
        )
    assert e.value.result.status == "failed" and len(e.value.result) == 4


# -- backends ------------------------------------------------------------------------------
def test_backends_resolve_in_one_place():
    md = pendulum_model()
    vm = VMBackend()
    c = ServoConstraintCTC(md, 1.0, 1.0, 0.01, backend=vm)
    assert c.backend is vm and c.describe()["backend"] == "vm"
    assert resolve_backend("vm", "x") is resolve_backend("vm", "y")  # one instance per name
    with pytest.raises(ConfigError, match=r"backend=42 is invalid; expected 'compiled', 'vm'"):
        ServoConstraintCTC(md, 1.0, 1.0, 0.01, backend=42)
    with pytest.raises(ConfigError, match="cannot run this: the step solver DampedNewton"):
        ServoConstraintCTC(md, 1.0, 1.0, 0.01, solver=DampedNewton(), backend=CompiledBackend())


def test_an_unconverged_step_is_never_a_result():
    # at rest one update meets 1e-14; the first step of the move needs two
    sc = paper_scenario(t_final=3.0, solver=Newton(max_iter=1, tol=1e-14))
    times = set()
    for backend in ("vm", "compiled"):
        with pytest.raises(
            ConvergenceError, match=r"did not converge at t = 2\.\d+ s after 1 "
        ) as e:
            sc.replace(backend=backend).run()
        res = e.value.result
        assert res.status == "failed" and not res.success
        assert np.all(res.newton_residual <= 1e-14)  # every row that is there converged
        times.add(e.value.t)
    assert len(times) == 1


# -- derived data --------------------------------------------------------------------------
def test_derived_functions_are_owned_by_the_equations_layer():
    md = build_model()
    heavy = md.with_inertia([b for b in build_model(AcroboterParameters(m_su=12.0)).bodies])
    assert heavy.geometry is md.geometry and of_geometry(heavy) is of_geometry(md)
    assert of_model(heavy) is not of_model(md)
    assert kkt_parametric(heavy) is kkt_parametric(md)  # the geometry's
    assert servo_step(heavy) is not servo_step(md)  # embeds M^-1: the model's own
    assert "_servoctc_derived" not in vars(md)
    ServoConstraintCTC(md, 1.0, 1.0, 0.01)
    assert "_servoctc_derived" not in vars(md)


@needs_cc
def test_models_of_one_geometry_share_one_library():
    md = build_model()
    heavy = md.with_inertia([b for b in build_model(AcroboterParameters(m_su=12.0)).bodies])
    assert library_for(md) is library_for(heavy)
    assert servoctc.ServoConstraintCTC(heavy, 1.0, 1.0, 0.01).backend.name == "compiled"


def test_a_step_that_met_its_residual_but_did_not_settle_is_not_called_unconverged():
    # the bounded solver also stops on its step size: MAX_ITER with the residual within tol
    from servoctc.control.diagnostics import step_failure

    md = pendulum_model()
    q = np.array([0.0, -1.0])
    err = step_failure(Status.MAX_ITER, md, 1e-10, 2.52, 20, 8.66e-15, 1e-3, q)
    assert "residual 8.66e-15 is within tol 1e-10, but the iterate still moved" in str(err)
    assert "increase max_iter or relax the solver's step_tol" in str(err)
    assert "> tol" not in str(err)
    plain = step_failure(Status.MAX_ITER, md, 1e-10, 2.52, 20, 3e-6, 1e-3, q)
    assert "residual 3e-06 > tol 1e-10" in str(plain)
    assert "increase max_iter, relax tol or reduce the step h" in str(plain)


def test_a_failed_bounded_step_names_the_bounded_solver(tmp_path):
    # the message names the step solver that failed, not the paper's Newton-Raphson
    from servoctc.scenario.files import load_scenario

    sc = load_scenario(
        Path(__file__).parent.parent / "scenarios" / "paper_bounded.toml",
        overrides=["newton.max_iter=1", "t_final=2.1"],
    )
    with pytest.raises(ConvergenceError) as info:
        sc.run()
    msg = str(info.value)
    assert msg.startswith("the bounded step solver did not converge at t = 2.01 s after 1 ")
    assert "Newton-Raphson" not in msg
