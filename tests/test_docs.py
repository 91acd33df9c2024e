"""The documentation runs: every command and Python block of README.md and docs/*.md, and
the modules' doctests.

Each page runs on its own in a fresh temporary folder, its blocks in the order the page
gives them (the conventions are in docs/architecture.md, "Documentation pages are tests"):

* ```` ```python ```` blocks run in one namespace per page, as a reader would paste them;
  ```` ```pycon ```` blocks (``>>> `` lines and their output) run as doctests in it;
* ```` ```sh ```` / ```` ```bash ```` blocks run line by line (comments stripped, a
  trailing ``\\`` joins lines); each command must exit with 0;
* ```` ```console ```` blocks are ``$ command`` lines, each followed by the output it
  shows; the command runs and its output (stdout and stderr, as a terminal shows them)
  must match the shown one after :func:`normalise` (``...`` stands for any text, runs of
  white space are one space). The exit code must be 0, unless the shown output has a
  ``servoctc: error:`` line (then it must be 1 or 2).

Commands run in ``bash`` in the page's folder, where ``scenarios/``, ``docs/`` and
``examples/`` are links to the repository's and ``servoctc`` / ``python`` mean this
interpreter (``python -m servoctc``). What cannot run in a test is skipped by one of two
explicit rules, each with its reason, and listed by :func:`test_skipped_commands`: a
command starting with a prefix of :data:`SKIP_PREFIXES`, or a block right after a
``<!-- docs-test: skip REASON -->`` line.
"""

from __future__ import annotations

import doctest
import importlib.util
import os
import re
import shutil
import stat
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

import servoctc.scenario.overrides
import servoctc.trajectories.profiles
import servoctc.trajectories.reference
import servoctc.trajectories.tables

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
#: what a page's folder links to, so that relative paths in commands resolve
LINKED = ("scenarios", "docs", "examples")

#: commands that cannot run in a test, by prefix, each with its reason
SKIP_PREFIXES: dict[str, str] = {
    "make ": "a make target installs a virtual environment or runs the whole test suite",
    "pip install": "installs into the environment (and needs the package index)",
    "python -m build": "builds the wheel and the sdist (tests/test_wheel.py does it)",
    ".ci/run": "the CI entry point runs `make test`, the whole test suite",
    "servoctc bench": "a benchmark: times the machine, for minutes; never a test",
}
#: the marker line before a block that does not run, with its reason
SKIP_MARKER = re.compile(r"<!--\s*docs-test:\s*skip\s+(?P<reason>\S.*?)\s*-->")
#: the marker line before a block that needs an optional module (the page is skipped
#: where it cannot be imported)
REQUIRES_MARKER = re.compile(r"<!--\s*docs-test:\s*requires\s+(?P<module>[\w.]+)\s*-->")
SHELL = ("sh", "bash", "shell")
#: seconds one command may take
TIMEOUT = 300


@dataclass(frozen=True)
class Block:
    """A fenced block of a page: its info string's first word, its text, the line of
    its opening fence (1-based) and the reason of a skip marker right before it."""

    lang: str
    text: str
    line: int
    skip: str | None = None
    requires: str | None = None


