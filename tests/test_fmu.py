"""The controller and the plant as FMI 2.0 co-simulation FMUs (issue 23), run in FMPy.

Every check compares the FMUs with servoctc's own run of the same scenario (the compiled
backend, ``result.csv``), which is an independent path: the run drives the runtime's
``sv_simulate`` from Python through ctypes, the FMUs are driven through the FMI API by
FMPy, with ``p(t)`` generated into the FMU's C from the reference's CasADi expressions.
The FMUs are built once per module (fixtures), each a few seconds of compiling.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy import calloc, extract, free, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.validation import validate_fmu  # noqa: E402

from servoctc import ConfigError, ConvergenceError, ModelError, Reference  # noqa: E402
from servoctc.cli import main  # noqa: E402
from servoctc.control.controller import DesiredState  # noqa: E402
from servoctc.fmu import export_fmu, model_identifier  # noqa: E402
from servoctc.scenario.files import load_scenario  # noqa: E402
from servoctc.solvers import Newton  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
DISCARD, ERROR = 2, 3


class Slave:
    """An FMU instance in FMPy, with its log and its variables by name."""

    def __init__(self, path: Path, name: str = "instance", unzipped: str | None = None):
        self.md = read_model_description(str(path))
        self.dir = unzipped or extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []

        def logger(env, instance, status, category, message):
            self.log.append((status, category.decode(), message.decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb = cb  # the callbacks must outlive the instance
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(callbacks=cb)
        self.start()

    def start(self, **params: float) -> None:
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for k, v in params.items():
            self.fmu.setReal([self.vr[k]], [v])
        self.fmu.exitInitializationMode()

    def refs(self, prefix: str, names) -> list[int]:
        return [self.vr[f"{prefix}_{n}"] for n in names]

    def get(self, prefix: str, names) -> np.ndarray:
        return np.array(self.fmu.getReal(self.refs(prefix, names)))

    def set(self, prefix: str, names, values) -> None:
        self.fmu.setReal(self.refs(prefix, names), [float(x) for x in values])

    def ints(self, *names: str) -> list[int]:
        return self.fmu.getInteger([self.vr[n] for n in names])


class Case:
    """A scenario, its ``servoctc run`` result.csv, and its two FMUs."""

    def __init__(self, name: str, tmp: Path, plant: bool = True):
        self.file = SCENARIOS / f"{name}.toml"
        self.sc = load_scenario(self.file)
        out = tmp / f"run_{name}"
        assert main(["run", str(self.file), "--out", str(out), "--quiet"]) in (0, 1)
        self.csv = pd.read_csv(out / "result.csv")
        md = self.sc.model
        self.coords, self.inputs = md.coordinates, md.input_names
        self.q = self.csv[[f"q_{c}" for c in self.coords]].to_numpy()
        self.qdot = self.csv[[f"qdot_{c}" for c in self.coords]].to_numpy()
        self.u = self.csv[[f"u_{k}" for k in self.inputs]].to_numpy()
        self.iters = self.csv["newton_iters"].to_numpy()
        self.controller = export_fmu(self.sc, tmp / f"{name}.fmu")
        self.plant = export_fmu(self.sc, tmp / f"{name}_plant.fmu", plant=True) if plant else None


@pytest.fixture(scope="module")
def tmp(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fmu")


@pytest.fixture(scope="module")
def paper(tmp) -> Case:
    return Case("paper", tmp)


@pytest.fixture(scope="module")
def spatial(tmp) -> Case:
    return Case("spatial", tmp)


@pytest.fixture(scope="module")
def paper_bounded(tmp) -> Case:
    return Case("paper_bounded", tmp, plant=False)


@pytest.fixture(scope="module")
def spatial_6fans(tmp) -> Case:
    return Case("spatial_6fans", tmp, plant=False)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| over max |b| (the inputs' scale, N)."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _open_loop(case: Case, slave: Slave, rows: int | None = None):
    """The controller FMU driven by the run's measured states, row by row."""
    h, n = case.sc.h, len(case.csv) if rows is None else rows
    U, iters = np.empty((n, len(case.inputs))), np.empty(n, dtype=int)
    for i in range(n):
        slave.set("q", case.coords, case.q[i])
        slave.set("qdot", case.coords, case.qdot[i])
        slave.fmu.doStep(i * h, h)
        U[i] = slave.get("u", case.inputs)
        iters[i], status = slave.ints("newton_iters", "status")
        assert status == 0
    return U, iters


