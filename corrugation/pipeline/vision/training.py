"""Labelled synthetic frames for the presence model: the recipe's scene families.

The recipe is a set of **scene families** (:data:`FAMILIES`), each defined by the
generating factors it changes from the **core** (:data:`CORE`: fixed roadside
cameras 3-6 m high over a snowy road on clear late-winter afternoons with the sun
at least 8 degrees high: the ranges the first shipped model was trained on, less
its low-sun frames). A family changes one group of factors and
keeps the others at the core's: the camera (from a car, on a mast, beside the
road), the surface (gravel, dirt), the light (low sun, overcast, tree and pole
shadows), the clutter (tyre tracks, puddles, vehicles, markings), the image (250 px
frames, heavy JPEG) or it is a family of **look-alike negatives** that have no
ripples (brick, setts and slabs, crossings and transverse bars, rumble strips,
plough ridges along the road, picket-fence shadows; :mod:`road_surfaces` says
how the detector should tell each from washboard). Because the families' factor
ranges do not overlap the core's, a family left out of training is truly unseen:
the benchmark and the tests measure each family with a model fitted on all the
others (:mod:`heldout`), not on random frames of the same scenes.

:func:`draw_scenes` draws (family, :class:`scenes.SceneSpec`) pairs of a split:
``"train"`` is every family in its share of the frames (:data:`FAMILIES`), a family
name is that family alone, and ``"heldout"`` is the first model's held-out split
(:data:`HELDOUT_V1`: conditions in the gaps between and beyond the core's ranges,
kept to compare models; some of it now lies inside the families). Frames of a
family are drawn from their own random stream, so a family's frames do not depend
on the others'; frames drawn for evaluation (any split but ``"train"``) never share
a snow surface with training frames. :func:`labelled_windows` renders the specs,
runs the detector's frame QC and road windows on each, and returns every window's
features with the frame's truth and family.

Rendered roads are seen in perspective only, so :func:`paving_texture` adds flat
negatives as well: procedural brick courses (staggered joints), square tiles and
thin sharp lines, either way round (:data:`PAVING`), read as top views and as
frames. The real photos in ``../shared/data/images/textures`` are never trained
on, only tested.

A range is (low, high) drawn uniformly; a list is a choice, of values or of ranges
(one picked at random per frame, then drawn from), or of both. Three keys are not
:class:`scenes.SceneSpec` fields: ``image_size_px`` (a choice of (width, height)
[px]), ``sun_elevation_deg`` (the frame's hour is the afternoon time the sun stands
that high [deg]) and ``yaw_towards_road_deg`` (the camera turns this far towards
the road's centre line [deg], whichever side it stands).
"""

import numpy as np

from corrugation.parallel import ordered_map
from corrugation.pipeline.vision import detect, features, scenes

