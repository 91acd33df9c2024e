"""The step-solver registry, the solvers' capabilities and the scenario files built from it.

Callers ask a solver's capabilities (class attributes) and never its class; the scenario
schema and the scenario files come from :data:`servoctc.solvers.STEP_SOLVERS`, so that a
new step solver selectable from files is its module and its registry entry (checked end
to end in a fresh interpreter below).
"""

from __future__ import annotations

import re
import subprocess
import sys
import typing
from pathlib import Path

import numpy as np
import pytest

from servoctc import Bounded, ConfigError, Newton
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.scenario.files import ScenarioFileError, load_scenario
from servoctc.scenario.spec import ScenarioSpec
from servoctc.solvers import STEP_SOLVERS, StepLayout, StepSolver, step_solver
from servoctc.solvers.base import missing_members
from servoctc.solvers.registry import solver_tables

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "servoctc"


def test_the_registry_finds_the_solvers_by_their_names():
    assert STEP_SOLVERS == {"newton": Newton, "bounded": Bounded}
    assert all(cls.name == key for key, cls in STEP_SOLVERS.items())
    assert step_solver("bounded") is Bounded
    with pytest.raises(
        ConfigError, match=r"solver='qp' is invalid; expected one of 'newton', 'bounded'"
    ):
        step_solver("qp")


@pytest.mark.parametrize("solver", [Newton(), Bounded()])
def test_servoctcs_solvers_declare_the_whole_protocol(solver):
    assert missing_members(solver) == []
    for member in typing.get_type_hints(StepSolver, include_extras=False):
        assert member in type(solver).__dict__, member  # declared, not inherited


def test_capabilities_of_newton_and_bounded():
    def caps(c):
        return (c.label, c.options_table, c.needs_square_step, c.supports_redundant,
                c.supports_bounds, c.reports_active_set, c.c_method)  # fmt: skip

    assert caps(Newton) == ("Newton-Raphson", "newton", True, False, False, False, 0)
    assert caps(Bounded) == ("the bounded step solver", "bounded", False, True, True, True, 1)
    lay = StepLayout(7, 5, 1, ("x_CU", "h_CC", "x_SU", "z_SU", "dz_SU"), tuple("abcde"))
    nw = Newton()
    assert nw.for_controller(0.01, lay) is nw and nw.report_spec() is None
    bd = Bounded(lower={"a": 5.0}).for_controller(0.02, lay)
    assert bd.h == 0.02 and bd.report_spec()["lower"] == {"a": 5.0}
    with pytest.raises(ConfigError, match=r"lower names input 'F_1'; the model's inputs are"):
        Bounded(lower={"F_1": 5.0}).for_controller(0.01, lay)


def test_only_a_solver_with_capabilities_of_its_own_is_asked_for_them():
    """No module outside a solver's own asks for a solver class (the compiled backend's
    generator and bindings read its c_method and fields: they are checked by name)."""
    pat = re.compile(r"isinstance\([^)]*\b(Newton|Bounded)\b")
    hits = [
        f"{p.relative_to(SRC)}:{i}"
        for p in SRC.rglob("*.py")
        if p.parent.name != "solvers" and "compiled" not in p.parts
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if pat.search(line)
    ]
    assert hits == []


def test_the_scenario_schema_is_the_registrys():
    fields = list(ScenarioSpec.model_fields)
    tables = list(solver_tables())
    assert tables == ["newton", "servo_constraints", "bounded"]
    # the keys in the order of the files written before the registry (and of the messages)
    assert fields[fields.index("phases") + 1 :][:4] == ["newton", "solver", *tables[1:]]
    assert typing.get_args(ScenarioSpec.model_fields["solver"].annotation) == tuple(STEP_SOLVERS)


