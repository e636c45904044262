"""A deterministic sample season: a Sapporo-like winter fortnight at the toll gate.

:func:`generate_season` writes what the pipeline ingests for the shipped site
``sapporo-tollgate`` (``data/sites/sapporo-tollgate.toml``): the hourly weather and
traffic as the project's canonical CSVs, and the two time-lapse cameras' frames,
rendered by :mod:`corrugation.pipeline.vision.scenes`, every few minutes in
daylight. Every value comes from fixed seeds and fixed tables, nothing from the
wall clock, so two runs write the same bytes.

The story
---------
The field study (Zheng et al., "Field observation", 19-25 January 2016) saw
washboard ripples at the toll gate when three conditions held together: snow depth
above 55 cm with about 4 cm of fresh snow before and then a declining accumulation,
an air temperature between -2 and 0 °C, and traffic of at least 70-80 vehicles/h
(strong growth above 140/h). The fortnight (:data:`DAY_STORY`, from 12 January
2026, a Monday) plays that out over a 57-70 cm snowpack, mostly at -10 to -3 °C:

* 13 January: 9 cm of snow overnight; 14 and 15 January (Wed, Thu) warm to -2 to
  0 °C in the afternoon while the snowpack settles: **ripples** (both days);
* 16 January (Fri): as warm, but the snowfall is more than 3 days old: none;
* 17 January: 2 cm, not enough; 20 January: a mild day above 0 °C;
* 21 January: 7 cm; 22 January (Thu) warms to the band: **ripples**;
* 24 January (Sat): snow and temperature pass, but weekend traffic stays below
  70 vehicles/h: none.

Which days have ripples is not this table's say: the generated weather and traffic
go through the conditions engine's own hourly rule
(:func:`corrugation.pipeline.conditions.evaluate_hourly`, with the site's
thresholds), and the ripples of a triggered day start growing at the first hour of
its first triggering run (:func:`scenes.ripple_contrast_at`), so the engine and the
frames agree by construction. Ripples that formed on a day are still there the next
morning when no snow has fallen since and that day triggers too; otherwise the
night's snow or ploughing has smoothed the road.

Layout under ``root``::

    weather/sapporo-tollgate-weather.csv     observed_at,air_temp_c,...,station
    traffic/sapporo-tollgate-traffic.csv     hour_start,vehicles
    cameras/<camera>/<YYYY-MM-DD>/<camera>_<YYYYMMDD>_<HHMMSS>.jpg   (local time)
    truth.json                               per day and per camera, see below

``truth.json`` holds, per day, whether it triggers, the ripples' onset (local
``HH:MM``, None on a day without), whether they were carried over from the day
before, their wavelength [m] and the day's frame count; per camera, the exact
calibration of the renderer's geometry
(:func:`corrugation.pipeline.vision.training.truth_calibration`) and the scene
fields of its geometry.
"""

import dataclasses
import datetime
import json
import math
import pathlib
import zoneinfo

import cv2
import numpy as np
import pandas as pd

from corrugation.parallel import ordered_map
from corrugation.pipeline import conditions, sites
from corrugation.pipeline.vision import scenes, training

# --- Site and calendar ---------------------------------------------------------------
#: The shipped site the season belongs to, and the station name its weather rows
#: carry (one of the site's ``[station] names``).
SITE_ID = "sapporo-tollgate"
STATION = "Sapporo"
#: First day of the default fortnight: a Monday, so weekdays and weekends fall as in
#: :data:`DAY_STORY`'s notes.
DEFAULT_START = datetime.date(2026, 1, 12)
#: Minutes between a camera's frames (the issue's "every 10 minutes in daylight").
FRAME_INTERVAL_MIN = 10
HOURS_PER_DAY = 24
MINUTES_PER_HOUR = 60
SECONDS_PER_HOUR = 3600
#: ``datetime.date.weekday()`` of Saturday; Saturday and Sunday are the weekend.
SATURDAY = 5

