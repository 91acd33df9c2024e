"""The catalogue of bad inputs (issue 16): every case gives its documented one-line
error and exit code (2 for user errors, 1 for numerical failures), and a run that fails
leaves the earlier run in its folder unchanged.

The classes (section numbers of the issue): ``bounds`` (2, success without the work),
``atomic`` (1, result folders), ``tune`` (3, tune and analyze), ``damaged`` (4, damaged
or odd inputs), ``sweep`` (5), ``names`` (7, generated C and the compiled cache),
``messages`` (6). Most cases run the CLI in this process (``servoctc.cli.main``)."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from servoctc._core.errors import ConfigError, SimulationError
from servoctc._core.status import Status
from servoctc.cli import MAX_ERROR_LINES, main
from servoctc.model.library import builtin_models
from servoctc.solvers import RK4, Heun, Newton, StepReport, StepSolver

from .helpers import write_sweep

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.toml"
ERR = "servoctc: error: "


# -- helpers ----------------------------------------------------------------------------
def cli(capsys, *args) -> tuple[int, list[str]]:
    """Exit code and the stderr lines of ``servoctc ARGS`` run in this process."""
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err.splitlines()


def expect(capsys, args, code: int, message: str) -> None:
    """``servoctc ARGS`` exits ``code`` with exactly one line, ``message``."""
    got, lines = cli(capsys, *args)
    assert (got, lines) == (code, [ERR + message])


def expect_match(capsys, args, code: int, pattern: str) -> None:
    """As :func:`expect`, the line matching ``pattern`` in full (for the parts that quote
    a library's own message)."""
    got, lines = cli(capsys, *args)
    assert got == code and len(lines) == 1, lines
    assert re.fullmatch(re.escape(ERR) + pattern, lines[0]), lines[0]


def snapshot(folder: Path) -> dict[str, str]:
    """Every file of ``folder`` (names relative to it) with its SHA-256."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def leftovers(parent: Path) -> list[str]:
    """Temporary folders of an atomic write left beside the target."""
    return sorted(p.name for p in parent.iterdir() if p.name.endswith((".tmp", ".old")))


RUN = ("run", "--t-final", "0.2", "--no-figure", "-q")


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """A result folder of a short paper run."""
    out = tmp_path_factory.mktemp("good") / "run"
    assert main([*RUN, "--out", str(out)]) == 0
    return out


@pytest.fixture
def here(tmp_path, monkeypatch) -> Path:
    """Work in ``tmp_path`` (messages quote relative paths)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def copy_run(good: Path, name: str = "r") -> Path:
    d = Path(name)
    shutil.copytree(good, d)
    return d


# == 2. success without the work: bounds ================================================
NEWTON_BOUNDS = [
    (
        "newton.tol=1e10",
        "paper scenario: Newton: tol=10000000000.0 is invalid; expected a number > 0 "
        "and <= 0.001 (a looser tolerance makes convergence meaningless)",
    ),
    (
        "newton.tol=0.0011",
        "paper scenario: Newton: tol=0.0011 is invalid; expected a number > 0 and "
        "<= 0.001 (a looser tolerance makes convergence meaningless)",
    ),
    (
        "newton.tol=1.0",
        "paper scenario: Newton: tol=1.0 is invalid; expected a number > 0 and <= 0.001 "
        "(a looser tolerance makes convergence meaningless)",
    ),
    (
        "newton.max_iter=1001",
        "paper scenario: newton.max_iter = 1001 is invalid; expected an integer from 1 to 1000",
    ),
    (
        "newton.max_iter=1000000",
        "paper scenario: newton.max_iter = 1000000 is invalid; expected an integer from 1 to 1000",
    ),
    (
        "newton.fd_step=0.5",
        "paper scenario: Newton: fd_step=0.5 is invalid; expected a number > 0 and <= 0.01",
    ),
    (
        "plant.substeps=1001",
        "paper scenario: plant.substeps = 1001 is invalid; expected an integer from 1 to 1000",
    ),
    (
        "plant.substeps=100000",
        "paper scenario: plant.substeps = 100000 is invalid; expected an integer from 1 to 1000",
    ),
]


@pytest.mark.parametrize(("override", "message"), NEWTON_BOUNDS)
@pytest.mark.parametrize("backend", ["compiled", "vm"])
def test_bounds_of_the_numerical_options(capsys, here, backend, override, message):
    args = ["run", "--set", override, "--backend", backend, "--out", "x", "-q"]
    expect(capsys, args, 2, message)
    assert not Path("x").exists()


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        (
            "--tol",
            "1e10",
            "paper scenario: Newton: tol=10000000000.0 is invalid; expected a number "
            "> 0 and <= 0.001 (a looser tolerance makes convergence meaningless)",
        ),
        (
            "--tol",
            "0.01",
            "paper scenario: Newton: tol=0.01 is invalid; expected a number > 0 and "
            "<= 0.001 (a looser tolerance makes convergence meaningless)",
        ),
        (
            "--max-iter",
            "5000",
            "paper scenario: newton.max_iter = 5000 is invalid; expected an integer from 1 to 1000",
        ),
    ],
)
def test_bounds_of_the_run_flags(capsys, here, flag, value, message):
    expect(capsys, ["run", flag, value, "--out", "x", "-q"], 2, message)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda: Newton(tol=1e10),
            "Newton: tol=10000000000.0 is invalid; expected a number > 0 and <= 0.001 "
            "(a looser tolerance makes convergence meaningless)",
        ),
        (
            lambda: Newton(max_iter=0),
            "Newton: max_iter=0 is invalid; expected an integer from 1 to 1000",
        ),
        (
            lambda: Newton(max_iter=True),
            "Newton: max_iter=True is invalid; expected an integer from 1 to 1000",
        ),
        (
            lambda: RK4(substeps=2000),
            "RK4: substeps=2000 is invalid; expected an integer from 1 to 1000",
        ),
        (
            lambda: Heun(substeps=2000),
            "Heun: substeps=2000 is invalid; expected an integer from 1 to 1000",
        ),
        (lambda: Heun(substeps=0), "Heun: substeps=0 is invalid; expected an integer >= 1"),
    ],
)
def test_bounds_in_the_api(make, message):
    with pytest.raises(ConfigError) as exc:
        make()
    assert str(exc.value) == message


@pytest.mark.parametrize(
    ("dpi", "message"),
    [
        ("5", "animation: dpi=5.0 is invalid; expected a number from 10 to 1000"),
        ("5000", "animation: dpi=5000.0 is invalid; expected a number from 10 to 1000"),
        ("1e9", "animation: dpi=1000000000.0 is invalid; expected a number from 10 to 1000"),
    ],
)
def test_bounds_of_the_animation_dpi(capsys, here, good, dpi, message):
    d = copy_run(good)
    before = snapshot(d)
    expect(capsys, ["animate", d, "--dpi", dpi], 2, message)
    assert snapshot(d) == before


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("[grid]\nh = { start = 0.001, stop = 0.02, step = 1e-12 }\n", "grid.h"),
        ("[grid]\nh = { start = 0.001, stop = 0.02, num = 100000000000 }\n", "grid.h"),
        (
            "[grid]\nh = { start = 0.001, stop = 0.02, num = 5000 }\n"
            "t_final = { start = 1.0, stop = 2.0, num = 5000 }\n",
            "grid.t_final",
        ),
        (
            "samples = 20000000\n[draws]\nh = { dist = 'uniform', low = 0.005, high = 0.01 }\n",
            "samples",
        ),
    ],
)
def test_sweep_sizes_are_counted_before_building(capsys, here, text, where):
    sw = write_sweep(here, text)
    expect(
        capsys,
        ["sweep", sw, "--out", "st", "--executor", "serial", "-q"],
        2,
        f"{sw}: (top level): defines more than 10000000 cases (counted up to {where}); "
        "shrink the grid",
    )
    assert not Path("st").exists()


@pytest.mark.parametrize("n", [11, 25])
def test_long_error_lists_end_with_and_n_more(capsys, here, n):
    keys = "".join(f"bogus{k} = 1\n" for k in range(n))
    Path("s.toml").write_text(keys + PAPER.read_text())
    code, lines = cli(capsys, "check", "s.toml")
    assert code == 2 and len(lines) == MAX_ERROR_LINES + 1
    assert lines[-1] == f"{ERR}... and {n - MAX_ERROR_LINES} more"
    assert all(line.startswith(f"{ERR}s.toml: bogus") for line in lines[:-1])


@dataclass(frozen=True)
class LyingNewton(StepSolver):
    """A step solver that breaks the protocol: OK without meeting its tolerance."""

    tol: float = 1e-10
    jacobian: str = "exact"

    def solve(self, problem, z0):
        F = problem.residual(z0)
        res = float(np.max(np.abs(F)))
        return StepReport(np.asarray(z0, float), Status.OK, 0, res, res, 0, 1)

    def to_dict(self):
        return {"method": "lying", "tol": self.tol}

    def evaluations(self, iterations, nz):
        return iterations, iterations + 1


