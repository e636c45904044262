"""Tests of corrugation.model.suspension: Fig. 14 for a road vehicle."""

import math

import pytest

from corrugation.model import powerlaw, suspension


def test_vehicle_study_counts_more_waves_at_higher_frequency():
    """n grows with f as in Fig. 14: in the wheel's frequency with the lab's exponent."""
    study = suspension.vehicle_study((1.0, 5.0), points=3, passages=250, seeds=1)
    waves = [p["wave_number"] for p in study["points"]]
    hops = [p["wheel_hop_hz"] for p in study["points"]]
    assert waves == sorted(waves) and waves[0] < waves[-1]
    assert hops == sorted(hops) and 10.0 < hops[0] < 12.0
    # The tyre dominates the wheel's spring, so n grows more slowly with the
    # suspension frequency than the lab's with its spring (beta 0.85)...
    assert 0.05 < study["fit"]["beta"] < 0.5
    # ...but as the lab's with the oscillator's own natural frequency.
    assert 0.5 < powerlaw.fit_power_law(hops, waves)["beta"] < 1.2
    low, high = study["recommended_frequency_hz"]
    assert 1.0 <= low <= high <= 5.0


def test_recommended_band_is_around_the_least_load_variation():
    """The band grows from the least wheel-load variation while within the tolerance;
    the sine's vertical acceleration chooses nothing."""
    points = [{"frequency_hz": f, "predicted_height_m": 0.01, "wave_number": 1,
               "vertical_acceleration_m_s2": a, "load_variation": lv,
               "off_ground_fraction": 0.0}
              for f, a, lv in ((1.0, 1.0, 0.5), (2.0, 9.0, 0.1), (3.0, 9.0, 0.12),
                               (4.0, 1.0, 0.9))]
    assert suspension.recommended_band(points, tolerance=0.1) == [2.0, 3.0]


def test_vehicle_study_points_carry_the_ride_metrics():
    """Each point has the ride over the roads it left, within their ranges."""
    study = suspension.vehicle_study((1.0, 3.0), points=2, passages=100, seeds=1)
    for p in study["points"]:
        assert 0.0 <= p["off_ground_fraction"] <= 1.0
        assert p["load_variation"] >= 0.0


@pytest.mark.parametrize("height, wavelength, speed, expected", [
    (0.02, 2.0, 5.0, 0.01 * (2 * math.pi * 2.5) ** 2), (0.02, math.inf, 5.0, 0.0)])
def test_vertical_acceleration(height, wavelength, speed, expected):
    """a = (H/2)(2 pi v / lambda)^2; zero on a flat road."""
    assert suspension.vertical_acceleration_m_s2(height, wavelength, speed) == \
        pytest.approx(expected)


@pytest.mark.parametrize("kwargs", [{"frequency_range_hz": (3.0, 1.0)}, {"points": 1},
                                    {"speed_kmh": 0.0}])
def test_invalid_study(kwargs):
    """Bad ranges, too few points and no speed are refused."""
    with pytest.raises(ValueError):
        suspension.vehicle_study(**kwargs)