# --- Weather ---------------------------------------------------------------------------
#: Snow depth at the first hour of the look-back days [cm]: a deep midwinter
#: snowpack, which the story keeps between 57 and 70 cm (above the field study's
#: 55 cm).
INITIAL_SNOW_DEPTH_CM = 64.0
#: Settling of the snowpack [cm/h]: a slow base rate, a faster one per cm of snow
#: fallen in the last SETTLING_FRESH_HOURS (new snow compacts quickly), and melt per
#: degree above 0 °C.
SETTLING_BASE_CM_PER_H = 0.03
SETTLING_PER_FRESH_CM_PER_H = 0.012
SETTLING_FRESH_HOURS = 48
MELT_CM_PER_DEGC_H = 0.25
#: Local clock hours of the daily minimum and maximum air temperature [h].
HOUR_OF_MIN_TEMP = 6.0
HOUR_OF_MAX_TEMP = 14.0
#: Hour-to-hour noise of the air temperature: AR(1) step std [°C] and the share of
#: the previous deviation kept [-].
TEMP_NOISE_STD_C = 0.15
TEMP_NOISE_PERSISTENCE = 0.7
#: Rounding of the reported values, as JMA's hourly tables: 0.1 °C and 1 cm.
TEMP_DECIMALS = 1

#: One row per day, from three look-back days before the start: (daily minimum at
#: HOUR_OF_MIN_TEMP [°C], maximum at HOUR_OF_MAX_TEMP [°C], cloud cover [-],
#: snowfall events as (first local hour, hours, total [cm])), each with a note.
LOOKBACK_STORY = (
    (-9.0, -4.0, 0.4, ()),                 # Fri
    (-10.0, -5.0, 0.6, ((3, 3, 1),)),      # Sat: a dusting
    (-9.0, -4.5, 0.3, ()),                 # Sun
)
DAY_STORY = (
    (-8.0, -3.5, 0.5, ((20, 4, 3),)),      # Mon 12: snow sets in in the evening
    (-6.0, -3.5, 1.0, ((0, 10, 6),)),      # Tue 13: 9 cm in all, cold
    (-7.5, -0.6, 0.3, ()),                 # Wed 14: settling, -2..0 °C: ripples
    (-7.5, -0.7, 0.4, ()),                 # Thu 15: again: ripples
    (-7.5, -0.6, 0.5, ()),                 # Fri 16: warm, snowfall too old
    (-8.0, -4.0, 0.9, ((9, 4, 2),)),       # Sat 17: 2 cm, too little
    (-11.0, -6.0, 0.2, ()),                # Sun 18: cold and clear
    (-9.0, -4.0, 0.3, ()),                 # Mon 19: cold
    (-2.5, 2.5, 0.6, ()),                  # Tue 20: mild, above 0 °C
    (-5.0, -3.0, 1.0, ((6, 12, 7),)),      # Wed 21: 7 cm
    (-7.5, -0.6, 0.3, ()),                 # Thu 22: -2..0 °C: ripples
    (-9.0, -4.5, 0.4, ()),                 # Fri 23: cold
    (-7.5, -0.6, 0.4, ()),                 # Sat 24: weather passes, traffic low
    (-10.0, -5.0, 0.3, ()),                # Sun 25: cold
)
#: Minimum of the morning after the last day [°C], for the last evening's cooling.
FINAL_MORNING_MIN_C = -9.0

# --- Traffic ----------------------------------------------------------------------------
#: Vehicles in the hour starting at each local hour, weekdays: a night low, rush-hour
#: peaks above 140/h and a 74-79/h daytime plateau (the field study's 70-80/h onset).
WEEKDAY_VEHICLES = (12, 8, 6, 6, 10, 25, 55, 120, 152, 118, 78, 74, 76, 75, 77, 79,
                    115, 148, 122, 84, 58, 40, 28, 18)
#: The same on Saturdays and Sundays: no rush hours, at most 64/h.
WEEKEND_VEHICLES = (15, 10, 8, 6, 6, 10, 18, 30, 42, 52, 58, 62, 64, 63, 62, 60,
                    56, 50, 42, 35, 28, 22, 18, 14)
#: Half-width of the uniform integer noise on every count [vehicles/h]: small enough
#: that the weekday plateau stays at or above 70/h and weekends below it.
TRAFFIC_NOISE_VEHICLES = 3

