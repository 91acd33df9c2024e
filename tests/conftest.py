"""Shared fixtures: the paper model and one run of the paper scenario per session."""

from __future__ import annotations

import os

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def paper_model():
    from servoctc.cases.acroboter_planar import build_model

    return build_model()


@pytest.fixture(scope="session")
def paper_result():
    from servoctc.cases.acroboter_planar import paper_scenario

    return paper_scenario().run()


@pytest.fixture(scope="session")
def paper_result_fd():
    from servoctc import Newton
    from servoctc.cases.acroboter_planar import paper_scenario

    return paper_scenario(solver=Newton(jacobian="finite-difference")).run()


@pytest.fixture
def rng():
    return np.random.default_rng(20100607)
