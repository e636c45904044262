"""Ripples against vehicle speed: the road's speed study.

One vehicle kind (the reference car by default) passes ``passages`` times over the
road at each speed of a sweep; what it leaves is measured as the rig's profiles are
(crest to trough, the 1-99 % range of the detrended stretch; the wavelength of the
spectral peak), and the same car then drives over that road
(:func:`corrugation.model.ride.ride_metrics`) for the time its tyre spends off the
snow.

**What runs it, and what that means.** The road here is the paper's road mode
(:func:`corrugation.model.road.simulate_road`, the spring-mass model carried to a
road by similarity): its speed below which nothing ripples is eq. (5)'s critical
speed, an *input* (``SnowParameters.critical_speed_kmh``, 8 km/h), and its
wavelength follows v / f of the wheel. The yielding bed of the wheel rig
(:mod:`corrugation.model.rig`, calibrated on measurements) does not yet make road
washboard (docs/MODEL.md, "Road mode on the yielding bed"), so the study says so:
``onset_speed_is_input`` is true and ``validated`` false, and :func:`speed_checks`
states which of issue 14's road targets the sweep meets.
"""

import math

import numpy as np

from corrugation.model import fleet as fleet_model
from corrugation.model import profile, ride, road
from corrugation.parallel import ordered_map

#: Default sweep [km/h]: from below the literature's 8 km/h onset to a fast road.
DEFAULT_SPEED_RANGE_KMH = (4.0, 60.0)
#: Speeds swept by default.
DEFAULT_POINTS = 12
#: Passages per speed by default (as ``vehicle-study``).
DEFAULT_PASSAGES = 300
#: Seeds of the initial roughness per speed (heights and rides averaged, median
#: waves).
DEFAULT_SEEDS = 3
#: The height field washboard reaches at most [m] (issue 14: "saturated crest to
#: trough <= 50 mm"; graded gravel and snow roads report 25-50 mm).
FIELD_MAX_HEIGHT_M = 0.05
#: The literature's washboard onset [km/h] and the factor within which a model's
#: onset is taken to agree with it [-] (issue 14; Taberlet et al. 2007).
LITERATURE_ONSET_KMH = 8.0
ONSET_AGREEMENT_FACTOR = 1.5


def _car(vehicle):
    """The reference car with the given vehicle keywords changed."""
    return {"sprung_mass_kg": road.REFERENCE_SPRUNG_MASS_KG,
            "suspension_frequency_hz": road.REFERENCE_SUSPENSION_HZ, "damping_ratio": 0.3,
            "unsprung_mass_kg": road.REFERENCE_UNSPRUNG_MASS_KG,
            "tyre_stiffness_n_per_m": road.REFERENCE_TYRE_STIFFNESS_N_PER_M} | vehicle


def lowest_stable_speed_kmh(snow=None, road_params=None, **vehicle):
    """The slowest speed the road mode's cells resolve for a vehicle [km/h].

    A vehicle takes ``dt = ds / v`` per cell and the scheme needs ``omega dt < 2``
    in contact (``road.check_stability``), so ``v > ds omega / 2``.

    Parameters
    ----------
    snow : road.SnowParameters, optional
        Its contact coefficient stiffens the contact.
    road_params : road.RoadParameters, optional
        Its cell length ds.
    **vehicle
        The vehicle's keywords of :func:`speed_point`.
    """
    snow = snow or road.SnowParameters()
    road_params = road_params or road.RoadParameters()
    car = _car(vehicle)
    mass, spring, _, _ = road.wheel_oscillator(
        car["sprung_mass_kg"], car["suspension_frequency_hz"], car["damping_ratio"],
        car["unsprung_mass_kg"], car["tyre_stiffness_n_per_m"])
    omega = math.sqrt((float(spring) + snow.force_coefficient_n_per_m) / float(mass))
    return road_params.cell_m * omega / 2.0 * fleet_model.KMH_PER_M_S


def speed_point(speed_kmh, *, passages=DEFAULT_PASSAGES, seeds=DEFAULT_SEEDS,
                snow=None, road_params=None, **vehicle):
    """What ``passages`` vehicles of one kind at one speed leave on the road.

    Parameters
    ----------
    speed_kmh : float
        Speed [km/h].
    passages : int, optional
        Passages, every one a new vehicle of the kind.
    seeds : int, optional
        Seeds 0, 1, ... of the initial roughness.
    snow : road.SnowParameters, optional
        Default: the similarity defaults.
    road_params : road.RoadParameters, optional
        Default: the 20 m stretch.
    **vehicle
        ``sprung_mass_kg``, ``suspension_frequency_hz``, ``damping_ratio``,
        ``unsprung_mass_kg``, ``tyre_stiffness_n_per_m`` (the reference car by
        default).

    Returns
    -------
    dict
        ``speed_kmh``; ``wavelength_m`` (stretch / median waves; null when flat);
        ``predicted_height_m`` (mean measured crest to trough [m]);
        ``has_ripples`` (the crest to trough has grown to
        :data:`corrugation.model.profile.RIPPLE_GROWTH_FACTOR` times the snow's
        initial roughness's, for the median seed); ``off_ground_fraction`` and
        ``load_variation`` of the same car driving over the roads it left (means).
    """
    snow = snow or road.SnowParameters()
    road_params = road_params or road.RoadParameters()
    car = _car(vehicle)
    speed_m_s = speed_kmh / fleet_model.KMH_PER_M_S
    one = road.passages(car["sprung_mass_kg"], car["suspension_frequency_hz"],
                        car["damping_ratio"], speed_m_s, snow, road_params,
                        unsprung_mass_kg=car["unsprung_mass_kg"],
                        tyre_stiffness_n_per_m=car["tyre_stiffness_n_per_m"])
    runs = [road.simulate_road(np.repeat(one, passages), snow, road_params.replace(seed=seed))
            for seed in range(seeds)]
    waves = [run.wave_number for run in runs]
    heights = [run.crest_trough_m() for run in runs]
    # Against the snow's own roughness: below eq. 5's critical speed the road mode
    # clips the initial profile flat, and a flat road has not rippled.
    rough = [road.measured_crest_trough_m(road.initial_road_profile_m(
        road_params.replace(seed=seed))) for seed in range(seeds)]
    grown = [height > 0 and height >= profile.RIPPLE_GROWTH_FACTOR * initial
             for height, initial in zip(heights, rough)]
    n = int(np.median(waves))
    point = {"speed_kmh": float(speed_kmh),
             "wavelength_m": road_params.length_m / n if n else None,
             "predicted_height_m": float(np.mean(heights)),
             "has_ripples": bool(np.median(grown) >= 0.5)}
    return point | ride.mean_ride_metrics(runs, speed_m_s, **car)