def page_blocks(path: Path) -> list[Block]:
    """The fenced blocks of a Markdown page, in order (``` and ~~~ fences)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks, k, last_text = [], 0, ""
    while k < len(lines):
        m = re.match(r"^(\s*)(`{3,}|~{3,})\s*([^\s`]*)", lines[k])
        if not m:
            if lines[k].strip():
                last_text = lines[k]
            k += 1
            continue
        indent, fence, lang = len(m.group(1)), m.group(2), m.group(3)
        start, body = k + 1, []
        k += 1
        while k < len(lines) and not re.match(rf"^\s*{fence[0]}{{{len(fence)},}}\s*$", lines[k]):
            body.append(lines[k][indent:] if lines[k][:indent].isspace() else lines[k])
            k += 1
        skip, needs = SKIP_MARKER.search(last_text), REQUIRES_MARKER.search(last_text)
        blocks.append(
            Block(
                lang,
                "\n".join(body) + "\n",
                start,
                skip and skip["reason"],
                needs and needs["module"],
            )
        )
        last_text, k = "", k + 1
    return blocks


def python_blocks(path: Path = README) -> list[str]:
    return [b.text for b in page_blocks(path) if b.lang == "python"]


# -- shell commands ------------------------------------------------------------------------


def strip_comment(line: str) -> str:
    """``line`` without a shell comment (a ``#`` at the start of a word, outside quotes)."""
    quote, prev = None, " "
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and prev.isspace():
            return line[:i].rstrip()
        prev = ch
    return line.rstrip()


def shell_commands(text: str) -> list[str]:
    """The commands of a ```sh block: one per line, comments stripped, ``\\`` joined."""
    cmds, cur = [], ""
    for raw in text.splitlines():
        line = strip_comment(raw)
        if line.endswith("\\"):
            cur += line[:-1].strip() + " "
            continue
        cmd = (cur + line.strip()).strip()
        cur = ""
        if cmd:
            cmds.append(cmd)
    return cmds


def console_commands(text: str) -> list[tuple[str, str]]:
    """``(command, shown output)`` of a ```console block's ``$ `` lines."""
    out: list[tuple[str, list[str]]] = []
    for raw in text.splitlines():
        if raw.startswith("$ "):
            out.append((strip_comment(raw[2:]).strip(), []))
        elif out:
            out[-1][1].append(raw)
        elif raw.strip():
            raise AssertionError(f"console block: output {raw!r} before the first '$ ' line")
    return [(cmd, "\n".join(lines)) for cmd, lines in out]


def skip_reason(cmd: str) -> str | None:
    for prefix, reason in SKIP_PREFIXES.items():
        if cmd.startswith(prefix):
            return reason
    return None


#: what varies from run to run in a command's output, replaced in both the shown and the
#: actual text: version numbers (x.y.z) and wall-clock times (after "wall time", "cpu
#: time", "median step", "took"; and anything in us/ms); the page's folder is removed from
#: paths beforehand
VARYING = (
    (re.compile(r"\b\d+\.\d+\.\d+(?:[.+-]?[0-9A-Za-z]+)*\b"), "<version>"),
    (
        re.compile(
            r"\b(wall time|cpu time|median step|took|written in)(:?\s+)[0-9.]+\s*(s|ms|us|µs)\b"
        ),
        r"\1\2<time>",
    ),
    (re.compile(r"\b[0-9.]+\s*(ms|us|µs)\b"), "<time>"),
)
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def normalise(text: str, folder: Path | None = None) -> str:
    """A command's output as compared: no colour codes, no trailing blanks, the page's
    folder gone from paths, :data:`VARYING` replaced."""
    text = ANSI.sub("", text)
    if folder is not None:
        for f in {str(folder), str(folder.resolve())}:
            text = text.replace(f + os.sep, "").replace(f, ".")
    for pattern, repl in VARYING:
        text = pattern.sub(repl, text)
    return "\n".join(line.rstrip() for line in text.strip().splitlines())


def matches(shown: str, actual: str) -> bool:
    """``shown`` matches ``actual``: doctest's rules with ELLIPSIS and
    NORMALIZE_WHITESPACE (``...`` any text, any run of white space one space)."""
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    return doctest.OutputChecker().check_output(shown + "\n", actual + "\n", flags)


class Folder:
    """A page's temporary folder: links to the repository's folders, a ``bin/`` with
    ``servoctc`` and ``python`` meaning this interpreter, and the environment."""

    def __init__(self, path: Path) -> None:
        self.path = path
        for name in LINKED:
            (path / name).symlink_to(ROOT / name, target_is_directory=True)
        self.bin = path.parent / f"{path.name}-bin"
        self.bin.mkdir()
        for name, body in (
            ("servoctc", f'exec "{sys.executable}" -m servoctc "$@"\n'),
            ("python", f'exec "{sys.executable}" "$@"\n'),
        ):
            exe = self.bin / name
            exe.write_text("#!/bin/sh\n" + body)
            exe.chmod(exe.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        self.env = {
            **os.environ,
            "PATH": f"{self.bin}{os.pathsep}{os.environ.get('PATH', '')}",
            "MPLBACKEND": "Agg",
            "COLUMNS": "120",  # rich's tables unwrapped
            "NO_COLOR": "1",
            "PYTHONUNBUFFERED": "1",  # stdout and stderr in the order they were written
            "TERM": "dumb",
        }

    def run(self, cmd: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            ["bash", "-c", cmd],
            cwd=self.path,
            env=self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            timeout=TIMEOUT,
        )


def run_pycon(text: str, namespace: dict, where: str) -> None:
    """A ```pycon block (``>>> `` lines and their output) as a doctest in the page's
    namespace, with ELLIPSIS and NORMALIZE_WHITESPACE."""
    test = doctest.DocTestParser().get_doctest(text, namespace, where, where, 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    report: list[str] = []
    runner.run(test, out=report.append, clear_globs=False)
    namespace.update(test.globs)  # DocTest works on a copy of the namespace
    assert runner.failures == 0, "".join(report)


def _where(path: Path, block: Block) -> str:
    return f"{path.relative_to(ROOT)}:{block.line}"


def run_page(path: Path, folder: Folder, namespace: dict) -> None:
    """Every block of ``path`` in order (see the module docstring)."""
    for block in page_blocks(path):
        where = _where(path, block)
        if block.skip or block.lang not in ("python", "pycon", "console", *SHELL):
            continue
        if block.lang == "python":
            exec(compile(block.text, f"{where} (python block)", "exec"), namespace)
            continue
        if block.lang == "pycon":
            run_pycon(block.text, namespace, where)
            continue
        if block.lang in SHELL:
            steps = [(cmd, None) for cmd in shell_commands(block.text)]
        else:
            steps = console_commands(block.text)
        for cmd, shown in steps:
            if skip_reason(cmd):
                continue
            proc = folder.run(cmd)
            out = normalise(proc.stdout, folder.path)
            failing = shown is not None and "servoctc: error:" in shown
            if failing:
                assert proc.returncode in (1, 2), f"{where}: `{cmd}` exited {proc.returncode}"
            else:
                assert proc.returncode == 0, (
                    f"{where}: `{cmd}` exited {proc.returncode}:\n{proc.stdout[-3000:]}"
                )
            if shown is not None:
                want = normalise(shown)
                assert matches(want, out), (
                    f"{where}: the output of `{cmd}` differs from the page's\n"
                    f"--- page (normalised)\n{want}\n--- actual (normalised)\n{out}"
                )


@pytest.mark.parametrize("path", PAGES, ids=[p.name for p in PAGES])
def test_page_runs(path, tmp_path, monkeypatch):
    """The page's Python blocks and commands run in order in one temporary folder, and
    the outputs it shows are what the commands print."""
    for block in page_blocks(path):
        if block.requires and importlib.util.find_spec(block.requires.split(".")[0]) is None:
            pytest.skip(f"{_where(path, block)} needs {block.requires}, not installed")
    work = tmp_path / "page"
    work.mkdir()
    folder = Folder(work)
    monkeypatch.chdir(work)
    namespace: dict = {}
    run_page(path, folder, namespace)
    if path == README:
        assert namespace["loop"].steps == 100


def _skipped() -> list[tuple[str, str]]:
    """``(where: command, reason)`` of every command the pages do not run."""
    out = []
    for path in PAGES:
        for block in page_blocks(path):
            where = _where(path, block)
            if block.lang in SHELL:
                cmds = shell_commands(block.text)
            elif block.lang == "console":
                cmds = [c for c, _ in console_commands(block.text)]
            else:
                continue
            for cmd in cmds:
                reason = block.skip or skip_reason(cmd)
                if reason:
                    out.append((f"{where}: {cmd}", reason))
    return out


SKIPPED = _skipped()


@pytest.mark.parametrize("command, reason", SKIPPED, ids=[c for c, _ in SKIPPED])
def test_skipped_commands(command, reason):
    """Each command the pages do not run, with its reason (``pytest -rs`` lists them)."""
    pytest.skip(f"{command}: {reason}")


@pytest.mark.parametrize("path", PAGES, ids=[p.name for p in PAGES])
def test_page_blocks_are_labelled(path):
    """A block that shows a command or a Python session is labelled, so that it runs:
    no unlabelled (or ```text) block starts with ``$ `` or ``>>> ``; a skip marker has a
    reason."""
    for block in page_blocks(path):
        if block.lang in ("python", "pycon", "console", *SHELL):
            continue
        first = next((ln for ln in block.text.splitlines() if ln.strip()), "")
        assert not first.startswith(("$ ", ">>> ")), (
            f"{_where(path, block)}: a ```{block.lang} block shows a command; label it "
            "```console (or ```sh) so that tests/test_docs.py runs it"
        )
    text = path.read_text(encoding="utf-8")
    for m in re.finditer(r"<!--\s*docs-test:.*?-->", text):
        ok = SKIP_MARKER.fullmatch(m.group(0)) or REQUIRES_MARKER.fullmatch(m.group(0))
        assert ok, f"{path.name}: bad marker {m.group(0)!r}"


def test_readme_has_examples():
    assert len(python_blocks()) >= 2


def test_harness_parses_commands():
    """The rules of the harness itself, on a made-up block."""
    text = (
        "servoctc run --out out/a   # a comment\n"
        "# a comment line\n\n"
        "servoctc report out/a \\\n   -o 'x # y.html'\n"
    )
    assert shell_commands(text) == [
        "servoctc run --out out/a",
        "servoctc report out/a -o 'x # y.html'",
    ]
    assert console_commands("$ a  # c\nline 1\n\n$ b\n") == [("a", "line 1\n"), ("b", "")]
    assert skip_reason("make run") and skip_reason("pip install .") and not skip_reason("ls")
    got = normalise(
        "wall time: 3.906 s (median step 14 us)\nservoctc 0.1.0 in /x/y/out\n", Path("/x/y")
    )
    assert got == "wall time: <time> (median step <time>)\nservoctc <version> in out"
    assert matches("a b ... d", "a   b\nc c d") and not matches("a b", "a c")
    ns: dict = {}
    run_pycon(">>> x = 6 * 7\n>>> print(x, [1, 2])\n42 [1, ...]\n", ns, "made-up")
    assert ns["x"] == 42
    with pytest.raises(AssertionError, match="Expected"):
        run_pycon(">>> print(x)\n41\n", ns, "made-up")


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


def test_bash_is_available():
    assert shutil.which("bash"), "tests/test_docs.py runs the pages' commands in bash"
