"""Model files: the format, its error messages, the built-in files and the structural check."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

import servoctc.model.library
import servoctc.scenario.library
from servoctc import ModelError
from servoctc._core.errors import ConfigError
from servoctc.cases.acroboter_planar import AcroboterParameters, build_model
from servoctc.model.file import load_model, model_file_from_dict, model_from_dict, read_model_file
from servoctc.model.library import builtin_model_path, builtin_models, load_builtin, read_builtin

BASE = """
[model]
name = "bob_on_a_drive"
coordinates = ["xc", "x", "z"]

[parameters]
m = 1.5
L = 1.0

[points]
C = ["xc", 0.0]
P = ["x", "z"]
Q = ["x", "z"]

[point_masses.cart]
point = "C"
mass = 2.0

[point_masses.bob]
point = "P"
mass = "m"

[bodies.rod]
first = "C"
second = "Q"
length = "L"
mass = 0.1
com = [0.5, 0.0]
inertia = 0.01
inertia_about = "com"
local_points = { T = [1.0, 0.0] }

[actuators.F]
type = "linear_drive"
coordinate = "xc"

[actuators.T]
type = "cable"
a = "C"
b = "P"

[outputs.x_cart]
type = "coordinate"
coordinate = "xc"

[outputs.x_bob]
type = "component"
point = "P"
axis = "x"

