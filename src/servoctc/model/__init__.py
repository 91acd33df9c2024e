"""Layer 2: the assembled model (``M``, ``Q_g``, ``H(q)``, ``phi``, ``g``), its structural
check, model files and the built-in model files.

Imports elements and _core only.
"""

from .model import Model

__all__ = ["Model"]
