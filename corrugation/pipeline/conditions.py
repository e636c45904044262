"""The conditions engine: the field study's snow, temperature and traffic test.

Zheng et al., "Field observation" (19-25 January 2016, Hokkaido University toll
gate): corrugation appeared only when three conditions held together,

1. **snow**: snow depth above 55 cm, with fresh snowfall before it (about 4 cm on
   average) and then a declining accumulation;
2. **temperature**: air temperature between -2 and 0 °C after the snowfall (none
   outside that band);
3. **traffic**: growth began at about 70-80 vehicles/h and was strong above
   140 vehicles/h.

Every number comes from the site's ``thresholds`` (``sites.DEFAULT_THRESHOLDS``),
so each one can be overridden per site. This module is pure: pandas frames in,
one result per local date out; :func:`evaluate_site` reads the history, evaluates
and stores (view ``daily_conditions``), and :func:`outlook` does the same on a
weather forecast (view ``conditions_outlook``, apart from the observations).
``conditions_calibration`` scores the rule against labelled days and proposes
thresholds.

Definitions (the paper gives the conditions, not an algorithm; these are this
project's choices and are documented in docs/SCHEMA.md as well):

* **Three-valued statuses.** Every test is ``"pass"``, ``"fail"`` or ``"unknown"``;
  a missing value, or one QC-flagged for its element (``qc_flagged`` in
  docs/SCHEMA.md), is unknown, never silently a pass or a fail. A combination fails
  when any part fails, passes when all parts pass, else is unknown.
* **Hourly mode** (the date has hourly weather). Each hour, ending at
  ``observed_at``, is tested on a complete hourly grid of the local day (an hour with
  no row at all is unknown):

  - snow depth: ``snow_depth_cm > snow_depth_min_cm`` (strictly above);
  - fresh snowfall: the snow fallen in the ``fresh_snowfall_window_days`` x 24 hours
    ending at the hour is ``>= fresh_snowfall_cm`` (the paper's "average of 4 cm" is
    the mean, over its two corrugation days, of the snow fallen before them, so the
    total in the window is compared). Known values already reaching the threshold
    pass although some hours are missing; otherwise a missing hour makes it unknown;
  - declining accumulation: the depth is lower than the highest depth of the
    ``snow_decline_window_hours`` hours before it (the snowpack is settling after
    the snowfall rather than still growing);
  - temperature: ``air_temp_min_c <= air_temp_c <= air_temp_max_c`` (both ends
    included: -2 and 0 °C are in the band);
  - traffic: ``vehicles >= traffic_onset_vehicles_per_h`` (counts of the hour
    starting one hour before ``observed_at``); ``> traffic_strong_vehicles_per_h``
    is strong.

  A day is **triggered** when, for at least ``min_trigger_hours`` consecutive hours,
  snow and temperature pass and traffic does not fail (an hour with unknown traffic
  counts, and the day carries the caveat "traffic unknown": a day can be triggered on
  weather alone). A condition's day status is ``pass`` when it holds for that many
  consecutive hours, ``fail`` when it cannot (not even if every unknown hour had
  passed), else ``unknown``. ``hours`` is the number of hours of the day meeting all
  conditions (traffic pass or unknown).
* **Daily mode** (only daily weather exists for the date): the day's (deepest) snow
  depth, the snowfall of the ``fresh_snowfall_window_days`` days ending on the date,
  and a decline against the deepest snow of the ``ceil(snow_decline_window_hours /
  24)`` days before. Temperature passes when the daily mean is in the band, fails
  when the day's range misses the band entirely (max below the band or min above
  it), and is unknown otherwise (the band was reached, for a time daily data cannot
  tell). Traffic (hourly counts) passes when ``min_trigger_hours`` consecutive hours
  reach the onset level. A day is triggered when snow and temperature pass and
  traffic does not fail; ``hours`` is None.
* **Derived snowfall.** Where the weather has no snowfall element (no snowfall
  value in the evaluated frame), fresh snowfall is the largest rise of snow depth
  within the window (a depth minus the lowest depth before it in the window; a sum
  of hourly rises would count the sensor's 1 cm ups and downs), and the result says
  so in its caveats.
* **Severity.** ``warning``: triggered, and traffic exceeded the strong level in a
  triggering hour (daily mode: in any hour of the day). ``watch``: triggered with
  traffic only at the onset level or unknown; or not triggered but no condition
  failed, so missing data alone kept the day from triggering. ``none`` otherwise.
"""

import datetime
import json
import math

import numpy as np
import pandas as pd

from corrugation.pipeline import qc, store
from corrugation.pipeline.ingest import records

PASS, FAIL, UNKNOWN = "pass", "fail", "unknown"
SEVERITIES = ("none", "watch", "warning")
#: Caveat of a result whose fresh snowfall was derived from snow depth.
CAVEAT_DERIVED = "fresh snowfall derived from snow-depth increases (no snowfall element)"
CAVEAT_TRAFFIC = "traffic unknown"
HOUR = pd.Timedelta(hours=1)
HOURS_PER_DAY = 24
#: Element names, as QC flags name them (``range:air_temp_c``).
ELEMENTS = ("air_temp_c", "snow_depth_cm", "snowfall_cm")
#: Keys of each day's result that ``conditions --json`` prints, in order (the
#: issue's contract and the extras), and the keys an ``outlook --json`` object has
#: beyond them.
JSON_KEYS = ("date", "snow", "temperature", "traffic", "triggered", "severity",
             "hours", "explanation", "mode", "snow_detail", "temperature_detail",
             "traffic_detail", "qualifying_hours", "caveats")
