"""Quality control of a time-lapse road frame: can its road region be read for ripples?

:func:`assess_frame` runs five checks on the road region of a frame, in this order,
and the first one that fails gives the reason, in plain words with the number and
the limit (``"too dark: mean luminance 12 < 35"``):

1. **Too dark** (night, a dead lamp): mean luminance of the road region below
   ``min_mean_luminance`` (:data:`MIN_MEAN_LUMINANCE`). Ripples are read from
   shading, which a dark frame does not have above the sensor noise.
2. **Overexposed or glare** (low sun on ice, headlights): the share of road pixels
   whose luminance reaches ``saturation_level`` (:data:`SATURATION_LEVEL`) exceeds
   ``max_saturated_fraction`` (:data:`MAX_SATURATED_FRACTION`). Clipped pixels have
   no shading left.
3. **Low contrast** (fog, falling snow, a frosted dome): RMS contrast, the standard
   deviation of the road region's luminance over its mean, below
   ``min_rms_contrast`` (:data:`MIN_RMS_CONTRAST`). Dividing by the mean makes it
   independent of exposure; fog adds airlight, which raises the mean and flattens
   the variations, so the ratio drops.
4. **Blurred or snow on the lens**: variance of the Laplacian of the road region
   below ``min_laplacian_variance`` (:data:`MIN_LAPLACIAN_VARIANCE`). The variance
   of the Laplacian measures the fine detail left (Pech-Pacheco et al. 2000). To make
   it independent of the image size and exposure, the frame is first reduced (area
   averaging) to :data:`REFERENCE_LONG_SIDE_PX` on its long side when larger (a larger
   frame of the same scene has less detail per pixel; smaller frames are measured as
   they are, since enlarging adds no detail), and the luminance is scaled to a mean
   of :data:`REFERENCE_MEAN` grey levels.
5. **Occluded** (a vehicle, a snow plough, a person, a deep shadow): the largest
   connected area inside the road mask that stands out from the road surface covers
   more than ``max_occluded_fraction`` (:data:`MAX_OCCLUDED_FRACTION`) of it. A pixel
   stands out when, after a light blur (:data:`OCCLUSION_BLUR_PX`), its luminance is
   more than ``occlusion_brightness`` (:data:`OCCLUSION_BRIGHTNESS`) away from the
   road's median, relative to it (a dark car on snow), or when it lies where strong
   edges are dense (:data:`OCCLUSION_EDGE_GRADIENT`, :data:`OCCLUSION_EDGE_DENSITY`:
   the outline, windows and wheels of a vehicle the colour of the snow); the blob is
   closed and opened (:data:`OCCLUSION_MORPHOLOGY_PX`) before it is measured, all at
   half the reference size (:data:`OCCLUSION_REDUCTION`). Limits of this heuristic:
   a shadow deeper than the brightness limit reads as an occluder, a vehicle of the
   snow's brightness with few edges (a white van seen from above) is missed, a patch
   of bare dark asphalt reads as an occluder, and strongly textured pavement (brick,
   sharp tyre ruts) reads as dense edges. Painted lines narrower than the opening
   (:data:`OCCLUSION_MORPHOLOGY_PX`) are dropped by it.

All the measured numbers are reported in ``metrics`` whatever the outcome, so the
thresholds can be calibrated on a camera's history. The defaults below are starting
values from synthetic frames and the scikit-image textures; calibrate them per camera.

The road region is ``road_mask`` or, without one, :func:`default_road_mask`: the
trapezoid :data:`DEFAULT_ROAD_POLYGON`, the lower central part of a frame from a
roadside camera looking along the road (perspective narrows the road upwards; the
bottom 5 % is left out, where the camera's housing and time stamps often are).
"""

import functools
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

