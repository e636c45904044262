"""How a vehicle rides a rippled road: time off the snow and wheel-load variation.

The physical metrics of a rippled road for the people on it (issue 14, point 3),
in place of a vertical acceleration estimated from a sine. A quarter car drives
once over a road profile with the kernel of :mod:`corrugation.model.rolling`: the
body on its suspension, the wheel, the tyre *in series* with the road (when the
tread leaves the snow the tyre carries nothing), the whole static load
``(m_s + m_u + m_t) g`` on the road, lift-off allowed. The road does not yield
during the ride (what the passages do to the snow is the road model's part); it
answers elastically (:data:`RIDE_SURFACE`).

Two metrics, both from the vehicle-dynamics literature on rough roads:

* ``off_ground_fraction``: the share of the time the tread is off the snow [-]: no
  grip for braking or steering while it lasts;
* ``load_variation``: the rms of the road's load on the tyre over the static load
  [-], the *dynamic load coefficient* (Sweatman 1983; Cole & Cebon, *Proc. IMechE*
  D 210, 1996): grip and ride both worsen as it grows; 0 on a smooth road, about 1
  when the wheel hops clear of every crest.
"""

import math

import numpy as np

from corrugation.model import bed as bed_law
from corrugation.model import road, rolling

#: The reference car's wheel (assumptions): rolling radius [m] (as the snow's
#: ``wheel_radius_m``), tread width [m] (a 185-section tyre), the tread's share of
#: the unsprung mass that the tyre's stiffness separates from the rim [kg], and the
#: tyre's damping ratio [-] (tyres are lightly damped: Gillespie 1992, ch. 5).
WHEEL_RADIUS_M = 0.3
WHEEL_WIDTH_M = 0.18
TREAD_MASS_KG = 4.0
TYRE_DAMPING_RATIO = 0.05

#: A packed-snow road that does not yield over one ride: the bed law with no
#: compaction left (at its densest packing), a bearing capacity no tyre reaches and
#: nothing pushed; its elastic modulus of subgrade reaction 50 MN/m^3 (assumption:
#: a stiff packed snow; the metrics move by less than a quarter between 50 and
#: 100 MN/m^3, tests/model/test_ride.py; a softer 25 MN/m^3 road, its patch
#: sinking deeper, smooths the shortest ripples at speed).
RIDE_SURFACE = bed_law.BedMaterial(
    name="packed snow road (unyielding over one ride)", grain_density_kg_m3=917.0,
    min_density_kg_m3=300.0, max_density_kg_m3=600.0, friction_angle_cv_deg=30.0,
    friction_angle_gain_deg=5.0, cohesion_pa=0.0, repose_deg=79.0,
    winkler_modulus_pa_per_m=50e6, compression_index=0.1,
    compaction_reference_density_kg_m3=600.0, compaction_reference_pa=1e9,
    compaction_depth_m=0.05, bearing_coefficient=1e9, inertia_coefficient=0.0,
    lateral_share=0.0)


