"""Animations of a spatial run: the views (against an independent construction of the
screen basis), the 3D scene (thrust directions against the issue's t_k built from the
plate's points, drives, the carriage on the ceiling), its projections onto named views
(exact world coordinates), GIF/MP4 files read back and the CLI's view options."""

from __future__ import annotations

import numpy as np
import pytest

from servoctc._core.errors import ConfigError
from servoctc.output.animation import (
    VIEWS,
    View,
    _Renderer,
    animate,
    build_scene,
    view_of,
)
from servoctc.output.io import load_run, write_run
from servoctc.scenario.files import load_scenario, scenario_to_toml
from tests.helpers import servoctc


@pytest.fixture(scope="module")
def spatial_case():
    """4 s of the spatial task (the move from 2 s on)."""
    return load_scenario("scenarios/spatial.toml", [("t_final", 4.0)])


@pytest.fixture(scope="module")
def spatial(spatial_case):
    return spatial_case.replace(backend="vm").run()


@pytest.fixture(scope="module")
def spatial_dir(spatial_case, spatial, tmp_path_factory):
    """The run's folder, as `servoctc run --out` writes it."""
    out = tmp_path_factory.mktemp("spatial")
    write_run(spatial, out, figure=False, scenario_toml=scenario_to_toml(spatial_case))
    return out


# -- views ---------------------------------------------------------------------------
@pytest.mark.parametrize("azim, elev", [(-60, 30), (10, -25), (135, 80), (-170.5, 5)])
def test_view_basis_against_an_independent_construction(azim, elev):
    """The screen's up is the world z axis projected onto the screen plane, and its
    right is up x toward (a right-handed screen, z up on the screen)."""
    a, e = np.radians(azim), np.radians(elev)
    toward = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    z = np.array([0.0, 0.0, 1.0])
    up = z - (z @ toward) * toward
    up /= np.linalg.norm(up)
    right = np.cross(up, toward)
    B = View(azim, elev).basis()
    np.testing.assert_allclose(B, [right, up, toward], atol=1e-15)
    np.testing.assert_allclose(B @ B.T, np.eye(3), atol=1e-15)
    p = np.array([[0.3, -1.2, 0.7], [2.0, 0.5, -1.5]])
    np.testing.assert_allclose(View(azim, elev).project(p), p @ np.c_[right, up], atol=1e-15)


def test_named_views_project_onto_world_coordinates():
    p = np.array([[0.3, -1.2, 0.7], [2.0, 0.5, -1.5]])
    np.testing.assert_array_equal(VIEWS["top"].project(p), p[:, [0, 1]])
    np.testing.assert_array_equal(VIEWS["side"].project(p), p[:, [0, 2]])
    np.testing.assert_array_equal(VIEWS["front"].project(p), p[:, [1, 2]])
    assert VIEWS["top"].axis_labels() == ("x [m]", "y [m]")
    assert VIEWS["side"].axis_labels() == ("x [m]", "z [m]")
    assert VIEWS["front"].axis_labels() == ("y [m]", "z [m]")
    assert VIEWS["iso"].axis_labels() is None and (VIEWS["iso"].azim, VIEWS["iso"].elev) == (
        -60.0,
        30.0,
    )
    # from below, x stays to the right and y points down the screen
    assert View(-90, -90).axis_labels() == ("x [m]", "-y [m]")


def test_view_of_names_angles_and_errors():
    assert view_of() is VIEWS["iso"] and view_of("top") is VIEWS["top"]
    assert view_of((15, 40)) == View(15.0, 40.0)
    assert view_of("top", elev=60.0) == View(-90.0, 60.0, "")  # no longer the top view
    assert view_of("side", azim=-90.0).name == "side"
    with pytest.raises(ConfigError, match="'diagonal' is not a view; expected one of iso"):
        view_of("diagonal")
    with pytest.raises(ConfigError, match=r"elev=95 is out of range; expected degrees in \[-90"):
        View(0, 95)
    with pytest.raises(ConfigError, match="azim=nan is invalid"):
        View(float("nan"), 0)
    with pytest.raises(ConfigError, match=r"expected a name .* or \(azim, elev\)"):
        view_of(3.0)


