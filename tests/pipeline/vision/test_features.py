"""Tests of corrugation.pipeline.vision.features."""

import cv2
import numpy as np
import pytest

from corrugation.pipeline.vision.features import (SCORE_TERMS, looks_like_ripples,
                                                  ripple_features, ripple_score)

ROWS, COLS = 480, 640
SPECTRAL_KEYS = ("wavelength_px", "band_energy", "peak_to_background", "autocorrelation",
                 "orientation_ratio", "cross_periodicity", "harmonicity", "ripple_count")


def snow(rng, rows=ROWS, cols=COLS):
    """Snow-like texture [grey levels]: 2-px blobs (std 8) plus grain (std 6)."""
    blobs = cv2.GaussianBlur(rng.normal(0, 1, (rows, cols)).astype(np.float32), (0, 0), 2.0)
    return blobs / blobs.std() * 8.0 + rng.normal(0, 6.0, (rows, cols)).astype(np.float32)


def lighting(rows=ROWS, cols=COLS):
    """A brightness gradient, 0.6 to 1.3 over the frame (a multiplicative factor)."""
    y, x = np.mgrid[:rows, :cols].astype(np.float32)
    return 0.6 + 0.5 * y / rows + 0.2 * x / cols


def to_uint8(image):
    """Round and clip to uint8."""
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def ripples(wavelength_px, amplitude=14.0, seed=0, slant_deg=0.0):
    """Transverse ripples: sinusoidal bands across the road (rows along it), snow, a gradient."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[:ROWS, :COLS].astype(np.float32)
    slant = np.radians(slant_deg)
    phase = 2 * np.pi * (y * np.cos(slant) + x * np.sin(slant)) / wavelength_px
    bands = amplitude * np.sin(phase + rng.uniform(0, 2 * np.pi))
    return to_uint8((150.0 + bands + snow(rng)) * lighting())


def plain_snow(seed=0):
    """Snow texture and the gradient, no ripples."""
    return to_uint8((150.0 + snow(np.random.default_rng(seed))) * lighting())


def tyre_tracks(seed=0):
    """Four dark tyre tracks ALONG the road (columns), 18 px wide, 35 grey levels deep."""
    columns = np.arange(COLS, dtype=np.float32)
    tracks = sum(-35.0 * np.exp(-0.5 * ((columns - c) / 18.0) ** 2) for c in (110, 250, 390, 530))
    return to_uint8((150.0 + tracks[None, :] + snow(np.random.default_rng(seed))) * lighting())


def shadow_band(first_row, rows, factor=0.45, seed=0):
    """A hard-edged shadow band across the road (a pole's or a vehicle's), snow, a gradient."""
    image = (150.0 + snow(np.random.default_rng(seed))) * lighting()
    image[first_row:first_row + rows] *= factor
    return to_uint8(image)


def thin_lines(spacing_px, seed=0):
    """Thin sharp bright lines across the road every spacing_px (mortar joints, markings)."""
    y = np.arange(ROWS)[:, None] * np.ones((1, COLS))
    lines = 40.0 * (np.mod(y, spacing_px) < 3)
    return to_uint8((150.0 + lines + snow(np.random.default_rng(seed))) * lighting())


def smooth_tiles(wavelength_px, seed=0):
    """Ripples plus a smooth wave at 45 degrees: periodic in two directions, no sharp line."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[:ROWS, :COLS].astype(np.float32)
    waves = (14.0 * np.sin(2 * np.pi * y / wavelength_px)
             + 10.0 * np.sin(2 * np.pi * (x + y) / np.sqrt(2) / wavelength_px))
    return to_uint8((150.0 + waves + snow(rng)) * lighting())


def texture(shared_data, name, rotate):
    """A real scikit-image texture, grey, optionally rotated 90 degrees."""
    image = cv2.imread(str(shared_data / "images" / "textures" / f"{name}.png"),
                       cv2.IMREAD_GRAYSCALE)
    assert image is not None, f"cannot read {name}.png"
    return np.ascontiguousarray(np.rot90(image)) if rotate else image