def test_success_implies_every_step_met_its_tolerance():
    import warnings

    from servoctc import ServoConstraintCTC, simulate
    from servoctc.cases.acroboter_planar import paper_scenario

    sc = paper_scenario(t_final=0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl = ServoConstraintCTC(sc.model, sc.KP, sc.KD, sc.h, solver=LyingNewton())
    with pytest.raises(SimulationError) as exc:
        simulate(sc.model, ctrl, sc.plant(), sc.reference, t_final=0.05, q0=sc.q0, qd0=sc.qd0)
    msg = str(exc.value)
    assert re.fullmatch(
        r"step solver reported convergence at t = (\S+) s with \|\|F\|\|_inf = (\S+) > "
        r"tol = 1e-10; the run is not a success",
        msg,
    ), msg
    assert exc.value.result.status == "failed"


def test_a_successful_run_met_the_tolerance_at_every_step(good):
    from servoctc.output.io import load_run

    res = load_run(good)
    assert res.success and res.newton_iters[1:].min() >= 1  # work was done at every step


# == 1. atomic result folders ============================================================
STAGES = ["result.csv", "result.nc", "scenario.toml", "result.json"]


@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize(
    ("err", "text"),
    [(errno.ENOSPC, "No space left on device"), (errno.EACCES, "Permission denied")],
)
def test_a_failed_write_leaves_the_earlier_run(capsys, here, good, monkeypatch, stage, err, text):
    d = copy_run(good)
    before = snapshot(d)
    real_write_text, real_to_csv = Path.write_text, None
    import servoctc.output.io as io
    from servoctc.simulation.result import SimulationResult

    def fail(path):
        raise OSError(err, text, str(path))

    if stage == "result.csv":
        real_to_csv = SimulationResult.to_csv
        monkeypatch.setattr(SimulationResult, "to_csv", lambda self, p: fail(p))
    elif stage == "result.nc":
        monkeypatch.setattr(io, "write_netcdf", lambda r, p: fail(p))
    else:

        def write_text(self, data, *a, **k):
            if self.name == stage and ".tmp" in str(self.parent):
                fail(self)
            return real_write_text(self, data, *a, **k)

        monkeypatch.setattr(Path, "write_text", write_text)
    del real_to_csv
    code, lines = cli(capsys, *RUN[:-1], "--t-final", "0.3", "-q", "--out", d)
    assert code == 2 and len(lines) == 1
    assert re.fullmatch(re.escape(f"{ERR}{text}: ") + r"(.*/)?\.r\.\w+\.tmp/" + stage, lines[0])
    assert snapshot(d) == before
    assert leftovers(here) == []


def test_a_numerical_failure_leaves_the_earlier_run(capsys, here, good):
    d = copy_run(good)
    before = snapshot(d)
    args = ["--set", "newton.max_iter=1", "--tol", "1e-14", "--jacobian", "finite-difference"]
    code, lines = cli(capsys, *RUN, *args, "--out", d)
    # the residual after one finite-difference update is round-off (1.87e-12 on one Intel
    # Xeon, 1.79e-12 on one AMD EPYC)
    assert code == 1 and len(lines) == 1
    assert re.fullmatch(
        re.escape(f"{ERR}Newton-Raphson did not converge at t = 0.01 s after 1 iterations: ")
        + r"residual [1-9]\.\d\de-12 > tol 1e-14; "
        + re.escape("increase max_iter, relax tol or reduce the step h"),
        lines[0],
    ), lines
    assert snapshot(d) == before and leftovers(here) == []


def test_an_interrupt_leaves_the_earlier_run(capsys, here, good, monkeypatch):
    import servoctc.output.io as io

    d = copy_run(good)
    before = snapshot(d)

    def interrupt(r, p):
        raise KeyboardInterrupt

    monkeypatch.setattr(io, "write_netcdf", interrupt)
    expect(capsys, [*RUN, "--out", d], 130, "interrupted; no results were written")
    assert snapshot(d) == before and leftovers(here) == []


@pytest.mark.parametrize("stale", ["animation.gif", "report.html", "figure3.png", "notes.txt"])
def test_a_new_run_replaces_the_whole_folder(capsys, here, good, stale):
    d = copy_run(good)
    (d / stale).write_text("from the earlier run")
    assert main([*RUN, "--t-final", "0.3", "--out", d]) == 0
    meta = json.loads((d / "result.json").read_text())
    assert sorted(p.name for p in d.iterdir()) == sorted(
        [*meta["manifest"]["files"], "result.json"]
    )
    assert meta["manifest"]["rows"] == 31 and leftovers(here) == []


def test_the_manifest_lists_every_file_with_its_hash(good):
    meta = json.loads((good / "result.json").read_text())
    files = meta["manifest"]["files"]
    assert sorted(files) == ["result.csv", "result.nc", "scenario.toml"]
    for name, entry in files.items():
        data = (good / name).read_bytes()
        assert entry == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    assert meta["manifest"]["rows"] == (good / "result.csv").read_text().count("\n") - 1


@pytest.mark.parametrize(
    ("setup", "message"),
    [
        (
            lambda: (Path("x").mkdir(), Path("x/data.txt").write_text("mine")),
            "'x' is not empty and holds no result.json; a run replaces a whole folder, so "
            "choose a new folder or an earlier run's",
        ),
        (lambda: None, "'.' is the working folder (or holds it); choose a folder below it"),
    ],
)
def test_folders_that_are_not_a_run_are_not_replaced(capsys, here, setup, message):
    setup()
    target = "x" if Path("x").exists() else "."
    before = snapshot(here)
    expect(capsys, [*RUN, "--out", target], 2, message)
    assert snapshot(here) == before


def test_a_read_only_file_in_the_earlier_run_does_not_stop_the_new_one(capsys, here, good):
    d = copy_run(good)
    (d / "result.json").chmod(0o444)
    assert main([*RUN, "--t-final", "0.3", "--out", d]) == 0
    assert json.loads((d / "result.json").read_text())["manifest"]["rows"] == 31


def _other_run(tmp: Path, t_final: str, extra=()) -> Path:
    other = tmp / f"other-{t_final}-{len(extra)}"
    if not other.exists():
        assert main(["run", "--t-final", t_final, "--no-figure", "-q", *extra, "--out", other]) == 0
    return other


MIXED = {
    "csv of a longer run": (
        lambda d, o: shutil.copy(o["long"] / "result.csv", d / "result.csv"),
        "r/result.csv: 31 rows, the manifest in result.json records 21; the file is truncated "
        "or from another run",
    ),
    "csv of other gains": (
        lambda d, o: shutil.copy(o["gains"] / "result.csv", d / "result.csv"),
        r"r/result\.csv: \d+ bytes, the manifest records \d+; the folder mixes files of two "
        r"runs or a file was damaged",
    ),
    "netcdf edited, same size": (
        lambda d, o: _flip_byte(d / "result.nc"),
        "r/result.nc: content differs from the manifest (SHA-256); the folder mixes files of "
        "two runs or a file was edited",
    ),
    "netcdf of another run": (
        lambda d, o: shutil.copy(o["long"] / "result.nc", d / "result.nc"),
        r"r/result\.nc: \d+ bytes, the manifest records \d+; the folder mixes files of two "
        r"runs or a file was damaged",
    ),
    "scenario.toml missing": (
        lambda d, o: (d / "scenario.toml").unlink(),
        "'r' is incomplete: scenario.toml listed in the manifest is missing",
    ),
    "result.nc missing": (
        lambda d, o: (d / "result.nc").unlink(),
        "'r' is incomplete: result.nc listed in the manifest is missing",
    ),
    "no manifest": (
        lambda d, o: _edit_json(d, lambda m: m.pop("manifest")),
        "r/result.json: no manifest; the folder is incomplete or was written by an older "
        "servoctc; run it again",
    ),
    "manifest rows invalid": (
        lambda d, o: _edit_json(d, lambda m: m["manifest"].update(rows="many")),
        "r/result.json: manifest rows='many' is invalid",
    ),
}


def _flip_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _edit_json(d: Path, edit) -> None:
    meta = json.loads((d / "result.json").read_text())
    edit(meta)
    (d / "result.json").write_text(json.dumps(meta))


@pytest.fixture(scope="module")
def others(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("others")
    return {
        "long": _other_run(tmp, "0.3"),
        "gains": _other_run(tmp, "0.2", ["--set", "gains.KP.x1=120"]),
    }


@pytest.mark.parametrize("case", list(MIXED))
@pytest.mark.parametrize("command", ["report", "animate"])
def test_report_and_animate_refuse_mixed_or_incomplete_folders(
    capsys, here, good, others, command, case
):
    d = copy_run(good)
    damage, message = MIXED[case]
    damage(d, others)
    before = snapshot(d)
    if "\\" in message:
        expect_match(capsys, [command, d], 2, message)
    else:
        expect(capsys, [command, d], 2, message)
    assert snapshot(d) == before  # no report.html, no animation.gif


# == 3. tune and analyze ================================================================
@pytest.mark.parametrize("target", ["5", "1", "1.0", "0", "-0.5"])
def test_tune_target_is_a_stable_radius(capsys, here, target):
    expect(
        capsys,
        ["tune", "--target", target, "--out", "g.toml"],
        2,
        f"Invalid value for '--target': {float(target)!r} is invalid; expected a spectral "
        "radius per step in (0, 1) (a radius >= 1 is an unstable loop)",
    )
    assert not Path("g.toml").exists()


def test_tune_target_in_the_api():
    from servoctc.analysis.tuning import tune
    from servoctc.cases.acroboter_planar import paper_scenario

    with pytest.raises(ConfigError) as exc:
        tune(paper_scenario(), target=5.0)
    assert str(exc.value) == (
        "tune: target=5.0 is invalid; expected a spectral radius per step in (0, 1) (a radius "
        ">= 1 is an unstable loop)"
    )


def test_tune_never_overwrites_its_scenario(capsys, here):
    shutil.copy(PAPER, "s.toml")
    before = snapshot(here)
    expect(
        capsys,
        ["tune", "s.toml", "--out", "s.toml", "--force"],
        2,
        "Invalid value for '--out': 's.toml' is the input scenario; tune never overwrites it",
    )
    assert snapshot(here) == before


def test_tune_needs_force_for_an_existing_file(capsys, here):
    Path("g.toml").write_text("# mine\n")
    expect(
        capsys,
        ["tune", "--out", "g.toml"],
        2,
        "Invalid value for '--out': 'g.toml' exists; give --force to replace it",
    )
    assert Path("g.toml").read_text() == "# mine\n"
    Path("gdir").mkdir()
    expect(
        capsys,
        ["tune", "--out", "gdir"],
        2,
        "Invalid value for '--out': 'gdir' is a folder; expected a file",
    )


def test_tune_exits_1_when_the_verified_radius_misses_the_target(capsys, here):
    Path("g.toml").write_text("# mine\n")
    args = ["tune", "--out", "g.toml", "--force", "--samples", "0", "--target", "0.5"]
    expect_match(
        capsys,
        args,
        1,
        r"tune: the lqr design reaches spectral radius 0\.99\d+ per step \(verified on the "
        r"exact one-step map at 16 poses\), above --target 0\.5; no gains file written",
    )
    assert Path("g.toml").read_text() == "# mine\n"


def test_tune_with_force_replaces_the_file_with_verified_gains(capsys, here):
    from servoctc.analysis.tuning import grid_spectral_radii
    from servoctc.cases.acroboter_planar import paper_scenario
    from servoctc.scenario.gains_file import read_gains

    Path("g.toml").write_text("# mine\n")
    assert main(["tune", "--out", "g.toml", "--force", "--samples", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    gs = read_gains("g.toml")
    sc = paper_scenario()
    KP, KD = gs.for_model(sc.model)
    radii = grid_spectral_radii(sc, KP, KD, levels=2)
    assert radii.max() <= 0.995 and out["spectral_radius_after"][1] == pytest.approx(radii.max())


@pytest.mark.parametrize(("h", "radius"), [("0.03", "1.014275"), ("0.05", "1.586072")])
def test_analyze_strict_exits_1_when_unstable(capsys, here, h, radius):
    # the paper's diagonal gains at a larger step: the sampled loop is unstable at the end
    Path("u.toml").write_text(re.sub(r"(?m)^h = 0\.01", f"h = {h}", PAPER.read_text(), count=1))
    code = main(["analyze", "u.toml", "--pose", "final", "--json", "--strict"])
    cap = capsys.readouterr()
    u = json.loads(cap.out)
    assert code == 1 and not u["stable"] and f"{u['spectral_radius']:.6f}" == radius
    assert cap.err.splitlines() == [
        f"{ERR}analyze --strict: the loop is unstable at pose final: spectral radius "
        f"{radius} >= 1 per step of h = {h} s"
    ]


def test_analyze_strict_exits_0_when_stable(capsys, here):
    assert main(["analyze", "--pose", "start", "--json", "--strict"]) == 0
    assert json.loads(capsys.readouterr().out)["stable"] is True


@pytest.mark.parametrize(
    ("plot", "message"),
    [
        (
            "x.xyz",
            "Invalid value for '--plot': 'x.xyz' has suffix '.xyz'; expected one of .png, "
            ".pdf, .svg, .eps, .ps, .jpg, .jpeg, .tif, .tiff, .webp",
        ),
        (
            "noext",
            "Invalid value for '--plot': 'noext' has suffix ''; expected one of .png, .pdf, "
            ".svg, .eps, .ps, .jpg, .jpeg, .tif, .tiff, .webp",
        ),
        ("adir", "Invalid value for '--plot': 'adir' is a folder; expected a file"),
    ],
)
def test_analyze_plot_path(capsys, here, plot, message):
    Path("adir").mkdir()
    expect(capsys, ["analyze", "--plot", plot], 2, message)


@pytest.fixture(scope="module")
def gains_h001(tmp_path_factory) -> Path:
    from servoctc.cases.acroboter_planar import PAPER_KD, PAPER_KP, paper_scenario
    from servoctc.scenario.gains_file import GainSet, write_gains

    sc = paper_scenario()
    path = tmp_path_factory.mktemp("gains") / "g.toml"
    gs = GainSet(sc.model.coordinates, np.diag(PAPER_KP), np.diag(PAPER_KD), 0.01)
    return write_gains(path, gs)


def test_gains_for_another_h_are_refused(capsys, here, gains_h001):
    expect(
        capsys,
        [*RUN, "--gains", gains_h001, "--dt", "0.02", "--out", "x"],
        2,
        f"paper scenario: gains.file = {str(gains_h001)!r} is invalid; its gains were "
        "designed for h = 0.01 s, the scenario's step is h = 0.02 s (design them again with "
        "'servoctc tune', or accept them with gains.any_h = true)",
    )
    assert not Path("x").exists()
    args = [*RUN, "--gains", gains_h001, "--dt", "0.02", "--out", "x"]
    assert main([*args, "--set", "gains.any_h=true"]) == 0


def test_analyze_refuses_gains_for_another_h(capsys, here, gains_h001):
    Path("s.toml").write_text(PAPER.read_text().replace("\nh = 0.01", "\nh = 0.02", 1))
    expect(
        capsys,
        ["analyze", "s.toml", "--gains", gains_h001],
        2,
        f"gains file {str(gains_h001)!r}; its gains were designed for h = 0.01 s, the "
        "scenario's step is h = 0.02 s (design them again with 'servoctc tune', or accept "
        "them with --any-h)",
    )
    assert main(["analyze", "s.toml", "--gains", gains_h001, "--any-h", "--json"]) == 0


# == 4. damaged or odd inputs ===========================================================
def _lines(d: Path) -> list[str]:
    return (d / "result.csv").read_text().splitlines()


def _put(d: Path, lines: list[str]) -> None:
    (d / "result.csv").write_text("\n".join(lines) + "\n")


def _cell(value: str):
    def edit(d):
        lines = _lines(d)
        cells = lines[3].split(",")
        cells[2] = value
        lines[3] = ",".join(cells)
        _put(d, lines)

    return edit


def _truncate(name: str, keep: float):
    def edit(d):
        data = (d / name).read_bytes()
        (d / name).write_bytes(data[: int(len(data) * keep)])

    return edit


DAMAGED_RUN = {
    "csv truncated in half": (
        _truncate("result.csv", 0.5),
        r"r/result\.csv: 1[01] rows, the manifest in result\.json records 21; the file is "
        r"truncated or from another run",
    ),
    "csv cut mid-row": (
        _truncate("result.csv", 0.77),
        r"r/result\.csv: (16|17) rows, the manifest in result\.json records 21; the file is "
        r"truncated or from another run",
    ),
    "csv empty": (
        lambda d: (d / "result.csv").write_text(""),
        r"r/result\.csv: damaged; not a readable CSV table \(No columns to parse from file\)",
    ),
    "csv header only": (
        lambda d: _put(d, _lines(d)[:1]),
        r"r/result\.csv: 0 rows, the manifest in result\.json records 21; the file is "
        r"truncated or from another run",
    ),
    "csv garbled bytes": (
        lambda d: (d / "result.csv").write_bytes(bytes(range(256)) * 10),
        r"r/result\.csv: damaged; not a readable CSV table \(.+\)",
    ),
    "csv ragged row": (
        lambda d: _put(d, [*_lines(d)[:5], _lines(d)[5] + ",1,2", *_lines(d)[6:]]),
        r"r/result\.csv: damaged; not a readable CSV table \(Error tokenizing data\. C error: "
        r"Expected \d+ fields in line 6, saw \d+\)",
    ),
    "csv text in a number": (
        _cell("abc"),
        r"r/result\.csv: damaged; could not convert string to float: 'abc'",
    ),
    "csv nan position": (
        _cell("nan"),
        r"r/result\.csv: damaged; q columns hold values that are not finite numbers",
    ),
    "csv inf position": (
        _cell("inf"),
        r"r/result\.csv: damaged; q columns hold values that are not finite numbers",
    ),
    "csv row dropped": (
        lambda d: _put(d, _lines(d)[:-1]),
        r"r/result\.csv: 20 rows, the manifest in result\.json records 21; the file is "
        r"truncated or from another run",
    ),
    "csv column renamed": (
        lambda d: _put(d, [_lines(d)[0].replace("q_x1", "q_X1"), *_lines(d)[1:]]),
        r"r/result\.csv: columns \[.+\] differ from those listed in result\.json \[.+\]; the "
        r"two files are not from the same run",
    ),
    "csv is a folder": (
        lambda d: ((d / "result.csv").unlink(), (d / "result.csv").mkdir()),
        r"'r' has no result\.csv; expected a result folder written by 'servoctc run --out DIR'",
    ),
    "json truncated": (
        _truncate("result.json", 0.3),
        r"r/result\.json: not valid JSON \(.+\)",
    ),
    "json cut at the end": (
        _truncate("result.json", 0.999),
        r"r/result\.json: not valid JSON \(.+\)",
    ),
    "json empty": (
        lambda d: (d / "result.json").write_text(""),
        r"r/result\.json: not valid JSON \(Expecting value: line 1 column 1 \(char 0\)\)",
    ),
    "json a list": (
        lambda d: (d / "result.json").write_text("[]"),
        r"r/result\.json: a JSON list; expected an object",
    ),
    "json a number": (
        lambda d: (d / "result.json").write_text("3"),
        r"r/result\.json: a JSON int; expected an object",
    ),
    "json null": (
        lambda d: (d / "result.json").write_text("null"),
        r"r/result\.json: a JSON NoneType; expected an object",
    ),
    "json not utf-8": (
        lambda d: (d / "result.json").write_bytes(b"\xff\xfe\x00{"),
        r"r/result\.json: not valid JSON \('utf-8' codec can't decode byte 0xff in position 0: "
        r"invalid start byte\)",
    ),
    "json missing": (
        lambda d: (d / "result.json").unlink(),
        r"'r' has no result\.json; expected a result folder written by 'servoctc run --out "
        r"DIR'",
    ),
    "json scenario a string": (  # issue 25: report and animate failed with a traceback
        lambda d: _edit_json(d, lambda m: m.update(scenario="paper")),
        r"r/result\.json: damaged: scenario = 'paper' is invalid; expected a table",
    ),
    "json plot_hints a list": (
        lambda d: _edit_json(d, lambda m: m.update(plot_hints=[1])),
        r"r/result\.json: damaged: plot_hints = \[1\] is invalid; expected a table",
    ),
    "json plot_hints trace point a number": (
        lambda d: _edit_json(d, lambda m: m.update(plot_hints={"trace_point": 5})),
        r"r/result\.json: damaged: plot_hints\.trace_point = 5 is invalid; expected a string",
    ),
    "scenario.toml garbled": (
        lambda d: (d / "scenario.toml").write_text("h = = 1\n"),
        r"r/scenario\.toml: cannot rebuild the model of this run: r/scenario\.toml: not valid "
        r"TOML: .+",
    ),
}


@pytest.mark.parametrize("case", list(DAMAGED_RUN))
def test_damaged_result_files_give_one_line(capsys, here, good, case):
    d = copy_run(good)
    damage, pattern = DAMAGED_RUN[case]
    damage(d)
    expect_match(capsys, ["report", d], 2, pattern)
    assert not (d / "report.html").exists()


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("inputs", "F_1", "bounded.inputs = 'F_1' is invalid; expected a list"),
        (
            "released",
            {"z_SU": {"steps": 1, "intervals": [], "t_max": 4.0}},
            "bounded.released.z_SU.max_abs: missing; this key is required",
        ),
        ("active", [], "bounded.active = [] is invalid; expected a table"),
    ],
)
def test_a_damaged_bounded_record_gives_one_line(capsys, tmp_path, key, value, message):
    """The bounded solver's record in result.json, damaged (issue 25: a traceback)."""
    d = tmp_path / "b"
    assert main(["run", str(ROOT / "scenarios" / "paper_bounded.toml"), "--t-final", "0.1",
                 "--no-figure", "-q", "--out", str(d)]) == 0  # fmt: skip
    meta = json.loads((d / "result.json").read_text())
    meta["bounded"][key] = value
    (d / "result.json").write_text(json.dumps(meta))
    for command in (["report", str(d)], ["animate", str(d)]):
        expect(capsys, command, 2, f"{d}/result.json: damaged: {message}")


def test_a_result_folder_that_is_a_file(capsys, here):
    Path("f").write_text("x")
    expect(
        capsys,
        ["report", "f"],
        2,
        "'f' is not a folder; expected a result folder written by 'servoctc run --out DIR'",
    )


DEEP = {
    "arrays": "x = " + "[" * 5000 + "]" * 5000 + "\n",
    "inline tables": "x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n",
    "arrays of 100": "x = " + "[" * 100 + "]" * 100 + "\n",
    "dotted tables": "[" + ".".join(["a"] * 200) + "]\nb = 1\n",
}


@pytest.mark.parametrize("kind", list(DEEP))
@pytest.mark.parametrize("command", ["run", "check", "analyze"])
def test_toml_nested_thousands_deep(capsys, here, command, kind):
    Path("deep.toml").write_text(DEEP[kind])
    expect_match(
        capsys,
        [command, "deep.toml"],
        2,
        r"deep\.toml: not valid TOML: nested (too deep for the parser|more than 64 levels "
        r"deep); expected at most 64 levels of tables and arrays",
    )


@pytest.mark.parametrize("kind", ["arrays", "inline tables"])
def test_toml_nested_deep_in_a_gains_or_model_file(capsys, here, kind):
    Path("g.toml").write_text(DEEP[kind])
    expect_match(
        capsys,
        [*RUN, "--gains", "g.toml", "--out", "x"],
        2,
        r".*g\.toml.*nested (too deep for the parser|more than 64 levels deep); expected at "
        r"most 64 levels of tables and arrays.*",
    )
    Path("m.toml").write_text(DEEP[kind])
    expect_match(
        capsys,
        ["model", "show", "m.toml"],
        2,
        r".*m\.toml.*nested (too deep for the parser|more than 64 levels deep); expected at "
        r"most 64 levels of tables and arrays.*",
    )


FORM = "; expected tcp://HOST:PORT (or tls://, ws://, wss://, ucx://)"


@pytest.mark.parametrize(
    ("address", "message"),
    [
        ("nonsense", "--dask-scheduler 'nonsense' is invalid" + FORM),
        ("tcp://", "--dask-scheduler 'tcp://' is invalid" + FORM),
        ("tcp://host", "--dask-scheduler 'tcp://host' is invalid" + FORM),
        ("tcp://127.0.0.1:port", "--dask-scheduler 'tcp://127.0.0.1:port' is invalid" + FORM),
        ("127.0.0.1:8786", "--dask-scheduler '127.0.0.1:8786' is invalid" + FORM),
        ("tcp://h o:1", "--dask-scheduler 'tcp://h o:1' is invalid" + FORM),
        ("ftp://host:21", "--dask-scheduler 'ftp://host:21': scheme 'ftp' is invalid" + FORM),
        (
            "tcp://host:0",
            "--dask-scheduler 'tcp://host:0': port 0 is invalid; expected 1 to 65535",
        ),
        (
            "tcp://host:70000",
            "--dask-scheduler 'tcp://host:70000': port 70000 is invalid; expected 1 to 65535",
        ),
    ],
)
def test_bad_dask_scheduler_addresses(capsys, here, address, message):
    pytest.importorskip("distributed")
    sw = write_sweep(here, "[grid]\nt_final = [0.1]\n")
    expect(capsys, ["sweep", sw, "--out", "st", "--dask-scheduler", address], 2, message)
    assert not Path("st").exists()


# -- sweep stores -----------------------------------------------------------------------
SWEEP3 = "[fixed]\nt_final = 0.1\n[grid]\ngains.KP.x1 = [100.0, 150.0, 200.0]\n"


@pytest.fixture(scope="module")
def store3(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("store3")
    sw = write_sweep(tmp, SWEEP3)
    out = tmp / "st"
    args = ["sweep", sw, "--out", out, "--executor", "serial", "--chunk-size", "1", "-q"]
    assert main([str(a) for a in args]) == 0
    return out


def copy_store(store3: Path) -> Path:
    d = Path("st")
    shutil.copytree(store3, d)
    return d


def _parts(d: Path) -> list[Path]:
    return sorted((d / "cases").glob("part-*.parquet"))


def _meta(edit):
    def damage(d):
        meta = json.loads((d / "sweep.json").read_text())
        edit(meta)
        (d / "sweep.json").write_text(json.dumps(meta))

    return damage


DAMAGED_STORE = {
    "sweep.json truncated": (
        lambda d: (d / "sweep.json").write_text((d / "sweep.json").read_text()[:50]),
        r"st/sweep\.json: damaged; not valid JSON \(.+\)",
    ),
    "sweep.json empty": (
        lambda d: (d / "sweep.json").write_text(""),
        r"st/sweep\.json: damaged; not valid JSON \(Expecting value: line 1 column 1 \(char "
        r"0\)\)",
    ),
    "sweep.json a list": (
        lambda d: (d / "sweep.json").write_text("[1, 2]"),
        r"st/sweep\.json: damaged; a JSON list, expected an object",
    ),
    "sweep.json binary": (
        lambda d: (d / "sweep.json").write_bytes(b"\x89PNG\xff"),
        r"st/sweep\.json: damaged; not valid JSON \(.+\)",
    ),
    "sweep.json other format": (
        _meta(lambda m: m.update(format="x/9")),
        r"st: store format 'x/9'; expected 'servoctc-sweep-store/1'",
    ),
    "sweep.json without n_cases": (
        _meta(lambda m: m.pop("n_cases")),
        r"st/sweep\.json: damaged; n_cases missing or of the wrong type",
    ),
    "sweep.json n_cases text": (
        _meta(lambda m: m.update(n_cases="3")),
        r"st/sweep\.json: damaged; n_cases missing or of the wrong type",
    ),
    "sweep.json n_cases negative": (
        _meta(lambda m: m.update(n_cases=-3)),
        r"st/sweep\.json: damaged; n_cases missing or of the wrong type",
    ),
    "sweep.json parameters not a list": (
        _meta(lambda m: m.update(parameters="gains")),
        r"st/sweep\.json: damaged; parameters missing or of the wrong type",
    ),
    "part truncated": (
        lambda d: _parts(d)[1].write_bytes(_parts(d)[1].read_bytes()[:200]),
        r"st/cases/part-\S+\.parquet: damaged part file \(.+\); delete it and run the sweep "
        r"again to recompute its cases",
    ),
    "part empty": (
        lambda d: _parts(d)[0].write_bytes(b""),
        r"st/cases/part-\S+\.parquet: damaged part file \(.+\); delete it and run the sweep "
        r"again to recompute its cases",
    ),
    "part garbled": (
        lambda d: _parts(d)[2].write_bytes(b"PAR1" + bytes(range(256)) * 4 + b"PAR1"),
        r"st/cases/part-\S+\.parquet: damaged part file \(.+\); delete it and run the sweep "
        r"again to recompute its cases",
    ),
    "part duplicated": (
        lambda d: shutil.copy(_parts(d)[1], d / "cases" / "part-000000001-copy.parquet"),
        r"st: case 1 is in two part files \(part-\S+\.parquet and part-\S+\.parquet\); a part "
        r"was copied: delete one of them",
    ),
    "part of another sweep": (
        _meta(lambda m: m.update(n_cases=2)),
        r"st/cases/part-\S+\.parquet: case 2 is outside the sweep's 2 cases; the part belongs "
        r"to another sweep: delete it",
    ),
}


@pytest.mark.parametrize("case", list(DAMAGED_STORE))
def test_damaged_sweep_stores_give_one_line(capsys, here, store3, case):
    d = copy_store(store3)
    damage, pattern = DAMAGED_STORE[case]
    damage(d)
    expect_match(capsys, ["sweep-report", d, "-q"], 2, pattern)


@pytest.mark.parametrize("case", ["part duplicated", "part truncated", "sweep.json truncated"])
def test_resuming_a_damaged_store_gives_one_line(capsys, here, store3, case):
    d = copy_store(store3)
    sw = write_sweep(here / "def", SWEEP3)
    damage, pattern = DAMAGED_STORE[case]
    damage(d)
    before = snapshot(d)
    expect_match(capsys, ["sweep", sw, "--out", d, "--executor", "serial", "-q"], 2, pattern)
    assert snapshot(d) == before


# == 5. sweeps ==========================================================================
def test_a_sweep_whose_every_case_failed_exits_1(capsys, here):
    sw = write_sweep(
        here,
        "[fixed]\nt_final = 0.1\n[grid]\nmodel.parameters.m_su = [-1.0, -2.0]\n",
    )
    expect(
        capsys,
        ["sweep", sw, "--out", "st", "--executor", "serial", "-q"],
        1,
        "all 2 cases of the sweep failed; see servoctc sweep-report st",
    )


def test_a_sweep_with_some_failures_ends_with_their_count(capsys, here):
    sw = write_sweep(
        here, "[fixed]\nt_final = 0.1\n[grid]\nmodel.parameters.m_su = [10.0, -1.0, 9.0]\n"
    )
    code = main(["sweep", str(sw), "--out", "st", "--executor", "serial", "-q"])
    cap = capsys.readouterr()
    assert code == 0 and cap.out.splitlines()[-1] == "1 of 3 cases failed"
    code = main(["sweep", str(sw), "--out", "st", "--executor", "serial", "-q"])
    assert code == 0 and capsys.readouterr().out.splitlines()[-1] == "1 of 3 cases failed"


@pytest.mark.parametrize("bad_at", [0, 1, 2])
def test_an_invalid_case_is_recorded_whatever_its_index(capsys, here, bad_at):
    from servoctc.sweep import SweepStore

    values = [10.0, 9.0, 8.0]
    values[bad_at] = -1.0
    sw = write_sweep(here, f"[fixed]\nt_final = 0.1\n[grid]\nmodel.parameters.m_su = {values}\n")
    assert main(["sweep", str(sw), "--out", "st", "--executor", "serial", "-q"]) == 0
    df = SweepStore.open("st").read()
    assert df["status"].tolist() == ["invalid" if k == bad_at else "success" for k in range(3)]
    err = df.loc[bad_at, "error"]
    assert err.startswith(f"{sw} case {bad_at}: model.parameters.m_su") and "-1.0" in err


def _children(pid: int) -> set[int]:
    """The child processes of ``pid`` (Linux /proc)."""
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out.update(int(c) for c in (task / "children").read_text().split())
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="Linux /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_workers_exit_when_the_sweep_is_killed(tmp_path, sig):
    sw = write_sweep(
        tmp_path,
        "[fixed]\nt_final = 3.0\n[grid]\ngains.KP.x1 = "
        + str([100.0 + k for k in range(40)])
        + "\n",
    )
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "servoctc",
            "sweep",
            str(sw),
            "--out",
            str(tmp_path / "st"),
            "--executor",
            "processes",
            "--workers",
            "2",
            "--chunk-size",
            "1",
            "-q",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.time() + 120
        kids: set[int] = set()
        while time.time() < deadline and len(kids) < 3:  # 2 workers + the resource tracker
            kids = _children(p.pid)
            time.sleep(0.2)
        assert len(kids) >= 2, kids
        # wait until a case is done, so that the workers are busy
        while time.time() < deadline and not list((tmp_path / "st" / "cases").glob("*.parquet")):
            time.sleep(0.2)
        os.kill(p.pid, sig)
        p.wait(timeout=30)
        deadline = time.time() + 20
        while time.time() < deadline and any(_alive(k) for k in kids):
            time.sleep(0.2)
        assert not [k for k in kids if _alive(k)]
    finally:
        if p.poll() is None:
            p.kill()


@pytest.mark.slow
def test_ctrl_c_says_the_finished_cases_are_kept(tmp_path):
    # enough cases that the sweep is still running when the interrupt lands: the chunked
    # fast path runs one of these cases in about 1 ms (plus its one-case part file)
    sw = write_sweep(
        tmp_path,
        "[fixed]\nt_final = 2.0\n[grid]\ngains.KP.x1 = "
        + str([100.0 + 0.01 * k for k in range(3000)])
        + "\n",
    )
    out = tmp_path / "st"
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "servoctc",
            "sweep",
            str(sw),
            "--out",
            str(out),
            "--executor",
            "serial",
            "--chunk-size",
            "1",
            "-q",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "cases").glob("*.parquet")):
        time.sleep(0.1)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    from servoctc.sweep import SweepStore

    kept = len(SweepStore.open(out).done())
    assert p.returncode == 130 and kept >= 1
    assert err.splitlines()[-1] == (
        f"{ERR}interrupted; the {kept} finished cases are kept in {out}; run the same command "
        "again to resume"
    )


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the drop
def test_an_interrupt_that_a_finaliser_swallowed_still_stops_the_sweep():
    # Python raises KeyboardInterrupt wherever the main thread is; inside a __del__ it is
    # printed and dropped ("Exception ignored in"), and the sweep would run to its end.
    # servoctc sweep's handler records it, and the check after each chunk raises it again.
    import gc
    import os

    from servoctc.cli.sweep import _Interrupt

    class Finalised:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)  # lands while the finaliser runs
            for _ in range(1000):  # the handler runs here, its KeyboardInterrupt dropped
                pass

    before = signal.getsignal(signal.SIGINT)
    with _Interrupt() as interrupt:
        interrupt.check()  # nothing seen: no-op
        Finalised()
        gc.collect()
        assert interrupt.seen
        with pytest.raises(KeyboardInterrupt):
            interrupt.check(1, 2)
    assert signal.getsignal(signal.SIGINT) is before


