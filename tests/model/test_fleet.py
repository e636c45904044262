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
    got, s = fleet.passages_per_hour(vehicles, cap, max_scale=10.0)
    assert got.tolist() == counts and s == pytest.approx(scale)


@pytest.mark.parametrize("vehicles, cap, simulated", [
    ([3000] * 13, 1500, 19500), ([1000], 400, 500), ([900], 1500, 900)])
def test_passage_scale_never_exceeds_its_limit(vehicles, cap, simulated):
    """A busy day simulates more passages rather than scale each beyond 2."""
    got, s = fleet.passages_per_hour(vehicles, cap)
    assert got.sum() == simulated and s <= fleet.MAX_PASSAGE_SCALE


def test_day_passages_draw_the_mix_reproducibly():
    """Shares, means and seeds: the draw follows the fleet and repeats exactly."""
    a, scale = fleet.day_passages(FLEET, [500, 500], SNOW, ROAD, seed=4, max_passages=1000)
    b, _ = fleet.day_passages(FLEET, [500, 500], SNOW, ROAD, seed=4, max_passages=1000)
    assert np.array_equal(a, b) and scale == 1.0 and len(a) == 1000
    cars = a["vehicle_class"] == 0
    assert 0.8 < cars.mean() < 0.9
    assert a["suspension_hz"][cars].mean() == pytest.approx(1.2, abs=0.03)
    assert a["speed_m_s"][cars].mean() * 3.6 == pytest.approx(20.0, abs=1.0)
    assert not a["continues"].any()


def test_speed_limit_and_frequency_factor_apply():
    """No vehicle beats the limit; a softer spring keeps its damper and lowers the hop."""
    base, _ = fleet.day_passages(FLEET, [200], SNOW, ROAD, seed=1)
    slow, _ = fleet.day_passages(FLEET, [200], SNOW, ROAD, seed=1, speed_limit_kmh=12.0)
    soft, _ = fleet.day_passages(FLEET, [200], SNOW, ROAD, seed=1, frequency_factor=0.8)
    assert slow["speed_m_s"].max() * 3.6 == pytest.approx(12.0)
    assert np.allclose(soft["suspension_hz"], 0.8 * base["suspension_hz"])
    assert np.array_equal(soft["damping_n_s_per_m"], base["damping_n_s_per_m"])
    assert (soft["frequency_hz"] < base["frequency_hz"]).all()


@pytest.mark.parametrize("name", ["car", "van", "bus"])
def test_default_classes_hop_at_the_wheel_hop_frequency(name):
    """Each default class's wheel hops at 10-12 Hz (Gillespie 1992, ch. 5)."""
    c = fleet.fleet_from_config({name: fleet.DEFAULT_FLEET[name]})[0]
    _, _, _, hop = road.wheel_oscillator(c.mass_kg, c.frequency_mean_hz, c.damping_ratio,
                                         c.unsprung_mass_kg, c.tyre_stiffness_n_per_m)
    assert 10.0 <= float(hop) <= 12.0


def test_a_class_without_wheel_data_scales_from_its_sprung_mass():
    """Unsprung mass and tyre default to the reference car's per kilogram of body."""
    spec = {k: v for k, v in fleet.DEFAULT_FLEET["van"].items()
            if k not in ("unsprung_mass_kg", "tyre_stiffness_n_per_m")}
    van = fleet.fleet_from_config({"van": spec})[0]
    assert van.unsprung_mass_kg == pytest.approx(450.0 * 40.0 / 300.0)
    assert van.tyre_stiffness_n_per_m == pytest.approx(450.0 * 180_000.0 / 300.0)


@pytest.mark.parametrize("table, match", [
    ({}, "at least one class"),
    ({"car": {"share": 1.0}}, "frequency_hz"),
    ({"car": dict(fleet.DEFAULT_FLEET["car"], mass_kg=-1.0)}, "mass_kg"),
    ({"car": dict(fleet.DEFAULT_FLEET["car"], unsprung_mass_kg=0.0)}, "unsprung_mass_kg"),
    ({"car": dict(fleet.DEFAULT_FLEET["car"], tyre_stiffness_n_per_m=-5.0)},
     "tyre_stiffness_n_per_m"),
])
def test_bad_fleet_tables_are_refused(table, match):
    """A malformed fleet is a one-line ValueError naming the problem."""
    with pytest.raises(ValueError, match=match):
        fleet.fleet_from_config(table)
