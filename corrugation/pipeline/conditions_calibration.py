"""Calibration and validation of the conditions engine against labelled days.

The rule (:mod:`corrugation.pipeline.conditions`) carries the field study's numbers;
a site's road, traffic and sensors may need others. This module scores the rule
against days whose outcome is known, and fits an interpretable model that proposes
recalibrated thresholds. It is pure, frames in and numbers out, except
:func:`calibrate_site` (reads the history) and :func:`write_evidence` (writes
files); ``corrugation calibrate-conditions`` changes a site's config only when asked
(``sites.write_thresholds``).

Definitions (this project's choices):

* **Labels.** A labelled day is a local date with ``ripples`` True or False. From
  the cameras (view ``ripple_days``, :func:`timeline.observed_days`): True when a
  camera of the site saw a sustained onset that day (``onset_at`` not NULL, or a
  ``doubtful`` day whose frames an operator labelled ``ripples``; the earliest
  camera's onset is kept), False when cameras had usable frames (``frames_ok >
  0``) and none saw one; a day without usable frames, or whose only candidate
  onsets are doubtful and unconfirmed, is not labelled. From a CSV (:func:`read_labels_csv`):
  columns ``date`` and ``ripples``, optionally ``site``. Labelled days without
  weather (the rule's ``mode`` "none") are left out and counted.
* **Confusion matrix** of the rule's ``triggered`` against the labels, per day:
  ``tp`` (triggered, ripples), ``fp`` (triggered, none), ``fn``, ``tn``;
  precision ``tp / (tp + fp)`` and recall ``tp / (tp + fn)`` (None when the
  denominator is 0).
* **Lead time**, for each true positive: its *warning run* is the run of
  consecutive triggered dates ending on it. ``lead_time_days`` is the number of
  days from the run's first date to the labelled date (0: triggered only that
  day). Where the ripple onset is known (camera labels) and the run's first date
  has qualifying hours (hourly mode), ``lead_time_h`` is the time from the end of
  that date's first qualifying hour (when an hourly system could first have seen
  it) to the onset [h]; negative when the ripples were there first. An onset
  flagged ``present_from_start`` (ripples already on the day's first usable frame)
  is at or after the true onset, so its lead time is an upper bound; the per-day
  table keeps the flag.
* **Daily aggregates** (:func:`daily_aggregates`), the model's features, per
  local date: the deepest snow [cm], the most fresh snow of the
  ``fresh_snowfall_window_days`` up to any hour [cm] (as the rule measures it),
  the largest decline of the depth below its peak of the
  ``snow_decline_window_hours`` before [cm], the warmest and the coldest air
  temperature [°C] and the busiest hour [vehicles/h]. Daily-mode dates use the
  daily record (its maximum and minimum temperature, its depth, the windows in
  days). Counts that depend on the current thresholds (hours in the temperature
  band, hours at the traffic onset) are reported beside them, not fed to the
  model.
* **Model**: a shallow ``DecisionTreeClassifier`` (``class_weight="balanced"``,
  fixed ``random_state``) on the aggregates; missing values go to the tree as NaN
  (scikit-learn's trees route them), and a feature with no known value at all is
  dropped. Cross-validation: ``StratifiedKFold`` with as many folds as the
  rarer class allows (at most ``cv_folds``), scoring the tree's balanced accuracy
  and ROC AUC and, on the same test folds, the rule's (its ``triggered`` as the
  score, so its AUC equals its balanced accuracy).
* **Proposed thresholds.** The tree is refitted on every labelled day. Each split
  on a feature in :data:`FEATURE_THRESHOLDS` proposes that feature's threshold key
  when the split puts the ripple days on the side the rule does (``above``: the
  ripple side is ``> split``, e.g. deeper snow; ``below``: ``<= split``): the
  warmest hour of the day must exceed ``air_temp_min_c`` and the coldest must be
  at most ``air_temp_max_c`` for any hour to be in the band. The shallowest such
  split of a key wins; every other key keeps its current value. A proposed band
  whose lower end is above its upper end is not proposed.
"""

import csv
import datetime
import json
import math
import pathlib

import numpy as np
import pandas as pd
import tomlkit
from sklearn import metrics, model_selection, tree

from corrugation.pipeline import conditions, inputs, sites, store
from corrugation.pipeline.ingest import records
from corrugation.pipeline.ingest.records import year_outside
from corrugation.pipeline.vision import timeline

