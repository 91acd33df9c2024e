"""Deprecated alias of :mod:`servoctc.analysis.tuning`, kept for one release.

The module moved in the layered layout (docs/architecture.md): import from the new path.
"""

import sys

from .analysis import tuning as _module

sys.modules[__name__] = _module