def _closed_loop(case: Case, ctrl: Slave, plant: Slave):
    """A master in Gauss-Seidel order: at t_i read the plant, step the controller, apply
    its output to the plant's step from t_i (the run's N + 1 rows, the last without a
    plant step)."""
    h, N = case.sc.h, len(case.csv) - 1
    Q, U = np.empty_like(case.q), np.empty_like(case.u)
    for i in range(N + 1):
        q, qdot = plant.get("q", case.coords), plant.get("qdot", case.coords)
        Q[i] = q
        ctrl.set("q", case.coords, q)
        ctrl.set("qdot", case.coords, qdot)
        ctrl.fmu.doStep(i * h, h)
        U[i] = ctrl.get("u", case.inputs)
        if i < N:
            plant.set("u", case.inputs, U[i])
            plant.fmu.doStep(i * h, h)
    return Q, U


@pytest.mark.slow
def test_fmus_validate(paper, spatial, paper_bounded):
    for path in (
        paper.controller,
        paper.plant,
        spatial.controller,
        spatial.plant,
        paper_bounded.controller,
    ):
        assert validate_fmu(str(path)) == [], path
    names = set(zipfile.ZipFile(paper.controller).namelist())
    assert "binaries/linux64/paper.so" in names
    assert {"sources/buildDescription.xml", "sources/servoctc_fmi2.c"} <= names
    # the FMI headers are the standard's, taken from fmpy at build time: not in the FMU
    assert not [n for n in names if Path(n).name.startswith("fmi2")]
    md = read_model_description(str(paper.controller))
    assert md.coSimulation.modelIdentifier == "paper"
    assert not md.coSimulation.canHandleVariableCommunicationStepSize
    by = {v.name: v for v in md.modelVariables}
    assert by["h"].start == "0.01" and by["h"].variability == "fixed"
    assert by["KP_z2"].causality == "parameter" and float(by["KP_z2"].start) == paper.sc.KP[2, 2]
    assert by["status"].type == "Integer" and by["newton_iters"].causality == "output"
    assert [v.name for v in md.modelVariables if v.causality == "input"] == [
        *(f"q_{c}" for c in paper.coords),
        *(f"qdot_{c}" for c in paper.coords),
    ]
    plant = {v.name: v for v in read_model_description(str(paper.plant)).modelVariables}
    assert {"phi_1", "u_F_L", "q_x1", "qdot_z4", "alpha", "beta"} <= set(plant)
    # the spatial gains are full matrices: compiled in, no diagonal parameters
    spatial_names = {v.name for v in read_model_description(str(spatial.controller)).modelVariables}
    assert "h" in spatial_names and not [n for n in spatial_names if n.startswith("KP_")]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "paper_bounded", "spatial_6fans"])
def test_controller_fmu_gives_the_runs_inputs(name, request):
    """Newton, the bounded solver, a redundant input set: the FMU fed the run's measured
    states gives the run's u and its Newton iterations."""
    case = request.getfixturevalue(name)
    slave = Slave(case.controller)
    start = slave.get("u", case.inputs)  # before the first step: u_0 of the desired start
    z0 = case.sc.controller().initial_state(case.sc.qd0, case.sc.yd0)
    np.testing.assert_array_equal(start, z0.u)
    U, iters = _open_loop(case, slave)
    assert _rel(U, case.u) <= 1e-9
    np.testing.assert_array_equal(iters, case.iters)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "spatial"])
def test_closed_loop_of_two_fmus_reproduces_the_run(name, request):
    case = request.getfixturevalue(name)
    Q, U = _closed_loop(case, Slave(case.controller, "ctrl"), Slave(case.plant, "plant"))
    assert np.max(np.abs(Q - case.q)) <= 1e-9
    assert _rel(U, case.u) <= 1e-9
    assert len(Q) == round(case.sc.t_final / case.sc.h) + 1


@pytest.mark.slow
def test_plant_fmu_reports_its_constraint(paper):
    plant = Slave(paper.plant)
    md = paper.sc.model
    np.testing.assert_allclose(plant.get("phi", [1]), md.phi(paper.sc.q0), atol=0)
    plant.set("u", paper.inputs, paper.u[0])
    plant.fmu.doStep(0.0, 0.004)  # any step size: RK4 with the scenario's substeps
    q = plant.get("q", paper.coords)
    np.testing.assert_allclose(plant.get("phi", [1]), md.phi(q), rtol=1e-14, atol=1e-15)
    assert plant.fmu.getRealStatus(2) == pytest.approx(0.004)  # fmi2LastSuccessfulTime


