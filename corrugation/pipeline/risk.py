"""From a triggered day to a risk: road-scale simulation, risk level and advice.

For one site and local date (:func:`assess_day`, which the nightly flow calls):

1. **Conditions** come from ``daily_conditions`` (``conditions.evaluate_site`` must
   have run). A day that is not triggered is stored with risk ``none`` and no
   simulation.
2. **Traffic.** The vehicles of each qualifying hour (``traffic_hourly``, the hour
   ending at the qualifying hour's end, as the conditions engine pairs them), in
   time order. An hour without a usable count is taken at the site's
   ``traffic_onset_vehicles_per_h`` (the engine let it qualify as "not failing";
   the day gets a caveat). In daily mode (no hourly weather) the hours are the
   day's hours whose traffic reached the onset level, or, without traffic,
   ``min_trigger_hours`` hours at the onset level.
3. **Simulation** (``model.road``, docs/MODEL.md "Road mode"): an ensemble of
   ``ensemble_members`` road days (default 200) over the snow-parameter range
   (Latin hypercube, ``model.ensemble``), each member drawing its vehicles from the
   site's fleet mix, at most ``max_simulated_passages`` passages with the rest
   represented by passage scaling, never beyond ``max_passage_scale`` (a busier day
   simulates more passages). Seeds derive from the site id and the date, so a
   re-run stores the same content.
4. **Prediction**: the members' median ripple height and wavelength at the end of
   the day, the 10th-90th percentile height band, the growth curve (median and band
   per passage), the passages until the median reaches ``hazard_height_m`` and the
   share of members that reach it.
5. **Risk level** (:func:`risk_level`): from the simulated height against the
   hazard height, then moved by what the cameras saw (``ripple_days``).
6. **Advice** (:func:`advice`): fleet-wide softer and stiffer suspensions (the
   paper's Fig. 14 reasoning), speed limits and traffic regulation, each simulated
   with the same random numbers as a baseline ensemble and ranked by the change of
   the predicted height; pavement heating, which the paper names but the mechanical
   model cannot simulate, is listed last with its basis.

The row goes to ``risk_results`` (view ``risk_daily``, docs/SCHEMA.md), replacing
the day's row in one transaction.
"""

import hashlib
import json
import math

import numpy as np
import pandas as pd

from corrugation.model import ensemble, fleet, road
from corrugation.pipeline import conditions, paths, sites, store

RISK_LEVELS = ("none", "low", "moderate", "high")
#: Keys every result of :func:`assess_day` (and so every ``risk --json`` object) has:
#: the issue's contract; more follow.
JSON_KEYS = ("site", "date", "triggered", "risk_level", "predicted_height_m",
             "predicted_wavelength_m", "height_band_m", "passages_to_hazard", "advice",
             "withheld_advice", "risk_reason")
RIPPLES_SEEN, CLEAN_ROAD, NO_CAMERA = "ripples seen", "clean road", "no camera data"
#: Version of the road model and risk rules stored with each row.
MODEL_VERSION = "road-risk-3"
#: A day's prediction is moderate from this share of the hazard height on [-], or
#: when this share of the ensemble reaches the hazard height [-] (assumptions: a
#: day with a one-in-five chance of hazardous ripples deserves a look).
MODERATE_SHARE = 0.5
MODERATE_PROBABILITY = 0.2
#: Points of the stored growth curve (evenly spaced in passages).
GROWTH_POINTS = 48

CAVEAT_TRAFFIC_ASSUMED = ("traffic unknown in {n} qualifying hour(s): taken at the "
                          "onset level of {v:g} vehicles/h")

ROW_COLUMNS = (
    "site_id", "local_date", "triggered", "severity", "risk_level", "predicted_height_m",
    "predicted_wavelength_m", "height_low_m", "height_high_m", "wavelength_low_m",
    "wavelength_high_m", "hazard_height_m", "passages_to_hazard", "probability_hazard",
    "vehicles", "passages", "passage_scale", "ensemble_members", "qualifying_hours",
    "camera_evidence", "observed_wavelength_m", "explanation", "advice_json",
    "growth_json", "caveats", "snow_json", "model_version")


