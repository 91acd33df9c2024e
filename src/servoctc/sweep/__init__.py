"""Parameter sweeps and Monte Carlo studies over a scenario file.

Pipeline, one module each::

    sweep file --spec--> Sweep (cases by index) --runner--> executor (serial |
    processes | dask) --worker: build scenario, run, metrics--> store (Parquet
    part files, written as each chunk of cases finishes)

* :mod:`.spec` -- the sweep file and :class:`Sweep`: case ``i`` from its index
  and the seed alone;
* :mod:`.metrics` -- per-case summary metrics;
* :mod:`.executors` -- one interface, three executors;
* :mod:`.store` -- the results store (crash-safe, resumable);
* :mod:`.runner` -- :func:`run_sweep`, tying them together.
"""

from .executors import DaskExecutor, Executor, ProcessExecutor, SerialExecutor, make_executor
from .metrics import case_metrics
from .runner import SweepReport, run_case, run_sweep
from .spec import Sweep, load_sweep
from .store import SweepStore

__all__ = [
    "DaskExecutor",
    "Executor",
    "ProcessExecutor",
    "SerialExecutor",
    "Sweep",
    "SweepReport",
    "SweepStore",
    "case_metrics",
    "load_sweep",
    "make_executor",
    "run_case",
    "run_sweep",
]
