"""Road mode: vehicles passing over a periodic stretch of snowy road.

The paper's spring-mass model (Zheng et al., eqs. 2-5, Fig. 10) with the rotating
track unrolled into a periodic stretch of road of length L. Each passage is one
traversal of the stretch by one vehicle (a quarter car: sprung mass M, suspension
spring k, damper c, natural frequency eq. 7) at its own speed v. The surface grid is
fixed (cell length ``ds``) and every vehicle moves one cell per step, so its time
step is ``dt = ds / v``: the lab kernel's "one cell per step" convention, with the
step following the speed instead of the speed following the step.

**The lab mode is the special case** (:func:`lab_passages`): one vehicle with the
lab's M, k, c, the lab's dt and eq. (5)'s h, passing again and again over a road as
long as the track's circumference, its motion continuing from one passage to the
next, reproduces :func:`corrugation.model.track.simulate` bit for bit
(tests/model/test_road.py). On a road every passage is a new vehicle: it arrives at
rest at x = 0, started as the lab run is started.

Snow (:class:`SnowParameters`) replaces the lab's sand. Its defaults are the lab's
Table 2 values carried to a road by a stated similarity (docs/MODEL.md, "Road
mode"):

* **mass similarity of the contact** (eqs. 3, 4): Â_S / M and A_S / M keep their lab
  values at a reference quarter-car mass, so a road vehicle whose natural frequency
  equals the lab oscillator's feels the same contact accelerations per unit
  penetration (contact frequency sqrt(Â_S / M) / 2 pi = 7.1 Hz) and presses the snow
  by the same fraction Â_S / A_S = 1/4 of its penetration;
* **Froude similarity of the height limit** (eq. 5): a vehicle at speed v has the
  Froude number v / sqrt(g L_F) of the lab track at the speed v sqrt(R / L_F), with
  L_F the rolling radius of a wheel (the road's length scale, as the track radius R
  is the rig's); eq. (5) is evaluated at that lab speed (not beyond the rig's top
  speed of 20 rpm: eq. 5 was never measured beyond it) and the height scales
  geometrically, by L_F / R.
"""

import dataclasses
import math

import numpy as np

from corrugation.model import kernels, surface, wavenumber

KERNELS = {"fast": kernels.simulate_road_fast, "reference": kernels.simulate_road_reference}

#: One passage of a vehicle over the road: what the kernels read (the first six
#: fields) and what it was drawn from (speed, natural frequency, vehicle class).
PASSAGE_DTYPE = np.dtype([
    ("mass_kg", np.float64), ("spring_n_per_m", np.float64),
    ("damping_n_s_per_m", np.float64), ("dt_s", np.float64),
    ("height_limit_m", np.float64), ("continues", np.bool_),
    ("speed_m_s", np.float64), ("frequency_hz", np.float64), ("vehicle_class", np.int64)])

#: Ripple height (crest to trough) of a sine per unit of its rms, 2 sqrt(2) [-]: the
#: height reported for a simulated road is this times its rms height.
SINE_HEIGHT_PER_RMS = 2.0 * math.sqrt(2.0)

#: Table 2's oscillator mass [kg], contact-force and deformation coefficients [N/m].
LAB_MASS_KG = 0.100
LAB_FORCE_COEFFICIENT_N_PER_M = 200.0
LAB_DEFORMATION_COEFFICIENT_N_PER_M = 800.0
#: Standard gravity [m/s^2].
GRAVITY_M_S2 = 9.80665


def similar_coefficient_n_per_m(lab_coefficient_n_per_m, reference_mass_kg,
                                lab_mass_kg=LAB_MASS_KG):
    """A lab contact coefficient carried to a road vehicle by mass similarity.

    ``A_road = A_lab M_ref / M_lab``: the coefficient per unit mass (a squared
    angular frequency) is kept, so contact accelerations per unit penetration match.

    Parameters
    ----------
    lab_coefficient_n_per_m : float
        Â_S or A_S of Table 2 [N/m].
    reference_mass_kg : float
        Quarter-car sprung mass of the reference vehicle [kg].
    lab_mass_kg : float, optional
        Table 2's oscillator mass [kg].

    Returns
    -------
    float
        The road coefficient [N/m].
    """
    return lab_coefficient_n_per_m * reference_mass_kg / lab_mass_kg