#: Feature -> (threshold key it proposes, side of the split where the ripple days
#: must be), or (None, None) for a feature that proposes nothing.
FEATURE_THRESHOLDS = {
    "max_snow_depth_cm": ("snow_depth_min_cm", "above"),
    "fresh_snowfall_cm": ("fresh_snowfall_cm", "above"),
    "max_snow_decline_cm": (None, None),
    "max_air_temp_c": ("air_temp_min_c", "above"),
    "min_air_temp_c": ("air_temp_max_c", "below"),
    "max_vehicles_per_h": ("traffic_onset_vehicles_per_h", "above"),
}
FEATURES = tuple(FEATURE_THRESHOLDS)
#: Aggregates reported beside the features (they depend on the current thresholds).
THRESHOLD_COUNTS = ("hours_in_temp_band", "hours_at_traffic_onset")
#: Decimals of a proposed threshold.
PROPOSAL_DECIMALS = 1
#: The one grammar of a yes/no label in a CSV (a day's ``ripples`` here, a photo's
#: ``ripple_present`` in ``train-detector --labels``), any case.
TRUE_WORDS = ("1", "true", "yes", "y")
FALSE_WORDS = ("0", "false", "no", "n")


class CalibrationError(ValueError):
    """Too few or unusable labels, or a bad labels file, in one line."""


def hourly_aggregates(hourly, traffic, thresholds, timezone, dates):
    """Daily aggregates of dates with hourly weather (see the module docstring).

    Parameters
    ----------
    hourly : pandas.DataFrame
        Hourly weather as :func:`conditions.evaluate_hourly` takes it, including
        the days before the first date that the windows need.
    traffic : pandas.DataFrame or None
        ``hour_start``, ``vehicles`` [vehicles/h], optionally ``qc_flags``.
    thresholds : dict
        The site's thresholds (windows, band and onset).
    timezone : str
        IANA zone of the site.
    dates : sequence of datetime.date
        Local dates.

    Returns
    -------
    pandas.DataFrame
        Indexed by date: :data:`FEATURES`, ``mean_air_temp_c`` [°C] and
        :data:`THRESHOLD_COUNTS` [h].
    """
    weather, _ = conditions.clean_values(hourly, conditions.ELEMENTS)
    derive = not weather["snowfall_cm"].notna().any()
    grid = conditions.hourly_grid(weather, timezone, dates)
    window_h = int(thresholds["fresh_snowfall_window_days"] * conditions.HOURS_PER_DAY)
    _, fresh = conditions.fresh_snowfall(grid, window_h, thresholds["fresh_snowfall_cm"],
                                         derive)
    depth = grid["snow_depth_cm"]
    before = conditions.lagged(depth, range(1, int(thresholds["snow_decline_window_hours"]) + 1))
    with np.errstate(all="ignore"):
        peak = np.where(np.isnan(before).all(axis=1), np.nan, np.nanmax(
            np.where(np.isnan(before), -np.inf, before), axis=1))
    decline = peak - depth.to_numpy(float)
    vehicles = conditions.traffic_by_hour_end(traffic).reindex(grid.index).to_numpy(float)
    temp = grid["air_temp_c"].to_numpy(float)
    in_band = (temp >= thresholds["air_temp_min_c"]) & (temp <= thresholds["air_temp_max_c"])
    days = grid["local_date"].to_numpy()
    keep = np.isin(days, list(dates))
    onset = np.where(np.isnan(vehicles), np.nan,
                     vehicles >= thresholds["traffic_onset_vehicles_per_h"])
    hours = pd.DataFrame({
        "local_date": days, "max_snow_depth_cm": depth.to_numpy(float),
        "fresh_snowfall_cm": fresh, "max_snow_decline_cm": decline, "temp": temp,
        "max_vehicles_per_h": vehicles, "hours_at_traffic_onset": onset,
        "hours_in_temp_band": np.where(np.isnan(temp), np.nan, in_band)})[keep]
    grouped = hours.groupby("local_date")
    out = grouped[["max_snow_depth_cm", "fresh_snowfall_cm", "max_snow_decline_cm",
                   "max_vehicles_per_h"]].max()
    out["max_air_temp_c"] = grouped["temp"].max()
    out["min_air_temp_c"] = grouped["temp"].min()
    out["mean_air_temp_c"] = grouped["temp"].mean()
    for count in THRESHOLD_COUNTS:
        out[count] = grouped[count].sum(min_count=1)
    return out.reindex(pd.Index(list(dates), name="local_date")).astype(float)