def test_a_scenarios_record_names_newtons_options_by_its_table():
    sc = paper_scenario()
    d = sc.to_dict()
    assert d["newton"] == Newton().to_dict() and "solver" not in d
    b = sc.replace(solver=Bounded(tol=1e-9, max_iter=30))
    d = b.to_dict()
    assert d["newton"] == {**Newton().to_dict(), "tol": 1e-9, "max_iter": 30}
    assert (
        d["solver"]["method"] == "bounded"
        and list(d).index("solver") == list(d).index("newton") + 1
    )
    with pytest.raises(TypeError, match="newton"):
        sc.replace(newton=Newton())  # one field: solver


def test_file_built_bounded_solver_names_each_key():
    """The messages of the scenario files, unchanged by the registry: recorded from the
    code before it (commit 1d33f06, scenario/files.py _bounded), except that Newton's
    messages name the class Newton (its alias of the earlier name is gone)."""
    path = src = ROOT / "scenarios" / "paper_bounded.toml"
    with pytest.raises(ScenarioFileError) as exc:
        load_scenario(
            src,
            [
                "bounded.u_ref={nope = 1.0}",
                "bounded.redundant=['F_1', 'x']",
                "servo_constraints.q=hard",
            ],
        )
    assert exc.value.errors == [
        f"{src}: servo_constraints.q: unknown servo-constraint; the model's outputs are "
        "['x_CU', 'h_CC', 'x_SU', 'z_SU', 'dz_SU']",
        f"{src}: bounded.u_ref.nope: unknown input; the model's inputs are "
        "['F_L', 'F_1', 'F_2', 'F_3', 'F_T']",
        f"{src}: bounded.redundant.x: unknown input; the model's inputs are "
        "['F_L', 'F_1', 'F_2', 'F_3', 'F_T']",
    ]
    with pytest.raises(ScenarioFileError) as exc:
        load_scenario(path, ["solver=newton"])
    assert exc.value.errors == [
        f"{path}: servo_constraints: priorities need the bounded step solver; add solver = "
        '"bounded"'
    ]
    with pytest.raises(ScenarioFileError) as exc:
        load_scenario(path, ["newton.tol=0.01"])  # [newton] is Newton's: its checks hold
    assert exc.value.errors == [
        f"{path}: Newton: tol=0.01 is invalid; expected a number > 0 and <= 0.001 (a looser "
        "tolerance makes convergence meaningless)"
    ]
    with pytest.raises(ScenarioFileError) as exc:  # the count: at the file (issue 25)
        load_scenario(path, ["bounded.redundant=['F_1']"])
    assert exc.value.errors == [
        f"{path}: bounded.redundant = ['F_1'] is invalid; expected 0 input name(s): the model "
        "has 5 inputs for 5 servo-constraints, so there is no redundant direction to "
        "parametrise"
    ]
    scen = load_scenario(path).replace(solver=Bounded(redundant=("F_1",)))
    with pytest.raises(ConfigError) as exc:  # in code: checked by the controller
        scen.controller()
    assert str(exc.value) == (
        "Bounded: the model has 5 inputs for 5 servo-constraints, so redundant must name 0 "
        "input(s) (got ['F_1']): the inputs that parametrise the redundant directions, e.g. "
        "one fan of each opposed pair"
    )


def test_a_redundant_input_set_is_refused_by_a_square_step_solver():
    six = load_scenario(ROOT / "scenarios" / "spatial_6fans.toml")
    with pytest.raises(ConfigError) as exc:
        six.replace(solver=Newton()).controller()
    assert str(exc.value) == (
        "ServoConstraintCTC: model 'acroboter_spatial_6fans' has 12 inputs for 9 "
        "servo-constraints (a redundant input set); the step is not square, so Newton cannot "
        "solve it; use solver='bounded' (servoctc.solvers.Bounded, which settles the "
        "redundant inputs)"
    )
    assert six.controller().solver.redundant  # the controller's hint: one fan per pair


