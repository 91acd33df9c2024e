"""Executors: one interface, three ways to run the chunks of a sweep.

The runner only calls :meth:`Executor.imap_unordered` (``fn(item)`` for every
item, results yielded as they complete, in any order) and :meth:`Executor.close`.
``fn`` and the items must be picklable (module-level functions and plain data):
CasADi objects are not, so workers receive case specifications and build
models and controllers themselves, once per process (see
:func:`servoctc.scenario.files.build_model`'s cache).

* :class:`SerialExecutor` -- in this process, in order;
* :class:`ProcessExecutor` -- local processes (``concurrent.futures``, ``spawn``
  start method), default one per core;
* :class:`DaskExecutor` -- Dask distributed: a running scheduler
  (``address="tcp://HOST:PORT"``) or a ``LocalCluster`` of ``n_workers``
  single-threaded worker processes. Remote workers need servoctc installed.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import sys
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from .._core.errors import ConfigError
from .._core.validate import integer

__all__ = ["DaskExecutor", "Executor", "ProcessExecutor", "SerialExecutor", "make_executor"]

#: tasks a :class:`ProcessExecutor` keeps submitted per worker (a short queue, so that no
#: worker waits, without submitting every chunk at once)
QUEUED_PER_WORKER = 2
#: how long a :class:`DaskExecutor` waits to connect to a scheduler
DASK_CONNECT_TIMEOUT = "10s"


def cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


class Executor(ABC):
    """Runs ``fn`` over items; subclasses say where.

    Contract: :meth:`imap_unordered` yields ``fn(item)`` once per item as each
    finishes; an exception raised by ``fn`` propagates (the sweep's worker function
    catches per-case failures itself, so this means a broken worker). Leaving the
    iterator early (or Ctrl-C) must cancel the work not yet started. Use as a
    context manager or call :meth:`close`.
    """

    name: str = "executor"

    @property
    @abstractmethod
    def workers(self) -> int:
        """Number of parallel workers (for chunking and rates)."""

    @abstractmethod
    def imap_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        """``fn(item)`` for every item, yielded as they complete."""

    def close(self) -> None:
        """Release workers (idempotent); nothing to release by default."""
        return None

    def describe(self) -> dict[str, Any]:
        return {"executor": self.name, "workers": self.workers}

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialExecutor(Executor):
    """In the calling process, in order."""

    name = "serial"

    @property
    def workers(self) -> int:
        return 1

    def imap_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        for item in items:
            yield fn(item)


#: how often a worker checks that its parent is alive, s (where the kernel cannot tell it)
PARENT_POLL_S = 1.0


def _exit_with_parent(parent: int) -> None:
    """Worker initializer: the worker ends when the parent process dies (SIGTERM, kill
    -9, a crash), so that no worker (nor, with them gone, the resource tracker) is left
    orphaned. On Linux the kernel sends SIGKILL (``PR_SET_PDEATHSIG``); everywhere a
    daemon thread also checks the parent's pid every :data:`PARENT_POLL_S` seconds."""
    import signal
    import threading
    import time

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the thread below
            pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="servoctc-parent-watch", daemon=True).start()


