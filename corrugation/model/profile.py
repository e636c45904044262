"""Measuring one surface profile: long waves removed, size, dominant wavelength, noise test.

One measure for every profile the project meets, so that their numbers compare:

* **periodic** (``periodic=True``): one revolution of a closed track, the lab rig's
  bed as a laser scans it or as the rig mode simulates it. This is how the figures of
  ``../shared/data/validation/wheel-rig-speed-series.csv`` were measured (data README,
  section validation/): the profile resampled evenly over the track, every wave longer
  than half the track removed (exactly, in Fourier space), then the rms is the standard
  deviation, the crest-to-trough the 1-99 % range, and the wavelength the track length
  over the wave number of the largest spectral peak between 5 cm and 2 m.
* **open** (``periodic=False``): a stretch of road surveyed by a laser or a drone
  (distance, height; no revolutions). A low-order trend (the road's grade) is
  removed, then every wave longer than a cut-off (the road's long-wave shape:
  crown, frost heave, humps), exactly in the spectrum of the profile mirrored at
  its end (the cosine transform), its end slopes first taken out by a cubic, so
  that the mirrored ends neither jump nor kink. The spectrum is taken through a Hann taper so that the ends
  do not leak, and the peak is refined between spectral lines.

``resample_evenly`` puts any record (uneven or jittered distances, gaps, repeated
distances, recorded backwards) on the even grid both need.

Both then ask whether the dominant wave stands out from the noise (see
:func:`measure_profile`): a profile that is a ramp, a single hump or noise has no
ripples and no finite wavelength, whatever its strongest spectral line.

Pure: arrays in, a :class:`ProfileMeasure` out; no I/O. ``ValueError`` (one line) is
the channel for input that cannot be measured.
"""

import dataclasses
import functools
import math

import numpy as np

#: Wavelengths searched for the dominant wave [m]: the validation figures' band (data
#: README, validation/). Snow-road ripples, 0.3-0.8 m (docs/MODEL.md, "Road mode"),
#: and the wheel rig's, 0.21-0.74 m, lie well inside it.
WAVELENGTH_BAND_M = (0.05, 2.0)
#: Default cut-off of an open profile [m]: the band's long end, so that nothing the
#: band searches is removed; waves longer than 2 m are the road's geometry, not
#: washboard. A shorter profile uses half its length instead (see measure_profile).
ROAD_LONG_WAVE_CUTOFF_M = 2.0
#: Default false-alarm rate of the ripple test [-]: one pure-noise profile in a
#: hundred is called rippled (measured rates: docs/MODEL.md, "Measuring a profile").
FALSE_ALARM_RATE = 0.01
#: A *simulated* profile "has ripples" when its crest to trough has grown to this
#: many times the initial bed's [-] (the wheel rig's runs below onset end at
#: 2.7-5.7 mm against 16.6 mm and more above it). A simulated bed has no
#: measurement noise, so the noise test of a measured profile
#: (``ProfileMeasure.has_ripples``) is not the criterion: a grown washboard's
#: spectrum is broad, its peak not far above its neighbours.
RIPPLE_GROWTH_FACTOR = 3.0
#: Spectral lines a Hann taper spreads a wave over on each side [lines]: its main
#: lobe is four lines wide. Open profiles search only lines whose whole lobe lies
#: above the cut-off, so the removed long waves neither raise nor lower them.
HANN_LOBE_HALF_WIDTH_LINES = 2
#: Detrended heights smaller than this fraction of the raw heights' magnitude are
#: float64 rounding left by the detrend (about 1e-16 per operation; four orders of
#: margin), not a pattern: such a profile is flat [-].
ROUNDING_FLOOR = 1e-12
#: Under a Hann taper, the powers of adjacent lines of white noise correlate by 0.44
#: and of lines two apart by 0.03: a line's background takes every second line
#: [lines], so that its values are nearly independent, as the test assumes.
HANN_LINE_STEP = 2
#: Lines on each side whose median power is a line's noise background [lines]: 18
#: values give a steady median (see measure_profile) while the window (19 lines
#: each side when tapered, 9 when periodic) still follows a red spectrum.
BACKGROUND_LINES_PER_SIDE = 9
#: Fewest spectral lines the searched band must hold [lines]: fewer is a profile
#: hardly longer than the waves it is asked about, or sampled too coarsely for them,
#: and is refused rather than guessed at.
MIN_BAND_LINES = 10


