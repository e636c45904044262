"""Tests of corrugation.model.parameters."""

import math

import pytest

from corrugation.model.parameters import TrackParameters


def test_table2_defaults():
    """Defaults are Table 2's: 12 rpm = 0.314 m/s, 2.52 Hz, 144 revolutions in 720 s."""
    p = TrackParameters()
    assert p.track_speed_m_s == pytest.approx(0.314, abs=0.001)
    assert p.natural_frequency_hz == pytest.approx(2.52, abs=0.005)
    assert p.revolutions == 144
    assert p.cells_per_revolution == 500
    assert p.height_limit_m == pytest.approx(0.01411, abs=1e-5)


def test_from_frequency_sets_the_spring():
    """from_frequency and replace(frequency_hz=...) set k through eq. 7."""
    p = TrackParameters.from_frequency(5.03)
    assert p.spring_n_per_m == pytest.approx(100.0, rel=0.01)
    assert p.replace(frequency_hz=3.56).spring_n_per_m == pytest.approx(50.0, rel=0.01)


@pytest.mark.parametrize("field, value, message", [
    ("mass_kg", -0.1, "mass_kg"), ("dt_s", 0.0, "dt_s"), ("rpm", 0.0, "rpm"),
    ("rpm", math.nan, "finite"), ("duration_s", 1.0, "revolution"),
    ("damping_n_s_per_m", -1.0, "damping"), ("deposit", "up", "deposit"),
    ("dt_s", 0.1, "unstable"),
])
def test_invalid_parameters_are_refused(field, value, message):
    """Unphysical or unstable parameters raise ValueError naming the problem."""
    with pytest.raises(ValueError, match=message):
        TrackParameters(**{field: value})


@pytest.mark.parametrize("frequency", [0.0, -2.0, math.inf])
def test_invalid_frequency_is_refused(frequency):
    """A natural frequency must be finite and positive."""
    with pytest.raises(ValueError, match="frequency"):
        TrackParameters.from_frequency(frequency)