#: What the road carries besides ripples in the core: tyre tracks, markings,
#: poles, vehicles, falling snow, JPEG and noise.
CLUTTER = {
    "tire_track_count": [0, 2, 4, 6], "tire_track_darkness": (0.1, 0.35),
    "lane_markings": [False, False, True], "pole_distance_m": [None, 8.0, 12.0],
    "vehicle_count": [0, 0, 1], "snowfall_flakes_per_mpx": [0.0, 0.0, 300.0, 800.0],
    "jpeg_quality": [60, 75, 90], "sensor_noise_dn": (1.0, 4.0),
    "ripple_contrast": (0.25, 0.8),
}
#: The core family: spec field -> range or choice (module docstring).
CORE = {
    "image_size_px": [(640, 480), (960, 720), (1280, 960)],
    "camera_height_m": [(3.0, 4.0), (5.0, 6.0)],
    "camera_pitch_deg": [(10.0, 14.0), (18.0, 24.0)],
    "camera_yaw_deg": (-6.0, 6.0), "horizontal_fov_deg": [(50.0, 58.0), (64.0, 70.0)],
    "camera_offset_m": (-1.0, 1.0), "sun_elevation_deg": (8.0, 30.0),
    "day_of_year": (40, 90), "overcast": (0.0, 0.6),
    "ripple_wavelength_m": [(0.2, 0.3), (0.4, 0.55), (0.7, 0.9), (1.1, 1.3)],
    "snow_roughness": (0.3, 0.7), **CLUTTER,
}
#: Summer light and no falling snow, for the families without snow on the road.
_BARE = {"day_of_year": (100, 270), "snowfall_flakes_per_mpx": [0.0]}
#: Ripples of any wavelength of the corrugation band [m].
_ANY_WAVELENGTH = (0.2, 1.5)
#: The scene families: ``factors`` (the fields that define the family: none of its
#: draws of them falls in the core's ranges, so a model fitted without the family
#: never saw them), ``changes`` (fields drawn otherwise than in :data:`CORE`),
#: ``rippled_share`` (share of its frames with ripples; 0 for the look-alike
#: negatives), ``share`` (its share of the training frames) and ``about``.
FAMILIES = {
    "core": {
        "factors": (), "changes": {}, "rippled_share": 0.5, "share": 0.16,
        "about": "roadside cameras 3-6 m over snow, clear late-winter afternoons"},
    "car": {
        "factors": ("camera_height_m", "camera_pitch_deg"),
        "changes": {"camera_height_m": (1.2, 1.8), "camera_pitch_deg": (3.0, 8.0),
                    "horizontal_fov_deg": (70.0, 90.0), "camera_offset_m": (-2.0, 2.0),
                    "camera_yaw_deg": (-3.0, 3.0), "ripple_wavelength_m": _ANY_WAVELENGTH},
        "rippled_share": 0.5, "share": 0.06,
        "about": "a dashboard camera: 1.2-1.8 m high, nearly level, wide lens"},
    "mast": {
        "factors": ("camera_height_m", "camera_pitch_deg"),
        "changes": {"camera_height_m": (8.0, 14.0), "camera_pitch_deg": (28.0, 45.0),
                    "horizontal_fov_deg": (40.0, 60.0),
                    "ripple_wavelength_m": _ANY_WAVELENGTH},
        "rippled_share": 0.5, "share": 0.05,
        "about": "a camera on a mast or gantry, 8-14 m high, looking down steeply"},
    "roadside": {
        "factors": ("camera_offset_m",),
        "changes": {"camera_offset_m": [(-4.5, -3.0), (3.0, 4.5)],
                    "yaw_towards_road_deg": (3.0, 10.0), "camera_height_m": (1.5, 2.5),
                    "camera_pitch_deg": (8.0, 12.0), "ripple_wavelength_m": _ANY_WAVELENGTH},
        "rippled_share": 0.5, "share": 0.05,
        "about": "a photo from the road's edge: 1.5-2.5 m high, 3-4.5 m off its centre,"
                 " turned towards it"},
    "irregular": {
        "factors": ("ripple_irregularity",),
        "changes": {"ripple_irregularity": (0.4, 1.0), "ripple_wavelength_m": _ANY_WAVELENGTH},
        "rippled_share": 0.5, "share": 0.07,
        "about": "washboard as found: crest spacing wandering, crests bent and broken"},
    "gravel": {
        "factors": ("surface_material",),
        "changes": {"surface_material": ["gravel"], **_BARE,
                    "ripple_wavelength_m": _ANY_WAVELENGTH},
        "rippled_share": 0.5, "share": 0.07,
        "about": "a gravel road in summer, grass verges (washboard or smooth)"},
    "dirt": {
        "factors": ("surface_material",),
        "changes": {"surface_material": ["dirt"], **_BARE,
                    "puddle_cover": [0.0, 0.0, (0.03, 0.15)],
                    "ripple_wavelength_m": _ANY_WAVELENGTH},
        "rippled_share": 0.5, "share": 0.06,
        "about": "a dirt road in summer, sometimes with puddles"},
    "low-sun": {
        "factors": ("sun_elevation_deg",),
        "changes": {"sun_elevation_deg": (1.5, 7.0), "overcast": (0.0, 0.3),
                    "ripple_wavelength_m": _ANY_WAVELENGTH},
        "rippled_share": 0.5, "share": 0.06,
        "about": "the sun 1.5-7 degrees high: long shadows, warm dim light"},
    "overcast": {
        "factors": ("overcast",),
        "changes": {"overcast": (0.8, 1.0), "ripple_wavelength_m": _ANY_WAVELENGTH},
        "rippled_share": 0.5, "share": 0.06,
        "about": "a heavy overcast: no shadows, ripples seen only by the dirt in their"
                 " troughs"},
    "shadows": {
        "factors": ("tree_shadow_cover",),
        "changes": {"tree_shadow_cover": (0.15, 0.45), "overcast": (0.0, 0.3),
                    "pole_distance_m": [5.0, 8.0, 12.0, 20.0],
                    "ripple_wavelength_m": _ANY_WAVELENGTH},
        "rippled_share": 0.5, "share": 0.06,
        "about": "hard shadows of bare trees and a pole across the road"},
    "clutter": {
        "factors": ("tire_track_darkness", "puddle_cover"),
        "changes": {"tire_track_count": [4, 6, 8], "tire_track_darkness": (0.35, 0.6),
                    "puddle_cover": (0.03, 0.2), "lane_markings": [True],
                    "vehicle_count": [1, 2], "ripple_wavelength_m": _ANY_WAVELENGTH},
        "rippled_share": 0.5, "share": 0.06,
        "about": "dark tyre tracks, slush puddles, markings and vehicles"},
    "small": {
        "factors": ("image_size_px",),
        "changes": {"image_size_px": [(250, 188), (320, 240)],
                    "ripple_wavelength_m": (0.4, 1.5)},
        "rippled_share": 0.5, "share": 0.05,
        "about": "thumbnails: 250 x 188 and 320 x 240 px"},
    "jpeg": {
        "factors": ("jpeg_quality",),
        "changes": {"jpeg_quality": [10, 15, 20, 25, 30], "sensor_noise_dn": (4.0, 10.0),
                    "ripple_wavelength_m": _ANY_WAVELENGTH},
        "rippled_share": 0.5, "share": 0.05,
        "about": "JPEG quality 10-30 and a noisy sensor"},
    "paving": {
        "factors": ("surface_material",),
        "changes": {"surface_material": ["brick", "setts", "slabs"], **_BARE},
        "rippled_share": 0.0, "share": 0.05,
        "about": "brick, granite setts and concrete slabs (no ripples)"},
    "markings": {
        "factors": ("road_marking",),
        "changes": {"road_marking": ["zebra", "bars"],
                    "surface_material": ["asphalt", "asphalt", "snow"],
                    "snowfall_flakes_per_mpx": [0.0], "tire_track_count": [0, 2]},
        "rippled_share": 0.0, "share": 0.05,
        "about": "zebra crossings and transverse bars, on asphalt or snow (no ripples)"},
    "rumble": {
        "factors": ("rumble_strips",),
        "changes": {"rumble_strips": ["milled", "raised"], "surface_material": ["asphalt"],
                    **_BARE, "tire_track_count": [0, 2]},
        "rippled_share": 0.0, "share": 0.05,
        "about": "milled and raised rumble strips on asphalt (no ripples)"},
    "ridges": {
        "factors": ("plough_ridge_spacing_m",),
        "changes": {"plough_ridge_spacing_m": (0.4, 1.5), "tire_track_count": [0, 2]},
        "rippled_share": 0.0, "share": 0.03,
        "about": "ridges a snow plough left along the road (no ripples)"},
    "fences": {
        "factors": ("fence_post_spacing_m",),
        "changes": {"fence_post_spacing_m": (0.15, 0.6), "sun_elevation_deg": (4.0, 20.0),
                    "overcast": (0.0, 0.2)},
        "rippled_share": 0.0, "share": 0.03,
        "about": "a picket fence's shadows across the road, low sun (no ripples)"},
}
#: The first model's held-out split: every field in the gaps between and beyond
#: the core's ranges (other lighting, cameras, wavelengths and snow).
HELDOUT_V1 = {
    "image_size_px": [(1280, 960)],
    "camera_height_m": [(2.5, 3.0), (4.0, 5.0), (6.0, 7.0)],
    "camera_pitch_deg": [(8.0, 10.0), (14.0, 18.0), (24.0, 28.0)],
    "camera_yaw_deg": [(-10.0, -6.0), (6.0, 10.0)],
    "horizontal_fov_deg": [(45.0, 50.0), (58.0, 64.0), (70.0, 75.0)],
    "camera_offset_m": [(-1.5, -1.0), (1.0, 1.5)], "hour": (11.0, 16.5),
    "day_of_year": [(1, 40), (340, 366)], "overcast": (0.6, 0.9),
    "ripple_wavelength_m": [(0.3, 0.4), (0.55, 0.7), (0.9, 1.1), (1.3, 1.5)],
    "snow_roughness": [(0.1, 0.3), (0.7, 0.9)], **CLUTTER,
}
#: Added to the snow texture seed of frames drawn for evaluation, so that they
#: never share a snow surface with training frames.
EVALUATION_SEED_OFFSET = 1_000_000
#: The afternoon hours searched for a sun elevation [h], and the bisection steps.
AFTERNOON_H = (12.5, 20.0)
ELEVATION_BISECTION_STEPS = 40

