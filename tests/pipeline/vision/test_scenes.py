"""Tests of corrugation.pipeline.vision.scenes."""

import dataclasses
import functools
import math

import cv2
import numpy as np
import pytest

from corrugation.pipeline.vision import scenes

TOP_VIEW_PX_PER_M = 100.0
#: Stretch of road analysed in a top view: from 1 m past the nearest rendered ground,
#: 12 m long, and this half-width [m], inside the frame over the whole stretch.
PROFILE_OFFSET_M = 1.0
PROFILE_LENGTH_M = 12.0
PROFILE_HALF_WIDTH_M = 2.5
#: Wavelength band searched for a spectral peak [m].
BAND_M = (0.15, 3.0)
#: Ripple power over the median of its spectral neighbourhood: present, and absent.
PEAK_PROMINENCE_MIN = 100.0
NO_PEAK_PROMINENCE_MAX = 30.0
#: Grey level below which a road pixel counts as dark (a vehicle) [DN].
DARK_DN = 60


@functools.lru_cache(maxsize=None)
def render(spec):
    """render_scene, cached: specs are frozen and renders deterministic."""
    return scenes.render_scene(spec)


def top_view(image, truth, half_width_m=PROFILE_HALF_WIDTH_M):
    """Grey top view (rows along the road) of the analysed stretch, from truth."""
    start = scenes.rendered_stretch_m(truth.spec)[0] + PROFILE_OFFSET_M
    origin = np.array([-half_width_m, start])
    target = ((truth.road_points_m - origin) * TOP_VIEW_PX_PER_M).astype(np.float32)
    homography = cv2.getPerspectiveTransform(truth.image_points.astype(np.float32),
                                             target)
    size = (int(2 * half_width_m * TOP_VIEW_PX_PER_M),
            int(PROFILE_LENGTH_M * TOP_VIEW_PX_PER_M))
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float32)
    return cv2.warpPerspective(grey, homography, size, flags=cv2.INTER_LINEAR)


def power_spectrum(profile):
    """Wavenumbers [1/m] and power of a detrended, windowed, zero-padded profile."""
    trend = cv2.GaussianBlur(profile[:, None].astype(np.float64), (0, 0),
                             2 * TOP_VIEW_PX_PER_M)[:, 0]
    windowed = (profile - trend) * np.hanning(profile.size)
    padded = 1 << 16
    power = np.abs(np.fft.rfft(windowed, padded)) ** 2
    return np.fft.rfftfreq(padded, 1 / TOP_VIEW_PX_PER_M), power


def spectral_peak_m(profile):
    """Wavelength [m] of the strongest spectral peak in BAND_M."""
    k, power = power_spectrum(profile)
    band = (k > 1 / BAND_M[1]) & (k < 1 / BAND_M[0])
    return 1 / k[np.argmax(np.where(band, power, 0))]


def prominence(profile, wavelength_m):
    """Power within 5 % of a wavelength over the median power of its neighbourhood."""
    k, power = power_spectrum(profile)
    k0 = 1 / wavelength_m
    near = (k > 0.95 * k0) & (k < 1.05 * k0)
    ring = ((k > 0.6 * k0) & (k < 0.85 * k0)) | ((k > 1.15 * k0) & (k < 1.6 * k0))
    return power[near].max() / np.median(power[ring])


def along_profile(spec):
    """Mean grey level across the road against distance along it."""
    return top_view(*render(spec)).mean(axis=1)


def road_pixels(image, truth):
    """Grey levels of the pixels inside the truth's road polygon."""
    mask = np.zeros(image.shape[:2], np.uint8)
    cv2.fillPoly(mask, [np.round(truth.road_polygon).astype(np.int32)], 1)
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)[mask == 1]


def test_frame_is_uint8_bgr_of_the_spec_size():
    """The image is uint8 BGR of the spec's size."""
    image, _ = render(scenes.SceneSpec(image_width_px=640, image_height_px=400))
    assert image.shape == (400, 640, 3) and image.dtype == np.uint8


def test_same_spec_gives_identical_bytes():
    """Rendering one spec twice gives byte-identical images and equal truth points."""
    spec = scenes.SceneSpec(ripple_wavelength_m=0.6, vehicle_count=2,
                            snowfall_flakes_per_mpx=500, lane_markings=True)
    first, truth = scenes.render_scene(spec)
    second, again = scenes.render_scene(spec)
    assert first.tobytes() == second.tobytes()
    assert np.array_equal(truth.image_points, again.image_points)


