"""Shared fixtures."""

import os
import pathlib

import pytest

from corrugation.model.parameters import TrackParameters

SHARED_DATA = pathlib.Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture
def short_run():
    """Table 2 parameters cut to 20 revolutions (100 s)."""
    return TrackParameters(duration_s=100.0)


@pytest.fixture(scope="session")
def shared_data():
    """The real records in ../shared/data; skip without them, unless CI requires them."""
    if not SHARED_DATA.is_dir():
        if os.environ.get("CORRUGATION_REQUIRE_SHARED_DATA") == "1":
            pytest.fail(f"CORRUGATION_REQUIRE_SHARED_DATA=1 but {SHARED_DATA} is missing")
        pytest.skip(f"real data not found at {SHARED_DATA}")
    return SHARED_DATA
