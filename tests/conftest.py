import os

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest


@pytest.fixture
def out(tmp_path):
    d = tmp_path / "results"
    return d
