"""Deprecated alias of :mod:`servoctc.simulation.limits`, kept for one release.

The module moved in the layered layout (docs/architecture.md): import from the new path.
"""

import sys

from .simulation import limits as _module

sys.modules[__name__] = _module