# == 7. generated C and the compiled cache ==============================================
CART_POLE = ROOT / "src" / "servoctc" / "model" / "library" / "cart_pole.toml"
IDENT = (
    "is invalid; expected an identifier (a letter or '_', then letters, digits or '_'): "
    "names reach the generated C code"
)
BAD_NAMES = ["x*/ #error", "a b", "1abc", "a-b", "a.b"]
RENAMES = {
    # element: (text to replace, replacement with {q} the quoted bad name, key path)
    "model name": ('name = "cart_pole"', "name = {q}", "model.name"),
    "coordinate": ('"xb"', "{q}", "model.coordinates[1]"),
    "parameter": ("m_bob = 0.5", "{q} = 0.5", "parameters.{n}"),
    "point": ('B = ["xb", "zb"]', '{q} = ["xb", "zb"]', "points.{n}"),
    "point mass": ("[point_masses.bob]", "[point_masses.{q}]", "point_masses.{n}"),
    "constraint": ("[constraints.rod]", "[constraints.{q}]", "constraints.{n}"),
    "actuator": ("[actuators.F]", "[actuators.{q}]", "actuators.{n}"),
    "output": ("[outputs.x_cart]", "[outputs.{q}]", "outputs.{n}"),
}


@pytest.mark.parametrize("bad", BAD_NAMES)
@pytest.mark.parametrize("element", list(RENAMES))
def test_model_file_names_are_identifiers(capsys, here, element, bad):
    old, new, key = RENAMES[element]
    q = json.dumps(bad)
    text = CART_POLE.read_text()
    assert old in text
    Path("m.toml").write_text(text.replace(old, new.format(q=q), 1))
    expect(
        capsys,
        ["model", "show", "m.toml"],
        2,
        f"m.toml: {key.format(n=bad)}: name {bad!r} {IDENT}",
    )


