"""Tests of corrugation.model.speed: ripples against vehicle speed."""

import pytest

from corrugation.model import road, speed


def point(v, ripples, height=0.02, wavelength=0.5):
    """A speed point with only what the rules read."""
    return {"speed_kmh": v, "has_ripples": ripples, "predicted_height_m": height,
            "wavelength_m": wavelength if ripples else None}


@pytest.mark.parametrize("flags, expected", [
    ((False, False, True, True), 3.0), ((True, True, True), 1.0),
    ((False, True, False, True), 4.0), ((True, False), None), ((False, False), None)])
def test_onset_is_where_every_faster_speed_ripples(flags, expected):
    """The onset is the lowest speed of the rippled tail of the sweep."""
    points = [point(float(i + 1), f) for i, f in enumerate(flags)]
    assert speed.onset_speed_kmh(points) == expected


def test_checks_follow_the_targets():
    """Each target check reads the points as issue 14 states it."""
    good = [point(5.0, False), point(10.0, True, 0.01, 0.3), point(20.0, True, 0.03, 0.6)]
    assert all(speed.speed_checks(good, 10.0).values())
    bad = [point(5.0, True, 0.06, 0.6), point(10.0, True, 0.03, 0.3)]
    checks = speed.speed_checks(bad, 5.0)
    assert not any(checks.values())
    assert speed.speed_checks(good, 13.0)["onset_within_factor_of_literature"] is False


def test_a_sweep_through_the_critical_speed():
    """Below eq. 5's critical speed nothing ripples; well above it ripples grow, and
    the study says its onset is an input."""
    study = speed.speed_study((4.0, 20.0), points=2, passages=150, seeds=1)
    slow, fast = study["points"]
    assert not slow["has_ripples"] and slow["predicted_height_m"] == 0.0
    assert fast["has_ripples"] and fast["predicted_height_m"] > 0.005
    assert fast["wavelength_m"] > 0.2
    assert study["onset_speed_kmh"] == 20.0
    assert study["onset_speed_is_input"] and not study["validated"]
    assert study["critical_speed_kmh"] == road.SnowParameters().critical_speed_kmh


@pytest.mark.parametrize("kwargs, match", [
    ({"speed_range_kmh": (20.0, 5.0)}, "low < high"), ({"points": 1}, "2 speeds"),
    ({"speed_range_kmh": (1.0, 20.0)}, "above")])
def test_refuses_bad_sweeps(kwargs, match):
    """Reversed ranges, one point and speeds the cells cannot resolve are refused."""
    with pytest.raises(ValueError, match=match):
        speed.speed_study(**kwargs)
