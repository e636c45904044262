"""Tests of corrugation.pipeline.vision.detect."""

import dataclasses
import functools

import cv2
import numpy as np
import pytest

from corrugation.pipeline.vision import detect, frame_qc, presence, scenes, training
from corrugation.pipeline.vision import features as feat

#: The default camera at 1280 x 960 in the afternoon light, with tyre tracks and a pole.
BASE = scenes.SceneSpec(hour=16.0, seed=3)


@functools.lru_cache(maxsize=None)
def render(wavelength_m, **changes):
    """A rendered frame and its truth (cached: rendering is deterministic)."""
    return scenes.render_scene(dataclasses.replace(BASE, ripple_wavelength_m=wavelength_m,
                                                   **changes))


@pytest.mark.parametrize("wavelength_m", [0.3, 0.5, 1.0])
def test_calibrated_frame_finds_ripples_and_their_wavelength(wavelength_m):
    """With the camera's calibration, rippled frames read as ripples of the true wavelength."""
    image, truth = render(wavelength_m)
    result = detect.analyze_frame(image, training.truth_calibration(truth))
    assert result["frame_ok"] and result["calibrated"]
    assert result["ripple_present"] is True and result["ripple_score"] > 0.5
    assert result["wavelength_m"] == pytest.approx(wavelength_m, rel=0.05)
    assert result["wavelength_px"] > 0


@pytest.mark.parametrize("changes", [
    {"hour": 12.5}, {"hour": 16.0}, {"hour": 17.5},
    {"lane_markings": True}, {"tire_track_count": 6, "tire_track_darkness": 0.4},
    {"pole_distance_m": 6.0, "hour": 17.0}, {"snowfall_flakes_per_mpx": 800.0},
], ids=["noon", "afternoon", "dusk", "lane markings", "six dark tracks",
        "near pole's shadow", "falling snow"])
def test_smooth_road_with_clutter_is_not_ripples(changes):
    """Tyre tracks, markings, a pole's shadow, falling snow alone do not read as ripples."""
    image, truth = render(None, **changes)
    result = detect.analyze_frame(image, training.truth_calibration(truth))
    assert result["frame_ok"]
    assert result["ripple_present"] is False and result["ripple_score"] < 0.5


def test_uncalibrated_frame_scores_ripples_above_smooth_road():
    """Without calibration the default road region still tells ripples from smooth snow."""
    rippled = detect.analyze_frame(render(0.5)[0])
    smooth = detect.analyze_frame(render(None)[0])
    assert rippled["frame_ok"] and not rippled["calibrated"]
    assert rippled["wavelength_m"] is None and rippled["wavelength_px"] > 0
    assert rippled["ripple_present"] and not smooth["ripple_present"]
    assert rippled["ripple_score"] > smooth["ripple_score"]


def test_wavelength_px_is_in_the_input_frames_pixels():
    """A half-size copy of a frame reports half the crest spacing in pixels, the same in metres."""
    image, truth = render(0.5)
    calibration = training.truth_calibration(truth)
    full = detect.analyze_frame(image, calibration)
    half = detect.analyze_frame(cv2.resize(image, (640, 480), interpolation=cv2.INTER_AREA),
                                calibration)
    assert half["wavelength_m"] == pytest.approx(full["wavelength_m"], rel=0.02)
    assert half["wavelength_px"] == pytest.approx(full["wavelength_px"] / 2, rel=0.1)


@pytest.mark.parametrize("name", ["brick", "gravel", "grass"])
@pytest.mark.parametrize("rotate", [False, True], ids=["as is", "rotated"])
def test_real_textures_are_not_ripples(shared_data, name, rotate):
    """Real brick (either way round), gravel and grass photos do not read as ripples."""
    path = shared_data / "images" / "textures" / f"{name}.png"
    image = cv2.imread(str(path))
    if rotate:
        image = cv2.rotate(image, cv2.ROTATE_90_CLOCKWISE)
    result = detect.analyze_frame(image)
    assert result["ripple_present"] in (False, None)
    if result["frame_ok"]:
        assert result["ripple_score"] < 0.5
    # Whatever frame QC says (brick's dense joints can read as an occluder), the
    # presence model itself must not take the texture for ripples.
    model = presence.default_model()
    windows = detect.window_features(detect.road_windows(detect.working_grey(image)))
    assert np.mean([model.score(f, "uncalibrated") for f, _ in windows]) < 0.5


def test_night_frame_fails_qc_without_a_verdict():
    """A frame too dark to read gets frame_ok false, the reason and no ripple verdict."""
    image = (render(0.5)[0] * 0.05).astype(np.uint8)
    result = detect.analyze_frame(image)
    assert result["frame_ok"] is False and result["reason"].startswith("too dark")
    assert result["ripple_present"] is None and result["ripple_score"] is None


