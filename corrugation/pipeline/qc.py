"""Quality control of canonical rows, in the style of the road-weather QC suites.

Checks after MADIS and Clarus (the US road-weather QC systems) and METRo: sensor
range, step (a jump between successive hours), persistence (a stuck sensor),
duplicates with conflicting values, out-of-order and future timestamps, and unit
sanity (temperatures that only make sense in kelvin or °F). A check never drops a
value: it returns the rows to flag (``{flag: mask}``) and :func:`apply_flags` appends
the flags to the rows' ``qc_flags``, in one pass. A flag naming an element
(``"range:air_temp_c"``) marks that value; a flag without one (``"duplicate_conflict"``)
marks the whole row. Later steps ignore flagged values by default and say so.

Only exact duplicates and conflicting duplicates of a natural key are taken out of
the rows, and each one becomes a rejection with its line and a reason.

Every limit is a keyword argument; the defaults are listed in :data:`RANGES`,
:data:`STEPS` and :data:`PERSISTENCE_HOURS` with their reasons.
"""

import numpy as np
import pandas as pd

#: Plausible ranges (inclusive) per kind and element, in canonical units. Air temperature: the Clarus
#: sensor-range test's -60..+60 degC envelope, narrowed at the top to 50 degC (no road
#: site measures more); snow depth: 0..1,000 cm (the Japanese record is 1,182 cm on
#: Mt Ibuki, none of our sites comes close); hourly snowfall 0..50 cm; daily 0..300 cm;
#: traffic 0..10,000 vehicles/h (above any single road's capacity).
RANGES = {
    "weather_hourly": {"air_temp_c": (-60.0, 50.0), "snow_depth_cm": (0.0, 1000.0),
                       "snowfall_cm": (0.0, 50.0)},
    "weather_daily": {"air_temp_mean_c": (-60.0, 50.0), "air_temp_min_c": (-60.0, 50.0),
                      "air_temp_max_c": (-60.0, 50.0), "snow_depth_cm": (0.0, 1000.0),
                      "snowfall_cm": (0.0, 300.0)},
    "traffic_hourly": {"vehicles": (0.0, 10000.0)},
}

#: Largest plausible change between two successive hours. Air temperature 10 degC/h
#: (MADIS's temporal-consistency limit is about 19 degC/h over land; a road site
#: sheltered by snow seldom moves half that); snow depth 30 cm/h (an extreme
#: snowfall rate; melting or drifting is slower).
STEPS = {"air_temp_c": 10.0, "snow_depth_cm": 30.0}

#: Hours of an unchanged value after which a sensor is taken as stuck. Only for
#: elements that normally vary: air temperature (12 h) and non-zero traffic counts
#: (6 h). Snow depth legitimately stays constant for days.
PERSISTENCE_HOURS = {"air_temp_c": 12, "vehicles": 6}

#: A temperature column whose median exceeds this is in kelvin [degC]: no air
#: temperature on Earth is 150 degC, and 150 K is -123 degC.
KELVIN_MEDIAN_C = 150.0
#: A temperature column whose median exceeds this is likely in degF [degC]: no
#: site's median air temperature reaches 40 degC.
FAHRENHEIT_MEDIAN_C = 40.0
#: With snow on the ground (median depth > 0) a median above this is degF [degC]:
#: snow does not lie through a median of +10 degC, while 20-35 degF is a usual
#: snowy-day range.
FAHRENHEIT_WITH_SNOW_MEDIAN_C = 10.0


def flagged(flags, element):
    """Whether a row's QC flags mark the value of ``element``.

    A flag naming that element (``"range:air_temp_c"``) or naming none
    (``"duplicate_conflict"``, the whole row) marks it. The history's SQL macro
    ``qc_flagged(flags, element)`` (``store``'s first migration) is the same rule;
    ``tests/pipeline/test_qc.py`` holds the two equal.

    Parameters
    ----------
    flags : sequence of str or None
        The row's ``qc_flags``; None or NaN (a row read without flags) marks nothing.
    element : str
        The column of the value.
    """
    if flags is None or (isinstance(flags, float) and np.isnan(flags)):
        return False
    return any(":" not in f or f.endswith(":" + element) for f in flags)


