"""Ripple features of a road region: is there washboard corrugation, and how long are the waves?

Washboard corrugation shows in a photo as smooth bright/dark bands ACROSS the road,
repeating ALONG it at a wavelength of about 0.2-1.5 m. :func:`ripple_features`
measures that on a grey region seen from above or in a roughly rectified view, where
the travel direction is an image axis (``travel_axis=0``: rows run along the road, the
default). :func:`ripple_score` turns the features into a number in [0, 1] with a
transparent heuristic, :func:`looks_like_ripples` into a yes/no.

Preprocessing
-------------
Illumination is flattened first: the region is divided by a large Gaussian blur of
itself (sigma = :data:`FLATTEN_SIGMA_PER_WAVELENGTH` x the longest wavelength of the
band, a normalised convolution when a mask is given) and 1 is subtracted. A shadow or
a change of exposure multiplies the snow's brightness, so the division removes a
brightness gradient, a vehicle's shadow and a uniform brightness scale (all features
are invariant to it), and the blur is too wide to contain the ripples themselves.
What the division cannot remove is the hard edge of a shadow: a single one has no
narrow spectral peak and does not repeat, but the hard shadows of trees over much
of the road, puddles and paint spread enough energy to drown a ripple train's
peak. So pixels far darker (:data:`DARK_OUTLIER`: shadows, water) or brighter
(:data:`BRIGHT_OUTLIER`: paint, glare, sunlit snowbank) than the illumination
around them, which carry no ripple shading, are left out as a mask leaves out the
verge (grown by a few pixels, so their edges go too), and the region is flattened
again on the rest; a few passes (:data:`OUTLIER_PASSES`), since the illumination
estimated without them shows the next ones, as long as :data:`MIN_KEPT_SHARE` of
the region is left. Ripple shading is within about +-15 % of the mean (the table
below: contrasts of 0.02-0.2), a shadow 40-70 % below it.

The along-road spectrum
-----------------------
The region is cut into strips along the road, as wide as the band's shortest
wavelength; each strip is averaged across its width into a profile along
the road, and the profiles' Hann-windowed, zero-padded power spectra are averaged.
Averaging across a narrow strip keeps the snow's grain out of the profile while a
crest slanted by up to about 15 degrees stays in phase over the strip; averaging
power rather than profiles keeps such a slanted ripple (whose phase drifts across the
road) instead of cancelling it. From that spectrum ``P(f)`` [px^2, f in cycles/px]:

``wavelength_px``, ``wavelength_m``
    1 / the frequency of the dominant peak: of the local maxima of ``P`` in the
    corrugation band (the :data:`MAX_PEAK_CANDIDATES` highest), the one standing
    highest above its background (``peak_to_background`` below), so a narrow ripple
    peak wins over the broad low-frequency hump of a shadow or an uneven surface;
    a narrow subharmonic of it as strong is preferred (:data:`SUBHARMONIC_POWER`:
    thin lines' harmonics stand as high as their fundamental); refined by a parabola through the log power at the peak; metres only with
    ``pixel_size_m``.
    It is the period along the road: wavelength / cos(slant) for slanted crests.
``band_energy``
    Share of the spectral energy (DC excluded) that lies in the band. Flattening has
    already removed the illumination, so this mostly tells a region whose texture is
    at corrugation scales from one dominated by fine grain; a weak cue.
``peak_to_background``
    ``P`` at the peak over the median of ``P`` within an octave of it (f0/2 to 2 f0),
    the Hann main lobe (+-2 bins) excluded. A ripple train gives a peak as narrow as
    the window allows, tens to thousands of times its surroundings; random snow, gravel
    or grass give a few; a single dark band (a vehicle's or pole's shadow across the
    road) gives a hump as wide as the octave, so the ratio stays low as well.
``autocorrelation``
    Height of the profiles' normalised autocorrelation (Wiener-Khinchin from ``P``,
    corrected for the window) at its highest point within +-25 % of the dominant
    lag: near 1 for a regular ripple train, near 0 for random texture and for a single
    shadow band, which does not repeat.
``harmonicity``
    Energy in windows around the 2nd and 3rd harmonics of the peak relative to the
    energy in the window around the peak (window half-width: the main lobe plus
    :data:`HARMONIC_SPREAD` x k x f0, so smeared harmonics of an irregular pattern are
    caught too). Snow ripples are smooth, near sinusoidal: below about 0.1 (0.4 for a
    saw-tooth). Thin sharp lines (mortar joints, lane markings, tiles' grout) put as
    much energy in the harmonics as in the peak or more: 1.2 for the rotated brick,
    1.8 for 3-px lines. Random texture also reads high (its energy is spread
    everywhere), which is consistent with "not ripples".
    Harmonics above 0.5 cycle/px are not counted; 0 when none is measurable.
``strip_agreement``
    Share of the strips whose own spectrum has the dominant peak at least
    :data:`STRIP_PEAK_RATIO` times above its own octave background (every 8th bin,
    the independent ones). Ripples cross the whole road, so most strips see them
    even when each sees them faintly; a chance peak of the mean spectrum is in few
    (about 6 % of the strips of random texture).
``crest_coherence``
    Whether neighbouring strips see the same crests: the magnitude of the sum of
    the normalised cross products of adjacent strips' spectra at the peak,
    ``|sum S_i S*_{i+1}| / sum |S_i S_{i+1}|``. A crest crossing the road keeps its
    phase from strip to strip (a slanted one steps it by the same amount, which the
    sum keeps), so ripples give 0.95-1, bent or broken crests 0.6-0.99; strips of
    random texture, gravel or grass have unrelated phases and give about 0.4-0.7
    (at the noise level of the 20-40 strips). It does not tell ripples from other
    rigid transverse patterns (bars, rumble strips), which are coherent too.
``train_extent``
    Share of the window's length (its middle 80 %, sampled at
    :data:`EXTENT_SAMPLES` points) over which the dominant wave's envelope stands
    at least :data:`EXTENT_LEVEL` of its highest: the strips' spectra within
    :data:`EXTENT_HALF_BAND` independent bins of the peak are turned back into the
    wave's local amplitude along the road (a demodulation, by a small matrix
    product), summed over the strips and divided by the Hann taper. Washboard
    covers the stretch it forms on (0.8-1); a group of rumble strips or painted
    bars, a single crossing or a chance peak of texture covers a part (0.3-0.6).
``ripple_contrast``
    Amplitude of the dominant wave in relative brightness [-] (0.05: crests 5 %
    brighter, troughs 5 % darker than the mean): from the energy in the window
    around the peak by Parseval's theorem, ``sqrt(4 E / (nfft sum(w^2)))``. It grows
    with the ripples' height (their slopes shade more), under a given light; the day
    timeline reads the growth of the ripples from it.
``ripple_count``
    Region length along the road / wavelength: fewer than about 3 waves is no train.

The 2-D spectrum
----------------
The flattened region (Hann x Hann window) is Fourier transformed and its power is
read in the annulus of the corrugation band. This is the summed energy of a bank of
Gabor filters tuned to every wavelength and direction of the band, without filtering
the image many times.

``orientation_ratio``
    Energy of wave vectors within :data:`ALONG_SECTOR_DEG` of the travel axis (crests
    ACROSS the road, as ripples are) over the energy within the same angle of the
    cross axis (crests ALONG the road: tyre tracks, ruts, a windrow's edge). Isotropic
    snow, gravel and grass give about 1, ripples several, tyre tracks about 0.1.
``cross_periodicity``
    Periodicity in any other direction than the dominant one: the 2-D power is
    whitened (divided by the geometric mean of its ring of equal wavelength) and
    smoothed over 3 x 3 bins; the dominant peak is the highest one within
    :data:`ALONG_SECTOR_DEG` of the travel axis, and the value is the highest whitened
    level outside a cone of :data:`DOMINANT_CONE_DEG` (and outside the window's main
    lobe) around the line through that peak, where its harmonics lie. A ripple field,
    straight or slanted, has all its energy on that line, so the value is the noise
    level (6-9); a brick wall or tiles are periodic in two directions, and the
    staggered joints put strong peaks off that line (46 for the rotated brick, 575 as
    is). Regular tyre tracks also read high: periodic across the road.
``wave_angle_deg``
    Angle of the dominant 2-D peak's wave vector from the travel axis [deg]: the crests'
    slant from the across-road direction.

Measured values
---------------
480 x 640 regions, default band (9.6-160 px); synthetic cases as in the tests
(sinusoidal bands of amplitude 14 on a mean of 150, snow blobs of std 8 and grain of
std 6, a 0.6-1.3 brightness gradient), real textures from scikit-image (512 x 512):

===========================  ======  =====  ======  =====  ====  ======  =====
case                         p2b     acf    orient  cross  harm  band_E  score
===========================  ======  =====  ======  =====  ====  ======  =====
ripples 12-96 px             62-336  0.71   6.4     8.8    <0.1  0.94    1.00
ripples 150 px               79      0.74   6.2     8.9    0.17  0.68    0.96
ripples 40 px, 4 % contrast  15      0.34   2.0     8.9    0.33  0.86    0.65
snow only                    1.5     0.03   1.0     8.8    1.7   0.79    0
tyre tracks                  1.5     0.03   0.10    387    1.7   0.79    0
pole shadow (8 rows)         1.2     -0.02  14      8.4    1.7   0.85    0
shadow band (60 rows)        4.5     0.21   72      8.1    0.38  0.57    0
thin lines every 40 px       14      0.75   4.7     8.3    1.8   0.63    0
smooth tiles (two waves)     74      0.50   6.3     256    0.08  0.95    0
brick                        1.6     0.32   0.23    575    1.3   0.56    0
brick rotated 90 degrees     9.0     0.26   4.3     46     1.2   0.79    0
gravel                       1.4     0.00   1.2     6.1    1.7   0.82    0
grass                        1.9     0.01   1.0     6.9    1.1   0.69    0
===========================  ======  =====  ======  =====  ====  ======  =====

Limits: the travel direction must be within about 15-20 degrees of the given axis; a
region needs at least :data:`MIN_RIPPLES` waves along it. Regular tyre tracks on a
corrugated road read as cross periodicity and veto the ripples; a large hard-edged
shadow over ripples spreads energy in every direction and lowers the orientation
ratio (frame QC's occlusion check is meant to drop such frames). A zebra crossing is
a square wave across the road (weak harmonics: 1/9) and reads as ripples: mask it
out. The score is a transparent stand-in for a classifier trained on labelled frames.
"""

