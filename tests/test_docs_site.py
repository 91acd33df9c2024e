"""The documentation site's generated pages: one per CLI command, every module once.

The site itself is built by ``make test`` with warnings as errors (``sphinx-build -W``);
these tests check what the generators give it.
"""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest
import typer

import servoctc
from servoctc.cli import app
from tests.helpers import browser_tools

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
    expected = {
        m.name
        for m in pkgutil.walk_packages(servoctc.__path__, "servoctc.")
        if m.name != "servoctc.__main__" and not m.name.startswith("servoctc.cli.")
    } | {"servoctc.cli._app"}
    assert expected - {"servoctc.cli"} <= set(documented) | {"servoctc.cli"}
    # an object re-exported by its package is documented once, where users import it
    homes = [k for k, v in servoctc_docs.CANONICAL.items() if v.endswith(".simulate_batch")]
    assert len(homes) == 1
    home = servoctc_docs.CANONICAL[id(servoctc.simulate_batch)]
    assert home == "servoctc.scenario.simulate_batch"


SITE = ROOT / "docs" / "_build" / "html"
PAGES = (
    "index.html",
    "gallery/01_paper_planar.html",
    "gallery/index.html",
    "api/simulation.html",
    "cli/run.html",
    "search.html?q=simulate",
)


@pytest.mark.slow
def test_built_site_works_offline_in_headless_chromium():
    """The site from file://: no request leaves the machine, no script error, every image
    loads (the examples' figures among them), the search finds pages. Screenshots are
    kept in ``out/test-artifacts/site/``."""
    if not (SITE / "index.html").is_file():
        pytest.skip("the site is not built: `make docs` (`make test` builds it before pytest)")
    env, missing = browser_tools(ROOT)
    if missing:
        pytest.skip("browser test not run: missing " + ", ".join(missing))
    shots = ROOT / "out" / "test-artifacts" / "site"
    shots.mkdir(parents=True, exist_ok=True)
    script = ROOT / "tests" / "browser" / "site_check.cjs"
    p = subprocess.run(
        ["node", str(script), str(SITE), str(shots), *PAGES],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    pages = json.loads(p.stdout)
    for name, page in pages.items():
        assert page["requests"] == [] and page["failed"] == [], (name, page)
        assert page["console_errors"] == [] and page["page_errors"] == [], (name, page)
        assert page["stylesheets"] > 0 and all(i["ok"] for i in page["images"]), (name, page)
        assert (shots / page["screenshot"]).stat().st_size > 10_000
    figures = [i for i in pages[PAGES[1]]["images"] if "sphx_glr_01_paper_planar_0" in i["src"]]
    assert len(figures) >= 2  # Fig. 3 and the inputs
    assert pages[PAGES[-1]]["search_results"] > 0
