"""``servoctc workspace``: the static workspace.

* the centred, level swinging unit of the spatial robot: its static balance by hand
  (F_1 carries the connector and the unit, the three orienting cables share the unit's
  weight along their slope) and so its margin, exactly;
* a grid symmetric about the robot's mirror plane gives mirrored margins;
* shrinking T_max shrinks the feasible region, each region inside the one before;
* the executors give the same balances; the command line writes its folder.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from servoctc._core.errors import ConfigError
from servoctc.cli import main
from servoctc.planning.workspace import parse_axis, workspace
from servoctc.scenario.files import load_scenario
from servoctc.sweep.executors import ProcessExecutor

ROOT = Path(__file__).resolve().parents[1]
SPATIAL = ROOT / "scenarios" / "spatial.toml"
PAPER_BOUNDED = ROOT / "scenarios" / "paper_bounded.toml"
CABLES = ("F_1", "F_2", "F_3", "F_4")
FANS = ("F_T1", "F_T2", "F_T3")


@pytest.fixture(scope="module")
def spatial():
    return load_scenario(SPATIAL)


@pytest.fixture(scope="module")
def planar():
    return load_scenario(PAPER_BOUNDED)


def _hand_balance(sc):
    """The centred, level unit: F_1 = (m_cc + m_su) g; each orienting cable holds m_su g / 3
    along its slope, from an attachment point 0.2 m from the plate's centre to the
    connector 0.8 m above (the scenario's desired start: z2 = -0.7 m, zA = -1.5 m)."""
    p = sc.parameters
    g, m_cc, m_su = p["g"], p["m_cc"], p["m_su"]
    q = dict(zip(sc.model.coordinates, sc.qd0, strict=True))
    r = math.hypot(q["xA1"], q["yA1"])
    dz = q["z2"] - q["zA1"]
    return (m_cc + m_su) * g, m_su * g / 3 / (dz / math.hypot(r, dz))


def test_the_centred_level_unit_has_the_hand_computed_balance_and_margin(spatial):
    F1, Fk = _hand_balance(spatial)
    assert (round(F1, 3), round(Fk, 3)) == (96.138, 31.347)
    lower = {**{c: 5.0 for c in CABLES}, **{f: -40.0 for f in FANS}}
    upper = {**{c: 100.0 for c in CABLES}, **{f: 40.0 for f in FANS}}
    r = workspace(spatial, {"x_SU": [0.0], "y_SU": [0.0], "z_SU": [-1.5]}, lower=lower, upper=upper)
    u = dict(zip(r.inputs, r.u.reshape(-1), strict=True))
    assert u["F_1"] == pytest.approx(F1, abs=1e-9)
    for c in ("F_2", "F_3", "F_4"):
        assert u[c] == pytest.approx(Fk, abs=1e-9)
    for f in (*FANS, "F_Lx", "F_Ly"):
        assert abs(u[f]) < 1e-9
    # the margin: the nearest limit is F_1's T_max (100 - 96.138 N), then the orienting
    # cables' T_min (31.347 - 5 N)
    assert r.margin.item() == pytest.approx(100.0 - F1, abs=1e-9)
    r2 = workspace(spatial, {"x_SU": [0.0]}, at={"y_SU": 0.0}, lower={c: 5.0 for c in CABLES})
    assert r2.margin.item() == pytest.approx(Fk - 5.0, abs=1e-9)
    assert r2.at["z_SU"] == -1.5 and r2.at["h_CC"] == 0.8 and r2.feasible.item()


def test_a_grid_symmetric_about_the_mirror_plane_gives_mirrored_margins(planar, spatial):
    # planar: mirror x -> -x (P3 <-> P4, F_2 <-> F_3, F_T -> -F_T; the climbing unit at 0)
    x = np.linspace(-0.6, 0.6, 13)
    fan = {"F_T": 30.0}
    r = workspace(
        planar,
        {"x_SU": x, "z_SU": np.linspace(-1.9, -1.0, 7)},
        lower={"F_T": -30.0},
        upper={"F_1": 150.0, **fan},
    )
    assert r.balanced.all() and 0 < np.count_nonzero(r.feasible) < r.feasible.size
    assert np.abs(r.margin - r.margin[::-1]).max() < 1e-9
    F2, F3 = r.inputs.index("F_2"), r.inputs.index("F_3")
    assert np.abs(r.u[..., F2] - r.u[::-1, :, F3]).max() < 1e-8
    # spatial: mirror y -> -y (A2 <-> A3), the fans limited alike
    lim = {f: 20.0 for f in FANS}
    y = np.linspace(-0.5, 0.5, 5)
    s = workspace(
        spatial,
        {"x_SU": np.linspace(-0.5, 0.5, 3), "y_SU": y},
        lower={**{c: 5.0 for c in CABLES}, **{f: -20.0 for f in FANS}},
        upper=lim,
    )
    assert s.balanced.all()
    assert np.abs(s.margin - s.margin[:, ::-1]).max() < 1e-9


def test_shrinking_t_max_shrinks_the_region_monotonically(planar):
    grid = {"x_SU": np.linspace(-1.2, 1.2, 25), "z_SU": np.linspace(-2.2, -0.9, 14)}
    regions, margins = [], []
    for t_max in (400.0, 150.0, 120.0, 110.0, 100.0):
        r = workspace(planar, grid, upper={c: t_max for c in ("F_1", "F_2", "F_3")})
        regions.append(r.feasible)
        margins.append(r.margin)
    counts = [int(np.count_nonzero(f)) for f in regions]
    assert counts == sorted(counts, reverse=True) and counts[0] > counts[-1] > 0
    for big, small in itertools.pairwise(regions):
        assert not np.any(small & ~big)  # each region inside the one before
    for big, small in itertools.pairwise(margins):
        assert np.all(small <= big + 1e-12)


def test_the_feasible_volume_is_the_trapezoidal_rule_of_the_region(planar):
    r = workspace(planar, {"x_SU": np.linspace(-0.2, 0.2, 5), "z_SU": np.linspace(-1.6, -1.4, 3)})
    assert r.feasible.all()
    assert r.feasible_measure == pytest.approx(0.4 * 0.2, rel=1e-12)
    assert r.to_dict()["feasible_area"] == pytest.approx(0.08) and r.measure_unit == "m^2"


def test_parse_axis_and_errors(planar):
    name, vals = parse_axis("x_SU=-0.5:0.5:11")
    assert name == "x_SU" and vals.tolist() == np.linspace(-0.5, 0.5, 11).tolist()
    assert parse_axis("z_SU=-1.2")[1].tolist() == [-1.2]
    for bad in ("x_SU", "x_SU=1:0:3", "x_SU=0:1:0", "x_SU=a:b:c", "=0:1:2", "x_SU=0:1"):
        with pytest.raises(ConfigError, match="START:STOP:NUM"):
            parse_axis(bad)
    with pytest.raises(ConfigError, match="names output 'x'"):
        workspace(planar, {"x": [0.0]})
    with pytest.raises(ConfigError, match="names input 'F_9'"):
        workspace(planar, {"x_SU": [0.0]}, upper={"F_9": 1.0})


@pytest.mark.slow
def test_processes_give_the_serial_balances(planar):
    grid = {"x_SU": np.linspace(-0.6, 0.6, 31), "z_SU": np.linspace(-1.9, -1.0, 19)}
    a = workspace(planar, grid)
    with ProcessExecutor(2) as ex:
        b = workspace(planar, grid, executor=ex)
    assert b.executor["executor"] == "processes" and b.executor["chunks"] == 3
    assert np.array_equal(a.u, b.u) and np.array_equal(a.margin, b.margin, equal_nan=True)


def test_servoctc_workspace_writes_its_folder(tmp_path):
    out = tmp_path / "ws"
    args = ["workspace", str(PAPER_BOUNDED), "--out", str(out), "-q"]
    grid = ["--grid", "x_SU=-0.6:0.6:7", "--grid", "z_SU=-1.8:-1.2:4", "--t-max", "150"]
    assert main([*args, *grid]) == 0
    assert {p.name for p in out.iterdir()} == {
        "workspace.csv",
        "workspace.json",
        "workspace.html",
        "slices.png",
        "volume.png",
    }
    js = json.loads((out / "workspace.json").read_text())
    assert js["poses"] == 28 and js["limits"]["F_1"] == {"lower": 5.0, "upper": 150.0}
    assert js["grid"]["x_SU"] == {"start": -0.6, "stop": 0.6, "num": 7}
    assert (out / "workspace.csv").read_text().count("\n") == 29
    assert main([*args, "--grid", "x_SU=0:1"]) == 2


# -- the climbing unit free within its reach ------------------------------------------
SIX_FANS = ROOT / "scenarios" / "spatial_6fans.toml"
PAIRS = ("F_T1", "F_T2", "F_T3")


def _spatial_limits(t_min=5.0, fan=40.0):
    return {
        "lower": {**{c: t_min for c in CABLES}, **{f: -fan for f in FANS}},
        "upper": {f: fan for f in FANS},
    }


def test_free_climbing_unit_is_the_brute_force_maximum_over_its_reach(planar, spatial):
    # planar: the climbing unit on a dense line of places (the fixed workspace gridded
    # over x_CU itself: no translation argument), against the free search
    lim = {"upper": {"F_T": 30.0, "F_1": 110.0}, "lower": {"F_T": -30.0}}
    c = np.linspace(-0.3, 0.3, 3001)
    for xs, zs in ((0.9, -1.5), (0.25, -1.9)):
        free = workspace(planar, {"x_SU": [xs], "z_SU": [zs]}, free={"x_CU": (-0.3, 0.3)}, **lim)
        brute = workspace(planar, {"x_CU": c}, at={"x_SU": xs, "z_SU": zs}, **lim)
        M = np.where(brute.balanced, brute.margin, -np.inf)
        assert M.max() <= free.margin.item() + 1e-9
        assert free.margin.item() - M.max() < 2e-3  # the dense grid's spacing: 0.2 mm
        assert abs(free.place.item() - c[np.argmax(M)]) < 1e-3
    # spatial: an interior optimum (the off-centre peak of the margin, away from the
    # reach's edges), brute force on a 2-cm grid of places, then 1 mm about the found place
    lim = _spatial_limits()
    pose = {"x_SU": 0.1, "y_SU": 0.05, "z_SU": -2.0}
    free = workspace(
        spatial,
        {k: [v] for k, v in pose.items()},
        free={"x_CU": (-0.6, 0.6), "y_CU": (-0.6, 0.6)},
        **lim,
    )
    cx, cy = free.place.reshape(2)
    assert -0.55 < cx < 0.55 and -0.55 < cy < 0.55  # interior
    coarse = np.linspace(-0.6, 0.6, 61)
    b = workspace(spatial, {"x_CU": coarse, "y_CU": coarse}, at=pose, **lim)
    assert np.nanmax(b.margin) <= free.margin.item() + 1e-9
    fine_x, fine_y = np.linspace(cx - 0.01, cx + 0.01, 21), np.linspace(cy - 0.01, cy + 0.01, 21)
    f = workspace(spatial, {"x_CU": fine_x, "y_CU": fine_y}, at=pose, **lim)
    assert np.nanmax(f.margin) <= free.margin.item() + 1e-9
    assert free.margin.item() - np.nanmax(f.margin) < 1e-3
    assert free.margin.item() > 26.37  # above the centred place's 31.347 - 5 N
    # the reported place holds the reported balance with the climbing unit fixed there
    at = workspace(spatial, {"x_CU": [cx], "y_CU": [cy]}, at=pose, **lim)
    assert at.margin.item() == pytest.approx(free.margin.item(), abs=1e-8)
    np.testing.assert_allclose(at.u.reshape(-1), free.u.reshape(-1), atol=1e-7)
    assert free.points.reshape(3) == pytest.approx([0.1, 0.05, -2.0], abs=1e-9)


def test_free_is_never_below_the_fixed_place_and_the_region_only_grows(planar):
    grid = {"x_SU": np.linspace(-1.2, 1.2, 25), "z_SU": np.linspace(-2.2, -0.9, 14)}
    lim = {"upper": {"F_T": 30.0, "F_1": 120.0}, "lower": {"F_T": -30.0}}
    fixed = workspace(planar, grid, **lim)  # the climbing unit at 0, inside the reach
    free = workspace(planar, grid, free={"x_CU": (-0.4, 0.4)}, **lim)
    wide = workspace(planar, grid, free={"x_CU": None}, **lim)  # the reach: the grid's x
    assert free.free == {"x_CU": (-0.4, 0.4)} and wide.free == {"x_CU": (-1.2, 1.2)}
    assert free.balanced.all() and fixed.balanced.all()
    assert np.all(free.margin >= fixed.margin - 1e-9)
    assert np.all(wide.margin >= free.margin - 1e-9)
    assert not np.any(fixed.feasible & ~free.feasible)
    assert not np.any(free.feasible & ~wide.feasible)
    counts = [int(np.count_nonzero(r.feasible)) for r in (fixed, free, wide)]
    assert counts[0] < counts[1] < counts[2]
    assert np.all(np.abs(free.place) <= 0.4 + 1e-12)
    # translation along the ceiling: a pose and its place shifted together keep the margin
    i, j = 20, 5
    x, c = grid["x_SU"][i], free.place[i, j, 0]
    again = workspace(planar, {"x_SU": [x - c]}, at={"z_SU": grid["z_SU"][j], "x_CU": 0.0}, **lim)
    assert again.margin.item() == pytest.approx(free.margin[i, j], abs=1e-9)
    d = free.to_dict()
    assert d["free"] == {"x_CU": [-0.4, 0.4]} and d["free_pairs"] == {"x_CU": "x_SU"}
    assert "best_x_CU" in free.to_pandas().columns


def test_a_free_output_must_carry_a_gridded_output_along(planar):
    with pytest.raises(ConfigError, match="carries no gridded output along"):
        workspace(planar, {"z_SU": [-1.5, -1.4]}, free={"x_CU": (-0.2, 0.2)})
    with pytest.raises(ConfigError, match="both gridded and free"):
        workspace(planar, {"x_CU": [0.0]}, free={"x_CU": (-0.2, 0.2)})
    with pytest.raises(ConfigError, match="expected finite lo <= hi"):
        workspace(planar, {"x_SU": [0.0]}, free={"x_CU": (0.2, -0.2)})


# -- the six-fan robot: the LP over the redundant inputs ------------------------------
def test_six_fans_lp_margin_is_the_three_pair_margin_with_half_the_fan_room(spatial):
    """A pair of opposed fans of 0..40 N gives the net thrust F of the three-pair robot's
    signed fan (|F| <= 40 N) with the margin max_{p - m = F} min(p, m, 40 - p, 40 - m) =
    (40 - |F|)/2; the cables and drives are the three-pair robot's. So the regions are
    the same and the margin is min(cable gaps, (40 - |F_k|)/2), exactly."""
    six = load_scenario(SIX_FANS)
    assert six.model.redundant
    grid = {
        "x_SU": np.linspace(-1.0, 1.0, 9),
        "y_SU": np.linspace(-1.0, 1.0, 9),
        "z_SU": [-1.5, -2.1],
    }
    r3 = workspace(spatial, grid, **_spatial_limits())
    r6 = workspace(six, grid)  # its scenario's limits: T_min = 5 N, each fan 0..40 N
    assert r6.redundant and r6.to_dict()["margin"] == "lp"
    I3, I6 = list(r3.inputs), list(r6.inputs)
    assert np.array_equal(r3.balanced, r6.balanced) and r3.balanced.any()
    assert np.array_equal(r3.feasible, r6.feasible) and 0 < r6.feasible.sum() < r6.feasible.size
    cab = np.min([r3.u[..., I3.index(c)] - 5.0 for c in CABLES], axis=0)
    fan = np.min([(40.0 - np.abs(r3.u[..., I3.index(f)])) / 2 for f in PAIRS], axis=0)
    np.testing.assert_allclose(r6.margin, np.minimum(cab, fan), atol=1e-9)
    for f in PAIRS:  # the net thrust is the three-pair robot's fan
        net = r6.u[..., I6.index(f + "p")] - r6.u[..., I6.index(f + "m")]
        np.testing.assert_allclose(net, r3.u[..., I3.index(f)], atol=1e-8)
    for c in CABLES:
        np.testing.assert_allclose(r6.u[..., I6.index(c)], r3.u[..., I3.index(c)], atol=1e-8)
    # the centred, level unit: no net thrust, every fan at 20 N, the margin 20 N (the
    # orienting cables' 31.347 - 5 N is farther)
    c = workspace(six, {"x_SU": [0.0], "y_SU": [0.0], "z_SU": [-1.5]})
    u = dict(zip(c.inputs, c.u.reshape(-1), strict=True))
    assert c.margin.item() == pytest.approx(20.0, abs=1e-9)
    for f in PAIRS:
        assert u[f + "p"] == pytest.approx(20.0, abs=1e-8)
        assert u[f + "m"] == pytest.approx(20.0, abs=1e-8)
    # free climbing unit on the six-fan robot: never below the fixed place
    g2 = {"x_SU": np.linspace(-0.8, 0.8, 5), "y_SU": [0.0, 0.4]}
    fx = workspace(six, g2)
    fr = workspace(six, g2, free={"x_CU": (-0.2, 0.2), "y_CU": (-0.2, 0.2)})
    assert np.all(fr.margin >= fx.margin - 1e-7)


# -- the view in the report's player ---------------------------------------------------
def _page_scene(path):
    text = path.read_text(encoding="utf-8")
    m = re.search(r'<script type="application/json" id="scene-data">(.*?)</script>', text, re.S)
    return json.loads(m.group(1).replace("<\\/", "</"))


def test_the_view_carries_the_feasible_poses_and_margins_of_the_csv(tmp_path):
    """workspace.html's scene.workspace: one point per feasible row of workspace.csv, at
    its SU.O (here the grid's x_SU, y_SU, z_SU), with its margin; --at free writes the
    climbing unit's best place per pose too, and its view uses the same rows."""
    import pandas as pd

    out = tmp_path / "ws"
    args = ["workspace", str(SPATIAL), "--out", str(out), "-q", "--t-min", "5"]
    grid = ["--grid", "x_SU=-1:1:5", "--grid", "y_SU=-1:1:5", "--grid", "z_SU=-2.2:-1.2:3"]
    fans = ["--max-abs", "F_T1=40", "--max-abs", "F_T2=40", "--max-abs", "F_T3=40"]
    free = ["--at", "free", "--reach", "x_CU=-0.3:0.3", "--reach", "y_CU=-0.3:0.3"]
    for extra in ([], free):
        assert main([*args, *grid, *fans, *extra]) == 0
        df = pd.read_csv(out / "workspace.csv")
        ws = _page_scene(out / "workspace.html")["workspace"]
        feas = df[df["feasible"]]
        assert (
            ws["count"] == len(feas) == json.loads((out / "workspace.json").read_text())["feasible"]
        )
        assert 0 < ws["count"] < len(df)
        np.testing.assert_allclose(
            ws["points"], feas[["x_SU", "y_SU", "z_SU"]].to_numpy(), atol=1e-5 / 2 + 1e-12
        )
        np.testing.assert_allclose(ws["margin"], feas["margin"], atol=1e-4 / 2 + 1e-12)
        assert ws["margin_max"] == pytest.approx(feas["margin"].max(), abs=1e-12)
        assert ws["point"] == "SU.O" and ws["axes"] == ["x_SU", "y_SU", "z_SU"]
    assert {"best_x_CU", "best_y_CU"} <= set(df.columns)
    assert np.all(np.abs(df[["best_x_CU", "best_y_CU"]].to_numpy()) <= 0.3 + 1e-12)
    assert ws["free"] == {"x_CU": [-0.3, 0.3], "y_CU": [-0.3, 0.3]}
    # the CLI's errors name the option
    assert main([*args, *grid, "--reach", "x_CU=-1:1"]) == 2  # not free
    assert main([*args, *grid, *free[:2], "--reach", "x_CU=1"]) == 2


# -- the dynamic variant: the balance of a translating robot ---------------------------
def test_the_dynamic_variant_is_the_balance_of_the_accelerated_robot(spatial):
    """Two independent checks of ``accel``: a vertical acceleration a of the swinging unit
    and the connector is the static workspace under gravity g + a (the model rebuilt with
    that g); a horizontal one of the whole robot (the climbing unit along) needs the
    horizontal external forces, the drive and the fans, to be the robot's mass times a."""
    lim = _spatial_limits()
    grid = {"x_SU": np.linspace(-0.6, 0.6, 5), "y_SU": [0.0, 0.3], "z_SU": [-1.5, -1.9]}
    up = workspace(spatial, grid, accel={"z_SU": 2.0}, **lim)
    assert up.executor["accel_family"] == {"z_SU": ["z_SU"]}
    heavy = load_scenario(SPATIAL, ["model.parameters.g=11.81"])
    ref = workspace(heavy, grid, **lim)
    np.testing.assert_allclose(up.u, ref.u, atol=1e-8)
    np.testing.assert_allclose(up.margin, ref.margin, atol=1e-8)
    side = workspace(spatial, grid, accel={"x_SU": 1.5}, **lim)
    assert side.executor["accel_family"] == {"x_SU": ["x_SU", "x_CU"]}
    p = spatial.parameters
    I = list(side.inputs)
    t_x = {"F_T1": -math.sqrt(3) / 2, "F_T2": 0.0, "F_T3": math.sqrt(3) / 2}  # fans' x
    fx = side.u[..., I.index("F_Lx")] + sum(side.u[..., I.index(f)] * t_x[f] for f in FANS)
    np.testing.assert_allclose(fx, (p["m_cu"] + p["m_cc"] + p["m_su"]) * 1.5, atol=1e-8)
    t_y = {"F_T1": 0.5, "F_T2": -1.0, "F_T3": 0.5}  # and no force along y
    fy = side.u[..., I.index("F_Ly")] + sum(side.u[..., I.index(f)] * t_y[f] for f in FANS)
    np.testing.assert_allclose(fy, 0.0, atol=1e-8)
    # no acceleration: the static workspace; an acceleration changes the margins
    still = workspace(spatial, grid, accel={"x_SU": 0.0}, **lim)
    static = workspace(spatial, grid, **lim)
    np.testing.assert_array_equal(still.margin, static.margin)
    assert np.max(np.abs(side.margin - static.margin)) > 0.1
    with pytest.raises(ConfigError, match="does not translate the balance"):
        workspace(spatial, grid, accel={"h_CC": 1.0}, **lim)
