"""The command line: a successful run writes its files; user errors give one line and code 2."""

from __future__ import annotations

import json
import re

import pytest

from tests.helpers import servoctc


def test_run_writes_results_and_summary(tmp_path):
    out = tmp_path / "paper"
    p = servoctc("run", "--t-final", "2.5", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert {f.name for f in out.iterdir()} == {
        "result.csv",
        "result.json",
        "result.nc",
        "scenario.toml",
        "figure3.png",
    }
    js = json.loads((out / "result.json").read_text())
    assert js["scenario"]["t_final"] == 2.5 and js["summary"]["steps"] == 250
    assert "(2,2.5]" in js["summary"]["servo_error_max"]["x_SU"]
    assert "max constraint violation" in p.stdout and "z_SU" in p.stdout
    assert (out / "result.csv").read_text().count("\n") == 252  # header + 251 rows


def test_finite_difference_option_gives_the_same_inputs(tmp_path):
    import pandas as pd

    a = servoctc("run", "--t-final", "0.5", "--out", str(tmp_path / "a"), "-q", "--no-figure")
    b = servoctc(
        "run",
        "--t-final",
        "0.5",
        "--out",
        str(tmp_path / "b"),
        "-q",
        "--no-figure",
        "--jacobian",
        "finite-difference",
    )
    assert a.returncode == b.returncode == 0
    ua = pd.read_csv(tmp_path / "a" / "result.csv").filter(like="u_").to_numpy()
    ub = pd.read_csv(tmp_path / "b" / "result.csv").filter(like="u_").to_numpy()
    assert abs(ua - ub).max() < 1e-6


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--dt", "-1"], "Invalid value for '--dt'"),
        (["--dt", "abc"], "Invalid value for '--dt'"),
        (["--jacobian", "broyden"], "Invalid value for '--jacobian'"),
        (["--t-final", "0"], "Invalid value for '--t-final'"),
        (["--t-final", "6.005"], "is not a whole number of control steps"),
        (["--max-iter", "0"], "Invalid value for '--max-iter'"),
        (["--inertia-about", "P4"], "Invalid value for '--inertia-about'"),
        (["--bogus"], "No such option: --bogus"),
    ],
)
def test_bad_options_give_one_line_and_exit_code_2(tmp_path, args, message):
    p = servoctc("run", "--out", str(tmp_path / "x"), *args)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("servoctc: error: ") and message in lines[0]
    assert "Traceback" not in p.stderr + p.stdout


def test_out_must_be_a_folder(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    p = servoctc("run", "--out", str(f))
    assert p.returncode == 2
    assert p.stderr.strip() == (
        f"servoctc: error: Invalid value for '--out': '{f}' is a file; expected a folder"
    )


def test_failed_run_is_one_line_with_exit_code_1(tmp_path):
    p = servoctc(
        "run", "--out", str(tmp_path / "x"), "--inertia-about", "first_point", "--t-final", "2"
    )
    assert p.returncode == 1
    lines = p.stderr.strip().splitlines()
    # The literal-inertia loop grows by about 16x per 0.03 s from t = 0.1 s, seeded by
    # round-off only, so the CPU decides when Newton gives up: 0.46 s (compiled) on one
    # Intel Xeon, 1.13 s on one AMD EPYC (the VM: 0.46-0.48 s on both).
    assert len(lines) == 1 and re.search(r"at t = [01]\.\d+ s", lines[0]), lines
    assert "the closed loop diverged before this step" in lines[0]
    assert not (tmp_path / "x" / "result.csv").exists()  # no result is written for a failure


def test_unknown_command_and_version():
    p = servoctc("fly")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
    v = servoctc("--version")
    assert v.returncode == 0 and v.stdout.startswith("servoctc ")


def test_version_names_casadi_and_the_compiler(monkeypatch):
    """`--version`: the one version of _version.py, CasADi's, and the compiler the compiled
    backend would use (or that none was found)."""
    import casadi

    import servoctc as sc
    from servoctc.backends.compiled import find_compiler

    lines = servoctc("--version").stdout.splitlines()
    assert lines[0] == f"servoctc {sc.__version__}"
    assert lines[1] == f"casadi {casadi.__version__}"
    cc = find_compiler()
    assert lines[2].startswith(f"C compiler {cc} (") if cc else "none found" in lines[2]
    monkeypatch.setenv("CC", "no-such-compiler-servoctc")
    assert "C compiler none found" in servoctc("--version").stdout


def test_help_shows_units_and_bare_command_prints_help():
    h = servoctc("run", "--help")
    assert h.returncode == 0 and "Final time, s." in h.stdout
    bare = servoctc()
    assert bare.returncode == 2 and "Usage" in bare.stdout + bare.stderr
    assert "error" not in bare.stderr


def test_input_table_prints_round_off_at_a_zero_bound_as_zero():
    from servoctc.cli.run import force_text

    assert [force_text(x) for x in (-1e-12, -0.004, 0.0, -0.005001, 11.784, -106.42)] == [
        "0.00",
        "0.00",
        "0.00",
        "-0.01",
        "11.78",
        "-106.42",
    ]
