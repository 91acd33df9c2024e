"""The documentation site's generated pages: one per CLI command, every module once.

The site itself is built by ``make test`` with warnings as errors (``sphinx-build -W``);
these tests check what the generators give it.
"""

from __future__ import annotations

import pkgutil
import sys
from pathlib import Path

import typer

import servoctc
from servoctc.cli import app

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))

import servoctc_docs  # noqa: E402


def _leaf_commands(group, prefix=()):
    for name, cmd in group.commands.items():
        if hasattr(cmd, "commands"):
            yield from _leaf_commands(cmd, (*prefix, name))
        else:
            yield (*prefix, name), cmd


def test_one_cli_page_per_command_with_every_option(tmp_path):
    pages = servoctc_docs.cli_pages(tmp_path)
    root = typer.main.get_command(app)
    commands = dict(_leaf_commands(root))
    assert sorted(pages) == sorted("-".join(words) for words in commands)
    assert {"run", "codegen", "report", "sweep", "sweep-report", "model-show"} <= set(pages)
    for words, cmd in commands.items():
        text = (tmp_path / f"{'-'.join(words)}.md").read_text()
        assert text.startswith(f"# `servoctc {' '.join(words)}`")
        for param in cmd.params:
            for opt in getattr(param, "opts", []):
                if opt.startswith("-"):
                    assert f"{opt}" in text, (words, opt)
    index = (tmp_path / "index.md").read_text()
    assert "--version" in index and all(f"({p}.md)" in index for p in pages)


def test_api_pages_document_every_module_and_each_object_once(tmp_path):
    pages = servoctc_docs.api_pages(tmp_path)
    text = {p: (tmp_path / f"{p}.md").read_text() for p in pages}
    documented = [
        line.split("::", 1)[1].strip()
        for t in text.values()
        for line in t.splitlines()
        if line.startswith(".. automodule::")
    ]
    assert len(documented) == len(set(documented))
    aliases = servoctc_docs.deprecated_aliases()
    expected = {
        m.name
        for m in pkgutil.walk_packages(servoctc.__path__, "servoctc.")
        if m.name not in aliases
        and m.name != "servoctc.__main__"
        and not m.name.startswith("servoctc.cli.")
    } | {"servoctc.cli._app"}
    assert expected - {"servoctc.cli"} <= set(documented) | {"servoctc.cli"}
    assert not set(documented) & aliases
    # an object re-exported by its package is documented once, where users import it
    homes = [k for k, v in servoctc_docs.CANONICAL.items() if v.endswith(".simulate_batch")]
    assert len(homes) == 1
    home = servoctc_docs.CANONICAL[id(servoctc.simulate_batch)]
    assert home == "servoctc.scenario.simulate_batch"
