"""Tests of corrugation.model.road: the road mode and its lab special case."""

import math

import numpy as np
import pytest

from corrugation.model import kernels, road, surface, track
from corrugation.model.parameters import TrackParameters

#: The lab's snow: Table 2's coefficients, unscaled.
LAB_SNOW = road.SnowParameters(force_coefficient_n_per_m=200.0,
                               deformation_coefficient_n_per_m=800.0)


def lab_as_road(params, kernel="fast"):
    """The lab run of ``params`` made as repeated passages over a road."""
    passages = road.lab_passages(params)
    snow = road.SnowParameters(
        force_coefficient_n_per_m=params.force_coefficient_n_per_m,
        deformation_coefficient_n_per_m=params.deformation_coefficient_n_per_m,
        deformation_offset_m=params.deformation_offset_m)
    return road.simulate_road(passages, snow, initial_profile_m=track.initial_profile_m(params),
                              record=np.ones(len(passages), bool), kernel=kernel)


@pytest.mark.parametrize("params", [
    TrackParameters(duration_s=100.0),
    TrackParameters.from_frequency(5.03, duration_s=60.0),
    TrackParameters.from_frequency(1.4, rpm=9.0, duration_s=60.0, seed=3),
    TrackParameters(rpm=15.0, duration_s=40.0, deformation_offset_m=1e-6,
                    force_coefficient_n_per_m=250.0),
])
def test_lab_mode_is_the_special_case_bit_for_bit(params):
    """One vehicle going round a road of the track's circumference is the lab run."""
    lab = track.simulate(params)
    run = lab_as_road(params)
    assert np.array_equal(run.history_m, lab.history_m)
    assert np.array_equal(run.impacts_per_passage, lab.impacts_per_revolution)
    assert run.length_m == pytest.approx(params.circumference_m)
    assert run.wave_number == lab.summary["wave_number"]


def test_reference_and_fast_road_kernels_are_bitwise_equal():
    """A mixed-fleet day gives the same bits in both kernels."""
    snow, rp = road.SnowParameters(), road.RoadParameters(length_m=10.0)
    rng = np.random.default_rng(1)
    passages = road.passages(rng.uniform(250, 3000, 30), rng.uniform(1, 3, 30), 0.3,
                             rng.uniform(3, 8, 30), snow, rp)
    record = np.zeros(30, bool)
    record[[4, 29]] = True
    fast = road.simulate_road(passages, snow, rp, record=record)
    ref = road.simulate_road(passages, snow, rp, record=record, kernel="reference")
    assert np.array_equal(fast.history_m, ref.history_m)
    assert np.array_equal(fast.rms_per_passage_m, ref.rms_per_passage_m)
    assert np.array_equal(fast.impacts_per_passage, ref.impacts_per_passage)
    assert fast.history_m.shape == (2, rp.cells)


def test_lab_road_matches_reference_lab_kernel():
    """The road reference kernel agrees with the lab reference kernel too."""
    params = TrackParameters(duration_s=30.0)
    history, impacts = kernels.simulate_track_reference(track.initial_profile_m(params),
                                                        params)
    run = lab_as_road(params, kernel="reference")
    assert np.array_equal(run.history_m, history)
    assert np.array_equal(run.impacts_per_passage, impacts)


def test_snow_is_conserved_on_the_road():
    """Passages move snow, never create or remove it."""
    snow, rp = road.SnowParameters(), road.RoadParameters(length_m=20.0)
    passages = np.repeat(road.passages(300.0, 1.5, 0.3, 20 / 3.6, snow, rp), 200)
    run = road.simulate_road(passages, snow, rp)
    assert abs(run.final_profile_m.sum() - run.initial_profile_m.sum()) < 1e-12
    assert run.height_per_passage_m[-1] > 2 * run.height_per_passage_m[0]


def test_more_waves_at_higher_natural_frequency():
    """Fig. 14 on a road: a stiffer spring (same damper) leaves more, shorter ripples."""
    snow, rp = road.SnowParameters(), road.RoadParameters()
    waves = []
    for f in (1.0, 2.5, 5.0):
        passages = np.repeat(road.passages(300.0, f, 0.3, 20 / 3.6, snow, rp,
                                           damper_frequency_hz=1.2), 250)
        waves.append(road.simulate_road(passages, snow, rp).wave_number)
    assert waves[0] < waves[1] < waves[2]


