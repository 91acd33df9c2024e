"""Elements say how they are drawn (servoctc.elements.drawing): the drawables of every
built-in model refer to the model's own points and inputs, the renderers style every
role, rods are drawn (tests/test_element_extension.py: a new actuator type draws
itself)."""

from __future__ import annotations

import numpy as np
import pytest

from servoctc import ModelError
from servoctc.elements.drawing import (
    ROLES,
    Arrow,
    BodyDirection,
    CoordinateDirection,
    Marker,
    Polygon,
    Segment,
    element_drawables,
    model_drawables,
)
from servoctc.model.library import builtin_models, load_builtin
from tests.helpers import pendulum_model


@pytest.mark.parametrize("name", builtin_models())
def test_drawables_of_every_builtin_model_refer_to_its_points_and_inputs(name):
    model = load_builtin(name)
    desc = model.describe()
    points, inputs = set(model.point_names), set(model.input_names)
    drawn = model_drawables(desc)
    assert drawn
    for d in drawn:
        assert d.role in ROLES[d.kind]
        refs = {
            "segment": lambda x: [x.a, x.b],
            "polygon": lambda x: list(x.points),
            "marker": lambda x: [x.point],
            "arrow": lambda x: [x.point] if x.point else [],
            "joint": lambda x: [x.point] + ([x.parent] if x.parent else []),
        }[d.kind](d)
        assert set(refs) <= points, (d, refs)
        if d.kind == "arrow" or (d.kind == "segment" and d.role == "cable"):
            assert d.input in inputs
        if d.kind == "joint" and d.torque:
            assert d.torque in inputs
    # every actuator that is a cable (one-directional) is drawn as a cable segment
    cables = {d.input for d in drawn if d.kind == "segment" and d.role == "cable"}
    assert cables == set(model.unilateral_inputs)


def test_the_paper_robot_drawn_from_its_description(paper_model):
    drawn = model_drawables(paper_model.describe())
    assert [d for d in drawn if isinstance(d, Segment)] == [
        Segment("F_1", "cable", "P1", "P2", input="F_1"),
        Segment("F_2", "cable", "P2", "P3", input="F_2"),
        Segment("F_3", "cable", "P2", "P4", input="F_3"),
        Segment("SU", "body", "P3", "P4"),  # its length constraint SU.length: no rod too
    ]
    assert [d for d in drawn if isinstance(d, Marker)] == [
        Marker("CU", "mass", "P1", 20.0),
        Marker("CC", "mass", "P2", 0.5),
        Marker("SU", "com", "SU.C", 9.3),
    ]
    assert [d for d in drawn if isinstance(d, Arrow)] == [
        Arrow("F_L", "drive", "F_L", CoordinateDirection("x1")),
        Arrow("F_T", "thrust", "F_T", BodyDirection("SU", (1.0, 0.0)), point="SU.T"),
    ]
    spatial = model_drawables(load_builtin("acroboter_spatial").describe())
    assert [d for d in spatial if isinstance(d, Polygon)] == [
        Polygon("SU", "body", ("A1", "A2", "A3"))
    ]


def test_drawables_are_checked_and_unknown_types_draw_nothing():
    with pytest.raises(ModelError, match=r"role='wire' is not a segment role; expected one of"):
        Segment("X", "wire", "A", "B")
    with pytest.raises(ModelError, match="a 'cable' segment needs the input"):
        Segment("X", "cable", "A", "B")
    # a custom element class of a stored run, not defined in this process
    assert element_drawables({"type": "Rocket", "name": "R"}) == ()
    assert model_drawables({"actuators": [{"type": "Rocket", "name": "R"}]}) == ()


def test_every_role_has_a_style_in_every_renderer():
    from servoctc.output.plotting import _SEGMENT_STYLE
    from servoctc.output.scene import ARROW_COLORS, LINK_STYLES

    assert set(_SEGMENT_STYLE) == set(ROLES["segment"])
    assert set(LINK_STYLES) == set(ROLES["segment"]) - {"cable", "body"}
    assert set(ARROW_COLORS) == set(ROLES["arrow"])


def test_the_players_tension_stops_are_matplotlibs_colour_map():
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    from servoctc.output.scene import TENSION_CMAP, TENSION_STOPS

    cm = colormaps[TENSION_CMAP]
    assert list(TENSION_STOPS) == [to_hex(cm(k / 8)) for k in range(9)]