OUTLOOK_JSON_KEYS = ("source", "issued_at", "forecast_hours", "observed_hours")
DAILY_ELEMENTS = ("air_temp_mean_c", "air_temp_min_c", "air_temp_max_c",
                  "snow_depth_cm", "snowfall_cm")


def combine(*statuses):
    """Three-valued AND: fail if any fails, pass if all pass, else unknown."""
    if FAIL in statuses:
        return FAIL
    if all(s == PASS for s in statuses):
        return PASS
    return UNKNOWN


def _status(known, ok):
    """Element-wise status arrays from boolean arrays (known, condition)."""
    out = np.full(len(known), UNKNOWN, dtype=object)
    out[known & ok] = PASS
    out[known & ~ok] = FAIL
    return out


def _combine_arrays(*arrays):
    out = np.full(len(arrays[0]), PASS, dtype=object)
    unknown = np.zeros(len(arrays[0]), bool)
    fail = np.zeros(len(arrays[0]), bool)
    for a in arrays:
        unknown |= a == UNKNOWN
        fail |= a == FAIL
    out[unknown] = UNKNOWN
    out[fail] = FAIL
    return out


def longest_run(mask):
    """Length of the longest run of True in a boolean sequence [elements]."""
    best = run = 0
    for value in mask:
        run = run + 1 if value else 0
        best = max(best, run)
    return best


def _run_status(statuses, min_hours):
    """Day status of an hourly condition: it holds for ``min_hours`` consecutive
    hours (pass), cannot even with every unknown hour passing (fail), or unknown."""
    statuses = np.asarray(statuses, dtype=object)
    if longest_run(statuses == PASS) >= min_hours:
        return PASS
    if longest_run(statuses != FAIL) < min_hours:
        return FAIL
    return UNKNOWN


def clean_values(frame, elements):
    """Copy of ``frame`` with values QC-flagged for their element set to NaN.

    Parameters
    ----------
    frame : pandas.DataFrame
        Rows with the ``elements`` columns and optionally ``qc_flags`` (lists).
    elements : sequence of str
        Value columns.

    Returns
    -------
    frame : pandas.DataFrame
    ignored : int
        Values set to NaN because they were flagged.
    """
    frame = frame.copy()
    ignored = 0
    if "qc_flags" not in frame or frame.empty:
        return frame, ignored
    for element in elements:
        if element not in frame:
            continue
        mask = (np.array([qc.flagged(f, element) for f in frame["qc_flags"]], dtype=bool)
                & frame[element].notna().to_numpy())
        ignored += int(mask.sum())
        frame.loc[mask, element] = np.nan
    return frame, ignored


def _fmt(value, unit=""):
    """A number for an explanation: at most one decimal, ``-0`` as ``0``."""
    text = f"{value:.1f}".rstrip("0").rstrip(".")
    return ("0" if text == "-0" else text) + unit


def _window_sum(values, threshold):
    """Status and total of a windowed sum with missing values.

    ``values`` is a 2-D array (rows: evaluation points, columns: the window). A row
    passes when its known values already reach ``threshold``, fails when all are
    known and stay below, else is unknown.
    """
    known_sum = np.nansum(values, axis=1)
    complete = ~np.isnan(values).any(axis=1)
    status = np.full(len(values), UNKNOWN, dtype=object)
    status[known_sum >= threshold] = PASS
    status[complete & (known_sum < threshold)] = FAIL
    return status, known_sum


def lagged(series, lags):
    """2-D array whose column k is ``series`` shifted by ``lags[k]`` rows."""
    return np.column_stack([series.shift(lag).to_numpy(float) for lag in lags])


def fresh_snowfall(grid, window, threshold_cm, derive):
    """Fresh snow of the ``window`` rows ending at each row, and its status.

    Parameters
    ----------
    grid : pandas.DataFrame
        Regular rows (hours or days) with ``snowfall_cm`` and ``snow_depth_cm`` [cm].
    window : int
        Rows in the window (the row itself and those before it).
    threshold_cm : float
        Fresh snow needed [cm].
    derive : bool
        No snowfall element: use the largest rise of snow depth within the window
        (the depth after minus the lowest depth before it), which a noisy depth
        series going up and down by 1 cm does not inflate as a sum of rises would.

    Returns
    -------
    status : numpy.ndarray of str
        pass when the known values already reach the threshold, fail when the whole
        window is known and stays below, else unknown.
    amount_cm : numpy.ndarray
        The known fresh snow [cm].
    """
    if not derive:
        return _window_sum(lagged(grid["snowfall_cm"], range(window)), threshold_cm)
    # Columns oldest to newest; the running minimum skips missing depths.
    depths = lagged(grid["snow_depth_cm"], range(window - 1, -1, -1))
    lowest = np.fmin.accumulate(np.where(np.isnan(depths), np.inf, depths), axis=1)
    rises = np.where(np.isnan(depths) | np.isinf(lowest), np.nan, depths - lowest)
    with np.errstate(all="ignore"):
        amount = np.where(np.isnan(rises).all(axis=1), 0.0,
                          np.nanmax(np.where(np.isnan(rises), -np.inf, rises), axis=1))
    complete = ~np.isnan(depths).any(axis=1)
    status = np.full(len(depths), UNKNOWN, dtype=object)
    status[amount >= threshold_cm] = PASS
    status[complete & (amount < threshold_cm)] = FAIL
    return status, amount


