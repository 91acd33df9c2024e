"""Force elements, coordinate inertia and the winch, against closed forms; the two
literature benchmarks (crane with a winch, mass-spring chain) against their flat inverses."""

from __future__ import annotations

import numpy as np
import pytest

import servoctc as sc
from servoctc.analysis import equilibrium
from servoctc.analysis.feasibility import ideal_inputs
from servoctc.cases import crane_winch, mass_spring_chain
from servoctc.control import BaumgartePlant
from servoctc.elements import (
    CoordinateForce,
    CoordinateInertia,
    Gravity,
    LinearDrive,
    Point,
    PointMass,
    SpringDamper,
    Winch,
)
from servoctc.model.file import model_from_dict
from servoctc.model.library import load_builtin

M, K, C, X0 = 2.0, 8.0, 0.4, 0.5


def oscillator(kind: str) -> sc.Model:
    """A mass on a spring-damper to a fixed point (rest length 1 m) or on a coordinate."""
    pts = [Point("A", (0.0, 0.0)), Point("P", ("x", 0.0))]
    if kind == "spring_damper":
        forces = [SpringDamper("s", "A", "P", K, 1.0, C)]
    else:
        forces = [CoordinateForce("s", "x", stiffness=K, damping=C, rest=1.0)]
    return sc.Model(
        coordinates=["x"],
        points=pts,
        bodies=[PointMass("m", "P", M)],
        actuators=[LinearDrive("x")],
        forces=forces,
        gravity=Gravity(0.0),
    )


def damped_free_response(t: np.ndarray) -> np.ndarray:
    wn, z = np.sqrt(K / M), C / (2 * np.sqrt(K * M))
    wd = wn * np.sqrt(1 - z**2)
    return X0 * np.exp(-z * wn * t) * (np.cos(wd * t) + z / np.sqrt(1 - z**2) * np.sin(wd * t))


@pytest.mark.parametrize("kind", ["spring_damper", "coordinate_force"])
@pytest.mark.parametrize("backend", ["vm", "compiled"])
def test_oscillator_frequency_and_damping(kind, backend):
    """x(t) of m x'' + c x' + k x = 0 from x(0) = 0.5 m at rest, through the plant (RK4)."""
    plant = BaumgartePlant(oscillator(kind), backend=backend)
    h, N = 1e-3, 4000
    q, v, xs = np.array([1.0 + X0]), np.zeros(1), []
    for _ in range(N):
        q, v = plant.step(q, v, np.zeros(1), h)
        xs.append(q[0] - 1.0)
    t = h * np.arange(1, N + 1)
    assert np.abs(np.array(xs) - damped_free_response(t)).max() < 1e-11


def test_spring_damper_force_and_file_equivalence():
    md = oscillator("spring_damper")
    # stretched by 0.5 m, moving apart at 0.1 m/s: T = 8 * 0.5 + 0.4 * 0.1 pulls P back
    assert md.Q_f([1.5], [0.1]) == pytest.approx([-4.04], abs=1e-14)
    assert md.Q_f([0.7]) == pytest.approx([2.4], abs=1e-14)  # compressed: pushes
    assert not load_builtin("crane").has_forces and md.has_forces
    data = {
        "model": {"name": "model", "coordinates": ["x"]},
        "gravity": {"g": 0.0},
        "points": {"A": [0.0, 0.0], "P": ["x", 0.0]},
        "point_masses": {"m": {"point": "P", "mass": M}},
        "forces": {
            "s": {
                "type": "spring_damper",
                "a": "A",
                "b": "P",
                "stiffness": K,
                "rest_length": 1.0,
                "damping": C,
            }
        },
        "actuators": {"F_x": {"type": "linear_drive", "coordinate": "x"}},
    }
    assert model_from_dict(data).describe() == md.describe()


@pytest.mark.parametrize(
    ("section", "entry", "message"),
    [
        (
            "forces",
            {"type": "spring_damper", "a": "A", "b": "P", "stiffness": -1.0, "rest_length": 1.0},
            "forces.s.stiffness: -1.0 is invalid; expected a stiffness >= 0",
        ),
        (
            "forces",
            {"type": "spring_damper", "a": "A", "b": "Q", "stiffness": 1.0, "rest_length": 1.0},
            "forces.s.b: point 'Q' is used but never defined",
        ),
        ("forces", {"type": "spring", "a": "A"}, "forces.s.type='spring' is invalid"),
        (
            "forces",
            {"type": "coordinate_force", "coordinate": "y"},
            "forces.s.coordinate: 'y' is not a coordinate",
        ),
        (
            "coordinate_inertias",
            {"coordinate": "x", "inertia": 0.0},
            "coordinate_inertias.s.inertia: 0.0 is invalid",
        ),
        (
            "winches",
            {"drum": "x", "a": "A", "b": "A", "radius": 0.1, "inertia": 0.1},
            "winches.s: Winch 's': a = b = 'A'; expected two distinct points",
        ),
        (
            "winches",
            {"drum": "x", "a": "A", "b": "P", "radius": 0.1, "inertia": 0.1, "J": 1},
            "winches.s.J: unknown key",
        ),
    ],
)
def test_force_sections_validated(section, entry, message):
    data = {
        "model": {"name": "m", "coordinates": ["x"]},
        "points": {"A": [0.0, 0.0], "P": ["x", 0.0]},
        "point_masses": {"m": {"point": "P", "mass": 1.0}},
        "actuators": {"F": {"type": "linear_drive", "coordinate": "x"}},
        section: {"s": entry},
    }
    with pytest.raises(sc.ModelError, match=message.replace("(", r"\(").replace(")", r"\)")):
        model_from_dict(data)