def site_fleet(site):
    """The site's fleet mix (``[fleet.*]``, else ``fleet.DEFAULT_FLEET``)."""
    return fleet.fleet_from_config(site.fleet or fleet.DEFAULT_FLEET)


def site_snow(site):
    """The site's snow parameters (``[snow]`` over the similarity defaults)."""
    values = {k: float(v) for k, v in site.snow.items() if k != "uncertainty"}
    known = road.SnowParameters.__dataclass_fields__
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError(f"site {site.id}: [snow]: unknown field {', '.join(unknown)} "
                         f"(known: {', '.join(known)})")
    try:
        return road.SnowParameters(**values)
    except TypeError as exc:
        raise ValueError(f"site {site.id}: [snow]: {exc}") from None


def site_uncertainty(site):
    """The site's ensemble ranges (``[snow.uncertainty]`` over the defaults)."""
    table = {k: tuple(float(x) for x in v)
             for k, v in site.snow.get("uncertainty", {}).items()}
    unknown = sorted(set(table) - {f for f in road.SnowParameters.__dataclass_fields__})
    if unknown:
        raise ValueError(f"site {site.id}: [snow.uncertainty]: unknown field "
                         f"{', '.join(unknown)}")
    return dict(ensemble.DEFAULT_UNCERTAINTY) | table


def site_road(site):
    """The simulated stretch of the site (``[risk]`` road_length_m, cell_length_m)."""
    return road.RoadParameters(length_m=float(site.risk["road_length_m"]),
                               cell_length_m=float(site.risk["cell_length_m"]))