def apply_flags(frame, *found):
    """Append the flags of one or more checks to ``frame["qc_flags"]``.

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical rows; changed in place and returned.
    *found : dict of str to numpy.ndarray
        Each a check's result: flag -> boolean mask over the rows, by position.
    """
    flags = None
    for result in found:
        for flag, mask in result.items():
            rows = np.flatnonzero(mask)
            if rows.size == 0:
                continue
            if flags is None:
                flags = frame["qc_flags"].tolist()
            for i in rows:
                flags[i] = flags[i] + [flag]
    if flags is not None:
        frame["qc_flags"] = flags
    return frame


def _series_order(frame, time_column, group):
    """Rows sorted by series then time: their positions, the sorted series codes and
    instants [ns], and whether each sorted row is the hour after the one before it
    in the same series."""
    codes = pd.factorize(frame[group])[0]
    times = pd.DatetimeIndex(frame[time_column]).as_unit("ns").asi8
    order = np.lexsort((times, codes))
    codes, times = codes[order], times[order]
    next_hour = np.zeros(len(order), dtype=bool)
    next_hour[1:] = (np.diff(times) == HOUR_NS) & (codes[1:] == codes[:-1])
    return order, codes, times, next_hour


def _unsorted(order, mask):
    """A mask over the rows in frame order from a mask over them in sorted order."""
    hit = np.zeros(len(order), dtype=bool)
    hit[order[mask]] = True
    return hit


HOUR_NS = 3_600_000_000_000


def deduplicate(frame, key, values):
    """Collapse repeated natural keys: exact repeats and conflicting ones.

    The first row of a key (in file order) is kept. A later row with the same
    values is rejected as a duplicate; a later row with other values is rejected
    as a conflict and the kept row is flagged ``duplicate_conflict``.

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical rows with ``line`` and ``qc_flags``.
    key : list of str
        Columns of the natural key.
    values : list of str
        Columns compared between repeats.

    Returns
    -------
    kept : pandas.DataFrame
        One row per key, in the input order.
    rejections : list of tuple
        ``(line, reason)`` for each row taken out.
    """
    if frame.empty:
        return frame, []
    frame = frame.reset_index(drop=True)
    # One hashing pass: the first row of each key, then every row's first row.
    group = frame.groupby(key, sort=False, dropna=False).ngroup().to_numpy()
    _, first_positions = np.unique(group, return_index=True)
    first = first_positions[group]
    repeated = first != np.arange(len(frame))
    if not repeated.any():
        return frame, []
    compare = frame[values].to_numpy(dtype=float)
    equal = (compare == compare[first]) | (np.isnan(compare) & np.isnan(compare[first]))
    same = equal.all(axis=1)
    lines = frame["line"].to_numpy()
    rejections = [(lines[i], f"duplicate of line {lines[first[i]]}")
                  for i in np.flatnonzero(repeated & same)]
    conflicts = np.flatnonzero(repeated & ~same)
    for i in conflicts:
        j = first[i]
        detail = ", ".join(f"{c} {compare[i, k]:g} vs {compare[j, k]:g}"
                           for k, c in enumerate(values) if not equal[i, k])
        rejections.append((lines[i], f"conflicts with line {lines[j]} ({detail}); "
                                     f"line {lines[j]} kept and flagged"))
    rejections.sort(key=lambda r: r[0])
    kept = frame[~repeated].copy()
    apply_flags(kept, {"duplicate_conflict": kept.index.isin(first[conflicts])})
    return kept.reset_index(drop=True), rejections


def check_range(frame, ranges):
    """Flag values outside their plausible range (``range:<element>``).

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical rows; only columns named in ``ranges`` are checked.
    ranges : dict
        Element to ``(low, high)`` in the element's unit, e.g. ``RANGES[kind]``.

    Returns
    -------
    dict of str to numpy.ndarray
        Flag -> rows to flag.
    """
    found = {}
    for column, (low, high) in ranges.items():
        if column in frame:
            v = frame[column].to_numpy(dtype=float)
            found[f"range:{column}"] = (v < low) | (v > high)
    return found


