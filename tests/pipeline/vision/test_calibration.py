"""Tests of corrugation.pipeline.vision.calibration."""

import functools
import math

import cv2
import numpy as np
import pytest

from corrugation.pipeline.vision import scenes
from corrugation import errors
from corrugation.pipeline.vision.calibration import (CameraCalibration,
                                                     along_road_px_per_m,
                                                     NoTopView, calibrate_from_marks,
                                                     calibration_preview, top_view)

#: A small frame with 0.5 m ripples: large enough for a resolvable top view.
SPEC = scenes.SceneSpec(image_width_px=640, image_height_px=480, ripple_wavelength_m=0.5,
                        pole_distance_m=None)
SIZE = (SPEC.image_width_px, SPEC.image_height_px)


@functools.lru_cache(maxsize=None)
def render():
    """The rendered frame and its truth (cached: rendering is deterministic)."""
    return scenes.render_scene(SPEC)


def truth_calibration(road_points_m=None, travel=None, polygon=None):
    """The exact calibration of the synthetic camera, optionally in another road frame."""
    truth = render()[1]
    return CameraCalibration(
        image_points_px=truth.image_points,
        road_points_m=truth.road_points_m if road_points_m is None else road_points_m,
        road_polygon_px=truth.road_polygon if polygon is None else polygon,
        travel_direction=truth.travel_direction if travel is None else travel,
        image_size_px=SIZE)


def grey():
    """The rendered frame in grey."""
    return cv2.cvtColor(render()[0], cv2.COLOR_BGR2GRAY)


def project(homography, points):
    """Nx2 points through a 3x3 homography."""
    return cv2.perspectiveTransform(np.asarray(points, float)[None], homography)[0]


GOOD = dict(image_points_px=[[100, 400], [540, 400], [400, 200], [240, 200]],
            road_points_m=[[-3, 5], [3, 5], [3, 20], [-3, 20]],
            road_polygon_px=[[100, 400], [540, 400], [400, 200], [240, 200]],
            travel_direction=[0, 1], image_size_px=(640, 480))


@pytest.mark.parametrize("change, message", [
    (dict(image_points_px=[[100, 400], [540, 400], [400, 200]]), "exactly 4 image points"),
    (dict(road_points_m=[[0, 0]] * 5), "exactly 4"),
    (dict(road_polygon_px=[[0, 0], [1, 1]]), "at least 3"),
    (dict(travel_direction=[0, 0]), "non-zero"),
    (dict(travel_direction=[1, 2, 3]), "non-zero 2-vector"),
    (dict(travel_direction=[math.inf, 0]), "finite"),
    (dict(image_size_px=(0, 480)), "bad image size"),
    (dict(road_points_m=[[-3, 5], [3, 5], [3, math.nan], [-3, 20]]), "finite"),
    (dict(image_points_px=[[100, 400], [200, 300], [300, 200], [240, 200]]), "one line"),
    (dict(road_points_m=[[-3, 5], [0, 5], [3, 5], [-3, 20]]), "road points are on one"),
    (dict(image_points_px=[[100, 400], [540, 400], [240, 200], [400, 200]]), "same order"),
    (dict(road_polygon_px=[[0, 10], [639, 10], [320, 60]]), "horizon"),
])
def test_calibration_validation(change, message):
    """Wrong counts, degenerate or mis-ordered points, sky polygons are refused."""
    with pytest.raises(ValueError, match=message):
        CameraCalibration(**(GOOD | change))


def test_travel_direction_is_normalised_and_equality_compares_values():
    """The travel direction becomes a unit vector; equal fields compare equal."""
    calibration = CameraCalibration(**(GOOD | dict(travel_direction=[0, 2])))
    assert np.array_equal(calibration.travel_direction, [0.0, 1.0])
    assert calibration == CameraCalibration(**GOOD)
    assert calibration != CameraCalibration(**(GOOD | dict(travel_direction=[1, 1])))


