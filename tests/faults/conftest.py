"""Fixtures of the fault-injection suite; the helpers are in faultkit.py."""

import pytest

from corrugation.pipeline import sites


@pytest.fixture
def env(tmp_path):
    """(data home, database path, known sites) in a fresh temporary folder."""
    home = tmp_path / "home"
    home.mkdir()
    return home, home / "history.duckdb", sites.list_sites(home)