def daily_record_aggregates(daily, traffic, thresholds, timezone, dates):
    """Daily aggregates of dates with daily weather only.

    As :func:`hourly_aggregates`, from the daily records (``daily`` as
    :func:`conditions.evaluate_daily` takes it): the day's depth and snowfall
    windows in days, its maximum, minimum and mean temperature; hours in the
    temperature band are unknown (NaN).
    """
    daily, _ = conditions.clean_values(daily, conditions.DAILY_ELEMENTS)
    daily = daily.assign(local_date=pd.to_datetime(daily["local_date"]).dt.date)
    derive = not daily["snowfall_cm"].notna().any()
    first = min([min(dates)] + list(daily["local_date"]))
    index = [d.date() for d in pd.date_range(first, max(dates), freq="D")]
    grid = daily.drop_duplicates("local_date").set_index("local_date").reindex(index)
    grid = grid[list(conditions.DAILY_ELEMENTS)].astype(float)
    _, fresh = conditions.fresh_snowfall(grid, int(thresholds["fresh_snowfall_window_days"]),
                                         thresholds["fresh_snowfall_cm"], derive)
    days_back = max(1, math.ceil(thresholds["snow_decline_window_hours"]
                                 / conditions.HOURS_PER_DAY))
    before = conditions.lagged(grid["snow_depth_cm"], range(1, days_back + 1))
    with np.errstate(all="ignore"):
        peak = np.where(np.isnan(before).all(axis=1), np.nan, np.nanmax(
            np.where(np.isnan(before), -np.inf, before), axis=1))
    vehicles = conditions.traffic_by_hour_end(traffic)
    traffic_days = np.asarray(
        records.hour_ending_local_dates(vehicles.index, timezone).dt.date)
    onset = thresholds["traffic_onset_vehicles_per_h"]
    rows = [index.index(d) for d in dates]
    out = pd.DataFrame(index=pd.Index(list(dates), name="local_date"))
    out["max_snow_depth_cm"] = grid["snow_depth_cm"].to_numpy(float)[rows]
    out["fresh_snowfall_cm"] = fresh[rows]
    out["max_snow_decline_cm"] = (peak - grid["snow_depth_cm"].to_numpy(float))[rows]
    out["max_air_temp_c"] = grid["air_temp_max_c"].to_numpy(float)[rows]
    out["min_air_temp_c"] = grid["air_temp_min_c"].to_numpy(float)[rows]
    counts = [vehicles.to_numpy(float)[traffic_days == d] for d in dates]
    out["max_vehicles_per_h"] = [np.nanmax(c) if np.isfinite(c).any() else np.nan
                                 for c in counts]
    out["mean_air_temp_c"] = grid["air_temp_mean_c"].to_numpy(float)[rows]
    out["hours_in_temp_band"] = np.nan
    out["hours_at_traffic_onset"] = [float((c >= onset).sum()) if np.isfinite(c).any()
                                     else np.nan for c in counts]
    return out


def daily_aggregates(hourly, daily, traffic, thresholds, timezone, results):
    """Daily aggregates of evaluated dates, hourly or daily as the rule evaluated them.

    Parameters
    ----------
    hourly, daily, traffic : pandas.DataFrame or None
        As :func:`conditions.evaluate` takes them.
    thresholds : dict
        The site's thresholds.
    timezone : str
        IANA zone of the site.
    results : list of dict
        The rule's results of the dates (:func:`conditions.evaluate`); their
        ``mode`` picks the data.

    Returns
    -------
    pandas.DataFrame
        One row per date of ``results`` (columns of :func:`hourly_aggregates`; NaN
        for a date without weather).
    """
    dates = [r["date"] for r in results]
    parts = []
    in_hourly = [r["date"] for r in results if r["mode"] == "hourly"]
    in_daily = [r["date"] for r in results if r["mode"] == "daily"]
    if in_hourly:
        parts.append(hourly_aggregates(hourly, traffic, thresholds, timezone, in_hourly))
    if in_daily:
        parts.append(daily_record_aggregates(daily, traffic, thresholds, timezone, in_daily))
    columns = list(FEATURES) + ["mean_air_temp_c"] + list(THRESHOLD_COUNTS)
    frame = pd.concat(parts) if parts else pd.DataFrame(columns=columns, dtype=float)
    return frame.reindex(pd.Index(dates, name="local_date"))[columns]


def parse_ripples(text):
    """A label cell as bool: one of :data:`TRUE_WORDS` or :data:`FALSE_WORDS` (any
    case), else None."""
    word = text.strip().lower()
    return True if word in TRUE_WORDS else False if word in FALSE_WORDS else None