@pytest.mark.parametrize("field", ["seed", "snow_texture_seed"])
def test_other_seed_gives_different_image(field):
    """Changing the frame seed or the snow seed changes the image."""
    spec = scenes.SceneSpec(vehicle_count=1)
    image, _ = render(spec)
    other, _ = render(dataclasses.replace(spec, **{field: 1}))
    assert image.tobytes() != other.tobytes()


@pytest.mark.parametrize("wavelength", [None, 0.0])
def test_zero_or_none_wavelength_means_no_ripples(wavelength):
    """ripple_wavelength_m 0 and None both render no ripples."""
    image, truth = render(scenes.SceneSpec(ripple_wavelength_m=wavelength))
    plain, _ = render(scenes.SceneSpec())
    assert not truth.ripple_present and truth.ripple_wavelength_m is None
    assert image.tobytes() == plain.tobytes()


@pytest.mark.parametrize("spec", [
    scenes.SceneSpec(),
    scenes.SceneSpec(camera_offset_m=6.0, camera_yaw_deg=-15.0, camera_pitch_deg=25.0,
                     camera_height_m=6.0),
    scenes.SceneSpec(camera_pitch_deg=90.0, camera_height_m=8.0,
                     visible_road_length_m=10.0),
], ids=["roadside", "offset-yawed", "overhead"])
def test_truth_homography_maps_image_points_to_road_points(spec):
    """The truth points' homography is the camera's; a pinhole projects them."""
    _, truth = render(spec)
    to_road = cv2.getPerspectiveTransform(truth.image_points.astype(np.float32),
                                          truth.road_points_m.astype(np.float32))
    mapped = cv2.perspectiveTransform(truth.image_points[None], to_road)[0]
    np.testing.assert_allclose(mapped, truth.road_points_m, atol=1e-3)
    expected = np.linalg.inv(truth.road_to_image)
    np.testing.assert_allclose(to_road / to_road[2, 2], expected / expected[2, 2],
                               rtol=1e-4, atol=1e-7)
    # An independent pinhole projection of the road points.
    pitch, yaw = math.radians(spec.camera_pitch_deg), math.radians(spec.camera_yaw_deg)
    forward = np.array([math.sin(yaw) * math.cos(pitch),
                        math.cos(yaw) * math.cos(pitch), -math.sin(pitch)])
    right = np.array([math.cos(yaw), -math.sin(yaw), 0.0])
    down = np.cross(forward, right)
    half_fov = math.radians(spec.horizontal_fov_deg) / 2
    focal = spec.image_width_px / 2 / math.tan(half_fov)
    for (x, y), (u, v) in zip(truth.road_points_m, truth.image_points):
        ray = np.array([x - spec.camera_offset_m, y, -spec.camera_height_m])
        assert u == pytest.approx((spec.image_width_px - 1) / 2
                                  + focal * (ray @ right) / (ray @ forward), abs=1e-6)
        assert v == pytest.approx((spec.image_height_px - 1) / 2
                                  + focal * (ray @ down) / (ray @ forward), abs=1e-6)
        assert 0 <= u < spec.image_width_px and 0 <= v < spec.image_height_px


def test_truth_describes_the_road():
    """Travel is +y, the road polygon is in the frame, truth arrays are read-only."""
    _, truth = render(scenes.SceneSpec())
    assert truth.travel_direction.tolist() == [0.0, 1.0]
    assert truth.road_polygon.shape[0] >= 3
    assert (truth.road_polygon >= -1e-3).all()
    assert (truth.road_polygon[:, 0] <= truth.spec.image_width_px).all()
    assert (truth.road_polygon[:, 1] <= truth.spec.image_height_px).all()
    with pytest.raises(ValueError):
        truth.image_points[0, 0] = 0.0