@pytest.mark.parametrize("wavelength_px", [12, 24, 40, 64, 96, 150])
def test_transverse_ripples_give_their_wavelength_and_a_high_score(wavelength_px):
    """Synthetic ripples: wavelength within 5 %, ripple count, high score, looks like ripples."""
    features = ripple_features(ripples(wavelength_px))
    assert features["wavelength_px"] == pytest.approx(wavelength_px, rel=0.05)
    assert features["wavelength_m"] is None
    assert features["ripple_count"] == pytest.approx(ROWS / wavelength_px, rel=0.05)
    assert features["orientation_ratio"] > 4.0
    assert features["autocorrelation"] > 0.6
    assert features["harmonicity"] < 0.3
    assert ripple_score(features) > 0.9
    assert looks_like_ripples(features)


@pytest.mark.parametrize("wavelength_px, pixel_size_m", [(24, 0.01), (40, 0.01), (64, 0.01),
                                                         (96, 0.01), (30, 0.02)])
def test_calibrated_ripples_give_their_wavelength_in_metres(wavelength_px, pixel_size_m):
    """With a pixel size the band is band_m / pixel size and the wavelength is in metres."""
    features = ripple_features(ripples(wavelength_px), pixel_size_m=pixel_size_m)
    assert features["band_px"] == pytest.approx((0.2 / pixel_size_m, 1.5 / pixel_size_m))
    assert features["wavelength_m"] == pytest.approx(wavelength_px * pixel_size_m, rel=0.05)
    assert looks_like_ripples(features)


def test_waves_outside_the_calibrated_band_are_not_reported():
    """12-px waves at 1 cm/px (0.12 m) lie below the 0.2-1.5 m band: not found, not ripples."""
    features = ripple_features(ripples(12), pixel_size_m=0.01)
    assert features["wavelength_m"] > 0.2
    assert not looks_like_ripples(features)


@pytest.mark.parametrize("slant_deg", [10.0, -15.0])
def test_slanted_ripples_still_count(slant_deg):
    """Crests slanted by 10-15 degrees: along-road period wavelength / cos(slant), still ripples."""
    features = ripple_features(ripples(40, slant_deg=slant_deg))
    assert features["wavelength_px"] == pytest.approx(40 / np.cos(np.radians(slant_deg)), rel=0.05)
    assert features["wave_angle_deg"] == pytest.approx(slant_deg, abs=3.0)
    assert looks_like_ripples(features)


@pytest.mark.parametrize("amplitude", [6.0, 14.0, 28.0])
@pytest.mark.parametrize("wavelength_px", [12, 40, 96])
def test_ripple_contrast_is_the_waves_relative_amplitude(amplitude, wavelength_px):
    """By Parseval, bands of amplitude a on a mean of 150 give a contrast of a / 150."""
    features = ripple_features(ripples(wavelength_px, amplitude=amplitude))
    # Snow grain adds its own energy in the peak's window: a floor of about 0.02.
    assert features["ripple_contrast"] == pytest.approx(
        amplitude / 150.0, rel=0.2 if amplitude < 10 else 0.05)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_snow_texture_alone_scores_low(seed):
    """Smooth noise only: no spectral peak, no repetition, a low score."""
    features = ripple_features(plain_snow(seed))
    assert features["peak_to_background"] < 3.0
    assert abs(features["autocorrelation"]) < 0.15
    assert 0.7 < features["orientation_ratio"] < 1.4
    assert ripple_score(features) < 0.2
    assert not looks_like_ripples(features)


def test_tyre_tracks_have_a_low_orientation_ratio_and_score():
    """Dark stripes along the travel direction: orientation ratio far below 1, low score."""
    features = ripple_features(tyre_tracks())
    assert features["orientation_ratio"] < 0.3
    assert ripple_score(features) < 0.2
    assert not looks_like_ripples(features)


@pytest.mark.parametrize("first_row, rows", [(200, 8), (180, 60), (150, 150)],
                         ids=["pole shadow", "vehicle shadow", "wide band"])
