"""The release: the sdist and wheel build, and the wheel works installed, not editable.

The wheel is installed into a new virtual environment outside the checkout. Its
dependencies are those of the development environment, reached through a ``.pth`` file
that names the development environment's ``site-packages``: Python adds a directory a
``.pth`` file lists to ``sys.path`` but does not process the ``.pth`` files inside it, so
the editable install's finder (which would put ``src/`` on the path) stays inactive.
``import servoctc`` there resolves to the installed wheel (checked), and a package data
file missing from the wheel (C runtime, built-in model or scenario files, report
templates) fails one of the commands run from it.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from pathlib import Path

import numpy as np
import pytest

import servoctc
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.model.library import builtin_models
from servoctc.scenario.library import builtin_scenarios

ROOT = Path(__file__).resolve().parents[1]

#: package data the wheel must carry (globs inside the package)
PACKAGE_DATA = (
    "backends/compiled/runtime/*.c",
    "backends/compiled/runtime/*.h",
    "backends/compiled/runtime/*.in",
    "model/library/*.toml",
    "scenario/library/*.toml",
    "output/templates/*",
    "fmu/c/*",
)


def _run(args, **kwargs) -> subprocess.CompletedProcess:
    p = subprocess.run(args, capture_output=True, text=True, timeout=600, **kwargs)
    assert p.returncode == 0, f"{args} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}"
    return p


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Path:
    """``python -m build``: the sdist, and the wheel built from it."""
    out = tmp_path_factory.mktemp("dist")
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out), str(ROOT)])
    return out


@pytest.fixture(scope="module")
def wheel(dist) -> Path:
    (path,) = dist.glob("servoctc-*-py3-none-any.whl")
    return path


@pytest.mark.slow
def test_wheel_and_sdist_carry_the_package_data(dist, wheel):
    src = ROOT / "src" / "servoctc"
    expected = {
        f"servoctc/{p.relative_to(src).as_posix()}" for g in PACKAGE_DATA for p in src.glob(g)
    }
    assert len(expected) >= 19  # 3 C sources and headers, 5 .in files, 8 TOML, 3 report files
    names = set(zipfile.ZipFile(wheel).namelist())
    assert expected <= names, sorted(expected - names)
    assert not [n for n in names if n.endswith((".so", ".pyc", ".o"))]
    assert wheel.name == f"servoctc-{servoctc.__version__}-py3-none-any.whl"
    (sdist,) = dist.glob("servoctc-*.tar.gz")
    assert sdist.name == f"servoctc-{servoctc.__version__}.tar.gz"
    with tarfile.open(sdist) as tar:
        members = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    assert {f"src/{n}" for n in expected} <= members
    assert {"CHANGELOG.md", "README.md", "docs/conf.py", "examples/01_paper_planar.py"} <= members
    assert not [n for n in members if n.startswith(("docs/_build", "docs/gallery", ".venv"))]


def _fresh_venv(root: Path, wheel: Path) -> Path:
    """A new venv with the wheel installed (no deps) and the dev venv's dependencies on
    its path; returns its ``bin`` folder."""
    venv = root / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    py = venv / "bin" / "python"
    purelib = _run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
    site = Path(purelib.stdout.strip())
    (site / "servoctc_test_dev_dependencies.pth").write_text(
        sysconfig.get_paths()["purelib"] + "\n"
    )
    pip = [sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index"]
    _run([*pip, "--quiet", str(wheel)])
    return venv / "bin"


@pytest.mark.slow
def test_installed_wheel_runs_outside_the_checkout(tmp_path, wheel):
    bin_ = _fresh_venv(tmp_path, wheel)
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env |= {
        "PATH": f"{bin_}{os.pathsep}{env.get('PATH', '')}",
        "SERVOCTC_CACHE_DIR": str(tmp_path / "cache"),  # the compiled run compiles anew
        "MPLBACKEND": "Agg",
    }

    def run(*args: str) -> subprocess.CompletedProcess:
        return _run(list(args), cwd=work, env=env)

    where = run(str(bin_ / "python"), "-c", "import servoctc; print(servoctc.__file__)")
    installed = Path(where.stdout.strip()).resolve()
    assert installed.is_relative_to(bin_.parent.resolve()), installed
    assert not installed.is_relative_to(ROOT)

    servoctc_cli = str(bin_ / "servoctc")
    assert run(servoctc_cli, "--version").stdout.startswith(f"servoctc {servoctc.__version__}\n")

    # the built-in paper scenario (package data: scenario and model files) on the VM
    run(servoctc_cli, "run", "--t-final", "0.5", "--backend", "vm", "--out", "paper")
    with open(work / "paper" / "result.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 51
    # the same numbers as the checkout's own run
    ref = paper_scenario().replace(t_final=0.5, backend="vm")
    res = ref.run()
    q_wheel = np.array([[float(r[f"q_{c}"]) for c in ref.model.coordinates] for r in rows])
    np.testing.assert_allclose(q_wheel, res.q, rtol=0, atol=1e-12)

    # the report (package data: templates)
    run(servoctc_cli, "report", "paper")
    html = (work / "paper" / "report.html").read_text()
    assert "<html" in html and len(html) > 10_000

    # one compiled run, compiled from the wheel's C runtime: the crane built-in
    crane = run(
        str(bin_ / "python"),
        "-c",
        "from servoctc.scenario.library import builtin_scenario_path as p; print(p('crane'))",
    ).stdout.strip()
    assert Path(crane).resolve().is_relative_to(bin_.parent.resolve())
    # the built-ins are found by globbing the installed folders: the checkout's
    listed = run(
        str(bin_ / "python"),
        "-c",
        "from servoctc.model.library import builtin_models as m\n"
        "from servoctc.scenario.library import builtin_scenarios as s\n"
        "print(' '.join(m())); print(' '.join(s()))",
    ).stdout.split("\n")
    assert listed[:2] == [" ".join(builtin_models()), " ".join(builtin_scenarios())]
    assert {"crane", "acroboter_planar"} < set(builtin_models())
    assert {"crane", "paper", "spatial"} < set(builtin_scenarios())
    run(servoctc_cli, "run", crane, "--t-final", "0.5", "--backend", "compiled", "--out", "crane")
    info = (work / "crane" / "result.json").read_text()
    assert '"backend": "compiled"' in info
    assert any((tmp_path / "cache").rglob("*.so"))  # built now, not found in a cache

    # codegen (package data: the runtime and the standalone templates), then its C test
    run(servoctc_cli, "codegen", "--out", "c", "--t-record", "0.5")
    make = run("make", "-C", str(work / "c"), "test")
    assert "error" not in make.stderr.lower()

    # export fmu (package data: the FMU's fixed C), validated by fmpy
    run(servoctc_cli, "export", "fmu", "--out", "paper.fmu")
    check = "from fmpy.validation import validate_fmu; print(validate_fmu('paper.fmu'))"
    assert run(str(bin_ / "python"), "-c", check).stdout.strip() == "[]"