def _pendulum_run(t_final=0.3):
    import servoctc as sc

    model = pendulum_model()
    ref = sc.Reference({"x": 0.3 * sc.ramp(0.1, 0.4)})
    ctrl = sc.ServoConstraintCTC(model, KP=[40.0, 0.0], KD=[15.0, 0.0], h=0.01)
    plant = sc.BaumgartePlant(model, sc.Baumgarte(alpha=40.0, beta=60.0))
    return sc.simulate(model, ctrl, plant, ref, t_final=t_final, q0=[0.0, -1.0])


def test_a_rigid_rod_is_drawn_between_its_points(tmp_path):
    """The pendulum's rod (a distance constraint) is a line from the pivot to the bob in
    the figure, the scene and every animation frame (it was left out before)."""
    from matplotlib.figure import Figure

    from servoctc.output.animation import _Renderer, build_scene
    from servoctc.output.plotting import draw_configuration

    res = _pendulum_run()
    scene = build_scene(res)
    assert scene.links == ({"name": "|A-P|", "role": "rod", "a": "A", "b": "P"},)
    rend = _Renderer(scene, speed=1.0, dpi=30, figsize=(6.4, 4.8))
    for j in (0, scene.frames - 1):
        rend.draw(j)
        np.testing.assert_array_equal(
            np.array(rend.links[0].get_data()).T, [res.points["A"][j], res.points["P"][j]]
        )
    ax = Figure().add_subplot()
    draw_configuration(ax, res.info.model, res.points, 5)
    (rod,) = [ln for ln in ax.lines if len(ln.get_xdata()) == 2]
    np.testing.assert_array_equal(
        np.array(rod.get_data()).T, [res.points["A"][5], res.points["P"][5]]
    )


def test_a_force_fixed_in_the_world_is_drawn_along_its_direction():
    """An actuator whose drawable is an arrow along a :class:`WorldDirection` needs no
    change to the renderers: the scene draws it at its point, scaled by the input."""
    from dataclasses import dataclass

    import casadi as ca

    import servoctc as sc
    from servoctc.elements import Coordinate, Point, PointMass
    from servoctc.elements.base import ActuatorElement
    from servoctc.elements.drawing import Arrow, WorldDirection
    from servoctc.elements.registry import ELEMENT_TYPES
    from servoctc.output.scene import build_scene

    @dataclass(frozen=True, slots=True)
    class WorldPush(ActuatorElement):
        point: str
        direction: tuple[float, ...]
        name: str = "F"

        def column(self, kin):
            d = ca.DM(list(self.direction)) / float(np.linalg.norm(self.direction))
            return ca.mtimes(kin.point_jacobian(self.point).T, d)

        def describe(self) -> dict:
            return {"type": "WorldPush", "name": self.name, "point": self.point,
                    "direction": list(self.direction)}  # fmt: skip

        @classmethod
        def drawables(cls, d: dict):
            return (Arrow(d["name"], "force", d["name"], WorldDirection(tuple(d["direction"])),
                          point=d["point"]),)  # fmt: skip

    try:
        model = sc.Model(
            coordinates=("x", "z"),
            points=(Point("P", ("x", "z")),),
            bodies=(PointMass("m", "P", 2.0),),
            actuators=(WorldPush("P", (0.0, 1.0), "Fz"), WorldPush("P", (3.0, 4.0), "Fd")),
            outputs=(Coordinate("x"), Coordinate("z")),
        )
        ref = sc.Reference({"x": sc.constant(0.0), "z": sc.constant(0.0)})
        ctrl = sc.ServoConstraintCTC(model, KP=10.0, KD=5.0, h=0.01, backend="vm")
        plant = sc.BaumgartePlant(model, sc.Baumgarte(), backend="vm")
        res = sc.simulate(model, ctrl, plant, ref, t_final=0.05, q0=[0.0, 0.0])
        scene = build_scene(res, np.arange(len(res)))
        arrows = {a["name"]: a for a in scene.arrows}
        assert set(arrows) == {"Fz", "Fd"} and arrows["Fd"]["role"] == "force"
        k = res.inputs.index("Fd")
        np.testing.assert_allclose(
            arrows["Fd"]["vector"], res.u[:, k][:, None] * np.array([0.6, 0.8]), rtol=1e-12
        )
        # at rest under gravity: Fz carries the weight, Fd nothing
        np.testing.assert_allclose(res.u[-1], [2.0 * 9.81, 0.0], atol=1e-6)
    finally:
        ELEMENT_TYPES.pop("WorldPush", None)