def hourly_grid(weather, timezone, dates):
    """The weather on a complete hourly grid of the given local dates and before.

    Parameters
    ----------
    weather : pandas.DataFrame
        ``observed_at`` (tz-aware, end of the hour), ``air_temp_c`` [°C],
        ``snow_depth_cm`` [cm], ``snowfall_cm`` [cm], optionally ``qc_flags``.
    timezone : str
        IANA zone of the site.
    dates : sequence of datetime.date
        Local dates the grid must cover whole (hours ending 01:00 to 24:00).

    Returns
    -------
    pandas.DataFrame
        Indexed by ``observed_at`` (UTC, hourly), with ``local_date`` and the value
        columns; hours without a row have NaN values.
    """
    observed = pd.to_datetime(weather["observed_at"], utc=True)
    first = min([min(dates)]
                + list(records.hour_ending_local_dates(observed, timezone).dt.date))
    last = max(dates)
    start = pd.Timestamp(first).tz_localize(timezone) + HOUR
    end = (pd.Timestamp(last) + pd.Timedelta(days=1)).tz_localize(timezone)
    index = pd.date_range(start.tz_convert("UTC"), end.tz_convert("UTC"), freq="h",
                          name="observed_at")
    values = weather.assign(observed_at=observed.dt.ceil("h"))
    values = values.drop_duplicates("observed_at").set_index("observed_at")
    grid = values.reindex(index)[list(ELEMENTS)].astype(float)
    grid["local_date"] = records.hour_ending_local_dates(index, timezone).dt.date.to_numpy()
    return grid


def traffic_by_hour_end(traffic):
    """Vehicles per hour [vehicles/h], indexed by the end of the hour (UTC)."""
    if traffic is None or traffic.empty:
        return pd.Series(dtype=float, index=pd.DatetimeIndex([], tz="UTC"))
    frame, _ = clean_values(traffic, ("vehicles",))
    ends = pd.to_datetime(frame["hour_start"], utc=True) + HOUR
    series = pd.Series(frame["vehicles"].astype(float).to_numpy(), index=ends)
    return series[~series.index.duplicated()]


def _traffic_status(vehicles, thresholds):
    """Per-hour traffic status from vehicles per hour (NaN unknown)."""
    known = ~np.isnan(vehicles)
    return _status(known, np.nan_to_num(vehicles) >= thresholds["traffic_onset_vehicles_per_h"])


def _traffic_detail(vehicles, thresholds, min_hours):
    """Text and day status of the traffic of a set of hours."""
    onset = thresholds["traffic_onset_vehicles_per_h"]
    known = vehicles[~np.isnan(vehicles)]
    if not len(known):
        return UNKNOWN, "no traffic counts"
    status = _run_status(_traffic_status(vehicles, thresholds), min_hours)
    missing = int(np.isnan(vehicles).sum())
    text = (f"peak {_fmt(known.max())} vehicles/h; {int((known >= onset).sum())} h at "
            f">= {_fmt(onset)} vehicles/h")
    if missing:
        text += f" ({missing} h without counts)"
    return status, text


