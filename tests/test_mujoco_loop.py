"""The MuJoCo plant's cost (issue 24 §4): its coordinate maps generated from the map's own
code (``CoordinateMap.functions``) and its whole loop in C (``runtime/servoctc_mj.c``).

The references are the loop stepped from Python with the float map of
:mod:`servoctc.plants.coordinate_map` (what the plant did before) and the loop stepped from
Python with the bound generated maps (``native_loop = False``): the C loop must give their
numbers bit for bit, on every shipped scenario that exports to MJCF (both cable options)
and on the imported dm_control acrobot and cart-pole and gymnasium's double pendulum
(MuJoCo on the original file); where it cannot run, the result says why and the Python
loop's numbers are the same.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from servoctc import ConvergenceError, SimulationError, simulate  # noqa: E402
from servoctc.cases import acroboter_spatial  # noqa: E402
from servoctc.cases.acroboter_planar import paper_scenario  # noqa: E402
from servoctc.control.realism import SensorOptions, real_plant  # noqa: E402
from servoctc.plants import MjcfExportError, MujocoPlant  # noqa: E402
from servoctc.plants import mujoco_plant as mp  # noqa: E402
from servoctc.plants.coordinate_map import FLOATS, _polar  # noqa: E402
from servoctc.scenario.files import builtin_scenario, load_scenario  # noqa: E402
from servoctc.scenario.library import builtin_scenarios  # noqa: E402

from .test_mujoco_plant import spatial_tumbler  # noqa: E402

_FIELDS = ("q", "qdot", "qd", "yd", "u", "lam_d", "newton_iters", "newton_residual")


def _run(s, plant, **kw):
    """``simulate`` of scenario ``s`` with ``plant``: (result or None, error text or None,
    the error's partial result or None)."""
    try:
        res = simulate(
            s.model, s.controller(), plant, s.reference, t_final=s.t_final, q0=s.q0,
            qdot0=s.qdot0, qd0=s.qd0, yd0=s.yd0, **kw,
        )  # fmt: skip
        return res, None, None
    except (SimulationError, ConvergenceError) as exc:
        return None, str(exc), getattr(exc, "result", None)


def _same(a, b) -> None:
    """Two results equal bit for bit in every recorded series (NaN where NaN)."""
    assert a.t.shape == b.t.shape
    for f in _FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert (a.u_applied is None) == (b.u_applied is None)
    if a.u_applied is not None:
        np.testing.assert_array_equal(a.u_applied, b.u_applied)
    assert a.status == b.status and a.message == b.message


class FloatMapPlant(MujocoPlant):
    """The plant's step as it was before the generated maps (the float map per element,
    stepped from Python): the reference of the numbers."""

    native_loop = False

    def step(self, q, qdot, u, h):
        m = self.mj_model
        if h != self._h:
            m.opt.timestep = h / self.substeps
            self._h = h
        qpos, qvel, ctrl = self._views
        qpos[:], qvel[:] = self.coordinates.to_mujoco(q, qdot)
        ctrl[:] = u
        self._mj_step(m, self.mj_data, self.substeps)
        if not math.isfinite(float(qpos.sum() + qvel.sum())):
            raise SimulationError("the MuJoCo plant's state is not finite", t=float("nan"))
        return self.coordinates.from_mujoco(qpos, qvel)


def _exportable() -> list[str]:
    out = []
    for name in builtin_scenarios():
        s = builtin_scenario(name)
        if s.inversion != "forward" or s.real_loop:
            continue
        try:
            MujocoPlant(s.model)
        except MjcfExportError:
            continue
        out.append(name)
    return out


@pytest.mark.parametrize("name", _exportable())
def test_the_c_loop_gives_the_python_loops_numbers_on_the_shipped_scenarios(name):
    s = builtin_scenario(name)
    for unilateral in (True, False):
        c = MujocoPlant(s.model, substeps=s.substeps, unilateral_cables=unilateral)
        py = MujocoPlant(s.model, substeps=s.substeps, unilateral_cables=unilateral)
        py.native_loop = False
        old = FloatMapPlant(s.model, substeps=s.substeps, unilateral_cables=unilateral)
        (rc, ec, pc), (rp, ep, pp), (ro, eo, po) = (_run(s, p) for p in (c, py, old))
        assert ec == ep == eo, (ec, ep, eo)
        if rc is None:  # the same failure at the same row, with the same rows before it
            _same(pc, pp)
            _same(pc, po)
            continue
        assert rc.info["plant"]["loop"].startswith("C: "), rc.info["plant"]["loop"]
        assert rp.info["plant"]["loop"] == "Python: native_loop = False"
        _same(rc, rp)
        _same(rc, ro)
        assert rc.counters == rp.counters


def test_the_clamped_cables_are_recorded_as_by_the_python_loop():
    """The paper scenario with real cables: from t = 4 s the controller commands negative
    tensions, MuJoCo applies zero; both loops record the same u_applied."""
    s = paper_scenario()
    c, py = MujocoPlant(s.model), MujocoPlant(s.model)
    py.native_loop = False
    (rc, _, _), (rp, _, _) = _run(s, c), _run(s, py)
    assert rc.u_applied is not None
    clamped = rc.u_applied != rc.u
    assert clamped.any()
    assert np.all(rc.u_applied[clamped] == 0.0) and np.all(rc.u[clamped] < 0.0)
    _same(rc, rp)
    # in chunks (a progress callback): the same
    calls: list[int] = []
    rk, _, _ = _run(s, MujocoPlant(s.model), callback=lambda i, N: calls.append(i))
    assert len(calls) > 50
    _same(rk, rc)


def _package_file(package: str, relative: str) -> Path:
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        pytest.skip(f"{package} is not installed (pip install 'servoctc[test-models]')")
    path = Path(next(iter(spec.submodule_search_locations))) / relative
    if not path.is_file():
        pytest.skip(f"{package} has no {relative}")
    return path


@pytest.mark.parametrize("key", ["acrobot", "cartpole", "double_pendulum"])
def test_the_c_loop_gives_the_python_loops_numbers_on_the_imported_files(tmp_path, key):
    from .test_mjcf_import import CLOSED_LOOP, _scenario_files

    _package_file(*CLOSED_LOOP[key][:2])
    _, on_file = _scenario_files(tmp_path, key)
    s = load_scenario(on_file)
    c, py = s.plant(), s.plant()
    py.native_loop = False
    (rc, ec, _), (rp, ep, _) = _run(s, c), _run(s, py)
    assert ec is None and ep is None, (ec, ep)
    assert rc.info["plant"]["loop"].startswith("C: ")
    _same(rc, rp)
    # the hinge angles unwrapped next to the last step's: the same state after the run
    np.testing.assert_array_equal(c._last, py._last)
    np.testing.assert_array_equal(c.mj_data.qpos, py.mj_data.qpos)
    # and a second run from there (the unwrapping carries over) agrees as well
    (rc2, _, _), (rp2, _, _) = _run(s, c), _run(s, py)
    _same(rc2, rp2)


def test_the_generated_maps_are_the_float_map_bit_for_bit():
    """On the constraints, near them (Newton-Schulz steps) and far off (the SVD: ``ok`` =
    0, exactly where the float form takes it), for the planar and spatial ACROBOTER and a
    spatial body whose local frame is no principal frame."""
    rng = np.random.default_rng(7)
    models = [paper_scenario().model, acroboter_spatial.scenario().model, spatial_tumbler()]
    q0s = [paper_scenario().q0, acroboter_spatial.scenario().q0, None]
    checked = {True: 0, False: 0}
    for md, q0 in zip(models, q0s, strict=True):
        plant = MujocoPlant(md, unilateral_cables=False)
        co = plant.coordinates
        to_mj, to_nat = co.functions()
        base = np.asarray(q0, dtype=float) if q0 is not None else _tumbler_pose(md)
        for scale in [0.0] * 3 + [1e-9] * 20 + [1e-5] * 20 + [3e-2] * 20 + [0.5] * 10:
            q = base + rng.normal(0.0, scale, md.n)
            v = rng.normal(0.0, 1.0, md.n)
            qpos, qvel = co.to_mujoco(q, v)
            a, b, ok = (np.asarray(x).ravel() for x in to_mj(q, v, np.zeros(qpos.size)))
            float_ok = all(_svd_free(co, f, q) for f in co.frames if f.free)
            assert bool(ok[0]) == float_ok
            checked[float_ok] += 1
            if ok[0]:
                np.testing.assert_array_equal(a, qpos)
                np.testing.assert_array_equal(b, qvel)
            n, nd = (np.asarray(x).ravel() for x in to_nat(qpos, qvel))
            n0, nd0 = co.from_mujoco(qpos, qvel)
            np.testing.assert_array_equal(n, n0)
            np.testing.assert_array_equal(nd, nd0)
            # the plant's own step maps with the float form where ok = 0
            plant._q[:], plant._qd[:] = q, v
            plant._to_mj.trigger()
            assert plant._ok[0] == ok[0]
    assert checked[True] > 100 and checked[False] > 5, checked


def _tumbler_pose(md) -> np.ndarray:
    from .test_mujoco_plant import _rigid_motion

    body = next(b for b in md.bodies if b.name == "B")
    q, _ = _rigid_motion(body, md, np.random.default_rng(3))
    return q


def _svd_free(co, f, q) -> bool:
    """Whether the float map's nearest rotation of frame ``f`` at ``q`` needs no SVD."""
    X = [[q[k] for k in f.basic[3 * i : 3 * i + 3]] for i in range(4)]
    D = [[X[1][i] - X[0][i], X[2][i] - X[0][i], X[3][i]] for i in range(3)]
    A = [[sum(D[i][k] * f.binv[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return bool(_polar(A, FLOATS)[1])


def test_a_state_the_generated_map_cannot_take_is_stepped_in_python():
    """The spatial ACROBOTER started off its constraints (its swinging unit's vector 1.5
    times too long: the float map projects it by the SVD): the C loop steps that row in
    Python and goes on in C, with the Python loop's numbers."""
    s = acroboter_spatial.scenario()
    q0 = np.array(s.q0, dtype=float)
    c = MujocoPlant(s.model, unilateral_cables=False)
    free = next(f for f in c.coordinates.frames if f.free)
    q0[list(free.basic[9:12])] *= 1.5  # its vector u
    to_mj, _ = c.coordinates.functions()
    assert float(to_mj(q0, np.zeros(s.model.n), np.zeros(c.mj_model.nq))[2]) == 0.0
    py = MujocoPlant(s.model, unilateral_cables=False)
    py.native_loop = False
    # (a scenario checks its q0 on construction: simulate directly)
    kw = dict(t_final=1.0, q0=q0, qd0=s.q0, constraint_tol=10.0)
    rows = []
    step = c.step
    c.step = lambda q, v, u, h: (rows.append(1), step(q, v, u, h))[1]  # counted
    rc = simulate(s.model, s.controller(), c, s.reference, **kw)
    rp = simulate(s.model, s.controller(), py, s.reference, **kw)
    assert rc.info["plant"]["loop"].startswith("C: ")
    assert len(rows) == 1  # row 0 in Python, the other 99 in C
    _same(rc, rp)


def test_where_the_c_loop_cannot_run_the_result_says_why(monkeypatch):
    s = paper_scenario()
    ref, _, _ = _run(s, MujocoPlant(s.model))
    # a controller on the VM backend
    plant = MujocoPlant(s.model)
    res = simulate(
        s.model, s.replace(backend="vm").controller(), plant, s.reference,
        t_final=s.t_final, q0=s.q0, qd0=s.qd0,
    )  # fmt: skip
    assert res.info["plant"]["loop"] == (
        "Python: the controller's backend 'vm' runs no loop with MuJoCo in C"
    )
    # wrapped in a real loop's sensor: stepped from Python, and said so
    res = simulate(
        s.model, s.controller(), real_plant(MujocoPlant(s.model), SensorOptions()),
        s.reference, t_final=s.t_final, q0=s.q0, qd0=s.qd0,
    )  # fmt: skip
    assert res.info["plant"]["loop"].startswith("Python: stepped from Python (wrapped")
    np.testing.assert_array_equal(res.q, ref.q)
    # no libmujoco beside the mujoco package (or no header): the Python loop, said why
    monkeypatch.setattr(mp, "mj_step_address", lambda m: (None, "no libmujoco shared library"))
    res, _, _ = _run(s, MujocoPlant(s.model))
    assert res.info["plant"]["loop"] == "Python: no libmujoco shared library"
    _same(res, ref)


def test_the_libmujoco_found_is_the_one_the_bindings_loaded():
    address, why = mp.mj_step_address(mujoco)
    assert why is None and isinstance(address, int) and address > 0
    # the missing header is a reason, not an error
    fake = type("M", (), {"__file__": "/nonexistent/mujoco/__init__.py", "__version__": "0"})
    assert mp.mj_step_address(fake) == (
        None,
        "MuJoCo's header /nonexistent/mujoco/include/mujoco/mujoco.h is absent",
    )


def test_a_map_without_a_generated_form_steps_with_the_float_map(monkeypatch):
    """A kind of frame written for floats only (its ``functions()`` fails): the plant maps
    with the float form from Python, the result says why, the numbers are the same."""
    from servoctc.plants.coordinate_map import CoordinateMap

    s = paper_scenario()
    ref, _, _ = _run(s, MujocoPlant(s.model))

    def floats_only(self):
        raise TypeError("must be real number, not SX")

    monkeypatch.setattr(CoordinateMap, "functions", floats_only)
    plant = MujocoPlant(s.model)
    assert plant._to_mj is None
    res, _, _ = _run(s, plant)
    assert res.info["plant"]["loop"] == (
        "Python: the coordinate map has no generated form (must be real number, not SX)"
    )
    _same(res, ref)