import functools
import math
import typing

import cv2
import numba
import numpy as np
import scipy.fft

#: Default band in pixels when uncalibrated, as fractions of the region's length
#: along the road: from 1/50 (shorter waves are a few pixels in a typical 480-row
#: region, at the noise scale) to 1/3 (at least 3 waves must fit in the region).
BAND_FRACTION_OF_LENGTH = (1.0 / 50.0, 1.0 / 3.0)
#: The band never goes below this wavelength [px]: shorter is grain and aliasing.
MIN_WAVELENGTH_PX = 4.0
#: The band never goes above region length / this: fewer waves are no train.
MIN_RIPPLES = 2.0
#: Smallest region side [px]: enough for a few of the shortest waves.
MIN_REGION_PX = 32
#: Illumination blur sigma as a multiple of the band's longest wavelength: a
#: sinusoid of that wavelength keeps exp(-2 pi^2 0.5^2) = 0.7 % in the blur, so the
#: blur holds the lighting and not the ripples.
FLATTEN_SIGMA_PER_WAVELENGTH = 0.5
#: The profile FFT is zero-padded to this multiple of the region length (then to a
#: power of 2) so the parabolic peak refinement is accurate to well under 1 %.
PADDING_FACTOR = 8
#: A strip agrees with the dominant peak when its own power there is at least this
#: many times its own octave background (a random spectrum: exp(-4 ln 2) = 6 %).
STRIP_PEAK_RATIO = 4.0
#: Largest number of spectral local maxima (the strongest) tried as the dominant peak.
MAX_PEAK_CANDIDATES = 12
#: A subharmonic (f/2 ... f/MAX_SUBHARMONIC) of the best peak is taken as the
#: fundamental when it has at least SUBHARMONIC_POWER of the peak's power and stands
#: at least SUBHARMONIC_RATIO as high above its background: 3-px lines every 40 px
#: give 1.3 and 0.32 for the fundamental against the 4th harmonic, a shadow's broad
#: hump under a ripple peak below 0.05 for the ratio.
SUBHARMONIC_POWER = 0.5
SUBHARMONIC_RATIO = 0.2
MAX_SUBHARMONIC = 4
#: Half-angle of the "along" and "across" sectors of the 2-D spectrum [deg].
ALONG_SECTOR_DEG = 30.0
#: Half-angle of the cone around the dominant direction left out of the cross
#: periodicity [deg]: the spread of a slightly curved or fanned ripple field.
DOMINANT_CONE_DEG = 15.0
#: Half-width of the Hann window's main lobe [bins of 1/length].
MAIN_LOBE_BINS = 2.0
#: Relative spread of the k-th harmonic window (k x this x f0 on each side).
HARMONIC_SPREAD = 0.05
#: Outliers of the flattened region left out of the analysis (module docstring,
#: "Preprocessing"): darker than the illumination by this share [-] (tree and pole
#: shadows under sun are 40-70 % darker, ripple troughs at most about 15 %) ...
DARK_OUTLIER = 0.25
#: ... or brighter by this share [-] (white paint on asphalt: several times; ripple
#: crests at most about 15 %, sunlit snowbanks 20-30 % above the road's snow).
BRIGHT_OUTLIER = 0.5
#: The outliers are found on the flattened region blurred by this much [px].
#: Passes of leaving outliers out and flattening again [-].
OUTLIER_PASSES = 3
#: Outliers are left out only when they are at least this share of the region [-]
#: (scattered pixels beyond the limits are grain or noise) ...
MIN_OUTLIER_SHARE = 0.01
#: ... and only while at least this share of the region remains [-].
MIN_KEPT_SHARE = 0.4
#: Outliers are grown by this square [px] so that their soft edges go as well.
OUTLIER_GROWTH_PX = 5
#: Train extent: independent spectral bins kept on each side of the peak [-] (the
#: envelope then resolves a tenth of the window), samples along the window [-],
#: the share of the highest envelope that counts as standing [-], and the share of
#: the window left out at each end, where the Hann taper leaves no signal [-].
EXTENT_HALF_BAND = 5
EXTENT_SAMPLES = 32
EXTENT_LEVEL = 0.25
EXTENT_MARGIN = 0.1
#: Ratio of successive ring radii when whitening the 2-D spectrum.
RING_RATIO = 1.1

