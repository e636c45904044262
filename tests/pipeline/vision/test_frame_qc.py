"""Tests of corrugation.pipeline.vision.frame_qc."""

import dataclasses

import cv2
import numpy as np
import pytest

from corrugation.pipeline.vision.frame_qc import (MIN_MEAN_LUMINANCE, FrameQuality,
                                                  assess_frame, default_road_mask)

ROWS, COLS = 480, 640


def textured_frame(seed=0, rows=ROWS, cols=COLS):
    """A good BGR road frame: flat sky on top, a snowy road with multi-scale texture below."""
    rng = np.random.default_rng(seed)
    y = np.mgrid[:rows, :cols][0].astype(np.float32)
    texture = rng.normal(0, 5.0, (rows, cols)).astype(np.float32)
    for sigma, std in ((6.0, 15.0), (1.5, 10.0)):
        blobs = cv2.GaussianBlur(rng.normal(0, 1, (rows, cols)).astype(np.float32), (0, 0), sigma)
        texture += blobs / blobs.std() * std
    road = 140.0 + 40.0 * y / rows + texture
    sky = 200.0 + rng.normal(0, 3.0, (rows, cols))
    grey = np.where(y < 0.45 * rows, sky, road)
    bgr = np.stack([grey * 1.05, grey, grey * 0.95], axis=-1)
    return np.clip(np.round(bgr), 0, 255).astype(np.uint8)


def night(frame):
    """The frame at 8 % of its light."""
    return (frame * 0.08).astype(np.uint8)


def overexposed(frame):
    """The frame at 2.2 x the exposure, clipped."""
    return np.clip(frame * 2.2, 0, 255).astype(np.uint8)


def fog(frame):
    """The frame seen through a fog of 80 % airlight (grey level 210)."""
    return np.clip(0.2 * frame + 0.8 * 210.0, 0, 255).astype(np.uint8)


def blurred(frame):
    """The frame blurred with a 2-px Gaussian (defocus, snow on the lens)."""
    return cv2.GaussianBlur(frame, (0, 0), 2.0)


def dark_box(frame):
    """A dark vehicle-sized box over the lower middle of the road."""
    frame = frame.copy()
    frame[300:420, 200:440] = (35, 30, 30)
    return frame


def unchanged(frame):
    """The frame as it is."""
    return frame


@pytest.mark.parametrize("make, expected", [
    (night, "too dark: mean luminance"),
    (overexposed, "overexposed or glare:"),
    (fog, "low contrast (fog?): RMS contrast"),
    (blurred, "blurred or snow on the lens: Laplacian variance"),
    (dark_box, "road occluded: an object covers"),
    (unchanged, None),
], ids=["night", "overexposed", "fog", "blurred", "occluded", "good"])
def test_each_synthetic_frame_gets_its_reason(make, expected):
    """Night, overexposed, fog, blurred, occluded and good frames each get the right verdict."""
    result = assess_frame(make(textured_frame()))
    assert isinstance(result, FrameQuality)
    assert result.ok is (expected is None)
    if expected is None:
        assert result.reason is None
    else:
        assert result.reason.startswith(expected)


def test_the_reason_quotes_the_number_and_the_limit():
    """The dark frame's reason is "too dark: mean luminance N < 35" with the measured N."""
    result = assess_frame(night(textured_frame()))
    assert result.reason == (f"too dark: mean luminance {result.metrics['mean_luminance']:.0f}"
                             f" < {MIN_MEAN_LUMINANCE:g}")
    assert result.metrics["mean_luminance"] < 20


def test_metrics_are_reported_and_measure_the_road_region():
    """All metrics are there; mean, saturation and contrast are those of the road mask."""
    frame = overexposed(textured_frame())
    result = assess_frame(frame)
    assert set(result.metrics) == {"mean_luminance", "saturated_fraction", "rms_contrast",
                                   "laplacian_variance", "occluded_fraction", "road_pixels"}
    road = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)[default_road_mask(ROWS, COLS)].astype(float)
    assert result.metrics["mean_luminance"] == pytest.approx(road.mean())
    assert result.metrics["saturated_fraction"] == pytest.approx(np.mean(road >= 250))
    assert result.metrics["rms_contrast"] == pytest.approx(road.std() / road.mean())
    assert result.metrics["saturated_fraction"] > 0.9
    good = assess_frame(textured_frame()).metrics
    assert good["saturated_fraction"] == 0.0 and good["occluded_fraction"] < 0.02
    assert good["laplacian_variance"] > 10 * assess_frame(blurred(textured_frame())).metrics[
        "laplacian_variance"]


