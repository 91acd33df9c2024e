"""The folder of an inversion (``servoctc invert``): ``feedforward.csv`` and
``feedforward.json``, written atomically (:mod:`servoctc.output.atomic`): a failure
leaves an earlier inversion in the folder as it was.

* ``feedforward.csv``: :meth:`~servoctc.inversion.FeedforwardResult.to_pandas`, floats
  as ``%.17g`` (they read back to the bit), one header line;
* ``feedforward.json``: :meth:`~servoctc.inversion.FeedforwardResult.to_dict`, written
  last (it marks the folder as an inversion's).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from .atomic import atomic_folder

if TYPE_CHECKING:
    from ..inversion.result import FeedforwardResult

__all__ = ["FEEDFORWARD_CSV", "FEEDFORWARD_JSON", "write_feedforward"]

FEEDFORWARD_CSV = "feedforward.csv"
FEEDFORWARD_JSON = "feedforward.json"


def write_feedforward(result: FeedforwardResult, out: str | Path) -> dict[str, Path]:
    """Write ``result`` into the folder ``out`` (replacing an earlier inversion there);
    the paths written."""
    out = Path(out)
    with atomic_folder(out, marker=FEEDFORWARD_JSON) as tmp:
        result.to_pandas().to_csv(tmp / FEEDFORWARD_CSV, index=False, float_format="%.17g")
        (tmp / FEEDFORWARD_JSON).write_text(json.dumps(result.to_dict(), indent=2) + "\n")
    return {"csv": out / FEEDFORWARD_CSV, "json": out / FEEDFORWARD_JSON}