# --- Frames ----------------------------------------------------------------------------
#: Frame size [px] (width, height). On two shared cores the fortnight's 1484 frames
#: took 70-80 s at 960 x 720 and 84-133 s at 1280 x 960 (the demo allows 90 s), and
#: the detector's false alarms on smooth days were 4-6 % of frames against 7-9 %.
IMAGE_SIZE_PX = (960, 720)
#: Frames are taken while the sun is higher than this [deg]: below it, the road in
#: the frame is too dark for the ripple detector.
MIN_SUN_ELEVATION_DEG = 2.0
#: JPEG quality of the written frames [-].
JPEG_QUALITY = 85
#: Roughness of the snow surface [-] (scenes.SceneSpec): compacted, traffic-smoothed
#: road snow. Rougher snow (0.4) doubled the detector's false alarms on smooth days.
SNOW_ROUGHNESS = 0.25
#: The cameras: id, snow-surface seed, and the SceneSpec fields of the fixed scene.
#: Both look east along the road (the default road bearing), from either side of the
#: gate, within the geometries the shipped ripple model was trained on
#: (vision.training.SPLITS).
CAMERAS = (
    ("gate-north", 11, {"camera_height_m": 4.5, "camera_pitch_deg": 17.0,
                        "camera_yaw_deg": 4.0, "horizontal_fov_deg": 60.0,
                        "camera_offset_m": -1.0, "pole_distance_m": 12.0,
                        "snow_roughness": SNOW_ROUGHNESS}),
    ("gate-south", 23, {"camera_height_m": 5.5, "camera_pitch_deg": 19.0,
                        "camera_yaw_deg": -3.0, "horizontal_fov_deg": 56.0,
                        "camera_offset_m": 1.2, "pole_distance_m": 16.0,
                        "snow_roughness": SNOW_ROUGHNESS}),
)
#: Seconds a vehicle is in view as it slows through the gate [s]: the mean number of
#: vehicles in a frame is the hour's count times this over an hour.
VEHICLE_DWELL_S = 15.0
#: Falling snow in the frame per cm/h of snowfall [flakes/Mpx] (scenes: about 500
#: is light snow, 3000 heavy).
FLAKES_PER_MPX_PER_CM_H = 1200.0

# --- Ripples -----------------------------------------------------------------------------
#: Crest spacing of a ripple day is drawn in this range [m]: the field study's road
#: observations.
RIPPLE_WAVELENGTH_RANGE_M = (0.4, 0.6)
#: Rounding of the drawn wavelength [decimals of a metre].
WAVELENGTH_DECIMALS = 2
#: Hours from onset to full contrast, and the full contrast [-] (the field study:
#: from about 15:00, significant by 17:00).
RIPPLE_GROWTH_HOURS = 2.5
RIPPLE_FINAL_CONTRAST = 0.6

# --- Seeds ---------------------------------------------------------------------------------
#: Independent streams of one fixed seed: weather noise, traffic noise, ripples per
#: day, frames per camera and day.
SEASON_SEED = 2016
STREAM_WEATHER, STREAM_TRAFFIC, STREAM_RIPPLES, STREAM_FRAMES = range(4)
#: Seeds of the frames are drawn below this [-].
FRAME_SEED_LIMIT = 2 ** 31


@dataclasses.dataclass(frozen=True)
class Season:
    """A generated sample season.

    Parameters
    ----------
    root : pathlib.Path
        Folder it was written to.
    site_id : str
        The site: :data:`SITE_ID`.
    days : list of datetime.date
        The local dates of the season (without the look-back days).
    ripple_days : list of datetime.date
        The days with ripples in the frames (the triggered days).
    cameras : dict of str to CameraCalibration
        Exact calibration of each camera.
    paths : dict
        ``weather`` and ``traffic`` CSVs, ``truth`` JSON (pathlib.Path) and
        ``cameras``: camera id to its frame folder.
    frame_count : int
        Frames written, both cameras.
    """

    root: pathlib.Path
    site_id: str
    days: list
    ripple_days: list
    cameras: dict
    paths: dict
    frame_count: int


@dataclasses.dataclass(frozen=True)
class _Frame:
    """One frame to render: its spec and file (small, to pickle to a worker)."""

    spec: scenes.SceneSpec
    path: str


def shipped_site():
    """The shipped ``sapporo-tollgate`` site (thresholds, zone, cameras)."""
    return sites.load_site(sites.shipped_sites_dir() / f"{SITE_ID}.toml")


