"""Ripple detection on one frame: QC, road view, features, presence and wavelength.

:func:`analyze_frame` is the whole per-frame chain, :func:`analyze_path` and
:func:`analyze_paths` run it on image files (decoded at reduced size, in parallel).

1. The frame is reduced to at most :data:`WORKING_LONG_SIDE_PX` on its long side
   (a JPEG is decoded at that size directly: DCT scaling costs less than a full
   decode) and checked by :func:`frame_qc.assess_frame` on its road region. A frame
   that fails gets ``frame_ok`` False, the check's reason, and no ripple verdict.
2. The road is resampled into a **road view** whose rows run along the travel
   direction, row 0 nearest the camera:

   - *calibrated* (a :class:`~calibration.CameraCalibration`): metric top views of
     the resolvable part of the road region (:func:`calibration.top_view`), one per
     sub-band of the corrugation band (long waves are resolvable farther away than
     short ones); the best-scoring sub-band decides; wavelengths in metres;
   - *uncalibrated*: the default road region, the trapezoid
     :data:`frame_qc.DEFAULT_ROAD_POLYGON` of a camera looking along a road, is
     warped onto a rectangle. The trapezoid's sides stand for the road's parallel
     edges, so the warp is a top view up to an unknown scale along the road, if
     the road converges like the trapezoid does. It rarely does exactly, so the
     scale still drifts along the view: it is analysed in overlapping windows
     (:data:`UNCALIBRATED_WINDOWS`) short enough for the drift within one to stay
     small; the score is the windows' mean, the wavelength the best window's.
3. :func:`features.ripple_features` measures each window, the presence model
   (:mod:`presence`) turns the features into ``ripple_score`` in [0, 1] and
   ``ripple_present``.
4. ``wavelength_px`` is the crest spacing in the input frame's pixels, at the
   centre of the analysed window, measured along the road's image; ``wavelength_m``
   the crest spacing on the road (calibrated frames only).
"""

import functools
import math

import cv2
import numpy as np

from corrugation.parallel import ordered_map
from corrugation.pipeline.vision import calibration as calib
from corrugation.pipeline.vision import features as feat
from corrugation.pipeline.vision import decoding, frame_qc, presence

#: Uncalibrated frames are reduced by a power of two to no less than this long side
#: [px]: the default road view (:data:`UNCALIBRATED_VIEW_PX`) needs no more.
WORKING_LONG_SIDE_PX = 640
#: Calibrated frames are reduced by the largest power of two (down to
#: :data:`MIN_WORKING_LONG_SIDE_PX`) that still resolves this much road for the
#: band's shortest wave, or as much as the full frame resolves [m]: 4 waves of the
#: longest default wavelength, 30 of the shortest. A 4 m high camera with a 60 degree
#: lens at 1280 x 960 is read at half size (8 m resolvable); a high camera looking
#: far down the road needs the full frame.
MIN_RESOLVABLE_LENGTH_M = 6.0
#: Smallest long side a frame is reduced to [px].
MIN_WORKING_LONG_SIDE_PX = 320
#: Reductions a JPEG can be decoded at by DCT scaling.
REDUCTIONS = (8, 4, 2, 1)
#: Default corrugation band on roads [m]: the brief's 0.2-1.5 m.
ROAD_BAND_M = (0.2, 1.5)
#: Calibrated sub-bands overlap by this factor on each side of the band's geometric
#: middle (0.2-1.5 m: 0.2-0.71 m and 0.42-1.5 m) [-].
SUB_BAND_OVERLAP = 1.3
#: Size (columns across, rows along) of the uncalibrated road view [px].
UNCALIBRATED_VIEW_PX = (192, 256)
#: The default road region must be at least this tall in the frame [px]: 80 rows
#: (a frame at least 179 px tall, so a 250 x 188 thumbnail is read) still hold the
#: near-half window's 3 waves of the longest band wavelength at 13 frame rows each.
UNCALIBRATED_MIN_ROWS_PX = 80
#: Shortest wave an uncalibrated window's band reaches, in frame rows [px]: below
#: 2.5 rows a wave is not resolved (Nyquist: 2), so in a small frame, where the view
#: enlarges the rows, the band starts at this many frame rows instead of at 1/50
#: of the window.
MIN_FRAME_WAVELENGTH_PX = 2.5
#: Uncalibrated analysis windows as (start, end) fractions of the road view's length,
#: from the near end: the near half, the middle and the whole view.
UNCALIBRATED_WINDOWS = ((0.0, 0.5), (0.25, 0.75), (0.0, 1.0))
#: From this many files analyze_paths uses processes instead of threads.
PROCESS_POOL_MIN_FRAMES = 8
#: OpenCV's flags for a grey decode at each reduction.
_REDUCED_GREY = {1: cv2.IMREAD_GRAYSCALE, 2: cv2.IMREAD_REDUCED_GRAYSCALE_2,
                 4: cv2.IMREAD_REDUCED_GRAYSCALE_4, 8: cv2.IMREAD_REDUCED_GRAYSCALE_8}