@pytest.fixture(scope="module")
def failing(tmp):
    """The paper scenario with a tolerance no Newton step meets in one update."""
    sc = load_scenario(SCENARIOS / "paper.toml").replace(
        solver=Newton(max_iter=1, tol=1e-300), t_final=0.1
    )
    with pytest.raises(ConvergenceError) as err:
        sc.run()
    return sc, str(err.value), export_fmu(sc, tmp / "failing.fmu")


@pytest.mark.slow
def test_failed_step_discards_with_the_message_and_keeps_the_state(failing):
    sc, message, path = failing
    md = sc.model
    slave = Slave(path)
    u0 = slave.get("u", md.input_names)
    state = slave.fmu.getFMUstate()
    for _ in range(2):  # the master may retry: the same step fails the same way
        slave.set("q", md.coordinates, sc.q0)
        with pytest.raises(FMICallException) as exc:
            slave.fmu.doStep(0.0, sc.h)
        assert exc.value.status == DISCARD
        assert slave.log[-1] == (DISCARD, "logStatusDiscard", message)
        assert slave.ints("newton_iters", "status") == [1, 1]  # Status.MAX_ITER
        np.testing.assert_array_equal(slave.get("u", md.input_names), u0)
    assert message.startswith("Newton-Raphson did not converge at t = 0.01 s after 1 iterations")
    # the state is that of before the step: back at it, the same step again
    slave.fmu.setFMUstate(state)
    assert slave.ints("newton_iters", "status") == [0, 0]
    with pytest.raises(FMICallException):
        slave.fmu.doStep(0.0, sc.h)
    assert slave.log[-1][2] == message


@pytest.mark.slow
def test_non_finite_measurement_is_discarded_with_the_controllers_message(paper):
    sc, md = paper.sc, paper.sc.model
    ctrl = sc.replace(backend="vm").controller()
    desired = ctrl.initial_state(sc.qd0, sc.yd0)
    q = sc.q0.copy()
    q[[0, 3]] = np.nan
    with pytest.raises(ModelError) as err:
        ctrl.step(desired, q, sc.qdot0, sc.reference(sc.h))
    slave = Slave(paper.controller)
    slave.set("q", md.coordinates, q)
    with pytest.raises(FMICallException) as exc:
        slave.fmu.doStep(0.0, sc.h)
    assert exc.value.status == DISCARD
    assert slave.log[-1][2] == str(err.value)
    assert "['x1', 'x3']" in str(err.value)
    assert slave.ints("status") == [7]  # Status.BAD_INPUT


@pytest.mark.slow
def test_step_size_and_time_are_checked(paper):
    slave = Slave(paper.controller)
    with pytest.raises(FMICallException) as exc:
        slave.fmu.doStep(0.0, 0.02)
    assert exc.value.status == ERROR
    assert "step size 0.02" in slave.log[-1][2] and "h = 0.01" in slave.log[-1][2]
    with pytest.raises(FMICallException):
        slave.fmu.doStep(0.05, 0.01)  # not the FMU's time
    assert "but the FMU is at t = 0 s" in slave.log[-1][2]
    with pytest.raises(FMICallException):
        slave.fmu.setReal([slave.vr["KP_x1"]], [1.0])  # fixed: only before initialisation
    with pytest.raises(FMICallException):
        slave.fmu.setReal([slave.vr["u_F_L"]], [1.0])  # an output
    slave.fmu.setReal([slave.vr["h"]], [0.01])  # its own value may be set
    with pytest.raises(FMICallException):
        slave.fmu.setReal([slave.vr["h"]], [0.02])
    assert "compiled into this FMU" in slave.log[-1][2]


@pytest.mark.slow
def test_reset_terminate_second_instance_and_state(paper):
    first = Slave(paper.controller, "first")
    second = Slave(paper.controller, "second", unzipped=first.dir)
    U1, _ = _open_loop(paper, first, 30)
    U2, _ = _open_loop(paper, second, 10)  # independent of the first
    np.testing.assert_array_equal(U1[:10], U2)
    assert _rel(U1, paper.u[:30]) <= 1e-9
    first.fmu.terminate()
    with pytest.raises(FMICallException):
        first.fmu.doStep(30 * paper.sc.h, paper.sc.h)
    first.fmu.reset()
    first.start()
    np.testing.assert_array_equal(_open_loop(paper, first, 30)[0], U1)
    # an FMU state taken at row 10 and set again repeats rows 10..19
    state = second.fmu.getFMUstate()
    U_a = [_step(paper, second, i) for i in range(10, 20)]
    second.fmu.setFMUstate(state)
    U_b = [_step(paper, second, i) for i in range(10, 20)]
    np.testing.assert_array_equal(U_a, U_b)
    blob = second.fmu.serializeFMUstate(state)
    second.fmu.setFMUstate(second.fmu.deSerializeFMUstate(blob))
    np.testing.assert_array_equal([_step(paper, second, i) for i in range(10, 20)], U_a)
    first.fmu.freeInstance()


def _step(case: Case, slave: Slave, i: int) -> np.ndarray:
    slave.set("q", case.coords, case.q[i])
    slave.set("qdot", case.coords, case.qdot[i])
    slave.fmu.doStep(i * case.sc.h, case.sc.h)
    return slave.get("u", case.inputs)


@pytest.mark.slow
def test_gain_parameters_are_those_of_the_controller(paper):
    """KP_<coord>, KD_<coord> set in initialisation mode give the Python controller with
    those gains (one step from the run's states; the VM backend as the reference)."""
    sc = paper.sc
    KP, KD = sc.KP.copy(), sc.KD.copy()
    KP[2, 2], KD[4, 4] = 2.5 * KP[2, 2], 0.5 * KD[4, 4]
    ctrl = sc.replace(KP=KP, KD=KD, backend="vm").controller()
    desired = ctrl.initial_state(sc.qd0, sc.yd0)
    slave = Slave(paper.controller)
    slave.fmu.reset()
    slave.start(KP_z2=KP[2, 2], KD_z3=KD[4, 4])
    for i in range(5):
        sol = ctrl.step(desired, paper.q[i], paper.qdot[i], sc.reference((i + 1) * sc.h))
        desired = DesiredState(sol.desired.qd, sol.desired.yd, sol.desired.u, sol.desired.lam)
        u = _step(paper, slave, i)
        assert _rel(u, sol.u) <= 1e-9
    assert _rel(u, paper.u[4]) > 1e-4  # other gains: another input


