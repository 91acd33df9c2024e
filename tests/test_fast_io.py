"""The fast writers of result.csv and result.nc give the files pandas and xarray would,
and the command line's start-up does not load the numerics it does not need."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from servoctc.cases import cart_pole, crane
from servoctc.cases.acroboter_planar import paper_scenario
from servoctc.output.io import write_netcdf


@pytest.fixture(scope="module")
def runs():
    return {
        "paper": paper_scenario(t_final=1.0).run(),
        "crane": crane.scenario(t_final=0.5).run(),  # no geometric constraints: empty dims
        "cart_pole": cart_pole.scenario(t_final=0.5).run(),
    }


@pytest.mark.parametrize("name", ["paper", "crane", "cart_pole"])
def test_csv_is_the_bytes_pandas_writes(runs, name, tmp_path):
    res = runs[name]
    res.to_csv(tmp_path / "fast.csv")
    res.to_pandas().to_csv(tmp_path / "pandas.csv", index=False, float_format="%.17g")
    assert (tmp_path / "fast.csv").read_bytes() == (tmp_path / "pandas.csv").read_bytes()


def test_csv_of_rows_with_nan_and_inf(runs, tmp_path):
    import dataclasses

    res = runs["crane"]
    q = res.q.copy()
    q[3, 0], q[4, 1], q[5, 2] = np.nan, np.inf, -0.0
    odd = dataclasses.replace(res, q=q)
    odd.to_csv(tmp_path / "fast.csv")
    odd.to_pandas().to_csv(tmp_path / "pandas.csv", index=False, float_format="%.17g")
    assert (tmp_path / "fast.csv").read_bytes() == (tmp_path / "pandas.csv").read_bytes()
    assert ",inf," in (tmp_path / "fast.csv").read_text()


@pytest.mark.parametrize("name", ["paper", "crane", "cart_pole"])
def test_netcdf_is_the_dataset_xarray_writes(runs, name, tmp_path):
    import xarray as xr

    res = runs[name]
    write_netcdf(res, tmp_path / "fast.nc")
    res.to_xarray().to_netcdf(tmp_path / "xarray.nc", engine="h5netcdf")
    a = xr.load_dataset(tmp_path / "fast.nc", engine="h5netcdf")
    b = xr.load_dataset(tmp_path / "xarray.nc", engine="h5netcdf")
    a.attrs.pop("created"), b.attrs.pop("created")
    assert a.identical(b)
    assert list(a.variables) == list(b.variables) and list(a.sizes) == list(b.sizes)
    for v in a.variables:
        assert a[v].dtype == b[v].dtype, v
        assert a[v].encoding.get("_FillValue") is b[v].encoding.get("_FillValue") or (
            np.isnan(a[v].encoding["_FillValue"]) and np.isnan(b[v].encoding["_FillValue"])
        ), v


def _loaded_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", f"{code}\nimport sys; print(' '.join(sys.modules))"],
        capture_output=True,
        text=True,
        check=True,
    )
    return set(out.stdout.split())


def test_importing_servoctc_and_the_cli_loads_no_numerics():
    for code in ("import servoctc", "import servoctc.cli"):
        loaded = _loaded_after(code)
        heavy = {"casadi", "numpy", "scipy", "pandas", "xarray", "matplotlib", "pydantic"}
        assert not heavy & loaded, (code, heavy & loaded)


def test_the_facade_loads_each_name_on_first_use():
    import servoctc

    assert servoctc.Model.__module__ == "servoctc.model.model"
    assert servoctc.cases.__name__ == "servoctc.cases"
    assert set(servoctc.__all__) <= set(dir(servoctc))
    with pytest.raises(AttributeError, match="has no attribute 'Modle'"):
        servoctc.Modle  # noqa: B018
    loaded = _loaded_after("from servoctc import *")
    assert "casadi" in loaded  # star-import resolves every public name


def test_writing_a_run_does_not_import_xarray_or_pandas():
    code = (
        "from servoctc.cases.acroboter_planar import paper_scenario\n"
        "from servoctc.output.io import write_run\n"
        "import tempfile\n"
        "write_run(paper_scenario(t_final=0.1).run(), tempfile.mkdtemp(), figure=False)"
    )
    loaded = _loaded_after(code)
    assert not {"xarray", "pandas", "dask", "matplotlib"} & loaded


def test_the_lumped_cable_family_extends_the_paper_model():
    from servoctc.cases.acroboter_planar import paper_reference
    from servoctc.model.file import model_file_from_dict
    from servoctc.model.library.acroboter_planar import (
        build_lumped_cable_model,
        build_model,
        lumped_cable_definition,
    )

    assert build_lumped_cable_model(1).describe() == build_model().describe()
    md = build_lumped_cable_model(4, mass_per_length=0.1)
    assert (md.n, md.m, md.l) == (13, 4, 5)
    # the cable's mass: 0.1 kg/m over the rigid lower half (0.35 m) of the 0.7 m cable
    cable = [b for b in md.bodies if b.name.startswith("CM")]
    assert sum(b.mass for b in cable) == pytest.approx(0.1 * 0.35, rel=1e-12)
    pose = model_file_from_dict(lumped_cable_definition(4), None).reference_pose
    assert np.max(np.abs(md.phi(pose))) < 1e-12  # the chain hangs straight, lengths met
    np.testing.assert_allclose(md.g(pose), paper_reference()(0.0), atol=1e-12)


def test_large_generated_units_compile_at_o1_and_small_ones_at_o3():
    from servoctc.backends.compiled._toolchain import LARGE_UNIT_BYTES, compile_flags

    assert "-O3" in compile_flags("x" * 1000)
    big = compile_flags("x" * (LARGE_UNIT_BYTES + 1))
    assert "-O1" in big and "-O3" not in big and "-ffp-contract=off" in big
