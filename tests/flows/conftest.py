"""Fixtures of the flow tests: one Prefect test server for the session, a small night."""

import os
import pathlib
import shutil
import tempfile

# Prefect reads its settings at import: before any test module imports it.
os.environ.setdefault("PREFECT_HOME", tempfile.mkdtemp(prefix="corrugation-prefect-"))
os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")

import nightkit  # noqa: E402
import pytest  # noqa: E402

from nightkit import SITE  # noqa: E402


@pytest.fixture(scope="session")
def prefect_server():
    """One temporary Prefect server for every flow test."""
    from prefect.testing.utilities import prefect_test_harness
    with prefect_test_harness(server_startup_timeout=120):
        yield


@pytest.fixture(scope="session")
def night_drop(tmp_path_factory):
    """Drop folders of one night: weather, traffic, and 4 frames of each camera with
    ripples growing from 15:00; plus the cameras' calibrations."""
    root = tmp_path_factory.mktemp("drop") / SITE
    calibrations = nightkit.write_night_drop(root)
    return root, calibrations


@pytest.fixture
def night_home(tmp_path, night_drop):
    """A data home holding a copy of the night's drop folders and calibrated cameras."""
    from corrugation.pipeline import sites
    root, calibrations = night_drop
    home = tmp_path / "home"
    shutil.copytree(root, home / "drop" / SITE)
    for camera, calibration in calibrations.items():
        sites.write_calibration(home, SITE, camera, calibration)
    return home


def table_checksums(db_path):
    """Every base table's rows, sorted, as text: equal iff the content is equal."""
    import duckdb
    con = duckdb.connect(str(db_path), read_only=True)
    try:
        con.execute("SET TimeZone = 'UTC'")
        names = [row[0] for row in con.execute(
            "SELECT table_name FROM information_schema.tables WHERE table_type = "
            "'BASE TABLE' ORDER BY table_name").fetchall()]
        return {name: repr(con.execute(f"SELECT * FROM {name} ORDER BY ALL").fetchall())
                for name in names}
    finally:
        con.close()


@pytest.fixture
def checksums():
    """:func:`table_checksums`."""
    return table_checksums


def _files_under(folder):
    """Relative path -> bytes of every file under ``folder``."""
    folder = pathlib.Path(folder)
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def files_under():
    """Relative path -> bytes of every file under a folder."""
    return _files_under
