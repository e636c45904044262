"""Fixtures of the fault-injection suite; the helpers are in faultkit.py."""

import pytest
from hypothesis import HealthCheck, settings

from corrugation.pipeline import sites

# Generated inputs (test_properties_readers.py): 200 examples per property test in
# every run, CI's included; the *_deep tests (marked slow and long) set 300
# themselves. No deadline: the shared 2-core machine's load, not the code, sets an
# example's time.
settings.register_profile("ci", max_examples=200, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci")


@pytest.fixture
def env(tmp_path):
    """(data home, database path, known sites) in a fresh temporary folder."""
    home = tmp_path / "home"
    home.mkdir()
    return home, home / "history.duckdb", sites.list_sites(home)