def test_road_to_image_maps_road_points_onto_image_points():
    """The homography takes the four road points (road-aligned) to the image points."""
    truth = render()[1]
    calibration = truth_calibration()
    mapped = project(calibration.road_to_image(), truth.road_points_m)
    np.testing.assert_allclose(mapped, truth.image_points, atol=1e-3)
    # Any other road frame: turned by 30 degrees and shifted 20 m, travel turned too.
    turn = np.radians(30)
    rotation = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    other = truth_calibration(truth.road_points_m @ rotation.T + [5.0, -20.0],
                              rotation @ truth.travel_direction)
    aligned = other.road_points_m @ other._rotation().T
    np.testing.assert_allclose(project(other.road_to_image(), aligned), truth.image_points,
                               atol=1e-3)


def test_scaling_to_a_half_size_frame():
    """On a half-size frame the points and polygon halve; another aspect is refused."""
    truth = render()[1]
    calibration = truth_calibration()
    half = (SIZE[0] // 2, SIZE[1] // 2)
    np.testing.assert_allclose(project(calibration.road_to_image(half), truth.road_points_m),
                               truth.image_points / 2, atol=1e-3)
    np.testing.assert_allclose(calibration.polygon_px(half), truth.road_polygon / 2)
    with pytest.raises(ValueError, match="aspect"):
        calibration.road_to_image((SIZE[0], SIZE[0]))


def test_top_view_pixel_size_extent_and_mask():
    """The top view has the stated pixel size, and its mask lies inside the polygon."""
    calibration = truth_calibration()
    view = top_view(grey(), calibration)
    assert view.pixel_size_m == pytest.approx(0.2 / 5)
    (near, far), (left, right) = view.along_range_m, view.across_range_m
    assert view.image.shape == (math.ceil((far - near) / view.pixel_size_m),
                                math.ceil((right - left) / view.pixel_size_m))
    assert (left, right) == pytest.approx((-SPEC.road_width_m / 2, SPEC.road_width_m / 2),
                                          abs=1e-3)
    # One top-view pixel on the road is pixel_size_m there.
    start, step = project(np.linalg.inv(calibration.road_to_image()) @ view.top_to_image,
                          [[0, 0], [1, 1]])
    np.testing.assert_allclose(step - start, [view.pixel_size_m] * 2, rtol=1e-6)
    # Pixel (0, 0) is the centre of the first cell, half a pixel in from the corner.
    assert start == pytest.approx([left + view.pixel_size_m / 2, near + view.pixel_size_m / 2])
    assert 0.5 < view.mask.mean() < 1
    rows, cols = np.nonzero(view.mask)
    in_frame = project(view.top_to_image, np.column_stack([cols, rows]))
    polygon = calibration.polygon_px().astype(np.float32)
    distance = [cv2.pointPolygonTest(polygon, (float(u), float(v)), True)
                for u, v in in_frame]
    # Nearest-neighbour sampling of the filled polygon (up to half a pixel's diagonal,
    # 0.71 px) plus fillPoly's rounding of the vertices (0.5 px).
    assert min(distance) >= -(0.5 * math.sqrt(2) + 0.5)


def test_top_view_rows_run_along_the_road():
    """The along-road profile of the top view peaks at the rendered ripple wavelength."""
    view = top_view(grey(), truth_calibration())
    rows = view.mask.mean(axis=1) > 0.5
    profile = np.array([row[mask].mean() for row, mask in zip(view.image, view.mask)])[rows]
    profile = (profile - profile.mean()) * np.hanning(profile.size)
    k = np.fft.rfftfreq(1 << 14, view.pixel_size_m)
    power = np.abs(np.fft.rfft(profile, 1 << 14)) ** 2
    band = (k > 1 / 1.5) & (k < 1 / 0.2)
    assert 1 / k[band][np.argmax(power[band])] == pytest.approx(SPEC.ripple_wavelength_m,
                                                                rel=0.05)


def test_top_view_does_not_depend_on_the_road_frame():
    """Road coordinates turned and with their origin behind the camera: same top view."""
    truth = render()[1]
    x, y = truth.road_points_m.T
    # A turned frame, origin 20 m behind the camera: travel is +X there.
    other = truth_calibration(np.column_stack([y + 20.0, 30.0 - x]), (1.0, 0.0))
    reference = top_view(grey(), truth_calibration())
    view = top_view(grey(), other)
    assert view.image.shape == reference.image.shape
    np.testing.assert_allclose(view.image, reference.image, atol=0.5)
    assert np.mean(view.mask != reference.mask) < 0.005


def test_polygon_towards_the_horizon_keeps_the_top_view_narrow():
    """The width covers the kept rows only, not the polygon's far end near the horizon."""
    truth = render()[1]
    horizon = np.linalg.inv(truth.road_to_image)[2]
    row = -(horizon[0] * SIZE[0] / 2 + horizon[2]) / horizon[1]
    wide = [[0, SIZE[1] - 1], [SIZE[0] - 1, SIZE[1] - 1], [SIZE[0] - 1, row + 0.5],
            [0, row + 0.5]]
    view = top_view(grey(), truth_calibration(polygon=wide))
    assert view.across_range_m[1] - view.across_range_m[0] < 2 * view.along_range_m[1]


def test_along_road_density_decreases_with_distance():
    """A metre of road covers fewer pixels farther away, and none behind the camera."""
    calibration = truth_calibration()
    along = np.linspace(3.0, 40.0, 20)
    density = along_road_px_per_m(calibration.road_to_image(), np.zeros_like(along), along)
    assert np.all(np.diff(density) < 0) and density[-1] > 0
    assert math.isnan(along_road_px_per_m(calibration.road_to_image(), 0.0, -10.0))


def test_unresolvable_frame_is_refused():
    """A frame too small to resolve 0.2 m waves anywhere raises ValueError."""
    tiny = cv2.resize(grey(), (64, 48), interpolation=cv2.INTER_AREA)
    with pytest.raises(ValueError, match="no part of the road region"):
        top_view(tiny, truth_calibration())


def test_calibration_preview_is_frame_beside_top_view():
    """The preview is a BGR image holding the frame and a top view of its height."""
    image = render()[0]
    before = image.copy()
    preview = calibration_preview(image, truth_calibration())
    assert preview.dtype == np.uint8 and preview.ndim == 3 and preview.shape[2] == 3
    assert preview.shape[0] > SIZE[1] and preview.shape[1] > SIZE[0] + 50
    assert not np.array_equal(preview[:SIZE[1], :SIZE[0]], image)  # drawn on
    assert np.array_equal(image, before)                            # input untouched
    assert calibration_preview(grey(), truth_calibration()).shape == preview.shape


def near_marks(truth):
    """Four marks of the road 6-11 m from the camera, where 640x480 resolves 0.2 m."""
    road = np.array([[-3.0, 6.0], [3.0, 6.0], [3.0, 11.0], [-3.0, 11.0]])
    return np.hstack([cv2.perspectiveTransform(road[None], truth.road_to_image)[0], road])


def test_calibrate_from_marks_matches_the_scene():
    """Four marks of a rendered frame give its calibration, a top view and a preview;
    without a polygon the marks' hull is the region."""
    image, truth = scenes.render_scene(SPEC)
    marks = near_marks(truth)
    marked = calibrate_from_marks(image, marks)
    np.testing.assert_array_equal(marked.calibration.image_points_px, marks[:, :2])
    assert marked.calibration.image_size_px == SIZE
    assert len(marked.calibration.road_polygon_px) == 4
    assert marked.preview_bgr.shape[0] > SIZE[1] and marked.view.image.size
    (left, right) = marked.view.across_range_m
    assert left == pytest.approx(-3.0, abs=0.05) and right == pytest.approx(3.0, abs=0.05)


def test_marks_too_far_to_resolve_give_no_top_view():
    """The scene's own far marks, their hull the region, at 640x480: NoTopView."""
    image, truth = scenes.render_scene(SPEC)
    marks = np.hstack([truth.image_points, truth.road_points_m])
    with pytest.raises(NoTopView, match="no part of the road region"):
        calibrate_from_marks(image, marks)


def test_calibrate_from_marks_warns_of_marks_beyond_the_frame():
    """A mark outside the picture is a warning, not a refusal."""
    image, truth = scenes.render_scene(SPEC)
    marks = near_marks(truth)
    polygon = np.vstack([marks[:, :2], [[-20.0, 470.0]]])
    with pytest.warns(errors.CorrugationWarning, match="polygon vertex 5 outside"):
        calibrate_from_marks(image, marks, polygon)