def evaluate_hourly(weather, traffic, thresholds, timezone, dates):
    """Evaluate local dates on hourly weather.

    Parameters
    ----------
    weather : pandas.DataFrame
        Hourly weather (see :func:`hourly_grid`), including the
        ``fresh_snowfall_window_days`` and ``snow_decline_window_hours`` before the
        first date (else those hours are unknown).
    traffic : pandas.DataFrame or None
        ``hour_start`` (tz-aware), ``vehicles`` [vehicles/h], optionally ``qc_flags``.
    thresholds : dict
        The site's thresholds (``sites.DEFAULT_THRESHOLDS`` keys).
    timezone : str
        IANA zone of the site.
    dates : sequence of datetime.date
        Local dates to evaluate.

    Returns
    -------
    list of dict
        One result per date (keys: see :func:`evaluate`).
    """
    weather, ignored = clean_values(weather, ELEMENTS)
    derive = not weather["snowfall_cm"].notna().any()
    grid = hourly_grid(weather, timezone, dates)
    window_h = int(thresholds["fresh_snowfall_window_days"] * HOURS_PER_DAY)
    fresh_status, fresh_cm = fresh_snowfall(grid, window_h, thresholds["fresh_snowfall_cm"],
                                            derive)
    depth = grid["snow_depth_cm"]
    decline_h = int(thresholds["snow_decline_window_hours"])
    before = lagged(depth, range(1, decline_h + 1))
    with np.errstate(all="ignore"):
        peak_before = np.where(np.isnan(before).all(axis=1), np.nan,
                               np.nanmax(np.where(np.isnan(before), -np.inf, before), axis=1))
    depth_v = depth.to_numpy(float)
    # The decline is known when the depth and the earlier peak are known; a known
    # earlier depth above the current one proves a decline despite missing hours.
    decline_ok = depth_v < np.nan_to_num(peak_before, nan=-np.inf)
    decline_status = np.full(len(depth_v), UNKNOWN, dtype=object)
    has_depth = ~np.isnan(depth_v)
    decline_status[has_depth & decline_ok] = PASS
    decline_status[has_depth & ~decline_ok & ~np.isnan(before).any(axis=1)] = FAIL
    depth_status = _status(has_depth, np.nan_to_num(depth_v) > thresholds["snow_depth_min_cm"])
    snow_status = _combine_arrays(depth_status, fresh_status, decline_status)
    temp = grid["air_temp_c"].to_numpy(float)
    low, high = thresholds["air_temp_min_c"], thresholds["air_temp_max_c"]
    temp_status = _status(~np.isnan(temp), (temp >= low) & (temp <= high))
    vehicles = traffic_by_hour_end(traffic).reindex(grid.index).to_numpy(float)
    traffic_status = _traffic_status(vehicles, thresholds)
    min_hours = int(thresholds["min_trigger_hours"])
    strong = thresholds["traffic_strong_vehicles_per_h"]
    results = []
    local = grid["local_date"].to_numpy()
    for day in dates:
        rows = np.flatnonzero(local == day)
        snow_d, temp_d, traf_d = snow_status[rows], temp_status[rows], traffic_status[rows]
        meets = (snow_d == PASS) & (temp_d == PASS) & (traf_d != FAIL)
        possible = (snow_d != FAIL) & (temp_d != FAIL) & (traf_d != FAIL)
        triggered = longest_run(meets) >= min_hours
        could = not triggered and longest_run(possible) >= min_hours
        caveats = []
        if derive:
            caveats.append(CAVEAT_DERIVED)
        if ignored:
            caveats.append(f"{ignored} QC-flagged weather values ignored (unknown)")
        if not np.any(~np.isnan(vehicles[rows])):
            caveats.append(CAVEAT_TRAFFIC)
        elif triggered and np.any(meets & (traf_d == UNKNOWN)):
            caveats.append(CAVEAT_TRAFFIC + " in some triggering hours")
        missing_w = int(np.isnan(temp[rows]).sum() + np.isnan(depth_v[rows]).sum())
        if missing_w:
            caveats.append(f"{int(np.isnan(temp[rows]).sum())} h without temperature, "
                           f"{int(np.isnan(depth_v[rows]).sum())} h without snow depth")
        snow_text = _snow_text_hourly(depth_v[rows], fresh_cm[rows], fresh_status[rows],
                                      decline_status[rows], snow_d, thresholds, derive)
        temp_text = _temp_text_hourly(temp[rows], temp_d, low, high, min_hours)
        traffic_day, traffic_text = _traffic_detail(vehicles[rows], thresholds, min_hours)
        trig_vehicles = vehicles[rows][meets]
        severity = _severity(triggered, could, trig_vehicles, strong)
        hours = [pd.Timestamp(t).isoformat() for t in grid.index[rows][meets]]
        results.append(_result(
            day, "hourly", (_run_status(snow_d, min_hours), snow_text),
            (_run_status(temp_d, min_hours), temp_text), (traffic_day, traffic_text),
            triggered, could, severity, int(meets.sum()), hours, caveats, min_hours,
            longest_run(meets)))
    return results


def _severity(triggered, could, vehicles, strong):
    """Severity of a day from its triggering hours' traffic [vehicles/h]."""
    if triggered:
        known = vehicles[~np.isnan(vehicles)]
        return "warning" if len(known) and known.max() > strong else "watch"
    return "watch" if could else "none"


def _snow_text_hourly(depth, fresh, fresh_status, decline_status, status, thresholds,
                      derive):
    minimum = thresholds["snow_depth_min_cm"]
    parts = []
    known = depth[~np.isnan(depth)]
    if len(known):
        sign = ">" if known.max() > minimum else "<="
        parts.append(f"max depth {_fmt(known.max())} cm {sign} {_fmt(minimum)} cm")
    else:
        parts.append("no snow depth")
    days = thresholds["fresh_snowfall_window_days"]
    kind = "depth increases" if derive else "snowfall"
    parts.append(f"fresh snow ({kind}) in the {_fmt(days)} days before: up to "
                 f"{_fmt(np.nanmax(fresh) if len(fresh) else 0)} cm vs "
                 f">= {_fmt(thresholds['fresh_snowfall_cm'])} cm"
                 + (" (some hours unknown)" if np.any(fresh_status == UNKNOWN) else ""))
    parts.append(f"depth declining in {int((decline_status == PASS).sum())} h")
    parts.append(f"{int((status == PASS).sum())} h met the snow condition")
    return "; ".join(parts)


def _temp_text_hourly(temp, status, low, high, min_hours):
    known = temp[~np.isnan(temp)]
    if not len(known):
        return "no air temperature"
    return (f"air temp {_fmt(known.min())} to {_fmt(known.max())} °C; "
            f"{int((status == PASS).sum())} h in [{_fmt(low)}, {_fmt(high)}] °C "
            f"(longest run {longest_run(status == PASS)} h, needed {min_hours} h)")


def _result(day, mode, snow, temperature, traffic, triggered, could, severity, hours,
            hour_list, caveats, min_hours, run_h):
    """Assemble one date's result with its plain-language explanation."""
    result = {
        "date": day, "mode": mode,
        "snow": snow[0], "snow_detail": snow[1],
        "temperature": temperature[0], "temperature_detail": temperature[1],
        "traffic": traffic[0], "traffic_detail": traffic[1],
        "triggered": bool(triggered), "severity": severity,
        "hours": hours, "qualifying_hours": hour_list, "caveats": caveats,
    }
    result["explanation"] = explain(result, could, min_hours, run_h)
    return result