def onset_speed_kmh(points):
    """The lowest swept speed from which every faster point has ripples [km/h].

    Parameters
    ----------
    points : list of dict
        From :func:`speed_point`, in increasing speed.

    Returns
    -------
    float or None
        None when the fastest point has no ripples.
    """
    onset = None
    for p in reversed(points):
        if not p["has_ripples"]:
            break
        onset = p["speed_kmh"]
    return onset


def speed_checks(points, onset_kmh):
    """Which of issue 14's road targets a sweep meets.

    Parameters
    ----------
    points : list of dict
        From :func:`speed_point`, in increasing speed.
    onset_kmh : float or None
        From :func:`onset_speed_kmh`.

    Returns
    -------
    dict of bool
        ``onset_within_factor_of_literature`` (within
        :data:`ONSET_AGREEMENT_FACTOR` of :data:`LITERATURE_ONSET_KMH`),
        ``height_at_most_field_max`` (no point above :data:`FIELD_MAX_HEIGHT_M`),
        ``wavelength_lengthens_with_speed`` and ``height_rises_with_speed`` (never
        falling between rippled points; false with fewer than two).
    """
    rippled = [p for p in points if p["has_ripples"]]

    def rising(key):
        values = [p[key] for p in rippled if p[key] is not None]
        return len(values) >= 2 and all(b >= a for a, b in zip(values, values[1:]))
    return {
        "onset_within_factor_of_literature": onset_kmh is not None and (
            LITERATURE_ONSET_KMH / ONSET_AGREEMENT_FACTOR <= onset_kmh
            <= LITERATURE_ONSET_KMH * ONSET_AGREEMENT_FACTOR),
        "height_at_most_field_max": all(p["predicted_height_m"] <= FIELD_MAX_HEIGHT_M
                                        for p in points),
        "wavelength_lengthens_with_speed": rising("wavelength_m"),
        "height_rises_with_speed": rising("predicted_height_m")}


def speed_study(speed_range_kmh=DEFAULT_SPEED_RANGE_KMH, *, points=DEFAULT_POINTS,
                workers=None, progress=None, **kwargs):
    """Ripples, their height and the ride against speed, and the onset speed.

    Parameters
    ----------
    speed_range_kmh : tuple of float, optional
        Lowest and highest speed [km/h].
    points : int, optional
        Speeds swept, evenly spaced (>= 2).
    workers : int, optional
        Threads.
    progress : callable, optional
        ``progress(done, total)``.
    **kwargs
        ``passages``, ``seeds``, ``snow``, ``road_params`` and the vehicle's keywords
        of :func:`speed_point`.

    Returns
    -------
    dict
        ``points`` (:func:`speed_point` dicts), ``onset_speed_kmh``
        (:func:`onset_speed_kmh`), ``onset_speed_is_input`` (true: the road mode's
        eq. 5 critical speed sets it), ``critical_speed_kmh`` (that input),
        ``checks`` (:func:`speed_checks`), ``validated`` (false: the road mode's
        heights and onset are not checked against road measurements), ``passages``.
    """
    low, high = speed_range_kmh
    if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
        raise ValueError(f"speed range must have 0 < low < high, not {low}:{high}")
    if points < 2:
        raise ValueError(f"a speed study needs at least 2 speeds, not {points}")
    snow = kwargs.get("snow") or road.SnowParameters()
    vehicle = {k: v for k, v in kwargs.items() if k not in ("passages", "seeds")}
    slowest = lowest_stable_speed_kmh(**vehicle)
    if low <= slowest:
        raise ValueError(f"the road mode's cells resolve this vehicle only above "
                         f"{slowest:.1f} km/h; start the speed range above it, not at {low:g}")
    rows = ordered_map(lambda v: speed_point(v, **kwargs), np.linspace(low, high, points),
                       workers=workers, progress=progress)
    onset = onset_speed_kmh(rows)
    return {"points": rows, "onset_speed_kmh": onset, "onset_speed_is_input": True,
            "critical_speed_kmh": snow.critical_speed_kmh,
            "checks": speed_checks(rows, onset), "validated": False,
            "passages": int(kwargs.get("passages", DEFAULT_PASSAGES))}