def test_unreadable_files_fail_without_stopping_the_others(tmp_path):
    """Missing, empty and non-image files give frame_ok false; the good one is analysed."""
    good = tmp_path / "good.jpg"
    cv2.imwrite(str(good), render(0.5)[0])
    empty = tmp_path / "empty.jpg"
    empty.write_bytes(b"")
    text = tmp_path / "notes.jpg"
    text.write_text("not an image")
    missing = tmp_path / "missing.jpg"
    results = detect.analyze_paths([text, good, missing, empty], workers=2)
    assert [r["path"] for r in results] == [str(p) for p in (text, good, missing, empty)]
    assert [r["frame_ok"] for r in results] == [False, True, False, False]
    assert all(r["reason"].startswith("unreadable") for r in results if not r["frame_ok"])
    assert results[1]["ripple_present"] is True


def test_jpeg_is_decoded_reduced_and_reports_full_size_pixels(tmp_path):
    """A 1280 x 960 JPEG is decoded at half size; pixels are reported at full size."""
    image, truth = render(0.5)
    path = tmp_path / "frame.jpg"
    cv2.imwrite(str(path), image)
    gray, reduction = detect.read_grey(path)
    assert gray.shape == (480, 640) and reduction == 2
    from_file = detect.analyze_path(path, training.truth_calibration(truth))
    in_memory = detect.analyze_frame(image, training.truth_calibration(truth))
    assert from_file["wavelength_px"] == pytest.approx(in_memory["wavelength_px"], rel=0.05)


@pytest.mark.parametrize("size, expected", [((1280, 960), 2), ((640, 480), 1),
                                            ((5120, 3840), 8), ((300, 200), 1)])
def test_uncalibrated_reduction_keeps_the_working_size(size, expected):
    """Uncalibrated frames are reduced by the largest power of two keeping 640 px."""
    assert detect.working_reduction(size) == expected


def test_a_camera_looking_far_needs_the_full_frame():
    """A high camera at a shallow angle keeps full resolution; the default one is halved."""
    # The calibration is the same at any frame size of the aspect: render it tiny.
    far = scenes.SceneSpec(camera_height_m=7.0, camera_pitch_deg=8.0, image_width_px=64,
                           image_height_px=48)
    far_calibration = training.truth_calibration(scenes.render_scene(far)[1])
    near_calibration = training.truth_calibration(render(0.5)[1])
    assert detect.working_reduction((1280, 960), near_calibration) == 2
    assert detect.working_reduction((1280, 960), far_calibration) == 1


@pytest.mark.parametrize("name", ["brick", "gravel", "grass"])
@pytest.mark.parametrize("rotate", [False, True], ids=["as is", "rotated"])
@pytest.mark.parametrize("band_m", [(0.2, 0.71), (0.42, 1.5)], ids=["short", "long"])
def test_real_textures_seen_as_a_calibrated_top_view_are_not_ripples(shared_data, name,
                                                                     rotate, band_m):
    """Brick, gravel and grass read as a 2.5 cm/px top view score below the threshold."""
    from corrugation.pipeline.vision.features import ripple_features
    image = cv2.imread(str(shared_data / "images" / "textures" / f"{name}.png"),
                       cv2.IMREAD_GRAYSCALE)
    if rotate:
        image = np.ascontiguousarray(np.rot90(image))
    features = ripple_features(image, pixel_size_m=0.025, band_m=band_m)
    model = presence.default_model()
    assert model.score(features, "calibrated") < model.threshold("calibrated")


def test_a_frame_too_small_for_the_default_region_is_not_analysed():
    """A thumbnail is refused with a reason instead of analysed from invented detail."""
    tiny = cv2.resize(render(0.5)[0], (160, 120), interpolation=cv2.INTER_AREA)
    result = detect.analyze_frame(tiny)
    assert result["frame_ok"] is False
    assert result["reason"].startswith("road not analysable: the default road region")
    assert result["ripple_present"] is None


@pytest.mark.parametrize("size", [(250, 188), (320, 240)])
def test_a_thumbnail_is_analysed_with_a_band_it_resolves(size):
    """A 250 or 320 px wide frame is read, and its windows' band starts at the
    shortest wave its rows resolve (2.5 frame rows), not at 1/50 of the view."""
    thumb = cv2.resize(render(0.5)[0], size, interpolation=cv2.INTER_AREA)
    result = detect.analyze_frame(thumb)
    assert result["frame_ok"] and result["ripple_score"] is not None
    gray = detect.working_grey(thumb)
    rows = (frame_qc.DEFAULT_ROAD_POLYGON[2][1] - frame_qc.DEFAULT_ROAD_POLYGON[0][1]) * (
        gray.shape[0] - 1)
    view_rows = detect.UNCALIBRATED_VIEW_PX[1]
    for window in detect.road_windows(gray):
        shortest = window["band"]["band_px"][0]
        assert shortest == pytest.approx(
            detect.MIN_FRAME_WAVELENGTH_PX * view_rows / rows, rel=1e-6)
        assert shortest > feat.MIN_WAVELENGTH_PX


def test_larger_frames_keep_the_default_band():
    """At 640 px and more the rows resolve the default band: no band is imposed."""
    gray = detect.working_grey(render(0.5)[0])
    assert all(window["band"] == {} for window in detect.road_windows(gray))