def check_step(frame, time_column, steps=None, group="station"):
    """Flag jumps between successive hours (``step:<element>`` on the later hour).

    A spike (a jump away and straight back) flags only the spiked hour: the hour
    after it, back within the limit of the hour before, is not flagged.

    Parameters
    ----------
    frame : pandas.DataFrame
        Hourly canonical rows.
    time_column : str
        The instant column.
    steps : dict, optional
        Element to largest change per hour; default :data:`STEPS`.
    group : str, optional
        Column whose values are separate series.
    """
    steps = STEPS if steps is None else steps
    found = {}
    order, codes, times, consecutive = _series_order(frame, time_column, group)
    two_hours = np.zeros(len(order), dtype=bool)
    two_hours[2:] = (times[2:] - times[:-2] == 2 * HOUR_NS) & (codes[2:] == codes[:-2])
    for column, limit in steps.items():
        if column in frame:
            v = frame[column].to_numpy(dtype=float)[order]
            jump = np.zeros(len(order), dtype=bool)
            jump[1:] = np.abs(np.diff(v)) > limit
            jumped = consecutive & jump
            back = np.zeros(len(order), dtype=bool)
            back[2:] = np.abs(v[2:] - v[:-2]) <= limit
            returned = np.roll(jumped, 1) & two_hours & back
            returned[:1] = False  # [:1]: an empty frame (every row refused) has no [0]
            found[f"step:{column}"] = _unsorted(order, jumped & ~returned)
    return found


def check_persistence(frame, time_column, hours=None, group="station"):
    """Flag runs of an unchanged value over too many hours (``persistence:<element>``).

    Zero traffic is not "stuck" (roads are empty at night), so a run of zeros is
    not flagged for ``vehicles``.

    Parameters
    ----------
    frame : pandas.DataFrame
        Hourly canonical rows.
    time_column : str
        The instant column.
    hours : dict, optional
        Element to the run length [h] that counts as stuck; default
        :data:`PERSISTENCE_HOURS`.
    group : str, optional
        Column whose values are separate series.
    """
    hours = PERSISTENCE_HOURS if hours is None else hours
    found = {}
    order, _, _, next_hour = _series_order(frame, time_column, group)
    for column, limit in hours.items():
        if column not in frame:
            continue
        v = frame[column].to_numpy(dtype=float)[order]
        unchanged = next_hour.copy()
        unchanged[1:] &= v[1:] == v[:-1]
        run_id = np.cumsum(~unchanged)
        run_length = np.bincount(run_id)[run_id]
        stuck = (run_length >= limit) & ~np.isnan(v)
        if column == "vehicles":
            stuck &= v != 0
        found[f"persistence:{column}"] = _unsorted(order, stuck)
    return found


def check_order(frame, time_column, group="station"):
    """Flag rows whose instant is not after the previous row's of the same series
    in file order (``out_of_order``)."""
    by_line = frame.sort_values("line", kind="stable")
    earlier = by_line.groupby(group, sort=False)[time_column].cummax().shift()
    same = by_line[group] == by_line[group].shift()
    bad = (same & (by_line[time_column] < earlier)).to_numpy()
    hit = np.zeros(len(frame), dtype=bool)
    hit[frame.index.get_indexer(by_line.index[bad])] = True
    return {"out_of_order": hit}


def check_future(frame, time_column, now):
    """Flag instants after ``now`` (``future``): a clock set wrong, or a forecast
    loaded as an observation.

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical rows.
    time_column : str
        An instant (UTC) or local-date column.
    now : pandas.Timestamp
        The present, UTC.
    """
    times = frame[time_column]
    limit = now if times.dt.tz is not None else now.tz_convert(None).normalize()
    return {"future": (times > limit).to_numpy()}


def check_temperature_units(frame, columns=("air_temp_c", "air_temp_mean_c",
                                            "air_temp_min_c", "air_temp_max_c")):
    """Flag temperature columns that only make sense in kelvin or °F.

    Returns
    -------
    found : dict of str to numpy.ndarray
        Flag -> rows to flag.
    notes : list of str
        A note per suspicious column, for the user.
    """
    notes = []
    found = {}
    for column in columns:
        if column not in frame or frame[column].isna().all():
            continue
        median = float(frame[column].median())
        snow = "snow_depth_cm" in frame and frame["snow_depth_cm"].median() > 0
        if median > KELVIN_MEDIAN_C:
            unit = "kelvin"
        elif median > FAHRENHEIT_MEDIAN_C or (snow and median > FAHRENHEIT_WITH_SNOW_MEDIAN_C):
            unit = "fahrenheit"
        else:
            continue
        found[f"unit_{unit}:{column}"] = frame[column].notna().to_numpy()
        notes.append(f"{column} has a median of {median:.1f}: the values look like "
                     f"{unit}, not degC; flagged, not converted")
    return found, notes