# -- the 3D scene --------------------------------------------------------------------
def test_spatial_scene_geometry_from_the_model(spatial):
    sc = build_scene(spatial)
    assert sc.dim == 3 and all(v.shape == (len(spatial), 3) for v in sc.points.values())
    assert [c["name"] for c in sc.cables] == ["F_1", "F_2", "F_3", "F_4"]
    assert [(c["a"], c["b"]) for c in sc.cables] == [
        ("P1", "P2"),
        ("P2", "A1"),
        ("P2", "A2"),
        ("P2", "A3"),
    ]
    (su,) = sc.bodies
    assert su["outline"] == ["A1", "A2", "A3"] and su["com"] == "SU.C"
    assert {m["name"]: m["on_rail"] for m in sc.masses} == {"CU": True, "CC": False}
    # the thrusts: F_Tk along t_k = -sin(ph_k) e1 + cos(ph_k) e2 at T_k (issue 12), e1 from
    # O to A1, e3 the plate normal from the coordinates, e2 = e3 x e1
    O, A1 = spatial.points["SU.O"], spatial.points["A1"]
    e1 = (A1 - O) / 0.2
    names = list(spatial.coordinates)
    e3 = spatial.q[:, [names.index(c) for c in ("e3x", "e3y", "e3z")]]
    e2 = np.cross(e3, e1)
    arrows = {a["name"]: a for a in sc.arrows}
    for k, phi in enumerate((60.0, 180.0, 300.0), start=1):
        ph = np.radians(phi)
        tk = -np.sin(ph) * e1 + np.cos(ph) * e2
        u = spatial.u[:, spatial.inputs.index(f"F_T{k}")]
        a = arrows[f"F_T{k}"]
        assert a["point"] == f"SU.T{k}" and a["kind"] == "Thruster"
        # to the constraint drift of the run (~1e-9 m on 0.2 m): 1e-7 N on thrusts of ~10 N
        np.testing.assert_allclose(a["vector"], u[:, None] * tk, rtol=0, atol=1e-7)
        np.testing.assert_allclose(
            spatial.points[f"SU.T{k}"],
            O + 0.25 * (np.cos(ph) * e1 + np.sin(ph) * e2),
            rtol=0,
            atol=1e-8,
        )
    # the climbing unit's drives along x and y at P1
    for name, axis in (("F_Lx", 0), ("F_Ly", 1)):
        u = spatial.u[:, spatial.inputs.index(name)]
        expect = np.zeros((len(spatial), 3))
        expect[:, axis] = u
        assert arrows[name]["point"] == "P1"
        np.testing.assert_array_equal(arrows[name]["vector"], expect)
    # bounds hold every point; the ceiling quadrilateral lies in z = 0 above all of them
    P = np.concatenate(list(sc.points.values()))
    x0, x1, y0, y1, z0, z1 = sc.bounds
    assert (P.min(0) > [x0, y0, z0]).all() and (P.max(0) < [x1, y1, z1]).all()
    assert sc.ceiling_z == 0.0 and np.all(sc.ceiling_outline[:, 2] == 0.0)
    assert sc.ceiling_outline[:, 0].min() < P[:, 0].min() and sc.ceiling_outline[:, 1].max() > (
        P[:, 1].max()
    )


def test_projected_scenes(spatial):
    sc = build_scene(spatial, [0, 200, 400])
    top, side, iso = sc.projected("top"), sc.projected("side"), sc.projected()
    for name, v in sc.points.items():
        np.testing.assert_array_equal(top.points[name], v[:, :2])
        np.testing.assert_array_equal(side.points[name], v[:, [0, 2]])
        np.testing.assert_allclose(iso.points[name], VIEWS["iso"].project(v), atol=0)
    for a, b in zip(sc.arrows, top.arrows, strict=True):
        np.testing.assert_array_equal(b["vector"], a["vector"][:, :2])
        assert b["scale"] == a["scale"]
    # seen edge-on the ceiling is the line z = 0; from above it is the quadrilateral
    assert side.ceiling_z == 0.0 and side.ceiling_outline is None
    assert top.ceiling_z is None
    np.testing.assert_array_equal(top.ceiling_outline, sc.ceiling_outline[:, :2])
    assert (top.axis_labels, side.axis_labels, iso.axis_labels) == (
        ("x [m]", "y [m]"),
        ("x [m]", "z [m]"),
        None,
    )
    assert all(m["centred"] for m in top.masses) and top.dim == 2
    assert "top view" in top.title and iso.view is VIEWS["iso"]
    with pytest.raises(ConfigError, match="one view only"):
        top.projected("side")


