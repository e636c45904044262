"""Tests of corrugation.model.surface."""

import numpy as np
import pytest

from corrugation.model import surface, wavenumber


@pytest.mark.parametrize("rpm, limit_mm", [
    (5.0, 0.0), (7.4, 0.0), (9.0, 6.89), (12.0, 14.11), (15.0, 19.86),
])
def test_height_limit_eq5(rpm, limit_mm):
    """h(v) = 0.005 (v - 7.4)^0.68 m, and zero at and below 7.4 rpm."""
    assert surface.height_limit_m(rpm) * 1e3 == pytest.approx(limit_mm, abs=0.01)


def test_initial_surface_has_n0_waves_and_zero_mean():
    """Eq. 6 on the track: n0 waves of amplitude B around a zero mean."""
    z = surface.initial_surface_m(500, 0.25, amplitude_m=0.001, wave_number=8)
    assert wavenumber.spectral_wave_number(z) == 8
    assert abs(z.mean()) < 1e-15
    assert np.abs(z).max() == pytest.approx(0.001, rel=1e-3)


def test_initial_surface_is_clipped_to_the_height_limit():
    """A limit below B clips the sine; a zero limit leaves the surface flat."""
    assert np.abs(surface.initial_surface_m(500, 0.25, height_limit=0.0005)).max() == \
        pytest.approx(0.0005)
    assert not surface.initial_surface_m(500, 0.25, height_limit=0.0).any()


def test_initial_noise_is_seeded():
    """The same seed gives the same noise; another seed gives other noise."""
    a = surface.initial_surface_m(100, 0.25, noise_m=1e-5, seed=1)
    b = surface.initial_surface_m(100, 0.25, noise_m=1e-5, seed=1)
    c = surface.initial_surface_m(100, 0.25, noise_m=1e-5, seed=2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_deformation_eq4():
    """d = F / A_S + b."""
    assert surface.deformation_m(0.4, 800.0) == pytest.approx(0.0005)
    assert surface.deformation_m(0.4, 800.0, offset_m=0.001) == pytest.approx(0.0015)


@pytest.mark.parametrize("deposit, gains", [
    ("ahead", {3: 0.002}), ("behind", {1: 0.002}), ("split", {1: 0.001, 3: 0.001}),
])
def test_press_moves_sand_where_told(deposit, gains):
    """The pressed-out sand goes to the neighbour(s) the deposit mode names."""
    z = [0.0] * 6
    assert surface.press(z, 2, 0.002, 0.01, deposit) == pytest.approx(0.002)
    expected = [0.0] * 6
    expected[2] = -0.002
    for cell, gain in gains.items():
        expected[cell] = gain
    assert z == pytest.approx(expected)


def test_press_spills_past_full_cells_and_wraps():
    """Sand beyond the limit goes on to the next cell, round the track end."""
    z = [0.0, 0.0, 0.0, 0.0, 0.005, 0.005]
    surface.press(z, 3, 0.004, 0.005)
    assert z == pytest.approx([0.004, 0.0, 0.0, -0.004, 0.005, 0.005])
    assert sum(z) == pytest.approx(0.01)


def test_press_never_digs_below_the_limit():
    """The pressed cell stops at -h, and only that much sand moves."""
    z = [0.0, -0.004, 0.0]
    assert surface.press(z, 1, 0.003, 0.005) == pytest.approx(0.001)
    assert z == pytest.approx([0.0, -0.005, 0.001])


def test_press_rejects_unknown_deposit_mode():
    """An unknown deposit mode is an error, not a silent default."""
    with pytest.raises(ValueError, match="deposit"):
        surface.press([0.0, 0.0, 0.0], 1, 0.001, 0.01, "sideways")