@pytest.mark.slow
def test_sources_rebuild_into_the_same_fmu(paper, tmp):
    """``sources/`` and its build description are enough to build the binary again, with
    plain default flags and the FMI headers of the builder's tool (here fmpy's)."""
    import xml.etree.ElementTree as ET

    from servoctc.backends.compiled import find_compiler

    unzipped = Path(extract(str(paper.controller)))
    bd = ET.parse(unzipped / "sources" / "buildDescription.xml").getroot()
    (config,) = bd.findall("BuildConfiguration")
    files = [f.get("name") for f in config.iter("SourceFile")]
    md = read_model_description(str(paper.controller))
    assert files == md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    library = unzipped / "binaries" / "linux64" / "paper.so"
    library.unlink()
    headers = Path(fmpy.__file__).parent / "c-code"
    build = subprocess.run(
        [find_compiler(), "-shared", "-fPIC", f"-I{headers}", *files, "-o", str(library), "-lm"],
        cwd=unzipped / "sources",
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stderr
    U, iters = _open_loop(paper, Slave(paper.controller, unzipped=str(unzipped)), 50)
    assert _rel(U, paper.u[:50]) <= 1e-9
    np.testing.assert_array_equal(iters, paper.iters[:50])


class _PythonReference(Reference):
    """A reference whose p(t) is Python code: what its CasADi expressions do not say."""

    def __call__(self, t):
        return super().__call__(t) + 0.01 * np.sin(np.asarray(t, dtype=float))[..., None]


def test_refusals(tmp, capsys):
    sc = load_scenario(SCENARIOS / "paper.toml")
    other = tmp / "mine.fmu"
    other.write_bytes(b"not an FMU")
    assert main(["export", "fmu", "--out", str(other)]) == 2
    assert "is not an FMU written by servoctc" in capsys.readouterr().err
    assert other.read_bytes() == b"not an FMU"  # left alone
    assert main(["export", "fmu", "--out", str(tmp / "paper.zip")]) == 2
    assert "does not end in .fmu" in capsys.readouterr().err
    code = main(["export", "fmu", "--plant", "--set", "plant.kind=mujoco", "--out", str(other)])
    assert code == 2
    assert "is not an FMU written by servoctc" in capsys.readouterr().err  # checked first
    code = main(
        ["export", "fmu", "--plant", "--set", "plant.kind=mujoco", "--out", str(tmp / "m.fmu")]
    )
    err = capsys.readouterr().err
    assert code == 2 and "runs the mujoco plant" in err and len(err.strip().splitlines()) == 1
    callback = sc.replace(reference=_PythonReference(sc.reference.profiles))
    with pytest.raises(ConfigError, match="computed by Python code"):
        export_fmu(callback, tmp / "callback.fmu")
    assert not (tmp / "callback.fmu").exists() and not (tmp / "m.fmu").exists()
    assert model_identifier("2 link-arm") == "_2_link_arm"


def test_missing_fmpy_says_what_to_install(monkeypatch, tmp, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "fmpy", None)
    assert main(["export", "fmu", "--out", str(tmp / "none.fmu")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("pip install 'servoctc[fmu]'") and len(err.splitlines()) == 1


@pytest.mark.slow
def test_an_fmu_servoctc_wrote_is_replaced(paper, tmp):
    copy = tmp / "again.fmu"
    shutil.copy(paper.controller, copy)
    before = zipfile.ZipFile(copy).read("modelDescription.xml")
    assert main(["export", "fmu", str(SCENARIOS / "paper.toml"), "--out", str(copy)]) == 0
    # the same scenario gives the same FMU description (its GUID from its content)
    assert zipfile.ZipFile(copy).read("modelDescription.xml") == before


# -- FMI 3.0 ---------------------------------------------------------------------------


class Slave3:
    """An FMI 3.0 instance in FMPy, with its log."""

    def __init__(self, path: Path):
        from fmpy.fmi3 import FMU3Slave

        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []

        def log(env, status, category, message):
            self.log.append((status, category.decode(), message.decode()))

        self.fmu = FMU3Slave(
            guid=self.md.guid,
            unzipDirectory=extract(str(path)),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
        )
        self.fmu.instantiate(logMessage=log)
        self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()

    def get(self, prefix: str, names) -> np.ndarray:
        return np.array(self.fmu.getFloat64([self.vr[f"{prefix}_{n}"] for n in names]))

    def set(self, prefix: str, names, values) -> None:
        self.fmu.setFloat64([self.vr[f"{prefix}_{n}"] for n in names], [float(x) for x in values])


@pytest.mark.slow
def test_fmi3_fmus_validate_and_reproduce_the_run(paper, tmp):
    ctrl = export_fmu(paper.sc, tmp / "paper3.fmu", fmi=3)
    plant = export_fmu(paper.sc, tmp / "paper3_plant.fmu", plant=True, fmi=3)
    assert validate_fmu(str(ctrl)) == [] and validate_fmu(str(plant)) == []
    names = set(zipfile.ZipFile(ctrl).namelist())
    assert "binaries/x86_64-linux/paper.so" in names and "sources/servoctc_fmi3.c" in names
    md = read_model_description(str(ctrl))
    assert md.fmiVersion == "3.0" and len({v.valueReference for v in md.modelVariables}) == len(
        md.modelVariables
    )
    c, p = Slave3(ctrl), Slave3(plant)
    h, N = paper.sc.h, len(paper.csv) - 1
    Q, U = np.empty_like(paper.q), np.empty_like(paper.u)
    for i in range(N + 1):
        Q[i] = p.get("q", paper.coords)
        c.set("q", paper.coords, Q[i])
        c.set("qdot", paper.coords, p.get("qdot", paper.coords))
        event, terminate, early, last = c.fmu.doStep(i * h, h)
        assert (event, terminate, early) == (False, False, False)
        assert last == pytest.approx((i + 1) * h, abs=1e-12)
        U[i] = c.get("u", paper.inputs)
        if i < N:
            p.set("u", paper.inputs, U[i])
            p.fmu.doStep(i * h, h)
    assert np.max(np.abs(Q - paper.q)) <= 1e-9 and _rel(U, paper.u) <= 1e-9
    assert c.fmu.getInt32([c.vr["newton_iters"], c.vr["status"]]) == [paper.iters[-1], 0]
    with pytest.raises(FMICallException) as exc:
        c.fmu.doStep((N + 1) * h, 2 * h)
    assert exc.value.status == ERROR and "fmi3DoStep with step size" in c.log[-1][2]


@pytest.mark.slow
def test_fmi3_failed_step_discards_with_the_message(failing, tmp):
    sc, message, _ = failing
    slave = Slave3(export_fmu(sc, tmp / "failing3.fmu", fmi=3))
    with pytest.raises(FMICallException) as exc:
        slave.fmu.doStep(0.0, sc.h)
    assert exc.value.status == DISCARD
    assert slave.log[-1] == (DISCARD, "logStatusDiscard", message)
    assert slave.fmu.getInt32([slave.vr["status"]]) == [1]
