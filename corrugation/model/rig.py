"""Wheel-rig mode: a free wheel going round a circular sand bed.

The lab rig of the washboard literature (Taberlet et al. 2007; Bitbol et al. 2009;
the wheel rig of Ibagón et al. whose measurements are in
``../shared/data/validation``): a wheel on an arm, free to move up and down, no
spring, rolls round a circular bed at constant speed; its weight presses the bed.
Each revolution is one passage of :func:`corrugation.model.rolling.roll` that
continues the wheel's motion; the bed is measured after each pass as the rig's
laser profiles are (:func:`corrugation.model.profile.measure_profile`, periodic,
waves longer than half the track removed).

The rig's wheel is not described by the source: its radius and width are stated
assumptions (:data:`DEFAULT_WHEEL_RADIUS_M`, :data:`DEFAULT_WHEEL_WIDTH_M`), as is the
rough bed a scraper leaves (:data:`INITIAL_ROUGHNESS_M`,
:data:`ROUGHNESS_LENGTH_M`). The bed law's two free coefficients and its lateral
share are calibrated on the speed series only (docs/MODEL.md, "Calibration");
mass and bed density act through the physics alone.
"""

import dataclasses
import math

import numpy as np

from corrugation.model import bed as bed_law
from corrugation.model import profile, rolling

#: The rig's wheel (assumptions: the source gives only its 1.2 kg): radius [m] and
#: width [m] of a small lab wheel.
DEFAULT_WHEEL_RADIUS_M = 0.125
DEFAULT_WHEEL_WIDTH_M = 0.05
#: The rig's track: circumference [m], wheel mass [kg], bed density [kg/m^3] and
#: passes of the shared speed series.
DEFAULT_TRACK_LENGTH_M = 4.46
DEFAULT_WHEEL_MASS_KG = 1.2
DEFAULT_BED_DENSITY_KG_M3 = 1740.0
DEFAULT_PASSES = 80
#: Bed cell [m]: 2 mm, a tenth of the shortest ripple the rig shows (0.21 m) over
#: ten, and a tenth of the wheel's footprint.
DEFAULT_CELL_LENGTH_M = 0.002
#: The levelled bed before the first pass: Gaussian roughness of this rms [m] with
#: this correlation length [m] (assumptions; the rig's pass-5 rms at the speeds
#: where nothing grows is 0.41-0.55 mm).
INITIAL_ROUGHNESS_M = 0.0005
ROUGHNESS_LENGTH_M = 0.02
#: A simulated bed "has ripples" by the rule of simulated profiles
#: (:data:`corrugation.model.profile.RIPPLE_GROWTH_FACTOR`).
RIPPLE_CREST_TROUGH_FACTOR = profile.RIPPLE_GROWTH_FACTOR


