"""Tests of corrugation.model.wavenumber."""

import numpy as np
import pytest

from corrugation.model import wavenumber

CELLS = 500
PHASE = np.arange(CELLS) / CELLS * 2 * np.pi


def square(n, duty=0.5):
    """A saturated, square-ish wave of n crests per revolution."""
    return np.where((PHASE * n / (2 * np.pi)) % 1.0 < duty, 0.014, -0.014)


@pytest.mark.parametrize("n", [1, 8, 19, 36, 47])
def test_sine_counts(n):
    """A pure sine of n waves gives n by both counts."""
    z = 0.001 * np.sin(n * PHASE)
    assert wavenumber.spectral_wave_number(z) == n
    assert wavenumber.crossing_wave_number(z) == n


@pytest.mark.parametrize("n, duty", [(12, 0.5), (19, 0.3), (32, 0.7)])
def test_square_wave_counts(n, duty):
    """Saturated square-ish waves keep their fundamental as the spectral peak."""
    z = square(n, duty)
    assert wavenumber.spectral_wave_number(z) == n
    assert wavenumber.crossing_wave_number(z) == n


def test_defect_patch_moves_the_count_by_at_most_one():
    """A patch where ripples merge (a defect) changes the spectral peak by <= 1."""
    z = square(32)
    z[300:360] = 0.014 * np.sign(np.sin(PHASE[300:360] * 20))  # a disordered patch
    assert abs(wavenumber.spectral_wave_number(z) - 32) <= 1


def test_hysteresis_ignores_wiggles_on_crests():
    """Small ripples riding on saturated troughs are not counted as waves."""
    z = square(12)
    rng = np.random.default_rng(0)
    trough = z < 0
    z[trough] += rng.uniform(0, 0.006, trough.sum())  # up to 20 % of the range
    assert wavenumber.crossing_wave_number(z) == 12


def test_flat_profile_has_no_waves():
    """A flat profile has wave number 0 by both counts."""
    assert wavenumber.spectral_wave_number(np.zeros(CELLS)) == 0
    assert wavenumber.crossing_wave_number(np.zeros(CELLS)) == 0


def test_amplitude_spectrum_is_in_metres():
    """The spectrum gives the amplitude of each wave number, mean removed."""
    spectrum = wavenumber.amplitude_spectrum(0.003 + 0.002 * np.sin(8 * PHASE))
    assert spectrum[0] == 0
    assert spectrum[8] == pytest.approx(0.002)
