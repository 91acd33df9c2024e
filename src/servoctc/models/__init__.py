"""The built-in cases as public modules (``servoctc.models.acroboter_planar``,
``.acroboter_spatial``, ``.crane``,
``.two_link_arm``, ``.cart_pole``), each with its model and its scenario builder.

The definitions are files: the model files live in :mod:`servoctc.model.library`, the
scenario files in :mod:`servoctc.scenario.library`, and the builders here read them. This
package re-exports the model look-ups so that ``from servoctc.models import
builtin_models`` keeps working.

>>> from servoctc.models import builtin_models, load_builtin
>>> builtin_models()[:5]
('acroboter_planar', 'acroboter_spatial', 'acroboter_spatial_6fans', 'crane', 'two_link_arm')
>>> load_builtin("crane", {"m_load": 8.0}).M.diagonal().tolist()
[10.0, 8.0, 8.0]
"""

from ..model.library import builtin_model_path, builtin_models, load_builtin, read_builtin

__all__ = ["builtin_model_path", "builtin_models", "load_builtin", "read_builtin"]