#: Score terms: feature -> (low, high, weight, kind). A "cue" term rises linearly from
#: 0 at ``low`` to 1 at ``high``; a "veto" term falls from 1 at ``low`` to 0 at
#: ``high``; the features in :data:`LOG_FEATURES` are compared in log10. The score is
#: the weighted geometric mean of the terms (weights sum to 1), so one cue at 0 or one
#: full veto gives 0: every piece of evidence must be there, and the weights say how
#: much a partial one costs. The limits sit between the values measured on 480 x 640
#: regions (default band; the numbers in the module docstring's table):
#:
#: - peak_to_background 5 -> 30: random texture 1.3-1.9, brick 1.6-9, a shadow band
#:   4.5, ripples 60-340 (15 for faint ripples of 4 % contrast);
#: - autocorrelation 0.15 -> 0.45: random texture and a pole's shadow below 0.05, a
#:   wide shadow band 0.21, brick 0.26-0.32, ripples 0.71-0.73;
#: - orientation_ratio 1.5 -> 4: isotropic texture 0.8-1.2, ripples 6-7;
#: - band_energy 0.3 -> 0.6 and ripple_count 2.5 -> 4: weak cues, low weights;
#: - harmonicity veto 0.5 -> 1: sinusoids below 0.1, a saw-tooth 0.4, thin lines 1.8,
#:   rotated brick 1.2;
#: - cross_periodicity veto 15 -> 40: ripples and random texture 6-9, brick 46-575.
SCORE_TERMS = {
    "peak_to_background": (5.0, 30.0, 0.20, "cue"),
    "autocorrelation": (0.15, 0.45, 0.20, "cue"),
    "orientation_ratio": (1.5, 4.0, 0.20, "cue"),
    "band_energy": (0.3, 0.6, 0.05, "cue"),
    "ripple_count": (2.5, 4.0, 0.05, "cue"),
    "harmonicity": (0.5, 1.0, 0.15, "veto"),
    "cross_periodicity": (15.0, 40.0, 0.15, "veto"),
}
#: Features whose score terms are compared on a log10 scale.
LOG_FEATURES = ("peak_to_background", "orientation_ratio", "cross_periodicity")


