import os

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402


@pytest.fixture
def out(tmp_path):
    d = tmp_path / "results"
    return d
