"""Deprecated alias of :mod:`servoctc._core.errors`, kept for one release.

The module moved in the layered layout (docs/architecture.md): import from the new path.
"""

import sys

from ._core import errors as _module

sys.modules[__name__] = _module