def ripple_features(gray, *, pixel_size_m=None, band_m=(0.2, 1.5), band_px=None,
                    travel_axis=0, mask=None):
    """Measure washboard-ripple features of a road region.

    Parameters
    ----------
    gray : numpy.ndarray
        The region, 2-D grey (uint8, uint16 or float), rectified so that the travel
        direction is ``travel_axis``.
    pixel_size_m : float, optional
        Ground size of one pixel along the road [m/px]. Without it the features are
        in pixels and ``wavelength_m`` is None.
    band_m : tuple of float
        Corrugation band (shortest, longest wavelength) [m]; used with ``pixel_size_m``.
    band_px : tuple of float, optional
        Corrugation band [px] when uncalibrated. Default: 1/50 to 1/3 of the region's
        length along the road (:data:`BAND_FRACTION_OF_LENGTH`), at least
        :data:`MIN_WAVELENGTH_PX`.
    travel_axis : {0, 1}
        Image axis along the road: 0 (rows run along the road) or 1 (columns do).
    mask : numpy.ndarray, optional
        Road pixels (non-zero) of the region, same shape as ``gray``; the features are
        computed on its bounding box with the other pixels given no weight.

    Returns
    -------
    dict
        ``band_energy``, ``peak_to_background``, ``wavelength_px`` [px],
        ``wavelength_m`` [m] or None, ``autocorrelation``, ``orientation_ratio``,
        ``cross_periodicity``, ``harmonicity``, ``strip_agreement``,
        ``crest_coherence``, ``train_extent``, ``ripple_contrast``,
        ``ripple_count``, ``wave_angle_deg`` [deg], ``band_px`` (the band used
        [px]), ``length_px`` (the region's length along the road [px]) and
        ``kept_share`` (the share of the region's pixels left after the outliers
        [-]); see the module docstring.

    Raises
    ------
    ValueError
        On a bad shape, axis, band or mask, or a region too short for the band.
    """
    image, weight = _region(gray, mask, travel_axis)
    n_rows, n_cols = image.shape
    lam_lo, lam_hi = _band(n_rows, pixel_size_m, band_m, band_px)
    region = weight
    sigma = FLATTEN_SIGMA_PER_WAVELENGTH * lam_hi
    plain = _flatten(image, region, sigma)
    flat, weight = _without_outliers(image, region, plain, sigma)

    along = _along_road(flat, weight, lam_lo, lam_hi,
                        plain=None if weight is region else (plain, region))
    plane = _plane(flat, weight, lam_lo, lam_hi)
    wavelength = along["wavelength_px"]
    return {
        "band_energy": along["band_energy"],
        "peak_to_background": along["peak_to_background"],
        "wavelength_px": wavelength,
        "wavelength_m": None if pixel_size_m is None else wavelength * pixel_size_m,
        "autocorrelation": along["autocorrelation"],
        "orientation_ratio": plane["orientation_ratio"],
        "cross_periodicity": plane["cross_periodicity"],
        "harmonicity": along["harmonicity"],
        "strip_agreement": along["strip_agreement"],
        "crest_coherence": along["crest_coherence"],
        "train_extent": along["train_extent"],
        "ripple_contrast": along["ripple_contrast"],
        "ripple_count": n_rows / wavelength,
        "wave_angle_deg": plane["wave_angle_deg"],
        "band_px": (lam_lo, lam_hi),
        "length_px": n_rows,
        "kept_share": float(weight.sum()) / float(region.sum()),
    }


def ripple_score(features, terms=None):
    """Combine ripple features into a score: 1 is surely ripples, 0 surely not.

    Parameters
    ----------
    features : dict
        The result of :func:`ripple_features`.
    terms : dict, optional
        Score terms, feature -> (low, high, weight, "cue" or "veto"); default
        :data:`SCORE_TERMS` (its docstring gives the rule).

    Returns
    -------
    float
        The weighted geometric mean of the terms, in [0, 1].
    """
    terms = SCORE_TERMS if terms is None else terms
    total_weight = sum(weight for _, _, weight, _ in terms.values())
    log_score = 0.0
    for name, (low, high, weight, kind) in terms.items():
        value = features[name]
        if name in LOG_FEATURES:
            value, low, high = (math.log10(max(v, 1e-12)) for v in (value, low, high))
        term = min(max((value - low) / (high - low), 0.0), 1.0)
        if kind == "veto":
            term = 1.0 - term
        if term == 0.0:
            return 0.0
        log_score += weight * math.log(term)
    return math.exp(log_score / total_weight)


def looks_like_ripples(features, threshold=0.5):
    """Whether the features look like washboard ripples.

    Parameters
    ----------
    features : dict
        The result of :func:`ripple_features`.
    threshold : float
        Lowest :func:`ripple_score` taken as ripples.

    Returns
    -------
    bool
    """
    return ripple_score(features) >= threshold