def explain(result, could, min_hours, run_h=None):
    """A plain-language explanation of one date's result, for the report."""
    day = result["date"].isoformat()
    names = (("snow", "snow"), ("temperature", "temperature"), ("traffic", "traffic"))
    details = "; ".join(f"{label} {result[key]} ({result[key + '_detail']})"
                        for key, label in names)
    if result["triggered"]:
        when = (f" for {result['hours']} h (longest spell {run_h} h)"
                if result["mode"] == "hourly" else " (daily data)")
        head = (f"{day}: corrugation conditions met{when}; severity "
                f"{result['severity']}.")
    elif could:
        open_ = [label for key, label in names[:2] if result[key] == UNKNOWN]
        why = (f"missing data inside a spell where they could have held together for "
               f"{min_hours} h" if result["mode"] == "hourly" else
               "the daily data cannot decide")
        head = (f"{day}: not triggered, but not ruled out ({', '.join(open_)} unknown: "
                f"{why}); severity watch.")
    elif result["mode"] == "hourly" and all(result[k] == PASS for k, _ in names[:2]):
        head = (f"{day}: not triggered: snow and temperature each held, but not together "
                f"for {min_hours} h.")
    else:
        failed = [label for key, label in names if result[key] == FAIL]
        head = f"{day}: not triggered ({', '.join(failed) or 'conditions not met'} failed)."
    tail = f" Caveats: {'; '.join(result['caveats'])}." if result["caveats"] else ""
    return f"{head} {details}.{tail}"


def evaluate_daily(daily, traffic, thresholds, timezone, dates):
    """Evaluate local dates on daily weather (where no hourly weather exists).

    Parameters
    ----------
    daily : pandas.DataFrame
        ``local_date``, ``air_temp_mean_c``, ``air_temp_min_c``, ``air_temp_max_c``
        [°C], ``snow_depth_cm`` (deepest of the day) [cm], ``snowfall_cm`` [cm/day],
        optionally ``qc_flags``; including the days before the first date that the
        windows need.
    traffic : pandas.DataFrame or None
        As in :func:`evaluate_hourly`.
    thresholds : dict
        The site's thresholds.
    timezone : str
        IANA zone of the site (to put traffic hours on local dates).
    dates : sequence of datetime.date
        Local dates to evaluate.

    Returns
    -------
    list of dict
        One result per date (keys: see :func:`evaluate`).
    """
    daily, ignored = clean_values(daily, DAILY_ELEMENTS)
    daily = daily.assign(local_date=pd.to_datetime(daily["local_date"]).dt.date)
    derive = not daily["snowfall_cm"].notna().any()
    first = min([min(dates)] + list(daily["local_date"]))
    index = [d.date() for d in pd.date_range(first, max(dates), freq="D")]
    grid = daily.drop_duplicates("local_date").set_index("local_date").reindex(index)
    grid = grid[list(DAILY_ELEMENTS)].astype(float)
    window = int(thresholds["fresh_snowfall_window_days"])
    fresh_status, fresh_cm = fresh_snowfall(grid, window, thresholds["fresh_snowfall_cm"],
                                            derive)
    decline_days = max(1, math.ceil(thresholds["snow_decline_window_hours"] / HOURS_PER_DAY))
    before = lagged(grid["snow_depth_cm"], range(1, decline_days + 1))
    vehicles_all = traffic_by_hour_end(traffic)
    traffic_dates = np.asarray(
        records.hour_ending_local_dates(vehicles_all.index, timezone).dt.date)
    min_hours = int(thresholds["min_trigger_hours"])
    low, high = thresholds["air_temp_min_c"], thresholds["air_temp_max_c"]
    minimum = thresholds["snow_depth_min_cm"]
    results = []
    for day in dates:
        i = index.index(day)
        row = grid.iloc[i]
        depth = row["snow_depth_cm"]
        depth_s = UNKNOWN if math.isnan(depth) else (PASS if depth > minimum else FAIL)
        prior = before[i][~np.isnan(before[i])]
        if math.isnan(depth) or not len(prior):
            decline_s = UNKNOWN
        elif depth < prior.max():
            decline_s = PASS
        else:
            decline_s = FAIL if len(prior) == decline_days else UNKNOWN
        snow_s = combine(depth_s, fresh_status[i], decline_s)
        kind = "depth increases" if derive else "snowfall"
        snow_text = "; ".join([
            "no snow depth" if math.isnan(depth) else
            f"depth {_fmt(depth)} cm {'>' if depth > minimum else '<='} {_fmt(minimum)} cm",
            f"fresh snow ({kind}) in {window} days: {_fmt(fresh_cm[i])} cm vs >= "
            f"{_fmt(thresholds['fresh_snowfall_cm'])} cm"
            + (" (some days unknown)" if fresh_status[i] == UNKNOWN else ""),
            f"decline {decline_s}" + (f" ({_fmt(depth)} cm vs {_fmt(prior.max())} cm, the "
                                      f"deepest of the {decline_days} day(s) before)" if len(prior) and not math.isnan(depth)
                                      else "")])
        temp_s, temp_text = _temp_daily(row, low, high)
        vehicles = vehicles_all.to_numpy(float)[traffic_dates == day]
        traffic_s, traffic_text = _traffic_detail(vehicles, thresholds, min_hours)
        triggered = snow_s == PASS and temp_s == PASS and traffic_s != FAIL
        could = not triggered and FAIL not in (snow_s, temp_s, traffic_s)
        caveats = [CAVEAT_DERIVED] if derive else []
        if ignored:
            caveats.append(f"{ignored} QC-flagged weather values ignored (unknown)")
        if traffic_s == UNKNOWN:
            caveats.append(CAVEAT_TRAFFIC)
        caveats.append("daily data: the time the conditions held is not known")
        severity = _severity(triggered, could, vehicles,
                             thresholds["traffic_strong_vehicles_per_h"])
        results.append(_result(day, "daily", (snow_s, snow_text), (temp_s, temp_text),
                               (traffic_s, traffic_text), triggered, could, severity,
                               None, [], caveats, min_hours, None))
    return results


