"""Deprecated alias of :mod:`servoctc.backends.compiled`, kept for one release.

The module moved in the layered layout (docs/architecture.md): import from the new path.
"""

import sys

from .backends import compiled as _module

sys.modules[__name__] = _module