@dataclasses.dataclass(frozen=True)
class RigParameters:
    """One wheel-rig run.

    Parameters
    ----------
    speed_m_s : float
        Wheel speed over the bed [m/s].
    wheel_mass_kg : float
        Mass of the wheel and what presses it: its weight is the load [kg].
    bed_density_kg_m3 : float
        Bulk density of the prepared bed [kg/m^3].
    track_length_m : float
        Circumference of the bed [m].
    passes : int
        Revolutions of the wheel.
    seed : int
        Seed of the initial roughness.
    wheel_radius_m, wheel_width_m : float
        The wheel [m] (assumptions, see the module docstring).
    cell_length_m : float
        Bed cell [m].
    initial_roughness_m, roughness_length_m : float
        The levelled bed: rms [m] and correlation length [m] of its roughness.
    material : bed.BedMaterial
        The bed (default :data:`corrugation.model.bed.DRY_SAND`).
    """

    speed_m_s: float
    wheel_mass_kg: float = DEFAULT_WHEEL_MASS_KG
    bed_density_kg_m3: float = DEFAULT_BED_DENSITY_KG_M3
    track_length_m: float = DEFAULT_TRACK_LENGTH_M
    passes: int = DEFAULT_PASSES
    seed: int = 0
    wheel_radius_m: float = DEFAULT_WHEEL_RADIUS_M
    wheel_width_m: float = DEFAULT_WHEEL_WIDTH_M
    cell_length_m: float = DEFAULT_CELL_LENGTH_M
    initial_roughness_m: float = INITIAL_ROUGHNESS_M
    roughness_length_m: float = ROUGHNESS_LENGTH_M
    material: bed_law.BedMaterial = bed_law.DRY_SAND

    def __post_init__(self):
        for name in ("speed_m_s", "wheel_mass_kg", "track_length_m", "wheel_radius_m",
                     "wheel_width_m", "cell_length_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, not {value!r}")
        for name in ("initial_roughness_m", "roughness_length_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0, not {value!r}")
        self.material.check_density(self.bed_density_kg_m3)
        if not (isinstance(self.passes, int) and self.passes >= 1):
            raise ValueError(f"passes must be a whole number >= 1, not {self.passes!r}")
        if self.cells < 16:
            raise ValueError(f"a {self.track_length_m} m track of {self.cell_length_m} m "
                             f"cells has only {self.cells} cells; use smaller cells")

    @property
    def cells(self):
        """Cells of the bed."""
        return round(self.track_length_m / self.cell_length_m)

    @property
    def cell_m(self):
        """Cell length as simulated, track / cells [m]."""
        return self.track_length_m / self.cells

    def replace(self, **changes):
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def initial_bed_m(params):
    """The levelled bed: seeded Gaussian roughness, correlated over a length [m].

    Parameters
    ----------
    params : RigParameters
        Its cells, roughness and seed.

    Returns
    -------
    numpy.ndarray
        Heights [m], mean 0, rms ``params.initial_roughness_m``.
    """
    cells = params.cells
    white = np.random.default_rng(params.seed).normal(0.0, 1.0, cells)
    if params.initial_roughness_m == 0:
        return np.zeros(cells)
    k = np.fft.rfftfreq(cells, params.cell_m)
    z = np.fft.irfft(np.fft.rfft(white) * np.exp(-(k * params.roughness_length_m) ** 2),
                     cells)
    z -= z.mean()
    return z * (params.initial_roughness_m / z.std())


def rig_passages(params):
    """The rig's passes: one free wheel (no body, no tyre), each pass continuing."""
    out = np.zeros(params.passes, dtype=rolling.PASSAGE_DTYPE)
    out["speed_m_s"] = params.speed_m_s
    out["unsprung_mass_kg"] = params.wheel_mass_kg
    out["wheel_radius_m"] = params.wheel_radius_m
    out["wheel_width_m"] = params.wheel_width_m
    out["continues"] = True
    out["continues"][0] = False
    return out


def measure_pass(height_m, params):
    """A pass's bed measured as the rig's laser profiles are (periodic, long waves out)."""
    return profile.measure_profile(height_m, params.cell_m, periodic=True)


def simulate_rig(params):
    """Run the wheel rig and measure every pass.

    Parameters
    ----------
    params : RigParameters
        The run.

    Returns
    -------
    dict
        ``speed_m_s``, ``wheel_mass_kg``, ``bed_density_kg_m3``, ``passes``,
        ``rms_per_pass_m`` (one per pass, long waves removed), ``crest_trough_m``
        (1-99 % range after the last pass), ``wavelength_m`` (after the last pass;
        None without ripples), ``has_ripples``, ``final_profile_m`` (the last bed,
        as measured), ``rut_depth_m`` (how far the bed's mean level sank: compaction
        and grains pushed off the track), ``off_ground_fraction`` and
        ``load_variation`` of the last pass, and the run's settings.
    """
    z0 = initial_bed_m(params)
    run = rolling.roll(z0, params.bed_density_kg_m3, rig_passages(params), params.material,
                       params.cell_m, record=np.ones(params.passes, dtype=bool))
    measures = [measure_pass(h, params) for h in run["height_m"]]
    last = measures[-1]
    first = measure_pass(z0, params)
    has_ripples = bool(last.crest_trough_m
                       >= RIPPLE_CREST_TROUGH_FACTOR * first.crest_trough_m)
    return {
        "speed_m_s": params.speed_m_s, "wheel_mass_kg": params.wheel_mass_kg,
        "bed_density_kg_m3": params.bed_density_kg_m3, "passes": params.passes,
        "track_length_m": params.track_length_m, "seed": params.seed,
        "rms_per_pass_m": [m.rms_m for m in measures],
        "crest_trough_m": last.crest_trough_m,
        "wavelength_m": last.peak_wavelength_m if has_ripples else None,
        "dominant_wavelength_m": last.peak_wavelength_m,
        "has_ripples": has_ripples,
        "rut_depth_m": float(-np.mean(run["height_m"][-1] - z0)),
        "off_ground_fraction": float(run["off_ground_fraction"][-1]),
        "load_variation": float(run["load_variation"][-1]),
        "final_profile_m": last.detrended_m.tolist(),
        "cell_length_m": params.cell_m,
        "wheel_radius_m": params.wheel_radius_m, "wheel_width_m": params.wheel_width_m,
        "material": params.material.name,
    }