def lookback_days(thresholds):
    """Days of weather before the start that the fresh-snowfall and decline windows need.

    Parameters
    ----------
    thresholds : dict
        The site's thresholds.

    Returns
    -------
    int
    """
    return max(int(math.ceil(thresholds["fresh_snowfall_window_days"])),
               int(math.ceil(thresholds["snow_decline_window_hours"] / HOURS_PER_DAY)))


def _story(days, lookback):
    """The rows of :data:`DAY_STORY` for ``days`` days and ``lookback`` days before."""
    if days < 1 or days > len(DAY_STORY):
        raise ValueError(f"days must be 1 to {len(DAY_STORY)} (the story is a fortnight)")
    if lookback > len(LOOKBACK_STORY):
        raise ValueError(f"the story has {len(LOOKBACK_STORY)} look-back days, the site's "
                         f"windows need {lookback}")
    return LOOKBACK_STORY[len(LOOKBACK_STORY) - lookback:] + DAY_STORY[:days]


def _diurnal_temperature(clock_h, day_min, day_max, next_min):
    """Air temperature [°C] at local clock hours of one day, from its extremes.

    A half-cosine rises from the day's minimum at HOUR_OF_MIN_TEMP to its maximum at
    HOUR_OF_MAX_TEMP; after it, another falls to the next morning's minimum
    (``clock_h`` beyond 24 is the next night).
    """
    rising = (clock_h >= HOUR_OF_MIN_TEMP) & (clock_h <= HOUR_OF_MAX_TEMP)
    rise = 0.5 - 0.5 * np.cos(np.pi * (clock_h - HOUR_OF_MIN_TEMP)
                              / (HOUR_OF_MAX_TEMP - HOUR_OF_MIN_TEMP))
    fall_span = HOURS_PER_DAY - (HOUR_OF_MAX_TEMP - HOUR_OF_MIN_TEMP)
    fall = 0.5 + 0.5 * np.cos(np.pi * (clock_h - HOUR_OF_MAX_TEMP) / fall_span)
    return np.where(rising, day_min + (day_max - day_min) * rise,
                    next_min + (day_max - next_min) * fall)


def weather_hours(start, days, lookback, timezone):
    """The hourly weather of the story.

    Parameters
    ----------
    start : datetime.date
        First day of the season.
    days, lookback : int
        Days of the season and look-back days before it.
    timezone : str
        IANA zone of the site.

    Returns
    -------
    pandas.DataFrame
        ``observed_at`` (tz-aware local, end of each hour, from 01:00 of the first
        look-back day to 24:00 of the last day), ``air_temp_c`` [°C],
        ``snow_depth_cm`` [cm], ``snowfall_cm`` [cm] (of the hour), rounded as JMA
        reports them, and ``overcast`` [-] (cloud cover, for the frames).
    """
    story = _story(days, lookback)
    zone = zoneinfo.ZoneInfo(timezone)
    first = datetime.datetime.combine(start - datetime.timedelta(days=lookback),
                                      datetime.time(), zone)
    hours = len(story) * HOURS_PER_DAY
    ends = pd.date_range(first + datetime.timedelta(hours=1), periods=hours, freq="h")
    # Clock hour of each hour's end on its own day (24 for midnight).
    clock = np.tile(np.arange(1, HOURS_PER_DAY + 1, dtype=float), len(story))
    day = np.repeat(np.arange(len(story)), HOURS_PER_DAY)
    mins = np.array([row[0] for row in story])
    maxs = np.array([row[1] for row in story])
    next_mins = np.append(mins[1:], FINAL_MORNING_MIN_C)
    # Before the morning minimum the day is still in the previous evening's fall.
    early = clock < HOUR_OF_MIN_TEMP
    prev_day = np.maximum(day - 1, 0)
    temperature = np.where(
        early,
        _diurnal_temperature(clock + HOURS_PER_DAY, mins[prev_day], maxs[prev_day],
                             mins[day]),
        _diurnal_temperature(clock, mins[day], maxs[day], next_mins[day]))
    rng = np.random.default_rng((SEASON_SEED, STREAM_WEATHER))
    noise = np.zeros(hours)
    steps = rng.normal(0, TEMP_NOISE_STD_C, hours)
    for i in range(1, hours):
        noise[i] = TEMP_NOISE_PERSISTENCE * noise[i - 1] + steps[i]
    temperature = np.round(temperature + noise, TEMP_DECIMALS)
    snowfall = np.zeros(hours)
    overcast = np.array([story[d][2] for d in day])
    for index, row in enumerate(story):
        for first_hour, length, total in row[3]:
            begin = index * HOURS_PER_DAY + first_hour
            # Whole centimetres spread evenly over the event's hours (JMA reports
            # hourly snowfall in cm): the largest remainders get the rest.
            shares = np.full(length, total / length)
            amounts = np.floor(shares)
            order = np.argsort(-(shares - amounts), kind="stable")
            amounts[order[:int(total - amounts.sum())]] += 1
            snowfall[begin:begin + length] += amounts
            overcast[begin:begin + length] = 1.0
    depth = np.empty(hours)
    level = INITIAL_SNOW_DEPTH_CM
    for i in range(hours):
        recent = snowfall[max(i - SETTLING_FRESH_HOURS, 0):i].sum()
        level += snowfall[i] - (SETTLING_BASE_CM_PER_H + SETTLING_PER_FRESH_CM_PER_H * recent
                                + MELT_CM_PER_DEGC_H * max(temperature[i], 0.0))
        depth[i] = level
    return pd.DataFrame({"observed_at": ends, "air_temp_c": temperature,
                         "snow_depth_cm": np.round(depth), "snowfall_cm": snowfall,
                         "overcast": overcast})