def test_coordinate_inertia_and_winch_mass_matrix():
    md = load_builtin("crane_winch")
    assert md.M.diagonal().tolist() == [10.0, 100.0, 100.0, 0.1]
    assert md.constraint_names == ("hoist.rope",)
    w = Winch("w", "b", "A", "P", radius=0.1, inertia=0.1)
    assert w.torque().name == "tau_w" and w.torque().coordinate == "b"
    assert CoordinateInertia("J", "b", 0.3).describe()["inertia"] == 0.3
    with pytest.raises(sc.ModelError, match="radius=0 is invalid"):
        Winch("w", "b", "A", "P", radius=0, inertia=0.1)


def test_crane_winch_static_torque():
    """At rest the drum holds the load: tau = -r m_L g, F = 0; the rope tension is m_L g."""
    md = load_builtin("crane_winch")
    eq = equilibrium(md, [0.3, -4.0], [0.3, 0.3, -4.0, 40.0])
    assert eq.u == pytest.approx([0.0, crane_winch.static_torque()], abs=1e-9)
    assert crane_winch.static_torque() == pytest.approx(-98.1, rel=1e-15)
    assert eq.q[3] == pytest.approx(40.0, abs=1e-9)


def _fitted_order(hs, errs):
    return float(np.polyfit(np.log(hs), np.log(errs), 1)[0])


def _feedforward_error(scenario, flat):
    """max |u_BE - u_flat(t_{i+1})| of the ideal feedforward (no gains, exact state)."""
    ide = ideal_inputs(scenario)
    t, U = ide["t"], ide["u"]
    Uf = np.array([np.array(flat(ti + scenario.h)[1]).ravel() for ti in t])
    return np.abs(U - Uf).max(axis=0)


def test_crane_winch_feedforward_converges_to_flat_inverse():
    """Backward Euler's inputs converge to the flat inverse at first order in h."""
    flat = crane_winch.flat_inverse()
    hs = [0.02, 0.01, 0.005]
    errs = np.array(
        [_feedforward_error(crane_winch.scenario(h=h, KP=0.0, KD=0.0), flat) for h in hs]
    )
    for k in range(2):  # F, tau
        assert _fitted_order(hs, errs[:, k]) == pytest.approx(1.0, abs=0.05)
    assert errs[1, 0] < 0.34 and errs[1, 1] < 0.041  # N, N m at h = 0.01 s (|F| ~ 27 N)
    # the flat inverse's own start: the load at rest 4 m below the trolley, beta = 40 rad
    q, u = (np.array(a).ravel() for a in flat(0.0))
    assert q == pytest.approx([0.0, 0.0, -4.0, 40.0]) and u == pytest.approx([0.0, -98.1])


def test_chain_flat_inverse_closed_form_and_feedforward():
    """n = 2: F = (m1 + m2) p'' + m1 m2 / k p'''' (written out here), and Backward Euler's
    force converges to it at first order."""
    ref = mass_spring_chain.scenario().reference
    flat = mass_spring_chain.flat_inverse(ref, 2)
    p = ref.profiles["x_first"]
    t = np.linspace(0.0, 6.0, 61)
    closed = 3.0 * p.derivative(2)(t) + 2.0 * p.derivative(4)(t)
    assert np.array([float(flat(ti)[1]) for ti in t]) == pytest.approx(closed, abs=1e-12)
    assert (
        mass_spring_chain.chain_model(2).describe() == load_builtin("mass_spring_chain").describe()
    )
    hs = [0.02, 0.01, 0.005]
    errs = [
        _feedforward_error(mass_spring_chain.scenario(h=h, KP=0.0, KD=0.0), flat)[0] for h in hs
    ]
    assert _fitted_order(hs, errs) == pytest.approx(1.0, abs=0.1)


def test_force_elements_vm_and_compiled_agree():
    """The closed loop of the chain (spring forces in eq. 8 and eq. 15) on both backends."""
    base = mass_spring_chain.scenario(t_final=2.0)
    a = base.replace(backend="vm").run()
    b = base.replace(backend="compiled").run()
    assert a.success and b.success
    assert np.abs(a.q - b.q).max() < 1e-12 and np.abs(a.u - b.u).max() < 1e-9


def test_chain_window_closes_as_n_grows():
    """docs/benchmarks.md: with the 20 s move, h = 0.2 s is usable (< 10 % of max |F|) for
    n = 2, 3, 4 at tol 1e-10, while h = 0.05 s is for n = 2 and 3 (at 1e-12) but not
    n = 4, where the residual amplification (about delta/h^8) dominates: a warm start
    accepted within tol (the default min_iter = 0; tests/test_high_index.py has the
    remedy, min_iter = 1)."""
    umax = {2: 0.0627, 3: 0.0710, 4: 0.0852}  # N, max |F| of the flat inverse
    err = mass_spring_chain.feedforward_error
    for n in (2, 3, 4):
        assert err(n, 0.2, 1e-10, duration=20.0) < 0.1 * umax[n]
    assert err(2, 0.05, 1e-12, duration=20.0) < 0.03 * umax[2]
    assert err(3, 0.05, 1e-12, duration=20.0) < 0.1 * umax[3]
    assert err(3, 0.05, 1e-8, duration=20.0) > 10 * umax[3]  # the tolerance matters
    assert err(4, 0.05, 1e-12, duration=20.0) > 10 * umax[4]
    assert [mass_spring_chain.index(n) for n in (2, 3, 4)] == [5, 7, 9]