def _region(gray, mask, travel_axis):
    """The region as float32 with rows along the road, cropped to the mask, and its weights."""
    image = np.asarray(gray)
    if image.ndim != 2:
        raise ValueError(f"gray must be a 2-D grey image, got shape {image.shape}"
                         " (convert BGR with cv2.cvtColor first)")
    if travel_axis not in (0, 1):
        raise ValueError(f"travel_axis must be 0 or 1, got {travel_axis!r}")
    if mask is None:
        weight = np.ones(image.shape, np.float32)
    else:
        mask = np.asarray(mask)
        if mask.shape != image.shape:
            raise ValueError(f"mask shape {mask.shape} differs from the image's {image.shape}")
        weight = (mask != 0).astype(np.float32)
        if not weight.any():
            raise ValueError("mask selects no pixel")
    image = image.astype(np.float32)
    if travel_axis == 1:
        image, weight = image.T, weight.T
    rows = np.flatnonzero(weight.any(axis=1))
    cols = np.flatnonzero(weight.any(axis=0))
    box = np.s_[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    image, weight = np.ascontiguousarray(image[box]), np.ascontiguousarray(weight[box])
    if min(image.shape) < MIN_REGION_PX:
        raise ValueError(f"the region ({image.shape[0]} x {image.shape[1]} px along x across"
                         f" the road) is smaller than {MIN_REGION_PX} px")
    return image, weight


def _band(n_rows, pixel_size_m, band_m, band_px):
    """The corrugation band (shortest, longest wavelength) [px], clipped to the region."""
    if pixel_size_m is not None:
        if band_px is not None:
            raise ValueError("give band_m with pixel_size_m, or band_px without it, not both")
        if pixel_size_m <= 0:
            raise ValueError(f"pixel_size_m must be positive, got {pixel_size_m}")
        lam_lo, lam_hi = band_m[0] / pixel_size_m, band_m[1] / pixel_size_m
    elif band_px is not None:
        lam_lo, lam_hi = band_px
    else:
        lam_lo = max(MIN_WAVELENGTH_PX, BAND_FRACTION_OF_LENGTH[0] * n_rows)
        lam_hi = BAND_FRACTION_OF_LENGTH[1] * n_rows
    lam_lo = max(float(lam_lo), MIN_WAVELENGTH_PX)
    lam_hi = min(float(lam_hi), n_rows / MIN_RIPPLES)
    if not lam_lo < lam_hi:
        raise ValueError(f"the band [{lam_lo:.1f}, {lam_hi:.1f}] px is empty for a region"
                         f" {n_rows} px long (it needs {MIN_RIPPLES:g} waves of at least"
                         f" {MIN_WAVELENGTH_PX:g} px)")
    return lam_lo, lam_hi


def _smooth_large(image, sigma):
    """Gaussian blur of a large sigma [px], computed on a downsampled copy for speed.

    Downsampling by sigma/3 keeps the blur at 3 coarse pixels, which still removes
    what the area averaging aliases; the result is interpolated back to full size.
    """
    factor = max(1, int(sigma / 3.0))
    n_rows, n_cols = image.shape
    small = cv2.resize(image, (max(1, round(n_cols / factor)), max(1, round(n_rows / factor))),
                       interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), sigma / factor, borderType=cv2.BORDER_REFLECT)
    return cv2.resize(small, (n_cols, n_rows), interpolation=cv2.INTER_LINEAR)


def _flatten(image, weight, sigma):
    """Relative brightness ``image / illumination - 1`` (0 off the mask), sigma [px]."""
    if weight.all():
        illumination = _smooth_large(image, sigma)
    else:
        # Normalised convolution: off-mask pixels neither count nor darken the blur.
        illumination = _smooth_large(image * weight, sigma) / np.maximum(
            _smooth_large(weight, sigma), 1e-6)
    # A floor proportional to the mean keeps the division finite on black pixels
    # without breaking the invariance to a brightness scale.
    floor = 1e-3 * float(image[weight > 0].mean())
    return (image / np.maximum(illumination, max(floor, 1e-12)) - 1.0) * weight


def _without_outliers(image, weight, flat, sigma):
    """The region flattened without its outliers (module docstring, "Preprocessing").

    ``flat`` is :func:`_flatten` of ``image`` with ``weight``. Returns the flattened
    region and the weights used: ``weight`` itself when nothing is left out.
    """
    region = float(weight.sum())
    for _ in range(OUTLIER_PASSES):
        outliers = ((flat < -DARK_OUTLIER) | (flat > BRIGHT_OUTLIER)) & (weight > 0)
        # A few scattered pixels are grain or noise, not a shadow or paint.
        if np.count_nonzero(outliers) < MIN_OUTLIER_SHARE * region:
            break
        grown = cv2.dilate(outliers.view(np.uint8), _growth_kernel()) > 0
        kept = weight * ~grown
        if float(kept.sum()) < MIN_KEPT_SHARE * region:
            break
        weight = kept.astype(np.float32)
        flat = _flatten(image, weight, sigma)
    return flat, weight


@functools.lru_cache(maxsize=1)
def _growth_kernel():
    """The square that grows outliers (:data:`OUTLIER_GROWTH_PX`), uint8, read-only."""
    kernel = np.ones((OUTLIER_GROWTH_PX, OUTLIER_GROWTH_PX), np.uint8)
    kernel.flags.writeable = False
    return kernel


def _strip_spectra(flat, weight, lam_lo):
    """The strips' profile spectra along the road (module docstring).

    Returns the strips' Hann-windowed, zero-padded spectra (strips x bins), their
    mean power (weighted by the strips' coverage), the coverage and the FFT length.
    """
    n_rows, n_cols = flat.shape
    strip = min(n_cols, max(1, round(lam_lo)))
    n_strips = n_cols // strip
    strips = _strip_matrix(n_cols, strip, n_strips)
    sums, counts = flat @ strips, weight @ strips
    covered = counts > 0
    profiles = np.where(covered, sums / np.maximum(counts, 1e-9), 0.0)
    profiles -= profiles.sum(axis=0) / np.maximum(covered.sum(axis=0), 1)
    profiles *= covered
    strip_weight = covered.mean(axis=0)
    nfft = 1 << math.ceil(math.log2(PADDING_FACTOR * n_rows))
    spectra = scipy.fft.rfft(profiles.T * _hann(n_rows), n=nfft, axis=1)
    power = (spectra.real ** 2 + spectra.imag ** 2).T @ strip_weight / strip_weight.sum()
    return spectra, power, strip_weight, nfft