@pytest.mark.parametrize("wavelength", [0.3, 0.6, 1.2])
def test_top_view_profile_peaks_at_ripple_wavelength(wavelength):
    """The top view's along-road profile peaks within 5 % of the true wavelength."""
    spec = scenes.SceneSpec(ripple_wavelength_m=wavelength)
    assert render(spec)[1].ripple_wavelength_m == wavelength
    profile = along_profile(spec)
    assert spectral_peak_m(profile) == pytest.approx(wavelength, rel=0.05)
    assert prominence(profile, wavelength) > PEAK_PROMINENCE_MIN


@pytest.mark.parametrize("wavelength", [0.3, 0.6, 1.2])
def test_no_spectral_peak_without_ripples(wavelength):
    """Without ripples the along-road profile has no peak at that wavelength."""
    profile = along_profile(scenes.SceneSpec())
    assert spectral_peak_m(profile) != pytest.approx(wavelength, rel=0.05)
    assert prominence(profile, wavelength) < NO_PEAK_PROMINENCE_MAX


def test_tire_tracks_vary_across_the_road_not_along_it():
    """Tire tracks: dark stripes in the across profile, none in the along profile."""
    plain = top_view(*render(scenes.SceneSpec(tire_track_count=0)))
    tracked_spec = scenes.SceneSpec(tire_track_count=4)
    tracked = top_view(*render(tracked_spec))
    across_plain, across = plain.mean(axis=0), tracked.mean(axis=0)
    assert across.std() > 3 * across_plain.std()
    # Darker at the wheel paths than halfway between them.
    paths = np.array(scenes.wheel_path_positions_m(tracked_spec))
    inside = np.abs(paths) < PROFILE_HALF_WIDTH_M
    between = (paths[:-1] + paths[1:]) / 2

    def level(x_m):
        return across[((x_m + PROFILE_HALF_WIDTH_M) * TOP_VIEW_PX_PER_M).astype(int)]

    assert level(paths[inside]).max() < level(between).min() - 5
    along_ratio = tracked.mean(axis=1).std() / plain.mean(axis=1).std()
    assert 0.8 < along_ratio < 1.25


def test_road_darkens_from_noon_to_dusk():
    """The mean grey level of the road falls from 12:00 to 18:00."""
    means = [road_pixels(*render(scenes.SceneSpec(hour=hour))).mean()
             for hour in (12.0, 14.0, 16.0, 18.0)]
    assert all(later < earlier for earlier, later in zip(means, means[1:]))


def test_vehicles_occlude_the_road():
    """Vehicles add dark pixels inside the road polygon."""
    dark = [(road_pixels(*render(scenes.SceneSpec(vehicle_count=n))) < DARK_DN).mean()
            for n in (0, 3)]
    assert dark[0] < 0.001 < 0.01 < dark[1]


def test_jpeg_quality_changes_the_bytes():
    """Lower JPEG quality changes the image and strays further from the uncompressed."""
    raw, _ = render(scenes.SceneSpec(jpeg_quality=None))
    fine, _ = render(scenes.SceneSpec(jpeg_quality=95))
    coarse, _ = render(scenes.SceneSpec(jpeg_quality=30))
    assert len({raw.tobytes(), fine.tobytes(), coarse.tobytes()}) == 3
    error = [np.abs(image.astype(int) - raw).mean() for image in (fine, coarse)]
    assert error[0] < error[1]


def test_render_day_ripples_absent_before_onset_then_growing():
    """render_day: no ripples until onset, then rising contrast, seen in the frames."""
    hours = (12.0, 13.0, 14.0, 15.0, 16.0, 17.0, 18.13)
    spec = scenes.SceneSpec(ripple_wavelength_m=0.6)
    frames = scenes.render_day(spec, hours, onset_hour=15.0, growth_hours=3.0,
                               final_contrast=0.6)
    assert [hour for hour, _, _ in frames] == list(hours)
    present = [truth.ripple_present for _, _, truth in frames]
    assert present == [False, False, False, False, True, True, True]
    contrast = [truth.spec.ripple_contrast for _, _, truth in frames]
    assert contrast[4] < contrast[5] < contrast[6] == pytest.approx(0.6)
    assert any(truth.spec.vehicle_count for _, _, truth in frames)
    visibility = [prominence(top_view(image, truth).mean(axis=1), 0.6)
                  for _, image, truth in frames]
    assert min(visibility[4:6]) > max(visibility[:4])


