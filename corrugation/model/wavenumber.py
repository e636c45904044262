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
    z = np.asarray(profile_m, dtype=float)
    low_p, high_p = np.percentile(z, range_percentiles)
    half_range = 0.5 * (high_p - low_p)
    if half_range <= 0.0:
        return 0
    mid = 0.5 * (high_p + low_p)
    high = mid + hysteresis * half_range
    low = mid - hysteresis * half_range
    # 1 above the band, -1 below it, 0 inside: inside keeps the previous state.
    state = np.where(z > high, 1, np.where(z < low, -1, 0))
    settled = np.flatnonzero(state)
    if settled.size == 0:
        return 0
    state = np.roll(state, -settled[0])
    settled_states = state[state != 0]
    previous = np.roll(settled_states, 1)
    return int(np.count_nonzero((settled_states == 1) & (previous == -1)))