[reference_pose]
xc = 0.0
x = 0.0
z = -1.0
"""


def base() -> dict:
    import tomllib

    return tomllib.loads(BASE)


def test_base_file_builds(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(BASE)
    mf = read_model_file(path)
    md = mf.model
    assert md.coordinates == ("xc", "x", "z") and md.input_names == ("F", "T")
    assert md.constraint_names == ("rod.length",) and mf.parameters == {"m": 1.5, "L": 1.0}
    np.testing.assert_array_equal(mf.reference_pose, [0.0, 0.0, -1.0])
    # overrides replace the named parameter wherever it is used
    heavy = load_model(path, {"m": 3.0})
    assert heavy.M[1, 1] - md.M[1, 1] == pytest.approx(1.5)
    assert load_model(path).M[1, 1] == pytest.approx(md.M[1, 1])
    d = base()
    d["reference_pose"]["z"] = -2.0
    assert model_from_dict(d, {"L": 2.0}).phi([0, 0, -2.0]) == pytest.approx([0.0])


def _set(path: str, value):
    """A mutation setting ``a.b.c = value`` (``value`` None deletes the key)."""

    def mutate(d):
        keys = path.split(".")
        for k in keys[:-1]:
            d = d.setdefault(k, {})
        if value is None:
            del d[keys[-1]]
        else:
            d[keys[-1]] = value

    return mutate


# (id, mutation, expected message: a regular expression matched against str(error))
MALFORMED = [
    ("unknown top-level key", _set("bodys", {}), r"bodys: unknown key"),
    ("unknown element key", _set("bodies.rod.masss", 1.0), r"bodies\.rod\.masss: unknown key"),
    ("missing model name", _set("model.name", None), r"model\.name: required key is missing"),
    (
        "point used but never defined",
        _set("point_masses.bob.point", "P9"),
        r"point_masses\.bob\.point: point 'P9' is used but never defined.*defined points: C, P, Q",
    ),
    (
        "cable between the same point",
        _set("actuators.T.b", "C"),
        r"actuators\.T: Cable T\('C', 'C'\): both ends are the same point; expected two "
        r"distinct points$",
    ),
    (
        "zero-length base (same point)",
        _set("bodies.rod.second", "C"),
        r"bodies\.rod: RigidBody2D 'rod': first='C' and second='C' are the same point; a body "
        r"needs two distinct basic points$",
    ),
    (
        "zero base length",
        _set("bodies.rod.length", 0.0),
        r"bodies\.rod\.length: 0\.0 is invalid; expected a base length > 0",
    ),
    (
        "output refers to a missing point",
        _set("outputs.x_bob.point", "R"),
        r"outputs\.x_bob\.point: point 'R' is used but never defined",
    ),
    (
        "output refers to a missing body point",
        _set("outputs.x_bob.point", "rod.X"),
        r"outputs\.x_bob\.point: 'rod\.X': body 'rod' has no local point 'X'.*\['C', 'T'\]",
    ),
    (
        "duplicate names",
        _set("points.cart", [0.0, 0.0]),
        r"point_masses\.cart: duplicate name 'cart' \(already used in points\.cart\)",
    ),
    (
        "coordinate and parameter with one name",
        _set("parameters.x", 1.0),
        r"parameters\.x: duplicate name 'x' \(already used in model\.coordinates\[1\]\)",
    ),
    (
        "wrong vector length (point)",
        _set("points.P", ["x", "z", 0.0]),
        r"points\.P: \['x', 'z', 0\.0\] has 3 components; expected 2",
    ),
    (
        "wrong vector length (com)",
        _set("bodies.rod.com", [0.5]),
        r"bodies\.rod\.com: \[0\.5\] has 1 entries; expected 2 numbers",
    ),
    (
        "negative mass",
        _set("point_masses.cart.mass", -2.0),
        r"point_masses\.cart\.mass: -2\.0 is invalid; expected a mass > 0 \(kg\)",
    ),
    (
        "negative mass through a parameter",
        _set("parameters.m", -1.5),
        r"point_masses\.bob\.mass: 'm' = -1\.5 is invalid; expected a mass > 0",
    ),
    (
        "unknown parameter",
        _set("bodies.rod.inertia", "J"),
        r"bodies\.rod\.inertia: 'J' is neither a number nor a parameter; \[parameters\]: L, m",
    ),
    (
        "parameter that is not a number",
        _set("parameters.m", "heavy"),
        r"parameters\.m='heavy' is invalid; expected a number$",
    ),
    (
        "infinite parameter",
        _set("parameters.L", float("inf")),
        r"parameters\.L: inf is invalid; expected a finite number",
    ),
    (
        "actuator named like its type, a key missing",
        lambda d: (
            d["actuators"].pop("T"),
            d["actuators"].update(cable={"type": "cable", "a": "C"}),
        ),
        r"actuators\.cable\.b: required key is missing$",
    ),
    (
        "unknown actuator type",
        _set("actuators.T.type", "rope"),
        r"actuators\.T\.type='rope' is invalid; expected one of 'linear_drive', 'cable', "
        r"'thruster'",
    ),
    (
        "actuator without type",
        _set("actuators.T.type", None),
        r"actuators\.T: key 'type' is missing",
    ),
    (
        "drive on an unknown coordinate",
        _set("actuators.F.coordinate", "y"),
        r"actuators\.F\.coordinate: 'y' is not a coordinate; the model's coordinates are "
        r"\['xc', 'x', 'z'\]",
    ),
    (
        "thruster at a missing local point",
        _set("actuators.T", {"type": "thruster", "body": "rod", "point": "N"}),
        r"actuators\.T\.point: 'N' is not a local point of body 'rod' "
        r"\(its local points: \['T'\]\)",
    ),
    (
        "thruster on a missing body",
        _set("actuators.T", {"type": "thruster", "body": "arm", "point": "T"}),
        r"actuators\.T\.body: 'arm' is not a rigid body; bodies: \['rod'\]",
    ),
    (
        "reserved local point name",
        _set("bodies.rod.local_points", {"C": [0.0, 0.0]}),
        r"bodies\.rod: RigidBody2D 'rod': local point name 'C' is reserved for the centre of "
        r"mass$",
    ),
    (
        "inertia_about missing",
        _set("bodies.rod.inertia_about", None),
        r"bodies\.rod\.inertia_about: required key is missing",
    ),
    (
        "inertia_about misspelt",
        _set("bodies.rod.inertia_about", "cog"),
        r"bodies\.rod\.inertia_about='cog' is invalid; input should be 'com' or 'first_point'",
    ),
    (
        "a number as a string of the wrong kind",
        _set("bodies.rod.mass", True),
        r"bodies\.rod\.mass=True is invalid; expected a number or the name of a parameter",
    ),
    (
        "point component neither coordinate nor number",
        _set("points.P", ["x", "zz"]),
        r"points\.P\[1\]: 'zz' is neither a coordinate \(xc, x, z\) nor a parameter nor a number",
    ),
    (
        "linear output with an unknown quantity",
        _set("outputs.x_bob", {"type": "linear", "terms": {"P.y": 1.0}}),
        r"outputs\.x_bob\.terms\.P\.y: 'P\.y' is neither a coordinate .* nor '<point>\.<axis>'",
    ),
    (
        "more outputs than inputs",  # fewer is a redundant input set (tests/test_redundant.py)
        _set("outputs.z_bob", {"type": "coordinate", "coordinate": "z"}),
        r"2 inputs \(F, T\) but 3 servo-constraint outputs \(x_cart, x_bob, z_bob\).*at least "
        r"as many inputs",
    ),
    (
        "coordinate without mass",
        lambda d: (d["model"]["coordinates"].append("y"), d["reference_pose"].update(y=0.0)),
        r"Model 'bob_on_a_drive': coordinate 'y' carries no mass",
    ),
    (
        "reference pose off the constraints",
        _set("reference_pose.z", -0.9),
        r"reference_pose violates geometric constraint 'rod\.length'",
    ),
    (
        "reference pose missing a coordinate",
        _set("reference_pose.z", None),
        r"reference_pose: no value for coordinate\(s\) \['z'\]",
    ),
    (
        "negative gravity",
        _set("gravity", {"g": -9.81}),
        r"gravity: Gravity: g=-9\.81 is invalid; expected >= 0 \(it acts along -axis\)$",
    ),
    (
        "unknown gravity axis",
        _set("gravity", {"axis": "y"}),
        r"gravity\.axis: 'y' is not an axis; expected one of \['x', 'z'\]",
    ),
    (
        "distance constraint repeating a body's length",
        _set("constraints.rod2", {"type": "distance", "first": "Q", "second": "C", "length": 1}),
        r"constraint 'rod2' repeats 'rod\.length' between 'Q' and 'C'",
    ),
]


@pytest.mark.parametrize(
    ("mutate", "expected"), [m[1:] for m in MALFORMED], ids=[m[0] for m in MALFORMED]
)
def test_malformed_files_name_element_and_key(tmp_path, mutate, expected):
    import tomllib

    d = base()
    mutate(d)
    # round trip through a real file, as a user would write it
    path = tmp_path / "bad.toml"
    path.write_text(_to_toml(d))
    assert tomllib.loads(path.read_text()) == d
    with pytest.raises(ModelError) as exc:
        read_model_file(path)
    msg = str(exc.value)
    assert msg.startswith(str(path) + ": "), msg
    assert re.search(expected, msg), msg
    assert "\n" not in msg


def test_enough_malformed_cases():
    assert len(MALFORMED) >= 15


def test_file_level_errors(tmp_path):
    with pytest.raises(ModelError, match=r"does not exist"):
        read_model_file(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[model]\nname = 'a'\nname = 'b'\n")
    with pytest.raises(ModelError, match=r"bad\.toml' is not valid TOML: .*line 3"):
        read_model_file(bad)
    with pytest.raises(ModelError, match=r"parameter override 'mass' is not declared"):
        model_file_from_dict(base(), {"mass": 1.0})
    with pytest.raises(ModelError, match=r"parameter override m='heavy' is invalid"):
        model_file_from_dict(base(), {"m": "heavy"})


def _to_toml(d: dict, prefix: str = "") -> str:
    """A minimal TOML writer for the test tables (every dict becomes a [table])."""

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v + '"'
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in d.items() if k not in scalars}
    out = []
    if prefix:
        out.append(f"[{prefix}]")
    out += [f'"{k}" = {val(v)}' for k, v in scalars.items()]
    for k, v in tables.items():
        out.append(_to_toml(v, f'{prefix}."{k}"' if prefix else f'"{k}"'))
    return "\n".join(out) + "\n"


# -- the built-in files --------------------------------------------------------------------


def test_builtin_registry():
    # every model file of the library folder, in name order (found by globbing)
    folder = Path(servoctc.model.library.__file__).parent
    assert builtin_models() == tuple(sorted(p.stem for p in folder.glob("*.toml")))
    assert {"acroboter_planar", "acroboter_spatial", "crane", "two_mass_nmp"} < set(
        builtin_models()
    )
    for name in builtin_models():
        path = builtin_model_path(name)
        assert path.is_file() and path.suffix == ".toml"
        mf = read_builtin(name)
        assert mf.model.name == name and mf.reference_pose is not None
    with pytest.raises(ConfigError, match=r"unknown built-in model 'crain'; expected one of"):
        builtin_model_path("crain")
    assert load_builtin("crane", {"m_load": 8.0}).M.diagonal().tolist() == [10.0, 8.0, 8.0]


@pytest.mark.parametrize(
    "params",
    [AcroboterParameters(), AcroboterParameters(m_su=12.0, I_su=0.55, L34=0.5, g=9.8)],
    ids=["paper", "changed"],
)
def test_acroboter_file_equals_python_constructor(params, rng):
    """The shipped file and build_model() give the same matrices at random states."""
    py = build_model(params)
    overrides = {k: getattr(params, k) for k in ("m_cu", "m_cc", "m_su", "L34", "I_su", "g")}
    fm = load_builtin("acroboter_planar", overrides)
    assert fm.coordinates == py.coordinates and fm.input_names == py.input_names
    assert fm.output_names == py.output_names and fm.constraint_names == py.constraint_names
    np.testing.assert_allclose(fm.M, py.M, rtol=0, atol=1e-14)
    np.testing.assert_allclose(fm.Q_g, py.Q_g, rtol=0, atol=1e-14)
    for _ in range(5):
        q = rng.normal(size=7)
        qdot = rng.normal(size=7)
        for f in ("phi", "Phi_q", "H", "g", "g_q"):
            a, b = getattr(fm, f)(q), getattr(py, f)(q)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-14 * max(1.0, np.abs(b).max()))
        np.testing.assert_allclose(fm.gamma(q, qdot), py.gamma(q, qdot), rtol=0, atol=1e-13)
        pa, pb = fm.positions(q), py.positions(q)
        for k in pb:
            np.testing.assert_allclose(pa[k], pb[k], rtol=0, atol=1e-14)


def test_angle_output_is_the_line_angle():
    d = base()
    d["outputs"]["x_bob"] = {"type": "angle", "first": "C", "second": "P"}
    md = model_from_dict(d)
    assert md.g([0.1, 0.1 + np.cos(-1.0), np.sin(-1.0)])[1] == pytest.approx(-1.0)
    assert md.describe()["outputs"][1]["unit"] == "rad"


# -- the structural check ---------------------------------------------------------------------


def test_structural_check_crane_is_singular_with_a_zero_column():
    mf = read_builtin("crane")
    chk = mf.model.structural_check(mf.reference_pose)
    # cart force F does not reach the load's acceleration: first column of g_q M^-1 H is 0
    np.testing.assert_array_equal(chk.matrix[:, 0], [0.0, 0.0])
    # the tension pulls the hanging load straight up: 1/m_load
    np.testing.assert_allclose(chk.matrix[:, 1], [0.0, 1 / 5.0], atol=1e-15)
    assert (chk.rank, chk.regular, chk.condition) == (1, False, np.inf)
    assert (chk.n, chk.m, chk.l, chk.dof, chk.underactuation) == (3, 0, 2, 3, 1)
    assert "higher index than 3" in chk.message


def test_structural_check_cart_pole_closed_form():
    """cart m_c = 2, bob m_b = 0.5, rod L = 0.5 hanging: phi = |C - B|^2 - L^2, so at the
    pose Phi_q = [0, 0, 2 L] on (xc, xb, zb) and A = [[1/m_c, 0], [0, -(2L)^2/m_b]]."""
    mf = read_builtin("cart_pole")
    chk = mf.model.structural_check(mf.reference_pose)
    np.testing.assert_allclose(chk.matrix, [[1 / 2.0, 0.0], [0.0, -(1.0**2) / 0.5]], atol=1e-15)
    assert chk.regular and chk.condition == pytest.approx(4.0)
    assert (chk.dof, chk.l, chk.underactuation) == (2, 1, 1)


def test_structural_check_acroboter_and_arm_are_regular():
    mf = read_builtin("acroboter_planar")
    chk = mf.model.structural_check(mf.reference_pose)
    assert chk.regular and chk.matrix.shape == (6, 6)
    assert (chk.dof, chk.l, chk.underactuation) == (6, 5, 1)
    assert chk.condition == pytest.approx(np.linalg.cond(chk.matrix))
    arm = read_builtin("two_link_arm")
    c2 = arm.model.structural_check(arm.reference_pose)
    assert c2.regular and (c2.dof, c2.underactuation) == (2, 0)
    # dependent outputs are reported as such
    d = base()
    d["outputs"]["x_bob"] = {"type": "linear", "terms": {"xc": 2.0}}
    md = model_from_dict(d)
    bad = md.structural_check([0.0, 0.0, -1.0])
    assert not bad.regular and bad.output_rank == 2 and "dependent" in bad.message


@pytest.mark.parametrize("library", [servoctc.model.library, servoctc.scenario.library])
def test_library_doctests(library):
    import doctest

    failed, attempted = doctest.testmod(library)
    assert attempted >= 2 and failed == 0


def test_a_toml_file_added_to_a_library_folder_is_a_builtin(tmp_path, monkeypatch):
    from servoctc._core.packaged import toml_names, toml_path

    pkg = tmp_path / "servoctc_test_library_glob"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for name in ("zeta.toml", "alpha.toml", "alpha_gains.toml", "notes.txt"):
        (pkg / name).write_text("")
    (pkg / "folder.toml").mkdir()  # not a file
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        assert toml_names(pkg.name) == ("alpha", "alpha_gains", "zeta")
        assert toml_names(pkg.name, "_gains") == ("alpha", "zeta")
        assert toml_path(pkg.name, "zeta", "thing") == pkg / "zeta.toml"
        with pytest.raises(ConfigError, match=r"unknown thing 'alpha_gains'; expected one of"):
            toml_path(pkg.name, "alpha_gains", "thing", "_gains")
    finally:
        sys.modules.pop(pkg.name, None)
        toml_names.cache_clear()


def test_the_scenario_library_is_its_folder_but_the_gains_files():
    folder = Path(servoctc.scenario.library.__file__).parent
    stems = sorted(p.stem for p in folder.glob("*.toml"))
    assert servoctc.scenario.library.builtin_scenarios() == tuple(
        s for s in stems if not s.endswith("_gains")
    )
    assert "spatial_gains" in stems and {"paper", "crane", "spatial_6fans"} < set(stems)
    # the repository's scenarios/<name>.toml are links to these files, not copies
    repo = Path(__file__).resolve().parents[1] / "scenarios"
    for stem in stems:
        link = repo / f"{stem}.toml"
        assert link.is_symlink() and link.resolve() == (folder / f"{stem}.toml").resolve(), stem


def test_paper_scenario_on_the_file_model_gives_the_same_run():
    """The paper scenario run on the file's model reproduces the Python model's run."""
    from servoctc.cases.acroboter_planar import paper_scenario

    sc = paper_scenario(t_final=1.0)
    a = sc.run()
    b = sc.replace(model=load_builtin("acroboter_planar")).run()
    assert a.success and b.success
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-12)
