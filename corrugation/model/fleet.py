"""A site's fleet mix and the passages of a day's traffic.

A fleet is a set of vehicle classes (cars, vans, buses...), each with its share of
the traffic, a quarter-car sprung mass, a suspension damping ratio, and normal
distributions of natural frequency (eq. 7) and speed. A day's passages are drawn
hour by hour in the order of the traffic counts: the vehicles counted in each
qualifying hour, each of a class drawn by share, with its own frequency and speed.

The default fleet (:data:`DEFAULT_FLEET`) is this project's assumption for a campus
toll gate, not the paper's (the paper gives traffic volumes only): passenger-car
body-bounce frequencies of 1-1.5 Hz, damping ratios of 0.2-0.4, and unsprung masses
and tyre stiffnesses that put the wheel hop at 10-12 Hz are the usual ranges of ride
engineering (Gillespie, *Fundamentals of Vehicle Dynamics*, SAE 1992, ch. 5); speeds
of 20 km/h are assumed for vehicles slowing at a gate. Each vehicle is simulated as
its wheel (``road.wheel_oscillator``, docs/MODEL.md "Road mode").
"""

import dataclasses
import math

import numpy as np

from corrugation.model import road

#: Kilometres per hour in one metre per second.
KMH_PER_M_S = 3.6

#: The default fleet (see the module docstring): per class, share of the traffic,
#: suspension (body-bounce) frequency and speed as mean and standard deviation,
#: quarter-car sprung mass [kg], damping ratio [-], unsprung mass of a wheel [kg] and
#: tyre vertical stiffness [N/m] (a bus: twin rear tyres on a heavy axle).
DEFAULT_FLEET = {
    "car": {"share": 0.85, "frequency_hz": {"mean": road.REFERENCE_SUSPENSION_HZ, "sd": 0.15},
            "speed_kmh": {"mean": 20.0, "sd": 5.0},
            "mass_kg": road.REFERENCE_SPRUNG_MASS_KG, "damping_ratio": 0.3,
            "unsprung_mass_kg": road.REFERENCE_UNSPRUNG_MASS_KG,
            "tyre_stiffness_n_per_m": road.REFERENCE_TYRE_STIFFNESS_N_PER_M},
    "van": {"share": 0.10, "frequency_hz": {"mean": 1.5, "sd": 0.2},
            "speed_kmh": {"mean": 20.0, "sd": 5.0}, "mass_kg": 450.0,
            "damping_ratio": 0.3, "unsprung_mass_kg": 60.0,
            "tyre_stiffness_n_per_m": 250_000.0},
    "bus": {"share": 0.05, "frequency_hz": {"mean": 1.5, "sd": 0.2},
            "speed_kmh": {"mean": 15.0, "sd": 4.0}, "mass_kg": 3000.0,
            "damping_ratio": 0.25, "unsprung_mass_kg": 400.0,
            "tyre_stiffness_n_per_m": 1_600_000.0},
}

#: Draws are kept within this many standard deviations of the mean [-].
TRUNCATION_SD = 2.0
#: Slowest speed drawn [km/h]: a vehicle crawling through the gate.
MIN_SPEED_KMH = 5.0
#: Softest suspension drawn [Hz].
MIN_FREQUENCY_HZ = 0.3
#: Passages simulated per day (more are represented by scaling): a busy gate
#: day's qualifying hours (10 h at 150 vehicles/h) without scaling, and an ensemble
#: of 200 within the 5 s budget (benchmarks/bench_road.py).
DEFAULT_MAX_PASSAGES = 1500
#: Largest passage scale [-]: a busier day simulates more passages rather than
#: scale further. Against unscaled runs of a 13,000-vehicle day, scales of 2, 3 and
#: 4 gave median heights -1 %, +20 % and +68 % off (docs/MODEL.md, "Passage
#: scaling"); at 26 the pressing flattened the road.
MAX_PASSAGE_SCALE = 2.0


