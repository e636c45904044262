"""The paper's Fig. 14 for a road vehicle: ripples against suspension frequency.

One vehicle type (masses, damping ratio, tyre, speed) passes again and again over
the road (every passage a new vehicle of the same kind); its suspension frequency
f_s is swept, the wave number and height of the ripples it leaves are counted, and
eq. (8), ``n = alpha f^beta``, is fitted to f_s. As in the paper, the spring
changes and the damper stays (sized for the reference car's 1.2 Hz at the given
damping ratio). The simulated oscillator is the
vehicle's wheel (``road.wheel_oscillator``): a stiffer suspension raises the wheel-hop
frequency, as a stiffer spring raises the lab oscillator's.

The paper's conclusion is that a softer suspension makes fewer ripples (its
criterion is the wave number alone, with the final height "nearly identical" across
f). On a road with a real suspension's damping the heights differ too, so the band
recommended here is chosen from what the ripples do to the vehicle that made them:
the same quarter car drives over the road it left (:mod:`corrugation.model.ride`:
the tyre in series with the snow, its static load, lift-off allowed), and the band
is the one of the least rms wheel-load variation (the dynamic load coefficient;
then the least time off the snow, then the lowest ripples). The vertical
acceleration of a wheel that would follow a sine of the ripples' height and
wavelength, ``a = (H / 2) (2 pi v / lambda)^2`` [m/s^2], is still reported
(``vertical_acceleration_m_s2``) but chooses nothing: a tyre does not follow short
ripples, it leaves them (issue 14).
"""

import numpy as np

from corrugation.model import fleet as fleet_model
from corrugation.model import powerlaw, ride, road
from corrugation.parallel import ordered_map

#: Default frequency range of the study [Hz] (the paper's Fig. 14: about 1 to 5.6 Hz).
DEFAULT_FREQUENCY_RANGE_HZ = (1.0, 5.6)
#: Default speed of the study [km/h]: the default fleet's car speed at a gate.
DEFAULT_SPEED_KMH = 20.0
#: Frequencies swept by default.
DEFAULT_POINTS = 12
#: Passages of the study by default: enough for the ripples to near their height
#: limit at every frequency of the default range (the paper's run: 144 revolutions).
DEFAULT_PASSAGES = 300
#: Seeds of the initial roughness per frequency (heights averaged, median waves).
DEFAULT_SEEDS = 3
#: A frequency belongs to the recommended band when its wheel-load variation is
#: within this fraction of the range above the smallest [-].
BAND_TOLERANCE = 0.1


def vertical_acceleration_m_s2(height_m, wavelength_m, speed_m_s):
    """Acceleration amplitude of a wheel following sinusoidal ripples [m/s^2].

    ``a = (H / 2) (2 pi v / lambda)^2``; 0 on a flat road (infinite wavelength).

    Parameters
    ----------
    height_m : float
        Crest-to-trough height H [m].
    wavelength_m : float
        Wavelength lambda [m].
    speed_m_s : float
        Speed v [m/s].
    """
    if not np.isfinite(wavelength_m):
        return 0.0
    return 0.5 * height_m * (2.0 * np.pi * speed_m_s / wavelength_m) ** 2


def study_point(frequency_hz, *, speed_kmh=DEFAULT_SPEED_KMH,
                mass_kg=road.REFERENCE_SPRUNG_MASS_KG, damping_ratio=0.3,
                unsprung_mass_kg=road.REFERENCE_UNSPRUNG_MASS_KG,
                tyre_stiffness_n_per_m=road.REFERENCE_TYRE_STIFFNESS_N_PER_M,
                damper_frequency_hz=road.REFERENCE_SUSPENSION_HZ, snow=None,
                road_params=None, passages=DEFAULT_PASSAGES, seeds=DEFAULT_SEEDS):
    """Ripples left by ``passages`` vehicles of one kind (mean over seeds).

    Parameters
    ----------
    frequency_hz : float
        Suspension (body-bounce) frequency f_s [Hz].
    speed_kmh : float, optional
        Speed [km/h].
    mass_kg : float, optional
        Quarter-car sprung mass [kg] (default: the reference car's 300 kg).
    damping_ratio : float, optional
        Suspension damping ratio [-].
    unsprung_mass_kg : float, optional
        Unsprung mass of a wheel [kg].
    tyre_stiffness_n_per_m : float, optional
        Tyre vertical stiffness [N/m].
    damper_frequency_hz : float, optional
        Suspension frequency the damper is sized for [Hz] (default the reference
        car's 1.2 Hz): the sweep changes the spring and keeps the damper, as the
        paper's Fig. 14 changes k at a fixed c.
    snow : road.SnowParameters, optional
        Default: the similarity defaults.
    road_params : road.RoadParameters, optional
        Default: the 20 m stretch.
    passages : int, optional
        Number of passages.
    seeds : int, optional
        Seeds 0, 1, ... of the initial roughness.

    Returns
    -------
    dict
        ``frequency_hz``, ``wheel_hop_hz`` (the simulated wheel's natural frequency,
        eq. 7), ``wave_number`` (median waves on the stretch), ``wavelength_m``
        (stretch / waves), ``predicted_height_m`` (mean crest to trough measured
        after the last passage), ``vertical_acceleration_m_s2`` (of a wheel that
        would follow a sine of that height and wavelength), and the ride of the same
        vehicle over the roads it left (:func:`corrugation.model.ride.ride_metrics`,
        means over the seeds): ``off_ground_fraction`` and ``load_variation``.
    """
    snow = snow or road.SnowParameters()
    road_params = road_params or road.RoadParameters()
    speed_m_s = speed_kmh / fleet_model.KMH_PER_M_S
    one = road.passages(mass_kg, frequency_hz, damping_ratio, speed_m_s, snow, road_params,
                        unsprung_mass_kg=unsprung_mass_kg,
                        tyre_stiffness_n_per_m=tyre_stiffness_n_per_m,
                        damper_frequency_hz=damper_frequency_hz)
    runs = [road.simulate_road(np.repeat(one, passages), snow, road_params.replace(seed=seed))
            for seed in range(seeds)]
    waves = [run.wave_number for run in runs]
    heights = [run.crest_trough_m() for run in runs]
    n = int(np.median(waves))
    wavelength = road_params.length_m / n if n else float("inf")
    height = float(np.mean(heights))
    point = {"frequency_hz": float(frequency_hz), "wheel_hop_hz": float(one["frequency_hz"][0]),
             "wave_number": n, "wavelength_m": wavelength, "predicted_height_m": height,
             "vertical_acceleration_m_s2": float(
                 vertical_acceleration_m_s2(height, wavelength, speed_m_s))}
    return point | ride.mean_ride_metrics(
        runs, speed_m_s, sprung_mass_kg=mass_kg, suspension_frequency_hz=frequency_hz,
        damping_ratio=damping_ratio, unsprung_mass_kg=unsprung_mass_kg,
        tyre_stiffness_n_per_m=tyre_stiffness_n_per_m, damper_frequency_hz=damper_frequency_hz)