def read_labels_csv(path, site_id):
    """Labelled days from a CSV: ``date,ripples`` and optionally ``site``.

    ``date`` is a local date ``YYYY-MM-DD``; ``ripples`` is 1/true/yes/y or
    0/false/no/n (any case, :func:`parse_ripples`). With a ``site`` column only the rows of ``site_id`` are
    used. A date given twice must have the same label.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV.
    site_id : str
        The site calibrated.

    Returns
    -------
    pandas.DataFrame
        ``local_date`` (datetime.date), ``ripples`` (bool), ``onset_at`` (NaT),
        ``present_from_start`` (False), sorted by date.

    Raises
    ------
    CalibrationError
        Naming the file, the line and the problem.
    """
    path = pathlib.Path(path)
    reason = inputs.refusal(path, max_bytes=inputs.MAX_LABELS_BYTES)
    if reason:
        raise CalibrationError(f"{path}: {reason}")
    try:
        with open(path, encoding="utf-8-sig", newline="") as handle:
            reader = csv.reader(handle)
            rows = list(reader)
    except UnicodeDecodeError:
        raise CalibrationError(f"{path}: not UTF-8 text")
    except csv.Error as exc:  # a field over the csv module's limit, a NUL
        raise CalibrationError(f"{path} line {reader.line_num}: {exc}") from None
    rows = [(n, r) for n, r in enumerate(rows, 1) if any(c.strip() for c in r)]
    if not rows:
        raise CalibrationError(f"{path}: empty (expected a header date,ripples[,site])")
    header = [c.strip().lower() for c in rows[0][1]]
    missing = [c for c in ("date", "ripples") if c not in header]
    if missing:
        raise CalibrationError(f"{path}: no {' or '.join(missing)} column (header: "
                               f"{', '.join(header)}; expected date,ripples[,site])")
    at = {name: header.index(name) for name in ("date", "ripples", "site") if name in header}
    labels = {}
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise CalibrationError(f"{path} line {line}: {len(row)} fields, header has "
                                   f"{len(header)}")
        if "site" in at and row[at["site"]].strip() != site_id:
            continue
        text = row[at["date"]].strip()
        try:
            day = datetime.date.fromisoformat(text)
        except ValueError:
            raise CalibrationError(f"{path} line {line}: date {text!r} is not YYYY-MM-DD")
        if year_outside(day.year):
            raise CalibrationError(f"{path} line {line}: date {text!r}: "
                                   f"{year_outside(day.year)}")
        ripples = parse_ripples(row[at["ripples"]])
        if ripples is None:
            raise CalibrationError(f"{path} line {line}: ripples {row[at['ripples']]!r} is "
                                   f"not one of {', '.join(TRUE_WORDS + FALSE_WORDS)}")
        if labels.get(day, ripples) != ripples:
            raise CalibrationError(f"{path} line {line}: {day.isoformat()} labelled both "
                                   f"ways")
        labels[day] = ripples
    if not labels:
        raise CalibrationError(f"{path}: no labelled day" + (
            f" of site {site_id}" if "site" in at else ""))
    days = sorted(labels)
    return pd.DataFrame({"local_date": days, "ripples": [labels[d] for d in days],
                         "onset_at": pd.Series(pd.NaT, index=range(len(days)),
                                               dtype="datetime64[ns, UTC]"),
                         "present_from_start": False})


def ripple_day_labels(con, site_id):
    """Labelled days from the cameras' day results (view ``ripple_days``).

    The days of :func:`timeline.observed_days` with usable frames: a date with an
    onset on some camera (or a doubtful one a frame label confirms) has ripples; a
    date whose only candidate onsets are doubtful and unconfirmed is left out;
    the other dates have none.

    Returns
    -------
    pandas.DataFrame
        As :func:`read_labels_csv`, with the earliest camera's ``onset_at`` (UTC)
        and its ``present_from_start`` on ripple days.
    """
    days = timeline.observed_days(con, site_id)
    days = days[days["frames_ok"] > 0]
    rows = []
    for day, group in days.groupby("local_date", sort=True):
        seen = group[group["onset_at"].notna()].sort_values("onset_at", kind="stable")
        if not len(seen) and group["doubtful"].any():
            continue
        rows.append({"local_date": day, "ripples": bool(len(seen)),
                     "onset_at": seen["onset_at"].iloc[0] if len(seen) else pd.NaT,
                     "present_from_start": bool(len(seen)
                                                and seen["present_from_start"].iloc[0])})
    frame = pd.DataFrame(rows, columns=["local_date", "ripples", "onset_at",
                                        "present_from_start"])
    frame["onset_at"] = pd.to_datetime(frame["onset_at"], utc=True)
    frame["ripples"] = frame["ripples"].astype(bool)
    frame["present_from_start"] = frame["present_from_start"].astype(bool)
    return frame


def confusion_counts(predicted, observed):
    """The confusion matrix of daily predictions as counts.

    Parameters
    ----------
    predicted, observed : sequence of bool
        The rule's ``triggered`` and the labels, per day.

    Returns
    -------
    dict
        ``tp``, ``fp``, ``fn``, ``tn`` [days].
    """
    tn, fp, fn, tp = metrics.confusion_matrix(np.asarray(observed, bool),
                                              np.asarray(predicted, bool),
                                              labels=[False, True]).ravel()
    return {"tp": int(tp), "fp": int(fp), "fn": int(fn), "tn": int(tn)}


def precision(counts):
    """``tp / (tp + fp)``, None without any predicted day."""
    total = counts["tp"] + counts["fp"]
    return counts["tp"] / total if total else None


def recall(counts):
    """``tp / (tp + fn)``, None without any ripple day."""
    total = counts["tp"] + counts["fn"]
    return counts["tp"] / total if total else None