def test_render_day_without_onset_has_no_ripples():
    """With no onset hour the ripples never form."""
    frames = scenes.render_day(scenes.SceneSpec(ripple_wavelength_m=0.6), (12.0, 17.0))
    assert not any(truth.ripple_present for _, _, truth in frames)


@pytest.mark.parametrize("change", [
    {"ripple_contrast": 1.5}, {"overcast": -0.1}, {"jpeg_quality": 0},
    {"camera_pitch_deg": 0.0}, {"ripple_wavelength_m": 0.05},
    {"ripple_stretch_m": (10.0, 5.0)}, {"surface_material": "lava"},
    {"puddle_cover": 1.0}, {"road_marking": "dots"}, {"rumble_strips": "painted"},
    {"plough_ridge_spacing_m": 0.0}, {"fence_post_spacing_m": -0.2},
    {"tree_shadow_cover": 1.2}, {"ripple_irregularity": 1.5},
])
def test_spec_rejects_invalid_values(change):
    """Out-of-range spec fields raise ValueError."""
    with pytest.raises(ValueError):
        scenes.SceneSpec(**change)


def _clear_camera_caches():
    for cached in (scenes._camera_view, scenes._snow_surface, scenes._haze_of_view):
        cached.cache_clear()


@pytest.mark.parametrize("spec", [
    scenes.SceneSpec(image_width_px=320, image_height_px=240, ripple_wavelength_m=0.5,
                     vehicle_count=2, lane_markings=True, snowfall_flakes_per_mpx=800),
    scenes.SceneSpec(image_width_px=320, image_height_px=240, camera_pitch_deg=80,
                     camera_yaw_deg=8, camera_offset_m=1.5, overcast=1.0, hour=16.5,
                     jpeg_quality=None),
])
def test_cached_camera_renders_like_a_first_call(spec):
    """A frame rendered from a camera's caches, after other frames of that camera and of
    another camera, is byte-identical to its render from empty caches."""
    _clear_camera_caches()
    first, truth = scenes.render_scene(spec)
    other_frame = dataclasses.replace(spec, hour=9.5, seed=7, ripple_contrast=0.2,
                                      vehicle_count=0)
    other_camera = dataclasses.replace(spec, camera_height_m=6.0, snow_texture_seed=3)
    for spec_between in (other_frame, other_camera, other_frame):
        scenes.render_scene(spec_between)
    again, truth_again = scenes.render_scene(spec)
    assert first.tobytes() == again.tobytes()
    assert np.array_equal(truth.road_polygon, truth_again.road_polygon)


def test_camera_caches_ignore_per_frame_fields_and_are_read_only():
    """Hour, light, vehicles, ripples and seed share one cached view and snow surface,
    whose arrays callers cannot change."""
    spec = scenes.SceneSpec(image_width_px=320, image_height_px=240)
    frame = dataclasses.replace(spec, hour=9.0, overcast=0.9, vehicle_count=3, seed=5,
                                ripple_wavelength_m=0.5, snowfall_flakes_per_mpx=300)
    view = scenes.camera_view(spec)
    assert scenes.camera_view(frame) is view
    stretch = scenes.rendered_stretch_m(spec)
    surface = scenes.snow_surface(spec, stretch)
    assert scenes.snow_surface(frame, stretch) is surface
    assert scenes.camera_view(dataclasses.replace(spec, camera_height_m=5.0)) is not view
    assert scenes.snow_surface(dataclasses.replace(spec, snow_roughness=0.2),
                               stretch) is not surface
    arrays = [view.distance_m, view.sky_index, view.sky_rays.norm, view.tree_albedo,
              surface.height_m, surface.albedo, *surface.edges_m,
              *(level.weight for level in view.mip_plan)]
    assert not any(array.flags.writeable for array in arrays)
    with pytest.raises(ValueError):
        surface.height_m[0, 0] = 1.0


#: A small frame of the plain snowy road, without pole or tracks, lit from low in the
#: south-west (the fence, on the right of an eastward road, then throws shadows).
PLAIN = scenes.SceneSpec(image_width_px=320, image_height_px=240, pole_distance_m=None,
                         tire_track_count=0, hour=15.0, day_of_year=30, overcast=0.0,
                         jpeg_quality=None)