@pytest.mark.parametrize("speed_kmh", [20.0, 40.0])
def test_road_ripples_are_washboard_spaced(speed_kmh):
    """The default car leaves ripples about v / f_hop apart, within 0.2-1.5 m."""
    snow, rp = road.SnowParameters(), road.RoadParameters()
    one = road.passages(300.0, 1.2, 0.3, speed_kmh / 3.6, snow, rp)
    run = road.simulate_road(np.repeat(one, 300), snow, rp)
    ideal = speed_kmh / 3.6 / float(one["frequency_hz"][0])
    assert 0.2 < run.wavelength_m < 1.5
    assert 0.6 * ideal < run.wavelength_m < 1.2 * ideal
    assert run.height_per_passage_m[-1] > 3 * run.height_per_passage_m[0]


def test_fresh_vehicles_differ_from_one_vehicle_continuing():
    """A road's passages start each vehicle at rest: not the rotating track."""
    params = TrackParameters(duration_s=50.0)
    passages = road.lab_passages(params)
    fresh = passages.copy()
    fresh["continues"] = False
    z0 = track.initial_profile_m(params)
    a = road.simulate_road(passages, LAB_SNOW, initial_profile_m=z0)
    b = road.simulate_road(fresh, LAB_SNOW, initial_profile_m=z0)
    assert not np.array_equal(a.final_profile_m, b.final_profile_m)


def test_default_snow_is_table_2_by_stiffness_similarity():
    """Â_S/k keeps the lab's ratio at the middle of Fig. 14's springs; A_S/Â_S = 4."""
    snow = road.SnowParameters()
    k_car = 300.0 * (2 * math.pi * 1.2) ** 2 + 180_000.0
    assert snow.force_coefficient_n_per_m / k_car == pytest.approx(
        200.0 / math.sqrt(25.0 * 125.0))
    assert snow.deformation_coefficient_n_per_m / snow.force_coefficient_n_per_m == 4.0


@pytest.mark.parametrize("speed_kmh, critical_kmh, expected_rpm", [
    (8.0, 8.0, 7.4), (16.0, 8.0, 14.8), (10.0, 5.0, 14.8)])
def test_equal_froude_lab_speed(speed_kmh, critical_kmh, expected_rpm):
    """Equal Froude numbers: equal ratios to the critical speed (7.4 rpm in the lab)."""
    rpm = road.lab_equivalent_rpm(speed_kmh / 3.6, critical_kmh)
    assert rpm == pytest.approx(expected_rpm)


def test_height_limit_follows_eq_5_and_stops_at_the_rigs_top_speed():
    """Below the critical speed no ripple; above, eq. 5 capped at 20 rpm."""
    snow = road.SnowParameters()
    assert road.snow_height_limit_m(7.9 / 3.6, snow) == 0.0
    assert road.snow_height_limit_m(16.0 / 3.6, snow) == pytest.approx(
        surface.height_limit_m(14.8) * 0.3 / 0.25)
    top = surface.height_limit_m(20.0) * 0.3 / 0.25
    assert road.snow_height_limit_m(10.0, snow) == pytest.approx(top)
    assert road.snow_height_limit_m(20.0, snow) == pytest.approx(top)
    assert road.snow_height_limit_m(10.0, snow.replace(height_limit_factor=0.5)) == \
        pytest.approx(top / 2)


def test_passage_scale_speeds_growth():
    """A simulated passage standing for two presses the snow twice as hard."""
    snow, rp = road.SnowParameters(), road.RoadParameters(length_m=20.0)
    passages = np.repeat(road.passages(300.0, 1.5, 0.3, 20 / 3.6, snow, rp), 100)
    one = road.simulate_road(passages, snow, rp)
    two = road.simulate_road(passages, snow, rp, passage_scale=2.0)
    assert two.height_per_passage_m[-1] > one.height_per_passage_m[-1]
    hazard = float(two.height_per_passage_m[50])
    assert two.passages_to_height(hazard) % 2 == 0  # counted in real passages
    assert one.passages_to_height(1.0) is None