@dataclasses.dataclass(frozen=True)
class ProfileMeasure:
    """What :func:`measure_profile` found on one profile.

    Attributes
    ----------
    spacing_m : float
        Sample spacing of the (evenly resampled) profile [m].
    length_m : float
        Profile length [m]: the track length (samples x spacing) for a periodic
        profile, first to last sample ((samples - 1) x spacing) for an open one.
    detrended_m : numpy.ndarray
        Heights with the trend and the long waves removed [m].
    rms_m : float
        Standard deviation of ``detrended_m`` [m].
    crest_trough_m : float
        Range of ``detrended_m`` between the two ``crest_trough_percentiles`` [m]
        (default 1-99 %; a sine of amplitude A gives 2 A cos(pi/100) = 1.9990 A).
    crest_trough_percentiles : tuple of float
        The percentiles taken as trough and crest [%].
    wavelength_m : float
        Dominant wavelength [m]; ``math.inf`` when there are no ripples.
    wave_number : float
        ``length_m / wavelength_m``: waves on the profile, a whole number on a
        periodic one; 0 when there are no ripples.
    has_ripples : bool
        Whether the dominant wave stands out from the noise (``peak_to_background``
        above ``ripple_threshold``).
    long_wave_cutoff_m : float
        Waves longer than this were removed [m].
    peak_wavelength_m : float
        Wavelength of the strongest spectral line in the search band, ripples or
        not [m] (the validation figures' wavelength, which below onset "is only the
        strongest bump in noise"); ``math.inf`` for a flat profile.
    peak_to_background : float
        Power of that line over the fitted noise background there [-].
    ripple_threshold : float
        The ratio above which the line is a ripple at ``false_alarm_rate`` [-].
    false_alarm_rate : float
        Chance that a pure-noise profile is called rippled [-].
    search_band_m : tuple of float
        Wavelengths actually searched, (short, long) [m]: the requested band cut to
        what the sampling resolves and the cut-off leaves.
    spectrum_frequency_per_m : numpy.ndarray
        Spatial frequency of each spectral line, 0 to Nyquist [1/m].
    spectrum_power_m2 : numpy.ndarray
        Power of each line of ``detrended_m`` (tapered when open), scaled so that
        the lines add up to about the variance [m^2].
    background_power_m2 : numpy.ndarray
        Fitted noise background on the searched lines, NaN elsewhere [m^2].
    periodic : bool
        Whether the profile was measured as a closed track.
    """

    spacing_m: float
    length_m: float
    detrended_m: np.ndarray
    rms_m: float
    crest_trough_m: float
    crest_trough_percentiles: tuple
    wavelength_m: float
    wave_number: float
    has_ripples: bool
    long_wave_cutoff_m: float
    peak_wavelength_m: float
    peak_to_background: float
    ripple_threshold: float
    false_alarm_rate: float
    search_band_m: tuple
    spectrum_frequency_per_m: np.ndarray
    spectrum_power_m2: np.ndarray
    background_power_m2: np.ndarray
    periodic: bool

    def to_dict(self):
        """The scalar figures, JSON-ready (arrays left out) [SI units]."""
        return {
            "length_m": self.length_m,
            "spacing_m": self.spacing_m,
            "long_wave_cutoff_m": self.long_wave_cutoff_m,
            "rms_m": self.rms_m,
            "crest_trough_m": self.crest_trough_m,
            "wavelength_m": self.wavelength_m,
            "wave_number": self.wave_number,
            "has_ripples": self.has_ripples,
            "peak_wavelength_m": self.peak_wavelength_m,
            "peak_to_background": self.peak_to_background,
            "ripple_threshold": self.ripple_threshold,
            "false_alarm_rate": self.false_alarm_rate,
            "search_band_m": list(self.search_band_m),
            "periodic": self.periodic,
        }