def _insecure(mode: int) -> str:
    return (
        "is writable by others (mode {m:o}); a library there could be replaced before it is "
        "loaded: run 'chmod go-w {p}' or set SERVOCTC_CACHE_DIR to a folder of your own"
    ).replace("{m:o}", f"{mode & 0o7777:o}")


@pytest.mark.parametrize("mode", [0o777, 0o757, 0o1777, 0o703])
def test_a_cache_folder_others_can_write_to_is_refused(here, monkeypatch, mode):
    from servoctc.backends.compiled import _toolchain

    cc = _toolchain.find_compiler()
    if not hasattr(os, "getuid") or cc is None:
        pytest.skip("POSIX with a C compiler")
    cache = here / "cache"
    cache.mkdir()
    cache.chmod(mode)
    monkeypatch.setenv("SERVOCTC_CACHE_DIR", str(cache))
    with pytest.raises(ConfigError) as exc:
        _toolchain.build_library({"f.c": "int f(void) { return 1; }\n"}, cc, ("f.c",))
    assert str(exc.value) == f"compiled cache {str(cache)!r} " + _insecure(mode).replace(
        "{p}", str(cache)
    )
    assert list(cache.iterdir()) == []


def test_the_cli_refuses_a_cache_folder_others_can_write_to(tmp_path):
    from servoctc.backends.compiled import _toolchain

    if not hasattr(os, "getuid") or _toolchain.find_compiler() is None:
        pytest.skip("POSIX with a C compiler")
    cache = tmp_path / "cache"
    cache.mkdir()
    cache.chmod(0o777)
    p = subprocess.run(
        [sys.executable, "-m", "servoctc", *RUN, "--out", str(tmp_path / "x")],
        capture_output=True,
        text=True,
        env={**os.environ, "SERVOCTC_CACHE_DIR": str(cache)},
        timeout=300,
    )
    msg = f"compiled cache {str(cache)!r} " + _insecure(0o777).replace("{p}", str(cache))
    assert (p.returncode, p.stderr.splitlines()) == (2, [ERR + msg])
    assert not (tmp_path / "x").exists()


