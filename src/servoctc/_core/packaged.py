"""TOML files shipped in a package folder, found by globbing (the built-in model and
scenario files): :func:`toml_names` lists them, :func:`toml_path` gives one by name.

The folder is read with :mod:`importlib.resources`, so the same works from a checkout and
from an installed wheel: a file added to the folder is a built-in, with no list to edit.
"""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

from .errors import ConfigError

__all__ = ["toml_names", "toml_path"]


@functools.cache
def toml_names(package: str, exclude_suffix: str = "") -> tuple[str, ...]:
    """The stems of the ``*.toml`` files in the folder of ``package``, in name order;
    files whose stem ends with ``exclude_suffix`` (when given) are left out."""
    stems = (
        entry.name.removesuffix(".toml")
        for entry in resources.files(package).iterdir()
        if entry.name.endswith(".toml") and entry.is_file()
    )
    return tuple(sorted(s for s in stems if not (exclude_suffix and s.endswith(exclude_suffix))))


def toml_path(package: str, name: str, what: str, exclude_suffix: str = "") -> Path:
    """The path of ``<name>.toml`` in the folder of ``package``; ``what`` names the kind
    of file in the error for a name that is not one of :func:`toml_names`."""
    names = toml_names(package, exclude_suffix)
    if name not in names:
        raise ConfigError(f"unknown {what} {name!r}; expected one of {', '.join(names)}")
    return Path(str(resources.files(package).joinpath(f"{name}.toml")))
