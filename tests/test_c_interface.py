"""The C interface of the compiled runtime (servoctc.backends.compiled._interface): the C
structs the C compiler lays out from the generated header against the ctypes structs, and
the parameter values by name against the model and the solvers, as the bindings pass them
and as the standalone writer writes them."""

from __future__ import annotations

import ctypes
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from servoctc import ConfigError
from servoctc.backends.compiled._bind import ctrl_params, plant_params
from servoctc.backends.compiled._interface import (
    C_METHODS,
    CTRL_PARAMS,
    HEADER,
    PLANT_PARAMS,
    STEP_INFO,
    c_header,
    ctrl_param_values,
    plant_param_values,
)
from servoctc.backends.compiled._library import (
    RUNTIME_FILES,
    CtrlParams,
    PlantParams,
    StepInfo,
    runtime_source,
)
from servoctc.backends.compiled._toolchain import find_compiler
from servoctc.backends.compiled.standalone import write_standalone
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.scenario.files import load_scenario
from servoctc.solvers import Bounded, Newton

ROOT = Path(__file__).resolve().parents[1]
STRUCTS = [(CTRL_PARAMS, CtrlParams), (PLANT_PARAMS, PlantParams), (STEP_INFO, StepInfo)]


# -- the layout: the C compiler's against ctypes' ----------------------------------------------
def _c_layout(tmp_path: Path) -> dict[str, int]:
    """sizeof of each struct, offsetof of each field and the SV_METHOD_* codes, as a C
    program compiled against the generated header prints them."""
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler ($CC, cc, gcc or clang) on this machine")
    lines = []
    for struct, _ in STRUCTS:
        t = struct.c_name
        lines.append(f'  printf("sizeof {t} %zu\\n", sizeof({t}));')
        for f in struct.fields:
            lines.append(f'  printf("offsetof {t}.{f.name} %zu\\n", offsetof({t}, {f.name}));')
    for m in C_METHODS:
        lines.append(f'  printf("define {m.define} %d\\n", {m.define});')
    program = "\n".join(
        [
            "#include <stddef.h>",
            "#include <stdio.h>",
            f'#include "{HEADER}"',
            "int main(void) {",
            *lines,
            "  return 0;",
            "}",
            "",
        ]
    )
    (tmp_path / HEADER).write_text(c_header())
    (tmp_path / "layout.c").write_text(program)
    exe = tmp_path / "layout"
    build = subprocess.run(
        [cc, "-std=c99", "-Wall", "-Werror", "-o", str(exe), str(tmp_path / "layout.c")],
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {key: int(value) for key, value in re.findall(r"^(\S+ \S+) (\d+)$", out, re.M)}


def test_the_ctypes_structs_have_the_c_compilers_layout(tmp_path):
    layout = _c_layout(tmp_path)
    for struct, cls in STRUCTS:
        t = struct.c_name
        assert [name for name, _ in cls._fields_] == list(struct.names)
        assert layout[f"sizeof {t}"] == ctypes.sizeof(cls), t
        for f in struct.fields:
            assert layout[f"offsetof {t}.{f.name}"] == getattr(cls, f.name).offset, (t, f.name)
    # the codes the runtime dispatches on are the solvers' c_method
    assert layout["define SV_METHOD_NEWTON"] == Newton.c_method == 0
    assert layout["define SV_METHOD_BOUNDED"] == Bounded.c_method == 1
    assert len(layout) == 3 + sum(len(s.fields) for s, _ in STRUCTS) + len(C_METHODS)


def test_the_runtime_has_no_copy_of_the_structs():
    assert HEADER in RUNTIME_FILES and runtime_source(HEADER) == c_header()
    rt = runtime_source("servoctc_rt.h")
    assert f'#include "{HEADER}"' in rt
    assert "typedef struct" not in rt and "sv_ctrl_params;" not in rt
    ctrl = runtime_source("servoctc_ctrl.c")
    assert "P->method == SV_METHOD_BOUNDED" in ctrl
    assert not re.search(r"method\s*==\s*\d", ctrl)
    # every field the C runtime reads is in the table
    read = set(re.findall(r"P->(\w+)", ctrl))
    assert read <= set(CTRL_PARAMS.names), read - set(CTRL_PARAMS.names)
    plant_read = set(re.findall(r"P->(\w+)", runtime_source("servoctc_sim.c")))
    assert plant_read <= set(PLANT_PARAMS.names), plant_read - set(PLANT_PARAMS.names)


# -- the values by name ------------------------------------------------------------------------
def _controller(which: str):
    if which == "newton":
        case = paper_scenario(t_final=0.1).replace(solver=Newton())
    elif which == "newton-fd":
        case = paper_scenario(t_final=0.1).replace(solver=Newton(jacobian="finite-difference"))
    elif which == "bounded":
        case = load_scenario(ROOT / "scenarios" / "paper_bounded.toml")
    else:
        case = load_scenario(ROOT / "scenarios" / "spatial_6fans.toml")
    return case.replace(backend="vm").controller()


CASES = ["newton", "newton-fd", "bounded", "redundant"]


@pytest.fixture(scope="module", params=CASES)
def controller(request):
    return _controller(request.param)


def _column_major(a) -> np.ndarray:
    return np.asarray(a, dtype=float).T.ravel()


def test_every_field_gets_its_value(controller):
    spec, md, solver = controller.spec, controller.model, controller.solver
    values = ctrl_param_values(spec)
    assert list(values) == list(CTRL_PARAMS.names)  # every field, in memory order
    np.testing.assert_array_equal(values["Minv"], _column_major(md.M_inv))
    np.testing.assert_array_equal(values["Qg"], np.asarray(md.Q_g, dtype=float))
    np.testing.assert_array_equal(values["KP"], _column_major(controller.KP))
    np.testing.assert_array_equal(values["KD"], _column_major(controller.KD))
    assert values["h"] == controller.h == 0.01
    assert values["method"] == type(solver).c_method
    assert values["tol"] == solver.tol and values["max_iter"] == solver.max_iter
    bounded_only = [f for f in CTRL_PARAMS.fields if f.only is not None]
    assert (bounded_only[0].name, bounded_only[-1].name) == ("nsoft", "wscale")
    if values["method"] == Newton.c_method:
        assert values["exact"] == (solver.jacobian == "exact")
        assert values["fd_step"] == solver.fd_step == 1e-7
        for f in bounded_only:  # NULL and 0: what the runtime had for Newton
            assert values[f.name] is None if f.dtype is not None else values[f.name] == 0
        return
    n_in = md.l
    soft = sorted(md.output_names.index(o) for o in solver.soft_outputs)
    assert values["nsoft"] == len(soft) and list(values["soft"]) == soft
    assert values["soft"].dtype == np.intc and values["free"].dtype == np.intc
    lower = [dict(solver.lower).get(name, -np.inf) for name in md.input_names]
    upper = [dict(solver.upper).get(name, np.inf) for name in md.input_names]
    np.testing.assert_array_equal(values["lo"], lower)
    np.testing.assert_array_equal(values["hi"], upper)
    np.testing.assert_array_equal(values["W2"], np.ones(n_in))
    np.testing.assert_array_equal(values["uref"], np.zeros(n_in))
    assert values["eps"] == solver.epsilon and values["step_tol"] == solver.step_tol
    assert values["nfree"] == md.l - md.l_g == values["free"].size
    if values["nfree"]:  # the redundant robot: 12 fans for 9 servo-constraints
        assert values["nfree"] == 3
        assert values["wscale"] == 1.0 / np.sqrt(solver.epsilon) == 1e8
    else:
        assert values["wscale"] == 1.0


def test_a_table_and_its_filler_must_agree():
    """A filler that leaves a field out, gives another solver's field or an unknown one is
    an error (never a struct with a field silently 0)."""
    values = ctrl_param_values(_controller("newton").spec)
    newton = {f.name: values[f.name] for f in CTRL_PARAMS.fields if f.only is None}
    again = CTRL_PARAMS.complete(newton, Newton.c_method)
    assert list(again) == list(values)
    for name, value in again.items():
        np.testing.assert_array_equal(value, values[name], err_msg=name)
    without = {k: v for k, v in newton.items() if k != "Minv"}
    with pytest.raises(ValueError, match=r"missing \['Minv'\] and unknown \[\]"):
        CTRL_PARAMS.complete(without, Newton.c_method)
    with pytest.raises(ValueError, match="'wscale' is read only by the solver of method 1"):
        CTRL_PARAMS.complete({**newton, "wscale": 1.0}, Newton.c_method)
    with pytest.raises(ValueError, match=r"missing \['nsoft'"):  # the bounded solver's fields
        CTRL_PARAMS.complete(newton, Bounded.c_method)
    with pytest.raises(ValueError, match=r"unknown \['gain'\]"):
        PLANT_PARAMS.complete({**plant_param_values(_plant_spec()), "gain": 1.0})


def _plant_spec():
    from servoctc.backends.base import PlantSpec
    from servoctc.solvers import RK4

    case = paper_scenario(t_final=0.1)
    return PlantSpec(case.model, 10.0, 20.0, RK4(substeps=2))


def test_a_solver_without_c_is_refused():
    class Other:  # a step solver written outside servoctc (no c_method)
        def solve(self, problem, z0):  # pragma: no cover - never called
            raise AssertionError

        def to_dict(self):
            return {"type": "Other"}

    spec = _controller("newton").spec
    other = type(spec)(spec.model, spec.KP, spec.KD, spec.h, Other())
    with pytest.raises(ConfigError, match="step solver Other has no C implementation"):
        ctrl_param_values(other)


def _read(address: int, field, size: int) -> np.ndarray:
    """``size`` entries at ``address``, of the C type ``field`` points to."""
    c_type = ctypes.c_double if field.dtype is np.float64 else ctypes.c_int
    ptr = ctypes.cast(address, ctypes.POINTER(c_type))
    return np.array([ptr[k] for k in range(size)])


def test_the_bound_struct_holds_the_values(controller):
    """The ctypes struct the bindings pass holds every value by name (read back through
    its pointers)."""
    values = ctrl_param_values(controller.spec)
    keep: list = []
    struct = ctrl_params(controller.spec, keep)
    for f in CTRL_PARAMS.fields:
        got, want = getattr(struct, f.name), values[f.name]
        if f.dtype is None:
            assert got == want, f.name
        elif want is None:
            assert got is None, f.name  # NULL
        else:
            np.testing.assert_array_equal(_read(got, f, want.size), want, err_msg=f.name)
    assert all(isinstance(a, np.ndarray) for a in keep)
    pvalues = plant_param_values(_plant_spec())
    pstruct = plant_params(_plant_spec(), [])
    assert (pstruct.alpha, pstruct.beta, pstruct.substeps) == (10.0, 20.0, 2)
    assert pvalues["substeps"] == 2


_ASSIGN = re.compile(r"^  P->(\w+) = ([^;]+);", re.M)
_ARRAY = re.compile(r"^static const (double|int) sv_(\w+)\[(\d+)\] = \{([^}]*)\};", re.M)


@pytest.mark.parametrize("which", ["newton", "redundant"])
def test_the_standalone_params_set_every_field_by_name(tmp_path, which):
    """servoctc_params.c sets each field of sv_ctrl_params once, by name, to the value the
    bindings pass (its numbers read back to the same doubles)."""
    ctrl = _controller(which)
    values = ctrl_param_values(ctrl.spec)
    paths = write_standalone(ctrl, tmp_path)
    assert paths[HEADER].read_text() == c_header()
    text = paths["servoctc_params.c"].read_text()
    assigned = _ASSIGN.findall(text)
    assert [name for name, _ in assigned] == list(CTRL_PARAMS.names)
    arrays = {name: (kind, int(size), body) for kind, name, size, body in _ARRAY.findall(text)}
    method = next(m for m in C_METHODS if m.code == values["method"])
    for name, rhs in assigned:
        want = values[name]
        if isinstance(want, np.ndarray):
            assert rhs == f"sv_{name}"
            kind, size, body = arrays.pop(name)
            got = [float(x.replace("INFINITY", "inf")) for x in body.split(",")]
            assert kind == ("double" if want.dtype == float else "int")
            assert size == max(1, want.size)
            np.testing.assert_array_equal(got[: want.size], want, err_msg=name)
        elif name == "method":
            assert rhs == method.define
        elif want is None:
            assert rhs == "0"
        else:
            assert float(rhs) == want, name
    assert not arrays  # no array that no field points to