def test_a_tampered_cached_library_is_never_loaded(tmp_path, monkeypatch):
    from servoctc.backends.compiled import _toolchain

    cc = _toolchain.find_compiler()
    if cc is None:
        pytest.skip("no C compiler on this machine")
    monkeypatch.setenv("SERVOCTC_CACHE_DIR", str(tmp_path / "cache"))
    src = {"f.c": "int sv_answer(void) { return 42; }\n"}
    first = _toolchain.build_library(src, cc, ("f.c",))
    assert first.compiled and (tmp_path / "cache").stat().st_mode & 0o077 == 0
    again = _toolchain.build_library(src, cc, ("f.c",))
    assert not again.compiled and again.path == first.path  # a hit: digest checked
    data = bytearray(first.path.read_bytes())
    data[-1] ^= 0xFF  # replaced behind our back
    first.path.write_bytes(bytes(data))
    rebuilt = _toolchain.build_library(src, cc, ("f.c",))
    assert rebuilt.compiled  # not loaded: built again
    digest = (rebuilt.path.parent / _toolchain.DIGEST_FILE).read_text().strip()
    assert digest == hashlib.sha256(rebuilt.path.read_bytes()).hexdigest()
    (rebuilt.path.parent / _toolchain.DIGEST_FILE).unlink()  # no digest: built again too
    assert _toolchain.build_library(src, cc, ("f.c",)).compiled


# == 6. messages ========================================================================
#: the built-in models, as the messages list them (every model file of the library, by name)
BUILTINS = ", ".join(builtin_models())


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "adir"], "adir: is a folder; expected a scenario file (TOML)"),
        (["check", "adir"], "adir: is a folder; expected a scenario file (TOML)"),
        (["analyze", "adir"], "adir: is a folder; expected a scenario file (TOML)"),
        (
            ["model", "show", "adir/"],
            "Invalid value for 'MODEL': 'adir/' is a folder; expected a model file (.toml) or a "
            f"built-in model ({BUILTINS})",
        ),
        (
            ["model", "show", "./crane"],
            "Invalid value for 'MODEL': './crane' is a folder; expected a model file (.toml) or "
            f"a built-in model ({BUILTINS})",
        ),
        (
            ["sweep", "adir", "--out", "st"],
            "adir: is a folder; expected a sweep file (TOML)",
        ),
    ],
)
def test_a_folder_where_a_file_is_expected(capsys, here, args, message):
    Path("adir").mkdir()
    Path("crane").mkdir()
    got, lines = cli(capsys, *args)
    assert got == 2 and lines and lines[0] == ERR + message


def test_a_gains_folder_is_not_called_missing(capsys, here):
    Path("adir").mkdir()
    where = str(here / "adir")
    expect(
        capsys,
        [*RUN, "--gains", "adir", "--out", "x"],
        2,
        f"paper scenario: gains.file = {where!r} is invalid; expected a TOML file with KP and "
        f"KD ({where} is a folder)",
    )