def quarter_car_passages(speed_m_s, passages=1, *,
                         sprung_mass_kg=road.REFERENCE_SPRUNG_MASS_KG,
                         suspension_frequency_hz=road.REFERENCE_SUSPENSION_HZ,
                         damping_ratio=0.3,
                         unsprung_mass_kg=road.REFERENCE_UNSPRUNG_MASS_KG,
                         tyre_stiffness_n_per_m=road.REFERENCE_TYRE_STIFFNESS_N_PER_M,
                         damper_frequency_hz=None, wheel_radius_m=WHEEL_RADIUS_M,
                         wheel_width_m=WHEEL_WIDTH_M, tread_mass_kg=TREAD_MASS_KG,
                         tyre_damping_ratio=TYRE_DAMPING_RATIO):
    """One quarter car driving ``passages`` times round a periodic road.

    Parameters
    ----------
    speed_m_s : float
        Speed [m/s].
    passages : int, optional
        Passages; each after the first continues the car's motion.
    sprung_mass_kg : float, optional
        Quarter-car sprung mass M [kg].
    suspension_frequency_hz : float, optional
        Body-bounce frequency f_s [Hz]; ``k_s = M (2 pi f_s)^2`` (eq. 7).
    damping_ratio : float, optional
        Suspension damping ratio [-], the damper sized at ``damper_frequency_hz``.
    unsprung_mass_kg : float, optional
        Wheel, axle and brake [kg].
    tyre_stiffness_n_per_m : float, optional
        Tyre vertical stiffness k_t [N/m]; 0 for a rigid wheel.
    damper_frequency_hz : float, optional
        Suspension frequency the damper is sized for [Hz] (default f_s).
    wheel_radius_m, wheel_width_m : float, optional
        Rolling radius and tread width [m].
    tread_mass_kg : float, optional
        Mass of the tread the tyre joins to the wheel [kg].
    tyre_damping_ratio : float, optional
        Damping ratio of the tyre on the wheel [-].

    Returns
    -------
    numpy.ndarray
        Of :data:`corrugation.model.rolling.PASSAGE_DTYPE`. The tread's flat patch is
        the static contact of the tyre, half length ``sqrt(2 R delta)`` with
        ``delta = (M + m) g / k_t`` its static deflection.
    """
    _, _, c_s, _ = road.wheel_oscillator(sprung_mass_kg, suspension_frequency_hz,
                                         damping_ratio, unsprung_mass_kg,
                                         tyre_stiffness_n_per_m, damper_frequency_hz)
    out = np.zeros(passages, dtype=rolling.PASSAGE_DTYPE)
    out["speed_m_s"] = speed_m_s
    out["sprung_mass_kg"] = sprung_mass_kg
    out["suspension_n_per_m"] = road.suspension_stiffness_n_per_m(
        sprung_mass_kg, suspension_frequency_hz)
    out["suspension_n_s_per_m"] = c_s
    out["unsprung_mass_kg"] = unsprung_mass_kg
    out["tyre_n_per_m"] = tyre_stiffness_n_per_m
    out["tyre_n_s_per_m"] = 2.0 * tyre_damping_ratio * math.sqrt(
        tyre_stiffness_n_per_m * unsprung_mass_kg)
    out["tread_mass_kg"] = tread_mass_kg
    out["wheel_radius_m"] = wheel_radius_m
    out["wheel_width_m"] = wheel_width_m
    if tyre_stiffness_n_per_m > 0:
        deflection = (sprung_mass_kg + unsprung_mass_kg) * bed_law.GRAVITY_M_S2 / (
            tyre_stiffness_n_per_m)
        out["flat_half_length_m"] = math.sqrt(2.0 * wheel_radius_m * deflection)
    out["continues"] = True
    out["continues"][0] = False
    return out


def ride_metrics(profile_m, cell_length_m, speed_m_s, *, surface=RIDE_SURFACE,
                 **vehicle):
    """How a quarter car rides a periodic road profile at a speed.

    The car drives round the profile twice; the first lap settles it from rest
    and the second is measured.

    Parameters
    ----------
    profile_m : numpy.ndarray
        Heights of the road's cells [m] (periodic).
    cell_length_m : float
        Cell length [m].
    speed_m_s : float
        Speed [m/s].
    surface : bed.BedMaterial, optional
        The road's elastic response (default :data:`RIDE_SURFACE`).
    **vehicle
        Keywords of :func:`quarter_car_passages` (the reference car by default).

    Returns
    -------
    dict
        ``off_ground_fraction`` [-] and ``load_variation`` [-] of the measured lap.
    """
    if not (math.isfinite(speed_m_s) and speed_m_s > 0):
        raise ValueError(f"speed must be > 0 m/s, not {speed_m_s}")
    run = rolling.roll(np.asarray(profile_m, dtype=np.float64), surface.max_density_kg_m3,
                       quarter_car_passages(speed_m_s, 2, **vehicle), surface,
                       cell_length_m)
    return {"off_ground_fraction": float(run["off_ground_fraction"][-1]),
            "load_variation": float(run["load_variation"][-1])}


def mean_ride_metrics(runs, speed_m_s, **vehicle):
    """:func:`ride_metrics` over the final roads of several runs, averaged.

    Parameters
    ----------
    runs : list of road.RoadSimulation
        The runs (seeds of one study point).
    speed_m_s : float
        Speed [m/s].
    **vehicle
        Keywords of :func:`quarter_car_passages`.

    Returns
    -------
    dict
        Mean ``off_ground_fraction`` [-] and ``load_variation`` [-].
    """
    rides = [ride_metrics(run.final_profile_m, run.cell_length_m, speed_m_s, **vehicle)
             for run in runs]
    return {key: float(np.mean([r[key] for r in rides]))
            for key in ("off_ground_fraction", "load_variation")}
