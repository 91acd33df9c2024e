"""Per-case summary metrics of a sweep: one flat row per case.

The row is the flat metrics row of :mod:`servoctc.simulation.metrics` (the one place
metrics are computed, for single runs, sweeps and run comparisons), where its columns
and the settling rule are documented: ``servo_error_max.<o>``,
``servo_error_final.<o>``, ``settled.<o>``, ``settling_time.<o>``,
``max_constraint_violation_m``, ``min_tension.<c>`` (``<c>`` a cable: a unilateral
input of the model), ``peak_input.<u>``, Newton counts, ``wall_time_s`` and
``cpu_time_s`` (added by the runner). The sweep file's ``[metrics]`` gives the
settling band ``settle_tol`` and hold ``settle_hold``. A failed case has NaN metrics
and ``settled = False`` (:func:`failed_metrics`).
"""

from __future__ import annotations

import json
from typing import Any

from ..simulation.metrics import case_metrics, failed_metrics, metric_columns

__all__ = ["ROW_COLUMNS", "case_metrics", "failed_metrics", "metric_columns", "scalar"]

#: the bookkeeping columns of every row, before the parameters and the metrics
ROW_COLUMNS = ("case", "status", "error_type", "error", "failed_at_s")


def scalar(v: Any) -> Any:
    """Parameter values as Parquet-friendly scalars (vectors as JSON text)."""
    if isinstance(v, bool | int | float | str):
        return v
    return json.dumps(v)