def lead_times(days):
    """Lead time of each true positive (see the module docstring).

    Parameters
    ----------
    days : pandas.DataFrame
        Consecutive evaluated dates in order, with ``local_date``, ``triggered``,
        ``ripples`` (bool or NA for unlabelled), ``first_qualifying_hour``
        (UTC, NaT in daily mode) and ``onset_at`` (UTC or NaT).

    Returns
    -------
    pandas.DataFrame
        Per true positive: ``local_date``, ``run_start`` (date), ``lead_time_days``
        [d] and ``lead_time_h`` [h] (NaN without an onset or qualifying hours).
    """
    rows = []
    run_start = None
    previous = None
    for row in days.itertuples(index=False):
        contiguous = previous is not None and row.local_date - previous == datetime.timedelta(1)
        if row.triggered:
            if run_start is None or not contiguous:
                run_start = row
        else:
            run_start = None
        previous = row.local_date
        if row.triggered and _is_true(row.ripples):
            lead_h = np.nan
            if pd.notna(row.onset_at) and pd.notna(run_start.first_qualifying_hour):
                lead_h = (row.onset_at - run_start.first_qualifying_hour) / pd.Timedelta(hours=1)
            rows.append({"local_date": row.local_date, "run_start": run_start.local_date,
                         "lead_time_days": (row.local_date - run_start.local_date).days,
                         "lead_time_h": lead_h})
    return pd.DataFrame(rows, columns=["local_date", "run_start", "lead_time_days",
                                       "lead_time_h"])


def _is_true(value):
    """A label that is known and True (labels may be NA)."""
    return value is not pd.NA and pd.notna(value) and bool(value)


def _summary(values):
    values = pd.Series(values, dtype=float).dropna()
    if values.empty:
        return {"count": 0, "median": None, "min": None, "max": None}
    return {"count": int(len(values)), "median": float(values.median()),
            "min": float(values.min()), "max": float(values.max())}


def rule_validation(days):
    """The rule's confusion matrix, precision, recall and lead times.

    Parameters
    ----------
    days : pandas.DataFrame
        As :func:`lead_times`; the unlabelled dates (``ripples`` NA) only join
        warning runs.

    Returns
    -------
    dict
        ``tp``, ``fp``, ``fn``, ``tn`` [days], ``precision``, ``recall``,
        ``balanced_accuracy`` [-], ``lead_time_days`` and ``lead_time_h``
        (``count``, ``median``, ``min``, ``max``) and ``lead_times`` (per true
        positive).
    """
    labelled = days[days["ripples"].notna()]
    observed = labelled["ripples"].astype(bool)
    counts = confusion_counts(labelled["triggered"], observed)
    both = observed.nunique() == 2
    leads = lead_times(days)
    return counts | {
        "precision": precision(counts), "recall": recall(counts),
        "balanced_accuracy": (float(metrics.balanced_accuracy_score(
            observed, labelled["triggered"].astype(bool))) if both else None),
        "lead_time_days": _summary(leads["lead_time_days"]),
        "lead_time_h": _summary(leads["lead_time_h"]),
        "lead_times": [{"date": r.local_date, "run_start": r.run_start,
                        "lead_time_days": int(r.lead_time_days),
                        "lead_time_h": None if pd.isna(r.lead_time_h) else float(r.lead_time_h)}
                       for r in leads.itertuples(index=False)],
    }


def tree_splits(model, features):
    """The splits of a fitted tree, shallowest first.

    Returns
    -------
    list of dict
        ``node``, ``depth``, ``feature``, ``threshold`` (the split value, in the
        feature's unit), ``ripple_side`` ("above": the side ``> threshold`` has
        the larger weighted share of ripple days; else "below") and ``decisive``
        (the leaves below the split do not all predict the same class).
    """
    structure = model.tree_
    left_of, right_of = structure.children_left, structure.children_right
    positive = list(model.classes_).index(True)
    share = structure.value[:, 0, positive] / structure.value[:, 0, :].sum(axis=1)

    def leaf_classes(node):
        if left_of[node] == -1:
            return {bool(share[node] > 0.5)}
        return leaf_classes(left_of[node]) | leaf_classes(right_of[node])

    depth = {0: 0}
    splits = []
    for node in range(structure.node_count):
        left, right = left_of[node], right_of[node]
        if left == -1:
            continue
        depth[left] = depth[right] = depth[node] + 1
        splits.append({"node": node, "depth": depth[node],
                       "feature": features[structure.feature[node]],
                       "threshold": float(structure.threshold[node]),
                       "ripple_side": "above" if share[right] > share[left] else "below",
                       "decisive": len(leaf_classes(node)) == 2})
    return sorted(splits, key=lambda s: (s["depth"], s["node"]))


