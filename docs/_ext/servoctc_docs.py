"""Pages of the documentation site generated from the code (called by ``docs/conf.py``).

* :func:`api_pages`: one page per layer of the import-linter contract in
  ``pyproject.toml``, an ``automodule`` for each of its modules;
* :func:`cli_pages`: one page per command of the Typer app (``servoctc.cli.app``), from
  the same Click command object that parses the command line.

Both write only when the text changes, so that Sphinx rebuilds only what did.
"""

from __future__ import annotations

import pkgutil
import tomllib
from importlib import import_module
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: modules that are not API: the ``python -m`` entry and the command modules (their
#: reference is the CLI pages)
SKIP = ("servoctc.__main__",)
CLI_API = ("servoctc.cli", "servoctc.cli._app")


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def _contracts() -> list[dict]:
    with open(ROOT / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["tool"]["importlinter"]["contracts"]


def layers() -> list[list[str]]:
    """The layers bottom to top, each a list of packages or modules."""
    (pipeline,) = [c for c in _contracts() if c["name"] == "servoctc pipeline layers"]
    return [[m.strip() for m in layer.split("|")] for layer in reversed(pipeline["layers"])]


def modules_of(name: str) -> list[str]:
    """``name`` and, for a package, its modules (depth first, in name order)."""
    if name == "servoctc.cli":
        return list(CLI_API)
    mod = import_module(name)
    found = [name]
    if hasattr(mod, "__path__"):
        for info in sorted(pkgutil.iter_modules(mod.__path__), key=lambda i: i.name):
            found += modules_of(f"{name}.{info.name}")
    return [m for m in found if m not in SKIP]


#: id of a documented object -> the dotted name it is documented under
CANONICAL: dict[int, str] = {}


def _lookup(target: str):
    """The object a dotted ``servoctc.…`` name denotes and the remaining attribute names
    (``servoctc.Model.unilateral_inputs`` -> the class ``Model``, ``["unilateral_inputs"]``),
    or ``None``."""
    parts = target.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = import_module(".".join(parts[:k]))
        except ImportError:
            continue
        rest = parts[k:]
        if not rest:
            return None  # a module: resolved by Sphinx or truly missing
        if not hasattr(obj, rest[0]):
            return None
        return getattr(obj, rest[0]), rest[1:]
    return None


def resolve_reexport(app, env, node, contnode):
    """``missing-reference`` handler: a ``servoctc.…`` name that is not where the object is
    documented (``servoctc.simulate``, re-exports, a defining private module) resolves to
    the page that documents the same object."""
    if node.get("refdomain") != "py" or not node["reftarget"].startswith("servoctc."):
        return None
    found = _lookup(node["reftarget"])
    if found is None or id(found[0]) not in CANONICAL:
        return None
    target = ".".join([CANONICAL[id(found[0])], *found[1]])
    if target == node["reftarget"]:
        return None
    py = env.get_domain("py")
    return py.resolve_xref(env, node["refdoc"], app.builder, "obj", target, node, contnode)


def _exported(module: str) -> dict[str, object]:
    """The names a module's page would document: its ``__all__``, else the classes and
    functions defined in it (modules themselves left out)."""
    import types

    mod = import_module(module)
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [
            n
            for n, v in vars(mod).items()
            if not n.startswith("_") and getattr(v, "__module__", None) == module
        ]
    return {
        n: getattr(mod, n)
        for n in names
        if hasattr(mod, n) and not isinstance(getattr(mod, n), types.ModuleType)
    }


def _homes(modules: list[str]) -> dict[tuple[int, str], str]:
    """Each object documented once: on the shortest public path that exports it (the
    package a user imports it from), unless that path is also a module's name."""
    candidates: dict[tuple[int, str], list[str]] = {}
    for module in modules:
        for name, obj in _exported(module).items():
            candidates.setdefault((id(obj), name), []).append(module)
    homes = {}
    for key, where in candidates.items():
        usable = [m for m in where if f"{m}.{key[1]}" not in modules] or where
        homes[key] = min(usable, key=lambda m: (m.count("."), "._" in m, m))
    return homes


def api_pages(folder: Path) -> list[str]:
    """Write ``folder/index.md`` and one page per layer; return the page names."""
    tops = [top for layer in layers() for top in layer]
    per_top = {top: modules_of(top) for top in tops}
    every = [m for ms in per_top.values() for m in ms]
    homes = _homes(every)
    CANONICAL.clear()
    for (key, name), module in homes.items():
        CANONICAL.setdefault(key, f"{module}.{name}")
    pages = []
    for top in tops:
        short = top.removeprefix("servoctc.")
        lines = [f"# `{top}`", ""]  # the package's docstring follows, from automodule
        for module in per_top[top]:
            elsewhere = sorted(
                name for name, obj in _exported(module).items() if homes[(id(obj), name)] != module
            )
            lines += ["```{eval-rst}", f".. automodule:: {module}"]
            if elsewhere:
                lines.append(f"   :exclude-members: {', '.join(elsewhere)}")
            lines += ["```", ""]
        _write(folder / f"{short}.md", "\n".join(lines))
        pages.append(short)
    index = [
        "# API reference",
        "",
        "From the docstrings, one page per layer, bottom to top (see",
        "[the architecture](../architecture.md)). The package `servoctc` itself is a facade",
        "that re-exports the names most programs need (`servoctc.simulate`,",
        "`servoctc.Model`, `servoctc.Scenario`, ...); each is documented where it is",
        "defined.",
        "",
        "```{eval-rst}",
        ".. automodule:: servoctc",
        "   :no-members:",
        "```",
        "",
        "```{toctree}",
        ":maxdepth: 1",
        "",
        *pages,
        "```",
        "",
    ]
    _write(folder / "index.md", "\n".join(index))
    return pages


def _commands(group, prefix: tuple[str, ...] = ()):
    """(words, command) for every command of a Click group, depth first."""
    for name in sorted(group.commands):
        cmd = group.commands[name]
        if getattr(cmd, "hidden", False):
            continue
        words = (*prefix, name)
        if hasattr(cmd, "commands"):
            yield from _commands(cmd, words)
        else:
            yield words, cmd


def _cell(text: str) -> str:
    text = " ".join(str(text).split()).replace("|", "\\|")
    return text.replace("<", "&lt;").replace(">", "&gt;")


def _param_rows(cmd, ctx) -> list[str]:
    """A Markdown table of the command's arguments and options, from the help records the
    command's ``--help`` prints."""
    rows = ["| argument or option | default | meaning |", "|---|---|---|"]
    for p in cmd.get_params(ctx):
        if p.name == "help":
            continue
        record = p.get_help_record(ctx)
        synopsis, meaning = record if record else (p.name, "")
        default = p.get_default(ctx, call=False) if hasattr(p, "get_default") else p.default
        if p.required:
            shown = "required"
        elif default is None or callable(default) or default is False:
            shown = ""
        else:
            shown = f"`{_cell(_plain(default))}`"
        synopsis = " ".join(synopsis.split()).replace("|", "\\|")  # code: no entities
        rows.append(f"| `{synopsis}` | {shown} | {_cell(meaning)} |")
    return rows


def _plain(value) -> str:
    if isinstance(value, (list, tuple)):
        return ", ".join(_plain(v) for v in value) or "(none)"
    return str(getattr(value, "value", value))


def cli_pages(folder: Path) -> list[str]:
    """Write ``folder/index.md`` and one page per command; return the page names."""
    import typer

    from servoctc.cli import app

    root = typer.main.get_command(app)
    context = root.context_class  # Typer's own Click (vendored in recent releases)
    root_ctx = context(root, info_name="servoctc")
    pages = []
    summary = ["| command | what it does |", "|---|---|"]
    for words, cmd in _commands(root):
        full = " ".join(("servoctc", *words))
        ctx = context(cmd, info_name=full)
        page = "-".join(words)
        help_text = (cmd.help or "").strip()
        usage = [u.replace("[[", "[").replace("]]", "]") for u in cmd.collect_usage_pieces(ctx)]
        lines = [
            f"# `{full}`",
            "",
            help_text,
            "",
            "```text",
            f"{full} {' '.join(usage)}",
            "```",
            "",
            *_param_rows(cmd, ctx),
            "",
            "Generated from the command's definition in `servoctc.cli` (the same object",
            f"that parses the command line); `{full} --help` prints it too.",
            "",
        ]
        _write(folder / f"{page}.md", "\n".join(lines))
        pages.append(page)
        short = _cell(cmd.get_short_help_str(limit=200))
        summary.append(f"| [`{full}`]({page}.md) | {short} |")
    options = _param_rows(root, root_ctx)
    index = [
        "# Command line",
        "",
        (app.info.help or "").strip(),
        "",
        "```text",
        "servoctc [OPTIONS] COMMAND [ARGS]...",
        "```",
        "",
        *options,
        "",
        "User errors (bad options, invalid models, scenario files or states) print one line",
        "per problem and exit with code 2; a run that fails numerically prints one line and",
        "exits with code 1.",
        "",
        *summary,
        "",
        "```{toctree}",
        ":hidden:",
        "",
        *pages,
        "```",
        "",
    ]
    _write(folder / "index.md", "\n".join(index))
    return pages


def figure_scraper(block, block_vars, gallery_conf, **kwargs):
    """sphinx-gallery image scraper for the figures servoctc returns.

    servoctc's plotting makes :class:`matplotlib.figure.Figure` objects without pyplot
    (so that it never touches a GUI), which the default scraper (pyplot's open figures)
    does not see. This one embeds every new Figure bound to a name of the example, in the
    order the names were bound, and pyplot's open figures as well.
    """
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    seen = block_vars.setdefault("servoctc_seen_figures", set())
    figures = [v for v in block_vars["example_globals"].values() if isinstance(v, Figure)]
    try:
        import matplotlib.pyplot as plt

        figures += [plt.figure(n) for n in plt.get_fignums()]
    except ImportError:  # pragma: no cover
        pass
    paths = []
    for fig in figures:
        if id(fig) in seen:
            continue
        seen.add(id(fig))
        path = next(block_vars["image_path_iterator"])
        fig.savefig(path, dpi=90)
        paths.append(path)
    try:
        import matplotlib.pyplot as plt

        plt.close("all")
    except ImportError:  # pragma: no cover
        pass
    return figure_rst(paths, gallery_conf["src_dir"])


def _get_sg_image_scraper():
    """sphinx-gallery's hook for a scraper named by its module."""
    return figure_scraper