#: Procedural paving negatives: share of the frame count, and the ranges of the
#: pattern (course height [px] of a 480 x 640 image, length over height, joint
#: width [px], brick-to-brick brightness spread, grain noise [grey levels]).
PAVING = {"share": 0.25, "size_px": (480, 640), "course_px": (12.0, 48.0),
          "length_ratio": (1.5, 4.0), "joint_px": (1.0, 4.0), "spread": (0.02, 0.12),
          "noise": (2.0, 8.0), "kinds": ("brick", "tiles", "lines")}


def paving_texture(rng):
    """A grey 480 x 640 procedural paving image (brick, tiles or lines), uint8."""
    height, width = PAVING["size_px"]
    kind = PAVING["kinds"][int(rng.integers(len(PAVING["kinds"])))]
    course = rng.uniform(*PAVING["course_px"])
    length = course * rng.uniform(*PAVING["length_ratio"])
    joint = rng.uniform(*PAVING["joint_px"])
    rows, cols = np.mgrid[0:height, 0:width].astype(np.float64)
    rows += rng.uniform(0, course)
    cols += rng.uniform(0, length)
    course_index = np.floor(rows / course)
    if kind == "brick":
        cols = cols + 0.5 * length * (course_index % 2)
    brick_index = np.floor(cols / length) if kind != "lines" else np.zeros_like(cols)
    in_joint = (rows % course < joint)
    if kind != "lines":
        in_joint |= (cols % length < joint)
    ids = (course_index * 7919 + brick_index).astype(np.int64)
    shades = 1.0 + rng.uniform(*PAVING["spread"]) * rng.standard_normal(4096)
    image = 150.0 * shades[ids % 4096]
    image = np.where(in_joint, image * rng.uniform(0.5, 0.85), image)
    image += rng.uniform(*PAVING["noise"]) * rng.standard_normal(image.shape)
    image = np.clip(image, 0, 255).astype(np.uint8)
    if rng.random() < 0.5:
        image = np.ascontiguousarray(np.rot90(image))[:height, :width]
        image = np.pad(image, ((0, height - image.shape[0]), (0, width - image.shape[1])),
                       mode="reflect")
    return image