def _positive(name, value):
    if not (isinstance(value, (int, float, np.floating, np.integer))
            and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, not {value!r}")
    return float(value)


def resample_evenly(distance_m, height_m, spacing_m=None, *, period_m=None,
                    max_samples=2 ** 24):
    """Heights on an even grid from samples at any distances.

    Samples with a missing (non-finite) height or distance are dropped and the gap
    bridged linearly; heights measured twice at one distance are averaged; a
    profile recorded backwards (distance decreasing throughout) is turned round.

    Parameters
    ----------
    distance_m : array_like
        Distance of each sample along the profile [m], increasing or decreasing.
    height_m : array_like
        Height of each sample [m]; NaN marks a gap.
    spacing_m : float, optional
        Spacing of the result [m]; default: the median spacing of the samples.
    period_m : float, optional
        Length of a closed track [m]: the samples are one revolution starting at
        the first distance, and the grid is that revolution in whole cells (the
        spacing adjusted to divide it), interpolated round the closure.
    max_samples : int, optional
        Largest grid accepted [samples]; 2**24 (128 MB of heights) is a 168 km
        survey at 1 cm, and stops a mistyped spacing from filling the memory.

    Returns
    -------
    distance : numpy.ndarray
        The even grid, from the first distance [m].
    height : numpy.ndarray
        Heights on it [m].

    Raises
    ------
    ValueError
        Fewer than two usable samples, distance going back and forth, a period
        shorter than the samples cover, or a grid larger than ``max_samples``.
    """
    s = np.asarray(distance_m, dtype=float).ravel()
    z = np.asarray(height_m, dtype=float).ravel()
    if s.size != z.size:
        raise ValueError(f"{s.size} distances but {z.size} heights")
    usable = np.isfinite(s) & np.isfinite(z)
    s, z = s[usable], z[usable]
    if s.size < 2:
        raise ValueError(f"a profile needs at least two samples with a finite distance "
                         f"and height, not {s.size}")
    with np.errstate(over="ignore"):
        if not math.isfinite(s.max() - s.min()):
            raise ValueError("the distances span more than a float can hold")
    step = np.diff(s)
    if np.all(step <= 0):
        s, z, step = s[::-1], z[::-1], -step[::-1]
    if np.any(step < 0):
        i = int(np.flatnonzero(step < 0)[0])
        raise ValueError(f"distance goes back at sample {i + 2} ({s[i + 1]:.6g} m after "
                         f"{s[i]:.6g} m): the profile must run one way")
    if np.any(step == 0):
        s, first = np.unique(s, return_index=True)
        readings = np.diff(np.append(first, z.size))
        # Mean of each run of readings, summed as shares so huge heights cannot overflow.
        z = np.add.reduceat(z / np.repeat(readings, readings), first)
        if s.size < 2:
            raise ValueError("every sample is at the same distance")
    span = s[-1] - s[0]
    spacing = _positive("spacing_m", spacing_m) if spacing_m is not None \
        else float(np.median(np.diff(s)))
    if period_m is not None:
        period = _positive("period_m", period_m)
        if span >= period + spacing:
            raise ValueError(f"the samples cover {span:.6g} m, more than one revolution "
                             f"of {period:.6g} m: split the record into revolutions first")
        with np.errstate(over="ignore"):
            cells = np.float64(period) / spacing
        if not cells <= max_samples:
            raise ValueError(f"{cells:.4g} cells of {spacing:.3g} m exceed the "
                             f"{max_samples} samples allowed")
        cells = max(2, round(cells))
        grid = s[0] + np.arange(cells) * (period / cells)
        return grid, np.interp(grid, s, z, period=period)
    with np.errstate(over="ignore"):
        count = span / np.float64(spacing) * (1 + 1e-9) + 1
    if not count < max_samples + 1:
        raise ValueError(f"{span:.6g} m at {spacing:.3g} m spacing is {count:.4g} samples, "
                         f"more than the {max_samples} allowed")
    count = math.floor(count)
    if count < 2:
        raise ValueError(f"a spacing of {spacing:.3g} m leaves one sample on {span:.3g} m")
    grid = s[0] + np.arange(count) * spacing
    return grid, np.interp(grid, s, z)


def _trend_removed(z, degree):
    """``z`` less its least-squares polynomial of ``degree`` in position."""
    position = np.linspace(-1.0, 1.0, z.size)
    trend = np.polynomial.legendre.Legendre.fit(position, z, min(degree, z.size - 1))
    return z - trend(position)


def _end_slopes_removed(z, cutoff_lines):
    """``z`` less the cubic that is zero at both ends and has the slope of ``z``
    there: a least-squares line over ``cutoff_lines`` samples (one cut-off length)
    at each end, which ripples shorter than the cut-off barely tilt. Mirrored at
    its ends, what is left then has neither a jump nor a kink there; a kink would
    ring through the sharp cut-off far into the profile."""
    n = z.size
    window = min(max(3, cutoff_lines), n // 2)
    t = np.arange(n) / (n - 1)
    head = np.polynomial.polynomial.polyfit(t[:window], z[:window], 1)[1]
    tail = np.polynomial.polynomial.polyfit(t[-window:], z[-window:], 1)[1]
    return z - (head * (t ** 3 - 2 * t ** 2 + t) + tail * (t ** 3 - t ** 2))


def _long_waves_removed(z, spacing_m, cutoff_m, periodic):
    """``z`` without its waves longer than ``cutoff_m`` (and its mean) [m].

    Periodic: Fourier line k is the wave ``samples x spacing / k`` round the track.
    Open: the same on the profile mirrored at its end (twice as long, no jump where
    it closes: the cosine transform's filter), after its end slopes are taken out
    (:func:`_end_slopes_removed`); the first half is kept. The small tolerance keeps
    a wave exactly at the cut-off.
    """
    if periodic:
        closed = z
    else:
        flat = _end_slopes_removed(z, round(cutoff_m / spacing_m))
        closed = np.concatenate([flat, flat[::-1]])
    spectrum = np.fft.rfft(closed)
    length = closed.size * spacing_m
    spectrum[np.arange(spectrum.size) < length / cutoff_m * (1 - 1e-9)] = 0
    return np.fft.irfft(spectrum, closed.size)[:z.size]


def _background(power, lines, per_side, guard, step, nyquist):
    """Median power of ``per_side`` lines on each side of each of ``lines``, beyond
    ``guard`` lines (the line's own lobe) and ``step`` apart, and how many there were.

    The window stays symmetric: near line 1 or the last usable line it narrows on
    both sides. The median of a monotone spectrum over a symmetric window is its
    value at the centre, so a smooth trend's spectrum, steep or not, is its own
    background, and so is red noise's. Line 0 (the mean) and the Nyquist line
    (``nyquist``: an even count of samples) do not count.
    """
    last = power.size - (2 if nyquist else 1)  # the last line with two degrees of freedom
    offsets = guard + 1 + step * np.arange(per_side)
    reach = np.minimum(lines - 1, last - lines)
    per_line = np.searchsorted(offsets, reach, side="right")  # offsets within reach
    medians = np.empty(lines.size)
    for used in np.unique(per_line):  # a few widths near the ends, one elsewhere
        rows = np.flatnonzero(per_line == used)
        for start in range(0, rows.size, 65536):  # bounded memory for long surveys
            centre = lines[rows[start:start + 65536], None]
            window = np.concatenate([centre - offsets[:used], centre + offsets[:used]],
                                    axis=1)
            medians[rows[start:start + 65536]] = np.median(power[window], axis=1)
    return medians, 2 * per_line


def _median_exceedance(x, count):
    """P(E > x M) for E and the ``count`` values whose sample median is M all
    independent exponentials of one mean: the Laplace transform of the median,
    from Renyi's representation of exponential order statistics (exact)."""
    middle = (count + 1) // 2 if count % 2 else count // 2
    value = 1.0
    for i in range(middle):
        value *= (count - i) / (count - i + x)
    if count % 2 == 0:  # the mean of the two middle values
        value *= 2 * (count - middle) / (2 * (count - middle) + x)
    return value


@functools.lru_cache(maxsize=4096)
def _ripple_threshold(false_alarm_rate, lines, count):
    """Ratio of a line's power to the median of ``count`` neighbouring lines that
    pure noise exceeds on any of ``lines`` lines with probability
    ``false_alarm_rate`` (each line gets the Sidak share) [-]."""
    per_line = -math.expm1(math.log1p(-false_alarm_rate) / lines)
    low, high = 0.0, 1.0
    while _median_exceedance(high, count) > per_line:
        low, high = high, 2.0 * high
    for _ in range(60):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if _median_exceedance(middle, count) > per_line \
            else (low, middle)
    return high


def _refined_wavelength(power, line, spectral_length_m):
    """Wavelength of the peak at ``line`` refined by a parabola through the log power
    of it and its neighbours (a Hann lobe is nearly Gaussian) [m]."""
    if line < 2 or line + 1 >= power.size:
        return spectral_length_m / line
    a, b, c = np.log(np.maximum(power[line - 1:line + 2], power[line] * 1e-30))
    curvature = a - 2 * b + c
    offset = 0.5 * (a - c) / curvature if curvature < 0 else 0.0
    return spectral_length_m / (line + min(max(offset, -0.5), 0.5))


def percentile_pair(values, percentiles):
    """Two percentiles of ``values``, linearly interpolated as :func:`numpy.percentile`
    does, from one partial sort (the road ensemble measures thousands of surfaces)."""
    z = np.asarray(values, float)
    ranks = [p / 100.0 * (z.size - 1) for p in percentiles]
    below = [int(math.floor(r)) for r in ranks]
    picks = sorted({i for b in below for i in (b, min(b + 1, z.size - 1))})
    part = np.partition(z, picks)
    return tuple(float(part[b] + (r - b) * (part[min(b + 1, z.size - 1)] - part[b]))
                 for r, b in zip(ranks, below))


def crest_trough_m(detrended_m, percentiles=(1.0, 99.0)):
    """Crest to trough of a detrended profile: the range between two percentiles
    (default 1 and 99 %, the validation figures' definition) [m]."""
    trough, crest = percentile_pair(detrended_m, percentiles)
    return crest - trough


def periodic_detrended_m(height_m, longest_waves):
    """A closed profile without its mean and its ``longest_waves`` longest waves
    (wave numbers 1 .. longest_waves) [m].

    What :func:`measure_profile` removes from a periodic profile whose cut-off
    keeps wave number ``longest_waves + 1`` (half the track: 1), done by projection
    onto each removed wave: a few dot products instead of two FFTs.
    """
    z = np.asarray(height_m, float)
    z = z - z.mean()
    for n in range(1, longest_waves + 1):
        if 2 * n >= z.size:
            break
        c, s = _wave(z.size, n)
        z = z - (2.0 / z.size) * (z @ c * c + z @ s * s)
    return z


@functools.lru_cache(maxsize=64)
def _wave(samples, n):
    """cos and sin of wave number n over a period of ``samples`` (cached: the road
    ensemble measures thousands of surfaces of one size)."""
    phase = 2.0 * np.pi * n * np.arange(samples) / samples
    c, s = np.cos(phase), np.sin(phase)
    c.flags.writeable = s.flags.writeable = False
    return c, s


def measure_profile(height_m, spacing_m, *, periodic, long_wave_cutoff_m=None,
                    wavelength_band_m=WAVELENGTH_BAND_M,
                    crest_trough_percentiles=(1.0, 99.0),
                    false_alarm_rate=FALSE_ALARM_RATE, trend_degree=1,
                    background_lines_per_side=BACKGROUND_LINES_PER_SIDE,
                    min_band_lines=MIN_BAND_LINES):
    """Size, dominant wavelength and ripple test of one evenly spaced profile.

    1. **Long waves.** Periodic: every Fourier line of wavelength longer than the
       cut-off, and the mean, is removed. Open: a least-squares polynomial of
       ``trend_degree`` (the grade), then a cubic zero at both ends carrying the
       profile's slope there (a line fitted over one cut-off length at each end),
       then every cosine line longer than the cut-off (the mirrored profile's), so
       the ends neither jump nor kink.
    2. **Size.** rms = standard deviation, crest-to-trough = percentile range of
       what is left (``detrended_m``).
    3. **Spectrum.** The power of the profile with only its mean (periodic) or
       trend (open) removed, open ones through a periodic Hann taper so the ends do
       not leak. The dominant wave is its strongest line with a wavelength in the
       band, not removed, and (open) with its whole taper lobe above the cut-off;
       an open profile's peak is refined by a parabola through the log power of the
       line and its neighbours, a periodic one stays a whole number of waves.
    4. **Ripples or noise.** The noise background at a line is the median power of
       ``background_lines_per_side`` lines on each side beyond its own lobe (every
       second line under the taper, so that they are nearly independent), the
       window narrowed symmetrically near the spectrum's ends; the long waves left
       of the band count too, so a wave next to them must stand out from them as
       well. A smooth spectrum (a ramp's, a hump's, red or white noise's) is its
       own running median, so only a peak stands out. The
       dominant line is a ripple when its power over that median exceeds the
       ratio that pure noise reaches on any of the searched lines with probability
       ``false_alarm_rate``: for exponential line powers (Gaussian noise, two
       degrees of freedom per line) the chance that one exceeds x times the median
       of K others is exact (Renyi's representation of order statistics), and
       each of the M searched lines gets the Sidak share 1 - (1 - rate)^(1/M).
       Simulated pure noise, white and red, stays below the stated rate
       (docs/MODEL.md, "Measuring a profile").

    Parameters
    ----------
    height_m : array_like
        Heights, evenly spaced [m] (see :func:`resample_evenly`); finite.
    spacing_m : float
        Sample spacing [m].
    periodic : bool
        True for one revolution of a closed track, False for an open stretch.
    long_wave_cutoff_m : float, optional
        Waves longer than this are removed [m]. Default: half the profile length
        when periodic (the validation figures' definition; a wave has to fit twice
        to be a pattern), and for an open profile the shorter of
        :data:`ROAD_LONG_WAVE_CUTOFF_M` (2 m, the band's long end) and half its
        length.
    wavelength_band_m : tuple of float, optional
        Shortest and longest wavelength searched for the dominant wave [m]
        (default 5 cm to 2 m, the validation figures' band).
    crest_trough_percentiles : tuple of float, optional
        Percentiles taken as trough and crest [%] (default 1 and 99, robust to a
        few spikes; the validation figures' definition).
    false_alarm_rate : float, optional
        Chance that pure noise is called ripples [-] (default 1 %).
    trend_degree : int, optional
        Degree of the trend removed from an open profile first (default 1: the
        road's grade) [-]; unused when periodic.
    background_lines_per_side : int, optional
        Lines on each side whose median power is a line's noise background
        [lines] (default :data:`BACKGROUND_LINES_PER_SIDE`, 9): periodic, the
        nearest; tapered, every second line beyond the line's two-line lobe.
    min_band_lines : int, optional
        Fewest spectral lines the searched band must hold [lines] (default
        :data:`MIN_BAND_LINES`, 10).

    Returns
    -------
    ProfileMeasure

    Raises
    ------
    ValueError
        Non-finite or too few heights, a spacing or parameter out of range, or a
        band the profile cannot resolve (too short, too coarsely sampled).
    """
    z = np.asarray(height_m, dtype=float)
    if z.ndim != 1:
        raise ValueError(f"heights must be one-dimensional, not of shape {z.shape}")
    dx = _positive("spacing_m", spacing_m)
    if not np.all(np.isfinite(z)):
        raise ValueError("heights must be finite (resample_evenly bridges gaps)")
    low_m, high_m = (float(v) for v in wavelength_band_m)
    if not (math.isfinite(high_m) and 0 < low_m < high_m):
        raise ValueError(f"wavelength band must be 0 < short < long, not {wavelength_band_m}")
    low_p, high_p = (float(v) for v in crest_trough_percentiles)
    if not 0 <= low_p < high_p <= 100:
        raise ValueError(f"crest_trough_percentiles must be 0 <= low < high <= 100, "
                         f"not {crest_trough_percentiles}")
    if not 0 < false_alarm_rate < 1:
        raise ValueError(f"false_alarm_rate must be in (0, 1), not {false_alarm_rate}")
    lobe = 0 if periodic else HANN_LOBE_HALF_WIDTH_LINES  # untapered lines stand alone
    if trend_degree < 0 or background_lines_per_side < 1 or min_band_lines < 1:
        raise ValueError("trend_degree must be >= 0, background_lines_per_side and "
                         "min_band_lines >= 1")
    n = z.size
    if n < 4:
        raise ValueError(f"a profile needs at least 4 samples, not {n}")
    length = n * dx if periodic else (n - 1) * dx
    spectral_length = n * dx  # line k of the spectrum is the wave spectral_length / k
    if not math.isfinite(spectral_length):
        raise ValueError("the profile is longer than a float can hold")
    if long_wave_cutoff_m is None:
        cutoff = 0.5 * length if periodic else min(ROAD_LONG_WAVE_CUTOFF_M, 0.5 * length)
    else:
        cutoff = _positive("long_wave_cutoff_m", long_wave_cutoff_m)

    lines = np.arange(n // 2 + 1)
    with np.errstate(divide="ignore", over="ignore"):  # line 0; absurdly fine spacings
        frequency = lines / spectral_length
        wavelength = 1.0 / frequency
    # Line 0 is the mean and the Nyquist line (n even) has one degree of freedom,
    # not two: neither is searched nor a background. A searched line needs a
    # neighbour beyond its lobe on each side, for its background, and (open) its
    # whole lobe above the cut-off.
    last = (n - 1) // 2
    search = ((lines >= lobe + 2) & (lines <= last - lobe - 1)
              & (wavelength >= low_m) & (wavelength <= high_m)
              & (lines >= spectral_length / cutoff * (1 - 1e-9) + lobe))
    if search.sum() < min_band_lines:
        raise ValueError(
            f"a profile of {length:.4g} m sampled every {dx:.3g} m has "
            f"{int(search.sum())} spectral lines between {low_m:g} m, "
            f"{min(high_m, cutoff):.3g} m and the sampling's limit {2 * dx:.3g} m; "
            f"{min_band_lines} are needed (a longer profile, finer sampling, a wider "
            f"band, or check the distance unit)")

    # Work in units of the largest height, so that no square overflows.
    scale = float(np.max(np.abs(z)))
    u = z / scale if scale > 0 else z
    if periodic:
        base = u - u.mean()
        taper = np.ones(n)
    else:
        base = _trend_removed(u, trend_degree)
        taper = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)  # periodic Hann
    detrended = _long_waves_removed(base, dx, cutoff, periodic)
    rms = float(np.std(detrended))
    trough, crest = percentile_pair(detrended, (low_p, high_p))
    power = np.abs(np.fft.rfft(base * taper)) ** 2 * (2.0 / (n * np.sum(taper ** 2)))
    searched_lines = lines[search]
    medians, counts = _background(power, searched_lines, int(background_lines_per_side),
                                  lobe, 1 if periodic else HANN_LINE_STEP,
                                  nyquist=n % 2 == 0)
    band = (float(wavelength[search].min()), float(wavelength[search].max()))
    background = np.full(power.size, np.nan)
    background[search] = medians
    best = int(np.argmax(power[search]))
    line = int(searched_lines[best])
    flat = not (np.max(np.abs(detrended)) > ROUNDING_FLOOR and power[line] > 0)
    if flat:
        peak_wavelength, ratio, threshold, has_ripples = math.inf, 0.0, math.inf, False
    else:
        ratio = float(power[line] / medians[best]) if medians[best] > 0 else math.inf
        threshold = _ripple_threshold(float(false_alarm_rate), int(searched_lines.size),
                                      int(counts[best]))
        has_ripples = ratio > threshold
        if periodic:
            peak_wavelength = spectral_length / line
        else:
            refined = _refined_wavelength(power, line, spectral_length)
            peak_wavelength = min(max(refined, band[0]), band[1])
    with np.errstate(over="ignore"):  # heights near the float limit: inf power, no error
        squared = np.float64(scale) ** 2
        power, background = power * squared, background * squared
    return ProfileMeasure(
        spacing_m=dx,
        length_m=float(length),
        detrended_m=detrended * scale,
        rms_m=rms * scale,
        crest_trough_m=float(crest - trough) * scale,
        crest_trough_percentiles=(low_p, high_p),
        wavelength_m=float(peak_wavelength) if has_ripples else math.inf,
        wave_number=(float(line) if periodic else length / peak_wavelength)
        if has_ripples else 0.0,
        has_ripples=bool(has_ripples),
        long_wave_cutoff_m=float(cutoff),
        peak_wavelength_m=float(peak_wavelength),
        peak_to_background=ratio,
        ripple_threshold=float(threshold),
        false_alarm_rate=float(false_alarm_rate),
        search_band_m=band,
        spectrum_frequency_per_m=frequency,
        spectrum_power_m2=power,
        background_power_m2=background,
        periodic=bool(periodic),
    )
