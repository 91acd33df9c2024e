"""The results store of a sweep: a folder of Parquet part files, crash-safe and resumable.

Layout::

    STORE/
      sweep.json              format, definition (sweep + base scenario) and its SHA-256,
                              number of cases, parameter and metric columns, version, dates
      sweep.toml              the sweep as given, for reading
      base_scenario.toml      the fully resolved base scenario
      cases/part-*.parquet    one row per case (columns: case, status, error_type, error,
                              failed_at_s, the varied parameters, the metrics)
      trajectories/case-000012.nc   full time series of selected cases (netCDF)
      .lock                   held (flock) while a sweep writes

Durability: every part file and trajectory is written to a temporary name,
flushed, fsync'ed and renamed into place (``os.replace`` is atomic), so a kill
-9 or a crash leaves complete files or none; leftover temporary files are
removed on the next open. Which cases are done is read from the part files
themselves, so a resumed sweep computes only the missing ones and never
duplicates a case. One writer at a time: the lock refuses a second sweep on the
same store.
"""

from __future__ import annotations

import datetime
import fcntl
import json
import os
import shutil
import uuid
from pathlib import Path
from typing import Any

from .._core.errors import ConfigError
from .._version import __version__

__all__ = ["FORMAT", "SweepStore"]

FORMAT = "servoctc-sweep-store/1"


#: the keys of sweep.json a reader needs, and their types
_META_TYPES: dict[str, Any] = {
    "definition_sha256": str,
    "n_cases": int,
    "parameters": list,
    "metrics": list,
}


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _atomic_write(path: Path, write: Any) -> None:
    """``write(tmp_path)`` then fsync and rename to ``path``."""
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    dfd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