def traffic_hours(start, days, lookback, timezone):
    """The hourly traffic counts of the story.

    Parameters
    ----------
    start : datetime.date
        First day of the season.
    days, lookback : int
        Days of the season and look-back days before it.
    timezone : str
        IANA zone of the site.

    Returns
    -------
    pandas.DataFrame
        ``hour_start`` (tz-aware local) and ``vehicles`` [vehicles/h], every hour
        of the look-back days and the season.
    """
    zone = zoneinfo.ZoneInfo(timezone)
    first = start - datetime.timedelta(days=lookback)
    rng = np.random.default_rng((SEASON_SEED, STREAM_TRAFFIC))
    starts, counts = [], []
    for offset in range(lookback + days):
        day = first + datetime.timedelta(days=offset)
        profile = WEEKEND_VEHICLES if day.weekday() >= SATURDAY else WEEKDAY_VEHICLES
        noise = rng.integers(-TRAFFIC_NOISE_VEHICLES, TRAFFIC_NOISE_VEHICLES + 1,
                             HOURS_PER_DAY)
        for hour in range(HOURS_PER_DAY):
            starts.append(datetime.datetime.combine(day, datetime.time(hour), zone))
            counts.append(int(profile[hour] + noise[hour]))
    return pd.DataFrame({"hour_start": pd.to_datetime(starts), "vehicles": counts})


def ripple_onsets(weather, traffic, site, dates):
    """Triggered days and the local hour their ripples begin, by the engine's rule.

    Parameters
    ----------
    weather, traffic : pandas.DataFrame
        From :func:`weather_hours` and :func:`traffic_hours`.
    site : sites.Site
        Its thresholds and zone.
    dates : sequence of datetime.date
        Days to evaluate.

    Returns
    -------
    dict of datetime.date to float or None
        Start [local h] of the first hour of the first run of triggering hours
        (:func:`conditions.evaluate_hourly`), None on a day that does not trigger.
    """
    results = conditions.evaluate_hourly(weather, traffic, site.thresholds,
                                         site.timezone, list(dates))
    zone = zoneinfo.ZoneInfo(site.timezone)
    min_hours = int(site.thresholds["min_trigger_hours"])
    onsets = {}
    for result in results:
        onsets[result["date"]] = None
        if not result["triggered"]:
            continue
        ends = [pd.Timestamp(t).tz_convert(zone) for t in result["qualifying_hours"]]
        for i, end in enumerate(ends):
            run = ends[i:i + min_hours]
            if (len(run) == min_hours
                    and run[-1] - end == pd.Timedelta(hours=min_hours - 1)):
                begin = end - pd.Timedelta(hours=1)
                onsets[result["date"]] = begin.hour + begin.minute / MINUTES_PER_HOUR
                break
    return onsets


