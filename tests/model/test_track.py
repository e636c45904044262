"""Tests of corrugation.model.track: physics of whole runs."""

import numpy as np
import pytest

from corrugation.model.parameters import TrackParameters
from corrugation.model.track import simulate


@pytest.mark.parametrize("frequency, rpm", [(2.52, 12.0), (5.03, 12.0), (1.4, 9.0),
                                            (3.56, 15.0)])
def test_sand_volume_is_conserved_to_round_off(frequency, rpm):
    """Over a whole 720 s run, sand is moved but never created or destroyed."""
    result = simulate(TrackParameters.from_frequency(frequency, rpm=rpm))
    scale = result.parameters.height_limit_m * result.parameters.circumference_m
    assert abs(result.volume_drift_m2) < 1e-12 * scale


@pytest.mark.parametrize("frequency, rpm", [(2.52, 12.0), (3.56, 12.0), (5.03, 12.0),
                                            (2.0, 9.0), (4.0, 15.0)])
def test_halving_dt_gives_nearly_the_same_wave_number(frequency, rpm):
    """The wave number is a property of the model, not of the time step."""
    params = TrackParameters.from_frequency(frequency, rpm=rpm)
    coarse = simulate(params).summary["wave_number"]
    fine = simulate(params.replace(dt_s=params.dt_s / 2)).summary["wave_number"]
    assert abs(fine - coarse) <= max(1, 0.05 * coarse)


def test_flat_surface_never_corrugates():
    """Paper: corrugations never form on an absolutely flat sand surface."""
    result = simulate(TrackParameters(initial_amplitude_m=0.0, noise_m=0.0))
    assert not result.final_profile_m.any()
    assert not result.summary["has_ripples"]


@pytest.mark.parametrize("rpm", [3.0, 7.0, 7.4])
def test_no_ripples_at_or_below_critical_speed(rpm):
    """At and below 7.4 rpm eq. 5 allows no height, and the surface stays flat."""
    summary = simulate(TrackParameters(rpm=rpm)).summary
    assert not summary["has_ripples"] and summary["wave_number"] == 0


def test_ripples_grow_to_the_height_limit(short_run):
    """The final crests and troughs sit at +-h(v), so peak-to-peak is 2 h."""
    result = simulate(short_run)
    assert result.summary["peak_to_peak_m"] == pytest.approx(
        2 * short_run.height_limit_m, rel=1e-9)
    rms = result.summary["rms_per_revolution_m"]
    assert rms[-1] > 10 * rms[0]


def test_default_run_summary_is_consistent():
    """Table 2's default run: wavelength, counts and drift agree with each other."""
    summary = simulate().summary
    assert summary["wavelength_m"] == pytest.approx(
        TrackParameters().circumference_m / summary["wave_number"])
    assert summary["wave_number_crossings"] == summary["wave_number"]
    assert summary["ripples_per_impact"] == pytest.approx(1.0, abs=0.1)
    assert summary["drift_direction"] == "forward"
    assert summary["revolutions"] == 144
    assert 0 < summary["transient_s"] < 720


def test_reference_kernel_selectable():
    """simulate(kernel='reference') gives the fast kernel's result."""
    params = TrackParameters(duration_s=30.0)
    assert np.array_equal(simulate(params, kernel="reference").history_m,
                          simulate(params).history_m)
    with pytest.raises(ValueError, match="kernel"):
        simulate(params, kernel="gpu")


def _random_parameters(count=12, seed=20161):
    """Parameter sets drawn over the ranges a vehicle study would sweep."""
    rng = np.random.default_rng(seed)
    deposits = ("ahead", "behind", "split")
    return [TrackParameters.from_frequency(
        float(rng.uniform(0.8, 6.0)), rpm=float(rng.uniform(7.5, 20.0)),
        mass_kg=float(rng.uniform(0.05, 0.3)),
        damping_n_s_per_m=float(rng.uniform(0.0, 0.3)),
        deposit=deposits[int(rng.integers(3))], seed=int(rng.integers(1000)),
        duration_s=120.0) for _ in range(count)]


@pytest.mark.parametrize("params", _random_parameters(), ids=lambda p: (
    f"{p.natural_frequency_hz:.2f}Hz-{p.rpm:.1f}rpm-{p.deposit}"))
def test_invariants_hold_for_random_parameters(params):
    """For any parameters: |z| <= h everywhere, sand conserved, kernels equal."""
    result = simulate(params)
    limit = params.height_limit_m
    assert np.abs(result.history_m).max() <= limit * (1 + 1e-12)
    assert abs(result.volume_drift_m2) < 1e-12 * limit * params.circumference_m
    reference = simulate(params, kernel="reference")
    np.testing.assert_array_equal(result.history_m, reference.history_m)