def _along_road(flat, weight, lam_lo, lam_hi, plain=None):
    """Features of the strip profiles' mean power spectrum (see the module docstring).

    ``plain`` is the region flattened with its outliers (None: the same as
    ``flat``): the ripple contrast is read on it.
    """
    n_rows = flat.shape[0]
    spectra, power, strip_weight, nfft = _strip_spectra(flat, weight, lam_lo)
    window = _hann(n_rows)
    freqs = np.fft.rfftfreq(nfft)
    lobe = MAIN_LOBE_BINS / n_rows

    in_band = np.flatnonzero((freqs >= 1.0 / lam_hi) & (freqs <= 1.0 / lam_lo))
    if in_band.size == 0:
        raise ValueError(f"the band [{lam_lo:.2f}, {lam_hi:.2f}] px is narrower than the"
                         " spectral resolution")
    # Every argument given: numba's fast dispatch does not take omitted defaults.
    k0 = int(_dominant_peak(power, freqs, int(in_band[0]), int(in_band[-1]), lobe,
                            PADDING_FACTOR, MAX_PEAK_CANDIDATES, MAX_SUBHARMONIC,
                            SUBHARMONIC_POWER, SUBHARMONIC_RATIO))
    f0 = freqs[k0]
    if in_band[0] < k0 < in_band[-1]:
        left, mid, right = np.log(power[k0 - 1:k0 + 2] + 1e-300)
        curvature = left - 2.0 * mid + right
        if curvature < 0:
            f0 += 0.5 * (left - right) / curvature / nfft

    background = _octave_background(power, freqs, k0, lobe, 1)

    def window_energy(k, spectrum=power):
        half_width = lobe + k * HARMONIC_SPREAD * f0
        lo = np.searchsorted(freqs, k * f0 - half_width, side="left")
        hi = np.searchsorted(freqs, k * f0 + half_width, side="right")
        return float(spectrum[lo:hi].sum()), half_width

    fundamental, _ = window_energy(1)
    # The contrast is the wave's amplitude in the region as it is: leaving out the
    # troughs of strong ripples as outliers would understate it.
    plain_fundamental = (fundamental if plain is None else
                         window_energy(1, _strip_spectra(*plain, lam_lo)[1])[0])
    harmonics = 0.0
    for k in (2, 3):
        energy, half_width = window_energy(k)
        if k * f0 + half_width <= 0.5:
            harmonics += energy

    # Wiener-Khinchin: the autocorrelation of the windowed profiles divided by the
    # window's own autocorrelation is that of the profiles (Boersma 1993).
    # Only lags up to half the length are read; the window's own autocorrelation
    # falls to 0 at the full length.
    max_lag = n_rows // 2 + 1
    acf = scipy.fft.irfft(power, n=nfft)[:max_lag]
    acf_window = _window_autocorrelation(n_rows, nfft)[:max_lag]
    acf = acf / acf_window
    acf = acf / acf[0] if acf[0] > 0 else np.zeros_like(acf)
    lag = 1.0 / f0
    near = slice(max(1, math.floor(0.75 * lag)), min(max_lag, math.ceil(1.25 * lag) + 1))

    # Each covered strip's own peak at k0 over its own octave background: ripples
    # cross the whole road, so every strip sees them; a chance peak of the mean
    # spectrum is in few strips.
    around = _octave_bins(freqs, k0, lobe, PADDING_FACTOR)
    used_strips = strip_weight > 0
    agreement = coherence = extent = 0.0
    if around.size and used_strips.any():
        strip_power = spectra[:, np.append(around, k0)][used_strips]
        strip_power = strip_power.real ** 2 + strip_power.imag ** 2
        strip_background = np.median(strip_power[:, :-1], axis=1)
        agreement = float(np.mean(strip_power[:, -1] >= STRIP_PEAK_RATIO * strip_background))
        coherence = _crest_coherence(spectra[used_strips, k0])
        extent = _train_extent(spectra[used_strips], k0, n_rows, nfft)

    # Parseval: a sinusoid of amplitude A under the window puts A^2 nfft sum(w^2) / 4
    # into the one-sided spectrum around its frequency.
    contrast = math.sqrt(4.0 * plain_fundamental
                         / (nfft * float(np.sum(window.astype(float) ** 2))))

    total = float(power[1:].sum())
    return {
        "ripple_contrast": contrast,
        "strip_agreement": agreement,
        "wavelength_px": float(lag),
        "band_energy": float(power[in_band].sum()) / total if total > 0 else 0.0,
        "peak_to_background": float(power[k0]) / background if background > 0 else 0.0,
        "harmonicity": harmonics / fundamental if fundamental > 0 else 0.0,
        "crest_coherence": coherence,
        "train_extent": extent,
        "autocorrelation": float(acf[near].max()),
    }


def _crest_coherence(at_peak):
    """Phase agreement of neighbouring strips at the peak (module docstring), [0, 1]."""
    if at_peak.size < 2:
        return 0.0
    cross = at_peak[1:] * np.conj(at_peak[:-1])
    norm = float(np.abs(cross).sum())
    return float(abs(cross.sum())) / norm if norm > 0 else 0.0