def test_a_single_shadow_band_across_the_road_is_not_ripples(first_row, rows):
    """A hard-edged dark band across the road is crest-like but does not repeat."""
    features = ripple_features(shadow_band(first_row, rows))
    # Ripples give 0.7; a 60-row band read at a side lobe of its spectrum 0.21.
    assert features["autocorrelation"] < 0.25
    assert ripple_score(features) < 0.2
    assert not looks_like_ripples(features)


def test_thin_sharp_lines_have_strong_harmonics():
    """Thin lines (mortar joints, markings) put their energy in harmonics; sinusoids do not."""
    lines = ripple_features(thin_lines(40))
    assert lines["wavelength_px"] == pytest.approx(40, rel=0.05)
    assert lines["harmonicity"] > 1.0
    assert ripple_features(ripples(40))["harmonicity"] < 0.2
    assert not looks_like_ripples(lines)


def test_a_pattern_periodic_in_two_directions_is_not_ripples():
    """Smooth tiles (a second, oblique wave) read as cross periodicity, without sharp lines."""
    features = ripple_features(smooth_tiles(40))
    assert features["harmonicity"] < 0.3
    assert features["orientation_ratio"] > 4.0
    assert features["cross_periodicity"] > 40.0
    assert ripple_features(ripples(40))["cross_periodicity"] < 15.0
    assert not looks_like_ripples(features)


@pytest.mark.parametrize("name, rotate", [("brick", False), ("brick", True),
                                          ("gravel", False), ("grass", False)])
def test_real_textures_are_not_ripples(shared_data, name, rotate):
    """Real brick (either way round), gravel and grass do not pass for ripples."""
    features = ripple_features(texture(shared_data, name, rotate))
    assert ripple_score(features) < 0.2
    assert not looks_like_ripples(features)


def test_brick_rotated_is_ripple_like_but_vetoed(shared_data):
    """Brick turned so its long joints cross the road: crest-like, but its dark joints
    are outliers left out, what remains has no periodic peak, and harmonics veto."""
    features = ripple_features(texture(shared_data, "brick", rotate=True))
    assert features["orientation_ratio"] > 2.0
    assert features["harmonicity"] > 1.0
    assert features["kept_share"] < 0.8
    assert features["peak_to_background"] < 5.0


def test_features_are_invariant_to_a_uniform_brightness_scale():
    """Scaling the brightness (exposure) leaves every feature unchanged."""
    image = ripples(40)
    reference = ripple_features(image)
    exact = ripple_features(image.astype(np.float32) * 0.5)
    rounded = ripple_features(to_uint8(image * 0.6))
    for key in SPECTRAL_KEYS:
        assert exact[key] == pytest.approx(reference[key], rel=1e-4), key
        assert rounded[key] == pytest.approx(reference[key], rel=0.03), key
    assert ripple_score(rounded) == pytest.approx(ripple_score(reference), abs=0.02)


def test_travel_axis_one_reads_the_transposed_region():
    """travel_axis=1 on the transposed image gives the same features."""
    image = ripples(40)
    reference = ripple_features(image)
    transposed = ripple_features(np.ascontiguousarray(image.T), travel_axis=1)
    for key in SPECTRAL_KEYS:
        assert transposed[key] == pytest.approx(reference[key], rel=1e-5), key
    assert ripple_features(np.ascontiguousarray(image.T))["orientation_ratio"] < 0.3


def test_a_road_mask_restricts_the_region():
    """A trapezoid road mask keeps the ripples; snow outside it does not matter."""
    mask = np.zeros((ROWS, COLS), np.uint8)
    corners = np.array([[250, 0], [390, 0], [620, ROWS - 1], [20, ROWS - 1]], np.int32)
    cv2.fillPoly(mask, [corners], 1)
    image = np.where(mask > 0, ripples(40), plain_snow())
    features = ripple_features(image, mask=mask)
    assert features["wavelength_px"] == pytest.approx(40, rel=0.05)
    assert looks_like_ripples(features)
    assert not looks_like_ripples(ripple_features(plain_snow(), mask=mask))