#: Below this mean luminance of the road region the frame is too dark [grey level].
#: A rough guide, not yet measured on this project's cameras: a snowy road by day is
#: 120-220, under street lights 40-80, unlit at night 0-20. The synthetic night
#: frame of the tests (8 % of the day's light) has 13, the day frame 169.
MIN_MEAN_LUMINANCE = 35.0
#: A pixel whose luminance is at least this is saturated [grey level]: JPEG rounding
#: keeps truly clipped pixels a few levels below 255.
SATURATION_LEVEL = 250
#: Above this share of saturated road pixels the frame is overexposed: sunlit fresh
#: snow clips a few per cent; glare or a wrong exposure clips large areas.
MAX_SATURATED_FRACTION = 0.10
#: Below this RMS contrast (standard deviation / mean of the road's luminance) the
#: frame is too flat to read (fog). Snowy roads are low-contrast by nature; the
#: synthetic road frame of the tests has 0.11, the same in a fog of 80 % airlight 0.019.
MIN_RMS_CONTRAST = 0.04
#: Below this variance of the Laplacian (3 x 3 aperture, reference size and mean
#: luminance) the frame is blurred [grey level^2]. The sharp synthetic road frame of
#: the tests gives 300, the same blurred by a Gaussian of 1 px 9 and of 2 px 2; the
#: real scikit-image textures give 190 (brick) to 6,500 (grass) sharp and 13-22 after
#: a 2-px blur. Rendered snow roads (scenes.py, the training recipe's ranges) are
#: smoother still: 3.8-26,000 sharp (median about 30; the smooth ones are fresh
#: snow under flat light), 0.4-2.5 after a 2-px blur. An absolute level cannot part
#: a smooth sharp road from a blurred textured one, so the limit only catches frames
#: with almost no fine detail left; the limit of 100 often quoted for general photos
#: would reject most snow. Sensor noise of standard deviation s alone gives about
#: 20 s^2, so noisy cameras need a higher limit: calibrate it on a camera's history.
MIN_LAPLACIAN_VARIANCE = 3.0
#: Frames larger than this on their long side are reduced to it for the blur and
#: occlusion checks [px].
REFERENCE_LONG_SIDE_PX = 640
#: Luminance mean the blur check scales the road region to [grey level].
REFERENCE_MEAN = 128.0
#: Relative luminance difference from the road's median beyond which a pixel stands
#: out: a dark car on snow is 50-90 % darker; snow ripples' shading is 5-20 %.
OCCLUSION_BRIGHTNESS = 0.40
#: Gradient of the relative luminance above which an edge is strong [1/px] (after the
#: blur, at the occlusion size): a car's outline is about 0.2-0.6; ripples' shading
#: stays below about 0.1.
OCCLUSION_EDGE_GRADIENT = 0.20
#: Share of strong-edge pixels in a window of :data:`OCCLUSION_EDGE_WINDOW_PX` above
#: which the window is "dense with edges".
OCCLUSION_EDGE_DENSITY = 0.20
#: The occlusion check runs on the reference-size frame reduced by this factor: a
#: blob worth a tenth of the road is tens of pixels across even then, and the check
#: costs a quarter (it is the slowest of the five). Its sizes below are in pixels of
#: that reduced frame, and its gradient in 1/px of it.
OCCLUSION_REDUCTION = 2
#: Side of the edge-density window [px], at the occlusion size.
OCCLUSION_EDGE_WINDOW_PX = 7
#: Sigma of the blur before the occlusion tests, against snow grain [px].
OCCLUSION_BLUR_PX = 1.0
#: Side of the closing (fills a vehicle's uniform panels between its edges) and of the
#: opening (drops specks and thin painted lines) [px].
OCCLUSION_MORPHOLOGY_PX = 5
#: Above this share of the road region covered by one occluding blob the frame fails.
MAX_OCCLUDED_FRACTION = 0.10
#: Histogram bins per grey level of the road's median luminance (occlusion check).
MEDIAN_BINS_PER_LEVEL = 16
#: Margin kept around the road's bounding box, in pixels of the reference size
#: [px]: more than the reach of the checks' filters (blur, Sobel, edge window and
#: morphology, about 24 px there).
CROP_MARGIN_PX = 32
#: Default road region: a trapezoid, corners as (x, y) fractions of the frame's width
#: and height, clockwise from the top left.
DEFAULT_ROAD_POLYGON = ((0.35, 0.50), (0.65, 0.50), (0.90, 0.95), (0.10, 0.95))


