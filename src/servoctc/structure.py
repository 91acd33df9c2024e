"""Deprecated alias of :mod:`servoctc.model.structure`, kept for one release.

The module moved in the layered layout (docs/architecture.md): import from the new path.
"""

import sys

from .model import structure as _module

sys.modules[__name__] = _module