def _temp_daily(row, low, high):
    """Daily temperature status: mean in band, range missing the band, or unknown."""
    mean, tmin, tmax = row["air_temp_mean_c"], row["air_temp_min_c"], row["air_temp_max_c"]
    band = f"[{_fmt(low)}, {_fmt(high)}] °C"
    parts = []
    if not math.isnan(mean):
        parts.append(f"mean {_fmt(mean)} °C")
    if not (math.isnan(tmin) or math.isnan(tmax)):
        parts.append(f"range {_fmt(tmin)} to {_fmt(tmax)} °C")
    text = ", ".join(parts) or "no air temperature"
    if not math.isnan(mean) and low <= mean <= high:
        return PASS, f"{text}: mean in {band}"
    if (not math.isnan(tmax) and tmax < low) or (not math.isnan(tmin) and tmin > high):
        return FAIL, f"{text}: the whole day outside {band}"
    if math.isnan(mean) and (math.isnan(tmin) or math.isnan(tmax)):
        return UNKNOWN, text
    return UNKNOWN, f"{text}: mean outside {band} but the band was reached for an unknown time"


def _no_data(day):
    result = {"date": day, "mode": "none", "snow": UNKNOWN, "snow_detail": "no weather data",
              "temperature": UNKNOWN, "temperature_detail": "no weather data",
              "traffic": UNKNOWN, "traffic_detail": "not evaluated", "triggered": False,
              "severity": "none", "hours": None, "qualifying_hours": [],
              "caveats": ["no weather data for this date"]}
    result["explanation"] = (f"{day.isoformat()}: not evaluated: no weather data for "
                             "this date (all conditions unknown).")
    return result


def evaluate(hourly, daily, traffic, thresholds, timezone, start, end):
    """Evaluate every local date from ``start`` to ``end`` (inclusive).

    A date with hourly weather is evaluated hourly; else, with daily weather, daily;
    else it gets ``mode`` "none" and every condition unknown.

    Parameters
    ----------
    hourly, daily, traffic : pandas.DataFrame or None
        As in :func:`evaluate_hourly` and :func:`evaluate_daily`; each may include
        the days before ``start`` that the windows need.
    thresholds : dict
        The site's thresholds.
    timezone : str
        IANA zone of the site.
    start, end : datetime.date
        First and last local date.

    Returns
    -------
    list of dict
        Per date, in order: ``date`` (datetime.date), ``mode`` ("hourly", "daily",
        "none"), ``snow``, ``temperature``, ``traffic`` ("pass", "fail", "unknown")
        with ``snow_detail``, ``temperature_detail``, ``traffic_detail`` (the
        numbers that decided them), ``triggered`` (bool), ``severity`` ("none",
        "watch", "warning"), ``hours`` (hours meeting all conditions; None in daily
        mode), ``qualifying_hours`` (those hours' ends, ISO 8601 UTC),
        ``caveats`` (list of str) and ``explanation`` (plain language).
    """
    dates = [d.date() for d in pd.date_range(start, end, freq="D")]
    hourly_dates = set()
    if hourly is not None and len(hourly):
        have = hourly[hourly[list(ELEMENTS)].notna().any(axis=1)]
        hourly_dates = set(records.hour_ending_local_dates(
            pd.to_datetime(have["observed_at"], utc=True), timezone).dt.date)
    daily_dates = set()
    if daily is not None and len(daily):
        daily_dates = set(pd.to_datetime(daily["local_date"]).dt.date)
    by_date = {}
    in_hourly = [d for d in dates if d in hourly_dates]
    if in_hourly:
        for r in evaluate_hourly(hourly, traffic, thresholds, timezone, in_hourly):
            by_date[r["date"]] = r
    in_daily = [d for d in dates if d not in hourly_dates and d in daily_dates]
    if in_daily:
        for r in evaluate_daily(daily, traffic, thresholds, timezone, in_daily):
            by_date[r["date"]] = r
    return [by_date.get(d) or _no_data(d) for d in dates]


#: Columns of ``conditions_results``, in order.
RESULT_COLUMNS = ("site_id", "local_date", "mode", "snow", "snow_detail", "temperature",
                  "temperature_detail", "traffic", "traffic_detail", "triggered",
                  "severity", "hours", "qualifying_hours", "caveats", "explanation",
                  "thresholds")


def lookback_days(thresholds):
    """Days before the first date that the fresh-snowfall and decline windows need."""
    return (int(math.ceil(thresholds["fresh_snowfall_window_days"]))
            + int(math.ceil(thresholds["snow_decline_window_hours"] / HOURS_PER_DAY)) + 1)


