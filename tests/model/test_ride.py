"""Tests of corrugation.model.ride: a quarter car riding a rippled road."""

import numpy as np
import pytest

from corrugation.model import ride

CELL_M = 0.008


def sine_road(height_m, wavelength_m, length_m=20.0):
    """A periodic road of sinusoidal ripples of a crest to trough [m]."""
    x = np.arange(round(length_m / CELL_M)) * CELL_M
    return 0.5 * height_m * np.sin(2 * np.pi * x / wavelength_m)


def test_a_smooth_road_rides_smoothly():
    """On a flat road the tyre stays on the snow and its load stays static."""
    metrics = ride.ride_metrics(np.zeros(2500), CELL_M, 20 / 3.6)
    assert metrics["off_ground_fraction"] == 0.0
    assert metrics["load_variation"] < 1e-3


def test_the_ride_leaves_the_road_as_it_was():
    """The ride's road does not yield: the profile is the same after the laps."""
    profile = sine_road(0.02, 0.5)
    run = ride.rolling.roll(profile, ride.RIDE_SURFACE.max_density_kg_m3,
                            ride.quarter_car_passages(30 / 3.6, 2), ride.RIDE_SURFACE,
                            CELL_M)
    assert np.array_equal(run["height_m"][-1], profile)


@pytest.mark.parametrize("wavelength_m", [0.4, 0.8])
def test_load_variation_grows_with_ripple_height(wavelength_m):
    """Higher ripples of the same wavelength shake the wheel's load more."""
    loads = [ride.ride_metrics(sine_road(h, wavelength_m), CELL_M, 30 / 3.6)["load_variation"]
             for h in (0.005, 0.01, 0.03)]
    assert loads == sorted(loads) and loads[-1] > 2 * loads[0]


def test_high_ripples_at_speed_lift_the_tyre_off_the_snow():
    """30 mm ripples 0.8 m apart: on the snow at 10 km/h, off it part of the time at
    35 km/h, where they shake the wheel near its hop frequency (10.7 Hz)."""
    road = sine_road(0.03, 0.8)
    slow = ride.ride_metrics(road, CELL_M, 10 / 3.6)
    fast = ride.ride_metrics(road, CELL_M, 35 / 3.6)
    assert slow["off_ground_fraction"] == 0.0
    assert fast["off_ground_fraction"] > 0.01
    assert fast["load_variation"] > 2 * slow["load_variation"]


@pytest.mark.parametrize("height_m, wavelength_m, speed_kmh", [
    (0.01, 0.8, 20.0), (0.03, 0.8, 40.0), (0.03, 0.4, 40.0)])
def test_the_stated_road_stiffness_matters_little(height_m, wavelength_m, speed_kmh):
    """The metrics move by less than a quarter between 50 and 100 MN/m^3."""
    road = sine_road(height_m, wavelength_m)
    base = ride.ride_metrics(road, CELL_M, speed_kmh / 3.6)["load_variation"]
    stiff = ride.ride_metrics(road, CELL_M, speed_kmh / 3.6, surface=ride.RIDE_SURFACE.replace(
        winkler_modulus_pa_per_m=100e6))["load_variation"]
    assert stiff == pytest.approx(base, rel=0.25)


def test_a_softer_suspension_passes_less_load_variation_to_the_road():
    """Over the same ripples, body bounce at 1 Hz shakes the wheel load less than 3 Hz."""
    road = sine_road(0.02, 2.0)
    soft = ride.ride_metrics(road, CELL_M, 20 / 3.6, suspension_frequency_hz=1.0)
    hard = ride.ride_metrics(road, CELL_M, 20 / 3.6, suspension_frequency_hz=3.0)
    assert soft["load_variation"] < hard["load_variation"]


def test_refuses_a_speed_that_is_not_positive():
    """No speed, no ride."""
    with pytest.raises(ValueError, match="speed"):
        ride.ride_metrics(np.zeros(100), CELL_M, 0.0)


def test_mean_ride_metrics_average_the_runs_rides():
    """The mean over several roads is the mean of each road's ride."""
    import types
    roads = [sine_road(0.01, 0.8), sine_road(0.03, 0.8)]
    runs = [types.SimpleNamespace(final_profile_m=r, cell_length_m=CELL_M) for r in roads]
    each = [ride.ride_metrics(r, CELL_M, 35 / 3.6) for r in roads]
    mean = ride.mean_ride_metrics(runs, 35 / 3.6)
    for key in ("off_ground_fraction", "load_variation"):
        assert mean[key] == pytest.approx((each[0][key] + each[1][key]) / 2)