class ProcessExecutor(Executor):
    """Local worker processes (``ProcessPoolExecutor``, ``spawn`` by default: safe with
    threads and CasADi in the parent). Processes live as long as the executor, so
    per-process caches (built models) are reused across chunks."""

    name = "processes"

    def __init__(self, workers: int | None = None, *, start_method: str = "spawn") -> None:
        self._n = (
            cpu_count() if workers is None else integer("ProcessExecutor", "workers", workers, 1)
        )
        if start_method not in multiprocessing.get_all_start_methods():
            raise ConfigError(
                f"ProcessExecutor: start_method={start_method!r} is invalid; expected one of "
                f"{multiprocessing.get_all_start_methods()}"
            )
        self.start_method = start_method
        self._pool: Any = None

    @property
    def workers(self) -> int:
        return self._n

    def _get_pool(self) -> Any:
        from concurrent.futures import ProcessPoolExecutor

        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self._n,
                mp_context=multiprocessing.get_context(self.start_method),
                initializer=_exit_with_parent,
                initargs=(os.getpid(),),
            )
        return self._pool

    def imap_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        from concurrent.futures import FIRST_COMPLETED, wait

        pool = self._get_pool()
        todo = iter(items)
        pending: set[Any] = set()
        try:
            # keep every worker busy with a little queue, without submitting everything
            for item in todo:
                pending.add(pool.submit(fn, item))
                if len(pending) >= QUEUED_PER_WORKER * self._n:
                    break
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    nxt = next(todo, None)
                    if nxt is not None:
                        pending.add(pool.submit(fn, nxt))
                    yield fut.result()
        finally:
            for fut in pending:
                fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    """Dask distributed: connect to ``address`` or start a ``LocalCluster`` of
    ``n_workers`` single-threaded processes (default one per core)."""

    name = "dask"

    def __init__(self, address: str | None = None, *, n_workers: int | None = None) -> None:
        from distributed import Client, LocalCluster

        if address is not None and n_workers is not None:
            raise ConfigError("DaskExecutor: give a scheduler address or n_workers, not both")
        self.address = address
        self._cluster = None
        self._workers = 1
        if address is None:
            n = (
                cpu_count()
                if n_workers is None
                else integer("DaskExecutor", "n_workers", n_workers, 1)
            )
            self._cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self._client = Client(self._cluster)
        else:
            _check_address(address)
            try:
                self._client = Client(address, timeout=DASK_CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError, TypeError) as exc:
                raise ConfigError(
                    f"--dask-scheduler {address!r}: cannot connect ({exc}); start a scheduler "
                    "there (dask scheduler) or use --dask-local N"
                ) from None

    @property
    def workers(self) -> int:
        """Worker threads known to the scheduler (the last count once closed)."""
        if self._client is not None:
            info = self._client.scheduler_info()
            n = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())
            self._workers = max(1, n)
        return self._workers

    def imap_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        from distributed import as_completed

        futures = [self._client.submit(fn, item, pure=False) for item in items]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            self._client.cancel([f for f in futures if not f.done()])

    def describe(self) -> dict[str, Any]:
        return {
            "executor": self.name,
            "workers": self.workers,
            "scheduler": self.address or "LocalCluster",
        }

    def close(self) -> None:
        if getattr(self, "_client", None) is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None


#: the transports a scheduler address may name
DASK_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def _check_address(address: object) -> None:
    """A scheduler address ``SCHEME://HOST:PORT`` (ConfigError naming what is wrong)."""
    import re

    expected = "expected tcp://HOST:PORT (or tls://, ws://, wss://, ucx://)"
    m = re.fullmatch(r"([a-z]+)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):([0-9]+)", str(address))
    if not isinstance(address, str) or m is None:
        raise ConfigError(f"--dask-scheduler {address!r} is invalid; {expected}")
    if m.group(1) not in DASK_SCHEMES:
        raise ConfigError(
            f"--dask-scheduler {address!r}: scheme {m.group(1)!r} is invalid; {expected}"
        )
    if not 1 <= int(m.group(3)) <= 65535:
        raise ConfigError(
            f"--dask-scheduler {address!r}: port {m.group(3)} is invalid; expected 1 to 65535"
        )


def make_executor(
    kind: str | None = None,
    *,
    workers: int | None = None,
    dask_local: int | None = None,
    dask_scheduler: str | None = None,
) -> Executor:
    """The executor the CLI options ask for (default: local processes, all cores)."""
    if dask_local is not None and dask_scheduler is not None:
        raise ConfigError("--dask-local and --dask-scheduler exclude each other; give one")
    dask = dask_local is not None or dask_scheduler is not None
    if kind is None:
        kind = "dask" if dask else "processes"
    if dask and kind != "dask":
        raise ConfigError(f"--dask-local/--dask-scheduler need --executor dask, not {kind!r}")
    if kind == "serial":
        return SerialExecutor()
    if kind == "processes":
        return ProcessExecutor(workers)
    if kind == "dask":
        if workers is not None and dask_local is None and dask_scheduler is None:
            dask_local = workers
        return DaskExecutor(dask_scheduler, n_workers=dask_local)
    raise ConfigError(f"executor={kind!r} is invalid; expected 'serial', 'processes' or 'dask'")
