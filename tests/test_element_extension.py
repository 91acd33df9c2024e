"""A new element type is one class in one place: an actuator defined here only (a tether
pulling its tip towards its anchor) is drawn by the figure, the scene and the animation
(its ``drawables``) and exported to MuJoCo (its ``mjcf``) without a line of output or
plant code; an element type with no exporter is refused by name."""

from __future__ import annotations

from typing import Any, ClassVar

import casadi as ca
import numpy as np
import pytest

import servoctc as sc
from servoctc.elements import ActuatorElement, Coordinate, Kinematics, LinearDrive, Point, PointMass
from servoctc.elements.drawing import Segment
from servoctc.elements.registry import ELEMENT_TYPES
from servoctc.plants import MjcfExportError, to_mjcf

try:
    import mujoco
except ImportError:  # pragma: no cover - the extra is installed in the dev environment
    mujoco = None


def _tether_class(exports: bool) -> type:
    class Tether(ActuatorElement):
        """Pulls ``tip`` towards ``anchor`` with the tension ``T`` (N, >= 0)."""

        unilateral: ClassVar[bool] = True

        def __init__(self, name: str, anchor: str, tip: str) -> None:
            self.name, self.anchor, self.tip = name, anchor, tip

        def column(self, kin: Kinematics) -> ca.SX:
            d = kin.position(self.anchor) - kin.position(self.tip)
            jac = kin.point_jacobian(self.tip) - kin.point_jacobian(self.anchor)
            return ca.mtimes(jac.T, d / ca.norm_2(d))

        def describe(self) -> dict:
            return {"type": "Tether", "name": self.name, "anchor": self.anchor, "tip": self.tip}

        @classmethod
        def drawables(cls, description: dict) -> tuple:
            d = description
            return (Segment(d["name"], "cable", d["anchor"], d["tip"], input=d["name"]),)

    if exports:

        def mjcf(self: Any, ctx: Any) -> None:
            tendon = ctx.spatial_tendon(f"{self.name}.tether", (self.anchor, self.tip))
            ctx.motor(self.name, tendon=tendon, gear="-1", one_sided=True)

        Tether.mjcf = mjcf
    return Tether


@pytest.fixture
def registry():
    """The element registry, restored after the test (the Tether classes defined in it
    are unregistered)."""
    saved = dict(ELEMENT_TYPES)
    yield ELEMENT_TYPES
    ELEMENT_TYPES.clear()
    ELEMENT_TYPES.update(saved)


def _bob_on_tether(cls: type) -> sc.Model:
    """A bob free in the vertical plane, held by a tether from a fixed anchor above it
    and pushed along x."""
    return sc.Model(
        coordinates=("x", "z"),
        points=(Point("A", (0.0, 0.0)), Point("P", ("x", "z"))),
        bodies=(PointMass("bob", "P", 1.0),),
        actuators=(LinearDrive("x", name="F"), cls("T", "A", "P")),
        outputs=(Coordinate("x"), Coordinate("z")),
    )


def test_a_new_actuator_type_draws_itself(registry, tmp_path):
    """The scene's cable is the tether, between its own ends, coloured by its tension; no
    output module knows the type."""
    from servoctc.output.animation import _Renderer, animate, build_scene

    model = _bob_on_tether(_tether_class(exports=True))
    ref = sc.Reference({"x": 0.2 * sc.ramp(0.0, 0.3), "z": -1.0})
    ctrl = sc.ServoConstraintCTC(model, KP=[40.0, 40.0], KD=[15.0, 15.0], h=0.01)
    plant = sc.BaumgartePlant(model, sc.Baumgarte(alpha=40.0, beta=60.0))
    res = sc.simulate(model, ctrl, plant, ref, t_final=0.3, q0=[0.0, -1.0])
    tension = res.u[:, res.inputs.index("T")]
    assert tension.min() > 9.0  # it holds the bob's weight (9.81 N at rest)
    # a one-directional input by its class (the result's description names the type)
    assert res.unilateral_inputs == ("T",)
    scene = build_scene(res)
    assert scene.cables == ({"name": "T", "a": "A", "b": "P"},)
    rend = _Renderer(scene, speed=1.0, dpi=30, figsize=(6.4, 4.8))
    j = scene.frames - 1
    rend.draw(j)
    line = rend.cables["T"]
    np.testing.assert_array_equal(
        np.array(line.get_data()).T, [res.points["A"][j], res.points["P"][j]]
    )
    assert line.get_color() == rend.cmap(rend.norm(tension[j]))
    assert animate(res, tmp_path / "tether.gif", fps=10, dpi=30).frames == 4


def test_a_new_actuator_type_exports_itself_to_mujoco(registry):
    """Its tendon and motor are in the MJCF; with MuJoCo, the generalised force of a
    tension of 10 N is servoctc's ``H`` column times 10 (MuJoCo's tendon moment against
    the column from algorithmic differentiation)."""
    model = _bob_on_tether(_tether_class(exports=True))
    ex = to_mjcf(model)
    assert ex.actuators == ("F", "T")
    assert '<spatial name="T.tether" width="0.003">' in ex.xml
    assert (
        '<motor name="T" tendon="T.tether" gear="-1" ctrllimited="true" ctrlrange="0 inf"' in ex.xml
    )
    if mujoco is None:
        pytest.skip("mujoco is not installed: the loaded model is not checked")
    m = mujoco.MjModel.from_xml_string(ex.xml)
    d = mujoco.MjData(m)
    q = np.array([0.3, -0.8])
    d.qpos[:] = ex.coordinates.to_mujoco(q, np.zeros(2))[0]
    d.ctrl[:] = [0.0, 10.0]
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qfrc_actuator, 10.0 * model.H(q)[:, 1], rtol=0, atol=1e-12)


def test_an_element_type_with_no_exporter_is_refused_by_name(registry):
    with pytest.raises(
        MjcfExportError,
        match=r"^MJCF export: actuator 'T' \(Tether\) is not supported; the export knows "
        r"LinearDrive, Cable, Thruster and JointTorque$",
    ):
        to_mjcf(_bob_on_tether(_tether_class(exports=False)))
    from servoctc.model.library import load_builtin

    with pytest.raises(
        MjcfExportError,
        match=r"^MJCF export: Winch 'hoist' is not supported; the export knows "
        r"CoordinateInertia, PointMass, RigidBody2D, RigidBody3D and JointArmature$",
    ):
        to_mjcf(load_builtin("crane_winch"))