@dataclasses.dataclass(frozen=True)
class VehicleClass:
    """One class of the fleet mix.

    Parameters
    ----------
    name : str
        e.g. "car".
    share : float
        Share of the traffic [-]; shares are normalised over the fleet.
    frequency_mean_hz, frequency_sd_hz : float
        Suspension (body-bounce) frequency f_s: mean and standard deviation [Hz].
    speed_mean_kmh, speed_sd_kmh : float
        Speed: mean and standard deviation [km/h].
    mass_kg : float
        Quarter-car sprung mass M [kg].
    damping_ratio : float
        Suspension damping ratio zeta [-]; ``c = 2 zeta sqrt(k_s M)``.
    unsprung_mass_kg : float, optional
        Unsprung mass of one wheel [kg] (default ``road.default_unsprung_mass_kg``).
    tyre_stiffness_n_per_m : float, optional
        Tyre vertical stiffness [N/m] (default
        ``road.default_tyre_stiffness_n_per_m``).
    """

    name: str
    share: float
    frequency_mean_hz: float
    frequency_sd_hz: float
    speed_mean_kmh: float
    speed_sd_kmh: float
    mass_kg: float
    damping_ratio: float
    unsprung_mass_kg: float = None
    tyre_stiffness_n_per_m: float = None

    def __post_init__(self):
        if self.unsprung_mass_kg is None and isinstance(self.mass_kg, (int, float)):
            object.__setattr__(self, "unsprung_mass_kg",
                               road.default_unsprung_mass_kg(self.mass_kg))
        if self.tyre_stiffness_n_per_m is None and isinstance(self.mass_kg, (int, float)):
            object.__setattr__(self, "tyre_stiffness_n_per_m",
                               road.default_tyre_stiffness_n_per_m(self.mass_kg))
        for name in ("share", "frequency_mean_hz", "frequency_sd_hz", "speed_mean_kmh",
                     "speed_sd_kmh", "mass_kg", "damping_ratio", "unsprung_mass_kg",
                     "tyre_stiffness_n_per_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"fleet class {self.name!r}: {name} must be a number "
                                 f">= 0, not {value!r}")
        for name in ("frequency_mean_hz", "speed_mean_kmh", "mass_kg", "unsprung_mass_kg"):
            if not getattr(self, name) > 0:
                raise ValueError(f"fleet class {self.name!r}: {name} must be > 0")

    def replace(self, **changes):
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def fleet_from_config(table):
    """Vehicle classes from a site's ``[fleet.<class>]`` tables (or the default).

    Parameters
    ----------
    table : dict
        Class name -> ``{"share", "frequency_hz": {"mean", "sd"},
        "speed_kmh": {"mean", "sd"}, "mass_kg", "damping_ratio"}``.

    Returns
    -------
    tuple of VehicleClass
    """
    classes = []
    for name, spec in table.items():
        try:
            classes.append(VehicleClass(
                name=name, share=spec["share"],
                frequency_mean_hz=spec["frequency_hz"]["mean"],
                frequency_sd_hz=spec["frequency_hz"].get("sd", 0.0),
                speed_mean_kmh=spec["speed_kmh"]["mean"],
                speed_sd_kmh=spec["speed_kmh"].get("sd", 0.0),
                mass_kg=spec["mass_kg"], damping_ratio=spec["damping_ratio"],
                unsprung_mass_kg=spec.get("unsprung_mass_kg"),
                tyre_stiffness_n_per_m=spec.get("tyre_stiffness_n_per_m")))
        except (KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"fleet class {name!r}: needs share, frequency_hz = {{mean, sd}},"
                             f" speed_kmh = {{mean, sd}}, mass_kg and damping_ratio"
                             f" (missing or malformed {exc})") from None
    if not classes or sum(c.share for c in classes) <= 0:
        raise ValueError("a fleet needs at least one class with a share > 0")
    return tuple(classes)


def _truncated_normal(rng, mean, sd, size, minimum):
    values = rng.normal(mean, sd, size) if sd > 0 else np.full(size, float(mean))
    low = max(minimum, mean - TRUNCATION_SD * sd)
    return np.clip(values, low, mean + TRUNCATION_SD * sd)


