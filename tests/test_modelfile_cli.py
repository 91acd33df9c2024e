"""``servoctc model show``: text and JSON output, user errors in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from servoctc.model.library import builtin_model_path, read_builtin
from tests.helpers import servoctc


def test_show_builtin_crane_text():
    p = servoctc("model", "show", "crane")
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert "coordinates (m): xc, xL, zL" in out
    assert "DoF = 3, 2 inputs, 2 servo-constraints, degree of underactuation 1" in out
    assert "singular (rank 1 of 2)" in out and "higher index than 3" in out
    assert " -0 " not in out


def test_show_with_a_parameter_override():
    p = servoctc("model", "show", "crane", "--set", "m_load=8", "--json")
    assert p.returncode == 0, p.stderr
    js = json.loads(p.stdout)
    assert js["parameters"]["m_load"] == 8.0 and js["M"][1][1] == 8.0
    assert js["structural_check"]["matrix"][1][1] == 1 / 8.0
    bad = servoctc("model", "show", "crane", "--set", "m_lod=8")
    assert bad.returncode == 2 and "parameter override 'm_lod' is not declared" in bad.stderr
    bad = servoctc("model", "show", "crane", "--set", "m_load")
    assert bad.returncode == 2 and "expected NAME=NUMBER" in bad.stderr


def test_show_file_json_matches_the_api():
    path = builtin_model_path("acroboter_planar")
    p = servoctc("model", "show", str(path), "--json")
    assert p.returncode == 0, p.stderr
    js = json.loads(p.stdout)
    mf = read_builtin("acroboter_planar")
    chk = mf.model.structural_check(mf.reference_pose)
    np.testing.assert_allclose(js["M"], mf.model.M, atol=0)
    np.testing.assert_allclose(js["H"], mf.model.H(mf.reference_pose), atol=0)
    sc = js["structural_check"]
    assert sc["regular"] is True and sc["rank"] == 6
    assert sc["condition"] == pytest.approx(chk.condition)
    assert (sc["dof"], sc["inputs"], sc["underactuation"]) == (6, 5, 1)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["model", "show", "crain"], "neither a model file nor a built-in model"),
        (["model", "show"], "Missing argument 'MODEL'"),
    ],
)
def test_show_user_errors(args, message):
    p = servoctc(*args)
    assert p.returncode == 2
    assert message in p.stderr and "Traceback" not in p.stderr
    assert p.stderr.count("\n") == 1


def test_show_invalid_file_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[model]\nname = "x"\ncoordinates = ["x"]\n[points]\nP = ["x", "y"]\n')
    p = servoctc("model", "show", str(bad))
    assert p.returncode == 2
    assert "points.P[1]: 'y' is neither a coordinate" in p.stderr
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr
