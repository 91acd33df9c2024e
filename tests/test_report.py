"""Reloading a result folder, and the self-contained HTML report (structure, offline,
embedded data equal to the run)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from servoctc._core.errors import ConfigError
from servoctc.output.io import NOT_RECORDED, load_run, write_run
from servoctc.output.report import report_html, write_report
from tests.helpers import pendulum_model


@pytest.fixture(scope="module")
def paper_dir(paper_result, tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    write_run(paper_result, out, figure=False)
    return out


@pytest.fixture(scope="module")
def loaded(paper_dir):
    return load_run(paper_dir)


# -- load_run ------------------------------------------------------------------------
def test_load_run_gives_back_the_run(paper_result, loaded):
    r, back = paper_result, loaded
    assert len(back) == len(r) == 601 and back.status == "success"
    for name in ("t", "q", "qdot", "qd", "u", "phi", "phis", "step_time_s"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name), err_msg=name)
    np.testing.assert_array_equal(back.newton_iters, r.newton_iters)
    # recomputed from q with the rebuilt model, not read from a file
    np.testing.assert_allclose(back.distance_error, r.distance_error, atol=1e-15, rtol=0)
    for k in r.points:
        np.testing.assert_allclose(back.points[k], r.points[k], atol=1e-14, rtol=0)
        np.testing.assert_allclose(back.points_desired[k], r.points_desired[k], atol=1e-14, rtol=0)
    assert back.summary()["servo_error_max"] == r.summary()["servo_error_max"]
    assert back.counters == r.counters
    assert back.info["plot_hints"] == dict(r.info["plot_hints"])
    assert back.info["phases"] == [0.0, 2.0, 4.0]
    # what the files do not hold is NaN and said to be so
    assert back.info["loaded_from"]["not_recorded"] == list(NOT_RECORDED)
    assert np.isnan(back.yd).all() and np.isnan(back.lam_d).all()


def test_load_run_of_a_folder_without_plot_hints(paper_dir, paper_result, tmp_path):
    """Folders written before result.json recorded the plot hints get the built-in
    scenario's, and the loaded result says so."""
    import shutil

    d = tmp_path / "old"
    shutil.copytree(paper_dir, d)
    meta = json.loads((d / "result.json").read_text())
    del meta["plot_hints"]
    (d / "result.json").write_text(json.dumps(meta))
    back = load_run(d)
    assert back.info["plot_hints"] == dict(paper_result.info["plot_hints"])
    assert "not in result.json" in back.info["loaded_from"]["plot_hints"]


def test_load_run_refuses_foreign_or_broken_folders(paper_dir, tmp_path):
    import shutil

    with pytest.raises(ConfigError, match="is not a folder"):
        load_run(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match=r"has no result\.csv"):
        load_run(tmp_path / "empty")

    def copy(name):
        d = tmp_path / name
        shutil.copytree(paper_dir, d)
        return d, json.loads((d / "result.json").read_text())

    d, meta = copy("mass")  # parameters no longer those of the recorded model
    meta["scenario"]["parameters"]["m_su"] = 12.0
    (d / "result.json").write_text(json.dumps(meta))
    with pytest.raises(ConfigError, match="differs from the recorded model description"):
        load_run(d)
    d, meta = copy("unknown")
    meta["scenario"]["model"]["name"] = "crane"
    (d / "result.json").write_text(json.dumps(meta))
    with pytest.raises(ConfigError, match="cannot rebuild model 'crane'"):
        load_run(d)
    d, _ = copy("phi")  # a csv whose positions do not satisfy the model's constraints
    import pandas as pd

    df = pd.read_csv(d / "result.csv")
    df["q_x4"] += 1e-3
    df.to_csv(d / "result.csv", index=False, float_format="%.17g")
    with pytest.raises(ConfigError, match="differs from the recorded phi columns"):
        load_run(d)


# -- the report ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def html(loaded):
    return report_html(loaded)


def _scene(html):
    m = re.search(r'<script type="application/json" id="scene-data">(.*?)</script>', html, re.S)
    return json.loads(m.group(1))


def test_report_is_self_contained(html):
    # nothing loaded from elsewhere: no external scripts, style sheets, images or fonts
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert "<link" not in html and "@import" not in html
    assert not re.search(r"url\((?!#)", html)  # only references within the page (SVG clips)
    assert "<script src" not in html
    assert html.count("<svg") == 3  # Fig. 3, inputs, Newton
    for sid in ("player", "summary", "figure3", "inputs", "solver", "scenario"):
        assert f'<section id="{sid}">' in html
    for control in ('id="play"', 'id="slider"', 'id="speed"', 'id="time"', "<canvas"):
        assert control in html
    assert "@@" not in html  # every template slot filled