def paving_windows(n_images, seed):
    """Features of procedural paving images in both modes, all labelled smooth.

    Calibrated windows are the paving image read as a top view of 2.5 cm pixels in
    both sub-bands; uncalibrated ones the detector's default windows of the image.
    """
    rng = np.random.default_rng((seed, 99))
    windows = {"calibrated": [], "uncalibrated": []}
    for _ in range(n_images):
        image = paving_texture(rng)
        for band in detect.sub_bands(detect.ROAD_BAND_M):
            windows["calibrated"].append(features.ripple_features(
                image, pixel_size_m=PAVING_PIXEL_M, band_m=band))
        windows["uncalibrated"] += [f for f, _ in detect.window_features(
            detect.road_windows(image))]
    return windows


#: Ground size of a paving image's pixel when read as a calibrated top view [m].
PAVING_PIXEL_M = 0.025


def draw_scenes(split, n_frames, seed, *, image_size_px=None):
    """Scene specs of a split with their families, drawn deterministically.

    Parameters
    ----------
    split : str
        ``"train"`` (every family in its share), ``"heldout"`` (:data:`HELDOUT_V1`)
        or a family name (:data:`FAMILIES`).
    n_frames : int
        Number of specs.
    seed : int
        Seed of the draw.
    image_size_px : tuple of int, optional
        Frame (width, height) [px] for every spec, instead of the recipe's sizes.

    Returns
    -------
    list of tuple
        (family name, scenes.SceneSpec); the family is ``"heldout"`` for that split.
    """
    if split not in FAMILIES and split not in ("train", "heldout"):
        raise ValueError(f"unknown split {split!r} (known: train, heldout,"
                         f" {', '.join(FAMILIES)})")
    if n_frames < 1:
        raise ValueError("n_frames must be at least 1")
    if split == "train":
        counts = _family_counts(n_frames)
    else:
        counts = {split: n_frames}
    offset = 0 if split == "train" else EVALUATION_SEED_OFFSET
    drawn = []
    for family, count in counts.items():
        if split == "heldout":
            ranges, rippled_share, stream = dict(HELDOUT_V1), 0.5, len(FAMILIES)
        else:
            ranges = {**CORE, **FAMILIES[family]["changes"]}
            rippled_share = FAMILIES[family]["rippled_share"]
            stream = list(FAMILIES).index(family)
        rng = np.random.default_rng((seed, stream, offset))
        drawn += [(family, _draw_spec(rng, ranges, rippled_share, offset, image_size_px))
                  for _ in range(count)]
    return drawn