@pytest.mark.parametrize("change", [
    {"surface_material": "gravel"}, {"surface_material": "dirt"},
    {"surface_material": "asphalt"}, {"surface_material": "brick"},
    {"surface_material": "setts"}, {"surface_material": "slabs"},
    {"puddle_cover": 0.2}, {"road_marking": "zebra"}, {"road_marking": "bars"},
    {"rumble_strips": "milled", "surface_material": "asphalt"},
    {"rumble_strips": "raised", "surface_material": "asphalt"},
    {"plough_ridge_spacing_m": 0.8}, {"fence_post_spacing_m": 0.3},
    {"tree_shadow_cover": 0.3},
], ids=lambda change: "-".join(f"{v}" for v in change.values()))
def test_each_surface_and_pattern_changes_the_road_deterministically(change):
    """Every surface, pattern and shadow changes the road in the frame, the same way
    each time, and leaves the plain road's cached surface as it was."""
    plain, truth = scenes.render_scene(PLAIN)
    spec = dataclasses.replace(PLAIN, **change)
    first, _ = scenes.render_scene(spec)
    _clear_camera_caches()
    again, _ = scenes.render_scene(spec)
    assert first.tobytes() == again.tobytes()
    # A crossing or a fence's shadow covers a part of the road: at least a tenth of
    # its pixels change by more than sensor noise.
    difference = np.abs(road_pixels(first, truth).astype(int) - road_pixels(plain, truth))
    assert np.mean(difference > 5) > 0.1
    assert scenes.render_scene(PLAIN)[0].tobytes() == plain.tobytes()


@pytest.mark.parametrize("material", ["gravel", "dirt", "brick"])
def test_bare_roads_are_darker_than_snow_and_not_grey(material):
    """Gravel, dirt and brick are darker than road snow and warmer than grey (R > B)."""
    snow, truth = scenes.render_scene(PLAIN)
    bare, _ = scenes.render_scene(dataclasses.replace(PLAIN, surface_material=material))
    mask = np.zeros(bare.shape[:2], np.uint8)
    cv2.fillPoly(mask, [np.round(truth.road_polygon).astype(np.int32)], 1)
    blue, _, red = (bare[..., k][mask == 1].mean() for k in range(3))
    assert red > blue
    assert road_pixels(bare, truth).mean() < 0.8 * road_pixels(snow, truth).mean()


def test_puddles_darken_the_road():
    """Standing water is darker than the road around it."""
    dry, truth = scenes.render_scene(dataclasses.replace(PLAIN, surface_material="dirt"))
    wet, _ = scenes.render_scene(dataclasses.replace(PLAIN, surface_material="dirt",
                                                     puddle_cover=0.3))
    assert road_pixels(wet, truth).mean() < 0.9 * road_pixels(dry, truth).mean()


def test_fence_shadows_need_the_sun_on_the_fences_side():
    """The fence shades the road with the sun in the south-west (its side), not with
    the sun in the north-west (the far side) or under an overcast sky."""
    def darkening(**light):
        plain, truth = scenes.render_scene(dataclasses.replace(PLAIN, **light))
        fenced, _ = scenes.render_scene(dataclasses.replace(PLAIN, fence_post_spacing_m=0.3,
                                                            **light))
        return float(road_pixels(plain, truth).mean() - road_pixels(fenced, truth).mean())
    assert darkening() > 2.0
    # A road running west puts the afternoon sun on the fence's far side.
    assert abs(darkening(road_bearing_deg=270.0)) < 0.5
    assert abs(darkening(overcast=1.0)) < 0.5


def test_irregular_ripples_keep_their_wavelength_but_lose_regularity():
    """Irregular washboard still peaks near its wavelength along the road, with a
    broader, lower peak than the regular train's; irregularity 0 is the regular one."""
    regular = dataclasses.replace(PLAIN, ripple_wavelength_m=0.5, hour=16.0)
    irregular = dataclasses.replace(regular, ripple_irregularity=1.0)
    assert spectral_peak_m(along_profile(irregular)) == pytest.approx(0.5, rel=0.15)
    assert prominence(along_profile(irregular), 0.5) < prominence(along_profile(regular), 0.5)
    same = dataclasses.replace(regular, ripple_irregularity=0.0)
    assert render(same)[0].tobytes() == render(regular)[0].tobytes()