def read_inputs(con, site_id, start, end, lookback_days):
    """The site's hourly weather, daily weather (as ingested) and hourly traffic.

    Returns
    -------
    hourly, daily, traffic : pandas.DataFrame
        From the views ``weather_hourly``, ``weather_daily`` (origin ``daily``) and
        ``traffic_hourly``, from ``lookback_days`` before ``start`` to ``end``.
    """
    first = start - datetime.timedelta(days=lookback_days)
    after = end + datetime.timedelta(days=1)
    hourly = con.execute(
        "SELECT observed_at, local_date, air_temp_c, snow_depth_cm, snowfall_cm, qc_flags "
        "FROM weather_hourly WHERE site_id = ? AND local_date BETWEEN ? AND ? "
        "ORDER BY observed_at", [site_id, first, end]).df()
    daily = con.execute(
        "SELECT local_date, air_temp_mean_c, air_temp_min_c, air_temp_max_c, "
        "snow_depth_cm, snowfall_cm, qc_flags FROM weather_daily "
        "WHERE site_id = ? AND origin = 'daily' AND local_date BETWEEN ? AND ? "
        "ORDER BY local_date, length(qc_flags), source", [site_id, first, end]).df()
    # Generous bounds in UTC (a day either side); the engine aligns the hours.
    traffic = con.execute(
        "SELECT hour_start, vehicles, qc_flags FROM traffic_hourly WHERE site_id = ? "
        "AND hour_start >= ? AND hour_start < ? ORDER BY hour_start",
        [site_id, pd.Timestamp(first - datetime.timedelta(days=1), tz="UTC"),
         pd.Timestamp(after + datetime.timedelta(days=1), tz="UTC")]).df()
    for frame, column in ((hourly, "observed_at"), (traffic, "hour_start")):
        if len(frame):
            frame[column] = pd.to_datetime(frame[column], utc=True)
    return hourly, daily, traffic


def evaluate_site(db_path, site, start, end):
    """Evaluate a site's local dates from the history and store the results.

    The dates' rows in ``conditions_results`` (view ``daily_conditions``) are
    replaced in one transaction, so re-evaluating never duplicates.

    Parameters
    ----------
    db_path : pathlib.Path
        The history database.
    site : sites.Site
        The site (its ``thresholds`` and ``timezone`` are used).
    start, end : datetime.date
        First and last local date (inclusive).

    Returns
    -------
    list of dict
        As :func:`evaluate`.

    Raises
    ------
    ValueError
        ``start`` after ``end``, or no weather of the site in the period.
    store.StoreError
        No history database.
    """
    records.check_period(start, end)
    thresholds = site.thresholds
    with store.reader(db_path) as con:
        hourly, daily, traffic = read_inputs(con, site.id, start, end,
                                             lookback_days(thresholds))
    in_period = (hourly["local_date"].between(pd.Timestamp(start), pd.Timestamp(end)).any()
                 if len(hourly) else False) or (
        pd.to_datetime(daily["local_date"]).between(pd.Timestamp(start),
                                                    pd.Timestamp(end)).any()
        if len(daily) else False)
    if not in_period:
        raise ValueError(f"no weather of site {site.id} from {start.isoformat()} to "
                         f"{end.isoformat()} in {db_path}: ingest some first "
                         f"(corrugation ingest weather FILE --site {site.id})")
    results = evaluate(hourly, daily, traffic, thresholds, site.timezone, start, end)
    write_results(db_path, site.id, start, end, results, thresholds)
    return results


def _result_frame(site_id, results):
    """Results as rows of a results table (lists joined for :func:`_select`)."""
    return pd.DataFrame({
        "site_id": site_id,
        "local_date": [r["date"] for r in results],
        **{c: [r[c] for r in results] for c in (
            "mode", "snow", "snow_detail", "temperature", "temperature_detail", "traffic",
            "traffic_detail", "triggered", "severity", "explanation")},
        "hours": pd.array([r["hours"] for r in results], dtype="Int64"),
        "qualifying_hours": [store.FLAG_SEPARATOR.join(r["qualifying_hours"]) or None
                             for r in results],
        "caveats": [store.FLAG_SEPARATOR.join(r["caveats"]) or None for r in results],
    })


def _select(columns):
    """SELECT list turning the joined list columns back into SQL lists."""
    split = "CASE WHEN {0} IS NULL THEN []::VARCHAR[] ELSE string_split({0}, chr({1})) END"
    sep = ord(store.FLAG_SEPARATOR)
    return ", ".join(
        f"{split.format(c, sep)}" + ("::TIMESTAMPTZ[]" if c == "qualifying_hours" else "")
        if c in ("qualifying_hours", "caveats") else c for c in columns)


def write_results(db_path, site_id, start, end, results, thresholds):
    """Replace the site's stored results from ``start`` to ``end`` with ``results``."""
    frame = _result_frame(site_id, results).assign(
        thresholds=json.dumps(thresholds, sort_keys=True))
    with store.writer(db_path) as con, store.transaction(con):
        con.register("incoming_conditions", frame)
        try:
            con.execute("DELETE FROM conditions_results WHERE site_id = ? "
                        "AND local_date BETWEEN ? AND ?", [site_id, start, end])
            con.execute(f"INSERT INTO conditions_results ({', '.join(RESULT_COLUMNS)}) "
                        f"SELECT {_select(RESULT_COLUMNS)} FROM incoming_conditions")
        finally:
            con.unregister("incoming_conditions")


def latest_issue(con, site_id, day, issued_before=None):
    """Issue time of the newest forecast of the site covering a local date.

    Parameters
    ----------
    con : duckdb.DuckDBPyConnection
        A reader of the history.
    site_id : str
        The site.
    day : datetime.date
        The local date forecast.
    issued_before : pandas.Timestamp, optional
        Only issues at or before this instant count (tz-aware).

    Returns
    -------
    pandas.Timestamp or None
        UTC; None when no forecast covers the date.
    """
    sql = ("SELECT max(issued_at) FROM weather_forecast_hourly WHERE site_id = ? "
           "AND local_date = ?")
    params = [site_id, day]
    if issued_before is not None:
        sql += " AND issued_at <= ?"
        params.append(pd.Timestamp(issued_before).tz_convert("UTC"))
    issued = con.execute(sql, params).fetchone()[0]
    return None if issued is None else pd.Timestamp(issued).tz_convert("UTC")


