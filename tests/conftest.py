"""Shared fixtures."""

import pytest

from corrugation.model.parameters import TrackParameters


@pytest.fixture
def short_run():
    """Table 2 parameters cut to 20 revolutions (100 s)."""
    return TrackParameters(duration_s=100.0)
