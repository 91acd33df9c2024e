"""Built-in models and scenarios.

Each built-in model is a TOML model file shipped in this package's folder (the format is
in :mod:`servoctc.model.file` and ``docs/models.md``), found by globbing ``*.toml``; the
built-in cases built on them are in :mod:`servoctc.cases`:

* ``acroboter_planar`` -- the paper's planar ACROBOTER (:mod:`.acroboter_planar` builds
  it from :class:`~servoctc.model.library.acroboter_planar.AcroboterParameters`);
* ``acroboter_spatial`` -- the robot of the paper's Fig. 1 in space: climbing unit in the
  ceiling plane, connector, swinging unit (a ``RigidBody3D``) on three orienting cables
  with three ducted-fan pairs (:mod:`servoctc.cases.acroboter_spatial`);
* ``acroboter_spatial_6fans`` -- the same robot with each fan pair split into two fans
  that push in opposite directions (``F_Tkp``, ``F_Tkm``, thrust >= 0): 12 inputs for 9
  servo-constraints, a redundant input set that only the bounded solver runs;
* ``crane`` -- overhead crane with hoist (:mod:`servoctc.cases.crane`);
* ``double_pendulum_crane`` -- a cart with a hook on a 1 m rope and a load on a 0.5 m
  sling, one force on the cart, the load's x as the output (index 7 at rest);
* ``two_link_arm`` -- fully actuated two-link arm (:mod:`servoctc.cases.two_link_arm`);
* ``cart_pole`` -- cart-pole with the cart position as the output
  (:mod:`servoctc.cases.cart_pole`);
* ``crane_winch`` -- overhead crane with the rope on a winch (:mod:`servoctc.cases.crane_winch`);
* ``mass_spring_chain`` -- two masses and a spring, non-collocated output
  (:mod:`servoctc.cases.mass_spring_chain`, which builds any n);
* ``two_mass_nmp`` -- two-mass oscillator with the output beyond the second mass, a
  non-minimum-phase task (:mod:`servoctc.cases.two_mass_nmp`).

>>> builtin_models()[:5]
('acroboter_planar', 'acroboter_spatial', 'acroboter_spatial_6fans', 'cart_pole', 'crane')
>>> load_builtin("crane", {"m_load": 8.0}).M.diagonal().tolist()
[10.0, 8.0, 8.0]
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from ..._core.packaged import toml_names, toml_path
from ..file import ModelFile, read_model_file

if TYPE_CHECKING:
    from ..model import Model

__all__ = ["builtin_model_path", "builtin_models", "load_builtin", "read_builtin"]


def builtin_models() -> tuple[str, ...]:
    """Names of the built-in model files: every ``*.toml`` of this package's folder, in
    name order (a model file added there is a built-in model)."""
    return toml_names(__name__)


def builtin_model_path(name: str) -> Path:
    """Path of the built-in model file ``name`` (see :func:`builtin_models`)."""
    return toml_path(__name__, name, "built-in model")


def read_builtin(name: str, parameters: Mapping[str, float] | None = None) -> ModelFile:
    """The built-in model file ``name`` read with :func:`servoctc.model.file.read_model_file`
    (model, parameters, reference pose)."""
    return read_model_file(builtin_model_path(name), parameters)


def load_builtin(name: str, parameters: Mapping[str, float] | None = None) -> Model:
    """The :class:`~servoctc.Model` of the built-in model file ``name``, with optional
    overrides of its ``[parameters]``."""
    return read_builtin(name, parameters).model