def outlook(db_path, site, day, issued_before=None):
    """The conditions outlook of a local date from the latest weather forecast.

    The same hourly engine as the observations (:func:`evaluate_hourly`) runs on
    one forecast issue: the newest issue with hours on ``day`` (at or before
    ``issued_before`` if given). The forecast alone rarely reaches back far enough
    for the fresh-snowfall window (``fresh_snowfall_window_days``) and the
    declining-accumulation window (``snow_decline_window_hours``), so the hours
    before the issue's first forecast hour come from the observations
    (``weather_hourly``), as far as they were known at the issue time: observed
    hours after ``issued_at`` are not used, so an outlook computed afterwards is
    the one that could have been issued then. From the first forecast hour on,
    only the forecast counts. There is no traffic forecast: traffic is unknown in
    an outlook, which can therefore trigger on weather alone ("traffic unknown").
    The result replaces the stored outlook of the same site, date and issue
    (``conditions_outlook_results``, view ``conditions_outlook``).

    Parameters
    ----------
    db_path : pathlib.Path
        The history database.
    site : sites.Site
        The site (its ``thresholds`` and ``timezone`` are used).
    day : datetime.date
        The local date to forecast.
    issued_before : pandas.Timestamp, optional
        Use the newest issue at or before this instant (tz-aware).

    Returns
    -------
    dict
        As one result of :func:`evaluate`, plus ``source`` ("forecast"),
        ``issued_at`` (pandas.Timestamp, UTC), ``forecast_hours`` and
        ``observed_hours`` (hours of each kind in the evaluated input of the date
        and its lookback) and the caveat saying what was forecast.

    Raises
    ------
    ValueError
        No forecast of the site covers the date.
    store.StoreError
        No history database.
    """
    thresholds = site.thresholds
    with store.reader(db_path) as con:
        issued = latest_issue(con, site.id, day, issued_before)
        if issued is None:
            before = ("" if issued_before is None else
                      f" issued at or before {pd.Timestamp(issued_before).isoformat()}")
            raise ValueError(f"no forecast of site {site.id} for {day.isoformat()}{before}"
                             f" in {db_path}: ingest one first (corrugation ingest weather "
                             f"FILE --site {site.id}, a canonical CSV with issued_at and "
                             f"kind = forecast)")
        forecast = con.execute(
            "SELECT observed_at, air_temp_c, snow_depth_cm, snowfall_cm, qc_flags "
            "FROM weather_forecast_hourly WHERE site_id = ? AND issued_at = ? "
            "ORDER BY observed_at", [site.id, issued]).df()
        forecast["observed_at"] = pd.to_datetime(forecast["observed_at"], utc=True)
        first_hour = forecast["observed_at"].min()
        lookback = pd.Timedelta(days=lookback_days(thresholds))
        observed = con.execute(
            "SELECT observed_at, air_temp_c, snow_depth_cm, snowfall_cm, qc_flags "
            "FROM weather_hourly WHERE site_id = ? AND observed_at >= ? "
            "AND observed_at < ? AND observed_at <= ? ORDER BY observed_at",
            [site.id, first_hour - lookback, first_hour, issued]).df()
    observed["observed_at"] = pd.to_datetime(observed["observed_at"], utc=True)
    weather = pd.concat([observed, forecast], ignore_index=True) if len(observed) else forecast
    [result] = evaluate_hourly(weather, None, thresholds, site.timezone, [day])
    end = (pd.Timestamp(day) + pd.Timedelta(days=1)).tz_localize(site.timezone)
    used = weather["observed_at"] <= end.tz_convert("UTC")
    result["caveats"].insert(0, f"forecast issued {issued.isoformat()}; "
                             f"{int(len(observed))} observed hours before its first hour "
                             f"({first_hour.isoformat()})")
    result["explanation"] = "Outlook (forecast): " + result["explanation"]
    result.update(source="forecast", issued_at=issued,
                  forecast_hours=int((used & (weather["observed_at"] >= first_hour)).sum()),
                  observed_hours=int(len(observed)))
    write_outlook(db_path, site.id, result, thresholds)
    return result


#: Columns of ``conditions_outlook_results``, in order.
OUTLOOK_COLUMNS = (("site_id", "local_date", "issued_at") + RESULT_COLUMNS[2:]
                   + ("forecast_hours", "observed_hours"))


def write_outlook(db_path, site_id, result, thresholds):
    """Replace the stored outlook of the site, date and issue with ``result``."""
    frame = _result_frame(site_id, [result]).assign(
        issued_at=result["issued_at"], thresholds=json.dumps(thresholds, sort_keys=True),
        forecast_hours=result["forecast_hours"], observed_hours=result["observed_hours"])
    with store.writer(db_path) as con, store.transaction(con):
        con.register("incoming_outlook", frame)
        try:
            con.execute("DELETE FROM conditions_outlook_results WHERE site_id = ? AND "
                        "local_date = ? AND issued_at = ?",
                        [site_id, result["date"], result["issued_at"]])
            con.execute(f"INSERT INTO conditions_outlook_results "
                        f"({', '.join(OUTLOOK_COLUMNS)}) "
                        f"SELECT {_select(OUTLOOK_COLUMNS)} FROM incoming_outlook")
        finally:
            con.unregister("incoming_outlook")
