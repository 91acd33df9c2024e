"""The layered layout: the package root holds no module but the facade's, every folder is
a layer of the contract, and the package's own import graph (no cycles, no private names
imported across modules)."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import servoctc

SRC = Path(__file__).resolve().parents[1] / "src" / "servoctc"

#: the package root holds the facade, the ``python -m`` entry and the version; every
#: other module lives in a layer folder
ROOT_MODULES = {"__init__.py", "__main__.py", "_version.py"}


def test_the_package_root_holds_only_the_facade_entry_and_version():
    assert {p.name for p in SRC.glob("*.py")} == ROOT_MODULES
    layers = {p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    contract = tomllib.loads((SRC.parents[1] / "pyproject.toml").read_text())
    (pipeline,) = [
        c
        for c in contract["tool"]["importlinter"]["contracts"]
        if c["name"] == "servoctc pipeline layers"
    ]
    named = {m.strip() for layer in pipeline["layers"] for m in layer.split("|")}
    # every folder is a layer of the contract, and each public one a subpackage the
    # facade loads on first use (servoctc.cases)
    assert {f"servoctc.{d}" for d in layers} <= named
    assert servoctc._SUBPACKAGES == {d for d in layers if not d.startswith("_")}


def _modules() -> dict[str, tuple[Path, bool]]:
    out = {}
    for p in SRC.rglob("*.py"):
        parts = list(p.relative_to(SRC.parent).with_suffix("").parts)
        pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if pkg else parts)] = (p, pkg)
    return out


def _imports(mods):
    """(importer, imported module, names, is function-local, is TYPE_CHECKING) of servoctc."""
    for name, (path, pkg) in mods.items():
        yield from _walk(name, pkg, ast.parse(path.read_text()), False, False)


def _walk(name, pkg, node, local, tc):
    for ch in ast.iter_child_nodes(node):
        lo = local or isinstance(ch, ast.FunctionDef | ast.AsyncFunctionDef)
        t = tc or (isinstance(ch, ast.If) and "TYPE_CHECKING" in ast.unparse(ch.test))
        if isinstance(ch, ast.ImportFrom) and (ch.level or ch.module.startswith("servoctc")):
            if ch.level:
                base = name.split(".") if pkg else name.split(".")[:-1]
                base = base[: len(base) - ch.level + 1]
                target = ".".join(base + ([ch.module] if ch.module else []))
            else:
                target = ch.module
            yield name, target, [a.name for a in ch.names], local, tc
        yield from _walk(name, pkg, ch, lo, t)


def _strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


#: the two sanctioned upward delegates (python-control's idiom), as in pyproject's contract
DELEGATES = {
    ("servoctc.simulation.result", "servoctc.output.plotting"),
    ("servoctc.analysis.stability", "servoctc.output.plotting"),
}


def test_the_import_graph_has_no_cycles_with_function_local_imports_counted():
    # (TYPE_CHECKING imports are left out, as the import-linter contract leaves them out:
    # they cost nothing at run time; the one type-only cycle left is metrics <-> result)
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for src, target, names, _local, tc in _imports(mods):
        if tc:
            continue
        for n in names:
            t = f"{target}.{n}" if f"{target}.{n}" in mods else target
            while t not in mods and "." in t:
                t = t.rsplit(".", 1)[0]
            if t != src and (src, t) not in DELEGATES:
                graph[src].add(t)
    assert _strongly_connected(graph) == []


def test_no_private_name_is_imported_from_another_module():
    mods = _modules()
    bad = [
        f"{src} imports {target}.{n}"
        for src, target, names, _l, _t in _imports(mods)
        for n in names
        if n.startswith("_") and n != "__version__" and f"{target}.{n}" not in mods
    ]
    assert not bad, bad


def test_the_cli_choices_are_the_registries_choices():
    """The CLI keeps its option choices as light enums (``servoctc --help`` loads no
    numerics), so a test ties each to the table it mirrors: a backend, plant kind or
    Jacobian added to its registry without the CLI (or the reverse) fails here."""
    import typing

    from servoctc.backends.registry import BACKENDS
    from servoctc.cli import _app
    from servoctc.scenario.spec import PlantTableSpec
    from servoctc.solvers.newton import Newton

    assert {b.value for b in _app.Backend} == set(BACKENDS)
    kinds = typing.get_args(PlantTableSpec.model_fields["kind"].annotation)
    assert {k.value for k in _app.PlantKind} == set(kinds)
    jac = typing.get_args(typing.get_type_hints(Newton)["jacobian"])
    assert {j.value for j in _app.Jacobian} == set(jac)