def _train_extent(spectra, k0, n_rows, nfft):
    """Share of the window over which the dominant wave stands (module docstring).

    ``spectra`` are the used strips' zero-padded spectra; every ``nfft // n_rows``-th
    bin is an independent one, so the bins kept around ``k0`` are that far apart.
    """
    step = max(1, nfft // n_rows)
    bins = k0 + step * np.arange(-EXTENT_HALF_BAND, EXTENT_HALF_BAND + 1)
    bins = bins[(bins >= 0) & (bins < spectra.shape[1])]
    basis, taper = _extent_basis(n_rows, nfft, tuple(int(k - k0) for k in bins))
    # The local wave in each strip (its common phase factor at k0 dropped: only the
    # magnitude is read), its power summed over the strips, the window's taper out.
    local = spectra[:, bins] @ basis
    envelope = (local.real ** 2 + local.imag ** 2).sum(axis=0) / taper
    highest = float(envelope.max())
    return float(np.mean(envelope >= EXTENT_LEVEL * highest)) if highest > 0 else 0.0


@functools.lru_cache(maxsize=64)
def _extent_basis(n_rows, nfft, offsets):
    """The demodulation matrix (bins x samples) and the Hann taper^2 at the samples."""
    t = np.linspace(EXTENT_MARGIN, 1 - EXTENT_MARGIN, EXTENT_SAMPLES) * (n_rows - 1)
    basis = np.exp(2j * np.pi * np.outer(offsets, t) / nfft)
    taper = np.interp(t, np.arange(n_rows), np.hanning(n_rows)) ** 2
    for array in (basis, taper):
        array.flags.writeable = False
    return basis, taper


@functools.lru_cache(maxsize=32)
def _strip_matrix(n_cols, strip, n_strips):
    """(n_cols, n_strips) float32 0/1 matrix summing ``strip`` adjacent columns per strip."""
    matrix = np.zeros((n_cols, n_strips), np.float32)
    used = np.arange(n_strips * strip)
    matrix[used, used // strip] = 1.0
    matrix.flags.writeable = False
    return matrix


@functools.lru_cache(maxsize=32)
def _hann(n_rows):
    """The Hann window of ``n_rows`` samples, float32, read-only."""
    window = np.hanning(n_rows).astype(np.float32)
    window.flags.writeable = False
    return window


@functools.lru_cache(maxsize=32)
def _window_autocorrelation(n_rows, nfft):
    """Autocorrelation of the Hann window of ``n_rows`` samples, zero-padded to nfft."""
    window = np.hanning(n_rows)
    acf = np.fft.irfft(np.abs(np.fft.rfft(window, n=nfft)) ** 2, n=nfft)
    acf.flags.writeable = False
    return acf


def _octave_bins(freqs, k, lobe, step=1):
    """Every ``step``-th bin within an octave of bin ``k`` (f/2 to 2f), its main lobe out."""
    f = freqs[k]
    lo, hi = np.searchsorted(freqs, [f / 2, 2 * f * (1 + 1e-12)])
    around = np.arange(lo, hi, step)
    return around[np.abs(freqs[around] - f) > lobe]


# The peak search reads an octave median per candidate peak: compiled, it is one call
# instead of a few dozen small NumPy ones per window.
_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


@_jit
def _octave_background(power, freqs, k, lobe, step):
    """Median power of :func:`_octave_bins` (0 when there are none)."""
    f = freqs[k]
    lo = np.searchsorted(freqs, f / 2)
    hi = np.searchsorted(freqs, 2 * f * (1 + 1e-12))
    values = np.empty(max(0, (hi - lo + step - 1) // step))
    n = 0
    for i in range(lo, hi, step):
        if abs(freqs[i] - f) > lobe:
            values[n] = power[i]
            n += 1
    return np.median(values[:n]) if n else 0.0


@_jit
def _peak_ratio(power, freqs, k, lobe, step):
    return power[k] / max(_octave_background(power, freqs, k, lobe, step), 1e-300)


@_jit
def _dominant_peak(power, freqs, first, last, lobe, step, max_candidates, max_subharmonic,
                   subharmonic_power, subharmonic_ratio):
    """Bin of the band's local maximum standing highest above its octave background.

    The band is bins ``first`` to ``last`` (included); at most ``max_candidates``
    local maxima (the highest) are compared (:data:`MAX_PEAK_CANDIDATES`). Picking
    the highest power instead would pick the broad low-frequency hump of a shadow or
    an uneven snow surface over a narrow ripple peak that stands hundreds of times
    above its surroundings. The background is read on every ``step``-th bin
    (:data:`PADDING_FACTOR`, the independent ones) to keep the search cheap. The
    subharmonic rule's numbers are :data:`MAX_SUBHARMONIC`,
    :data:`SUBHARMONIC_POWER` and :data:`SUBHARMONIC_RATIO`.
    """
    band = power[first:last + 1]
    interior = np.empty(band.size, np.int64)
    n = 0
    for j in range(1, band.size - 1):
        if band[j] > band[j - 1] and band[j] >= band[j + 1]:
            interior[n] = first + j
            n += 1
    if n == 0:
        return first + int(np.argmax(band))
    candidates = interior[:n]
    if n > max_candidates:
        candidates = candidates[np.argsort(power[candidates])[-max_candidates:]]
    ratios = np.empty(candidates.size)
    for i in range(candidates.size):
        ratios[i] = _peak_ratio(power, freqs, candidates[i], lobe, step)
    best = int(np.argmax(ratios))
    k0, r0 = candidates[best], ratios[best]
    # Thin sharp lines (joints, markings) put peaks as high as the fundamental's at
    # its harmonics: the fundamental is the lowest subharmonic of the pick that
    # stands nearly as high.
    for m in range(max_subharmonic, 1, -1):
        k = -1
        for c in candidates:
            if abs(freqs[c] - freqs[k0] / m) <= lobe and (k < 0 or power[c] > power[k]):
                k = c
        if (k >= 0 and power[k] >= subharmonic_power * power[k0]
                and _peak_ratio(power, freqs, k, lobe, step) >= subharmonic_ratio * r0):
            return k
    return k0


def _plane(flat, weight, lam_lo, lam_hi):
    """Features of the 2-D power spectrum in the band's annulus (see the module docstring)."""
    n_rows, n_cols = flat.shape
    grid = _plane_grid(n_rows, n_cols, lam_lo, lam_hi)
    padded = np.zeros(grid.padded_shape, np.float32)
    padded[:n_rows, :n_cols] = flat * weight * grid.window
    dft = cv2.dft(padded, flags=cv2.DFT_COMPLEX_OUTPUT)
    # The block around DC in centred order, from four contiguous corners of the DFT.
    (ky, kx), (pad_rows, pad_cols) = grid.half_block, grid.padded_shape
    rows = np.concatenate((dft[pad_rows - ky:], dft[:ky + 1]))
    block = np.concatenate((rows[:, pad_cols - kx:], rows[:, :kx + 1]), axis=1)
    power = block[..., 0] ** 2 + block[..., 1] ** 2
    across_energy = float(power[grid.across].sum())
    orientation = (float(power[grid.along].sum()) / across_energy if across_energy > 0
                   else math.inf)

    white = cv2.blur(_whiten(power, grid), (3, 3))
    candidates = grid.along_flat
    peak = candidates[np.argmax(white.ravel()[candidates])]
    peak_angle = float(grid.angle.ravel()[peak])
    # Off the dominant line, on the annulus' own bins only.
    off_angle = np.abs((grid.annulus_angle - peak_angle + 90.0) % 180.0 - 90.0)
    direction = np.radians(peak_angle)
    off_line = np.abs(grid.annulus_fx * math.cos(direction)
                      - grid.annulus_fy * math.sin(direction))
    lobe = MAIN_LOBE_BINS / min(n_rows, n_cols)
    elsewhere = (off_angle > DOMINANT_CONE_DEG) & (off_line > lobe)
    white_annulus = white[grid.annulus]
    return {
        "orientation_ratio": orientation,
        "cross_periodicity": (float(white_annulus[elsewhere].max()) if elsewhere.any()
                              else 0.0),
        "wave_angle_deg": peak_angle,
    }


class _PlaneGrid(typing.NamedTuple):
    """Wave-number geometry of a region size and band, shared by its frames."""

    window: np.ndarray
    padded_shape: tuple
    half_block: tuple
    angle: np.ndarray
    annulus: np.ndarray
    along: np.ndarray
    across: np.ndarray
    along_flat: np.ndarray
    annulus_fx: np.ndarray
    annulus_fy: np.ndarray
    annulus_angle: np.ndarray
    ring: np.ndarray
    ring_counts: np.ndarray


@functools.lru_cache(maxsize=32)
def _plane_grid(n_rows, n_cols, lam_lo, lam_hi):
    """The 2-D spectrum's window, padding, wave-number block, sectors and rings (cached).

    A camera's top view has the same size in every frame, so this is computed once.
    Rings of the annulus grow by :data:`RING_RATIO` but are at least 1.5 bins wide so
    each holds enough bins.
    """
    window = (np.hanning(n_rows)[:, None] * np.hanning(n_cols)[None, :]).astype(np.float32)
    # Zero-padding to sizes with small prime factors: a prime side (a mask's bounding
    # box can have one) makes the DFT several times slower.
    pad_rows, pad_cols = cv2.getOptimalDFTSize(n_rows), cv2.getOptimalDFTSize(n_cols)
    # Only wave numbers up to the band's top are needed: a block around DC, in
    # centred order, so the 3 x 3 smoothing sees true neighbours.
    f_hi, f_lo = 1.0 / lam_lo, 1.0 / lam_hi
    ky = min((pad_rows - 1) // 2, math.ceil(f_hi * pad_rows))
    kx = min((pad_cols - 1) // 2, math.ceil(f_hi * pad_cols))
    iy, ix = np.arange(-ky, ky + 1), np.arange(-kx, kx + 1)
    fy, fx = (iy / pad_rows)[:, None], (ix / pad_cols)[None, :]
    radius = np.hypot(fx, fy)
    # Angle of the wave vector from the travel axis, folded to [-90, 90) [deg]:
    # power at k and -k is the same.
    angle = (np.degrees(np.arctan2(fx, fy)) + 90.0) % 180.0 - 90.0
    annulus = (radius >= f_lo) & (radius <= f_hi)
    along = annulus & (np.abs(angle) <= ALONG_SECTOR_DEG)
    across = annulus & (np.abs(angle) >= 90.0 - ALONG_SECTOR_DEG)
    step = 1.5 / min(n_rows, n_cols)
    edges = [f_lo]
    while edges[-1] < f_hi:
        edges.append(max(edges[-1] * RING_RATIO, edges[-1] + step))
    ring = np.searchsorted(edges, radius[annulus], side="right") - 1
    ring_counts = np.maximum(np.bincount(ring, minlength=len(edges)), 1)
    arrays = [window, angle, annulus, along, across, ring, ring_counts]
    annulus_arrays = [np.broadcast_to(fx, radius.shape)[annulus],
                      np.broadcast_to(fy, radius.shape)[annulus], angle[annulus]]
    for array in arrays + annulus_arrays:
        array.flags.writeable = False
    return _PlaneGrid(window, (pad_rows, pad_cols), (ky, kx), angle, annulus, along, across,
                      np.flatnonzero(along), *annulus_arrays, ring, ring_counts)


def _whiten(power, grid):
    """2-D power over the geometric mean of its ring (0 outside the annulus), float32.

    The geometric mean (mean log) is hardly moved by a few peaks.
    """
    log_power = np.log(power[grid.annulus] + 1e-30)
    mean_log = (np.bincount(grid.ring, weights=log_power, minlength=grid.ring_counts.size)
                / grid.ring_counts)
    white = np.zeros(power.shape, np.float32)
    white[grid.annulus] = np.exp(log_power - mean_log[grid.ring])
    return white