def test_a_bare_name_is_the_built_in_model(capsys, here):
    Path("crane").mkdir()  # a folder of the same name does not shadow it
    assert main(["model", "show", "crane", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["model"]["name"] == "crane"


def test_a_group_without_its_command_shows_help_not_an_empty_error(capsys):
    code = main(["model"])
    cap = capsys.readouterr()
    assert code == 2 and "error" not in cap.err and "show" in cap.out + cap.err


@pytest.mark.parametrize(
    ("args", "present", "absent"),
    [
        (["model", "show", "--help"], "Override a [parameters] entry", "<bool>"),
        (["run", "--help"], "Usage: servoctc run [OPTIONS] [SCENARIO]", "[[SCENARIO]]"),
        (["run", "--help"], "--quiet", "<bool>"),
        (["tune", "--help"], "Usage: servoctc tune [OPTIONS] [SCENARIO]", "<bool>"),
        (["analyze", "--help"], "--strict", "<bool>"),
    ],
)
def test_help_texts(capsys, args, present, absent):
    assert main(args) == 0
    out = capsys.readouterr().out
    assert present in out and absent not in out


@pytest.mark.parametrize(
    "args", [["model", "show", "acroboter_planar"], ["run", "--help"], ["--help"]]
)
def test_a_broken_pipe_exits_quietly(args):
    p = subprocess.Popen(
        [sys.executable, "-m", "servoctc", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "COLUMNS": "80"},
    )
    p.stdout.close()  # the reader leaves before the first line, as `| head -c 0` does
    err = p.stderr.read().decode()
    p.wait(timeout=120)
    assert (p.returncode, err) == (141, "")


@pytest.mark.parametrize("point", ["P9", "SU.X", "p1", ""])
def test_an_unknown_trace_point_is_refused(capsys, here, point):
    text = re.sub(
        r"(?m)^trace_point = .*$", f"trace_point = {json.dumps(point)}", PAPER.read_text()
    )
    Path("s.toml").write_text(text)
    expect(
        capsys,
        ["check", "s.toml"],
        2,
        f"s.toml: plot_hints.trace_point = {point!r} is invalid; expected a point of model "
        "'acroboter_planar' (P1, P2, P3, P4, SU.C, SU.T, SU.O)",
    )


@pytest.mark.parametrize(("kept", "beyond"), [("[0, 5]", "[5]"), ("[2, 3, 9]", "[2, 3, 9]")])
def test_a_trajectory_index_beyond_the_cases_is_refused(capsys, here, kept, beyond):
    sw = write_sweep(here, f"[grid]\nt_final = [0.1, 0.2]\n[store]\ntrajectories = {kept}\n")
    expect(
        capsys,
        ["sweep", sw, "--out", "st", "--executor", "serial", "-q"],
        2,
        f"{sw}: store.trajectories = {beyond} is invalid; expected case indices below the "
        "sweep's 2 cases",
    )
    assert not Path("st").exists()


def test_an_error_in_a_model_file_is_blamed_on_the_file(capsys, here):
    scen = (ROOT / "scenarios" / "cart_pole.toml").read_text()
    assert "[model.parameters]" in scen  # overrides of every parameter: not their fault
    Path("m.toml").write_text(CART_POLE.read_text().replace('"distance"', '"distanse"'))
    Path("s.toml").write_text(
        re.sub(r'(\[model\]\s*\n)name = "cart_pole"[^\n]*', r'\1file = "m.toml"', scen, count=1)
    )
    expect(
        capsys,
        ["check", "s.toml"],
        2,
        "s.toml: model.file = 'm.toml' is invalid; expected a valid model file; m.toml: "
        "constraints.rod.type='distanse' is invalid; expected one of 'distance', "
        "'revolute_joint', 'ball_joint', 'coincidence'",
    )


# == issue 25: SIGTERM and what killed writers leave behind ==============================
def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def test_a_write_removes_the_folders_that_dead_writers_left(capsys, here, good):
    d = copy_run(good)
    before = snapshot(d)
    dead = _dead_pid()
    live = subprocess.Popen(["sleep", "60"])  # a writer that is still running
    try:
        for name in (f".r.{dead}_k1.tmp", f".r.{dead}_k2.old", f".r.{live.pid}_k3.tmp"):
            (here / name).mkdir()
            (here / name / "result.csv").write_text("half a file")
        old_style = here / ".r.abc123.tmp"  # no pid (an earlier version): stale by its age
        old_style.mkdir()
        os.utime(old_style, (time.time() - 7200, time.time() - 7200))
        recent = here / ".r.xyz789.tmp"
        recent.mkdir()
        (here / ".other.1_k4.tmp").mkdir()  # another target's: not ours to remove
        assert snapshot(d) == before
        code, lines = cli(capsys, *RUN, "--out", d)
        assert (code, lines) == (0, [])
        assert leftovers(here) == sorted(
            [f".r.{live.pid}_k3.tmp", ".r.xyz789.tmp", ".other.1_k4.tmp"]
        )
    finally:
        live.kill()
        live.wait()


def _spawn_run(out: Path, *, tty: bool) -> tuple[subprocess.Popen, int | None]:
    """``servoctc run`` of a long paper scenario (on the VM: about 10 s or more), on a pseudo
    terminal when ``tty`` (the progress bar hides the cursor); ``(process, pty fd)``."""
    args = [sys.executable, "-m", "servoctc", "run", "--t-final", "600", "--backend", "vm",
            "--no-figure", "--out", str(out)]  # fmt: skip
    if not tty:
        return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE), None
    import pty

    master, slave = pty.openpty()
    p = subprocess.Popen(args, stdin=slave, stdout=slave, stderr=slave, close_fds=True)
    os.close(slave)
    return p, master


def _read_pty(fd: int, until: float, stop: bytes | None = None) -> bytes:
    import select

    data = b""
    while time.time() < until:
        ready, _, _ = select.select([fd], [], [], 0.2)
        if not ready:
            continue
        try:
            chunk = os.read(fd, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        data += chunk
        if stop is not None and stop in data:
            break
    return data


def test_a_run_killed_between_the_two_renames_is_put_back_first(capsys, here, good):
    """kill -9 between the renames of atomic_folder leaves the earlier run in
    ``.DIR.<pid>_*.old/run`` and no ``DIR``: the next write of ``DIR`` restores it before
    it starts (so a new run that fails still leaves it in place)."""
    from servoctc.output.atomic import remove_stale

    d = copy_run(good)
    before = snapshot(d)
    old = here / f".r.{_dead_pid()}_k5.old"
    old.mkdir()
    d.rename(old / "run")
    assert [p.resolve() for p in remove_stale(d)] == [old.resolve()]
    assert snapshot(d) == before and leftovers(here) == []
    old.mkdir()  # the same, through a run: the new run replaces the restored one
    d.rename(old / "run")
    assert cli(capsys, *RUN, "--out", d) == (0, [])
    assert (d / "result.json").is_file() and leftovers(here) == []


@pytest.mark.slow
def test_sigterm_ends_a_run_as_an_interrupt_does(tmp_path):
    """SIGTERM during a run: exit 143 with one line, the earlier run untouched, nothing
    left beside it, and the terminal's cursor shown again (issue 25)."""
    out = tmp_path / "run"
    assert main([*RUN, "--out", str(out)]) == 0
    before = snapshot(out)
    p, fd = _spawn_run(out, tty=True)
    assert fd is not None
    try:
        seen = _read_pty(fd, time.time() + 60, stop=b"\x1b[?25l")  # the bar hid the cursor
        assert b"\x1b[?25l" in seen, seen[-300:]
        time.sleep(0.5)
        p.send_signal(signal.SIGTERM)
        seen += _read_pty(fd, time.time() + 30)
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
        os.close(fd)
    assert p.returncode == 143
    tail = seen[seen.rindex(b"\x1b[?25l") :]
    assert b"\x1b[?25h" in tail  # shown again
    text = re.sub(rb"\x1b\[[0-9;?]*[A-Za-z]", b"", seen).decode(errors="replace")
    assert f"{ERR}terminated (SIGTERM); no results were written" in text
    assert snapshot(out) == before
    assert leftovers(tmp_path) == []


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="Linux /proc")
def test_sigterm_without_a_terminal(tmp_path):
    out = tmp_path / "run"
    p, _ = _spawn_run(out, tty=False)
    deadline = time.time() + 60
    while time.time() < deadline and _cpu_seconds(p.pid) < 3.0:  # imports done: simulating
        time.sleep(0.1)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 143
    assert err.decode().splitlines() == [f"{ERR}terminated (SIGTERM); no results were written"]
    assert not out.exists() and leftovers(tmp_path) == []


# == issue 25: said on the terminal what the user would otherwise miss ==================
def test_run_says_which_cables_would_have_to_push(capsys, tmp_path):
    """The default paper run: every cable would push for one step at t = 4 s (F_1 -106 N,
    as the table shows); one warning line on stderr says so with the remedy, even with
    -q. The bounded scenario (T_min = 5 N) says nothing."""
    code, lines = cli(capsys, "run", "--no-figure", "-q", "--out", tmp_path / "p")
    assert code == 0
    assert lines == [
        "warning: cables F_1 (t in [4, 4.01] s, down to -105.99 N), F_2 (t in [4, 4.01] s, "
        "down to -31.48 N), F_3 (t in [4, 4.01] s, down to -75.66 N) would have to push; a "
        "cable cannot, and the plant was given the computed tension: bound it with the "
        'bounded step solver (solver = "bounded" and [input_limits] min_tension; for the '
        "paper's task scenarios/paper_bounded.toml)"
    ]
    bounded = ROOT / "scenarios" / "paper_bounded.toml"
    assert cli(capsys, "run", bounded, "--no-figure", "-q", "--out", tmp_path / "b") == (0, [])


def test_the_summary_gives_each_servo_error_in_its_own_unit(capsys, tmp_path):
    """Lengths in mm, angles in mrad, the dimensionless tilts as they are (they were all
    printed as "mm" before: a tilt of 5.0e-4 read as 0.502 mm)."""
    spatial = ROOT / "scenarios" / "spatial.toml"
    assert main(["run", str(spatial), "--no-figure", "--out", str(tmp_path / "s")]) == 0
    out = capsys.readouterr().out
    rows = {
        cells[0]: cells
        for line in out.splitlines()
        if len(cells := [c.strip() for c in re.split(r"[│┃]", line)[1:-1]]) == 6
    }
    assert rows["constraint"][1] == "unit"
    assert rows["z_SU"][1:3] == ["mm", "29.996"]  # the 3-cm start offset, in mm
    assert rows["yaw"][1] == "mrad" and rows["yaw"][3] == "4.179"
    assert rows["tilt_x"][1] == "1" and rows["tilt_x"][4] == "5.024e-04"


def test_the_sweep_summary_prints_brackets_and_units_as_they_are(capsys, tmp_path):
    """Rich markup swallowed "[input_limits]" in the per-case path's reason; the metric
    label read "max_constraint_violation_m mm" (issue 25)."""
    (tmp_path / "base.toml").write_text((ROOT / "scenarios" / "paper_bounded.toml").read_text())
    sw = tmp_path / "sweep.toml"
    sw.write_text('base = "base.toml"\n[fixed]\nt_final = 0.2\n[grid]\ngains.KP.x1 = [100, 150]\n')
    code = main(["sweep", str(sw), "--out", str(tmp_path / "st"), "--executor", "serial"])
    out = capsys.readouterr().out
    assert code == 0
    assert "per-case path: the scenario has [input_limits]; their record is per case" in out
    labels = [line.split("│")[1].strip() for line in out.splitlines() if line.count("│") == 5]
    assert labels[:4] == [
        "servo_error_max (mm)",
        "servo_error_final (mm)",
        "max_constraint_violation (mm)",
        "min_cable_tension (N)",
    ]


@pytest.mark.parametrize(
    ("grid", "message"),
    [
        (
            "{ start = 100.0, stop = 200.0, num = 0 }",
            "s.toml: grid.gains.KP.x1.num = 0 is invalid; expected a number greater than or "
            "equal to 1",
        ),
        (
            "{ start = 100.0, stop = 200.0, num = 2.5 }",
            "s.toml: grid.gains.KP.x1.num = 2.5 is invalid; expected an integer",
        ),
        ('"abc"', "s.toml: grid.gains.KP.x1 = 'abc' is invalid; expected a list or a table"),
    ],
)
def test_a_bad_grid_range_is_one_line(capsys, here, grid, message):
    """A union of a list and a range table failed once per member: a bad ``num`` also
    printed "... is invalid; expected a list" (issue 25: one problem, one line)."""
    (here / "paper.toml").write_text(PAPER.read_text())
    (here / "s.toml").write_text(f'base = "paper.toml"\n[grid]\ngains.KP.x1 = {grid}\n')
    expect(capsys, ["sweep", "s.toml", "--out", "st", "-q"], 2, message)


def test_tune_prints_a_readable_summary_and_json_only_with_json(capsys, here):
    """``tune`` printed its JSON (the matrices included) as its only output (issue 25)."""
    assert main(["tune", "--out", "g.toml", "--samples", "0"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3
    assert re.fullmatch(
        r"tune: lqr design verified on the exact one-step map at 16 poses \(\d+ evaluations\)",
        lines[0],
    )
    assert lines[1] == (  # the paper's gains are unstable at a corner of the grid
        "spectral radius per step: 0.999156 to 1.00655 with the scenario's gains, "
        "0.989788 to 0.994256 with the new ones (target 0.995: met)"
    )
    assert lines[2] == (
        "wrote g.toml (KP and KD, 7 x 7; run, analyze and check take it with --gains)"
    )


def test_analyze_plot_says_what_it_wrote_and_zero_dynamics_plot_is_refused(capsys, here):
    code = main(["analyze", "--plot", "e.png", "--json"])
    cap = capsys.readouterr()
    assert code == 0 and json.loads(cap.out)["stable"] is True  # stdout: the JSON only
    assert cap.err.splitlines() == ["wrote e.png (the eigenvalues of the sampled closed loop)"]
    assert Path("e.png").read_bytes()[:4] == b"\x89PNG"
    expect(
        capsys,
        ["analyze", "--zero-dynamics", "--plot", "z.png"],
        2,
        "Invalid value for '--plot': draws the sampled closed loop's eigenvalues, which "
        "--zero-dynamics does not compute (its eigenvalues are printed, or with --json); drop "
        "one of the two",
    )
    assert not Path("z.png").exists()


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
def test_model_export_to_a_full_device_names_the_file(capsys, here):
    expect(
        capsys,
        ["model", "export", "acroboter_planar", "--mjcf", "/dev/full"],
        2,
        "No space left on device: /dev/full",
    )


# == issue 25: codegen writes only into an empty or an earlier codegen folder ============
def test_codegen_never_replaces_what_it_did_not_write(capsys, here, good):
    """``codegen --out DIR`` overwrote a user's Makefile, README.md or test_controller.c
    and wrote into run folders and sweep stores; now it writes only into a new or empty
    folder or an earlier codegen folder (its manifest servoctc_codegen.json), else one
    line, exit 2, before any work."""
    Path("mine").mkdir()
    Path("mine/Makefile").write_text("all:\n\techo mine\n")
    refused = (
        "codegen: {!r} is not empty and was not written by servoctc codegen (no "
        "servoctc_codegen.json); nothing in it is replaced: choose a new or empty folder, or "
        "an earlier codegen folder"
    )
    expect(capsys, ["codegen", "--out", "mine"], 2, refused.format("mine"))
    assert Path("mine/Makefile").read_text() == "all:\n\techo mine\n"
    d = copy_run(good)  # a run folder
    expect(capsys, ["codegen", "--out", d], 2, refused.format("r"))
    # a new folder, then the same folder again: the second codegen replaces the first
    assert main(["codegen", "--out", "c", "--t-record", "0.1"]) == 0
    man = json.loads(Path("c/servoctc_codegen.json").read_text())
    assert {"Makefile", "README.md", "test_controller.c", "servoctc_params.c"} <= set(man["files"])
    Path("c/servoctc_ctrl.o").write_text("a build product")  # not listed: left alone
    Path("c/servoctc_gen_old_model.c").write_text("")
    man["files"]["servoctc_gen_old_model.c"] = hashlib.sha256(b"").hexdigest()
    Path("c/servoctc_codegen.json").write_text(json.dumps(man))
    assert main(["codegen", "--out", "c", "--t-record", "0.1"]) == 0
    assert Path("c/servoctc_ctrl.o").read_text() == "a build product"
    assert not Path("c/servoctc_gen_old_model.c").exists()  # the earlier codegen's, removed
    capsys.readouterr()
    Path("c/Makefile").write_text(Path("c/Makefile").read_text() + "# my change\n")
    expect(
        capsys,
        ["codegen", "--out", "c"],
        2,
        "codegen: c/Makefile was edited since servoctc codegen wrote it; move your changes "
        "out of the folder or choose another --out (nothing was replaced)",
    )
    assert Path("c/Makefile").read_text().endswith("# my change\n")


# == issue 25: the compile cache repairs itself and says what to do ======================
def _run_in(cache: Path, cwd: Path, *code: str) -> subprocess.CompletedProcess:
    """A short compiled paper run in a fresh process with ``SERVOCTC_CACHE_DIR=cache``
    (``code``: Python run before it, e.g. to make the disk look full)."""
    prog = "\n".join(
        [
            *code,
            "from servoctc.cli import main",
            "raise SystemExit(main(['run', '--t-final', '0.1', '--no-figure', '-q', "
            "'--out', 'o']))",
        ]
    )
    env = {**os.environ, "SERVOCTC_CACHE_DIR": str(cache)}
    return subprocess.run(
        [sys.executable, "-c", prog], cwd=cwd, env=env, capture_output=True, text=True
    )


@pytest.mark.slow
def test_the_compile_cache_rebuilds_a_damaged_entry(tmp_path):
    """A deleted library, a folder in its place, an invalid library whose digest file was
    made to match: each later run rebuilt nothing and exited 2 ("Directory not empty") or
    loaded garbage; now it rebuilds the entry and runs."""
    cache = tmp_path / "cache"
    first = _run_in(cache, tmp_path)
    assert first.returncode == 0, first.stderr
    entries = sorted(cache.glob("servoctc-*"))
    assert entries

    def rows() -> list[list[str]]:  # result.csv without its wall-time column
        lines = [ln.split(",") for ln in (tmp_path / "o" / "result.csv").read_text().splitlines()]
        k = lines[0].index("step_time_s")
        return [ln[:k] + ln[k + 1 :] for ln in lines]

    reference = rows()

    def damage_all(how) -> None:
        for e in entries:
            lib = e / "libservoctc_model.so"
            if lib.is_dir():
                shutil.rmtree(lib)
            else:
                lib.unlink(missing_ok=True)
            how(e, lib)

    def garbage(e: Path, lib: Path) -> None:
        lib.write_bytes(b"not a shared library")
        sha = hashlib.sha256(lib.read_bytes()).hexdigest()
        (e / "libservoctc_model.so.sha256").write_text(sha + "\n")

    for name, how in (
        ("deleted", lambda e, lib: None),
        ("a folder", lambda e, lib: (lib.mkdir(), (lib / "x").write_text("x"))),
        ("garbage with a matching digest", garbage),
    ):
        damage_all(how)
        again = _run_in(cache, tmp_path)
        assert (again.returncode, again.stderr) == (0, ""), name
        assert rows() == reference, name
        for e in entries:
            lib = e / "libservoctc_model.so"
            assert lib.is_file() and lib.read_bytes()[:4] == b"\x7fELF", name


def test_a_cache_dir_that_is_a_file_says_what_to_do(tmp_path):
    (tmp_path / "cachefile").write_text("")
    res = _run_in(tmp_path / "cachefile", tmp_path)
    assert res.returncode == 2
    assert res.stderr.splitlines() == [
        f"{ERR}compiled cache '{tmp_path / 'cachefile'}' (SERVOCTC_CACHE_DIR) is a file, not a "
        "folder; point SERVOCTC_CACHE_DIR at a folder (or unset it for the default), or use "
        "--backend vm"
    ]


def test_a_full_disk_while_building_says_what_to_do(tmp_path):
    full = (
        "import errno, pathlib",
        "real = pathlib.Path.write_text",
        "def write_text(self, *a, **k):",
        "    if '.build-' in str(self):",
        "        raise OSError(errno.ENOSPC, 'No space left on device', str(self))",
        "    return real(self, *a, **k)",
        "pathlib.Path.write_text = write_text",
    )
    res = _run_in(tmp_path / "cache", tmp_path, *full)
    assert res.returncode == 2
    assert res.stderr.splitlines() == [
        f"{ERR}compiled cache '{tmp_path / 'cache'}': No space left on device while building "
        "the model's library; free space there, or point SERVOCTC_CACHE_DIR at a folder on "
        "another disk, or use --backend vm"
    ]
    assert not list((tmp_path / "cache").glob(".build-*"))  # nothing half-built left


def test_animate_refuses_a_frame_rate_no_gif_can_store(capsys, here, good):
    """``animate --fps 0.001`` failed in Pillow with a traceback (a GIF frame delay of
    1000 s does not fit its 16 bits of 1/100 s) (issue 25)."""
    d = copy_run(good)
    expect(
        capsys,
        ["animate", d, "--fps", "0.001"],
        2,
        "animation: fps=0.001 is invalid; expected a number >= 0.1 (one frame per 10 s of "
        "play at the least)",
    )
    assert not (d / "animation.gif").exists()


@pytest.mark.parametrize(
    ("command", "element"),
    [
        (["model", "export", "mass_spring_chain", "--mjcf", "x.xml"], "'spring1' (SpringDamper)"),
        (
            [
                "run",
                str(ROOT / "scenarios" / "mass_spring_chain.toml"),
                "--plant",
                "mujoco",
                "--no-figure",
                "-q",
                "--out",
                "o",
            ],
            "'spring1' (SpringDamper)",
        ),
    ],
)
def test_the_mjcf_export_refuses_a_force_element_by_name(capsys, here, command, element):
    """The export dropped the chain's springs and exited 0; the MuJoCo plant then
    'succeeded' with a 1000-mm error (issue 25). Refused, naming the element."""
    pytest.importorskip("mujoco")
    expect(
        capsys,
        command,
        2,
        f"MJCF export: force element {element} is not supported; MuJoCo would simulate the "
        "model without it (use the Baumgarte plant)",
    )
    assert not Path("x.xml").exists() and not Path("o").exists()


def test_a_sweep_counts_the_cases_whose_cables_would_push(capsys, here):
    """The store has a pushing_cables column and the sweep says how many cases have one,
    even with -q (issue 25); the bounded base scenario has none."""
    (here / "paper.toml").write_text(PAPER.read_text())
    (here / "s.toml").write_text(
        'base = "paper.toml"\n[fixed]\nt_final = 4.5\n[grid]\ngains.KP.x1 = [100.0, 150.0]\n'
    )
    code, lines = cli(capsys, "sweep", "s.toml", "--out", "st", "--executor", "serial", "-q")
    assert code == 0
    assert lines == [
        "warning: in 2 of 2 completed cases a cable would have to push (negative tension; "
        "column pushing_cables of the store): the plant was given the computed tension; bound "
        'it with the bounded step solver (solver = "bounded" and [input_limits] min_tension)'
    ]
    from servoctc.sweep import SweepStore

    df = SweepStore.open("st").read()
    assert df["pushing_cables"].tolist() == [3, 3]  # F_1, F_2 and F_3 at t = 4 s
    (here / "b.toml").write_text((ROOT / "scenarios" / "paper_bounded.toml").read_text())
    (here / "sb.toml").write_text(
        'base = "b.toml"\n[fixed]\nt_final = 4.5\n[grid]\ngains.KP.x1 = [100.0, 150.0]\n'
    )
    assert cli(capsys, "sweep", "sb.toml", "--out", "sb", "--executor", "serial", "-q") == (0, [])
    assert SweepStore.open("sb").read()["pushing_cables"].tolist() == [0, 0]


# == issue 25: bounds at the file boundary, one line naming the key ======================
def _scenario(name: str) -> str:
    """The shipped scenario ``name`` copied into the working folder (messages name it
    relatively)."""
    Path(f"{name}.toml").write_text((ROOT / "scenarios" / f"{name}.toml").read_text())
    return f"{name}.toml"


BOUNDED_MAGNITUDES = [
    # soft weights and levels whose effective weight underflowed to 0 (z_SU fell 77 m)
    (
        "servo_constraints.z_SU.level=100",
        "servo_constraints.z_SU.level = 100 is invalid; expected an integer from 1 to 10",
    ),
    (
        "servo_constraints.z_SU.weight=1e-320",
        "servo_constraints.z_SU.weight = 1e-320 is invalid; expected a number from 1e-12 to 1e+12",
    ),
    # huge values: overflow warnings and misleading numerical messages before
    (
        "servo_constraints.z_SU.weight=1e308",
        "servo_constraints.z_SU.weight = 1e+308 is invalid; expected a number from 1e-12 to 1e+12",
    ),
    ("bounded.epsilon=1e300", "bounded.epsilon = 1e+300 is invalid; expected a number from 0 to 1"),
    (
        "bounded.input_weights.F_1=1e300",
        "bounded.input_weights.F_1 = 1e+300 is invalid; expected a number from 0 to 1e+06",
    ),
    (
        "input_limits.min_tension=1e300",
        "input_limits.min_tension = 1e+300 is invalid; expected a number from -1e+09 to 1e+09",
    ),
    (
        "bounded.level_ratio=1e-310",
        "bounded.level_ratio = 1e-310 is invalid; expected a number from 1 to 1e+08",
    ),
    (
        "bounded.u_ref.F_2=-1e12",
        "bounded.u_ref.F_2 = -1000000000000.0 is invalid; expected a number from -1e+09 to 1e+09",
    ),
    (
        "bounded.step_tol=1.0",
        "bounded.step_tol = 1.0 is invalid; expected a number > 0 and <= 0.001",
    ),
]


@pytest.mark.parametrize(("override", "message"), BOUNDED_MAGNITUDES)
def test_bounded_solver_numbers_are_bounded_at_the_file(capsys, here, override, message):
    s = _scenario("paper_bounded")
    args = ["run", s, "--set", override, "--no-figure", "-q", "--out", "x"]
    expect(capsys, args, 2, f"{s}: {message}")
    assert not Path("x").exists()


def test_every_effective_soft_weight_is_a_normal_number():
    """In code too: the levels and weights in their ranges, and the effective weight
    ``weight * level_ratio^-(level - 1) / h^4`` a normal positive float (here a step of
    1e60 s makes it 1e-324: 0)."""
    from servoctc.solvers import Bounded

    soft = {"z_SU": {"level": 10, "weight": 1e-12}}
    assert Bounded(priorities=soft, level_ratio=1e8, h=0.01).priorities == (("z_SU", 10, 1e-12),)
    with pytest.raises(ConfigError) as exc:
        Bounded(priorities=soft, level_ratio=1e8, h=1e60)
    assert str(exc.value) == (
        "Bounded: the effective weight of soft servo-constraint 'z_SU', weight * "
        "level_ratio^-(level - 1) / h^4 = 1e-12 * 1e+08^-9 / 1e+60^4 = 0, is not a normal "
        "positive number (the constraint would be ignored or swamp the QP); give it a larger "
        "weight or a lower level, or a smaller level_ratio"
    )
    for kwargs, message in (
        (
            {"priorities": {"z_SU": {"level": 11, "weight": 1.0}}},
            "Bounded: priorities['z_SU']={'level': 11, 'weight': 1.0} is invalid; the level "
            "must be an integer from 1 to 10 (1 = most important)",
        ),
        (
            {"priorities": {"z_SU": {"level": 1, "weight": 1e-320}}},
            "Bounded: priorities['z_SU'].weight=1e-320 is invalid; expected a number from "
            "1e-12 to 1e+12",
        ),
        ({"epsilon": 2.0}, "Bounded: epsilon=2.0 is invalid; expected a number from 0 to 1"),
        (
            {"lower": {"F_1": 1e300}},
            "Bounded: lower['F_1']=1e+300 is invalid; expected a number from -1e+09 to 1e+09",
        ),
    ):
        with pytest.raises(ConfigError) as exc:
            Bounded(**kwargs)
        assert str(exc.value) == message


def test_the_work_bounds_are_one_table():
    """Every option that sets work reads its bound from WORK_BOUNDS: the public constants
    are its entries, and the MuJoCo plant (unbounded: 2,000,000 substeps hung) refuses
    what the Baumgarte plant's integrator refuses."""
    from servoctc._core.bounds import WORK_BOUNDS
    from servoctc.output.animation import MAX_DPI, MIN_DPI
    from servoctc.output.scene import MAX_FRAMES
    from servoctc.simulation.simulate import MAX_STEPS
    from servoctc.solvers.integrators import MAX_SUBSTEPS
    from servoctc.solvers.newton import MAX_NEWTON_ITER
    from servoctc.sweep.spec import MAX_CASES
    from servoctc.trajectories import SMOOTHSTEP_MAX_ORDER

    high = {k: b.high for k, b in WORK_BOUNDS.items()}
    assert (MAX_SUBSTEPS, MAX_NEWTON_ITER, MAX_STEPS, MAX_CASES, MAX_FRAMES) == (
        high["substeps"],
        high["newton.max_iter"],
        high["steps"],
        high["sweep.cases"],
        high["animation.frames"],
    )
    assert (SMOOTHSTEP_MAX_ORDER, MIN_DPI, MAX_DPI) == (
        high["smoothstep.order"],
        WORK_BOUNDS["animation.dpi"].low,
        high["animation.dpi"],
    )
    from servoctc.inversion import InversionOptions
    from servoctc.scenario.scenario import Scenario  # noqa: F401 - the scenario's own check

    with pytest.raises(ConfigError) as exc:
        InversionOptions(max_iter=1001)
    assert str(exc.value) == (
        "InversionOptions: max_iter=1001 is invalid; expected an integer from 1 to 1000"
    )
    pytest.importorskip("mujoco")
    from servoctc.cases.crane import scenario
    from servoctc.plants import MujocoPlant

    with pytest.raises(ConfigError) as exc:
        MujocoPlant(scenario().model, substeps=2_000_000)
    assert str(exc.value) == (
        "MujocoPlant: substeps=2000000 is invalid; expected an integer from 1 to 1000"
    )


@pytest.mark.parametrize("plant", ["mujoco", "baumgarte"])
def test_plant_substeps_are_bounded_at_the_file(capsys, here, plant):
    """``--plant mujoco --set plant.substeps=2000000`` hung with no output."""
    s = _scenario("crane")
    args = ["run", s, "--plant", plant, "--set", "plant.substeps=2000000", "-q", "--out", "x"]
    expect(
        capsys,
        args,
        2,
        f"{s}: plant.substeps = 2000000 is invalid; expected an integer from 1 to 1000",
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["tune", "--levels", "100", "--out", "g.toml"],
            "pose grid: levels=100 for 4 varying outputs and samples=7 make 1e+08 poses, more "
            "than 10000; choose fewer levels or samples",
        ),
        (
            ["tune", "--method", "diagonal", "--sweeps", "1000", "--out", "g.toml"],
            "tune: sweeps=1000 is invalid; expected an integer from 1 to 100",
        ),
    ],
)
def test_tune_work_is_bounded_before_any(capsys, here, args, message):
    expect(capsys, args, 2, message)
    assert not Path("g.toml").exists()


# == issue 25: states against the elements' conventions ==================================
@pytest.mark.parametrize("key", ["q0", "qd0"])
def test_a_negative_rope_length_is_refused(capsys, here, key):
    """``|C - L|^2 = (r beta)^2`` holds for beta = -40 too: the run ran with a rope of
    -4 m. The winch says its drum angle is positive; the scenario checks its states."""
    s = _scenario("crane_winch")
    expect(
        capsys,
        ["run", s, "--set", f"initial_state.{key}.beta=-40", "-q", "--out", "x"],
        2,
        f"{s}: initial_state {key}: beta = -40 is invalid; expected beta > 0 for Winch "
        "'hoist' (the rope from C to L is radius * beta = 0.1 m * beta long; its squared "
        "constraint would also hold for a negative length)",
    )


@pytest.mark.parametrize(
    "command", [["run", "-q", "--out", "x"], ["check"], ["analyze"], ["codegen", "--out", "c"]]
)
def test_a_crane_starting_with_zero_cable_length_names_the_cable(capsys, here, command):
    """NaN in H(q0) (the cable's direction of a zero length) gave an lstsq traceback."""
    text = Path(_scenario("crane")).read_text()
    for old, new in (
        ("zL = -2.0 }", "zL = 0.0 }"),
        ("start = -2.0, rise = 0.5", "start = 0.0, rise = -0.5"),
    ):
        assert old in text
        text = text.replace(old, new)
    Path("z.toml").write_text(text)
    expect(
        capsys,
        [command[0], "z.toml", *command[1:]],
        2,
        "z.toml: initial_state q0: input 'T' (Cable) is undefined at this pose: its column of "
        "H(q) is nan (its ends C and L coincide: a cable of zero length has no direction); "
        "start where it is defined",
    )
    assert not Path("x").exists() and not Path("c").exists()


def test_a_spring_of_zero_length_is_named_in_code():
    """The same check in the API (``simulate`` checks q0 with it): the chain's spring of
    zero length has no direction."""
    from servoctc._core.errors import ModelError
    from servoctc.cases.mass_spring_chain import scenario

    md = scenario().model
    with pytest.raises(ModelError) as exc:
        md.check_state([0.5, 0.5], label="q")
    assert str(exc.value) == (
        "q: force 'spring1' (SpringDamper) is undefined at this pose: its term of Q_f(q, 0) "
        "is nan (its ends P1 and P2 coincide: no direction); start where it is defined"
    )
    md.check_state([0.5, 1.5])  # any other pose is one


# == issue 25: tracebacks removed ========================================================
def test_tune_refuses_an_lqr_design_the_controller_cannot_realise(capsys, here):
    """``tune scenarios/crane_winch.toml`` (a shipped scenario) ended in a 'Singular
    matrix' traceback: at rest the trolley's motion is the task's internal motion and the
    trolley force drives it directly, so [H, -Phi_q^T, -M V] is singular."""
    for name in ("crane_winch", "crane", "mass_spring_chain"):
        expect(
            capsys,
            ["tune", _scenario(name), "--out", "g.toml"],
            2,
            "tune: the LQR design cannot be realised through the servo-constraint controller "
            f"on model {name!r}: at the start, middle and final poses [H, -Phi_q^T, -M V] is "
            "singular (an input drives the task's internal motion V directly, so the "
            "controller's answer to a PD force is not unique); use method='diagonal' "
            "(servoctc tune --method diagonal)",
        )
    assert not Path("g.toml").exists()


@pytest.mark.parametrize(
    ("name", "guess", "equilibrium"),
    [
        # the load hangs under the cart: xc = xL = 2 m, zL = -1.5 m
        ("crane", None, {"xc": 2.0, "xL": 2.0, "zL": -1.5}),
        ("crane", "xc=2", {"xc": 2.0, "xL": 2.0, "zL": -1.5}),
        # no gravity, no force: the spring at its rest length 1 m
        ("mass_spring_chain", None, {"x1": 1.0, "x2": 2.0}),
    ],
)
def test_the_static_balance_of_a_reachable_pose_is_found(capsys, here, name, guess, equilibrium):
    """``analyze --pose final`` said "no static balance found" (residual 49.1, or nan):
    the projected guess moved the load, not the cart (or shrank the spring to zero); the
    balance is now followed along the task from the guess's own pose, or from a guess."""
    args = ["analyze", _scenario(name), "--pose", "final", "--json"]
    assert main([*args, *(["--guess", guess] if guess else [])]) == 0
    got = json.loads(capsys.readouterr().out)["equilibrium"]
    assert got.keys() == equilibrium.keys()
    np.testing.assert_allclose(list(got.values()), list(equilibrium.values()), atol=1e-9)


@pytest.mark.parametrize(
    ("guess", "message"),
    [
        (
            "xq=2",
            "'xq=2' is invalid; expected COORDINATE=VALUE with a coordinate of ['xc', 'xL', 'zL']",
        ),
        ("xc=inf", "'xc=inf' is invalid; expected a finite number for xc"),
    ],
)
def test_a_bad_guess_is_one_line(capsys, here, guess, message):
    expect(
        capsys,
        ["analyze", _scenario("crane"), "--guess", guess],
        2,
        f"Invalid value for '--guess': {message}",
    )


@pytest.mark.parametrize("kind", ["planar", "spatial"])
def test_a_body_whose_mass_matrix_overflows_is_one_line(capsys, here, kind):
    """``model show`` of a body with a centre of mass at 1e300 m: an eigvalsh
    traceback ("Eigenvalues did not converge")."""
    lib = ROOT / "src" / "servoctc" / "model" / "library"
    file, key, owner, com = {
        "planar": ("acroboter_planar", "bodies.SU", "RigidBody2D", [0.2, 0.05]),
        "spatial": ("acroboter_spatial", "spatial_bodies.SU", "RigidBody3D", [0.0, 0.0, -0.05]),
    }[kind]
    text, huge = (lib / f"{file}.toml").read_text(), [1e300, *com[1:]]
    assert f"com = {com}" in text
    Path("m.toml").write_text(text.replace(f"com = {com}", f"com = {huge}"))
    expect(
        capsys,
        ["model", "show", "m.toml"],
        2,
        f"m.toml: {key}: {owner} 'SU': the mass matrix overflows (com = {huge} m: m |x_C|^2 "
        "and the like are not finite numbers); expected a centre of mass and local points "
        "near the body (m)",
    )


# == issue 25: one problem, one line =====================================================
@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            ["--set", "input_limits.upper.F_1=-10"],  # printed twice (the solver's copy)
            "input_limits: the bounds of input 'F_1' are infeasible: lower 5 N > upper -10 N",
        ),
        (
            ["--set", "servo_constraints.x_SU={level = 1, weight = -1.0}"],
            "servo_constraints.x_SU.weight = -1.0 is invalid; expected a number from 1e-12 to "
            "1e+12",
        ),
        (  # reported under servo_constraints, without the file's key
            ["--set", 'bounded.redundant=["F_1", "F_1"]'],
            "bounded.redundant = ['F_1', 'F_1'] is invalid; expected distinct input names",
        ),
        (  # no file, no key: "Bounded: the model has 5 inputs for 5 servo-constraints..."
            ["--set", 'bounded.redundant=["F_1"]'],
            "bounded.redundant = ['F_1'] is invalid; expected 0 input name(s): the model has 5 "
            "inputs for 5 servo-constraints, so there is no redundant direction to parametrise",
        ),
    ],
)
def test_a_bounded_solver_problem_is_one_line_under_its_key(capsys, here, edit, message):
    s = _scenario("paper_bounded")
    expect(capsys, ["run", s, *edit, "-q", "--out", "x"], 2, f"{s}: {message}")


