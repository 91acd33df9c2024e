"""``python -m servoctc`` is the ``servoctc`` command."""

from .cli import entry

entry()