def scene_specs(split, n_frames, seed, *, image_size_px=None):
    """The specs of :func:`draw_scenes` (same arguments), without their families."""
    return [spec for _, spec in draw_scenes(split, n_frames, seed,
                                            image_size_px=image_size_px)]


def _family_counts(n_frames):
    """Frames per family of a training set of ``n_frames``: shares, largest remainder."""
    shares = np.array([family["share"] for family in FAMILIES.values()])
    exact = n_frames * shares / shares.sum()
    counts = np.floor(exact).astype(int)
    for index in np.argsort(counts - exact)[:n_frames - counts.sum()]:
        counts[index] += 1
    return {name: int(count) for name, count in zip(FAMILIES, counts) if count}


def _draw_spec(rng, ranges, rippled_share, seed_offset, image_size_px):
    """One SceneSpec from a family's ranges (module docstring)."""
    ranges = dict(ranges)
    sizes = ranges.pop("image_size_px")
    size = image_size_px or sizes[int(rng.integers(len(sizes)))]
    elevation = ranges.pop("sun_elevation_deg", None)
    towards = ranges.pop("yaw_towards_road_deg", None)
    values = {name: _draw(rng, value) for name, value in ranges.items()}
    values["day_of_year"] = int(round(values["day_of_year"])) % 366 or 366
    if elevation is not None:
        values["hour"] = afternoon_hour(_draw(rng, elevation), values["day_of_year"])
    if towards is not None:
        values["camera_yaw_deg"] = -float(np.sign(values["camera_offset_m"])) * _draw(
            rng, towards)
    if rng.random() >= rippled_share:
        values["ripple_wavelength_m"] = None
    values["ripple_phase_rad"] = float(rng.uniform(0, 2 * np.pi))
    return scenes.SceneSpec(
        image_width_px=int(size[0]), image_height_px=int(size[1]),
        snow_texture_seed=seed_offset + int(rng.integers(0, 1_000_000)),
        seed=int(rng.integers(0, 2 ** 31)), **values)