def day_ripples(onsets, weather, timezone, seed=SEASON_SEED):
    """Each day's ripples: onset, whether carried over, wavelength and phase.

    A triggered day's ripples start growing at its onset, unless the day before had
    ripples and no snow has fallen since their onset: then they are yesterday's,
    full-grown from the morning.

    Parameters
    ----------
    onsets : dict of datetime.date to float or None
        From :func:`ripple_onsets`, in date order.
    weather : pandas.DataFrame
        From :func:`weather_hours` (its snowfall tells whether snow covered them).
    timezone : str
        IANA zone of the site.
    seed : int
        Seed of the wavelengths and phases.

    Returns
    -------
    dict of datetime.date to dict or None
        ``onset_h`` (local hour the ripples start growing; a carried-over day's is
        the previous day's minus 24 h), ``carried_over`` (bool), ``wavelength_m``,
        ``phase_rad``; None for a day without ripples.
    """
    rng = np.random.default_rng((seed, STREAM_RIPPLES))
    zone = zoneinfo.ZoneInfo(timezone)
    ends = pd.to_datetime(weather["observed_at"]).dt.tz_convert(zone)
    days, previous = {}, None
    for day, onset in onsets.items():
        # Drawn on every day, so that a day's ripples do not depend on the others.
        wavelength = round(float(rng.uniform(*RIPPLE_WAVELENGTH_RANGE_M)),
                           WAVELENGTH_DECIMALS)
        phase = float(rng.uniform(0, 2 * math.pi))
        if onset is None:
            days[day], previous = None, None
            continue
        midnight = datetime.datetime.combine(day, datetime.time(), zone)
        if previous is not None:
            since = midnight + datetime.timedelta(hours=previous["onset_h"]
                                                  - HOURS_PER_DAY)
            covered = weather["snowfall_cm"][(ends > since) & (ends <= midnight)].sum()
            if covered == 0:
                days[day] = previous = {**previous, "carried_over": True,
                                        "onset_h": previous["onset_h"] - HOURS_PER_DAY}
                continue
        days[day] = previous = {"onset_h": onset, "carried_over": False,
                                "wavelength_m": wavelength, "phase_rad": phase}
    return days


def daylight_times(day, interval_min, latitude_deg, longitude_deg, utc_offset_h):
    """Local clock times [h] of a day's frames: on the interval grid, sun above the limit.

    Parameters
    ----------
    day : datetime.date
        The day.
    interval_min : int
        Minutes between frames.
    latitude_deg, longitude_deg : float
        Site position [deg].
    utc_offset_h : float
        Offset of the local clock from UTC [h].

    Returns
    -------
    list of int
        Minutes after local midnight.
    """
    day_of_year = day.timetuple().tm_yday
    return [minute for minute in range(0, HOURS_PER_DAY * MINUTES_PER_HOUR, interval_min)
            if scenes.solar_position(minute / MINUTES_PER_HOUR, day_of_year,
                                     latitude_deg, longitude_deg,
                                     utc_offset_h)[0] > MIN_SUN_ELEVATION_DEG]


def camera_spec(camera_id):
    """The fixed SceneSpec of a camera (no ripples, noon light; per-frame fields vary).

    Parameters
    ----------
    camera_id : str
        One of :data:`CAMERAS`.

    Returns
    -------
    scenes.SceneSpec
    """
    for name, surface_seed, geometry in CAMERAS:
        if name == camera_id:
            return scenes.SceneSpec(image_width_px=IMAGE_SIZE_PX[0],
                                    image_height_px=IMAGE_SIZE_PX[1],
                                    snow_texture_seed=surface_seed, jpeg_quality=None,
                                    **geometry)
    raise ValueError(f"unknown camera {camera_id!r}")


def camera_calibration(camera_id):
    """The exact calibration of a camera, from the renderer's truth.

    Parameters
    ----------
    camera_id : str
        One of :data:`CAMERAS`.

    Returns
    -------
    CameraCalibration
    """
    spec = camera_spec(camera_id)
    truth = scenes.scene_truth(spec, scenes.rendered_stretch_m(spec),
                               scenes.frame_light(spec))
    return training.truth_calibration(truth)


