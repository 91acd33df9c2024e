"""Sphinx configuration of the servoctc documentation site.

``make docs`` builds it into ``docs/_build/html`` (open ``index.html``; it works from the
folder, offline). ``make test`` builds it with warnings as errors (``sphinx-build -W``).

Three parts are generated at build time, so that they cannot drift from the code:

* ``api/*.md``: one page per layer, an ``automodule`` for every module of it
  (:func:`servoctc_docs.api_pages`);
* ``cli/*.md``: one page per command of the Typer app (:func:`servoctc_docs.cli_pages`);
* ``gallery/``: the scripts of ``examples/``, executed by sphinx-gallery, with their
  figures.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import servoctc_docs  # noqa: E402

import servoctc  # noqa: E402

project = "servoctc"
author = "servoctc developers"
copyright = "servoctc developers, BSD-3-Clause"
release = servoctc.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "gallery/*.ipynb", "gallery/*.py", "gallery/*.zip"]
templates_path: list[str] = []

# MyST: the existing pages are GitHub-flavoured Markdown with links between them
myst_enable_extensions = ["colon_fence", "deflist", "dollarmath"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]  # the pages' titles are their only H1

# autodoc: the docstrings are numpy style with Sphinx roles
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True
autodoc_class_signature = "separated"
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
add_module_names = False

# sphinx-gallery: the examples run at build time, their figures go into the pages
sphinx_gallery_conf = {
    "examples_dirs": ["../examples"],
    "gallery_dirs": ["gallery"],
    "filename_pattern": r"/\d\d_",  # every numbered example is executed
    "ignore_pattern": r"(__init__|conftest)\.py",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "matplotlib_animations": False,
    "show_memory": False,
    "plot_gallery": "True",
    "reset_modules": ("matplotlib",),
    "write_computation_times": False,  # that page loads its table scripts from a CDN
    "capture_repr": (),  # no repr of a block's last expression (a Legend, a Colorbar)
    # by module name (servoctc_docs._get_sg_image_scraper), so that the configuration
    # stays picklable and Sphinx can cache it
    "image_scrapers": ("servoctc_docs",),
}

# The site works from the folder (file://): furo ships its assets, no fonts or scripts
# from elsewhere; search works from searchindex.js.
html_theme = "furo"
html_title = f"servoctc {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
html_copy_source = False
# search results without page excerpts: those are fetched, which file:// does not allow
html_show_search_summary = False


# Broken references to servoctc's own objects fail the build (``-W``); references to
# other libraries' objects are not checked (no inventories offline), nor short names
# that the docstrings leave to the reader's context.
nitpicky = True
nitpick_ignore_regex = [(r"py:.*", r"(?!servoctc\.).*")]
# the protocol the structural check takes (what it needs of a Model), not in the module's
# __all__: its annotations name it
nitpick_ignore = [
    ("py:class", "servoctc.model.structure.Model"),
    ("py:class", "servoctc.plants.mjcf.Frame"),  # an internal record of the exported tree
]


def setup(app):
    servoctc_docs.api_pages(HERE / "api")
    servoctc_docs.cli_pages(HERE / "cli")
    app.connect("missing-reference", servoctc_docs.resolve_reexport)
