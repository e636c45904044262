"""Counting ripples on one revolution of a periodic surface profile.

Two independent counts, so that each checks the other:

* :func:`spectral_wave_number`, the primary count: the peak of the amplitude
  spectrum of the profile over one revolution. A saturated, square-ish wave keeps
  its power in the fundamental (a square wave's third harmonic has a third of the
  fundamental's amplitude), and a defect patch (a missing or merged ripple) moves
  the peak by at most one, so the peak is robust where crossing counts are not.
* :func:`crossing_wave_number`: upward crossings with hysteresis (a Schmitt
  trigger) around the middle of the height range, which ignores the small
  wiggles riding on saturated crests and troughs.
"""

import numba
import numpy as np


def amplitude_spectrum(profile_m):
    """Amplitude of each whole wave number on one revolution.

    Parameters
    ----------
    profile_m : array_like
        Heights of one revolution, equally spaced along the track [m].

    Returns
    -------
    numpy.ndarray
        Amplitude [m] of wave numbers 0, 1, ..., cells // 2 (entry 0 is 0: the
        mean is removed).
    """
    z = np.asarray(profile_m, dtype=float)
    spectrum = np.abs(np.fft.rfft(z - z.mean())) * (2.0 / z.size)
    spectrum[0] = 0.0
    return spectrum


def spectral_wave_number(profile_m):
    """Wave number of the strongest ripple on one revolution.

    Parameters
    ----------
    profile_m : array_like
        Heights of one revolution, equally spaced [m].

    Returns
    -------
    int
        Waves per revolution; 0 for a flat profile.
    """
    spectrum = amplitude_spectrum(profile_m)
    if not spectrum.any():
        return 0
    return int(np.argmax(spectrum))


def crossing_wave_number(profile_m, hysteresis=0.5, range_percentiles=(5.0, 95.0)):
    """Waves per revolution from upward crossings with hysteresis.

    The profile's height range is taken between two percentiles (robust to single
    spikes); a wave is counted each time the height rises from below
    ``mid - hysteresis * half_range`` to above ``mid + hysteresis * half_range``.
    The profile is periodic, so the count starts at a settled state and wraps once.

    Parameters
    ----------
    profile_m : array_like
        Heights of one revolution [m].
    hysteresis : float, optional
        Half-width of the dead band as a fraction of the half range [-].
    range_percentiles : tuple of float, optional
        Percentiles taken as the bottom and top of the range [%].

    Returns
    -------
    int
        Waves per revolution; 0 for a flat profile.
    """
    z = np.ascontiguousarray(profile_m, dtype=float)
    low_p, high_p = (float(v) for v in range_percentiles)
    return int(_schmitt_count(z, hysteresis, low_p, high_p))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _schmitt_count(z, hysteresis, low_percentile, high_percentile):
    # Compiled and outside the GIL: many small NumPy calls here made threaded
    # sweeps slower than serial ones.
    bottom = np.percentile(z, low_percentile)
    top = np.percentile(z, high_percentile)
    half_range = 0.5 * (top - bottom)
    if half_range <= 0.0:
        return 0
    mid = 0.5 * (top + bottom)
    high = mid + hysteresis * half_range
    low = mid - hysteresis * half_range
    # Start from a settled state (above or below the dead band) and go round once:
    # the profile is periodic.
    start = -1
    for i in range(z.size):
        if z[i] > high or z[i] < low:
            start = i
            break
    if start < 0:
        return 0
    above = z[start] > high
    count = 0
    for k in range(1, z.size + 1):
        v = z[(start + k) % z.size]
        if above and v < low:
            above = False
        elif not above and v > high:
            above = True
            count += 1
    return count