def analyze_frame(image, calibration=None, *, model=None, band_m=ROAD_BAND_M,
                  scale_to_input=1.0):
    """Detect ripples on one frame.

    Parameters
    ----------
    image : numpy.ndarray
        The frame, uint8 grey (H, W) or BGR (H, W, 3).
    calibration : calibration.CameraCalibration, optional
        The camera's calibration; without it the uncalibrated analysis is used.
    model : presence.PresenceModel, optional
        Presence model; default :func:`presence.default_model`.
    band_m : tuple of float
        Corrugation band (shortest, longest wavelength) [m] (calibrated frames).
    scale_to_input : float
        Size of the original frame over ``image``'s (2 for a half-size decode), so
        that ``wavelength_px`` and ``region_px`` are in the original's pixels [-].

    Returns
    -------
    dict
        ``frame_ok``, ``reason``, ``ripple_present``, ``ripple_score``,
        ``wavelength_px`` [px], ``wavelength_m`` [m] (None when uncalibrated or
        when the frame fails QC), ``calibrated``, ``features`` (the deciding
        window's :func:`features.ripple_features`, None when not analysed),
        ``qc`` (:class:`frame_qc.FrameQuality` metrics) and ``region_px`` (the
        analysed window's outline in the original frame [px], a list of (x, y)).
    """
    model = presence.default_model() if model is None else model
    measured = measure_frame(image, calibration, band_m=band_m,
                             scale_to_input=scale_to_input)
    result = _result(calibration, measured["reason"] is None, measured["reason"],
                     measured["quality"].metrics)
    if measured["reason"] is not None:
        return result
    scale = measured["scale"]
    mode = "calibrated" if calibration is not None else "uncalibrated"
    score, best = frame_score(model, [f for f, _ in measured["windows"]], mode)
    features, window = measured["windows"][best]
    lam = features["wavelength_px"]
    result.update(
        ripple_score=score, ripple_present=bool(score >= model.threshold(mode)),
        features=features,
        wavelength_m=features["wavelength_m"],
        wavelength_px=float(lam * window["frame_px_per_view_px"] * scale),
        region_px=[(float(x * scale), float(y * scale)) for x, y in window["outline"]])
    return result


def frame_score(model, window_features, mode):
    """A frame's ripple score from its windows' features, and the deciding window.

    Calibrated windows are different sub-bands, rival hypotheses: the best one
    decides. Uncalibrated windows are overlapping looks at the same band: their
    mean, so one window's chance texture does not decide alone (the best one still
    gives the wavelength).

    Parameters
    ----------
    model : presence.PresenceModel
        The presence model.
    window_features : sequence of dict
        :func:`features.ripple_features` of each window (at least one).
    mode : {"calibrated", "uncalibrated"}
        The analysis mode.

    Returns
    -------
    tuple
        (score [0-1], index of the best-scoring window).
    """
    scores = [model.score(features, mode) for features in window_features]
    best = int(np.argmax(scores))
    return (scores[best] if mode == "calibrated" else float(np.mean(scores))), best


