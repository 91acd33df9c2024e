"""The built-in scenarios, one TOML scenario file each: the one definition of each.

Every ``*.toml`` of this package's folder is a built-in scenario (found by globbing, so
a file added there is one), except the gains files ``*_gains.toml`` that scenarios read:

* ``paper`` -- the paper's case (planar ACROBOTER, Sec. 4, Fig. 3): what ``servoctc run``
  runs, :func:`servoctc.cases.acroboter_planar.paper_scenario`;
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
  (:func:`servoctc.cases.crane.scenario` and so on);
* ``double_pendulum_crane`` -- a load on a double pendulum below a cart: index 7 at rest,
  non-minimum phase in motion (docs/inversion.md, "High-index tasks at the usual step");
  ``double_pendulum_crane_stable`` -- its move at h = 0.01 s by the optimal-control
  inverse in closed loop (``[inversion] method = "optimal"``).
* ``elastic_arm_stable`` -- a two-link arm with a passive elastic elbow, its tip angle the
  task: non-minimum phase, run by the stable inverse (docs/inversion.md, "A flexible arm").

The repository's ``scenarios/<name>.toml`` are symbolic links to these files.

>>> builtin_scenarios()[:5]
('cart_pole', 'crane', 'crane_winch', 'double_pendulum_crane', 'double_pendulum_crane_stable')
>>> builtin_scenario_path("crane").name
'crane.toml'
"""

from __future__ import annotations

from pathlib import Path

from ..._core.packaged import toml_names, toml_path

__all__ = ["GAINS_SUFFIX", "builtin_scenario_path", "builtin_scenarios"]

#: the stem ending of the gains files shipped beside the scenarios that read them
#: (``spatial_gains.toml``): not scenarios
GAINS_SUFFIX = "_gains"


def builtin_scenarios() -> tuple[str, ...]:
    """Names of the built-in scenario files: every ``*.toml`` of this package's folder
    but the gains files (``*_gains.toml``), in name order."""
    return toml_names(__name__, GAINS_SUFFIX)


def builtin_scenario_path(name: str) -> Path:
    """Path of the built-in scenario file ``name`` (see :func:`builtin_scenarios`)."""
    return toml_path(__name__, name, "built-in scenario", GAINS_SUFFIX)
