"""Reference signals ``p(t)`` for the servo-constraints ``g(q) - p(t) = 0``.

* :mod:`.profiles` -- a :class:`Profile` is a scalar function of time held as a CasADi
  ``SX`` expression of one time symbol :data:`T`, so that it can be evaluated,
  differentiated exactly and code-generated together with the model; rest-to-rest steps
  :func:`ramp` (the paper's), :func:`quintic`, :func:`blended_ramp`, :func:`smoothstep`;
* :mod:`.tables` -- :func:`table`, a profile through tabulated knots (values, rates,
  accelerations: linear, C1 or C2 Hermite pieces), what a plan writes;
* :mod:`.reference` -- a :class:`Reference` pairs one profile with each task output of a
  model.
"""

from .profiles import (
    SMOOTHSTEP_MAX_ORDER,
    Profile,
    T,
    blended_ramp,
    constant,
    profile,
    quintic,
    ramp,
    smoothstep,
    smoothstep_coefficients,
)
from .reference import Reference
from .tables import table

__all__ = [
    "SMOOTHSTEP_MAX_ORDER",
    "Profile",
    "Reference",
    "T",
    "blended_ramp",
    "constant",
    "profile",
    "quintic",
    "ramp",
    "smoothstep",
    "smoothstep_coefficients",
    "table",
]
