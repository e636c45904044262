"""Tests of corrugation.pipeline.vision.road_surfaces."""

import numpy as np
import pytest

from corrugation.pipeline.vision import road_surfaces, scenes

PX_PER_M = 64.0
#: A 12 m x 6 m patch of road texture, x across (1xC) and y along (Rx1) [m].
X_M = (np.arange(384, dtype=np.float32)[None, :] - 191.5) / PX_PER_M
Y_M = (np.arange(768, dtype=np.float32)[:, None]) / PX_PER_M


def along_spectrum_peak_m(field):
    """Wavelength [m] of the strongest along-road wave of a field (mean over x)."""
    profile = field.mean(axis=1) - field.mean()
    power = np.abs(np.fft.rfft(profile)) ** 2
    freqs = np.fft.rfftfreq(profile.size, d=1 / PX_PER_M)
    k = 1 + int(np.argmax(power[1:]))
    return 1 / freqs[k]


@pytest.mark.parametrize("name", list(road_surfaces.MATERIALS))
def test_materials_have_their_albedo_and_relief(name):
    """A material's albedo averages its table value and its relief is centimetres."""
    material = road_surfaces.MATERIALS[name]
    height, albedo = road_surfaces.material_fields(
        material, np.random.default_rng(0), (256, 256), PX_PER_M, 0.5, scenes.fractal_noise)
    assert height.dtype == albedo.dtype == np.float32
    assert albedo.mean() == pytest.approx(material.albedo, rel=0.1)
    assert 0 < height.std() < 0.05
    assert albedo.min() > 0


@pytest.mark.parametrize("kind", road_surfaces.PAVED)
def test_paving_joints_repeat_at_the_unit_size(kind):
    """Paving joints are recessed and darker, and repeat along the road at a unit's depth."""
    height, shade = road_surfaces.paving_units(kind, np.random.default_rng(1), X_M, Y_M)
    low, high = road_surfaces.PAVING_UNITS_M[kind][1]
    assert height.min() < 0
    joints = height < 0.5 * height.min()
    assert shade[joints].mean() < shade[~joints].mean()
    assert low - 0.01 <= along_spectrum_peak_m(-np.minimum(height, 0)) <= high + 0.01


@pytest.mark.parametrize("cover", [0.05, 0.2, 0.4])
def test_puddles_cover_about_their_share(cover):
    """The puddle mask covers about the asked share of the texture."""
    mask = road_surfaces.puddle_mask(np.random.default_rng(2), (512, 512), PX_PER_M, cover,
                                     scenes.fractal_noise)
    assert np.mean(mask > 0.5) == pytest.approx(cover, abs=0.05)


def test_zebra_bars_repeat_across_the_road_only():
    """A zebra crossing's paint varies across the road and spans a few metres along it."""
    paint = road_surfaces.marking_coverage("zebra", np.random.default_rng(3), X_M, Y_M, 3.0,
                                           0.0)
    rows = np.flatnonzero(paint.max(axis=1) > 0.5)
    length = (rows[-1] - rows[0]) / PX_PER_M
    lo, hi = road_surfaces.ZEBRA_LENGTH_M
    assert lo - 0.05 <= length <= hi + 0.05
    # Inside the crossing each column is paint or not all along it.
    inside = paint[rows[0] + 4:rows[-1] - 4]
    assert np.all(inside.std(axis=0) < 0.05)
    assert 0.3 < inside.mean() < 0.6


def test_transverse_bars_repeat_along_the_road_in_the_band():
    """Transverse bars are paint across the road, repeating along it at 0.6-1.5 m."""
    paint = road_surfaces.marking_coverage("bars", np.random.default_rng(4), X_M, Y_M, 3.0,
                                           0.0)
    assert np.all(paint[:, 191].reshape(-1) >= paint[:, 10].reshape(-1) - 1e-6)
    lo, hi = road_surfaces.BAR_PERIOD_M
    assert lo - 0.05 <= along_spectrum_peak_m(paint[:, 150:230]) <= hi + 0.05