@pytest.mark.parametrize("change, match", [
    ({"continues": True}, "first passage"),
    ({"dt_s": 1.0}, "unstable"),
])
def test_invalid_passages_are_refused(change, match):
    """A first passage that continues, or an unstable step, is a ValueError."""
    snow, rp = road.SnowParameters(), road.RoadParameters(length_m=5.0)
    passages = road.passages(300.0, 1.5, 0.3, 5.0, snow, rp)
    for key, value in change.items():
        passages[key] = value
    with pytest.raises(ValueError, match=match):
        road.simulate_road(passages, snow, rp)


@pytest.mark.parametrize("kwargs", [
    {"length_m": -1.0}, {"cell_length_m": 0.0}, {"length_m": 0.05}, {"noise_m": -1.0}])
def test_invalid_road_parameters(kwargs):
    """Non-physical stretches are refused."""
    with pytest.raises(ValueError):
        road.RoadParameters(**kwargs)


def test_invalid_snow_parameters():
    """Non-positive coefficients and non-finite values are refused."""
    with pytest.raises(ValueError, match="force_coefficient"):
        road.SnowParameters(force_coefficient_n_per_m=0.0)
    with pytest.raises(ValueError, match="finite"):
        road.SnowParameters(wheel_radius_m=math.nan)


def test_the_oscillator_is_the_wheel():
    """m = unsprung mass, k = k_s + k_t, c = 2 zeta sqrt(k_s M), f = sqrt(k/m)/2 pi."""
    p = road.passages(400.0, 1.25, 0.3, 5.0, road.SnowParameters(), road.RoadParameters(),
                      unsprung_mass_kg=50.0, tyre_stiffness_n_per_m=200_000.0)
    k_s = 400.0 * (2 * math.pi * 1.25) ** 2
    assert p["mass_kg"][0] == 50.0
    assert p["spring_n_per_m"][0] == pytest.approx(k_s + 200_000.0)
    assert p["damping_n_s_per_m"][0] == pytest.approx(2 * 0.3 * math.sqrt(k_s * 400.0))
    assert p["frequency_hz"][0] == pytest.approx(
        math.sqrt((k_s + 200_000.0) / 50.0) / (2 * math.pi))
    assert p["suspension_hz"][0] == 1.25
    assert p["dt_s"][0] == pytest.approx(0.008 / 5.0)


def test_a_kept_damper_follows_its_own_frequency():
    """A spring changed with its damper kept: c is the damper's, k the new spring's."""
    snow, rp = road.SnowParameters(), road.RoadParameters()
    kept = road.passages(300.0, 2.0, 0.3, 5.0, snow, rp, damper_frequency_hz=1.2)
    base = road.passages(300.0, 1.2, 0.3, 5.0, snow, rp)
    assert kept["damping_n_s_per_m"][0] == pytest.approx(base["damping_n_s_per_m"][0])
    assert kept["spring_n_per_m"][0] > base["spring_n_per_m"][0]


def test_campus_gate_afternoon_in_order_of_magnitude():
    """Fig. 5's afternoon: ripples visible after some hundred passages and growth
    stopping after several hundred more, not after tens or tens of thousands."""
    snow, stretch = road.SnowParameters(), road.RoadParameters()
    one = road.passages(road.REFERENCE_SPRUNG_MASS_KG, road.REFERENCE_SUSPENSION_HZ, 0.3,
                        20 / 3.6, snow, stretch)
    record = np.zeros(2000, bool)
    record[9::10] = True
    run = road.simulate_road(np.repeat(one, record.size), snow, stretch, record=record)
    heights = np.array([road.measured_crest_trough_m(h) for h in run.history_m])
    passed = np.flatnonzero(record) + 1
    visible = passed[np.argmax(heights >= 0.01)]
    stopped = passed[np.argmax(heights >= 0.95 * heights.max())]
    assert 50 <= visible <= 1000
    assert 300 <= stopped - visible <= 5000