def test_a_redundant_choice_that_makes_the_step_singular_names_redundant(capsys, here):
    """Both fans of one pair fixed leave that pair's opposed thrust free: the step was
    singular, the QP's Hessian not definite, and the run ended in a Cholesky traceback."""
    s = _scenario("spatial_6fans")
    _scenario("spatial_gains")  # the gains file it names
    why = (
        "makes the step singular: with the increments of these inputs fixed, a combination "
        "of the other inputs whose forces cancel (H(q) du = 0) is left free; name inputs "
        "that fix every such combination, e.g. ['F_T1m', 'F_T2m', 'F_T3m'] (the inputs whose "
        "forces repeat an earlier input's)"
    )
    bad = ["F_T1p", "F_T1m", "F_T2m"]
    expect(
        capsys,
        ["run", s, "--set", f"bounded.redundant={json.dumps(bad)}", "-q", "--out", "x"],
        2,
        f"{s}: bounded.redundant = {bad!r} is invalid; it {why}",
    )
    from servoctc import ServoConstraintCTC
    from servoctc.scenario.files import load_scenario
    from servoctc.solvers import Bounded

    sc = load_scenario(s)
    with pytest.raises(ConfigError) as exc:
        ServoConstraintCTC(sc.model, sc.KP, sc.KD, sc.h, solver=Bounded(redundant=tuple(bad)))
    assert str(exc.value) == f"Bounded: redundant={bad!r} {why}"
    ServoConstraintCTC(
        sc.model, sc.KP, sc.KD, sc.h, solver=Bounded(redundant=("F_T1p", "F_T2m", "F_T3p"))
    )