@pytest.mark.parametrize("seed", range(4))
def test_milled_rumble_strips_are_grooves_every_30_cm(seed):
    """Milled strips are 12 mm grooves (negative height) every 0.28-0.33 m, no paint."""
    height, paint = road_surfaces.rumble_strips("milled", np.random.default_rng(seed), X_M, Y_M,
                                                3.5, 0.0, 12.0)
    assert height.min() == pytest.approx(-road_surfaces.MILLED_DEPTH_M, rel=1e-3)
    assert height.max() <= 0 and not paint.any()
    column = np.argmin(height.min(axis=0))
    groove = height[:, column] < -0.5 * road_surfaces.MILLED_DEPTH_M
    starts = np.flatnonzero(groove[1:] & ~groove[:-1]) / PX_PER_M
    lo, hi = road_surfaces.MILLED_PERIOD_M
    assert lo - 0.02 <= np.median(np.diff(starts)) <= hi + 0.02


def test_raised_rumble_strips_are_painted_bars():
    """Raised strips stand 6 mm and are painted where they stand."""
    height, paint = road_surfaces.rumble_strips("raised", np.random.default_rng(5), X_M, Y_M,
                                                3.5, 0.0, 12.0)
    assert height.max() == pytest.approx(road_surfaces.RAISED_HEIGHT_M, rel=1e-3)
    assert np.array_equal(paint > 0.5, height > 0.5 * road_surfaces.RAISED_HEIGHT_M)


def test_unknown_patterns_are_refused():
    """Only the documented marking and rumble-strip kinds exist."""
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="marking"):
        road_surfaces.marking_coverage("dots", rng, X_M, Y_M, 3.0, 0.0)
    with pytest.raises(ValueError, match="rumble"):
        road_surfaces.rumble_strips("painted", rng, X_M, Y_M, 3.0, 0.0, 10.0)


@pytest.mark.parametrize("spacing", [0.5, 1.0, 1.4])
def test_plough_ridges_run_along_the_road_at_their_spacing(spacing):
    """Plough ridges vary across the road at their spacing, hardly along it."""
    height = road_surfaces.plough_ridges(np.random.default_rng(6), X_M, Y_M, spacing,
                                         scenes.fractal_noise, PX_PER_M)
    profile = height.mean(axis=0) - height.mean()
    power = np.abs(np.fft.rfft(profile)) ** 2
    freqs = np.fft.rfftfreq(profile.size, d=1 / PX_PER_M)
    assert 1 / freqs[1 + np.argmax(power[1:])] == pytest.approx(spacing, rel=0.15)
    along, across = np.gradient(height)
    assert np.abs(along).mean() < 0.2 * np.abs(across).mean()


def test_fence_shadow_falls_from_the_fence_towards_the_road_and_repeats():
    """Pickets' shadows start at the fence, reach as far as its height casts them and
    repeat along the road at the picket spacing; no shadow when the sun is behind."""
    away = np.array([-0.6, 0.8])   # sun on the fence's side, ahead
    per_height = 4.0               # the sun about 14 degrees high
    shadow = road_surfaces.fence_shadow(X_M, Y_M, away, per_height, 2.5, 0.4, 0.4, 0.03)
    assert shadow[:, X_M[0] > 2.6].max() == 0          # nothing behind the fence
    reach_x = road_surfaces.FENCE_HEIGHT_M * per_height * 0.6
    assert shadow[:, X_M[0] < 2.5 - reach_x - 0.1].max() == 0   # nor beyond its reach
    near = shadow[:, np.argmin(np.abs(X_M[0] - 2.0))]
    assert 0.3 < near.mean() < 0.5
    spacing_along = along_spectrum_peak_m(near[:, None])
    assert spacing_along == pytest.approx(0.4, rel=0.05)
    behind = road_surfaces.fence_shadow(X_M, Y_M, np.array([0.6, 0.8]), per_height, 2.5, 0.4,
                                        0.4, 0.03)
    assert not behind.any()


@pytest.mark.parametrize("cover", [0.15, 0.4])
def test_canopy_shadow_covers_about_its_share(cover):
    """Tree shadows cover about the asked share of the road."""
    shadow = road_surfaces.canopy_shadow(np.random.default_rng(7), (256, 256), 16.0, cover,
                                         scenes.fractal_noise)
    assert np.mean(shadow > 0.5) == pytest.approx(cover, abs=0.06)


def test_unit_luminance_colours_keep_the_grey_level():
    """A material's colour changes hue, not luminance."""
    bgr = road_surfaces.unit_luminance_bgr((0.55, 0.9, 1.3), scenes.LUMINANCE_BGR)
    assert float(bgr @ scenes.LUMINANCE_BGR) == pytest.approx(1.0, rel=1e-6)
    assert bgr[2] > bgr[1] > bgr[0]