def test_report_embeds_the_recorded_trajectory(html, paper_result):
    sc = _scene(html)
    assert len(sc["t"]) == len(paper_result) == 601
    assert set(sc["points"]) == set(paper_result.points)
    for k, v in paper_result.points.items():
        np.testing.assert_allclose(np.array(sc["points"][k]), v, atol=5e-6, rtol=0)
        np.testing.assert_allclose(
            np.array(sc["desired"][k]), paper_result.points_desired[k], atol=5e-6, rtol=0
        )
    np.testing.assert_allclose(sc["inputs"]["F_1"], paper_result.u[:, 1], atol=5e-5)
    assert sc["trace_point"] == "SU.O" and sc["ceiling_z"] == 0.0
    assert [c["name"] for c in sc["cables"]] == ["F_1", "F_2", "F_3"]


def test_report_tables_and_figures_carry_the_numbers(html, paper_result):
    s = paper_result.summary()
    # the largest servo error (z_SU, the initial 30 mm) and the most negative tension
    assert f"{s['servo_error_max']['z_SU']['all'] * 1e3:.3f}" in html
    assert f"{s['min_input']['F_1']:.2f}" in html
    assert s["min_input"]["F_1"] < 0  # a cable that would have to push (README: -106 N)
    # tension limits: every cable has steps below zero in the paper case, the table says so
    for k in (1, 2, 3):
        n_neg = int((paper_result.u[:, k] < 0).sum())
        assert n_neg >= 1
    assert html.count('class="num bad"') == 3
    # figure text is kept as text in the SVG: axis labels with units, legends, phases
    for text in (
        "t [s]",
        "x [m]",
        "z [m]",
        "servo error [mm]",
        "F_1 [N]",
        "Newton iterations",
        "phase boundaries",
        "T &gt;= 0 (cable cannot push)",
        "solve time [us]",
    ):
        assert text in html, text
    for tb in ("2 s", "3 s", "4 s"):
        assert f">{tb}<" in html
    # scenario section: gains and parameters as recorded
    assert "m_su" in html and "9.3" in html and "KP" in html


