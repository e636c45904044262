"""The deformable sand surface: initial shape, plastic deformation, sand transport.

The surface is one revolution of the track, sampled on ``cells`` equal cells; heights
are measured from the mean level of the undisturbed sand. Every operation here moves
sand, it never creates or destroys it (see docs/MODEL.md, "Height limit").
"""

import math

import numpy as np

#: Where the sand pressed out under the attachment goes (paper Fig. 10): the next
#: cell in the direction of travel ("ahead"), the previous one ("behind"), or half
#: to each ("split"). The paper's figure leaves it open; docs/MODEL.md compares them.
DEPOSIT_MODES = ("ahead", "behind", "split")


def height_limit_m(rpm, coefficient_m=0.005, critical_rpm=7.4, exponent=0.68):
    """Largest height and depth the sand surface can reach, eq. (5).

    ``h(v) = 0.005 (v - 7.4)^0.68`` with v in rpm; zero at and below the critical
    speed, where the surface cannot hold any ripple.

    Parameters
    ----------
    rpm : float
        Track speed v [rpm].
    coefficient_m : float, optional
        Prefactor [m] (paper: 0.005).
    critical_rpm : float, optional
        Speed below which no ripple forms [rpm] (paper: 7.4).
    exponent : float, optional
        Exponent [-] (paper: 0.68).

    Returns
    -------
    float
        h [m], >= 0.
    """
    if rpm <= critical_rpm:
        return 0.0
    return coefficient_m * (rpm - critical_rpm) ** exponent


def initial_surface_m(cells, track_radius_m, amplitude_m=0.001, wave_number=8,
                      noise_m=0.0, seed=0, height_limit=math.inf):
    """Initial sand surface: a sine of n0 waves, eq. (6), plus small noise.

    Eq. (6) is written in time, ``z(t) = B sin(n0 v0 t / R)``; at the contact point
    ``v0 t`` is the arc length s, so the surface is ``B sin(n0 s / R)``, which holds
    exactly n0 waves on the circumference 2 pi R.

    Parameters
    ----------
    cells : int
        Cells per revolution [-].
    track_radius_m : float
        Track radius R [m]; sets the arc length of a cell.
    amplitude_m : float, optional
        Sine amplitude B [m] (Table 2: 0.1 cm).
    wave_number : int, optional
        Initial wave number n0 [-] (Table 2: 8).
    noise_m : float, optional
        Standard deviation of Gaussian height noise added to each cell [m].
    seed : int, optional
        Seed of the noise.
    height_limit : float, optional
        h [m]; heights are clipped to [-h, h], so at or below the critical speed
        the surface starts flat.

    Returns
    -------
    numpy.ndarray
        Heights z of the ``cells`` cells [m], mean removed before clipping.
    """
    arc_m = np.arange(cells) * (2.0 * math.pi * track_radius_m / cells)
    z = amplitude_m * np.sin(wave_number * arc_m / track_radius_m)
    if noise_m > 0.0:
        z = z + np.random.default_rng(seed).normal(0.0, noise_m, cells)
    z -= z.mean()
    return np.clip(z, -height_limit, height_limit)


def deformation_m(force_n, deformation_coefficient_n_per_m, offset_m=0.0):
    """Plastic deformation of the sand under the contact force, eq. (4).

    ``d = F / A_S + b``, the linear law of the penetration test.

    Parameters
    ----------
    force_n : float
        Contact force F [N].
    deformation_coefficient_n_per_m : float
        Deformation coefficient A_S [N/m] (paper: 800).
    offset_m : float, optional
        Constant b [m] (paper: 0).

    Returns
    -------
    float
        d [m].
    """
    # Multiplying by the compliance 1/A_S (not dividing by A_S) keeps the division
    # off the compiled kernel's critical path; both kernels share this arithmetic.
    depth = force_n * (1.0 / deformation_coefficient_n_per_m)
    return depth + offset_m if offset_m else depth


def _deposit(z, start, step, volume, limit):
    """Add ``volume`` (a height, per cell) from ``start`` on, spilling past full cells."""
    # The mean height is 0 < limit, so one revolution always has room; the bound
    # only guards against a surface that starts above its limit.
    cells = len(z)
    cell = start
    for _ in range(cells):
        if volume <= 0.0:
            break
        room = limit - z[cell % cells]
        if room > 0.0:
            put = min(room, volume)
            z[cell % cells] += put
            volume -= put
        cell += step


def press(z, cell, depth_m, limit_m, deposit="ahead"):
    """Press the sand at ``cell`` down by ``depth_m`` and move it aside (Fig. 10).

    The paper takes the rise of the surrounding surface equal to the penetration
    (``d' = d``). The pressed cell never goes below ``-limit_m``; a receiving cell
    never rises above ``limit_m`` and the rest spills on to the next cell in the
    same direction, so the height limit of eq. (5) moves sand but never removes it.

    Parameters
    ----------
    z : numpy.ndarray
        Surface heights [m], changed in place.
    cell : int
        Index of the contact cell.
    depth_m : float
        Deformation d of eq. (4) [m].
    limit_m : float
        Height limit h of eq. (5) [m].
    deposit : {"ahead", "behind", "split"}
        Where the pressed-out sand goes, see :data:`DEPOSIT_MODES`.

    Returns
    -------
    float
        The depth actually pressed [m].
    """
    depth_m = min(depth_m, z[cell] + limit_m)
    if depth_m <= 0.0:
        return 0.0
    z[cell] -= depth_m
    if deposit == "ahead":
        parts = ((1, depth_m),)
    elif deposit == "behind":
        parts = ((-1, depth_m),)
    elif deposit == "split":
        parts = ((1, 0.5 * depth_m), (-1, 0.5 * depth_m))
    else:
        raise ValueError(f"deposit must be one of {DEPOSIT_MODES}, not {deposit!r}")
    for step, volume in parts:
        _deposit(z, cell + step, step, volume, limit_m)
    return depth_m