class SweepStore:
    """A sweep's results folder. Open with :meth:`create_or_resume` (writing) or
    :meth:`open` (reading)."""

    def __init__(self, path: str | Path, meta: dict[str, Any]) -> None:
        self.path = Path(path)
        self.meta = meta
        self._lock_fd: int | None = None

    # -- opening --------------------------------------------------------------------
    @staticmethod
    def _read_meta(path: Path) -> dict[str, Any]:
        f = path / "sweep.json"
        if not f.is_file():
            raise ConfigError(
                f"{path}: not a sweep store (no sweep.json); give the --out of a sweep"
            )
        try:
            meta = json.loads(f.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{f}: damaged; not valid JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise ConfigError(f"{f}: damaged; a JSON {type(meta).__name__}, expected an object")
        if meta.get("format") != FORMAT:
            raise ConfigError(f"{path}: store format {meta.get('format')!r}; expected {FORMAT!r}")
        bad = [k for k, t in _META_TYPES.items() if not isinstance(meta.get(k), t)]
        if bad or isinstance(meta.get("n_cases"), bool) or meta["n_cases"] < 0:
            raise ConfigError(
                f"{f}: damaged; {', '.join(bad) or 'n_cases'} missing or of the wrong type"
            )
        return meta

    @classmethod
    def open(cls, path: str | Path) -> SweepStore:
        """An existing store, for reading."""
        path = Path(path)
        return cls(path, cls._read_meta(path))

    @classmethod
    def create_or_resume(
        cls,
        path: str | Path,
        *,
        definition: dict[str, Any],
        definition_sha256: str,
        n_cases: int,
        parameters: list[str],
        metrics: list[str],
        extra_files: dict[str, str],
        overwrite: bool = False,
    ) -> SweepStore:
        """Open ``path`` for writing: a new store, or the same sweep's store to resume.

        Refuses (ConfigError) a folder that is not an empty folder or a store, a store
        of a different sweep definition, and a store another sweep is writing;
        ``overwrite=True`` deletes an existing store first (never any other folder).
        """
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise ConfigError(f"--out {str(path)!r} is a file; expected a folder for the store")
        is_store = (path / "sweep.json").is_file()
        if not is_store and _creation_skeleton(path, extra_files):
            if _lock_held(path / ".lock"):  # another process is creating it right now
                raise ConfigError(
                    f"{path}: the store is being created by another sweep process; wait for "
                    "it and run the same command again to resume, or choose another --out"
                )
            # else a creation that died before its sweep.json: created again below
        elif path.is_dir() and any(path.iterdir()) and not is_store:
            raise ConfigError(
                f"--out {str(path)!r} is a non-empty folder that is not a sweep store; "
                "choose a new folder"
            )
        if is_store and overwrite:
            old = cls._read_meta(path)  # only ever delete a sweep store
            store = cls(path, old)
            store._lock()
            shutil.rmtree(path / "cases", ignore_errors=True)
            shutil.rmtree(path / "trajectories", ignore_errors=True)
            (path / "sweep.json").unlink()
            store._unlock()
            is_store = False
        if is_store:
            meta = cls._read_meta(path)
            if meta["definition_sha256"] != definition_sha256:
                changed = _changed_parts(meta.get("definition"), definition)
                raise ConfigError(
                    f"{path}: the store holds a different sweep (definition "
                    f"{meta['definition_sha256'][:12]}, this one {definition_sha256[:12]}"
                    f"{'; changed: ' + changed if changed else ''}); resume only with the same "
                    "sweep file, base scenario, model and gains files, or pass --overwrite "
                    "or another --out"
                )
            store = cls(path, meta)
            store._lock()
            store._clean_tmp()
            return store
        path.mkdir(parents=True, exist_ok=True)
        meta = {
            "format": FORMAT,
            "servoctc_version": __version__,
            "created": _now(),
            "definition_sha256": definition_sha256,
            "n_cases": n_cases,
            "parameters": parameters,
            "metrics": metrics,
            "definition": definition,
        }
        store = cls(path, meta)
        try:  # the lock first: a second process sees a store being created, not a folder
            store._lock()
        except ConfigError:
            raise ConfigError(
                f"{path}: the store is being created by another sweep process; wait for it "
                "and run the same command again to resume, or choose another --out"
            ) from None
        if (path / "sweep.json").is_file():  # created by another process in the meantime
            store._unlock()
            return cls.create_or_resume(
                path,
                definition=definition,
                definition_sha256=definition_sha256,
                n_cases=n_cases,
                parameters=parameters,
                metrics=metrics,
                extra_files=extra_files,
            )
        (path / "cases").mkdir(exist_ok=True)
        (path / "trajectories").mkdir(exist_ok=True)
        for name, text in extra_files.items():
            _atomic_write(path / name, lambda p, t=text: p.write_text(t))
        _atomic_write(path / "sweep.json", lambda p: p.write_text(json.dumps(meta, indent=1)))
        return store

    def _lock(self) -> None:
        fd = os.open(self.path / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise ConfigError(
                f"{self.path}: another sweep is writing this store; wait for it or stop it"
            ) from None
        self._lock_fd = fd

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    def close(self) -> None:
        self._unlock()

    def __enter__(self) -> SweepStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _clean_tmp(self) -> None:
        for sub in ("cases", "trajectories"):
            for f in (self.path / sub).glob(".*.tmp"):
                f.unlink(missing_ok=True)

    # -- properties -----------------------------------------------------------------
    @property
    def n_cases(self) -> int:
        return int(self.meta["n_cases"])

    @property
    def parameters(self) -> list[str]:
        return list(self.meta["parameters"])

    @property
    def metrics(self) -> list[str]:
        return list(self.meta["metrics"])

    def parts(self) -> list[Path]:
        return sorted((self.path / "cases").glob("part-*.parquet"))

    # -- writing --------------------------------------------------------------------
    def write_rows(self, rows: list[dict[str, Any]]) -> Path:
        """One part file holding ``rows`` (atomic)."""
        import pandas as pd

        if not rows:
            raise ValueError("write_rows: no rows")
        df = pd.DataFrame(rows)
        first = int(df["case"].min())
        name = f"part-{first:09d}-{uuid.uuid4().hex[:8]}.parquet"
        path = self.path / "cases" / name
        _atomic_write(path, lambda p: df.to_parquet(p, engine="pyarrow", index=False))
        return path

    def write_trajectory(self, case: int, dataset: Any) -> Path:
        """The full time series of one case as netCDF (atomic)."""
        path = self.path / "trajectories" / f"case-{case:09d}.nc"
        _atomic_write(path, lambda p: dataset.to_netcdf(p, engine="h5netcdf"))
        return path

    def finish(self, summary: dict[str, Any]) -> None:
        """Record that a run of the sweep ended (sweep.json ``runs``)."""
        self.meta.setdefault("runs", []).append({"ended": _now(), **summary})
        _atomic_write(
            self.path / "sweep.json", lambda p: p.write_text(json.dumps(self.meta, indent=1))
        )

    # -- reading --------------------------------------------------------------------
    def read(self) -> Any:
        """All finished cases as a DataFrame sorted by ``case`` (index = case)."""
        import pandas as pd

        self.done()  # every part readable, no case twice, none outside the sweep
        frames = [self._read_part(p) for p in self.parts()]
        if not frames:
            cols = ["case", "status", "error_type", "error", "failed_at_s"]
            return pd.DataFrame(columns=cols + self.parameters + self.metrics).set_index("case")
        df = pd.concat(frames, ignore_index=True).sort_values("case")
        return df.set_index("case", drop=False).rename_axis(None)

    def _read_part(self, path: Path, columns: list[str] | None = None) -> Any:
        """One part file as a DataFrame; a damaged part is a ConfigError naming it."""
        import pandas as pd
        import pyarrow as pa

        try:
            return pd.read_parquet(path, engine="pyarrow", columns=columns)
        except (OSError, ValueError, KeyError, pa.ArrowException) as exc:
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ConfigError(
                f"{path}: damaged part file ({msg}); delete it and run the sweep again to "
                "recompute its cases"
            ) from None

    def done(self) -> set[int]:
        """Indices of the finished cases. A part that cannot be read, a case in two parts
        (a copied part file) or a case outside the sweep is a ConfigError: the store
        would otherwise count more cases than the sweep has."""
        where: dict[int, Path] = {}
        n = self.n_cases
        for p in self.parts():
            cases = self._read_part(p, ["case"])["case"].tolist()
            for c in map(int, cases):
                if c in where:
                    raise ConfigError(
                        f"{self.path}: case {c} is in two part files ({where[c].name} and "
                        f"{p.name}); a part was copied: delete one of them"
                    )
                if not 0 <= c < n:
                    raise ConfigError(
                        f"{p}: case {c} is outside the sweep's {n} cases; the part belongs "
                        "to another sweep: delete it"
                    )
                where[c] = p
        return set(where)

    def trajectory(self, case: int) -> Any:
        """The stored trajectory of ``case`` as an xarray Dataset."""
        import xarray as xr

        path = self.path / "trajectories" / f"case-{case:09d}.nc"
        if not path.is_file():
            raise ConfigError(f"{self.path}: no trajectory stored for case {case}")
        return xr.load_dataset(path, engine="h5netcdf")


def _creation_skeleton(path: Path, extra_files: dict[str, str]) -> bool:
    """Whether ``path`` holds only what :meth:`SweepStore.create_or_resume` writes before
    the store's ``sweep.json`` (its lock, empty ``cases`` and ``trajectories``, the copies
    of the sweep files and their temporaries): a store being created, or whose creation
    died."""
    if not (path / ".lock").is_file():
        return False
    allowed = {".lock", "cases", "trajectories", *extra_files}
    for p in path.iterdir():
        if p.name in ("cases", "trajectories"):
            if not p.is_dir() or any(p.iterdir()):
                return False
        elif p.name not in allowed and not (p.name.startswith(".") and p.name.endswith(".tmp")):
            return False
    return True


def _lock_held(lock: Path) -> bool:
    """Whether another process holds the store's lock file ``lock``."""
    try:
        fd = os.open(lock, os.O_RDWR)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # closing releases a lock taken here
    return False


def _changed_parts(old: Any, new: dict[str, Any]) -> str:
    """What differs between a stored sweep definition and this one, in words (the sweep
    file, the base scenario, or a named model or gains file); empty if unknown."""
    if not isinstance(old, dict):
        return ""
    parts = []
    if old.get("sweep") != new.get("sweep"):
        parts.append("the sweep file")
    if old.get("base_scenario") != new.get("base_scenario"):
        parts.append("the base scenario")
    of, nf = old.get("files") or {}, new.get("files") or {}
    for key in sorted(set(of) | set(nf)):
        a, b = of.get(key) or {}, nf.get(key) or {}
        for name in sorted(set(a) | set(b)):
            if a.get(name) != b.get(name):
                parts.append(f"{key} {name!r}")
    return ", ".join(parts)