#: Quarter-car sprung mass of the reference vehicle of the snow defaults [kg]: a
#: quarter of a 1,200 kg passenger car (assumption; see docs/MODEL.md).
REFERENCE_QUARTER_MASS_KG = 300.0


@dataclasses.dataclass(frozen=True)
class SnowParameters:
    """The snow layer of a road: eqs. (3)-(5) with road-scale coefficients.

    Defaults: Table 2's Â_S = 200 N/m and A_S = 800 N/m by mass similarity at a
    300 kg quarter car (:func:`similar_coefficient_n_per_m`), eq. (5) by Froude
    similarity with a 0.3 m rolling radius (:func:`snow_height_limit_m`).

    Parameters
    ----------
    force_coefficient_n_per_m : float
        Contact-force coefficient Â_S of eq. (3) [N/m].
    deformation_coefficient_n_per_m : float
        Deformation coefficient A_S of eq. (4) [N/m].
    deformation_offset_m : float
        Constant b of eq. (4) [m] (paper: 0).
    froude_length_m : float
        Length L_F of the road's Froude number v / sqrt(g L_F) [m]: the rolling
        radius of a car wheel, 0.3 m (assumption).
    height_limit_coefficient_m, height_limit_critical_rpm, height_limit_exponent : float
        Eq. (5)'s constants: 0.005 m, 7.4 rpm, 0.68.
    height_limit_factor : float
        Multiplies the height limit [-] (1: the similarity value; ``fit-site`` and
        the ensemble vary it).
    lab_track_radius_m : float
        The rig's track radius R, the lab's Froude length [m] (Table 2: 0.25).
    lab_max_rpm : float
        Top speed of the rig [rpm] (paper: up to 20 rpm); eq. (5) is not
        extrapolated beyond it.
    """

    force_coefficient_n_per_m: float = similar_coefficient_n_per_m(
        LAB_FORCE_COEFFICIENT_N_PER_M, REFERENCE_QUARTER_MASS_KG)
    deformation_coefficient_n_per_m: float = similar_coefficient_n_per_m(
        LAB_DEFORMATION_COEFFICIENT_N_PER_M, REFERENCE_QUARTER_MASS_KG)
    deformation_offset_m: float = 0.0
    froude_length_m: float = 0.3
    height_limit_coefficient_m: float = 0.005
    height_limit_critical_rpm: float = 7.4
    height_limit_exponent: float = 0.68
    height_limit_factor: float = 1.0
    lab_track_radius_m: float = 0.25
    lab_max_rpm: float = 20.0

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not math.isfinite(value):
                raise ValueError(f"snow {field.name} must be a finite number, not {value}")
        for name in ("force_coefficient_n_per_m", "deformation_coefficient_n_per_m",
                     "froude_length_m", "lab_track_radius_m", "lab_max_rpm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"snow {name} must be > 0, not {getattr(self, name)}")
        for name in ("height_limit_coefficient_m", "height_limit_factor"):
            if getattr(self, name) < 0:
                raise ValueError(f"snow {name} must be >= 0, not {getattr(self, name)}")

    def replace(self, **changes):
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def height_limit_m(self, speed_m_s):
        """Height limit h of eq. (5) for a vehicle at this speed [m]."""
        return snow_height_limit_m(speed_m_s, self)

    def as_dict(self):
        """Fields, JSON-ready."""
        return dataclasses.asdict(self)


def lab_equivalent_rpm(speed_m_s, froude_length_m, lab_track_radius_m=0.25):
    """Track speed of equal Froude number v / sqrt(g L) [rpm].

    ``v_lab = v sqrt(R / L_F)`` (equal ``v / sqrt(g L)``), as revolutions per minute
    of the track of radius R.

    Parameters
    ----------
    speed_m_s : float
        Vehicle speed v [m/s].
    froude_length_m : float
        The road's Froude length L_F [m].
    lab_track_radius_m : float, optional
        The rig's track radius R [m].

    Returns
    -------
    float
        [rpm].
    """
    lab_speed_m_s = speed_m_s * math.sqrt(lab_track_radius_m / froude_length_m)
    return lab_speed_m_s * 60.0 / (2.0 * math.pi * lab_track_radius_m)


def snow_height_limit_m(speed_m_s, snow):
    """Height limit of the snow surface for a vehicle at ``speed_m_s``, eq. (5).

    Eq. (5) at the lab speed of equal Froude number (:func:`lab_equivalent_rpm`,
    capped at the rig's top speed), scaled by L_F / R and by
    ``snow.height_limit_factor``.

    Parameters
    ----------
    speed_m_s : float
        Vehicle speed v [m/s].
    snow : SnowParameters
        The snow.

    Returns
    -------
    float
        h [m], >= 0.
    """
    rpm = min(lab_equivalent_rpm(speed_m_s, snow.froude_length_m, snow.lab_track_radius_m),
              snow.lab_max_rpm)
    lab_h = surface.height_limit_m(rpm, snow.height_limit_coefficient_m,
                                   snow.height_limit_critical_rpm, snow.height_limit_exponent)
    return lab_h * snow.froude_length_m / snow.lab_track_radius_m * snow.height_limit_factor


#: Initial roughness of the road's snow [m]: the rms of Table 2's initial sine
#: (B = 0.1 cm), B / sqrt(2), as Gaussian noise.
ROAD_ROUGHNESS_M = 0.001 / math.sqrt(2.0)


@dataclasses.dataclass(frozen=True)
class RoadParameters:
    """The periodic stretch of road and its initial surface.

    Parameters
    ----------
    length_m : float
        Length of the periodic stretch [m] (default 50 m: some ten of the
        wavelengths the default fleet makes).
    cell_length_m : float
        Surface cell ds [m]; a vehicle at v takes ``dt = ds / v`` per cell
        (default 5 cm: dt = 9 ms at 20 km/h, near Table 2's 10 ms).
    initial_amplitude_m : float
        Amplitude B of an initial sine, eq. (6) [m] (default 0: none).
    initial_wave_number : int
        Waves of the initial sine on the stretch [-] (default 0: none).
    noise_m : float
        Standard deviation of the initial height noise [m]. Default
        :data:`ROAD_ROUGHNESS_M`: a road has no imposed sine; its snow starts rough,
        with the rms of Table 2's initial sine, so the ripples' wavelength is the
        traffic's, not a seed's.
    seed : int
        Seed of the noise.
    """

    length_m: float = 50.0
    cell_length_m: float = 0.05
    initial_amplitude_m: float = 0.0
    initial_wave_number: int = 0
    noise_m: float = ROAD_ROUGHNESS_M
    seed: int = 0

    def __post_init__(self):
        if not (math.isfinite(self.length_m) and self.length_m > 0):
            raise ValueError(f"road length_m must be > 0, not {self.length_m}")
        if not (math.isfinite(self.cell_length_m) and self.cell_length_m > 0):
            raise ValueError(f"road cell_length_m must be > 0, not {self.cell_length_m}")
        if self.cells < 8:
            raise ValueError(f"a {self.length_m} m road of {self.cell_length_m} m cells has"
                             f" only {self.cells} cells; use smaller cells")
        if self.initial_amplitude_m < 0 or self.noise_m < 0:
            raise ValueError("road initial_amplitude_m and noise_m must be >= 0")

    @property
    def cells(self):
        """Number of surface cells."""
        return round(self.length_m / self.cell_length_m)

    @property
    def cell_m(self):
        """Length of one cell as simulated, length / cells [m]."""
        return self.length_m / self.cells

    def replace(self, **changes):
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def initial_road_profile_m(road, height_limit_m=math.inf):
    """The initial road surface: eq. (6) along the stretch plus seeded noise [m].

    Parameters
    ----------
    road : RoadParameters
        The stretch.
    height_limit_m : float, optional
        Heights are clipped to [-h, h].

    Returns
    -------
    numpy.ndarray
        Heights of the ``road.cells`` cells [m].
    """
    radius_m = road.length_m / (2.0 * math.pi)  # the stretch as one "revolution"
    return surface.initial_surface_m(
        road.cells, radius_m, amplitude_m=road.initial_amplitude_m,
        wave_number=road.initial_wave_number, noise_m=road.noise_m, seed=road.seed,
        height_limit=height_limit_m)


def passages(mass_kg, frequency_hz, damping_ratio, speed_m_s, snow, road,
             vehicle_class=0):
    """Fresh-vehicle passages from per-vehicle properties (arrays or scalars).

    Parameters
    ----------
    mass_kg : array_like
        Quarter-car sprung mass M [kg].
    frequency_hz : array_like
        Natural frequency f of eq. (7) [Hz]; the spring is ``k = M (2 pi f)^2``.
    damping_ratio : array_like
        Damping ratio zeta of the suspension [-].
    speed_m_s : array_like
        Speed v [m/s]; the time step is ``ds / v``.
    snow : SnowParameters
        Sets each passage's height limit (eq. 5 by Froude similarity).
    road : RoadParameters
        Sets the cell length.
    vehicle_class : array_like of int, optional
        Index of each vehicle's fleet class (kept for reports).

    Returns
    -------
    numpy.ndarray
        Of :data:`PASSAGE_DTYPE`, every passage a new vehicle.
    """
    mass, f, zeta, v, cls = np.broadcast_arrays(
        np.asarray(mass_kg, float), np.asarray(frequency_hz, float),
        np.asarray(damping_ratio, float), np.asarray(speed_m_s, float),
        np.asarray(vehicle_class, np.int64))
    if np.any(~np.isfinite(mass) | (mass <= 0)) or np.any(~np.isfinite(f) | (f <= 0)):
        raise ValueError("vehicle masses and natural frequencies must be > 0")
    if np.any(~np.isfinite(v) | (v <= 0)) or np.any(~np.isfinite(zeta) | (zeta < 0)):
        raise ValueError("vehicle speeds must be > 0 and damping ratios >= 0")
    out = np.zeros(mass.size, dtype=PASSAGE_DTYPE)
    out["mass_kg"] = mass.ravel()
    out["frequency_hz"] = f.ravel()
    out["spring_n_per_m"] = out["mass_kg"] * (2.0 * np.pi * out["frequency_hz"]) ** 2
    out["damping_n_s_per_m"] = 2.0 * zeta.ravel() * np.sqrt(out["spring_n_per_m"]
                                                           * out["mass_kg"])
    out["speed_m_s"] = v.ravel()
    out["dt_s"] = road.cell_m / out["speed_m_s"]
    out["height_limit_m"] = [snow_height_limit_m(s, snow) for s in out["speed_m_s"]]
    out["vehicle_class"] = cls.ravel()
    return out


def lab_passages(params):
    """The rotating track as a road: one vehicle going round ``revolutions`` times.

    Parameters
    ----------
    params : TrackParameters
        A lab run (its deposit must be "ahead" and its static penetration 0, as
        on the road).

    Returns
    -------
    numpy.ndarray
        Of :data:`PASSAGE_DTYPE`: the lab's M, k, c, dt and h(v) of eq. (5) in every
        passage, each passage after the first continuing the vehicle's motion.
    """
    if params.deposit != "ahead":
        raise ValueError("road mode deposits the pressed snow ahead of the contact only")
    if params.static_penetration_m:
        raise ValueError("road mode has no static preload: static_penetration_m must be 0")
    out = np.zeros(params.revolutions, dtype=PASSAGE_DTYPE)
    out["mass_kg"] = params.mass_kg
    out["spring_n_per_m"] = params.spring_n_per_m
    out["damping_n_s_per_m"] = params.damping_n_s_per_m
    out["dt_s"] = params.dt_s
    out["height_limit_m"] = params.height_limit_m
    out["continues"] = True
    out["continues"][0] = False
    out["speed_m_s"] = params.track_speed_m_s
    out["frequency_hz"] = params.natural_frequency_hz
    return out


@dataclasses.dataclass
class RoadSimulation:
    """One road-mode run and what it produced.

    Attributes
    ----------
    initial_profile_m : numpy.ndarray
        Surface before the first passage [m].
    history_m : numpy.ndarray
        Surface after each recorded passage, shape (recorded, cells) [m].
    rms_per_passage_m : numpy.ndarray
        rms height after each simulated passage [m].
    impacts_per_passage : numpy.ndarray
        Contact onsets in each passage.
    cell_length_m : float
        Cell length [m].
    passage_scale : float
        Real passages each simulated passage stands for [-].
    """

    initial_profile_m: np.ndarray
    history_m: np.ndarray
    rms_per_passage_m: np.ndarray
    impacts_per_passage: np.ndarray
    cell_length_m: float
    passage_scale: float = 1.0

    @property
    def final_profile_m(self):
        """Surface after the last recorded passage [m]."""
        return self.history_m[-1]

    @property
    def height_per_passage_m(self):
        """Ripple height (crest to trough of the equivalent sine) after each passage [m]."""
        return SINE_HEIGHT_PER_RMS * self.rms_per_passage_m

    @property
    def length_m(self):
        """Road length [m]."""
        return self.cell_length_m * self.initial_profile_m.size

    @property
    def wave_number(self):
        """Waves on the stretch after the last recorded passage (spectral peak) [-]."""
        return wavenumber.spectral_wave_number(self.final_profile_m)

    @property
    def wavelength_m(self):
        """Ripple wavelength after the last recorded passage [m]; inf when flat."""
        n = self.wave_number
        return self.length_m / n if n else math.inf

    def passages_to_height(self, height_m):
        """Real passages until the ripple height first reaches ``height_m``, or None."""
        reached = np.flatnonzero(self.height_per_passage_m >= height_m)
        if not reached.size:
            return None
        return int(math.ceil((reached[0] + 1) * self.passage_scale))


def check_stability(passages_array, snow):
    """Refuse passages whose time step is unstable in contact (omega dt >= 2)."""
    omega = np.sqrt((passages_array["spring_n_per_m"] + snow.force_coefficient_n_per_m)
                    / passages_array["mass_kg"])
    worst = int(np.argmax(omega * passages_array["dt_s"])) if passages_array.size else 0
    if passages_array.size and omega[worst] * passages_array["dt_s"][worst] >= 2.0:
        raise ValueError(
            f"passage {worst}: dt = {passages_array['dt_s'][worst]:.3g} s is unstable in "
            f"contact (omega dt = {omega[worst] * passages_array['dt_s'][worst]:.2f} >= 2);"
            " use smaller road cells")


def simulate_road(passages_array, snow=None, road=None, *, initial_profile_m=None,
                  passage_scale=1.0, record=None, kernel="fast"):
    """Run the road model over a sequence of passages.

    Parameters
    ----------
    passages_array : numpy.ndarray
        Of :data:`PASSAGE_DTYPE` (:func:`passages`, :func:`lab_passages`,
        ``fleet.day_passages``); the first passage cannot continue a previous one.
    snow : SnowParameters, optional
        Default: the similarity defaults.
    road : RoadParameters, optional
        Default: a 50 m stretch of 5 cm cells.
    initial_profile_m : numpy.ndarray, optional
        Initial surface (default :func:`initial_road_profile_m`, clipped to the
        first passage's height limit); its size sets the number of cells.
    passage_scale : float, optional
        Real passages per simulated passage (>= 1). Each simulated passage presses
        the snow as much as ``passage_scale`` passages would: A_S of eq. (4) is
        divided by it (docs/MODEL.md, "Passage scaling").
    record : numpy.ndarray of bool, optional
        Passages after which the whole surface is kept (default: the last).
    kernel : {"fast", "reference"}
        The compiled kernel or the plain-Python one it is checked against.

    Returns
    -------
    RoadSimulation
    """
    snow = snow or SnowParameters()
    road = road or RoadParameters()
    if not len(passages_array):
        raise ValueError("a road run needs at least one passage")
    if passages_array["continues"][0]:
        raise ValueError("the first passage cannot continue a previous one")
    if not (math.isfinite(passage_scale) and passage_scale >= 1.0):
        raise ValueError(f"passage_scale must be >= 1, not {passage_scale}")
    try:
        run = KERNELS[kernel]
    except KeyError:
        raise ValueError(f"kernel must be one of {', '.join(KERNELS)}, not {kernel!r}")
    check_stability(passages_array, snow)
    if initial_profile_m is None:
        z0 = initial_road_profile_m(road, float(passages_array["height_limit_m"][0]))
        cell = road.cell_m
    else:
        z0 = np.asarray(initial_profile_m, dtype=float)
        # One cell per step: the cell is what the first vehicle covers in its dt.
        cell = float(passages_array["speed_m_s"][0] * passages_array["dt_s"][0])
    history, rms, impacts = run(
        z0, passages_array, snow.force_coefficient_n_per_m,
        snow.deformation_coefficient_n_per_m / passage_scale, snow.deformation_offset_m,
        0.0, record)
    return RoadSimulation(z0, history, rms, impacts, cell, passage_scale)

