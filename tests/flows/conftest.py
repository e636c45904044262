"""Fixtures of the flow tests: a small night (the session's Prefect server,
``prefect_server``, is in tests/conftest.py)."""

import pathlib
import shutil

import nightkit
import pytest

from nightkit import SITE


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