def afternoon_hour(elevation_deg, day_of_year):
    """The afternoon local time [h] at which the sun stands ``elevation_deg`` high.

    Bisection between :data:`AFTERNOON_H` (the sun sinks through the afternoon), at
    the toll gate's position (:mod:`scenes`' defaults).

    Parameters
    ----------
    elevation_deg : float
        Solar elevation [deg], below the day's noon elevation.
    day_of_year : int
        Day of the year [-].

    Returns
    -------
    float
        Local clock time [h].
    """
    low, high = AFTERNOON_H
    for _ in range(ELEVATION_BISECTION_STEPS):
        middle = 0.5 * (low + high)
        if scenes.solar_position(middle, day_of_year)[0] > elevation_deg:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


def labelled_windows(specs, *, workers=None, progress=None, paving=True, paving_seed=0,
                     families=None):
    """Render specs and measure their road windows in both modes.

    Parameters
    ----------
    specs : sequence of scenes.SceneSpec
        The frames to render.
    workers : int, optional
        Processes; default the number of CPUs.
    progress : callable, optional
        Called with (done, total) after each frame.
    paving : bool
        Add :func:`paving_windows` negatives (:data:`PAVING` share of the frames).
    paving_seed : int
        Seed of the paving images.
    families : sequence of str, optional
        The family of each spec (:func:`draw_scenes`), kept with its windows.

    Returns
    -------
    dict
        ``samples``: mode -> (list of feature dicts, list of bool labels), one entry
        per window of a frame that passed QC (calibrated windows of a rippled frame
        only when its wavelength lies in the window's sub-band); ``groups``: mode ->
        the family of each of those windows (``"paving-flat"`` for
        :func:`paving_windows`, None for frames given no family); ``frames``: per frame a
        dict with ``spec`` (the SceneSpec), ``family``, ``ripple_present``,
        ``ripple_wavelength_m`` and, per mode, ``qc_ok`` and the window features.
    """
    specs = list(specs)
    families = [None] * len(specs) if families is None else list(families)
    # Rendering is partly Python-bound: processes, not threads.
    frames = ordered_map(_measure, specs, workers=workers, progress=progress,
                         processes=True)
    samples = {mode: ([], []) for mode in ("calibrated", "uncalibrated")}
    groups = {mode: [] for mode in samples}
    for frame, family in zip(frames, families):
        frame["family"] = family
        for mode in samples:
            for window in frame[mode]["windows"]:
                if mode == "calibrated" and frame["ripple_present"] and not (
                        _band_m(window)[0] <= frame["ripple_wavelength_m"]
                        <= _band_m(window)[1]):
                    # A sub-band window of a frame whose ripples lie outside it shows
                    # at best a harmonic: neither a rippled nor a smooth example.
                    continue
                samples[mode][0].append(window)
                samples[mode][1].append(frame["ripple_present"])
                groups[mode].append(family)
    if paving:
        for mode, windows in paving_windows(max(1, round(PAVING["share"] * len(specs))),
                                            paving_seed).items():
            samples[mode][0].extend(windows)
            samples[mode][1].extend([False] * len(windows))
            groups[mode].extend(["paving-flat"] * len(windows))
    return {"samples": samples, "frames": frames, "groups": groups}


def _band_m(features):
    """The band [m] a calibrated window's features were measured in."""
    pixel_size_m = features["wavelength_m"] / features["wavelength_px"]
    return tuple(v * pixel_size_m for v in features["band_px"])


def photo_windows(photos, *, workers=None, progress=None):
    """Measure labelled photos (a road office's own frames) for training.

    Parameters
    ----------
    photos : sequence of tuple
        (path, ripple_present, calibration or None) per photo.
    workers : int, optional
        Processes; default the number of CPUs.
    progress : callable, optional
        Called with (done, total).

    Returns
    -------
    dict
        ``samples``: mode -> (feature dicts, labels): uncalibrated windows of every
        photo that passes QC, calibrated ones of those with a calibration (its
        sub-band windows, as for rendered frames without the truth's wavelength:
        all labelled with the photo's label); ``skipped``: list of (path, reason)
        for photos unreadable or failing QC.
    """
    measured = measure_photos(photos, workers=workers, progress=progress)
    samples = {mode: ([], []) for mode in ("calibrated", "uncalibrated")}
    skipped = []
    for (path, label, _), result in zip(photos, measured):
        if isinstance(result, str):
            skipped.append((str(path), result))
            continue
        for mode, windows in result.items():
            samples[mode][0].extend(windows)
            samples[mode][1].extend([bool(label)] * len(windows))
    return {"samples": samples, "skipped": skipped}


