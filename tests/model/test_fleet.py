"""Tests of corrugation.model.fleet: fleet mixes and a day's passages."""

import numpy as np
import pytest

from corrugation.model import fleet, road

FLEET = fleet.fleet_from_config(fleet.DEFAULT_FLEET)
SNOW, ROAD = road.SnowParameters(), road.RoadParameters()


@pytest.mark.parametrize("vehicles, cap, counts, scale", [
    ([100, 200], 600, [100, 200], 1.0),
    ([100, 200, 300], 300, [50, 100, 150], 2.0),
    ([1, 1, 1], 2, [1, 1, 0], 1.5),
    ([0, 0], 10, [0, 0], 1.0),
])
def test_passages_per_hour_keeps_the_order_and_scales(vehicles, cap, counts, scale):
    """Counts are shared out by hour; the scale is real over simulated passages."""
    got, s = fleet.passages_per_hour(vehicles, cap)
    assert got.tolist() == counts and s == pytest.approx(scale)


def test_day_passages_draw_the_mix_reproducibly():
    """Shares, means and seeds: the draw follows the fleet and repeats exactly."""
    a, scale = fleet.day_passages(FLEET, [500, 500], SNOW, ROAD, seed=4, max_passages=1000)
    b, _ = fleet.day_passages(FLEET, [500, 500], SNOW, ROAD, seed=4, max_passages=1000)
    assert np.array_equal(a, b) and scale == 1.0 and len(a) == 1000
    cars = a["vehicle_class"] == 0
    assert 0.8 < cars.mean() < 0.9
    assert a["frequency_hz"][cars].mean() == pytest.approx(1.2, abs=0.03)
    assert a["speed_m_s"][cars].mean() * 3.6 == pytest.approx(20.0, abs=1.0)
    assert not a["continues"].any()


def test_speed_limit_and_frequency_factor_apply():
    """No vehicle beats the limit; every frequency is scaled."""
    base, _ = fleet.day_passages(FLEET, [200], SNOW, ROAD, seed=1)
    slow, _ = fleet.day_passages(FLEET, [200], SNOW, ROAD, seed=1, speed_limit_kmh=12.0)
    soft, _ = fleet.day_passages(FLEET, [200], SNOW, ROAD, seed=1, frequency_factor=0.8)
    assert slow["speed_m_s"].max() * 3.6 == pytest.approx(12.0)
    assert np.allclose(soft["frequency_hz"], 0.8 * base["frequency_hz"])


@pytest.mark.parametrize("table, match", [
    ({}, "at least one class"),
    ({"car": {"share": 1.0}}, "frequency_hz"),
    ({"car": dict(fleet.DEFAULT_FLEET["car"], mass_kg=-1.0)}, "mass_kg"),
])
def test_bad_fleet_tables_are_refused(table, match):
    """A malformed fleet is a one-line ValueError naming the problem."""
    with pytest.raises(ValueError, match=match):
        fleet.fleet_from_config(table)
