"""Deprecated alias of the names :mod:`servoctc.limits` had, kept for one release.

The module was split in the layered layout (docs/architecture.md): the input limits are
in :mod:`servoctc.simulation.limits`, the feasibility of a plan in
:mod:`servoctc.analysis.feasibility` and :func:`intervals` in
:mod:`servoctc.simulation.metrics`. Import from the new paths.
"""

from .analysis.feasibility import feasibility, ideal_inputs
from .simulation.limits import InputLimitError, InputLimits
from .simulation.metrics import intervals

__all__ = ["InputLimitError", "InputLimits", "feasibility", "ideal_inputs", "intervals"]