NEW_SOLVER = """
import dataclasses, json
import numpy as np
from servoctc._core.schema import Positive, StrictSpec
from servoctc.solvers import FileTable, Newton, StepReport, StepSolver, Status
import servoctc.solvers.registry as registry


class DampedSpec(StrictSpec):
    damping: Positive = 0.5


@dataclasses.dataclass(frozen=True)
class Damped(StepSolver):
    name, label, options_table = "damped", "damped Newton", "damped"
    file_tables = {"damped": FileTable(DampedSpec, DampedSpec)}
    damping: float = 0.5
    tol: float = 1e-10

    def solve(self, problem, z0):
        z, res0 = np.asarray(z0, dtype=float), None
        for it in range(400):
            F, J = problem.residual_and_jacobian(z)
            res = float(np.max(np.abs(F)))
            res0 = res if res0 is None else res0
            if res <= self.tol:
                return StepReport(z, Status.OK, it, res, res0, it + 1, it + 1)
            z = z - self.damping * np.linalg.solve(J, F)
        return StepReport(z, Status.MAX_ITER, it, res, res0, it + 1, it + 1)

    def to_dict(self):
        return {"method": "damped", "damping": self.damping, "tol": self.tol}

    @classmethod
    def from_tables(cls, tables, context):
        return cls(damping=tables["damped"].damping, tol=tables["newton"].tol)


registry.STEP_SOLVERS["damped"] = Damped  # the one line outside the solver's module

from servoctc.scenario.files import ScenarioFileError, load_scenario

sc = load_scenario(None, ["solver=damped", "damped.damping=0.75", "t_final=0.2"])
ref = load_scenario(None, ["t_final=0.2"]).run()
res = sc.run()
try:
    load_scenario(None, ["solver=damped", "damped.damping=-1"])
except ScenarioFileError as exc:
    err = exc.errors
print(json.dumps({
    "solver": res.info["scenario"]["solver"], "backend": res.info["controller"]["backend"],
    "dq": float(np.max(np.abs(res.q - ref.q))), "iters": int(res.newton_iters.sum()),
    "ref_iters": int(ref.newton_iters.sum()), "err": err,
}))
"""


def test_a_new_solver_is_its_module_and_a_registry_entry(tmp_path):
    """A solver with a table of its own, registered before the scenario layer is imported:
    scenario files select it, validate its table and run it (on the VM: no c_method)."""
    import json

    out = subprocess.run(
        [sys.executable, "-c", NEW_SOLVER], capture_output=True, text=True, cwd=tmp_path
    )
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["solver"] == {"method": "damped", "damping": 0.75, "tol": 1e-10}
    assert got["backend"] == "vm"
    assert got["dq"] < 1e-8  # the same roots as Newton's, to the tolerance
    assert got["iters"] > 3 * got["ref_iters"]  # damped: linear convergence
    assert got["err"] == [
        "paper scenario: damped.damping = -1 is invalid; expected a number greater than 0"
    ]


def test_the_analysis_root_needs_no_newton_options():
    """The closed-loop map's root is Newton's to the controller solver's tol (a solver
    without max_iter works: it took ctrl.newton.max_iter before)."""
    from servoctc import ServoConstraintCTC
    from servoctc.analysis import ClosedLoopMap

    class Plain(StepSolver):  # tol only
        tol = 1e-11

        def solve(self, problem, z0): ...

        def to_dict(self):
            return {}

    sc = paper_scenario()
    plain = ServoConstraintCTC(sc.model, sc.KP, sc.KD, sc.h, solver=Plain(), backend="vm")
    ref = ServoConstraintCTC(sc.model, sc.KP, sc.KD, sc.h, solver=Newton(tol=1e-11))
    a, b = ClosedLoopMap(plain, sc.plant()), ClosedLoopMap(ref, sc.plant())
    x = np.concatenate([sc.q0, np.zeros(7), sc.qd0, np.zeros(7)])
    z0 = np.concatenate([sc.qd0, np.zeros(7), np.zeros(5), np.zeros(1)])
    p = sc.reference(0.01)
    assert a.root_solver == Newton(tol=1e-11) == b.root_solver
    assert np.array_equal(a.root(x, z0, p), b.root(x, z0, p))
