"""Animations: GIF and MP4 files read back (frame count, size, frames differ), the frame
timing, and what the scene draws (cables by tension, thrust arrow, rail) checked against
the model's geometry."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from servoctc._core.errors import ConfigError
from servoctc.output.animation import PUSH_COLOR, _Renderer, animate, build_scene, frame_rows
from servoctc.output.io import load_run, write_run
from tests.helpers import pendulum_model, servoctc


@pytest.fixture(scope="module")
def short_dir(tmp_path_factory):
    """A 0.5 s run of the paper scenario, written as `servoctc run --out` writes it."""
    from servoctc.cases.acroboter_planar import paper_scenario

    out = tmp_path_factory.mktemp("short")
    write_run(paper_scenario(t_final=0.5).run(), out, figure=False)
    return out


@pytest.fixture(scope="module")
def short(short_dir):
    return load_run(short_dir)


def _gif_frames(path):
    from PIL import Image, ImageSequence

    with Image.open(path) as im:
        durations = []
        frames = []
        for fr in ImageSequence.Iterator(im):
            durations.append(fr.info.get("duration"))
            frames.append(np.asarray(fr.convert("RGB"), dtype=np.int16))
        return frames, durations, im.size


def test_gif_frames_size_timing_and_motion(short, tmp_path):
    info = animate(short, tmp_path / "a.gif", fps=10, dpi=50)
    # 0.5 s at 10 fps in real time: frames at t = 0, 0.1, ..., 0.5
    assert info.frames == 6 and (info.width, info.height) == (320, 240)
    frames, durations, size = _gif_frames(tmp_path / "a.gif")
    assert len(frames) == 6 and size == (320, 240)
    assert durations == [100] * 6  # ms per frame: real time at 10 fps
    assert info.bytes == (tmp_path / "a.gif").stat().st_size > 0
    for a, b in itertools.pairwise(frames):
        changed = np.any(a != b, axis=2).sum()
        assert changed > 50, "consecutive frames should differ (clock, robot, trace)"


def test_gif_frame_rate_is_whole_hundredths(short, tmp_path):
    info = animate(short, tmp_path / "b.gif", fps=30, dpi=40)
    assert info.fps == pytest.approx(100 / 3)  # 3 cs per frame, reported as used
    frames, durations, _ = _gif_frames(tmp_path / "b.gif")
    assert durations == [30] * len(frames) and len(frames) == info.frames == 17


def test_mp4_frames_size_and_motion(short, tmp_path):
    import imageio_ffmpeg

    info = animate(short, tmp_path / "a.mp4", fps=10, speed=0.5, dpi=50)
    assert info.frames == 11  # 0.5 s shown at half speed: 1 s of video at 10 fps
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "a.mp4"))
    meta = next(reader)
    # 320 x 240 is a multiple of 16 already: no padding
    assert tuple(meta["size"]) == (320, 240) == (info.width, info.height)
    assert meta["fps"] == pytest.approx(10)
    frames = [np.frombuffer(f, np.uint8).reshape(240, 320, 3).astype(np.int16) for f in reader]
    assert len(frames) == 11
    for a, b in itertools.pairwise(frames):
        assert np.abs(a - b).max() > 60  # the moving clock and robot, beyond codec noise


def test_mp4_pads_to_macroblocks(short, tmp_path):
    import imageio_ffmpeg

    info = animate(short, tmp_path / "p.mp4", fps=4, dpi=33)  # 211 x 158 pixels drawn
    assert (info.width, info.height) == (224, 160)
    meta = next(imageio_ffmpeg.read_frames(str(tmp_path / "p.mp4")))
    assert tuple(meta["size"]) == (224, 160)


def test_frame_rows_follow_time(short):
    t = short.t
    for speed, fps in ((1.0, 25.0), (2.0, 25.0), (0.25, 10.0), (1.0, 30.0)):
        rows = frame_rows(short, speed=speed, fps=fps)
        j = np.arange(rows.size)
        assert np.all(np.abs(t[rows] - j * speed / fps) <= 0.5 * short.h + 1e-12)
        assert t[rows[-1]] > t[-1] - speed / fps - 1e-12
    assert frame_rows(short, speed=1.0, fps=25.0).tolist() == list(range(0, 51, 4))


def test_scene_geometry_from_the_model(paper_result):
    sc = build_scene(paper_result)
    assert [c["name"] for c in sc.cables] == ["F_1", "F_2", "F_3"]
    assert [(c["a"], c["b"]) for c in sc.cables] == [("P1", "P2"), ("P2", "P3"), ("P2", "P4")]
    assert [b["name"] for b in sc.bodies] == ["SU"] and sc.bodies[0]["com"] == "SU.C"
    rail = {m["name"]: m["on_rail"] for m in sc.masses}
    assert rail == {"CU": True, "CC": False}  # P1 stays on the ceiling z = 0
    arrows = {a["name"]: a for a in sc.arrows}
    # the thrust acts at SU.T along x-bar, i.e. from P3 towards P4, with magnitude F_T
    p3, p4 = paper_result.points["P3"], paper_result.points["P4"]
    ex = (p4 - p3) / np.linalg.norm(p4 - p3, axis=1, keepdims=True)
    ft = paper_result.u[:, paper_result.inputs.index("F_T")]
    assert arrows["F_T"]["point"] == "SU.T"
    np.testing.assert_allclose(arrows["F_T"]["vector"], ft[:, None] * ex, atol=1e-12)
    # the drive F_L acts along x on the point that carries x1
    fl = paper_result.u[:, 0]
    np.testing.assert_allclose(arrows["F_L"]["vector"], np.c_[fl, 0 * fl], atol=0)
    assert arrows["F_L"]["point"] == "P1"
    # the longest thrust arrow is 15 % of the drawing's size
    size = max(np.ptp(np.concatenate(list(sc.points.values()) + list(sc.desired.values())), 0))
    longest = np.abs(ft).max() * arrows["F_T"]["scale"]
    assert longest == pytest.approx(0.15 * size)
    assert sc.trace_point == "SU.O" and sc.ceiling_z == 0.0


def test_cable_colour_follows_tension_and_pushing_is_dashed_red(paper_result):
    from matplotlib.colors import same_color

    k_neg = int(np.argmin(paper_result.u[:, 1]))  # F_1 is negative once (t = 4 s)
    assert paper_result.u[k_neg, 1] < 0
    rows = [0, k_neg]
    sc = build_scene(paper_result, rows)
    rend = _Renderer(sc, speed=1.0, dpi=40, figsize=(6.4, 4.8))
    rend.draw(0)
    line = rend.cables["F_1"]
    tension = paper_result.u[0, 1]
    assert tension > 0 and line.get_linestyle() == "-"
    assert same_color(line.get_color(), rend.cmap(rend.norm(tension)))
    img = rend.draw(1)
    assert same_color(line.get_color(), PUSH_COLOR) and line.get_linestyle() == "--"
    assert img.shape == (192, 256, 3)


def test_animation_errors_name_what_to_do(short, tmp_path):
    with pytest.raises(ConfigError, match=r"expected \.gif or \.mp4"):
        animate(short, tmp_path / "a.avi")
    with pytest.raises(ConfigError, match=r"fps <= 50 or write \.mp4"):
        animate(short, tmp_path / "a.gif", fps=60)
    with pytest.raises(ConfigError, match="speed=0"):
        frame_rows(short, speed=0)
    with pytest.raises(ConfigError, match="larger speed or a lower fps"):
        frame_rows(short, speed=1e-5)


def test_cli_animate_default_gif_and_errors(short_dir, tmp_path):
    p = servoctc("animate", str(short_dir), "--fps", "10", "--dpi", "30")
    assert p.returncode == 0, p.stderr
    assert (short_dir / "animation.gif").is_file() and "6 frames" in p.stdout
    p = servoctc("animate", str(short_dir), "-o", str(tmp_path / "x.avi"))
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "expected .gif or .mp4" in p.stderr
    p = servoctc("animate", str(tmp_path / "nothing"))
    assert p.returncode == 2 and "is not a folder" in p.stderr and "Traceback" not in p.stderr
    p = servoctc("animate", str(short_dir), "--speed", "0")
    assert p.returncode == 2 and "--speed" in p.stderr


def test_any_planar_model_animates(tmp_path):
    """The README's pendulum (a point mass on a rod, pushed along x): no cables, no
    rigid body, no ceiling; the drive is drawn as an arrow at the bob."""
    import servoctc as sc

    model = pendulum_model()
    ref = sc.Reference({"x": 0.3 * sc.ramp(0.1, 0.4)})
    ctrl = sc.ServoConstraintCTC(model, KP=[40.0, 0.0], KD=[15.0, 0.0], h=0.01)
    plant = sc.BaumgartePlant(model, sc.Baumgarte(alpha=40.0, beta=60.0))
    res = sc.simulate(model, ctrl, plant, ref, t_final=0.5, q0=[0.0, -1.0])
    scene = build_scene(res)
    assert scene.cables == () and scene.bodies == () and scene.ceiling_z is None
    assert [(m["name"], m["on_rail"]) for m in scene.masses] == [("bob", False)]
    (arrow,) = scene.arrows
    assert arrow["point"] == "P" and arrow["kind"] == "LinearDrive"
    np.testing.assert_array_equal(arrow["vector"][:, 0], res.u[:, 0])
    info = animate(res, tmp_path / "pendulum.gif", fps=10, dpi=30)
    frames, _, size = _gif_frames(tmp_path / "pendulum.gif")
    assert len(frames) == info.frames == 6 and size == (192, 144)
    assert np.any(frames[0] != frames[-1])
