r"""Tendons of the MJCF import: a two-site spatial tendon as a cable, its spring-damper.

What maps (exactly), for a spatial tendon through exactly two sites ``s1``, ``s2``
(``<tendon><spatial><site site="s1"/><site site="s2"/></spatial></tendon>``), no wrapping
geom and no pulley:

* a ``motor`` on it is a :class:`~servoctc.elements.Cable` named after the actuator
  between the two sites' points (:attr:`ImportedMjcf.site_points`), of gear
  ``-gain * gear`` so that its input is MuJoCo's ``ctrl``::

      s1 o-->  - - - - - - - - - -  <--o s2        L = |r_s2 - r_s1|,  n = (r_s2 - r_s1) / L
         T n                          -T n

      MuJoCo:   Q = gain gear ctrl (dL/dq)^T        (a positive force lengthens the tendon)
      servoctc: Q = H u = (J_s1 - J_s2)^T n  T  = -(dL/dq)^T T,    T = cable gear * u
      so        u = ctrl  with  cable gear = -gain * gear,   T = -gain gear ctrl

  a cable pulls (``T > 0``) under a negative ``ctrl`` (of a motor of positive gear).
  Its ``ctrlrange`` becomes the input's limits as for joint motors: ``[-F, 0]`` is a cable
  that cannot push. A cable of negative gear is not *unilateral* in servoctc's sense
  (an input that must stay ``>= 0``; :class:`~servoctc.elements.Cable`): MuJoCo's tendon
  motor pushes as well as pulls unless its ``ctrlrange`` says otherwise;
* its ``stiffness``, ``springlength`` and ``damping`` are a
  :class:`~servoctc.elements.SpringDamper` named after the tendon (tension
  ``k (L - L0) + c dL/dt``, MuJoCo's passive tendon force), ``L0`` MuJoCo's
  ``tendon_lengthspring`` (its length at ``qpos0`` by default);
* a tendon with neither a motor nor a spring or damper exerts no force: it is not
  imported (a warning says so).

Refused by name, in one line: fixed tendons (on joint coordinates), wrapping geoms
(spheres, cylinders), pulleys, more or fewer than two sites, a limited tendon (a length
range: servoctc models no tendon limits), its friction loss, armature, polynomial or
plastic stiffness and damping, slip or caps, a dead-band spring (two different
``springlength`` values), an actuator force range on it, and (planar import) two sites
that are not in one ``x``-``z`` plane, or a site on a body that only translates, away
from its origin.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .mjcf_common import EPS, disabled, identifier

__all__ = ["cable_entry", "check_tendons", "is_tendon_actuator", "tendon_forces"]


def is_tendon_actuator(mujoco: Any, m: Any, a: int) -> bool:
    """Whether actuator ``a`` acts on a tendon."""
    return int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_TENDON)


def check_tendons(mujoco: Any, m: Any, name: Any, fail: Callable[[str], Exception]) -> None:
    """Refuse by name every tendon that is not a two-site spatial tendon without limits,
    friction, armature or non-linear stiffness (module docstring)."""
    w = mujoco.mjtWrap
    geom_wraps = {int(w.mjWRAP_SPHERE): "sphere", int(w.mjWRAP_CYLINDER): "cylinder"}
    for t in range(m.ntendon):
        tn = name("tendon", t)
        adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
        types = [int(m.wrap_type[adr + i]) for i in range(num)]
        if int(w.mjWRAP_JOINT) in types:
            raise fail(
                f"tendon {tn!r} is a fixed tendon (on joint coordinates); the import maps "
                "two-site spatial tendons"
            )
        if int(w.mjWRAP_PULLEY) in types:
            raise fail(f"tendon {tn!r} goes through a pulley; not supported")
        for i, k in enumerate(types):
            if k in geom_wraps:
                geom = name("geom", int(m.wrap_objid[adr + i]))
                raise fail(
                    f"tendon {tn!r} wraps around the {geom_wraps[k]} geom {geom!r}; not supported"
                )
        if any(k != int(w.mjWRAP_SITE) for k in types) or num != 2:
            raise fail(
                f"tendon {tn!r} has {num} path elements; the import maps a spatial tendon "
                "through exactly two sites"
            )
        if m.tendon_limited[t]:
            lo, hi = (float(x) for x in m.tendon_range[t])
            raise fail(
                f"tendon {tn!r} is limited to [{lo:g}, {hi:g}]; servoctc does not model "
                "tendon limits"
            )
        extras = [  # (what, MjModel field, its value when absent)
            ("frictionloss", "tendon_frictionloss", 0),
            ("armature", "tendon_armature", 0),
            ("polynomial stiffness", "tendon_stiffnesspoly", 0),
            ("polynomial damping", "tendon_dampingpoly", 0),
            ("a spring yield (plasticity)", "tendon_springyield", 0),
            ("plasticity", "tendon_plasticadr", -1),
            ("slip", "tendon_slipadr", -1),
            ("caps", "tendon_capnum", 0),
        ]
        for what, field, absent in extras:
            value = getattr(m, field, None)  # fields of some MuJoCo versions only
            if value is not None and np.any(np.asarray(value[t]) != absent):
                raise fail(f"tendon {tn!r} has {what}; not supported")
        if m.tendon_actfrclimited[t]:
            raise fail(f"tendon {tn!r} has an actuator force range; not supported")
        lo, hi = (float(x) for x in m.tendon_lengthspring[t])
        if m.tendon_stiffness[t] > 0 and lo != hi:
            raise fail(
                f"tendon {tn!r} has a dead-band spring (springlength {lo:g} {hi:g}); the "
                "import maps one rest length"
            )


def _site_point(imp: Any, s: int, world: Callable[[Any], list[float]], tendon: str) -> str:
    """The point reference of site ``s`` (a fixed point for a site welded to the world)."""
    m = imp.m
    sn = imp.name("site", s)
    if sn in imp.site_points:
        return str(imp.site_points[sn])
    body = int(m.site_bodyid[s])
    if int(m.body_weldid[body]) == 0:
        key = identifier(sn, "site", imp.taken)
        imp.points[key] = world(imp.d.site_xpos[s])
        imp.site_points[sn] = key
        return key
    raise imp.fail(
        f"tendon {tendon!r}: site {sn!r} is on body {imp.name('body', body)!r}, which only "
        "translates, away from its origin; not imported"
    )


def _ends(imp: Any, t: int, world: Callable[[Any], list[float]]) -> tuple[str, str]:
    m = imp.m
    tn = imp.name("tendon", t)
    adr = int(m.tendon_adr[t])
    s1, s2 = int(m.wrap_objid[adr]), int(m.wrap_objid[adr + 1])
    if len(world(np.zeros(3))) == 2:  # the planar import: the tendon in an x-z plane
        y1, y2 = float(imp.d.site_xpos[s1][1]), float(imp.d.site_xpos[s2][1])
        if abs(y1 - y2) > EPS:
            raise imp.fail(
                f"tendon {tn!r}: its sites {imp.name('site', s1)!r} and "
                f"{imp.name('site', s2)!r} are not in one x-z plane (y = {y1:g}, {y2:g}); "
                "the planar import maps tendons in the plane"
            )
    return _site_point(imp, s1, world, tn), _site_point(imp, s2, world, tn)


def cable_entry(imp: Any, a: int, world: Callable[[Any], list[float]]) -> dict[str, Any]:
    """The model-file entry of the motor ``a`` on a tendon: a cable between its two sites'
    points, of gear ``-gain * gear`` (module docstring)."""
    m = imp.m
    a_, b_ = _ends(imp, int(m.actuator_trnid[a][0]), world)
    gear = -float(m.actuator_gainprm[a][0]) * float(m.actuator_gear[a][0])
    return {"type": "cable", "a": a_, "b": b_, "gear": gear}


def tendon_forces(imp: Any, data: dict[str, Any], world: Callable[[Any], list[float]]) -> None:
    """Each tendon's stiffness and damping as a spring-damper named after it; a tendon
    with no force (no motor, spring or damper) warned about and not imported."""
    m, mujoco = imp.m, imp.mujoco
    driven = {int(m.actuator_trnid[a][0]) for a in range(m.nu) if is_tendon_actuator(mujoco, m, a)}
    for t in range(m.ntendon):
        tn = imp.name("tendon", t)
        k = 0.0 if disabled(mujoco, m, "SPRING") else float(m.tendon_stiffness[t])
        c = 0.0 if disabled(mujoco, m, "DAMPER") else float(m.tendon_damping[t])
        if not (k or c):
            if t not in driven:
                imp.warnings.append(
                    f"tendon {tn!r} has no motor, stiffness or damping: it exerts no force "
                    "and is not imported"
                )
            continue
        a_, b_ = _ends(imp, t, world)
        rest = float(m.tendon_lengthspring[t][0]) if k else float(m.tendon_length0[t])
        if rest <= 0:
            raise imp.fail(f"tendon {tn!r} has the rest length {rest:g}; expected > 0")
        data.setdefault("forces", {})[identifier(tn, "tendon", imp.forces_taken)] = {
            "type": "spring_damper",
            "a": a_,
            "b": b_,
            "stiffness": k,
            "rest_length": rest,
            "damping": c,
        }
