"""Documentation examples run: the README's Python blocks and the modules' doctests."""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

import servoctc.scenario.overrides
import servoctc.trajectories.profiles
import servoctc.trajectories.reference
import servoctc.trajectories.tables

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))


def python_blocks(path: Path = README):
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


def test_readme_examples_run(tmp_path, monkeypatch):
    """The blocks run in order in one namespace, as a reader would paste them."""
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for k, block in enumerate(python_blocks()):
        exec(compile(block, f"README.md block {k}", "exec"), namespace)
    assert namespace["loop"].steps == 100


@pytest.mark.parametrize("path", DOCS, ids=[p.name for p in DOCS])
def test_docs_examples_run(path, tmp_path, monkeypatch):
    """Each page under docs/ runs on its own, its blocks in order in one namespace."""
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for k, block in enumerate(python_blocks(path)):
        exec(compile(block, f"{path.name} block {k}", "exec"), namespace)


def test_readme_has_examples():
    assert len(python_blocks()) >= 2


@pytest.mark.parametrize(
    "module",
    [
        servoctc.trajectories.profiles,
        servoctc.trajectories.reference,
        servoctc.trajectories.tables,
        servoctc.scenario.overrides,
    ],
)
def test_doctests(module):
    failed, attempted = doctest.testmod(module)
    assert attempted > 0 and failed == 0