def test_spatial_cable_colour_follows_tension(spatial):
    from matplotlib.colors import same_color

    scene = build_scene(spatial, [0, 300]).projected("iso")
    rend = _Renderer(scene, speed=1.0, dpi=40, figsize=(6.4, 4.8))
    for j in (0, 1):
        img = rend.draw(j)
        for c in scene.cables:
            tension = float(scene.inputs[c["name"]][j])
            assert tension > 0
            line = rend.cables[c["name"]]
            assert same_color(line.get_color(), rend.cmap(rend.norm(tension)))
            np.testing.assert_array_equal(
                np.array(line.get_data()).T, [scene.points[c["a"]][j], scene.points[c["b"]][j]]
            )
        # the plate polygon is drawn at the projected basic points
        np.testing.assert_array_equal(
            rend.plates["SU"].get_xy()[:3], [scene.points[n][j] for n in ("A1", "A2", "A3")]
        )
    assert img.shape == (192, 256, 3)


# -- files and the CLI ---------------------------------------------------------------
def _gif(path):
    from PIL import Image, ImageSequence

    with Image.open(path) as im:
        return [np.asarray(f.convert("RGB"), dtype=np.int16) for f in ImageSequence.Iterator(im)]


def test_spatial_gif_and_mp4_in_views(spatial, tmp_path):
    import imageio_ffmpeg

    firsts = {}
    for view in ("iso", "top", "side", "front"):
        info = animate(spatial, tmp_path / f"{view}.gif", fps=5, dpi=40, view=view)
        frames = _gif(tmp_path / f"{view}.gif")
        assert len(frames) == info.frames == 21 and info.view is VIEWS[view]
        assert np.any(frames[10] != frames[-1])  # the move from 2 s on
        firsts[view] = frames[0]
    for a in firsts:
        for b in firsts:
            if a < b:
                assert np.any(firsts[a] != firsts[b]), (a, b)
    info = animate(spatial, tmp_path / "s.mp4", fps=10, dpi=40, view=(30.0, 45.0))
    assert info.frames == 41 and "azim 30" in str(info)
    meta = next(imageio_ffmpeg.read_frames(str(tmp_path / "s.mp4")))
    assert tuple(meta["size"]) == (256, 192) and meta["fps"] == pytest.approx(10)


def test_planar_runs_refuse_a_view(paper_result, tmp_path):
    with pytest.raises(
        ConfigError, match=r"a view .'top'. is for spatial runs; this model is planar"
    ):
        animate(paper_result, tmp_path / "p.gif", view="top")


def test_cli_animate_views(spatial_dir, tmp_path):
    p = servoctc(
        "animate",
        str(spatial_dir),
        "--view",
        "side",
        "--fps",
        "4",
        "--dpi",
        "30",
        "-o",
        str(tmp_path / "side.gif"),
    )
    assert p.returncode == 0, p.stderr
    assert "side view, azim -90°, elev 0°" in p.stdout and "17 frames" in p.stdout
    p = servoctc(
        "animate",
        str(spatial_dir),
        "--azim",
        "20",
        "--elev",
        "45",
        "--fps",
        "2",
        "--dpi",
        "30",
        "-o",
        str(tmp_path / "a.mp4"),
    )
    assert p.returncode == 0, p.stderr
    assert "iso" not in p.stdout and "azim 20°, elev 45°" in p.stdout
    p = servoctc("animate", str(spatial_dir), "--view", "diagonal")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "not a view" in p.stderr
    p = servoctc("animate", str(spatial_dir), "--elev", "120")
    assert p.returncode == 2 and "elev=120" in p.stderr and "[-90, 90]" in p.stderr


def test_loaded_spatial_run_animates_as_the_run(spatial, spatial_dir):
    back = build_scene(load_run(spatial_dir))
    sc = build_scene(spatial)
    for k in sc.points:
        np.testing.assert_allclose(back.points[k], sc.points[k], atol=1e-12)
    for a, b in zip(sc.arrows, back.arrows, strict=True):
        np.testing.assert_allclose(b["vector"], a["vector"], atol=1e-9)


def test_cli_report_of_a_spatial_run(spatial_dir, tmp_path):
    p = servoctc("report", str(spatial_dir), "-o", str(tmp_path / "r.html"))
    assert p.returncode == 0, p.stderr
    assert "player with 401 frames" in p.stdout
    page = (tmp_path / "r.html").read_text(encoding="utf-8")
    assert '"dim":3' in page and '<div id="views"' in page
