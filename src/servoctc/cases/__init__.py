"""The built-in cases: one module per built-in model with the Python side of its case
(``servoctc.cases.acroboter_planar``, ``.acroboter_spatial``, ``.crane``, ``.crane_winch``,
``.two_link_arm``, ``.cart_pole``, ``.mass_spring_chain``, ``.two_mass_nmp``): the
scenario builder, the reference in code and the closed forms the tests check against.

The definitions are files, found by globbing their folders: the model files in
:mod:`servoctc.model.library` (:func:`~servoctc.model.library.builtin_models`), the
scenario files in :mod:`servoctc.scenario.library`
(:func:`~servoctc.scenario.library.builtin_scenarios`). A case module reads them, and
:func:`scenario_builder` makes the ``scenario()`` of a built-in scenario file:

>>> from servoctc.cases import scenario_builder
>>> crane = scenario_builder("crane")
>>> sc = crane(t_final=1.0)
>>> sc.name, sc.t_final, sc.model.name
('crane', 1.0, 'crane')
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from typing import Any

from ..scenario.files import builtin_scenario
from ..scenario.library import builtin_scenario_path
from ..scenario.scenario import Scenario

__all__ = ["scenario_builder"]


def scenario_builder(
    name: str, doc: str | None = None, *, module: str | None = None
) -> Callable[..., Scenario]:
    """The ``scenario()`` builder of the built-in scenario file ``name``
    (:mod:`servoctc.scenario.library`): a function of keyword overrides that returns
    :func:`~servoctc.scenario.files.builtin_scenario` of ``name`` on a new model.

    The builder's overrides (``None``: the file's value): ``parameters`` (some of the
    model's physical parameters, SI), ``t_final`` and ``h`` (s), ``KP`` and ``KD`` (the
    gains, any form :class:`~servoctc.Scenario` takes) and any other field of
    :class:`~servoctc.Scenario` by its name. ``doc`` is the builder's docstring (default
    a line naming the file); ``module`` the module it is documented in (default the
    caller's, as :func:`collections.namedtuple` does). An unknown ``name`` raises
    :class:`~servoctc.ConfigError` at once."""
    builtin_scenario_path(name)  # an unknown name fails here, not at the first call

    def scenario(
        *,
        t_final: float | None = None,
        h: float | None = None,
        parameters: Mapping[str, float] | None = None,
        KP: Any = None,
        KD: Any = None,
        **changes: Any,
    ) -> Scenario:
        return builtin_scenario(
            name, parameters=parameters, t_final=t_final, h=h, KP=KP, KD=KD, **changes
        )

    scenario.__doc__ = doc or (
        f"The scenario file ``{name}.toml``, with optional overrides (``None``: the file's)."
    )
    if module is None:
        module = sys._getframe(1).f_globals.get("__name__", __name__)
    scenario.__module__ = module
    return scenario