#: Growth of the rms from pass 5 to the last pass that marks ripples forming [-]:
#: the targets' line between "no growth" (< 2.5 at 0.52 and 0.78 m/s) and growth
#: (>= 4 from 1.29 m/s), at their geometric middle.
ONSET_GROWTH = math.sqrt(2.5 * 4.0)
#: Pass whose rms the growth is measured from (the rig's first laser scan) [-].
FIRST_SCAN_PASS = 5


def growth_ratio(result):
    """rms after the last pass over rms after pass 5 of :func:`simulate_rig` [-]."""
    rms = result["rms_per_pass_m"]
    return rms[-1] / rms[min(FIRST_SCAN_PASS, len(rms)) - 1]


def onset_speed_m_s(speeds_m_s, *, seeds=(0, 1, 2), growth=ONSET_GROWTH, **params):
    """The speed where ripples start to grow, bracketed on a grid of speeds.

    Parameters
    ----------
    speeds_m_s : sequence of float
        Speeds to try, increasing [m/s].
    seeds : sequence of int, optional
        Seeds of the bed's roughness; a speed grows ripples when the median growth
        over them reaches ``growth``.
    growth : float, optional
        Growth ratio of the onset [-] (:data:`ONSET_GROWTH`).
    **params
        Other :class:`RigParameters` fields.

    Returns
    -------
    dict
        ``below`` (the fastest speed below the first growing one, or None),
        ``above`` (the first speed whose median growth reaches ``growth``, or None),
        ``growth`` (speed -> median growth ratio).
    """
    ratios = {}
    for speed in speeds_m_s:
        ratios[float(speed)] = float(np.median([
            growth_ratio(simulate_rig(RigParameters(speed_m_s=speed, seed=s, **params)))
            for s in seeds]))
    growing = [v for v, r in ratios.items() if r >= growth]
    above = min(growing) if growing else None
    below = max((v for v in ratios if above is None or v < above), default=None)
    return {"below": below, "above": above, "growth": ratios}


def compare_with_series(rows, *, seeds=(0, 1, 2, 3, 4), **params):
    """The model beside a measured speed series (``../shared/data/validation``).

    Parameters
    ----------
    rows : list of dict
        One per measured speed: ``speed_m_s``, ``wheel_mass_kg``,
        ``bed_density_kg_m3``, ``track_length_m``, ``rms_pass5_mm``,
        ``rms_pass80_mm``, ``crest_trough_pass80_mm``, ``wavelength_pass80_m``
        (numbers).
    seeds : sequence of int, optional
        Seeds of the model runs at each speed.
    **params
        Other :class:`RigParameters` fields.

    Returns
    -------
    list of dict
        Per row: the measurement, and the model's ``growth``, ``rms_last_m``,
        ``crest_trough_m`` and ``wavelength_m`` of seed ``seeds[0]`` and as medians
        over the seeds (``*_median``), plus the spread of the wavelength over the
        seeds (``wavelength_low_m``, ``wavelength_high_m``).
    """
    out = []
    for row in rows:
        runs = [simulate_rig(RigParameters(
            speed_m_s=row["speed_m_s"], wheel_mass_kg=row["wheel_mass_kg"],
            bed_density_kg_m3=row["bed_density_kg_m3"],
            track_length_m=row["track_length_m"], seed=s, **params)) for s in seeds]
        model = {
            "growth": [growth_ratio(r) for r in runs],
            "rms_last_m": [r["rms_per_pass_m"][-1] for r in runs],
            "crest_trough_m": [r["crest_trough_m"] for r in runs],
            "wavelength_m": [r["dominant_wavelength_m"] for r in runs]}
        entry = dict(row)
        for key, values in model.items():
            entry[key] = values[0]
            entry[f"{key}_median"] = float(np.median(values))
        entry["wavelength_low_m"] = float(min(model["wavelength_m"]))
        entry["wavelength_high_m"] = float(max(model["wavelength_m"]))
        out.append(entry)
    return out