def proposed_thresholds(splits, thresholds, decimals=PROPOSAL_DECIMALS):
    """Thresholds proposed by a tree's splits (see the module docstring).

    Parameters
    ----------
    splits : list of dict
        :func:`tree_splits`.
    thresholds : dict
        The site's current thresholds.
    decimals : int
        Rounding of a proposed value.

    Returns
    -------
    proposal : dict
        Every key of ``thresholds`` -> ``current``, ``proposed``, ``changed``
        (bool), ``feature`` (the split's, or None) and ``note``. Only a decisive
        split proposes.
    unused : list of dict
        The splits that proposed nothing, each with its ``reason``.
    """
    proposal = {key: {"current": value, "proposed": value, "changed": False,
                      "feature": None, "note": "the tree did not split on it"}
                for key, value in thresholds.items()}
    unused = []
    for split in splits:
        key, side = FEATURE_THRESHOLDS[split["feature"]]
        if not split["decisive"]:
            reason = "both sides predict the same class"
        elif key is None:
            reason = "no threshold key for this feature"
        elif side != split["ripple_side"]:
            reason = (f"ripple days {split['ripple_side']} the split, the rule needs "
                      f"them {side} it")
        elif proposal[key]["feature"] is not None:
            reason = f"{key} already proposed by a shallower split"
        else:
            value = round(split["threshold"], decimals)
            proposal[key] |= {"proposed": value, "feature": split["feature"],
                              "changed": value != proposal[key]["current"],
                              "note": f"split {split['feature']} at "
                                      f"{split['threshold']:.{decimals + 2}f} (depth "
                                      f"{split['depth']})"}
            continue
        unused.append(split | {"reason": reason})
    low, high = proposal["air_temp_min_c"], proposal["air_temp_max_c"]
    if low["proposed"] > high["proposed"]:
        for entry in (low, high):
            if entry["changed"]:
                entry |= {"proposed": entry["current"], "changed": False,
                          "note": f"not proposed ({entry['note']}): the band's lower end "
                                  f"would be above its upper"}
    return proposal, unused


def threshold_tree(max_depth, random_state, min_samples_leaf=1):
    """The interpretable model: a shallow, class-balanced decision tree."""
    return tree.DecisionTreeClassifier(max_depth=max_depth, class_weight="balanced",
                                       min_samples_leaf=min_samples_leaf,
                                       random_state=random_state)


def cross_validated_scores(features, labels, triggered, *, max_depth=2, cv_folds=5,
                           random_state=0, min_samples_leaf=1):
    """Cross-validated balanced accuracy and ROC AUC of the tree and of the rule.

    Parameters
    ----------
    features : pandas.DataFrame
        One row per labelled day.
    labels, triggered : sequence of bool
        The labels, and the rule's verdicts on the same days.
    max_depth, cv_folds, random_state, min_samples_leaf
        Tree depth, most folds, seed of the fold shuffle and of the tree, and the
        smallest leaf [days].

    Returns
    -------
    dict
        ``folds``; ``tree_balanced_accuracy``, ``tree_roc_auc``,
        ``rule_balanced_accuracy``, ``rule_roc_auc``, each ``{"mean", "std",
        "per_fold"}``.
    """
    y = np.asarray(labels, bool)
    rule = np.asarray(triggered, bool)
    folds = int(min(cv_folds, y.sum(), (~y).sum()))
    splitter = model_selection.StratifiedKFold(folds, shuffle=True,
                                               random_state=random_state)
    scores = {name: [] for name in ("tree_balanced_accuracy", "tree_roc_auc",
                                    "rule_balanced_accuracy", "rule_roc_auc")}
    x = features.to_numpy(float)
    for train, test in splitter.split(x, y):
        model = threshold_tree(max_depth, random_state, min_samples_leaf).fit(x[train], y[train])
        probability = model.predict_proba(x[test])[:, list(model.classes_).index(True)]
        scores["tree_balanced_accuracy"].append(
            metrics.balanced_accuracy_score(y[test], probability >= 0.5))
        scores["tree_roc_auc"].append(metrics.roc_auc_score(y[test], probability))
        scores["rule_balanced_accuracy"].append(
            metrics.balanced_accuracy_score(y[test], rule[test]))
        scores["rule_roc_auc"].append(metrics.roc_auc_score(y[test], rule[test]))
    return {"folds": folds} | {
        name: {"mean": float(np.mean(v)), "std": float(np.std(v)),
               "per_fold": [float(s) for s in v]} for name, v in scores.items()}


