"""The planar MJCF import: a planar kinematic tree as a model in ``(x, z)`` (the rules in
:mod:`servoctc.plants.mjcf_import`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..model import Model
from .import_map import ImportMap
from .mjcf_common import (
    EPS,
    ImportedMjcf,
    Importer,
    disabled,
    identifier,
)
from .mjcf_equality import connect_constraints
from .mjcf_tendon import cable_entry, is_tendon_actuator, tendon_forces

__all__ = ["PlanarGroup", "PlanarImporter"]


@dataclass(eq=False)
class PlanarGroup:
    """A weld group: the bodies that move as one, rooted at the MuJoCo body ``root``."""

    root: int
    bodies: list[int]
    parent: PlanarGroup | None
    name: str  # the root body's point name
    slides: list[tuple[int, int, float]] = field(default_factory=list)  # joint, axis, sign
    hinge: tuple[int, float] | None = None  # joint, sign s
    origin0: np.ndarray = field(default_factory=lambda: np.zeros(2))
    first: str = ""  # the point names of the basic points (turning groups)
    second: str = ""
    second0: np.ndarray = field(default_factory=lambda: np.zeros(2))
    element: str = ""  # the inertial element's name
    theta0: float = 0.0  # the relative angle of its x-bar axis at qpos0

    @property
    def turns(self) -> bool:
        return self.hinge is not None or (self.parent is not None and self.parent.turns)


class PlanarImporter(Importer):
    """One import (module docstring): the weld groups, the points and elements, the maps."""

    def xz(self, v: Any) -> np.ndarray:
        return np.array([float(v[0]), float(v[2])])

    def world(self, v: Any) -> list[float]:
        """A fixed point's components of the world position ``v``."""
        return [float(v[0]), float(v[2])]

    # -- the tree ---------------------------------------------------------------------
    def groups(self) -> list[PlanarGroup]:
        m, mj = self.m, self.mujoco
        by_root: dict[int, PlanarGroup] = {}
        out: list[PlanarGroup] = []
        for b in range(1, m.nbody):
            w = int(m.body_weldid[b])
            if w == 0:
                continue
            if w in by_root:
                by_root[w].bodies.append(b)
                continue
            pw = int(m.body_weldid[m.body_parentid[w]])
            g = PlanarGroup(
                w, [b], by_root.get(pw), identifier(self.name("body", w), "body", self.taken)
            )
            g.origin0 = self.xz(self.d.xpos[w])
            for j in range(m.body_jntadr[w], m.body_jntadr[w] + m.body_jntnum[w]):
                axis = np.asarray(self.d.xaxis[j], dtype=float)
                jn = self.name("joint", j)
                if int(m.jnt_type[j]) == int(mj.mjtJoint.mjJNT_HINGE):
                    if abs(abs(axis[1]) - 1) > EPS:
                        raise self.fail(f"hinge {jn!r} has the world axis {axis.tolist()}, not y")
                    if np.linalg.norm(m.jnt_pos[j]) > EPS:
                        raise self.fail(f"hinge {jn!r} is not at its body's origin (pos != 0)")
                    if g.hinge is not None:
                        raise self.fail(f"body {g.name!r} has two hinges")
                    g.hinge = (j, -float(np.sign(axis[1])))
                else:  # a slide
                    k = int(np.argmax(np.abs(axis)))
                    if k == 1 or abs(abs(axis[k]) - 1) > EPS:
                        raise self.fail(
                            f"slide {jn!r} has the world axis {axis.tolist()}; the import maps "
                            "slides along x or z"
                        )
                    if g.hinge is not None:
                        raise self.fail(f"slide {jn!r} comes after a hinge of its body")
                    if g.parent is not None or pw != 0:
                        raise self.fail(f"slide {jn!r}: only a root body may slide")
                    axis_k = 0 if k == 0 else 1
                    if any(a == axis_k for _, a, _ in g.slides):
                        raise self.fail(f"body {g.name!r} has two slides along one axis")
                    g.slides.append((j, axis_k, float(np.sign(axis[k]))))
                if m.jnt_limited[j]:
                    lo, hi = (float(x) for x in m.jnt_range[j])
                    self.warnings.append(
                        f"joint {jn!r} is limited to [{lo:g}, {hi:g}]; servoctc does not "
                        "model joint limits (MuJoCo applies them where the motion reaches them)"
                    )
            if pw != 0 and g.parent is None:  # pragma: no cover - MuJoCo orders parents first
                raise self.fail(f"body {g.name!r}: its parent is not imported")
            by_root[w] = g
            out.append(g)
        self.by_root = by_root
        return out

    def place(self, groups: list[PlanarGroup]) -> None:
        """The points of the bodies (module docstring)."""
        m = self.m
        for g in groups:
            p = g.parent
            if p is None:  # a root: its origin's own coordinates along its slides
                comps: list[Any] = [float(g.origin0[0]), float(g.origin0[1])]
                for _, axis, _ in g.slides:
                    comps[axis] = self.coordinate(("x", "z")[axis], g.name)
                self.points[g.name] = comps
            else:
                anchor = self.anchor(g, p)
                self.points[g.name] = list(self.points[anchor])
            self.body_points[self.name("body", g.root)] = g.name
            if g.turns:
                g.first = g.name
                self.second_point(g)
        for b in range(1, m.nbody):  # welded bodies: fixed points, or local points
            nm = self.name("body", b)
            if nm in self.body_points:
                continue
            w = int(m.body_weldid[b])
            if w == 0:
                self.points[identifier(nm, "body", self.taken)] = [
                    *map(float, self.xz(self.d.xpos[b]))
                ]
                self.body_points[nm] = next(reversed(self.points))

    def anchor(self, g: PlanarGroup, p: PlanarGroup) -> str:
        """The parent's point where ``g`` is hinged: its origin, or its second point."""
        here = g.origin0
        if np.linalg.norm(here - p.origin0) <= EPS:
            return p.name
        if p.turns and p.second and np.linalg.norm(here - p.second0) <= EPS:
            return p.second
        raise self.fail(
            f"body {g.name!r} is hinged away from both basic points of its parent "
            f"{p.name!r} (a branch of the tree); not supported yet"
        )

    def coordinate(self, axis: str, point: str) -> str:
        c = identifier(f"{axis}_{point}", "q", self.coords_taken)
        self.coords.append(c)
        return c

    def second_point(self, g: PlanarGroup) -> None:
        """Its second basic point: the first hinged child's origin away from the first,
        else its first site, else its centre of mass (module docstring)."""
        m = self.m
        for c in self.by_root.values():
            if c.parent is g and np.linalg.norm(c.origin0 - g.origin0) > EPS:
                g.second, g.second0 = c.name, c.origin0
                break
        else:
            for s in range(m.nsite):
                if int(m.site_bodyid[s]) in g.bodies:
                    pos = self.xz(self.d.site_xpos[s])
                    if np.linalg.norm(pos - g.origin0) > EPS:
                        g.second = identifier(self.name("site", s), "site", self.taken)
                        g.second0 = pos
                        self.site_points[self.name("site", s)] = g.second
                        break
            else:
                _, com, _ = self.inertia(g)
                if np.linalg.norm(com - g.origin0) <= EPS:
                    raise self.fail(
                        f"body {g.name!r} turns but has no child, site or centre of mass away "
                        "from its origin to be its second basic point; add a site"
                    )
                g.second = identifier(f"{g.name}_com", "com", self.taken)
                g.second0 = com
        self.points[g.second] = [
            self.coordinate("x", g.second),
            self.coordinate("z", g.second),
        ]

    def inertia(self, g: PlanarGroup) -> tuple[float, np.ndarray, float]:
        """Mass, centre of mass (x, z) and moment of inertia about the y axis through it of
        a weld group at ``qpos0``."""
        m, d = self.m, self.d
        mass = sum(float(m.body_mass[b]) for b in g.bodies)
        if mass <= 0:
            raise self.fail(f"body {g.name!r} has no mass; servoctc needs mass on every freedom")
        com = sum(float(m.body_mass[b]) * self.xz(d.xipos[b]) for b in g.bodies) / mass
        iy = 0.0
        for b in g.bodies:
            R = np.asarray(d.ximat[b], dtype=float).reshape(3, 3)
            Iw = R @ np.diag(m.body_inertia[b]) @ R.T
            r = self.xz(d.xipos[b]) - com
            iy += float(Iw[1, 1]) + float(m.body_mass[b]) * float(r @ r)
        return mass, com, iy

    # -- the model file ---------------------------------------------------------------
    def bodies(self, groups: list[PlanarGroup], data: dict[str, Any]) -> None:
        m, d = self.m, self.d
        for g in groups:
            mass, com, iy = self.inertia(g)
            if not g.turns:
                g.element = identifier(f"{g.name}_mass", "mass", self.taken)
                data.setdefault("point_masses", {})[g.element] = {"point": g.name, "mass": mass}
                for s in range(m.nsite):
                    if int(m.site_bodyid[s]) in g.bodies:
                        pos = self.xz(d.site_xpos[s])
                        if np.linalg.norm(pos - g.origin0) <= EPS:
                            self.site_points[self.name("site", s)] = g.name
                        else:
                            self.warnings.append(
                                f"site {self.name('site', s)!r} on body {g.name!r}, which only "
                                "translates, is not imported (away from its origin)"
                            )
                continue
            g.element = identifier(f"{g.name}_body", "body", self.taken)
            r1, r2 = g.origin0, g.second0
            L = float(np.linalg.norm(r2 - r1))
            ex = (r2 - r1) / L
            ez = np.array([-ex[1], ex[0]])  # zbar_side "left"

            def local(p: np.ndarray) -> list[float]:
                return [float((p - r1) @ ex), float((p - r1) @ ez)]  # noqa: B023

            local_points: dict[str, list[float]] = {}
            keys: set[str] = {"C"}
            for b in g.bodies[1:]:
                key = identifier(self.name("body", b), "body", keys)
                local_points[key] = local(self.xz(d.xpos[b]))
                self.body_points[self.name("body", b)] = f"{g.element}.{key}"
            for s in range(m.nsite):
                sn = self.name("site", s)
                if int(m.site_bodyid[s]) in g.bodies and sn not in self.site_points:
                    key = identifier(sn, "site", keys)
                    local_points[key] = local(self.xz(d.site_xpos[s]))
                    self.site_points[sn] = f"{g.element}.{key}"
            entry: dict[str, Any] = {
                "first": g.first,
                "second": g.second,
                "length": L,
                "mass": mass,
                "com": local(com),
                "inertia": iy,
                "inertia_about": "com",
                "zbar_side": "left",
            }
            if local_points:
                entry["local_points"] = local_points
            data.setdefault("bodies", {})[g.element] = entry
            p = g.parent
            ep = np.array([1.0, 0.0]) if p is None or not p.turns else _unit(p.second0 - p.origin0)
            g.theta0 = math.atan2(ep[0] * ex[1] - ep[1] * ex[0], ep @ ex)

    def parent_element(self, g: PlanarGroup) -> str | None:
        p = g.parent
        return p.element if p is not None and p.turns else None

    def joints(self, groups: list[PlanarGroup], data: dict[str, Any]) -> None:
        m = self.m
        no_spring = disabled(self.mujoco, m, "SPRING")
        no_damper = disabled(self.mujoco, m, "DAMPER")
        for g in groups:
            for j, axis, sign in g.slides:
                dof, jn = int(m.jnt_dofadr[j]), self.name("joint", j)
                coord = self.points[g.name][axis]
                k = 0.0 if no_spring else float(m.jnt_stiffness[j])
                c = 0.0 if no_damper else float(m.dof_damping[dof])
                if k or c:
                    ref = float(m.qpos_spring[m.jnt_qposadr[j]]) - float(m.qpos0[m.jnt_qposadr[j]])
                    rest = float(g.origin0[axis]) + sign * ref if k else 0.0
                    data.setdefault("forces", {})[identifier(jn, "joint", self.forces_taken)] = {
                        "type": "coordinate_force",
                        "coordinate": coord,
                        "stiffness": k,
                        "damping": c,
                        "rest": rest,
                    }
                if m.dof_armature[dof] > 0:
                    data.setdefault("coordinate_inertias", {})[
                        identifier(f"{jn}_armature", "armature", self.taken)
                    ] = {"coordinate": coord, "inertia": float(m.dof_armature[dof])}
            if g.hinge is None:
                continue
            j, s = g.hinge
            dof, jn = int(m.jnt_dofadr[j]), self.name("joint", j)
            pair = {"body_a": g.element, **self._body_b(g)}
            k = 0.0 if no_spring else float(m.jnt_stiffness[j])
            c = 0.0 if no_damper else float(m.dof_damping[dof])
            if k or c:
                ref = float(m.qpos_spring[m.jnt_qposadr[j]]) - float(m.qpos0[m.jnt_qposadr[j]])
                data.setdefault("forces", {})[identifier(jn, "joint", self.forces_taken)] = {
                    "type": "joint_spring_damper",
                    **pair,
                    "stiffness": k,
                    "damping": c,
                    "rest": g.theta0 + s * ref if k else 0.0,
                }
            if m.dof_armature[dof] > 0:
                if self.parent_element(g) is not None:
                    raise self.fail(
                        f"joint {jn!r} has an armature between two turning bodies, which has "
                        "no constant mass matrix in natural coordinates; not supported"
                    )
                data.setdefault("joint_armatures", {})[
                    identifier(f"{jn}_armature", "armature", self.taken)
                ] = {**pair, "inertia": float(m.dof_armature[dof])}

    def _body_b(self, g: PlanarGroup) -> dict[str, str]:
        b = self.parent_element(g)
        return {} if b is None else {"body_b": b}

    def actuators(self, groups: list[PlanarGroup], data: dict[str, Any]) -> dict:
        m = self.m
        owner = {}
        for g in groups:
            for j, axis, sign in g.slides:
                owner[j] = ("slide", g, axis, sign)
            if g.hinge is not None:
                owner[g.hinge[0]] = ("hinge", g, 0, g.hinge[1])
        ranges: dict[str, tuple[float, float]] = {}
        for a in range(m.nu):
            an = self.name("actuator", a)
            if is_tendon_actuator(self.mujoco, m, a):  # a cable (mjcf_tendon)
                nm = identifier(an, "u", self.inputs_taken)
                data.setdefault("actuators", {})[nm] = cable_entry(self, a, self.world)
            else:
                j = int(m.actuator_trnid[a][0])
                kind, g, axis, sign = owner[j]
                gear = float(m.actuator_gainprm[a][0]) * float(m.actuator_gear[a][0]) * sign
                nm = identifier(an, "u", self.inputs_taken)
                if kind == "slide":
                    entry = {"type": "linear_drive", "coordinate": self.points[g.name][axis]}
                else:
                    entry = {"type": "joint_torque", "body_a": g.element, **self._body_b(g)}
                data.setdefault("actuators", {})[nm] = {**entry, "gear": gear}
            if m.actuator_ctrllimited[a] and not disabled(self.mujoco, m, "CLAMPCTRL"):
                ranges[nm] = tuple(float(x) for x in m.actuator_ctrlrange[a])  # type: ignore[assignment]
            if m.actuator_forcelimited[a]:
                self.warnings.append(
                    f"actuator {an!r} has a forcerange, which MuJoCo applies and servoctc "
                    "does not model"
                )
        return ranges

    # -- the maps ---------------------------------------------------------------------
    def maps(self, groups: list[PlanarGroup], model: Model) -> ImportMap:
        m = self.m
        nq = int(m.nq)
        qpos = ca.SX.sym("qpos", nq)
        qvel = ca.SX.sym("qvel", nq)
        qpos0 = np.asarray(m.qpos0, dtype=float)
        pose: dict[int, tuple[ca.SX, ca.SX]] = {}  # group -> (anchor, rotation angle)
        where: dict[str, tuple[PlanarGroup, np.ndarray]] = {}  # point -> (group, position at qpos0)

        def at(g: PlanarGroup, p0: np.ndarray) -> ca.SX:
            A, phi = pose[id(g)]
            r = p0 - g.origin0
            c, s = ca.cos(phi), ca.sin(phi)
            return ca.vertcat(A[0] + c * r[0] - s * r[1], A[1] + s * r[0] + c * r[1])

        for g in groups:
            if g.parent is None:
                A = ca.SX(ca.DM(g.origin0))
                for j, axis, sign in g.slides:
                    adr = int(m.jnt_qposadr[j])
                    A[axis] = A[axis] + sign * (qpos[adr] - qpos0[adr])
                phi = ca.SX(0.0)
            else:
                A = at(g.parent, g.origin0)
                phi = pose[id(g.parent)][1]
            if g.hinge is not None:
                j, s = g.hinge
                adr = int(m.jnt_qposadr[j])
                phi = phi + s * (qpos[adr] - qpos0[adr])
            pose[id(g)] = (A, phi)
            where.setdefault(g.name, (g, g.origin0))
            if g.second:
                where[g.second] = (g, g.second0)
        q_of = []
        index = {c: k for k, c in enumerate(model.coordinates)}
        comp: dict[str, tuple[str, int]] = {}
        for pt, comps in self.points.items():
            for axis, c in enumerate(comps):
                if isinstance(c, str):
                    comp.setdefault(c, (pt, axis))
        for c in model.coordinates:
            pt, axis = comp[c]
            g, p0 = where[pt]
            q_of.append(at(g, p0)[axis])
        q = ca.vertcat(*q_of)
        natural = ca.Function(
            "to_natural", [qpos, qvel], [q, ca.mtimes(ca.jacobian(q, qpos), qvel)]
        )
        # back: slides from the origins' coordinates, hinges from the x-bar axes
        qs, qds = ca.SX.sym("q", model.n), ca.SX.sym("qdot", model.n)

        def point(name: str) -> ca.SX:
            return ca.vertcat(
                *(qs[index[c]] if isinstance(c, str) else ca.SX(c) for c in self.points[name])
            )

        out = [ca.SX(float(x)) for x in qpos0]
        near = ca.SX.sym("near", nq)
        hinges = []
        for g in groups:
            for j, axis, sign in g.slides:
                adr = int(m.jnt_qposadr[j])
                out[adr] = qpos0[adr] + sign * (point(g.name)[axis] - g.origin0[axis])
            if g.hinge is None:
                continue
            j, s = g.hinge
            adr = int(m.jnt_qposadr[j])
            eg = point(g.second) - point(g.first)
            p = g.parent
            if p is not None and p.turns:
                ep = point(p.second) - point(p.first)
            else:
                ep = ca.SX(ca.DM([1.0, 0.0]))
            sn = ep[0] * eg[1] - ep[1] * eg[0]
            cs = ep[0] * eg[0] + ep[1] * eg[1]
            c0, s0 = math.cos(g.theta0), math.sin(g.theta0)
            out[adr] = qpos0[adr] + s * ca.atan2(sn * c0 - cs * s0, cs * c0 + sn * s0)
            hinges.append(adr)
        qp = ca.vertcat(*out)
        qv = ca.mtimes(ca.jacobian(qp, qs), qds)
        for adr in hinges:  # the angle next to near's: qpos_h = near + wrap(qpos_h - near)
            d = qp[adr] - near[adr]
            qp[adr] = near[adr] + ca.atan2(ca.sin(d), ca.cos(d))
        mujoco_f = ca.Function("to_mujoco", [qs, qds, near], [qp, qv])
        return ImportMap(
            model.n, nq, qpos0.copy(), np.array(sorted(hinges), dtype=int), natural, mujoco_f
        )

    def build(self, model_name: str) -> ImportedMjcf:
        from ..model.file import model_file_from_dict

        m = self.m
        groups = self.groups()
        self.place(groups)
        if not self.coords:
            raise self.fail("the model has no degree of freedom to import")
        data: dict[str, Any] = {}
        self.bodies(groups, data)
        self.joints(groups, data)
        ranges = self.actuators(groups, data)
        tendon_forces(self, data, self.world)  # tendons' springs and dampers (mjcf_tendon)
        connect_constraints(self, data, identifier)  # loops closed by connects (mjcf_equality)
        for s in range(m.nsite):  # sites welded to the world
            sn = self.name("site", s)
            if int(m.body_weldid[m.site_bodyid[s]]) == 0 and sn not in self.site_points:
                key = identifier(sn, "site", self.taken)
                self.points[key] = [*map(float, self.xz(self.d.site_xpos[s]))]
                self.site_points[sn] = key
        gvec = (
            [0.0, 0.0]
            if disabled(self.mujoco, m, "GRAVITY")
            else [float(m.opt.gravity[0]), float(m.opt.gravity[2])]
        )
        model_name = identifier(model_name or self.path.stem, "model", set())
        header = {
            "name": model_name,
            "description": f"imported from {self.path.name} by servoctc model import",
            "coordinates": list(self.coords),
            "axes": ["x", "z"],
        }
        ordered = {"model": header, "gravity": {"vector": gvec}, "points": self.points}
        for key in (
            "point_masses",
            "bodies",
            "joint_armatures",
            "coordinate_inertias",
            "actuators",
            "forces",
            "constraints",
        ):
            if key in data:
                ordered[key] = data[key]
        probe = model_file_from_dict(dict(ordered), source=self.path.name).model
        cmap = self.maps(groups, probe)
        q0, _ = cmap.to_natural(m.qpos0, np.zeros(m.nv))
        ordered["reference_pose"] = {
            c: float(x) for c, x in zip(probe.coordinates, q0, strict=True)
        }
        mf = model_file_from_dict(ordered, source=self.path.name)
        return ImportedMjcf(
            self.path.resolve(),
            mf.model,
            ordered,
            q0,
            dict(self.body_points),
            dict(self.site_points),
            ranges,
            tuple(self.warnings),
            cmap,
        )


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)