def test_score_and_threshold():
    """The score is in [0, 1], its terms' weights sum to 1 and the threshold is honoured."""
    assert sum(weight for _, _, weight, _ in SCORE_TERMS.values()) == pytest.approx(1.0)
    features = ripple_features(ripples(40, amplitude=6.0))
    score = ripple_score(features)
    assert 0.3 < score < 0.95
    assert looks_like_ripples(features, threshold=score)
    assert not looks_like_ripples(features, threshold=score + 0.01)


@pytest.mark.parametrize("kwargs, message", [
    ({"pixel_size_m": 0.01, "band_px": (10, 100)}, "not both"),
    ({"band_px": (300, 400)}, "empty"),
    ({"travel_axis": 2}, "travel_axis"),
], ids=["two bands", "empty band", "bad axis"])
def test_bad_arguments_are_refused(kwargs, message):
    """Ambiguous or impossible bands and axes raise ValueError."""
    with pytest.raises(ValueError, match=message):
        ripple_features(ripples(40), **kwargs)


def test_colour_and_tiny_regions_are_refused():
    """A BGR image or a region smaller than a few waves raises ValueError."""
    with pytest.raises(ValueError, match="2-D"):
        ripple_features(np.zeros((100, 100, 3), np.uint8))
    with pytest.raises(ValueError, match="smaller"):
        ripple_features(ripples(40)[:20])


def partial_train(first_row, rows, wavelength_px=40, seed=0):
    """Snow with ripples only over rows first_row to first_row + rows (a group of bars)."""
    rng = np.random.default_rng(seed)
    y = np.arange(ROWS, dtype=np.float32)[:, None]
    inside = (y >= first_row) & (y < first_row + rows)
    bands = 14.0 * np.sin(2 * np.pi * y / wavelength_px) * inside
    return to_uint8((150.0 + bands + snow(rng)) * lighting())


@pytest.mark.parametrize("wavelength_px", [24, 40, 96])
def test_crests_across_the_road_are_coherent_from_strip_to_strip(wavelength_px):
    """Ripples keep their phase from strip to strip; snow texture does not."""
    assert ripple_features(ripples(wavelength_px))["crest_coherence"] > 0.95
    for seed in range(3):
        assert ripple_features(plain_snow(seed))["crest_coherence"] < 0.8


@pytest.mark.parametrize("slant_deg", [10.0, 20.0])
def test_slanted_crests_stay_coherent(slant_deg):
    """A slanted crest steps its phase evenly from strip to strip: still coherent."""
    assert ripple_features(ripples(40, slant_deg=slant_deg))["crest_coherence"] > 0.9


def test_train_extent_is_the_share_of_the_road_the_waves_cover():
    """A full ripple field stands over the whole window; a group of bars over part."""
    assert ripple_features(ripples(40))["train_extent"] > 0.9
    group = ripple_features(partial_train(200, 100))
    assert group["wavelength_px"] == pytest.approx(40, rel=0.05)
    assert 0.2 < group["train_extent"] < 0.5


def test_hard_shadows_are_left_out_and_the_ripples_still_read():
    """Dark blotches over a third of the road are outliers: left out, the ripples
    under them still give a narrow peak in most strips."""
    rng = np.random.default_rng(5)
    blotches = cv2.GaussianBlur(rng.normal(0, 1, (ROWS, COLS)).astype(np.float32), (0, 0), 25)
    shade = np.where(blotches > np.quantile(blotches, 0.67), 0.4, 1.0)
    image = ripples(40).astype(np.float32) * shade
    features = ripple_features(to_uint8(image))
    assert 0.4 < features["kept_share"] < 0.8
    assert features["wavelength_px"] == pytest.approx(40, rel=0.05)
    assert features["strip_agreement"] > 0.8
    assert features["peak_to_background"] > 30


def test_scattered_bright_or_dark_pixels_are_not_outliers():
    """Grain beyond the outlier limits on under 1 % of the pixels leaves the region whole."""
    image = ripples(40).astype(np.float32)
    speckles = np.random.default_rng(6).random((ROWS, COLS)) < 0.004
    image[speckles] = 255.0
    assert ripple_features(to_uint8(image))["kept_share"] == 1.0