def measure_frame(image, calibration=None, *, band_m=ROAD_BAND_M, scale_to_input=1.0):
    """Everything before the presence model: working size, QC, road windows, features.

    Parameters
    ----------
    image, calibration, band_m, scale_to_input
        As for :func:`analyze_frame`.

    Returns
    -------
    dict
        ``quality`` (:class:`frame_qc.FrameQuality`), ``reason`` (None, or why the
        frame is not analysed: its QC failure or an unanalysable road), ``windows``
        (:func:`window_features` of :func:`road_windows`, empty with a reason) and
        ``scale`` (original-frame pixels per working pixel [-]).
    """
    image = np.asarray(image)
    original = (round(image.shape[1] * scale_to_input), round(image.shape[0] * scale_to_input))
    reduction = working_reduction(original, calibration, band_m)
    gray = working_grey(image, (round(original[0] / reduction), round(original[1] / reduction)))
    height, width = gray.shape
    road_mask = (None if calibration is None
                 else calibrated_road_mask(calibration, (width, height)))
    quality = frame_qc.assess_frame(gray, road_mask)
    measured = {"quality": quality, "reason": quality.reason, "windows": [],
                "scale": original[0] / width}
    if quality.ok:
        try:
            measured["windows"] = window_features(road_windows(gray, calibration, band_m))
        except ValueError as exc:
            measured["reason"] = f"road not analysable: {exc}"
    return measured


def sub_bands(band_m):
    """The calibrated sub-bands of a band [m]: split at its geometric middle.

    Longer waves stay resolvable much farther down the road than the shortest, so
    the short waves are read on a near top view and the long ones on a coarser one
    reaching as far as they are resolvable; the two overlap by
    :data:`SUB_BAND_OVERLAP` on each side of the middle.
    """
    lo, hi = band_m
    middle = math.sqrt(lo * hi)
    return [(lo, min(hi, middle * SUB_BAND_OVERLAP)), (max(lo, middle / SUB_BAND_OVERLAP), hi)]


def road_windows(gray, calibration=None, band_m=ROAD_BAND_M):
    """The analysis windows of a working-size grey frame (module docstring, step 2).

    Parameters
    ----------
    gray : numpy.ndarray
        Grey uint8 frame at working size.
    calibration : calibration.CameraCalibration, optional
        The camera's calibration.
    band_m : tuple of float
        Corrugation band [m] (calibrated frames).

    Returns
    -------
    list of dict
        Per window: ``image`` and ``mask`` (the road view), ``band`` (the keyword
        arguments of :func:`features.ripple_features`), ``frame_px_per_view_px`` and
        ``outline`` (the window in the frame [px]).

    Raises
    ------
    ValueError
        If the calibrated road region has no resolvable part.
    """
    if calibration is not None:
        return _calibrated_windows(gray, calibration, band_m)
    return _uncalibrated_windows(gray)


def window_features(windows):
    """(features, window) of each window of :func:`road_windows`."""
    return [(feat.ripple_features(window["image"], mask=window["mask"], **window["band"]),
             window) for window in windows]


def working_reduction(image_size_px, calibration=None, band_m=ROAD_BAND_M):
    """By how much a frame is reduced for the analysis (a power of two).

    Parameters
    ----------
    image_size_px : tuple of int
        (width, height) of the original frame [px].
    calibration : calibration.CameraCalibration, optional
        The camera's calibration; see :data:`MIN_RESOLVABLE_LENGTH_M`.
    band_m : tuple of float
        Corrugation band [m].

    Returns
    -------
    int
        1, 2, 4 or 8.
    """
    return _working_reduction(tuple(int(v) for v in image_size_px), calibration,
                              tuple(float(v) for v in band_m))


@functools.lru_cache(maxsize=64)
def _working_reduction(image_size_px, calibration, band_m):
    """:func:`working_reduction`, cached: a camera's frames share it."""
    long_side = max(image_size_px)
    if calibration is None:
        return next((r for r in REDUCTIONS if long_side / r >= WORKING_LONG_SIDE_PX), 1)
    candidates = [r for r in REDUCTIONS if long_side / r >= MIN_WORKING_LONG_SIDE_PX] or [1]

    def resolvable(reduction):
        size = (image_size_px[0] / reduction, image_size_px[1] / reduction)
        _, near, far = calib.road_extent_m(calibration, size, band_m[0])
        return far - near

    needed = min(MIN_RESOLVABLE_LENGTH_M, resolvable(1))
    return next((r for r in candidates if resolvable(r) >= needed - 1e-9), 1)