@dataclass(frozen=True)
class FrameQuality:
    """The verdict on a frame.

    Attributes
    ----------
    ok : bool
        Whether every check passed.
    reason : str or None
        The first failing check in plain words, with the number and the limit.
    metrics : dict of str to float
        ``mean_luminance`` [grey level], ``saturated_fraction``, ``rms_contrast``,
        ``laplacian_variance`` [grey level^2], ``occluded_fraction`` and
        ``road_pixels`` (the road region's size at the reference scale [px]).
    """

    ok: bool
    reason: str | None
    metrics: dict = field(default_factory=dict)


def default_road_mask(height, width):
    """The default road region of a frame: :data:`DEFAULT_ROAD_POLYGON`.

    Parameters
    ----------
    height, width : int
        Frame size [px].

    Returns
    -------
    numpy.ndarray
        Boolean mask, True on the road.
    """
    corners = np.array([(x * (width - 1), y * (height - 1)) for x, y in DEFAULT_ROAD_POLYGON])
    mask = np.zeros((height, width), np.uint8)
    cv2.fillPoly(mask, [np.round(corners).astype(np.int32)], 1)
    return mask.astype(bool)


@functools.lru_cache(maxsize=8)
def _default_road_mask(height, width):
    """:func:`default_road_mask`, cached and read-only: most frames share a size."""
    mask = default_road_mask(height, width)
    mask.flags.writeable = False
    return mask


def assess_frame(image, road_mask=None, *, min_mean_luminance=MIN_MEAN_LUMINANCE,
                 saturation_level=SATURATION_LEVEL,
                 max_saturated_fraction=MAX_SATURATED_FRACTION,
                 min_rms_contrast=MIN_RMS_CONTRAST,
                 min_laplacian_variance=MIN_LAPLACIAN_VARIANCE,
                 occlusion_brightness=OCCLUSION_BRIGHTNESS,
                 occlusion_edge_gradient=OCCLUSION_EDGE_GRADIENT,
                 occlusion_edge_density=OCCLUSION_EDGE_DENSITY,
                 max_occluded_fraction=MAX_OCCLUDED_FRACTION):
    """Check whether a frame's road region can be read for ripples.

    Parameters
    ----------
    image : numpy.ndarray
        The frame, uint8, grey (H, W) or BGR (H, W, 3).
    road_mask : numpy.ndarray, optional
        Road pixels (non-zero), shape (H, W). Default :func:`default_road_mask`.
    min_mean_luminance : float
        Darkest acceptable mean luminance of the road [grey level].
    saturation_level : int
        Luminance from which a pixel counts as saturated [grey level].
    max_saturated_fraction : float
        Largest acceptable share of saturated road pixels.
    min_rms_contrast : float
        Lowest acceptable RMS contrast (standard deviation / mean) of the road.
    min_laplacian_variance : float
        Lowest acceptable variance of the Laplacian of the road, at the reference size
        and mean [grey level^2].
    occlusion_brightness : float
        Relative difference from the road's median luminance beyond which a pixel
        stands out.
    occlusion_edge_gradient : float
        Relative luminance gradient of a strong edge [1/px], at the occlusion size.
    occlusion_edge_density : float
        Share of strong-edge pixels from which a neighbourhood stands out.
    max_occluded_fraction : float
        Largest acceptable share of the road covered by one standing-out blob.

    Returns
    -------
    FrameQuality

    Raises
    ------
    TypeError
        If the frame is not uint8.
    ValueError
        On a bad shape or an empty road mask.
    """
    luminance, road = _luminance_and_road(image, road_mask)
    scale = REFERENCE_LONG_SIDE_PX / max(luminance.shape)
    luminance, road = _crop_to_road(luminance, road, math.ceil(CROP_MARGIN_PX / min(scale, 1.0)))
    road_u8 = road.view(np.uint8)
    # cv2.meanStdDev sums in double precision over the mask, without a copy.
    mean, std = (float(v[0, 0]) for v in cv2.meanStdDev(luminance, mask=road_u8))
    saturated = cv2.countNonZero((luminance >= saturation_level).view(np.uint8) & road_u8)
    metrics = {
        "mean_luminance": mean,
        "saturated_fraction": saturated / float(cv2.countNonZero(road_u8)),
        "rms_contrast": std / mean if mean > 0 else 0.0,
    }

    small, small_road = _reference_size(luminance, road, scale)
    metrics["laplacian_variance"] = _laplacian_variance(small, small_road)
    metrics["occluded_fraction"] = _occluded_fraction(
        *_reduce(small.astype(np.float32), small_road, OCCLUSION_REDUCTION),
        occlusion_brightness, occlusion_edge_gradient, occlusion_edge_density)
    metrics["road_pixels"] = cv2.countNonZero(small_road.view(np.uint8))

    checks = (
        (metrics["mean_luminance"] < min_mean_luminance,
         f"too dark: mean luminance {mean:.0f} < {min_mean_luminance:g}"),
        (metrics["saturated_fraction"] > max_saturated_fraction,
         f"overexposed or glare: {metrics['saturated_fraction']:.0%} of the road pixels"
         f" saturated (>= {saturation_level}) > {max_saturated_fraction:.0%}"),
        (metrics["rms_contrast"] < min_rms_contrast,
         f"low contrast (fog?): RMS contrast {metrics['rms_contrast']:.3f}"
         f" < {min_rms_contrast:.3f}"),
        (metrics["laplacian_variance"] < min_laplacian_variance,
         f"blurred or snow on the lens: Laplacian variance"
         f" {metrics['laplacian_variance']:.3g} < {min_laplacian_variance:g}"),
        (metrics["occluded_fraction"] > max_occluded_fraction,
         f"road occluded: an object covers {metrics['occluded_fraction']:.0%} of the"
         f" road region > {max_occluded_fraction:.0%}"),
    )
    for failed, reason in checks:
        if failed:
            return FrameQuality(ok=False, reason=reason, metrics=metrics)
    return FrameQuality(ok=True, reason=None, metrics=metrics)