def test_a_qp_without_a_definite_hessian_is_a_singular_step():
    from servoctc.solvers.qp import dual_active_set

    r = dual_active_set(
        np.array([[1.0, 0.0], [0.0, -1.0]]), np.zeros(2), np.zeros((2, 0)), np.zeros(0)
    )
    assert r.status == "singular"


# == issue 25: the right words ===========================================================
def test_a_model_file_that_is_a_folder_is_called_a_folder(capsys, here):
    Path("mf").mkdir()
    text = Path(_scenario("crane")).read_text().replace('name = "crane"  ', 'file = "mf"  ', 1)
    assert 'file = "mf"' in text
    Path("c.toml").write_text(text)
    expect(
        capsys,
        ["check", "c.toml"],
        2,
        "c.toml: model.file = 'mf' is invalid; expected a model file (TOML, see "
        "docs/models.md); mf is a folder",
    )


def test_phases_beyond_the_files_own_end_are_refused(capsys, here):
    """A file whose phases end after its own t_final is refused; a shorter --t-final on the
    command line cuts them (the resolved scenario.toml holds the cut phases and runs)."""
    text = Path(_scenario("crane")).read_text()
    Path("p.toml").write_text(text.replace("phases = [0.0, 0.5, 4.5]", "phases = [0.0, 0.5, 7.5]"))
    expect(
        capsys,
        ["run", "p.toml", "-q", "--out", "x"],
        2,
        "p.toml: phases = [0.0, 0.5, 7.5] is invalid; expected boundaries <= t_final = 6 s "
        "(the run ends there; a shorter --t-final on the command line cuts the phases)",
    )
    assert main(["run", "crane.toml", "--t-final", "0.3", "--no-figure", "-q", "--out", "y"]) == 0
    assert json.loads(Path("y/result.json").read_text())["scenario"]["phases"] == [0.0]
    assert main(["run", "y/scenario.toml", "--no-figure", "-q", "--out", "z"]) == 0

    def rows(d: str) -> list[list[str]]:  # result.csv without its wall-time column
        lines = [ln.split(",") for ln in Path(d, "result.csv").read_text().splitlines()]
        k = lines[0].index("step_time_s")
        return [ln[:k] + ln[k + 1 :] for ln in lines]

    assert rows("y") == rows("z") and len(rows("y")) == 32  # the header and 31 steps


@pytest.mark.parametrize("bad", BAD_NAMES)
def test_spatial_body_point_names_are_identifiers(capsys, here, bad):
    lib = ROOT / "src" / "servoctc" / "model" / "library"
    text = (lib / "acroboter_spatial.toml").read_text()
    assert "T1 = [0.125" in text
    Path("m.toml").write_text(text.replace("T1 = [0.125", f"{json.dumps(bad)} = [0.125", 1))
    expect(
        capsys,
        ["model", "show", "m.toml"],
        2,
        f"m.toml: spatial_bodies.SU.local_points.{bad}: name {bad!r} {IDENT}",
    )


def test_a_released_soft_constraint_is_reported_in_its_unit(capsys, tmp_path):
    """``bound active`` / ``soft servo-constraint released`` lines: the worst error in the
    output's own unit (it was a bare number in m)."""
    bounded = ROOT / "scenarios" / "paper_bounded.toml"
    assert main(["run", str(bounded), "--t-final", "4.5", "--no-figure", "--out",
                 str(tmp_path / "b")]) == 0  # fmt: skip
    out = " ".join(capsys.readouterr().out.split())
    assert (
        "soft servo-constraint released: z_SU for 7 steps, t in [4.01, 4.08] s, max |g - p| "
        "1.46 mm at t = 4.02 s"
    ) in out


@pytest.mark.parametrize(
    ("key", "message"),
    [
        ("KP", "paper.toml: gains.KP.x1 = nan is invalid; expected a finite number"),
        ("q0", "paper.toml: initial_state.q0.x1 = nan is invalid; expected a finite number"),
    ],
)
def test_a_nan_in_a_gains_table_or_an_initial_state_is_one_line(capsys, here, key, message):
    """A NaN printed a second, wrong line ("expected a number or a list") (issue 25)."""
    lines = PAPER.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith(f"{key} = {{ x1 = "))
    lines[k] = re.sub(r"x1 = [-0-9.]+", "x1 = nan", lines[k], count=1)
    Path("paper.toml").write_text("\n".join(lines) + "\n")
    expect(capsys, ["run", "paper.toml", "--no-figure", "-q", "--out", "o"], 2, message)