def _frames(root, dates, weather, traffic, ripples, site, interval_min):
    """The frames to render, sorted by camera, day and time."""
    zone = zoneinfo.ZoneInfo(site.timezone)
    local = pd.to_datetime(weather["observed_at"]).dt.tz_convert(zone)
    # Each hour's weather by its start (the hour a frame falls in).
    by_start = weather.assign(start=local - pd.Timedelta(hours=1)).set_index("start")
    vehicles = traffic.set_index(
        pd.to_datetime(traffic["hour_start"]).dt.tz_convert(zone))["vehicles"]
    frames = []
    for camera_index, (camera_id, surface_seed, _) in enumerate(CAMERAS):
        base = camera_spec(camera_id)
        # The snow surface changes with each fresh snowfall: a new one on each day
        # with snow in the day before its first frame.
        epoch = 0
        for day in dates:
            start = datetime.datetime.combine(day, datetime.time(), zone)
            offset_h = start.utcoffset().total_seconds() / SECONDS_PER_HOUR
            minutes = daylight_times(day, interval_min, base.latitude_deg,
                                     base.longitude_deg, offset_h)
            first_frame = start + datetime.timedelta(minutes=minutes[0])
            before = by_start.loc[first_frame - datetime.timedelta(hours=HOURS_PER_DAY):
                                  first_frame - datetime.timedelta(hours=1)]
            epoch += int(before["snowfall_cm"].sum() > 0)
            rng = np.random.default_rng((SEASON_SEED, STREAM_FRAMES, camera_index,
                                         day.toordinal()))
            ripple = ripples[day]
            folder = pathlib.Path(root) / "cameras" / camera_id / day.isoformat()
            for minute in minutes:
                moment = start + datetime.timedelta(minutes=minute)
                hour_start = moment.replace(minute=0)
                row = by_start.loc[hour_start]
                hour = minute / MINUTES_PER_HOUR
                contrast = 0.0
                wavelength, phase = None, 0.0
                if ripple is not None:
                    contrast = scenes.ripple_contrast_at(hour, ripple["onset_h"],
                                                         RIPPLE_GROWTH_HOURS,
                                                         RIPPLE_FINAL_CONTRAST)
                    wavelength, phase = ripple["wavelength_m"], ripple["phase_rad"]
                spec = dataclasses.replace(
                    base, hour=hour, day_of_year=day.timetuple().tm_yday,
                    utc_offset_h=offset_h, overcast=float(row["overcast"]),
                    snowfall_flakes_per_mpx=float(row["snowfall_cm"])
                    * FLAKES_PER_MPX_PER_CM_H,
                    vehicle_count=int(rng.poisson(vehicles[hour_start] * VEHICLE_DWELL_S
                                                  / SECONDS_PER_HOUR)),
                    ripple_wavelength_m=wavelength, ripple_phase_rad=phase,
                    ripple_contrast=contrast,
                    snow_texture_seed=surface_seed + epoch,
                    seed=int(rng.integers(FRAME_SEED_LIMIT)))
                name = f"{camera_id}_{moment:%Y%m%d_%H%M%S}.jpg"
                frames.append(_Frame(spec=spec, path=str(folder / name)))
    return frames


def render_frame(frame):
    """Render one frame and write it as a JPEG (a worker's task; returns None)."""
    image, _ = scenes.render_scene(frame.spec)
    if not cv2.imwrite(frame.path, image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]):
        raise OSError(f"could not write {frame.path}")