def fit_threshold_model(days, thresholds, *, max_depth=2, cv_folds=5, random_state=0,
                        min_labels=3, min_samples_leaf=1):
    """Fit the tree on the labelled days, cross-validate it and propose thresholds.

    Parameters
    ----------
    days : pandas.DataFrame
        The per-day table (:func:`calibrate`): :data:`FEATURES`, ``ripples`` (bool
        or NA) and ``triggered``.
    thresholds : dict
        The site's current thresholds.
    max_depth : int
        Depth of the tree (2 or 3 keeps it readable).
    cv_folds : int
        Most cross-validation folds.
    random_state : int
        Seed of the folds and the tree.
    min_labels : int
        Fewest ripple days, and fewest days without, to fit at all [days].
    min_samples_leaf : int
        Smallest leaf [days].

    Returns
    -------
    dict
        ``kind``, ``max_depth``, ``features`` (used), ``features_dropped`` (no known
        value), ``cv`` (:func:`cross_validated_scores`), ``splits``,
        ``unused_splits``, ``tree_text``, ``proposal``
        (:func:`proposed_thresholds`) and ``tree_beats_rule`` (whether the tree's
        cross-validated balanced accuracy beats the current rule's).

    Raises
    ------
    CalibrationError
        Fewer than ``min_labels`` days of either class.
    """
    labelled = days[days["ripples"].notna()]
    y = labelled["ripples"].astype(bool).to_numpy()
    positives, negatives = int(y.sum()), int((~y).sum())
    if positives < min_labels or negatives < min_labels:
        raise CalibrationError(
            f"{positives} day(s) with ripples and {negatives} without among the labelled "
            f"days with weather: the model needs at least {min_labels} of each (label "
            f"more days, or widen --start/--end)")
    used = [f for f in FEATURES if labelled[f].notna().any()]
    dropped = [f for f in FEATURES if f not in used]
    x = labelled[used].astype(float)
    cv = cross_validated_scores(x, y, labelled["triggered"], max_depth=max_depth,
                                cv_folds=cv_folds, random_state=random_state,
                                min_samples_leaf=min_samples_leaf)
    model = threshold_tree(max_depth, random_state, min_samples_leaf).fit(x.to_numpy(float), y)
    splits = tree_splits(model, used)
    proposal, unused = proposed_thresholds(splits, thresholds)
    return {"kind": "DecisionTreeClassifier", "max_depth": max_depth,
            "class_weight": "balanced", "random_state": random_state,
            "features": used, "features_dropped": dropped, "cv": cv, "splits": splits,
            "unused_splits": unused,
            "tree_text": tree.export_text(model, feature_names=used, decimals=2),
            "proposal": proposal,
            # A proposal the tree cannot back in cross-validation is a hint, not
            # evidence; evidence.json says which it is.
            "tree_beats_rule": bool(cv["tree_balanced_accuracy"]["mean"]
                                    > cv["rule_balanced_accuracy"]["mean"])}


def day_table(results, aggregates, labels):
    """The per-day table: the rule's verdicts, the aggregates and the labels.

    Returns
    -------
    pandas.DataFrame
        Per evaluated date: ``local_date``, ``mode``, ``triggered``, ``severity``,
        ``snow``, ``temperature``, ``traffic``, ``first_qualifying_hour`` (UTC),
        the aggregates, ``ripples`` (bool, NA unlabelled), ``onset_at`` and
        ``present_from_start``.
    """
    frame = pd.DataFrame({
        "local_date": [r["date"] for r in results],
        **{k: [r[k] for r in results] for k in ("mode", "triggered", "severity", "snow",
                                                "temperature", "traffic")},
        "first_qualifying_hour": pd.to_datetime(
            [r["qualifying_hours"][0] if r["qualifying_hours"] else None for r in results],
            utc=True),
    })
    frame = frame.join(aggregates.reset_index(drop=True))
    by_date = labels.set_index("local_date")
    frame["ripples"] = pd.array([by_date["ripples"].get(d, pd.NA) for d in frame["local_date"]],
                                dtype="boolean")
    frame["onset_at"] = pd.to_datetime(
        [by_date["onset_at"].get(d, pd.NaT) for d in frame["local_date"]], utc=True)
    frame["present_from_start"] = [bool(by_date["present_from_start"].get(d, False))
                                   for d in frame["local_date"]]
    return frame


