"""Result folders that are never half-written: write into a temporary folder beside the
target, record a manifest, then rename the folder into place.

::

    out/paper/                 the earlier run (untouched until the last step)
    out/.paper.<pid>_<random>.tmp/   the new run is written here ...
        result.csv, result.nc, scenario.toml, figure3.png
        result.json            ... last, with "manifest": every other file's size and
                               SHA-256 and the row count of result.csv
    rename out/paper -> out/.paper.<pid>_<random>.old,  .tmp -> out/paper,  delete .old

A failure before the renames (a full disk, a read-only file, a numerical failure, an
interrupt, SIGTERM through the command line's handler) removes the temporary folder and
leaves the earlier run as it was. What a process killed outright (SIGKILL, a power cut)
leaves behind is removed by the next write of the same folder: a ``.tmp`` or ``.old``
folder of this target whose writer (the ``<pid>`` in its name) is no longer running, or,
named without a pid (by an earlier version), older than :data:`STALE_AGE_S`; an ``.old``
folder that still holds the earlier run (a kill between the two renames) puts it back in
place first, so the earlier run is never lost. A folder
therefore holds exactly one run: files of an earlier run (its figure, an animation or a
report made from it) go with it. :func:`check_manifest` is what readers
(:func:`servoctc.output.io.load_run`, hence ``servoctc report`` and ``animate``) use to
refuse incomplete or mixed folders.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .._core.errors import ConfigError

__all__ = [
    "MANIFEST_KEY",
    "atomic_folder",
    "check_manifest",
    "check_target",
    "file_digest",
    "make_manifest",
    "remove_stale",
]

#: the key of result.json that holds the manifest
MANIFEST_KEY = "manifest"
#: the file that marks a folder as a result folder (written last)
MARKER = "result.json"


def file_digest(path: Path) -> str:
    """SHA-256 of a file, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def make_manifest(folder: Path, rows: int) -> dict[str, Any]:
    """The manifest of ``folder``: every file but result.json, with size and SHA-256,
    and the number of data rows of result.csv."""
    files = {
        p.name: {"bytes": p.stat().st_size, "sha256": file_digest(p)}
        for p in sorted(folder.iterdir())
        if p.is_file() and p.name != MARKER
    }
    return {"files": files, "rows": int(rows)}


def check_manifest(folder: Path, meta: dict[str, Any], *, content: bool = True) -> int:
    """Check ``folder`` against the manifest recorded in its result.json ``meta``; the
    recorded row count. Files missing or (``content``) of another size or content raise
    :class:`ConfigError` naming the first such file."""
    man = meta.get(MANIFEST_KEY)
    if not isinstance(man, dict) or not isinstance(man.get("files"), dict):
        raise ConfigError(
            f"{folder / MARKER}: no manifest; the folder is incomplete or was written by an "
            "older servoctc; run it again"
        )
    for name, entry in man["files"].items():
        p = folder / str(name)
        if not p.is_file():
            raise ConfigError(
                f"{str(folder)!r} is incomplete: {name} listed in the manifest is missing"
            )
        if not content:
            continue
        if p.stat().st_size != entry.get("bytes"):
            raise ConfigError(
                f"{p}: {p.stat().st_size} bytes, the manifest records {entry.get('bytes')}; "
                "the folder mixes files of two runs or a file was damaged"
            )
        if file_digest(p) != entry.get("sha256"):
            raise ConfigError(
                f"{p}: content differs from the manifest (SHA-256); the folder mixes files "
                "of two runs or a file was edited"
            )
    rows = man.get("rows")
    if not isinstance(rows, int) or rows < 0:
        raise ConfigError(f"{folder / MARKER}: manifest rows={rows!r} is invalid")
    return rows


def check_target(target: Path, marker: str = MARKER) -> None:
    """``target`` may be replaced: it is not there, empty, or a result folder (one that
    holds ``marker``, the file its writer writes last)."""
    if not target.exists():
        return
    if not target.is_dir():
        raise ConfigError(f"{str(target)!r} is a file; expected a folder")
    cwd = Path.cwd().resolve()
    if target.resolve() == cwd or target.resolve() in cwd.parents:
        raise ConfigError(
            f"{str(target)!r} is the working folder (or holds it); choose a folder below it"
        )
    if any(target.iterdir()) and not (target / marker).is_file():
        raise ConfigError(
            f"{str(target)!r} is not empty and holds no {marker}; a run replaces a whole "
            "folder, so choose a new folder or an earlier run's"
        )


@contextlib.contextmanager
def atomic_folder(target: str | Path, *, marker: str = MARKER) -> Iterator[Path]:
    """``with atomic_folder(out) as tmp:`` write the files into ``tmp``; on a clean exit
    ``tmp`` replaces ``out`` (an earlier run in ``out`` is removed whole), on an
    exception ``tmp`` is removed and ``out`` is unchanged. ``marker``: the file that marks
    a folder of this kind (:func:`check_target`)."""
    target = Path(target)
    check_target(target, marker)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(target)
    prefix = f".{target.name}.{os.getpid()}_"
    tmp = Path(tempfile.mkdtemp(prefix=prefix, suffix=".tmp", dir=target.parent))
    try:
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700; a run folder is like any other
        yield tmp
        old = None
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=prefix, suffix=".old", dir=target.parent))
            os.rename(target, old / "run")
        try:
            os.rename(tmp, target)
        except BaseException:
            if old is not None:  # put the earlier run back
                os.rename(old / "run", target)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


#: a leftover ``.tmp``/``.old`` folder without a pid in its name counts as stale after this
STALE_AGE_S = 3600.0


def remove_stale(target: Path) -> list[Path]:
    """Remove the ``.tmp`` and ``.old`` folders that dead writers of ``target`` left beside
    it (see the module docstring); the removed paths. A folder of a writer that is still
    running is never touched, so two runs into one folder do not disturb each other."""
    removed = []
    try:
        siblings = list(target.parent.glob(f".{target.name}.*"))
    except OSError:
        return removed
    for p in siblings:
        if p.suffix not in (".tmp", ".old") or not p.is_dir() or p.is_symlink():
            continue
        middle = p.name[len(target.name) + 2 : -len(p.suffix)]
        pid_text, sep, _ = middle.partition("_")
        if sep and pid_text.isdigit():
            stale = not _running(int(pid_text))
        else:
            try:
                stale = time.time() - p.stat().st_mtime > STALE_AGE_S
            except OSError:
                continue
        if stale:
            earlier = p / "run"
            if p.suffix == ".old" and earlier.is_dir() and not target.exists():
                # killed between the two renames: the earlier run goes back in place
                with contextlib.suppress(OSError):
                    os.rename(earlier, target)
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
