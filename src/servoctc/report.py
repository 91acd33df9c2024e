"""Deprecated alias of :mod:`servoctc.output.report`, kept for one release.

The module moved in the layered layout (docs/architecture.md): import from the new path.
"""

import sys

from .output import report as _module

sys.modules[__name__] = _module
