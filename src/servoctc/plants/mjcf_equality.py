r"""MuJoCo's equality constraints in the MJCF import (:mod:`servoctc.plants.mjcf_import`).

A ``<connect body1="A" body2="B" anchor="a"/>`` (or ``site1``/``site2``) between two
bodies of a **planar tree** closes a kinematic loop (a four-bar linkage). It is the
coincidence of two body-fixed points: the anchor ``a`` fixed on ``A`` (in ``A``'s frame)
and the point fixed on ``B`` that MuJoCo's compiler places there at ``qpos0``
(``eq_data[3:6]``, in ``B``'s frame; the world when ``body2`` is absent). In natural
coordinates that is a :class:`~servoctc.elements.PointCoincidence` (two rows, ``x`` and
``z``, named after the connect; the ``y`` row is zero at ``qpos0`` and stays zero in a
planar tree, whose bodies move in planes parallel to ``x, z``), between

* a basic point of a turning body when the anchor is one (its origin, its second basic
  point), else a local point ``"<body>_body.<connect>_<1|2>"`` of it;
* the origin of a body that only translates, when the anchor is there;
* a fixed point ``<connect>_<1|2>`` (the world, a body welded to it).

MuJoCo enforces a connect **softly** (``solref``, ``solimp``: a stiff spring-damper on the
violation, and the impedance below one); servoctc's constraint is exact. The import warns
about it, and the MuJoCo plant on the original file (:class:`MujocoFilePlant`) moves with
the file's own softness: the agreement with the Baumgarte plant is bounded by the
violation MuJoCo allows, not by the map (docs/models.md).

What cannot be represented exactly is refused by name, in one line
(:class:`~servoctc.plants.mjcf_import.MjcfImportError`, exit code 2): weld, joint, tendon,
flex and distance equalities; a connect in a spatial tree (the spatial import does not
map equalities); a connect whose two points differ in ``y`` at ``qpos0`` or lie in one
weld group; an anchor away from the origin of a body that only translates. An equality
inactive at ``qpos0`` (``active="false"``) is left out with a warning (MuJoCo does not
enforce it unless it is switched on).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["check_equalities", "connect_constraints", "is_spatial"]

_EPS = 1e-9


def is_spatial(mujoco: Any, m: Any) -> bool:
    """Whether the tree of ``m`` is not planar in ``(x, z)``: a free or ball joint, a hinge
    not about ``y`` or a slide with a ``y`` component (at ``qpos0``)."""
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    mujoco.mj_kinematics(m, d)
    jt = mujoco.mjtJoint
    for j in range(m.njnt):
        kind = int(m.jnt_type[j])
        if kind in (int(jt.mjJNT_FREE), int(jt.mjJNT_BALL)):
            return True
        axis = np.asarray(d.xaxis[j], dtype=float)
        if kind == int(jt.mjJNT_HINGE) and abs(abs(axis[1]) - 1) > _EPS:
            return True
        if kind == int(jt.mjJNT_SLIDE) and abs(axis[1]) > _EPS:
            return True
    return False


def check_equalities(
    mujoco: Any, m: Any, name: Any, fail: Any, *, spatial: bool | None = None
) -> None:
    """Refuse by name (``fail(message)`` is the one-line error to raise) every equality of
    ``m`` that the import cannot represent exactly (module docstring). ``spatial``: whether
    the tree is spatial (default :func:`is_spatial`); ``name(kind, k)`` names an object."""
    if not m.neq:
        return
    connect = int(mujoco.mjtEq.mjEQ_CONNECT)
    for k in range(m.neq):
        kind = int(m.eq_type[k])
        if kind != connect:
            what = mujoco.mjtEq(kind).name.removeprefix("mjEQ_").lower()
            raise fail(
                f"equality constraint {name('equality', k)!r} ({what}) is not supported (the "
                "import maps a connect between two bodies of a planar tree, exactly; MuJoCo "
                "has no other equality servoctc can represent)"
            )
    if spatial if spatial is not None else is_spatial(mujoco, m):
        raise fail(
            f"equality constraint {name('equality', 0)!r} (connect) in a spatial tree is not "
            "supported (the import maps connects of planar trees)"
        )


def _ends(imp: Any, k: int) -> list[tuple[int, np.ndarray, str | None]]:
    """The MuJoCo body, the world position (3-D, at ``qpos0``) and the site name (None for
    a connect between bodies) of each point of the connect ``k``."""
    m, d, mj = imp.m, imp.d, imp.mujoco
    if int(m.eq_objtype[k]) == int(mj.mjtObj.mjOBJ_SITE):
        sites = (int(m.eq_obj1id[k]), int(m.eq_obj2id[k]))
        return [
            (int(m.site_bodyid[s]), np.array(d.site_xpos[s], dtype=float), imp.name("site", s))
            for s in sites
        ]
    out = []
    ends = ((int(m.eq_obj1id[k]), m.eq_data[k][0:3]), (int(m.eq_obj2id[k]), m.eq_data[k][3:6]))
    for body, local in ends:
        R = np.asarray(d.xmat[body], dtype=float).reshape(3, 3)
        p = np.asarray(d.xpos[body], dtype=float) + R @ np.asarray(local, float)
        out.append((body, p, None))
    return out


def _point_on(
    imp: Any,
    data: dict[str, Any],
    body: int,
    p: np.ndarray,
    key: str,
    ident: Any,
    site: str | None = None,
) -> str:
    """The point reference of the point fixed on MuJoCo body ``body`` at ``p`` (x, z):
    the point of ``site`` when the import has one, a basic point, a new local point
    ``key`` of its rigid body, or a new fixed point (``site``'s, named after it)."""
    m = imp.m
    if site is not None and site in imp.site_points:
        return str(imp.site_points[site])
    w = int(m.body_weldid[body])
    if w == 0:  # the world, or a body welded to it: a fixed point
        ref = ident(site or key, "point", imp.taken)
        imp.points[ref] = [float(p[0]), float(p[1])]
        if site is not None:  # the import's points of world sites then skip it
            imp.site_points[site] = ref
        return ref
    g = imp.by_root[w]
    if np.linalg.norm(p - g.origin0) <= _EPS:
        return str(g.name)
    if not g.turns:
        raise imp.fail(
            f"equality constraint {key.rpartition('_')[0]!r}: its point on body {g.name!r}, "
            "which only translates, is away from the body's origin; not supported"
        )
    if np.linalg.norm(p - g.second0) <= _EPS:
        return str(g.second)
    entry = data["bodies"][g.element]
    r1, r2 = g.origin0, g.second0
    ex = (r2 - r1) / np.linalg.norm(r2 - r1)
    ez = np.array([-ex[1], ex[0]])  # the import's zbar_side "left"
    local = entry.setdefault("local_points", {})
    lk = ident(key, "point", {"C", *local})
    local[lk] = [float((p - r1) @ ex), float((p - r1) @ ez)]
    return f"{g.element}.{lk}"


def connect_constraints(imp: Any, data: dict[str, Any], ident: Any) -> None:
    """Add to the model file ``data`` a ``coincidence`` constraint per active connect of
    the import ``imp`` (the ``_Importer`` of :mod:`.mjcf_import`, after its
    bodies: it reads ``m``, ``d``, ``mujoco``, ``name``, ``by_root`` and the weld groups'
    points, and adds to ``points``, ``taken``, ``site_points`` and ``warnings``), with its
    points (module
    docstring). ``ident(name, fallback, taken)`` makes a name an identifier unique in
    ``taken`` (the import's)."""
    m = imp.m
    taken: set[str] = set(data.get("constraints", {}))
    for k in range(m.neq):
        en = imp.name("equality", k)
        if not bool(m.eq_active0[k]):
            imp.warnings.append(
                f'equality constraint {en!r} is inactive (active="false"); not imported'
            )
            continue
        (b1, p1, s1), (b2, p2, s2) = _ends(imp, k)
        if abs(p1[1] - p2[1]) > _EPS:
            raise imp.fail(
                f"equality constraint {en!r} (connect): its two points differ in y by "
                f"{p1[1] - p2[1]:.6g} m at qpos0; a planar tree cannot close that"
            )
        if int(m.body_weldid[b1]) == int(m.body_weldid[b2]):
            raise imp.fail(
                f"equality constraint {en!r} (connect) joins two points of one rigid body "
                f"({imp.name('body', b1)!r}); nothing to connect"
            )
        cn = ident(en if not en.startswith("equality #") else "connect", "connect", taken)
        refs = [
            _point_on(imp, data, b, imp.xz(p), f"{cn}_{i}", ident, site)
            for i, (b, p, site) in enumerate(((b1, p1, s1), (b2, p2, s2)), start=1)
        ]
        if refs[0] == refs[1]:  # pragma: no cover - distinct weld groups share no point
            continue
        data.setdefault("constraints", {})[cn] = {
            "type": "coincidence",
            "first": refs[0],
            "second": refs[1],
        }
        sr, si = m.eq_solref[k], m.eq_solimp[k]
        imp.warnings.append(
            f"equality constraint {en!r} (connect) is exact in servoctc; MuJoCo enforces it "
            f"softly (solref {float(sr[0]):g} {float(sr[1]):g}, solimp "
            f"{' '.join(f'{float(x):g}' for x in si[:3])}): its plant violates it a little"
        )