def _luminance_and_road(image, road_mask):
    """Grey luminance (uint8) and the boolean road mask, validated."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise TypeError(f"the frame must be uint8, got {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 3:
        luminance = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    elif image.ndim == 2:
        luminance = image
    else:
        raise ValueError(f"the frame must be grey (H, W) or BGR (H, W, 3), got {image.shape}")
    if road_mask is None:
        road = _default_road_mask(*luminance.shape)
    else:
        road = np.asarray(road_mask)
        road = road if road.dtype == bool else road != 0
        if road.shape != luminance.shape:
            raise ValueError(f"road_mask shape {road.shape} differs from the frame's"
                             f" {luminance.shape}")
    if not road.any():
        raise ValueError("the road mask selects no pixel")
    return luminance, road


def _crop_to_road(luminance, road, margin):
    """Luminance and mask cropped to the road's bounding box plus ``margin`` [px].

    The checks only read road pixels; the margin (more than the filters' reach)
    keeps their neighbourhoods, so cropping changes little but the cost.
    """
    x, y, w, h = cv2.boundingRect(road.view(np.uint8))
    rows = slice(max(0, y - margin), min(road.shape[0], y + h + margin))
    cols = slice(max(0, x - margin), min(road.shape[1], x + w + margin))
    return luminance[rows, cols], road[rows, cols]


def _reference_size(luminance, road, scale):
    """Luminance (uint8) and road mask reduced by ``scale`` when it is below 1."""
    height, width = luminance.shape
    if scale >= 1.0:
        return luminance, road
    small, small_road = _resized(luminance, road, (max(1, round(width * scale)),
                                                   max(1, round(height * scale))))
    if not small_road.any():
        raise ValueError("the road mask vanishes at the reference size")
    return small, small_road


def _reduce(luminance, road, factor):
    """Luminance and road mask reduced by an integer factor (the inputs if it vanishes)."""
    height, width = luminance.shape
    small, small_road = _resized(luminance, road, (max(1, width // factor),
                                                   max(1, height // factor)))
    return (small, small_road) if small_road.any() else (luminance, road)


def _resized(luminance, road, size):
    """Luminance by area averaging and the road mask by nearest pixel, at ``size`` (w, h)."""
    small = cv2.resize(luminance, size, interpolation=cv2.INTER_AREA)
    return small, cv2.resize(road.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0


def _laplacian_variance(luminance, road):
    """Variance of the 3 x 3 Laplacian over the road, luminance scaled to REFERENCE_MEAN."""
    road_u8 = road.view(np.uint8)
    mean = cv2.mean(luminance, mask=road_u8)[0]
    if mean <= 0:
        return 0.0
    # The Laplacian is linear: scaling its variance by (REFERENCE_MEAN / mean)^2 is
    # scaling the luminance first, without the image-sized product. Of uint8 grey
    # it is an exact int16.
    laplacian = cv2.Laplacian(luminance, cv2.CV_16S if luminance.dtype == np.uint8
                              else cv2.CV_32F, ksize=1)
    std = cv2.meanStdDev(laplacian, mask=road_u8)[1][0, 0]
    return float((std * REFERENCE_MEAN / mean) ** 2)


def _median(values, mask):
    """Median of ``values`` [0, 255] under ``mask``, to 1/16 grey level (histogram)."""
    bins = 256 * MEDIAN_BINS_PER_LEVEL
    histogram = cv2.calcHist([values.astype(np.float32, copy=False)], [0], mask.view(np.uint8),
                             [bins], [0, 256]).ravel()
    cumulative = np.cumsum(histogram)
    if cumulative[-1] == 0:
        return 0.0
    index = int(np.searchsorted(cumulative, 0.5 * cumulative[-1]))
    return (index + 0.5) / MEDIAN_BINS_PER_LEVEL


def _occluded_fraction(luminance, road, brightness, edge_gradient, edge_density):
    """Share of the road covered by its largest standing-out blob (module docstring, check 5)."""
    median = _median(luminance, road)
    if median <= 0:
        # A black road has no surface to stand out from; the darkness check reports it.
        return 0.0
    # Relative to the median: |blurred / median - 1| > brightness, and the Sobel
    # gradients of blurred / median, without the image-sized division.
    blurred = cv2.GaussianBlur(luminance, (0, 0), OCCLUSION_BLUR_PX)
    far = cv2.absdiff(blurred, median) > brightness * median
    # Sobel's 3 x 3 kernel sums to 8 x the derivative; 1/8 gives units of 1/px.
    gx = cv2.Sobel(blurred, cv2.CV_32F, 1, 0, ksize=3, scale=0.125 / median)
    gy = cv2.Sobel(blurred, cv2.CV_32F, 0, 1, ksize=3, scale=0.125 / median)
    strong = (cv2.magnitude(gx, gy) > edge_gradient).astype(np.float32)
    dense = cv2.boxFilter(strong, -1, (OCCLUSION_EDGE_WINDOW_PX,) * 2) > edge_density
    blob = ((far | dense) & road).view(np.uint8)
    if not cv2.countNonZero(blob):
        return 0.0
    kernel = np.ones((OCCLUSION_MORPHOLOGY_PX,) * 2, np.uint8)
    blob = cv2.morphologyEx(cv2.morphologyEx(blob, cv2.MORPH_CLOSE, kernel),
                            cv2.MORPH_OPEN, kernel) & road.view(np.uint8)
    n_labels, _, stats, _ = cv2.connectedComponentsWithStats(blob, connectivity=8)
    if n_labels <= 1:
        return 0.0
    return float(stats[1:, cv2.CC_STAT_AREA].max()) / float(cv2.countNonZero(road.view(np.uint8)))