@pytest.mark.parametrize("make, thresholds, expected", [
    (unchanged, {"min_mean_luminance": 200.0}, "too dark"),
    (unchanged, {"min_laplacian_variance": 1e6}, "blurred"),
    (blurred, {"min_laplacian_variance": 0.5}, None),
    (dark_box, {"max_occluded_fraction": 0.9}, None),
    (dark_box, {"occlusion_brightness": 0.9, "occlusion_edge_density": 1.0}, None),
    (dark_box, {"occlusion_brightness": 0.9}, "road occluded"),
    (fog, {"min_rms_contrast": 0.01, "min_laplacian_variance": 20.0}, "blurred"),
    (overexposed, {"max_saturated_fraction": 1.0}, "low contrast"),
], ids=["dark limit", "blur limit up", "blur limit down", "occlusion share",
        "occlusion brightness and edges", "occlusion edges only", "fog then blur",
        "glare then contrast"])
def test_thresholds_can_be_overridden(make, thresholds, expected):
    """A threshold keyword moves the verdict; a relaxed check passes on to the next one."""
    result = assess_frame(make(textured_frame()), **thresholds)
    assert result.ok is (expected is None)
    if expected is not None:
        assert result.reason.startswith(expected)


@pytest.mark.parametrize("make", [night, overexposed, fog, blurred, dark_box, unchanged])
def test_grey_and_bgr_frames_agree(make):
    """A grey frame gets the same verdict and metrics as the BGR frame it comes from."""
    frame = make(textured_frame())
    colour = assess_frame(frame)
    grey = assess_frame(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
    assert (grey.ok, grey.reason) == (colour.ok, colour.reason)
    assert grey.metrics == pytest.approx(colour.metrics)


def test_blur_measure_does_not_depend_on_the_image_size():
    """The scene at twice the size gives the same Laplacian variance; the raw variance would not."""
    frame = cv2.cvtColor(textured_frame(), cv2.COLOR_BGR2GRAY)
    doubled = cv2.resize(frame, (2 * COLS, 2 * ROWS), interpolation=cv2.INTER_NEAREST)
    small, large = assess_frame(frame), assess_frame(doubled)
    assert large.ok and small.ok
    assert large.metrics["laplacian_variance"] == pytest.approx(
        small.metrics["laplacian_variance"], rel=0.02)
    raw = [cv2.Laplacian(image.astype(np.float32), cv2.CV_32F).var() for image in (frame, doubled)]
    assert raw[0] > 2 * raw[1]


def test_a_road_mask_decides_what_is_checked():
    """An occluder outside a given road mask does not fail the frame; inside it does."""
    frame = dark_box(textured_frame())
    right = np.zeros((ROWS, COLS), bool)
    right[260:460, 460:620] = True
    left = np.zeros((ROWS, COLS), bool)
    left[260:460, 180:460] = True
    assert assess_frame(frame, right).ok
    assert assess_frame(frame, left).reason.startswith("road occluded")


def test_default_road_mask_is_the_lower_central_trapezoid():
    """The default mask covers the bottom centre, not the top, the corners or the last rows."""
    mask = default_road_mask(ROWS, COLS)
    assert mask.dtype == bool and mask.shape == (ROWS, COLS)
    assert mask[int(0.8 * ROWS), COLS // 2]
    assert not mask[: int(0.49 * ROWS)].any()
    assert not mask[int(0.97 * ROWS):].any()
    assert not mask[int(0.9 * ROWS), :int(0.1 * COLS)].any()
    assert not mask[int(0.55 * ROWS), :int(0.3 * COLS)].any()


def test_the_result_is_frozen():
    """FrameQuality is immutable."""
    result = assess_frame(textured_frame())
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.ok = False


@pytest.mark.parametrize("image, mask, error", [
    (np.zeros((ROWS, COLS), np.float32), None, TypeError),
    (np.zeros((ROWS, COLS, 4), np.uint8), None, ValueError),
    (np.zeros((ROWS, COLS), np.uint8), np.zeros((ROWS, COLS), bool), ValueError),
    (np.zeros((ROWS, COLS), np.uint8), np.ones((10, 10), bool), ValueError),
], ids=["float frame", "four channels", "empty mask", "mask shape"])
def test_bad_inputs_are_refused(image, mask, error):
    """Non-uint8 frames, odd channel counts and bad masks raise."""
    with pytest.raises(error):
        assess_frame(image, mask)