def day_seed(site_id, day):
    """A seed fixed by the site and the date (the same on every re-run)."""
    digest = hashlib.sha256(f"{site_id}/{day.isoformat()}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


def _resolve_site(site):
    return sites.get_site(paths.data_home(), site) if isinstance(site, str) else site


def read_day(db_path, site, day):
    """The day's conditions row, traffic and ripple-day rows from the history.

    Returns
    -------
    condition : dict or None
        The ``daily_conditions`` row.
    traffic : pandas.DataFrame
        ``traffic_hourly`` around the day (hour_start, vehicles, qc_flags).
    ripples : pandas.DataFrame
        ``ripple_days`` of the date (camera_id, frames_ok, onset_at, wavelength_m).
    """
    with store.reader(db_path) as con:
        frame = con.execute(
            "SELECT triggered, severity, mode, hours, qualifying_hours, caveats "
            "FROM daily_conditions WHERE site_id = ? AND local_date = ?",
            [site.id, day]).df()
        start = pd.Timestamp(day, tz=site.timezone).tz_convert("UTC")
        traffic = con.execute(
            "SELECT hour_start, vehicles, qc_flags FROM traffic_hourly WHERE site_id = ? "
            "AND hour_start >= ? AND hour_start < ? ORDER BY hour_start",
            [site.id, start - pd.Timedelta(hours=1), start + pd.Timedelta(hours=25)]).df()
        ripples = con.execute(
            "SELECT camera_id, frames_ok, onset_at, wavelength_m FROM ripple_days "
            "WHERE site_id = ? AND local_date = ? ORDER BY camera_id",
            [site.id, day]).df()
    condition = frame.iloc[0].to_dict() if len(frame) else None
    if len(traffic):
        traffic["hour_start"] = pd.to_datetime(traffic["hour_start"], utc=True)
    return condition, traffic, ripples


def utc_instant(instant):
    """An instant as a UTC timestamp (DuckDB lists of TIMESTAMPTZ arrive naive, in
    the connection's UTC)."""
    stamp = pd.Timestamp(instant)
    return stamp.tz_localize("UTC") if stamp.tzinfo is None else stamp.tz_convert("UTC")


def vehicles_per_qualifying_hour(condition, traffic, thresholds, timezone, day):
    """Vehicles of each hour simulated, in time order, and the caveats.

    Parameters
    ----------
    condition : dict
        The ``daily_conditions`` row.
    traffic : pandas.DataFrame
        ``traffic_hourly`` rows around the day.
    thresholds : dict
        The site's thresholds.
    timezone : str
        The site's zone.
    day : datetime.date
        The local date.

    Returns
    -------
    vehicles : list of float
        [vehicles/h].
    caveats : list of str
    """
    counts = conditions.traffic_by_hour_end(traffic)
    onset = float(thresholds["traffic_onset_vehicles_per_h"])
    ends = [utc_instant(t) for t in condition["qualifying_hours"]]
    caveats = []
    if not ends:  # daily mode: the day's hours whose traffic reached the onset level
        day_start = pd.Timestamp(day, tz=timezone).tz_convert("UTC")
        in_day = counts[(counts.index > day_start)
                        & (counts.index <= day_start + pd.Timedelta(hours=24))]
        busy = in_day[in_day >= onset]
        if len(busy):
            return [float(v) for v in busy], caveats
        hours = int(thresholds["min_trigger_hours"])
        caveats.append(f"daily data without hourly traffic reaching the onset level: "
                       f"{hours} h at {onset:g} vehicles/h assumed")
        return [onset] * hours, caveats
    vehicles, unknown = [], 0
    for end in ends:
        value = counts.get(end, math.nan)
        if not np.isfinite(value):
            value, unknown = onset, unknown + 1
        vehicles.append(float(value))
    if unknown:
        caveats.append(CAVEAT_TRAFFIC_ASSUMED.format(n=unknown, v=onset))
    return vehicles, caveats


def camera_evidence(ripples):
    """What the cameras saw that day, and the observed wavelength [m] (or None)."""
    if not len(ripples):
        return NO_CAMERA, None
    seen = ripples[ripples["onset_at"].notna()]
    if len(seen):
        wavelengths = seen["wavelength_m"].dropna()
        return RIPPLES_SEEN, float(wavelengths.median()) if len(wavelengths) else None
    if (ripples["frames_ok"] > 0).any():
        return CLEAN_ROAD, None
    return NO_CAMERA, None


#: The rule of :func:`risk_level` in one sentence, for the report.
RISK_RULE = (f"high when the median predicted crest to trough reaches the hazard height "
             f"or half the snow scenarios do; moderate from {MODERATE_SHARE:.0%} of the "
             f"hazard height or {MODERATE_PROBABILITY:.0%} of the scenarios; else low. "
             "Ripples seen by a camera raise a low day to moderate (photos give no "
             "height); a camera's clean road lowers the level by one, to low at least")


def risk_level(triggered, height_m, probability_hazard, hazard_height_m, evidence,
               moderate_share=MODERATE_SHARE, moderate_probability=MODERATE_PROBABILITY):
    """The day's risk level, and why, from the predicted height and the cameras.

    H is the ensemble's median crest to trough at the end of the day, P the share of
    its members that reach the hazard height Hz:

    ================================================  ==========
    simulated                                         base level
    ================================================  ==========
    not triggered                                     none
    H >= Hz or P >= 1/2                               high
    H >= moderate_share Hz or P >= moderate_probability  moderate
    otherwise                                         low
    ================================================  ==========

    Then, for a triggered day, the cameras: "ripples seen" raises a low day to
    moderate (photos show ripples, not their height, so they never make a day high
    on their own); "clean road" lowers the level by one, to low at least (the
    conditions still hold); "no camera data" leaves it.

    Parameters
    ----------
    triggered : bool
        The conditions held.
    height_m : float
        Median crest to trough at the end of the day [m].
    probability_hazard : float
        Share of the members reaching the hazard height [-].
    hazard_height_m : float
        Hazard height [m].
    evidence : str
        "ripples seen", "clean road" or "no camera data".
    moderate_share : float, optional
        Share of the hazard height from which the level is moderate [-].
    moderate_probability : float, optional
        Share of members at the hazard from which the level is moderate [-].

    Returns
    -------
    level : str
        One of :data:`RISK_LEVELS`.
    reason : str
        The rule that set it, in words (the report prints it).
    """
    if not triggered:
        return "none", "the conditions did not hold"
    hazard_mm = hazard_height_m * 1e3
    said = (f"median {height_m * 1e3:.1f} mm against the {hazard_mm:g} mm hazard, "
            f"{probability_hazard:.0%} of the snow scenarios reach it")
    if height_m >= hazard_height_m or probability_hazard >= 0.5:
        level, why = 3, f"high: {said}"
    elif height_m >= moderate_share * hazard_height_m or (
            probability_hazard >= moderate_probability):
        level, why = 2, (f"moderate: {said} (moderate from {moderate_share:.0%} of the "
                         f"hazard or {moderate_probability:.0%} of the scenarios)")
    else:
        level, why = 1, f"low: {said}"
    if evidence == RIPPLES_SEEN and level < 2:
        level, why = 2, (f"moderate: the cameras saw ripples, though the simulation "
                         f"predicts a low day ({said}); photos do not give a height")
    elif evidence == CLEAN_ROAD and level > 1:
        level = level - 1
        why = f"{RISK_LEVELS[level]}: lowered by one, the cameras saw a clean road ({said})"
    return RISK_LEVELS[level], why


def summarize_members(members, hazard_height_m):
    """Median, band, growth curve and hazard passages of an ensemble.

    Heights are crest to trough, measured on each member's surface at the points
    of its growth curve (``ensemble.GROWTH_RECORDS`` per day).

    Returns
    -------
    dict
        ``height_m``, ``height_band_m``, ``wavelength_m``, ``wavelength_band_m``,
        ``passages_to_hazard`` (real passages where the median growth curve first
        reaches it, interpolated between its points; None when it never does),
        ``probability_hazard``, ``growth`` (list of
        ``{"passage", "height_m", "low_m", "high_m"}``), ``passages``, ``passage_scale``.
    """
    finals = [m.final_height_m for m in members]
    wavelengths = [m.wavelength_m for m in members]
    finite = [w for w in wavelengths if np.isfinite(w)]
    scale = members[0].passage_scale
    heights = np.array([m.growth_heights_m for m in members])
    passages = members[0].growth_passages
    growth, to_hazard = [], None
    if passages.size:
        median = np.median(heights, axis=0)
        low, high = np.percentile(heights, ensemble.BAND_PERCENTILES, axis=0)
        to_hazard = ensemble.passages_to_height(passages, median, hazard_height_m)
        growth = [{"passage": int(round(n)), "height_m": float(h), "low_m": float(lo),
                   "high_m": float(hi)} for n, h, lo, hi in zip(passages, median, low, high)]
    simulated = int(round(passages[-1] / scale)) if passages.size else 0
    return {
        "height_m": float(np.median(finals)), "height_band_m": list(ensemble.band(finals)),
        "wavelength_m": float(np.median(finite)) if finite else None,
        "wavelength_band_m": list(ensemble.band(finite)) if finite else [None, None],
        "passages_to_hazard": to_hazard,
        "probability_hazard": float(np.mean([h >= hazard_height_m for h in finals])),
        "growth": growth, "passages": simulated, "passage_scale": float(scale)}


#: What measurement says of each measure's effect on the ripples: the sign of the
#: effect on their height (-1 lowers them), whether a measurement confirms that
#: sign, and the evidence. A simulated measure whose sign contradicts a confirmed
#: one is withheld; an unconfirmed one is shown apart and never ranked
#: (docs/MODEL.md, "Advice and its evidence").
MEASURE_EVIDENCE = {
    "traffic regulation": {
        "sign": -1, "confirmed": True,
        "evidence": "measured: on the wheel rig the ripples grow with every pass (rms "
                    "8x from pass 5 to pass 80 above onset, ../shared/data/validation), "
                    "and the field study saw them form once traffic passed 140 "
                    "vehicles/h (Zheng et al., Fig. 5)"},
    "speed limit": {
        "sign": -1, "confirmed": True,
        "evidence": "measured: on the wheel rig slower wheels leave lower ripples after "
                    "the same passes (rms 4.6 mm at 1.29 m/s, 8.0 mm at 2.61 m/s) and "
                    "none below about 1.1 m/s"},
    "softer suspension": {
        "sign": -1, "confirmed": False,
        "evidence": "unconfirmed: the paper's numerical study (Fig. 14, fewer ripples "
                    "from a softer spring); no measured heights against suspension"},
    "stiffer suspension": {
        "sign": 1, "confirmed": False,
        "evidence": "unconfirmed: the paper's numerical study, the other way"},
    "pavement heating": {
        "sign": -1, "confirmed": False,
        "evidence": "unconfirmed: named by the paper; no measurement, not simulated"},
}
#: A simulated effect smaller than this is no sign at all [-]: an advice variant is
#: a 40-member ensemble, whose median moves by a few per cent with its draws.
EFFECT_SIGN_TOLERANCE = 0.05

#: What the paper says of pavement heating, and why it is not simulated.
HEATING_BASIS = ("named by the paper as a preventive measure (Zheng et al., \"Field "
                 "observation\": traffic regulation, pavement heating, vehicle "
                 "modifications); the mechanical model has no heat, so its effect is not "
                 "simulated: a surface kept above 0 degC has no snow layer to ripple, "
                 "which removes the conditions rather than slowing growth")


def with_evidence(item):
    """An advice item with its evidence: ``effect_sign``, ``evidence_sign``,
    ``confirmed``, ``evidence`` and ``status`` ("offered", "unconfirmed", or
    "withheld" when a confirmed sign contradicts the simulated one)."""
    known = MEASURE_EVIDENCE[item["action"]]
    effect = item["effect"]
    sign = (None if effect is None else 0 if abs(effect) < EFFECT_SIGN_TOLERANCE
            else int(math.copysign(1, effect)))
    if not known["confirmed"]:
        status = "unconfirmed"
    elif sign is not None and sign == -known["sign"]:
        status = "withheld"
    else:
        status = "offered"
    return item | {"effect_sign": sign, "evidence_sign": known["sign"],
                   "confirmed": known["confirmed"], "evidence": known["evidence"],
                   "status": status}


def _variant(label, action, members, base_height, base_members, hazard, detail, **extra):
    summary = summarize_members(members, hazard)
    effect = (summary["height_m"] - base_height) / base_height if base_height > 0 else 0.0
    return {"action": action, "effect": float(effect), "variant": label,
            "predicted_height_m": summary["height_m"],
            "predicted_wavelength_m": summary["wavelength_m"],
            "passages_to_hazard": summary["passages_to_hazard"],
            "simulated": True, "members": len(members), "detail": detail,
            "basis": "simulated: relative change of the median crest to trough at the end "
                     f"of the day against the same {base_members}-member ensemble "
                     "without the measure", **extra}


def advice(site, vehicles, seed, *, members=None, progress=None):
    """Measures and their simulated effect on the day's ripples, with the evidence.

    Each measure is simulated (except pavement heating) with the baseline's random
    numbers and carries :data:`MEASURE_EVIDENCE`. A measure whose simulated sign
    contradicts a sign confirmed by measurement is withheld; the others are offered:
    the confirmed ones ranked by effect (best first), then the unconfirmed ones,
    labelled and unranked (``rank`` None).

    Parameters
    ----------
    site : sites.Site
        The site (fleet, snow, ``[risk]`` settings).
    vehicles : list of float
        Vehicles of each simulated hour [vehicles/h].
    seed : int
        The day's seed (shared by every variant: common random numbers).
    members : int, optional
        Members per variant (default ``[risk] advice_members``).
    progress : callable, optional
        ``progress(done, total)`` over the variants.

    Returns
    -------
    offered : list of dict
        ``rank``, ``action``, ``effect`` (relative change of the predicted height;
        negative is better; None when not simulated), ``effect_sign``,
        ``evidence_sign``, ``confirmed``, ``evidence``, ``status``,
        ``predicted_height_m``, ``passages_to_hazard``, ``detail``, ``basis``,
        ``simulated``...
    withheld : list of dict
        The measures not offered, with the same keys.
    """
    cfg = site.risk
    members = int(members or cfg["advice_members"])
    fleet_mix, snow, road_params = site_fleet(site), site_snow(site), site_road(site)
    hazard = float(cfg["hazard_height_m"])
    common = dict(members=members, seed=seed, uncertainty=site_uncertainty(site),
                  max_passages=int(cfg["max_simulated_passages"]),
                  max_passage_scale=float(cfg["max_passage_scale"]))
    variants = [("baseline", vehicles, {})]
    for factor in cfg["frequency_factors"]:
        variants.append((f"frequency x{factor:g}", vehicles,
                         {"frequency_factor": float(factor)}))
    for limit in cfg["speed_limits_kmh"]:
        variants.append((f"speed limit {limit:g} km/h", vehicles,
                         {"speed_limit_kmh": float(limit)}))
    keep = 1.0 - float(cfg["traffic_reduction"])
    variants.append(("traffic regulation", [v * keep for v in vehicles], {}))
    runs = {}
    for i, (label, hours, extra) in enumerate(variants):
        runs[label] = ensemble.run_ensemble(fleet_mix, hours, snow, road_params,
                                            **common, **extra)
        if progress:
            progress(i + 1, len(variants))
    base = summarize_members(runs["baseline"], hazard)["height_m"]
    out = []
    typical = fleet.reference_vehicle(fleet_mix)

    def wheel_hop_hz(factor):
        return float(road.wheel_oscillator(
            typical.mass_kg, typical.frequency_mean_hz * factor, typical.damping_ratio,
            typical.unsprung_mass_kg, typical.tyre_stiffness_n_per_m,
            typical.frequency_mean_hz)[3])
    for factor in cfg["frequency_factors"]:
        softer = factor < 1.0
        out.append(_variant(
            f"frequency x{factor:g}", "softer suspension" if softer else "stiffer suspension",
            runs[f"frequency x{factor:g}"], base, members, hazard,
            f"every vehicle's suspension spring to x{factor:g} of its frequency, dampers "
            f"kept (a {typical.frequency_mean_hz:g} Hz {typical.name} to "
            f"{typical.frequency_mean_hz * factor:.2f} Hz; its wheel hop "
            f"{wheel_hop_hz(1.0):.1f} to {wheel_hop_hz(factor):.1f} Hz)",
            frequency_factor=float(factor)))
    for limit in cfg["speed_limits_kmh"]:
        # Eq. (5)'s ceiling at the limit: crest to trough, the surface stays in [-h, h].
        ceiling = 2.0 * snow.height_limit_m(limit / fleet.KMH_PER_M_S)
        out.append(_variant(f"speed limit {limit:g} km/h", "speed limit",
                            runs[f"speed limit {limit:g} km/h"], base, members, hazard,
                            f"vehicles faster than {limit:g} km/h slowed to it (the "
                            f"model's height ceiling there {ceiling * 1e3:.0f} mm)",
                            speed_limit_kmh=float(limit), height_ceiling_m=ceiling))
    out.append(_variant("traffic regulation", "traffic regulation",
                        runs["traffic regulation"], base, members, hazard,
                        f"{cfg['traffic_reduction']:.0%} fewer vehicles in the "
                        "qualifying hours (the paper's treatment)",
                        traffic_reduction=float(cfg["traffic_reduction"])))
    out.append({"action": "pavement heating", "effect": None, "variant": "heating",
                "predicted_height_m": None, "predicted_wavelength_m": None,
                "passages_to_hazard": None, "simulated": False, "members": 0,
                "detail": "keep the road surface above 0 degC in the qualifying hours",
                "basis": HEATING_BASIS})
    judged = [with_evidence(item) for item in out]
    withheld = [item | {"rank": None} for item in judged if item["status"] == "withheld"]
    # The best softer, the best stiffer suspension and the best speed limit only.
    best = {}
    for item in judged:
        if item["status"] == "withheld":
            continue
        key = item["action"]
        if key not in best or (item["effect"] is not None
                               and item["effect"] < best[key]["effect"]):
            best[key] = item

    def order(item):
        return (item["effect"] is None, item["effect"] or 0.0, item["variant"])
    confirmed = sorted((i for i in best.values() if i["status"] == "offered"), key=order)
    unconfirmed = sorted((i for i in best.values() if i["status"] == "unconfirmed"),
                         key=order)
    offered = ([item | {"rank": rank} for rank, item in enumerate(confirmed, start=1)]
               + [item | {"rank": None} for item in unconfirmed])
    return offered, withheld


def explain(result):
    """Plain-language sentences of a day's risk, for the report."""
    day = result["date"]
    if not result["triggered"]:
        return (f"{day}: conditions not met (severity {result['severity']}); no ripple "
                f"growth expected, risk none.")
    hazard_mm = result["hazard_height_m"] * 1e3
    low, high = result["height_band_m"]
    wl = result["predicted_wavelength_m"]
    reach = (f"the median reaches the {hazard_mm:g} mm hazard height after about "
             f"{result['passages_to_hazard']} passages"
             if result["passages_to_hazard"] is not None else
             f"the median stays below the {hazard_mm:g} mm hazard height")
    text = (f"{day}: {result['vehicles']:.0f} vehicles in {result['qualifying_hours']} "
            f"qualifying hour(s) are predicted to leave ripples "
            f"{result['predicted_height_m'] * 1e3:.1f} mm high "
            f"(10-90 %: {low * 1e3:.1f}-{high * 1e3:.1f} mm)"
            + (f", {wl:.2f} m apart" if wl is not None else "")
            + f"; {reach} ({result['probability_hazard']:.0%} of "
            f"{result['ensemble_members']} snow scenarios reach it). Cameras: "
            f"{result['camera_evidence']}"
            + (f" (observed wavelength {result['observed_wavelength_m']:.2f} m)"
               if result["observed_wavelength_m"] is not None else "")
            + f". Risk {result['risk_level']} ({result['risk_reason']}).")
    ranked = [a for a in result["advice"] if a["rank"] is not None and a["effect"] < 0]
    if ranked:
        top = ranked[0]
        text += (f" Most effective measure the evidence supports: {top['action']} "
                 f"({top['detail']}), {top['effect']:+.0%} height.")
    for item in result.get("withheld_advice", []):
        text += (f" Not offered: {item['action']} ({item['variant']}), whose simulated "
                 f"effect ({item['effect']:+.0%}) has the sign the measurements "
                 "contradict.")
    return text


def assess_day(db_path, site, date, *, progress=None):
    """Evaluate one site-day, store it in ``risk_daily`` and return it.

    Parameters
    ----------
    db_path : pathlib.Path
        The history database.
    site : sites.Site or str
        The site (a name is looked up in the default data home).
    date : datetime.date
        The site's local date.
    progress : callable, optional
        ``progress(done, total)`` over the ensemble runs, then the advice variants.

    Returns
    -------
    dict
        ``site``, ``date``, ``triggered``, ``risk_level``, ``predicted_height_m``,
        ``predicted_wavelength_m``, ``height_band_m`` ([low, high]),
        ``passages_to_hazard``, ``advice`` (ranked list), and ``severity``,
        ``hazard_height_m``, ``probability_hazard``, ``vehicles``, ``passages``,
        ``passage_scale``, ``ensemble_members``, ``qualifying_hours``,
        ``camera_evidence``, ``observed_wavelength_m``, ``wavelength_band_m``,
        ``growth``, ``caveats``, ``snow``, ``explanation``, ``model_version``.

    Raises
    ------
    ValueError
        The date has no ``daily_conditions`` row (run the conditions first).
    store.StoreError
        No history database.
    """
    site = _resolve_site(site)
    condition, traffic, ripples = read_day(db_path, site, date)
    if condition is None:
        raise ValueError(f"no conditions for site {site.id} on {date.isoformat()}: run "
                         f"corrugation conditions --site {site.id} --start "
                         f"{date.isoformat()} --end {date.isoformat()} first")
    cfg = site.risk
    hazard = float(cfg["hazard_height_m"])
    evidence, observed = camera_evidence(ripples)
    snow = site_snow(site)
    result = {"site": site.id, "date": date.isoformat(),
              "triggered": bool(condition["triggered"]), "severity": condition["severity"],
              "risk_level": "none", "predicted_height_m": None,
              "predicted_wavelength_m": None, "height_band_m": [None, None],
              "wavelength_band_m": [None, None], "passages_to_hazard": None,
              "probability_hazard": None, "hazard_height_m": hazard, "vehicles": 0.0,
              "passages": 0, "passage_scale": 1.0, "ensemble_members": 0,
              "qualifying_hours": 0, "camera_evidence": evidence,
              "observed_wavelength_m": observed, "advice": [], "withheld_advice": [],
              "risk_reason": "the conditions did not hold", "growth": [],
              "caveats": [], "snow": snow.as_dict(), "model_version": MODEL_VERSION}
    if result["triggered"]:
        vehicles, caveats = vehicles_per_qualifying_hour(
            condition, traffic, site.thresholds, site.timezone, date)
        seed = day_seed(site.id, date)
        members = ensemble.run_ensemble(
            site_fleet(site), vehicles, snow, site_road(site),
            members=int(cfg["ensemble_members"]), seed=seed,
            uncertainty=site_uncertainty(site),
            max_passages=int(cfg["max_simulated_passages"]),
            max_passage_scale=float(cfg["max_passage_scale"]), progress=progress)
        summary = summarize_members(members, hazard)
        result.update(
            predicted_height_m=summary["height_m"], height_band_m=summary["height_band_m"],
            predicted_wavelength_m=summary["wavelength_m"],
            wavelength_band_m=summary["wavelength_band_m"],
            passages_to_hazard=summary["passages_to_hazard"],
            probability_hazard=summary["probability_hazard"], growth=summary["growth"],
            passages=summary["passages"], passage_scale=summary["passage_scale"],
            vehicles=float(sum(vehicles)), ensemble_members=len(members),
            qualifying_hours=len(vehicles), caveats=caveats)
        result["risk_level"], result["risk_reason"] = risk_level(
            True, summary["height_m"], summary["probability_hazard"], hazard, evidence)
        result["advice"], result["withheld_advice"] = advice(site, vehicles, seed,
                                                             progress=progress)
    result["explanation"] = explain(result)
    write_day(db_path, site.id, date, result)
    return result


def _row(site_id, day, r):
    low, high = r["height_band_m"]
    wl_low, wl_high = r["wavelength_band_m"]
    return {
        "site_id": site_id, "local_date": day, "triggered": r["triggered"],
        "severity": r["severity"], "risk_level": r["risk_level"],
        "predicted_height_m": r["predicted_height_m"],
        "predicted_wavelength_m": r["predicted_wavelength_m"], "height_low_m": low,
        "height_high_m": high, "wavelength_low_m": wl_low, "wavelength_high_m": wl_high,
        "hazard_height_m": r["hazard_height_m"],
        "passages_to_hazard": r["passages_to_hazard"],
        "probability_hazard": r["probability_hazard"], "vehicles": r["vehicles"],
        "passages": r["passages"], "passage_scale": r["passage_scale"],
        "ensemble_members": r["ensemble_members"],
        "qualifying_hours": r["qualifying_hours"], "camera_evidence": r["camera_evidence"],
        "observed_wavelength_m": r["observed_wavelength_m"],
        "explanation": r["explanation"],
        "advice_json": json.dumps(r["advice"] + r["withheld_advice"], sort_keys=True),
        "growth_json": json.dumps(r["growth"], sort_keys=True),
        "caveats": r["caveats"], "snow_json": json.dumps(r["snow"], sort_keys=True),
        "model_version": r["model_version"]}


def write_day(db_path, site_id, day, result):
    """Replace the site's ``risk_results`` row of ``day`` with ``result``."""
    row = _row(site_id, day, result)
    with store.writer(db_path) as con, store.transaction(con):
        con.execute("DELETE FROM risk_results WHERE site_id = ? AND local_date = ?",
                    [site_id, day])
        con.execute(f"INSERT INTO risk_results ({', '.join(ROW_COLUMNS)}) VALUES "
                    f"({', '.join('?' for _ in ROW_COLUMNS)})",
                    [row[c] for c in ROW_COLUMNS])

