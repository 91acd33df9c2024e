"""The C toolchain: finding a compiler, the on-disk cache of shared libraries, building.

The cache lives in the user cache directory (``platformdirs.user_cache_dir("servoctc")``,
or ``$SERVOCTC_CACHE_DIR``). Each library sits in a folder named by the SHA-256 of
everything that determines it: the generated sources, the compiler and its version, the
flags, and the servoctc and CasADi versions. A cache hit therefore never recompiles, and
a change of any of those builds a new library. Libraries are built in a temporary folder
and renamed into place, so concurrent processes never see a half-written one.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import platformdirs

from ..._core.errors import ConfigError, ServoctcError
from ..._version import __version__

__all__ = ["CFLAGS", "BuildInfo", "build_library", "cache_dir", "compiler_version", "find_compiler"]

#: Flags of every build. ``-ffp-contract=off`` keeps the arithmetic that of the CasADi
#: virtual machine (no fused multiply-adds), so the backends agree to round-off.
CFLAGS = ("-O3", "-fPIC", "-shared", "-ffp-contract=off")
COMPILE_FLAGS = tuple(f for f in CFLAGS if f != "-shared")
#: A generated translation unit larger than this (bytes of C) is compiled at ``-O1``:
#: the straight-line code CasADi generates gains little from ``-O2``/``-O3``, whose
#: compile time grows much faster with the unit's size (the dense Jacobian of eq. (8)
#: of a 55-unknown model: 705 kB of C, 44 s at -O3, 7 s at -O1 on the 2-core machine).
#: Neither level changes a result: both keep IEEE arithmetic (no -ffast-math) and
#: ``-ffp-contract=off``.
LARGE_UNIT_BYTES = 200_000


def compile_flags(source: str) -> tuple[str, ...]:
    """The flags of one translation unit (by its size, see :data:`LARGE_UNIT_BYTES`)."""
    if len(source.encode()) > LARGE_UNIT_BYTES:
        return tuple("-O1" if f == "-O3" else f for f in COMPILE_FLAGS)
    return COMPILE_FLAGS


class CompilerError(ServoctcError):
    """The C compiler failed on generated code (a bug: please report it with the log)."""


def find_compiler() -> str | None:
    """The C compiler: ``$CC`` if set (``None`` if it does not resolve), else the first of
    ``cc``, ``gcc``, ``clang`` on the PATH, else ``None``."""
    return _find_compiler(os.environ.get("CC"))


@functools.lru_cache(maxsize=8)
def _find_compiler(cc_env: str | None) -> str | None:
    if cc_env:
        return shutil.which(cc_env)
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


@functools.lru_cache(maxsize=8)
def compiler_version(cc: str) -> str:
    """The first line ``cc --version`` prints (part of the cache key)."""
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as exc:  # pragma: no cover - broken cc
        return f"unknown ({exc})"
    return (out.stdout or out.stderr).splitlines()[0].strip() if (out.stdout or out.stderr) else ""


#: the file beside each cached library holding its SHA-256 (checked before every load)
DIGEST_FILE = "libservoctc_model.so.sha256"


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_private(path: Path) -> None:
    """``path`` (a cache folder or library) must belong to this user and be writable by
    no one else: a library that others can replace would run their code in this process.
    Raises :class:`ConfigError` saying what to do."""
    if not hasattr(os, "getuid"):  # pragma: no cover - not POSIX
        return
    st = path.stat()
    fix = "set SERVOCTC_CACHE_DIR to a folder of your own"
    if st.st_uid != os.getuid():
        raise ConfigError(
            f"compiled cache {str(path)!r} belongs to uid {st.st_uid}, not to this user "
            f"(uid {os.getuid()}); {fix}"
        )
    if st.st_mode & stat.S_IWOTH or (st.st_mode & stat.S_IWGRP and st.st_gid != os.getgid()):
        raise ConfigError(
            f"compiled cache {str(path)!r} is writable by others (mode "
            f"{stat.S_IMODE(st.st_mode):o}); a library there could be replaced before it is "
            f"loaded: run 'chmod go-w {path}' or {fix}"
        )


_SAID: list[bool] = []


def _say_compiling(root: Path) -> None:
    """Once per process, on an interactive stderr: a first build takes 5-15 s."""
    if _SAID or not sys.stderr.isatty():
        return
    _SAID.append(True)
    print(
        f"servoctc: compiling the model's C code (once; cached in {root}) ...",
        file=sys.stderr,
        flush=True,
    )


def cache_dir() -> Path:
    """Where compiled libraries are kept (created on demand)."""
    env = os.environ.get("SERVOCTC_CACHE_DIR")
    return Path(env) if env else Path(platformdirs.user_cache_dir("servoctc"))


def _check_root(root: Path) -> None:
    """The cache folder must be a folder (or not there yet)."""
    if root.exists() and not root.is_dir():
        where = "SERVOCTC_CACHE_DIR" if os.environ.get("SERVOCTC_CACHE_DIR") else "the cache"
        raise ConfigError(
            f"compiled cache {str(root)!r} ({where}) is a file, not a folder; point "
            "SERVOCTC_CACHE_DIR at a folder (or unset it for the default), or use "
            "--backend vm"
        )


def _cache_error(root: Path, exc: OSError) -> ConfigError:
    """What to do when the cache cannot be written (a full disk, no permission)."""
    import errno

    why = exc.strerror or str(exc)
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        what = "free space there, or point SERVOCTC_CACHE_DIR at a folder on another disk"
    else:
        what = "point SERVOCTC_CACHE_DIR at a folder you can write"
    return ConfigError(
        f"compiled cache {str(root)!r}: {why} while building the model's library; {what}, "
        "or use --backend vm"
    )


def discard_entry(entry: Path) -> None:
    """Remove a cache entry whatever is there (a folder, a file, a link), so that it is
    built again; a cache that cannot remove it says what to do."""
    try:
        if entry.is_symlink() or entry.is_file():
            entry.unlink()
        elif entry.is_dir():
            shutil.rmtree(entry)
    except FileNotFoundError:
        pass
    except OSError as exc:
        raise ConfigError(
            f"compiled cache entry {str(entry)!r} is damaged and cannot be removed "
            f"({exc.strerror or exc}); delete it by hand, point SERVOCTC_CACHE_DIR at another "
            "folder, or use --backend vm"
        ) from None


@dataclass(frozen=True)
class BuildInfo:
    """How a library was obtained: ``compiled`` is False on a cache hit."""

    path: Path
    key: str
    compiled: bool
    seconds: float
    compiler: str


def build_library(sources: dict[str, str], cc: str, main_sources: tuple[str, ...]) -> BuildInfo:
    """Compile ``sources`` (file name -> text) into a shared library, or find it cached.

    ``main_sources`` are the ``.c`` files passed to the compiler; the others (headers) are
    only written.
    """
    t0 = time.perf_counter()
    version = compiler_version(cc)
    h = hashlib.sha256()
    for part in (__version__, ca.__version__, cc, version, " ".join(CFLAGS)):
        h.update(part.encode() + b"\0")
    h.update(str(LARGE_UNIT_BYTES).encode() + b"\0")
    for name in sorted(sources):
        h.update(name.encode() + b"\0" + sources[name].encode() + b"\0")
    key = h.hexdigest()[:20]
    root = cache_dir()
    final = root / f"servoctc-{key}"
    lib = final / "libservoctc_model.so"
    _check_root(root)
    if root.is_dir():
        check_private(root)
    if lib.is_file() and not lib.is_symlink():
        check_private(final)
        check_private(lib)
        digest = final / DIGEST_FILE
        if digest.is_file() and digest.read_text().strip() == _digest(lib):
            return BuildInfo(lib, key, False, time.perf_counter() - t0, cc)
    # not a valid entry (none; its library deleted, damaged, replaced, a folder; from
    # before digests): never load it, remove what is there and build it again
    discard_entry(final)
    try:
        root.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        raise _cache_error(root, exc) from None
    check_private(root)
    _say_compiling(root)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".build-{key}-", dir=root))
    except OSError as exc:
        raise _cache_error(root, exc) from None
    try:
        try:
            for name, text in sources.items():
                (tmp / name).write_text(text)
        except OSError as exc:
            raise _cache_error(root, exc) from None
        # each translation unit on its own (in parallel), then one link
        procs = [
            (
                src,
                subprocess.Popen(
                    [cc, *compile_flags(sources[src]), "-c", src, "-o", src[:-2] + ".o"],
                    cwd=tmp,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT,
                    text=True,
                ),
            )
            for src in main_sources
        ]
        logs, failed = [], None
        for src, proc in procs:
            out, _ = proc.communicate(timeout=600)
            logs.append(out)
            if proc.returncode != 0 and failed is None:
                failed = (src, proc.returncode, out)
        if failed is None:
            objs = [src[:-2] + ".o" for src in main_sources]
            link = subprocess.run(
                [cc, "-shared", *objs, "-o", "libservoctc_model.so", "-lm"],
                cwd=tmp,
                capture_output=True,
                text=True,
                timeout=600,
            )
            logs.append(link.stdout + link.stderr)
            if link.returncode != 0:
                failed = ("link", link.returncode, link.stdout + link.stderr)
        if failed is not None:
            keep, tmp = tmp, None  # keep the sources and the log for the report
            (keep / "build.log").write_text("\n".join(logs))
            lines = failed[2].strip().splitlines()
            raise CompilerError(
                f"{cc} failed ({failed[1]}) on {failed[0]} of the generated code in {keep}: "
                + " | ".join(lines[:5])
            )
        try:
            (tmp / DIGEST_FILE).write_text(_digest(tmp / "libservoctc_model.so") + "\n")
        except OSError as exc:
            raise _cache_error(root, exc) from None
        try:
            os.replace(tmp, final)
        except OSError as exc:  # another process finished first: use its library
            if not lib.is_file():
                raise _cache_error(root, exc) from None
            shutil.rmtree(tmp, ignore_errors=True)
        return BuildInfo(lib, key, True, time.perf_counter() - t0, cc)
    except BaseException:
        if tmp is not None and tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        raise
