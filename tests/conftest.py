"""Shared fixtures, and one Prefect server for the whole session."""

import os
import pathlib
import tempfile

# Prefect reads its settings at import: before any test module imports it.
os.environ.setdefault("PREFECT_HOME", tempfile.mkdtemp(prefix="corrugation-prefect-"))
os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")

import pytest  # noqa: E402

from corrugation.model.parameters import TrackParameters  # noqa: E402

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


@pytest.fixture(scope="session")
def prefect_server():
    """One temporary Prefect server for the session: the flow tests run against it."""
    from prefect.testing.utilities import prefect_test_harness
    with prefect_test_harness(server_startup_timeout=120):
        yield


@pytest.fixture(scope="session")
def prefect_api(prefect_server):
    """The session server's API URL, for child processes (``PREFECT_API_URL``): a
    child given it starts no temporary server of its own, which takes 10-20 s on
    the loaded 2-core machine. Tests of the temporary server itself (its start,
    its stop with the command) leave it out."""
    from prefect.settings import PREFECT_API_URL
    return PREFECT_API_URL.value()
