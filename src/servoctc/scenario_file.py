"""Deprecated alias of :mod:`servoctc.scenario.files`, kept for one release.

The module moved in the layered layout (docs/architecture.md): import from the new path.
"""

import sys

from .scenario import files as _module

sys.modules[__name__] = _module
