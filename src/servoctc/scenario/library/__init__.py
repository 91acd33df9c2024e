"""The built-in scenarios, one TOML scenario file each: the one definition of each.

* ``paper`` -- the paper's case (planar ACROBOTER, Sec. 4, Fig. 3): what ``servoctc run``
  runs, :func:`servoctc.models.acroboter_planar.paper_scenario`;
* ``spatial``, ``spatial_ramps`` -- the spatial ACROBOTER (``acroboter_spatial``) on the
  paper's task carried into space, with C2 (quintic) steps or the paper's ramps; both read
  the tuned gains ``spatial_gains.toml`` shipped beside them;
* ``paper_bounded`` -- the paper's task with cables that cannot push (T_min = 5 N), solved
  by the bounded step solver (:class:`servoctc.solvers.Bounded`);
* ``spatial_fast_bounded`` -- the spatial task with O's move in 0.5 s instead of 2 s and
  cables that cannot push (T_min = 5 N on F_1 to F_4), solved by the bounded step solver;
* ``spatial_6fans`` -- the spatial task on the six-fan robot (``acroboter_spatial_6fans``:
  12 inputs for 9 servo-constraints, fans 0..40 N), solved by the bounded step solver;
* ``crane``, ``two_link_arm``, ``cart_pole`` -- the benchmark systems
  (:func:`servoctc.models.crane.scenario` and so on).

The repository's ``scenarios/<name>.toml`` are symbolic links to these files.

>>> builtin_scenarios()[:5]
('paper', 'paper_bounded', 'spatial', 'spatial_ramps', 'spatial_fast_bounded')
>>> builtin_scenario_path("crane").name
'crane.toml'
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..._core.errors import ConfigError

__all__ = ["builtin_scenario_path", "builtin_scenarios"]

_BUILTIN = (
    "paper",
    "paper_bounded",
    "spatial",
    "spatial_ramps",
    "spatial_fast_bounded",
    "spatial_6fans",
    "crane",
    "two_link_arm",
    "cart_pole",
    "crane_winch",
    "mass_spring_chain",
    "two_mass_nmp",
)


def builtin_scenarios() -> tuple[str, ...]:
    """Names of the built-in scenario files."""
    return _BUILTIN


def builtin_scenario_path(name: str) -> Path:
    """Path of the built-in scenario file ``name`` (see :func:`builtin_scenarios`)."""
    if name not in _BUILTIN:
        raise ConfigError(
            f"unknown built-in scenario {name!r}; expected one of {', '.join(_BUILTIN)}"
        )
    return Path(str(resources.files(__name__).joinpath(f"{name}.toml")))