def calibrate(hourly, daily, traffic, labels, thresholds, timezone, start, end, **model):
    """Validate the rule against labels and propose recalibrated thresholds.

    Parameters
    ----------
    hourly, daily, traffic : pandas.DataFrame or None
        As :func:`conditions.evaluate` takes them.
    labels : pandas.DataFrame
        :func:`read_labels_csv` or :func:`ripple_day_labels`.
    thresholds : dict
        The site's current thresholds.
    timezone : str
        IANA zone of the site.
    start, end : datetime.date
        Period evaluated (inclusive); labels outside it are not used.
    **model
        Keyword arguments of :func:`fit_threshold_model`.

    Returns
    -------
    report : dict
        ``period``, ``labels`` (``days``, ``ripple_days``, ``without_weather``),
        ``rule`` (:func:`rule_validation`) and ``model``
        (:func:`fit_threshold_model`).
    days : pandas.DataFrame
        :func:`day_table`.
    """
    results = conditions.evaluate(hourly, daily, traffic, thresholds, timezone, start, end)
    aggregates = daily_aggregates(hourly, daily, traffic, thresholds, timezone, results)
    days = day_table(results, aggregates, labels)
    no_weather = days["mode"] == "none"
    without_weather = int((no_weather & days["ripples"].notna()).sum())
    days.loc[no_weather, "ripples"] = pd.NA
    labelled = days["ripples"].notna()
    report = {
        "period": {"start": start, "end": end},
        "labels": {"days": int(labelled.sum()),
                   "ripple_days": int(days.loc[labelled, "ripples"].astype(bool).sum()),
                   "without_weather": without_weather},
        "rule": rule_validation(days),
        "model": fit_threshold_model(days, thresholds, **model),
    }
    return report, days


def calibrate_site(db_path, site, start=None, end=None, labels=None, **model):
    """:func:`calibrate` a site from its history.

    Parameters
    ----------
    db_path : pathlib.Path
        The history database.
    site : sites.Site
        The site.
    start, end : datetime.date, optional
        Period; default the first and last labelled date.
    labels : pandas.DataFrame, optional
        Labelled days (:func:`read_labels_csv`); default the cameras'
        (:func:`ripple_day_labels`).
    **model
        Keyword arguments of :func:`fit_threshold_model`.

    Returns
    -------
    report, days
        As :func:`calibrate`; ``report`` has ``site`` and ``labels["source"]``
        ("csv" or "ripple_days") as well.

    Raises
    ------
    CalibrationError
        No labelled day in the period, or too few of a class.
    store.StoreError
        No history database.
    """
    source = "csv" if labels is not None else "ripple_days"
    with store.reader(db_path) as con:
        if labels is None:
            labels = ripple_day_labels(con, site.id)
        if labels.empty:
            raise CalibrationError(
                f"no labelled day of site {site.id}: analyse camera days first "
                f"(corrugation ripples --site {site.id} --camera CAM --date DATE) or "
                f"give --labels CSV")
        start = start or min(labels["local_date"])
        end = end or max(labels["local_date"])
        records.check_period(start, end, error=CalibrationError)
        labels = labels[(labels["local_date"] >= start) & (labels["local_date"] <= end)]
        if labels.empty:
            raise CalibrationError(f"no labelled day of site {site.id} from "
                                   f"{start.isoformat()} to {end.isoformat()}")
        hourly, daily, traffic = conditions.read_inputs(
            con, site.id, start, end, conditions.lookback_days(site.thresholds))
    report, days = calibrate(hourly, daily, traffic, labels, site.thresholds,
                             site.timezone, start, end, **model)
    report["labels"]["source"] = source
    return {"site": site.id} | report, days


def _json_default(value):
    if hasattr(value, "isoformat"):
        return value.isoformat()
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def proposal_toml(report):
    """The proposal as TOML: a ``[thresholds]`` table, current values in comments."""
    doc = tomlkit.document()
    doc.add(tomlkit.comment(sites.toml_comment(
        f"Thresholds proposed for site {report['site']} by corrugation "
        f"calibrate-conditions, from {report['labels']['days']} labelled days "
        f"({report['labels']['source']}).")))
    doc.add(tomlkit.comment("Evidence: evidence.json, days.csv, tree.txt beside this file."))
    table = tomlkit.table()
    for key, entry in report["model"]["proposal"].items():
        item = tomlkit.item(entry["proposed"])
        item.comment(sites.toml_comment(("CHANGED, " if entry["changed"] else "")
                                        + f"current {entry['current']}: {entry['note']}"))
        table[key] = item
    doc["thresholds"] = table
    return tomlkit.dumps(doc)


def write_evidence(report, days, out_dir):
    """Write the proposal and its evidence into ``out_dir`` (created).

    Files: ``proposal.toml`` (:func:`proposal_toml`), ``evidence.json`` (the
    report), ``days.csv`` (the per-day table) and ``tree.txt`` (the fitted tree,
    ``sklearn.tree.export_text``). Existing files of those names are replaced.

    Returns
    -------
    dict
        File role -> path (str).
    """
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {name: out_dir / file for name, file in (
        ("proposal", "proposal.toml"), ("evidence", "evidence.json"),
        ("days", "days.csv"), ("tree", "tree.txt"))}
    paths["proposal"].write_text(proposal_toml(report), encoding="utf-8")
    paths["evidence"].write_text(json.dumps(report, default=_json_default, indent=2,
                                            allow_nan=False) + "\n", encoding="utf-8")
    days.to_csv(paths["days"], index=False)
    paths["tree"].write_text(report["model"]["tree_text"], encoding="utf-8")
    return {name: str(path) for name, path in paths.items()}