def test_write_report_and_cli(tmp_path):
    from servoctc.cases.acroboter_planar import paper_scenario

    run_dir = tmp_path / "run"
    write_run(paper_scenario(t_final=1.0).run(), run_dir, figure=False)
    info = write_report(load_run(run_dir), tmp_path / "r" / "report.html")
    assert info.path.is_file() and info.bytes == info.path.stat().st_size
    assert info.player_frames == 101
    p = subprocess.run(
        [sys.executable, "-m", "servoctc", "report", str(run_dir)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert (run_dir / "report.html").stat().st_size > 50_000 and "101 frames" in p.stdout
    p = subprocess.run(
        [sys.executable, "-m", "servoctc", "report", str(tmp_path / "none")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 2 and p.stderr.startswith("servoctc: error:")
    assert "not a folder" in p.stderr and "Traceback" not in p.stderr


def test_load_run_does_not_import_plotting(paper_dir):
    code = (
        "import sys\nfrom servoctc.output import load_run\n"
        f"r = load_run({str(paper_dir)!r})\nassert len(r) == 601\n"
        "bad = [m for m in sys.modules if m.startswith('matplotlib')]\nassert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


@pytest.mark.parametrize("kind", ["plot_figure3", "plot_overview", "plot_inputs", "plot_solver"])
def test_figures_label_units_legends_and_phases(paper_result, kind):
    """Every panel has a y label with a unit (or a count), time panels mark t = 2, 3, 4 s,
    every panel has a legend, and the bottom time axis says t [s]."""
    from servoctc.output import plotting

    fig = getattr(plotting, kind)(paper_result)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert axes
    for ax in axes:
        ylabel = ax.get_ylabel()
        assert re.search(r"\[.+\]|iterations", ylabel), (kind, ylabel)
        assert ax.get_legend() is not None, (kind, ylabel)
        if ax.get_xlabel() == "x [m]":  # the stroboscopic panel of Fig. 3
            assert ylabel == "z [m]"
            continue
        phase_lines = sorted(
            round(float(ln.get_xdata()[0]), 9)
            for ln in ax.get_lines()
            if ln.get_linestyle() == ":" and len(set(ln.get_xdata())) == 1
        )
        assert phase_lines == [2.0, 3.0, 4.0], (kind, ylabel, phase_lines)
    assert any(ax.get_xlabel() == "t [s]" for ax in axes)


def test_report_of_a_model_without_cables_or_hints():
    """The README's pendulum: no cables, no rigid body, no plot hints; no warnings."""
    import warnings

    import servoctc as sc

    model = pendulum_model()
    ref = sc.Reference({"x": 0.3 * sc.ramp(0.1, 0.4)})
    ctrl = sc.ServoConstraintCTC(model, KP=[40.0, 0.0], KD=[15.0, 0.0], h=0.01)
    res = sc.simulate(model, ctrl, sc.BaumgartePlant(model), ref, t_final=0.5, q0=[0.0, -1.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        html = report_html(res)
    scene = _scene(html)
    assert scene["cables"] == [] and scene["ceiling_z"] is None and len(scene["t"]) == 51
    assert html.count("<svg") == 3 and 'class="num bad"' not in html


def test_spatial_report_embeds_the_3d_scene_and_view_controls(html, tmp_path):
    """A spatial run: the player gets the 3D positions, the ceiling plane, the first view
    and the named views; the page gets the view controls (the planar page has none)."""
    from servoctc.output.animation import VIEWS
    from servoctc.scenario.files import load_scenario

    res = load_scenario("scenarios/spatial.toml", [("t_final", 2.5)]).replace(backend="vm").run()
    page = report_html(res)
    sc = _scene(page)
    assert sc["dim"] == 3 and len(sc["t"]) == len(res) == 251
    for k, v in res.points.items():
        np.testing.assert_allclose(np.array(sc["points"][k]), v, atol=5e-6, rtol=0)
    assert [b["outline"] for b in sc["bodies"]] == [["A1", "A2", "A3"]]
    assert len(sc["bounds"]) == 6 and np.all(np.array(sc["ceiling_outline"])[:, 2] == 0.0)
    assert sc["view"] == {"name": "iso", "azim": -60.0, "elev": 30.0}
    assert sc["views"] == {k: [v.azim, v.elev] for k, v in VIEWS.items()}
    ft1 = np.array(sc["arrows"][[a["name"] for a in sc["arrows"]].index("F_T1")]["vector"])
    assert ft1.shape == (251, 3)
    assert '<div id="views" class="controls"' in page and 'id="view"' in page
    assert "<b>drag</b> the drawing to orbit" in page and "@@" not in page
    assert page.count("<svg") == 3
    assert 'id="views"' not in html and "to orbit" not in html and "dim" not in _scene(html)


def test_the_report_speaks_of_the_model_at_hand(tmp_path):
    """ "Fig. 3" only for the paper's scenario, the player's note only of what the model
    has (issue 25: the swinging unit and Fig. 3 in every report)."""
    from servoctc.cases import crane
    from servoctc.cases.acroboter_planar import paper_scenario
    from servoctc.output.report import report_html

    paper = report_html(paper_scenario(t_final=0.3).run())
    assert "<h2>Fig. 3: motion, constraint violation and servo-constraint errors</h2>" in paper
    assert "the rigid body SU with its centre of mass, the point masses CU and CC," in paper
    other = report_html(crane.scenario(t_final=0.3).run())
    assert "Fig. 3" not in other and "swinging unit" not in other
    assert "<h2>Motion, constraint violation and servo-constraint errors</h2>" in other
    assert "the point masses cart and load" in other and "path of L " in other


def test_an_animation_without_cables_has_no_tension_colour_bar(tmp_path):
    from servoctc.cases import two_link_arm
    from servoctc.output.animation import animate

    res = two_link_arm.scenario(t_final=0.2).run()
    info = animate(res, tmp_path / "a.gif", fps=10, dpi=40)
    assert info.frames >= 2
    from PIL import Image

    with Image.open(tmp_path / "a.gif") as im:
        im.seek(0)
        frame = np.asarray(im.convert("RGB"), dtype=float)
    # the colour bar's box (right edge of the frame) holds no viridis colours: grey/white only
    right = frame[:, int(0.86 * frame.shape[1]) :, :]
    assert np.max(np.ptp(right, axis=2)) < 60


def test_the_report_says_which_cables_would_have_to_push():
    """As ``servoctc run`` says it (issue 25): the paper's default run, not the bounded
    one."""
    from servoctc.cases.acroboter_planar import paper_scenario
    from servoctc.output.report import report_html
    from servoctc.scenario.files import load_scenario

    html_paper = report_html(paper_scenario(t_final=4.5).run())
    assert '<p class="warning">Warning: cables F_1 (t in [4, 4.01] s, down to -105.99 N)' in (
        html_paper
    )
    bounded = load_scenario("scenarios/paper_bounded.toml").replace(t_final=4.5)
    assert 'class="warning"' not in report_html(bounded.run())