def read_grey(path, calibration=None, band_m=ROAD_BAND_M):
    """Decode an image file as grey, reduced by DCT scaling as the analysis allows.

    Parameters
    ----------
    path : str or pathlib.Path
        An image file (JPEG, PNG, TIFF, BMP, WebP, ... what
        :func:`decoding.read_image` sizes and OpenCV reads).
    calibration : calibration.CameraCalibration, optional
        The camera's calibration: the reduction is :func:`working_reduction`'s.
    band_m : tuple of float
        Corrugation band [m].

    Returns
    -------
    tuple
        (grey uint8 image, reduction factor [-]).

    Raises
    ------
    ValueError
        If the file is not a regular file within the size budget, is empty or not
        a readable image, or its header declares more pixels than
        :data:`decoding.MAX_DECODED_PIXELS`.
    """
    reduction = 1

    def reduced(name, size):
        nonlocal reduction
        if name == "JPEG":
            reduction = working_reduction(size, calibration, band_m)
        return _REDUCED_GREY[reduction]

    gray, _, _ = decoding.read_image(path, cv2.IMREAD_GRAYSCALE, reduce=reduced)
    return gray, float(reduction)


def analyze_path(path, calibration=None, *, model=None, band_m=ROAD_BAND_M):
    """:func:`analyze_frame` on an image file; an unreadable file is a failed frame.

    Parameters
    ----------
    path : str or pathlib.Path
        The image file.
    calibration, model, band_m
        As for :func:`analyze_frame`.

    Returns
    -------
    dict
        ``path`` (as given, a string) then :func:`analyze_frame`'s keys; for an
        unreadable file ``frame_ok`` is False and ``reason`` says why.
    """
    try:
        gray, reduction = read_grey(path, calibration, band_m)
    except ValueError as exc:
        return {"path": str(path), **_result(calibration, False, f"unreadable: {exc}", {})}
    result = analyze_frame(gray, calibration, model=model, band_m=band_m,
                           scale_to_input=reduction)
    return {"path": str(path), **result}


def analyze_paths(paths, calibration=None, *, model=None, band_m=ROAD_BAND_M,
                  workers=None, progress=None):
    """:func:`analyze_path` on many files in parallel, results in input order.

    From :data:`PROCESS_POOL_MIN_FRAMES` files on a process pool, below on threads.

    Parameters
    ----------
    paths : sequence of str or pathlib.Path
        The image files.
    calibration, model, band_m
        As for :func:`analyze_frame`.
    workers : int, optional
        Processes or threads; default the number of CPUs.
    progress : callable, optional
        Called with (done, total) after each frame.

    Returns
    -------
    list of dict
    """
    paths = [str(path) for path in paths]
    model = presence.default_model() if model is None else model
    # The analysis is many small NumPy steps that hold the GIL between OpenCV calls:
    # threads barely scale, processes do. The shared pool is started once per
    # process (parallel.process_pool); each call pickles the model and calibration
    # per chunk, worth it from a few frames per worker.
    task = functools.partial(analyze_path, calibration=calibration, model=model,
                             band_m=band_m)
    return ordered_map(task, paths, workers=workers, progress=progress,
                       processes=len(paths) >= PROCESS_POOL_MIN_FRAMES)


def _result(calibration, frame_ok, reason, qc):
    """An :func:`analyze_frame` result without a ripple verdict (yet)."""
    return {"frame_ok": frame_ok, "reason": reason, "ripple_present": None,
            "ripple_score": None, "wavelength_px": None, "wavelength_m": None,
            "calibrated": calibration is not None, "features": None, "qc": qc,
            "region_px": None}