def passages_per_hour(vehicles_per_hour, max_passages, max_scale=MAX_PASSAGE_SCALE):
    """Simulated passages of each hour and the passage scale.

    Parameters
    ----------
    vehicles_per_hour : sequence of float
        Vehicles counted in each qualifying hour, in time order.
    max_passages : int
        Passages simulated when the day has more vehicles, unless that would
        scale each passage beyond ``max_scale``.
    max_scale : float, optional
        Largest passage scale [-] (>= 1).

    Returns
    -------
    counts : numpy.ndarray of int
        Simulated passages per hour; they sum to ``min(total, max(max_passages,
        ceil(total / max_scale)))``, shared out by largest remainder.
    scale : float
        Real passages per simulated passage (>= 1).
    """
    vehicles = np.asarray(vehicles_per_hour, dtype=float)
    if np.any(~np.isfinite(vehicles) | (vehicles < 0)):
        raise ValueError("vehicle counts must be >= 0")
    total = int(round(vehicles.sum()))
    if total == 0:
        return np.zeros(vehicles.size, dtype=np.int64), 1.0
    if not max_scale >= 1.0:
        raise ValueError(f"the largest passage scale must be >= 1, not {max_scale}")
    simulated = min(total, max(int(max_passages), math.ceil(total / max_scale)))
    exact = vehicles * simulated / vehicles.sum()
    counts = np.floor(exact).astype(np.int64)
    short = simulated - counts.sum()
    counts[np.argsort(-(exact - counts), kind="stable")[:short]] += 1
    return counts, total / simulated


def day_passages(fleet, vehicles_per_hour, snow, road_params, *, seed=0,
                 max_passages=DEFAULT_MAX_PASSAGES, max_passage_scale=MAX_PASSAGE_SCALE,
                 speed_limit_kmh=None, frequency_factor=1.0):
    """The passages of a day's qualifying hours, drawn from the fleet mix.

    Parameters
    ----------
    fleet : sequence of VehicleClass
        The fleet mix.
    vehicles_per_hour : sequence of float
        Vehicles in each qualifying hour, in time order.
    snow : road.SnowParameters
        Sets each passage's height limit.
    road_params : road.RoadParameters
        Sets the cell length.
    seed : int, optional
        Seed of the draws.
    max_passages : int, optional
        Simulated passages at most; more real ones are represented by scaling
        (``road.simulate_road``'s ``passage_scale``).
    max_passage_scale : float, optional
        Largest passage scale (see :func:`passages_per_hour`).
    speed_limit_kmh : float, optional
        Vehicles drawn faster are driven at this speed [km/h].
    frequency_factor : float, optional
        Multiplies every vehicle's suspension frequency [-]: softer or stiffer
        springs across the fleet, each with its damper kept (as the paper's Fig. 14
        changes k at a fixed c); the wheel hop follows.

    Returns
    -------
    passages : numpy.ndarray
        Of ``road.PASSAGE_DTYPE``.
    scale : float
        Real passages per simulated passage.
    """
    counts, scale = passages_per_hour(vehicles_per_hour, max_passages, max_passage_scale)
    n = int(counts.sum())
    rng = np.random.default_rng(seed)
    shares = np.array([c.share for c in fleet], dtype=float)
    cls = rng.choice(len(fleet), size=n, p=shares / shares.sum())
    f = np.empty(n)
    v = np.empty(n)
    for i, c in enumerate(fleet):
        pick = cls == i
        f[pick] = _truncated_normal(rng, c.frequency_mean_hz, c.frequency_sd_hz,
                                    pick.sum(), MIN_FREQUENCY_HZ)
        v[pick] = _truncated_normal(rng, c.speed_mean_kmh, c.speed_sd_kmh, pick.sum(),
                                    MIN_SPEED_KMH)
    if speed_limit_kmh is not None:
        v = np.minimum(v, speed_limit_kmh)
    def per_vehicle(name):
        return np.array([getattr(c, name) for c in fleet], dtype=float)[cls]
    out = road.passages(per_vehicle("mass_kg"), f * frequency_factor,
                        per_vehicle("damping_ratio"), v / KMH_PER_M_S, snow, road_params,
                        unsprung_mass_kg=per_vehicle("unsprung_mass_kg"),
                        tyre_stiffness_n_per_m=per_vehicle("tyre_stiffness_n_per_m"),
                        damper_frequency_hz=f, vehicle_class=cls)
    return out, scale


def reference_vehicle(fleet):
    """The class with the largest share (the fleet's typical vehicle)."""
    return max(fleet, key=lambda c: c.share)