def measure_photos(photos, *, workers=None, progress=None):
    """Window features of labelled photos, photo by photo.

    Parameters
    ----------
    photos : sequence of tuple
        (path, ripple_present, calibration or None) per photo.
    workers : int, optional
        Processes; default the number of CPUs.
    progress : callable, optional
        Called with (done, total).

    Returns
    -------
    list
        Per photo, in order: a dict mode -> list of window features (the
        uncalibrated mode always, the calibrated one with a calibration), or the
        reason (str) the photo is skipped: unreadable or failing QC.
    """
    photos = list(photos)
    return ordered_map(_measure_photo, photos, workers=workers, progress=progress,
                       processes=len(photos) > 1)


def _measure_photo(photo):
    """Window features of one labelled photo per mode, or the reason it is skipped."""
    path, _, calibration = photo
    result = {}
    for mode, mode_calibration in (("uncalibrated", None), ("calibrated", calibration)):
        if mode == "calibrated" and calibration is None:
            continue
        try:
            gray, reduction = detect.read_grey(path, mode_calibration)
        except ValueError as exc:
            return f"unreadable: {exc}"
        measured = detect.measure_frame(gray, mode_calibration, scale_to_input=reduction)
        if measured["reason"] is not None:
            return measured["reason"]
        result[mode] = [f for f, _ in measured["windows"]]
    return result


def truth_calibration(truth):
    """The exact calibration of a rendered frame's camera."""
    from corrugation.pipeline.vision.calibration import CameraCalibration

    spec = truth.spec
    return CameraCalibration(
        image_points_px=truth.image_points, road_points_m=truth.road_points_m,
        road_polygon_px=truth.road_polygon, travel_direction=truth.travel_direction,
        image_size_px=(spec.image_width_px, spec.image_height_px))


def recipe(split, n_frames, seed):
    """The recipe of a rendered set, as written to a model file."""
    if split == "train":
        counts = _family_counts(n_frames)
        families = {name: {**FAMILIES[name], "frames": counts.get(name, 0)}
                    for name in FAMILIES}
        ranges = {"core": CORE, "families": families}
    elif split == "heldout":
        ranges = HELDOUT_V1
    else:
        ranges = {"core": CORE, "families": {split: FAMILIES[split]}}
    return {"renderer": "corrugation.pipeline.vision.scenes", "split": split,
            "frames": n_frames, "seed": seed, "ranges": ranges,
            "paving": {"images": max(1, round(PAVING["share"] * n_frames)),
                       "seed": seed, "pixel_m": PAVING_PIXEL_M,
                       **{k: v for k, v in PAVING.items() if k != "share"}}}


def _measure(spec):
    """Render one spec and measure its windows in both modes, as the detector would."""
    # render_scene has already put the frame through the spec's JPEG round trip.
    image, truth = scenes.render_scene(spec)
    result = {"spec": spec, "ripple_present": truth.ripple_present,
              "ripple_wavelength_m": truth.ripple_wavelength_m}
    for mode, calibration in (("calibrated", truth_calibration(truth)),
                              ("uncalibrated", None)):
        measured = detect.measure_frame(image, calibration)
        quality = measured["quality"]
        result[mode] = {"qc_ok": quality.ok, "reason": quality.reason,
                        "windows": [f for f, _ in measured["windows"]]}
    return result


def _draw(rng, value):
    """One draw from a range, a list of ranges, or a choice (module docstring)."""
    if isinstance(value, tuple):
        low, high = value
        return float(rng.uniform(low, high))
    choice = value[int(rng.integers(len(value)))]
    if isinstance(choice, tuple):
        # A list may mix ranges and values: [0.0, (0.03, 0.15)].
        return _draw(rng, choice)
    return choice.item() if hasattr(choice, "item") else choice