def working_grey(image, size_px=None):
    """The frame as grey uint8, reduced (area averaging) to ``size_px`` (w, h) if smaller.

    Without ``size_px`` the uncalibrated :func:`working_reduction` is used.
    """
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise TypeError(f"the frame must be uint8, got {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    elif image.ndim != 2:
        raise ValueError(f"the frame must be grey (H, W) or BGR (H, W, 3), got {image.shape}")
    height, width = image.shape
    if size_px is None:
        reduction = working_reduction((width, height))
        size_px = (round(width / reduction), round(height / reduction))
    if size_px[0] < width:
        image = cv2.resize(image, (max(1, size_px[0]), max(1, size_px[1])),
                           interpolation=cv2.INTER_AREA)
    return image


@functools.lru_cache(maxsize=16)
def calibrated_road_mask(calibration, size):
    """The calibration's road polygon as a read-only bool mask of a frame size."""
    mask = np.zeros(size[::-1], np.uint8)
    cv2.fillPoly(mask, [np.round(calibration.polygon_px(size)).astype(np.int32)], 1)
    mask = mask.astype(bool)
    mask.flags.writeable = False
    return mask


def _calibrated_windows(gray, calibration, band_m):
    """Analysis windows of a calibrated frame: a top view per :func:`sub_bands` band."""
    windows = []
    for sub_band in sub_bands(band_m):
        try:
            view = calib.top_view(gray, calibration, shortest_wavelength_m=sub_band[0])
        except ValueError:
            continue
        rows = np.flatnonzero(view.mask.any(axis=1))
        cols = np.flatnonzero(view.mask.any(axis=0))
        if rows.size < feat.MIN_REGION_PX or cols.size < feat.MIN_REGION_PX:
            continue
        centre = (0.5 * (cols[0] + cols[-1]), 0.5 * (rows[0] + rows[-1]))
        corners = [(cols[0], rows[0]), (cols[-1], rows[0]), (cols[-1], rows[-1]),
                   (cols[0], rows[-1])]
        windows.append({"image": view.image, "mask": view.mask,
                        "band": {"pixel_size_m": view.pixel_size_m, "band_m": sub_band},
                        "frame_px_per_view_px": _along_gain(view.top_to_image, *centre),
                        "outline": _map(view.top_to_image, corners)})
    if not windows:
        raise ValueError("no part of the road region is resolvable at this frame size")
    return windows


def _uncalibrated_windows(gray):
    """Windows of the default road region warped onto a rectangle (module docstring)."""
    height, width = gray.shape
    trapezoid = np.array([(x * (width - 1), y * (height - 1))
                          for x, y in frame_qc.DEFAULT_ROAD_POLYGON], np.float32)
    rows = float(np.ptp(trapezoid[:, 1]))
    if rows < UNCALIBRATED_MIN_ROWS_PX:
        # Upsampling a few rows into the road view would invent detail.
        raise ValueError(f"the default road region is {rows:.0f} px tall in this"
                         f" {width}x{height} frame, fewer than {UNCALIBRATED_MIN_ROWS_PX}")
    n_cols, n_rows = UNCALIBRATED_VIEW_PX
    # The polygon runs clockwise from the top left: far left, far right, near right,
    # near left. Row 0 of the view is the near edge.
    view_corners = np.array([(0, n_rows - 1), (n_cols - 1, n_rows - 1), (n_cols - 1, 0),
                             (0, 0)], np.float32)
    view_to_image = cv2.getPerspectiveTransform(view_corners, trapezoid)
    view = cv2.warpPerspective(gray.astype(np.float32), view_to_image, (n_cols, n_rows),
                               flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_REPLICATE)
    # View rows per frame row, on average over the region.
    enlargement = n_rows / rows
    windows = []
    for start, end in UNCALIBRATED_WINDOWS:
        first, last = round(start * n_rows), round(end * n_rows)
        corners = [(0, first), (n_cols - 1, first), (n_cols - 1, last - 1), (0, last - 1)]
        shortest = MIN_FRAME_WAVELENGTH_PX * enlargement
        default = max(feat.MIN_WAVELENGTH_PX, feat.BAND_FRACTION_OF_LENGTH[0] * (last - first))
        band = ({} if shortest <= default else
                {"band_px": (shortest, feat.BAND_FRACTION_OF_LENGTH[1] * (last - first))})
        windows.append({
            "image": view[first:last], "mask": None, "band": band,
            "frame_px_per_view_px": _along_gain(view_to_image, 0.5 * (n_cols - 1),
                                                0.5 * (first + last - 1)),
            "outline": _map(view_to_image, corners)})
    return windows


def _along_gain(view_to_image, col, row):
    """Frame pixels per view pixel along the view's rows at (col, row) [-]."""
    return float(calib.along_road_px_per_m(view_to_image, np.array(col), np.array(row)))


def _map(homography, points):
    """Points mapped by a homography, as a list of (x, y) floats."""
    mapped = cv2.perspectiveTransform(np.asarray(points, np.float64)[None], homography)[0]
    return [(float(x), float(y)) for x, y in mapped]