def recommended_band(points, tolerance=BAND_TOLERANCE):
    """The contiguous frequency band around the least wheel-load variation.

    Parameters
    ----------
    points : list of dict
        From :func:`study_point`, in increasing frequency.
    tolerance : float, optional
        Share of the load-variation range above the minimum still accepted [-].

    Returns
    -------
    list of float
        ``[low, high]`` [Hz].
    """
    severity = np.array([p["load_variation"] for p in points])
    off = np.array([p["off_ground_fraction"] for p in points])
    heights = np.array([p["predicted_height_m"] for p in points])
    limit = severity.min() + tolerance * (severity.max() - severity.min())
    ok = severity <= limit
    # The best point: least load variation, then least time off the snow, then the
    # lowest ripples; grow the band around it.
    best = min(np.flatnonzero(ok), key=lambda i: (severity[i], off[i], heights[i]))
    low = high = best
    while low > 0 and ok[low - 1]:
        low -= 1
    while high < len(points) - 1 and ok[high + 1]:
        high += 1
    return [points[low]["frequency_hz"], points[high]["frequency_hz"]]


def vehicle_study(frequency_range_hz=DEFAULT_FREQUENCY_RANGE_HZ, *,
                  speed_kmh=DEFAULT_SPEED_KMH, points=DEFAULT_POINTS, workers=None,
                  progress=None, **kwargs):
    """The Fig. 14 relation for a road vehicle, its eq. (8) fit and the best band.

    Parameters
    ----------
    frequency_range_hz : tuple of float, optional
        Lowest and highest suspension frequency [Hz].
    speed_kmh : float, optional
        Vehicle speed [km/h].
    points : int, optional
        Frequencies swept, evenly spaced (>= 2).
    workers : int, optional
        Threads.
    progress : callable, optional
        ``progress(done, total)``.
    **kwargs
        ``mass_kg``, ``damping_ratio``, ``unsprung_mass_kg``,
        ``tyre_stiffness_n_per_m``, ``snow``, ``road_params``, ``passages``, ``seeds``
        of :func:`study_point`.

    Returns
    -------
    dict
        ``points`` (list of :func:`study_point` dicts), ``fit`` (``alpha``, ``beta``,
        ``r2`` of eq. 8 in the suspension frequency over the rippled points, or
        None), ``fit_wheel_hop`` (eq. 8 in the wheel-hop frequency, the simulated
        oscillator's own, as the paper fits its oscillator's),
        ``recommended_frequency_hz`` ([low, high]), ``speed_kmh``.
    """
    low, high = frequency_range_hz
    if not 0 < low < high:
        raise ValueError(f"frequency range must have 0 < low < high, not {low}:{high}")
    if points < 2:
        raise ValueError(f"a vehicle study needs at least 2 frequencies, not {points}")
    if not speed_kmh > 0:
        raise ValueError(f"speed must be > 0 km/h, not {speed_kmh}")
    frequencies = np.linspace(low, high, points)
    rows = ordered_map(lambda f: study_point(f, speed_kmh=speed_kmh, **kwargs),
                       frequencies, workers=workers, progress=progress)
    rippled = [p for p in rows if p["wave_number"] > 0]

    def eq8(key):
        try:
            return powerlaw.fit_power_law([p[key] for p in rippled],
                                          [p["wave_number"] for p in rippled])
        except ValueError:
            return None
    return {"points": rows, "fit": eq8("frequency_hz"),
            "fit_wheel_hop": eq8("wheel_hop_hz"),
            "recommended_frequency_hz": recommended_band(rows), "speed_kmh": float(speed_kmh)}