def _write_weather(path, weather, timezone):
    """The canonical hourly weather CSV (observed_at with its offset)."""
    local = pd.to_datetime(weather["observed_at"]).dt.tz_convert(timezone)
    lines = ["observed_at,air_temp_c,snow_depth_cm,snowfall_cm,station"]
    for moment, temp, depth, snow in zip(local, weather["air_temp_c"],
                                         weather["snow_depth_cm"], weather["snowfall_cm"]):
        lines.append(f"{moment.isoformat()},{temp:.{TEMP_DECIMALS}f},{int(depth)},"
                     f"{int(snow)},{STATION}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _write_traffic(path, traffic):
    """The canonical traffic CSV (hour_start with its offset)."""
    lines = ["hour_start,vehicles"]
    lines += [f"{pd.Timestamp(start).isoformat()},{int(count)}"
              for start, count in zip(traffic["hour_start"], traffic["vehicles"])]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _calibration_json(calibration):
    """A CameraCalibration as JSON-ready lists."""
    return {"image_size_px": [int(v) for v in calibration.image_size_px],
            "image_points_px": np.asarray(calibration.image_points_px).tolist(),
            "road_points_m": np.asarray(calibration.road_points_m).tolist(),
            "road_polygon_px": np.asarray(calibration.road_polygon_px).tolist(),
            "travel_direction": np.asarray(calibration.travel_direction).tolist()}


def _clock(hour):
    """Local ``HH:MM`` of an hour of the day [h]."""
    minutes = int(round(hour * MINUTES_PER_HOUR))
    return f"{minutes // MINUTES_PER_HOUR:02d}:{minutes % MINUTES_PER_HOUR:02d}"


def generate_season(root, *, start=DEFAULT_START, days=len(DAY_STORY),
                    frame_interval_min=FRAME_INTERVAL_MIN, workers=None, progress=None):
    """Write the sample season under ``root`` (see the module docstring).

    Parameters
    ----------
    root : str or pathlib.Path
        Output folder (created; the season's files are overwritten, others kept).
    start : datetime.date
        First day.
    days : int
        Number of days, 1 to the story's 14.
    frame_interval_min : int
        Minutes between frames of a camera [min]; frames fall on multiples of it
        after local midnight.
    workers : int, optional
        Processes rendering frames; default the number of CPUs.
    progress : callable, optional
        Called with (done, total) frames as they are written.

    Returns
    -------
    Season
    """
    if frame_interval_min < 1 or (HOURS_PER_DAY * MINUTES_PER_HOUR) % frame_interval_min:
        raise ValueError("frame_interval_min must divide a day into whole minutes")
    root = pathlib.Path(root)
    site = shipped_site()
    lookback = lookback_days(site.thresholds)
    dates = [start + datetime.timedelta(days=i) for i in range(days)]
    weather = weather_hours(start, days, lookback, site.timezone)
    traffic = traffic_hours(start, days, lookback, site.timezone)
    onsets = ripple_onsets(weather, traffic, site, dates)
    ripples = day_ripples(onsets, weather, site.timezone)
    paths = {"weather": root / "weather" / f"{SITE_ID}-weather.csv",
             "traffic": root / "traffic" / f"{SITE_ID}-traffic.csv",
             "truth": root / "truth.json",
             "cameras": {camera_id: root / "cameras" / camera_id
                         for camera_id, _, _ in CAMERAS}}
    for path in (paths["weather"], paths["traffic"]):
        path.parent.mkdir(parents=True, exist_ok=True)
    _write_weather(paths["weather"], weather, site.timezone)
    _write_traffic(paths["traffic"], traffic)
    frames = _frames(root, dates, weather, traffic, ripples, site, frame_interval_min)
    for folder in sorted({str(pathlib.Path(frame.path).parent) for frame in frames}):
        pathlib.Path(folder).mkdir(parents=True, exist_ok=True)
    ordered_map(render_frame, frames, workers=workers, processes=True, progress=progress)
    calibrations = {camera_id: camera_calibration(camera_id)
                    for camera_id, _, _ in CAMERAS}
    per_day = []
    for day in dates:
        ripple = ripples[day]
        per_day.append({
            "date": day.isoformat(), "triggered": onsets[day] is not None,
            "onset_local": None if onsets[day] is None else _clock(onsets[day]),
            "carried_over": ripple is not None and ripple["carried_over"],
            "wavelength_m": None if ripple is None else ripple["wavelength_m"],
            "frames": sum(pathlib.Path(f.path).parent.name == day.isoformat()
                          for f in frames)})
    truth = {"site_id": SITE_ID, "timezone": site.timezone,
             "frame_interval_min": frame_interval_min,
             "ripple_growth_hours": RIPPLE_GROWTH_HOURS,
             "ripple_final_contrast": RIPPLE_FINAL_CONTRAST, "days": per_day,
             "cameras": {camera_id: {
                 "calibration": _calibration_json(calibrations[camera_id]),
                 "geometry": geometry, "snow_texture_seed": surface_seed}
                 for camera_id, surface_seed, geometry in CAMERAS}}
    paths["truth"].write_text(json.dumps(truth, indent=2, sort_keys=True) + "\n",
                              encoding="utf-8")
    return Season(root=root, site_id=SITE_ID, days=dates,
                  ripple_days=[day for day in dates if ripples[day] is not None],
                  cameras=calibrations, paths=paths, frame_count=len(frames))
