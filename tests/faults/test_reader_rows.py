"""Fault injection, row level, in the real formats: one bad row among real ones.

Each case takes five good records of a real file in ../shared/data (JMA obsdl
exports in three layouts and daily, a scraped JMA etrn table, the GHCN-Daily long
extract, the Sukayu table), adds the fault, writes the slice to tmp in the file's
own encoding and line ends, ingests it through ``ingest_path`` and checks the
fault's stored reason (a ``rejected_inputs`` row or a QC flag, or the value the
format's own marker stands for), that the five good records loaded with the
original file's values in canonical units, and that records in = accepted +
flagged + rejected. A record is what the reader makes one canonical row of: a line
of a one-station JMA or Sukayu file, a station's cells on a line of a multi-station
JMA file, a date of GHCN (its element lines pivoted), a day of an etrn hourly table
(its 24 lines).
"""

import dataclasses
import datetime
import math
import re

import pandas as pd
import pytest

from corrugation.pipeline import sites, store

from faultkit import assert_counts, ingest, stored_reasons

NAN = math.nan
JST = datetime.timedelta(hours=9)


@dataclasses.dataclass(frozen=True)
class Spec:
    """A real file, the slice taken from it, and how to read its values back.

    Attributes
    ----------
    source : str
        Path under the shared data folder.
    name : str
        File name in tmp (etrn and GHCN read the station and month from it).
    encoding, newline : str
        As the real file writes them.
    header : int
        Number of header lines kept from the top of the file.
    good : re.Pattern
        Data lines of the slice (five records).
    separator : str
        Field separator.
    table : str
        Table the rows load into, keyed by ``key`` (observed_at or local_date).
    columns : dict of str to callable
        Canonical column -> function of (header fields, record lines) giving the
        value the original file writes, in canonical units.
    key : callable
        Function of one data line's fields giving the record's key.
    """

    source: str
    name: str
    encoding: str
    newline: str
    header: int
    good: re.Pattern
    separator: str
    table: str
    columns: dict
    key: object


def number(text):
    """A cell as JMA or Sukayu writes a plain value: empty is missing."""
    return float(text) if text.strip() else NAN


def jst(text, pattern):
    """UTC instant of a JST stamp matched by ``pattern`` (year, month, day, hour)."""
    year, month, day, hour = map(int, re.fullmatch(pattern, text).groups())
    local = datetime.datetime(year, month, day) + datetime.timedelta(hours=hour)
    return pd.Timestamp(local - JST, tz="UTC")


def at(index):
    """Column reader: the cell ``index`` of the record's (single) line."""
    return lambda header, lines: number(lines[0][index])


def named(name):
    """Column reader: the cell under header ``name`` (etrn, Sukayu)."""
    return lambda header, lines: number(lines[0][header.index(name)])


def ghcn(element):
    """Column reader: a GHCN element's value in canonical units (tenths, mm -> /10)."""
    def read(header, lines):
        values = [int(f[2]) for f in lines if f[1] == element and int(f[2]) != -9999]
        return values[0] / 10 if values else NAN
    return read


HOURLY_STAMP = r"(\d{4})/(\d{1,2})/(\d{1,2}) (\d{1,2}):00:00"
SPECS = {
    "obsdl": Spec(
        "weather/jma_obsdl/standard.csv", "standard.csv", "cp932", "\n", 5,
        re.compile(r"2021/1/15 [1-5]:00:00,.*"), ",", "weather_hourly_obs",
        {"air_temp_c": at(1), "snow_depth_cm": at(4)},
        lambda f: jst(f[0], HOURLY_STAMP)),
    "obsdl-web": Spec(
        "weather/jma_obsdl/web-format.csv", "web-format.csv", "cp932", "\r\n", 4,
        re.compile(r"2021年1月15日[1-5]時,.*"), ",", "weather_hourly_obs",
        {"air_temp_c": at(1), "snow_depth_cm": at(2)},
        lambda f: jst(f[0], r"(\d{4})年(\d{1,2})月(\d{1,2})日(\d{1,2})時")),
    "obsdl-split": Spec(
        "weather/jma_obsdl/split-date.csv", "split-date.csv", "cp932", "\r\n", 5,
        re.compile(r"2021,1,15,[1-5],.*"), ",", "weather_hourly_obs",
        {"air_temp_c": at(4), "snow_depth_cm": at(6)},
        lambda f: jst(" ".join(f[:4]), r"(\d+) (\d+) (\d+) (\d+)")),
    "obsdl-daily": Spec(
        "weather/jma_obsdl/daily.csv", "daily.csv", "cp932", "\n", 6,
        re.compile(r"2021/1/1[0-4],.*"), ",", "weather_daily_obs",
        {"air_temp_mean_c": at(1), "snow_depth_cm": at(3)},
        lambda f: datetime.date(*map(int, f[0].split("/")))),
    "etrn": Spec(
        "weather/jma_etrn_scraped/石狩地方札幌2020_1.csv", "石狩地方札幌2020_1.csv",
        "utf-8", "\n", 1, re.compile(r"[2-6],.*"), ",", "weather_daily_obs",
        {"air_temp_mean_c": named("平均気温"), "air_temp_max_c": named("最高気温"),
         "air_temp_min_c": named("最低気温"), "snowfall_cm": named("降雪合計 (cm)"),
         "snow_depth_cm": named("最深積雪")},
        lambda f: datetime.date(2020, 1, int(f[0]))),
    "ghcn": Spec(
        "weather/ghcn_daily/USW00014922_MSP_2014_long.csv", "USW00014922_MSP_2014_long.csv",
        "ascii", "\n", 1, re.compile(r"2014010[2-6],.*"), ",", "weather_daily_obs",
        {"air_temp_max_c": ghcn("TMAX"), "air_temp_min_c": ghcn("TMIN"),
         "snowfall_cm": ghcn("SNOW"), "snow_depth_cm": ghcn("SNWD")},
        lambda f: datetime.date(int(f[0][:4]), int(f[0][4:6]), int(f[0][6:]))),
    "sukayu": Spec(
        "weather/jma_sukayu/sukayu_historical_obs_daily.csv",
        "sukayu_historical_obs_daily.csv", "utf-8", "\n", 1,
        re.compile(r"\d+\t2016-01-2[0-4]T.*"), "\t", "weather_daily_obs",
        {"air_temp_mean_c": named("temp_avg"), "air_temp_max_c": named("temp_hgh"),
         "air_temp_min_c": named("temp_low"), "snowfall_cm": named("snowfall"),
         "snow_depth_cm": named("snowdepth")},
        lambda f: datetime.date.fromisoformat(f[1][:10])),
}


def real(key, **cells):
    """A fault line made at test time from the real line of ``key`` (etrn: the day,
    Sukayu: the date), with the cells named (header name, or ``c<index>``) replaced."""
    return ("real", key, cells)


# Fault lines of each format, by case; literals are written as the file writes them.
# CUT: what ingest adds to the reason of a rejection on a last line without a line end.
CUT = " (the last line has no line end: cut short, or the file was still being written)"
H6 = "2021/1/15 6:00:00"
W6 = "2021年1月15日6時"
D15 = "2021/1/15"
G7 = "20140107"

# (id, format, fault lines, placed "end" or "start", file ends with a line end,
#  expected: ("rejected", text in the stored reason), ("flag", QC flag on the fault's
#  row), ("value", column, value stored in the fault's row; NaN is NULL),
#  ("unflagged",) the fault's row carries no flag (a marker that is no fault);
#  records the fault adds (default: one per fault line))
CASES = [
    # --- JMA obsdl, hourly download layout (standard.csv) -------------------------
    ("obsdl-non-numeric", "obsdl", [f"{H6},x,8,1,66,0,8,1"], "end", True,
     [("rejected", "気温(℃): not a number: 'x'")]),
    ("obsdl-nan-and-inf-text", "obsdl",
     [f"{H6},nan,8,1,66,0,8,1", "2021/1/15 7:00:00,-8.1,8,1,inf,0,8,1"], "end", True,
     [("rejected", "気温(℃): not a number: 'nan'"),
      ("rejected", "積雪(cm): not a number: 'inf'")]),
    ("obsdl-impossible-temperature", "obsdl", [f"{H6},80.0,8,1,66,0,8,1"], "end", True,
     [("flag", "range:air_temp_c")]),
    ("obsdl-negative-depth", "obsdl", [f"{H6},-7.9,8,1,-5,0,8,1"], "end", True,
     [("flag", "range:snow_depth_cm")]),
    ("obsdl-future", "obsdl", ["2099/1/15 6:00:00,-7.9,8,1,66,0,8,1"], "end", True,
     [("flag", "future")]),
    # A year datetime64[ns] cannot hold wrapped round to 1815-04-14 02:56:08 (bug).
    ("obsdl-year-9999", "obsdl", ["9999/1/15 6:00:00,-7.9,8,1,66,0,8,1"], "end", True,
     [("rejected", "year 9999 is outside the years read (1678-2261)")]),
    ("obsdl-out-of-order", "obsdl", ["2021/1/14 23:00:00,-7.1,8,1,62,0,8,1"], "end", True,
     [("flag", "out_of_order")]),
    ("obsdl-duplicate", "obsdl", ["2021/1/15 5:00:00,-7.9,8,1,66,0,8,1"], "end", True,
     [("rejected", "duplicate of line 10")]),
    ("obsdl-conflicting-duplicate", "obsdl", ["2021/1/15 5:00:00,-3.0,8,1,66,0,8,1"],
     "end", True, [("rejected", "conflicts with line 10"),
                   ("flag", "duplicate_conflict")]),
    ("obsdl-unreadable-stamp", "obsdl", ["yesterday,-7.9,8,1,66,0,8,1"], "end", True,
     [("rejected", "bad date 'yesterday'")]),
    ("obsdl-impossible-date", "obsdl", ["2021/2/30 6:00:00,-7.9,8,1,66,0,8,1"], "end",
     True, [("rejected", "bad date '2021/2/30 6:00:00': day is out of range")]),
    ("obsdl-hour-25", "obsdl", ["2021/1/15 25:00:00,-7.9,8,1,66,0,8,1"], "end", True,
     [("rejected", "hour 25")]),
    ("obsdl-short-row", "obsdl", [f"{H6},-7.9"], "start", True,
     [("rejected", "expected 8 fields, found 2")]),
    ("obsdl-long-row", "obsdl", [f"{H6},-7.9,8,1,66,0,8,1,9,9"], "end", True,
     [("rejected", "expected 8 fields, found 10")]),
    ("obsdl-last-line-cut-in-a-value", "obsdl", [f"{H6},-7.9,8,1,6"], "end", False,
     [("rejected", "expected 8 fields, found 5" + CUT)]),
    ("obsdl-last-line-cut-at-a-separator", "obsdl", [f"{H6},-7.9,8,1,66,0,8,"], "end",
     False, [("flag", "unterminated_line")]),
    ("obsdl-last-line-without-line-end", "obsdl", [f"{H6},-7.9,8,1,66,0,8,1"], "end",
     False, [("flag", "unterminated_line"), ("value", "snow_depth_cm", 66.0)]),
    ("obsdl-quality-insufficient", "obsdl", [f"{H6},-7.9,4,1,66,0,8,1"], "end", True,
     [("flag", "jma_insufficient:air_temp_c"), ("value", "air_temp_c", -7.9)]),
    ("obsdl-quality-doubtful", "obsdl", [f"{H6},-7.9,8,1,66,0,2,1"], "end", True,
     [("flag", "jma_doubtful:snow_depth_cm")]),
    ("obsdl-quality-missing", "obsdl", [f"{H6},-7.9,1,1,66,0,8,1"], "end", True,
     [("value", "air_temp_c", NAN), ("value", "snow_depth_cm", 66.0), ("unflagged",)]),
    ("obsdl-quality-unknown", "obsdl", [f"{H6},-7.9,9,1,66,0,8,1"], "end", True,
     [("flag", "jma_quality_unknown:air_temp_c")]),
    ("obsdl-quality-not-a-code", "obsdl", [f"{H6},-7.9,A,1,66,0,8,1"], "end", True,
     [("rejected", "code 'A' is not an integer")]),
    ("obsdl-homogeneity-break", "obsdl", [f"{H6},-7.9,8,2,66,0,8,1"], "end", True,
     [("flag", "jma_homogeneity_break:air_temp_c")]),
    ("obsdl-no-phenomenon-empty-depth", "obsdl", [f"{H6},-7.9,8,1,,1,8,1"], "end", True,
     [("value", "snow_depth_cm", 0.0)]),
    # --- JMA obsdl, "as on the web page" layout (web-format.csv) -------------------
    ("web-quasi-normal-paren", "obsdl-web", [f"{W6},-7.9 ),66"], "end", True,
     [("value", "air_temp_c", -7.9), ("unflagged",)]),
    ("web-insufficient-bracket", "obsdl-web", [f"{W6},-7.9],66"], "end", True,
     [("flag", "jma_insufficient:air_temp_c"), ("value", "air_temp_c", -7.9)]),
    ("web-doubtful-hash", "obsdl-web", [f"{W6},#,66"], "end", True,
     [("flag", "jma_doubtful:air_temp_c"), ("value", "air_temp_c", NAN)]),
    ("web-missing-slashes", "obsdl-web", [f"{W6},///,66"], "end", True,
     [("value", "air_temp_c", NAN), ("value", "snow_depth_cm", 66.0), ("unflagged",)]),
    ("web-missing-cross", "obsdl-web", [f"{W6},×,66"], "end", True,
     [("value", "air_temp_c", NAN), ("value", "snow_depth_cm", 66.0), ("unflagged",)]),
    ("web-no-phenomenon-depth", "obsdl-web", [f"{W6},-7.9,--"], "end", True,
     [("value", "snow_depth_cm", 0.0)]),
    ("web-no-phenomenon-temperature", "obsdl-web", [f"{W6},--,66"], "end", True,
     [("rejected", "not a number: '--'")]),
    ("web-last-line-without-line-end", "obsdl-web", [f"{W6},-7.9,66"], "end", False,
     [("flag", "unterminated_line")]),
    # --- JMA obsdl, date split over four columns (split-date.csv) -----------------
    ("split-month-13", "obsdl-split", ["2021,13,15,6,-7.9,8,66,0,8"], "end", True,
     [("rejected", "bad date '2021,13,15,6': month must be in 1..12")]),
    ("split-hour-25", "obsdl-split", ["2021,1,15,25,-7.9,8,66,0,8"], "end", True,
     [("rejected", "hour 25")]),
    ("split-out-of-order", "obsdl-split", ["2021,1,14,24,-6.8,8,64,0,8"], "end", True,
     [("flag", "out_of_order")]),
    # --- JMA obsdl, daily values (daily.csv) ---------------------------------------
    ("daily-quality-insufficient", "obsdl-daily", [f"{D15},-6.3,4,67,0,8"], "end", True,
     [("flag", "jma_insufficient:air_temp_mean_c")]),
    ("daily-impossible-depth", "obsdl-daily", [f"{D15},-6.3,8,99999,0,8"], "end", True,
     [("flag", "range:snow_depth_cm")]),
    ("daily-future", "obsdl-daily", ["2099/1/15,-6.3,8,67,0,8"], "end", True,
     [("flag", "future")]),
    ("daily-out-of-order", "obsdl-daily", ["2021/1/9,-6.0,8,60,0,8"], "end", True,
     [("flag", "out_of_order")]),
    ("daily-conflicting-duplicate", "obsdl-daily", ["2021/1/14,-1.0,8,64,0,8"], "end",
     True, [("rejected", "conflicts with line"), ("flag", "duplicate_conflict")]),
    ("daily-last-line-without-line-end", "obsdl-daily", [f"{D15},-6.3,8,67,0,8"], "end",
     False, [("flag", "unterminated_line")]),
    # --- JMA etrn scraped daily table (Sapporo, January 2020) ----------------------
    ("etrn-non-numeric", "etrn", [real("7", 平均気温="x")], "end", True,
     [("rejected", "column air_temp_mean_c: unreadable value 'x'")]),
    ("etrn-nan-and-inf-text", "etrn", [real("7", 平均気温="nan"), real("8", 最高気温="inf")],
     "end", True, [("rejected", "column air_temp_mean_c: unreadable value 'nan'"),
                   ("rejected", "column air_temp_max_c: unreadable value 'inf'")]),
    ("etrn-impossible-temperature", "etrn", [real("7", 最高気温="80.0")], "end",
     True, [("flag", "range:air_temp_max_c")]),
    ("etrn-unreadable-day", "etrn", [real("7", c0="7th")], "end", True,
     [("rejected", "day '7th' is not in 1..31")]),
    ("etrn-out-of-order", "etrn", [real("1")], "end", True,
     [("flag", "out_of_order")]),
    ("etrn-duplicate", "etrn", [real("6")], "end", True,
     [("rejected", "duplicate of line 6")]),
    ("etrn-conflicting-duplicate", "etrn", [real("6", 平均気温="-9.9")], "end",
     True, [("rejected", "conflicts with line 6"), ("flag", "duplicate_conflict")]),
    ("etrn-short-row", "etrn", ["7,1010.0"], "start", True,
     [("rejected", "expected 21 columns, got 2")]),
    ("etrn-long-row", "etrn", [real("7", c21="extra")], "end", True,
     [("rejected", "expected 21 columns, got 22")]),
    ("etrn-last-line-cut-in-a-value", "etrn", [real("7", c20="雪")], "end", False,
     [("flag", "unterminated_line")]),
    ("etrn-last-line-cut-at-a-separator", "etrn", [real("7", c20=None)], "end",
     False, [("rejected", "expected 21 columns, got 20" + CUT)]),
    ("etrn-last-line-without-line-end", "etrn", [real("7")], "end", False,
     [("flag", "unterminated_line"), ("value", "air_temp_mean_c", -0.9)]),
    ("etrn-insufficient-bracket", "etrn", [real("7", **{"降雪合計 (cm)": "0.3 ]"})],
     "end", True, [("flag", "jma_insufficient:snowfall_cm"),
                   ("value", "snowfall_cm", 0.3)]),
    ("etrn-quasi-normal-paren", "etrn", [real("7", **{"降雪合計 (cm)": "4 )"})],
     "end", True, [("value", "snowfall_cm", 4.0), ("unflagged",)]),
    ("etrn-no-phenomenon-snowfall", "etrn", [real("7", **{"降雪合計 (cm)": "--"})],
     "end", True, [("value", "snowfall_cm", 0.0)]),
    ("etrn-no-phenomenon-temperature", "etrn", [real("7", 最低気温="--")], "end",
     True, [("rejected", "column air_temp_min_c: unreadable value '--'")]),
    ("etrn-missing-cross", "etrn", [real("7", 平均気温="×")], "end", True,
     [("value", "air_temp_mean_c", NAN), ("value", "air_temp_max_c", 1.0), ("unflagged",)]),
    ("etrn-missing-slashes", "etrn", [real("7", 最深積雪="///")], "end", True,
     [("value", "snow_depth_cm", NAN)]),
    ("etrn-doubtful-hash", "etrn", [real("7", 最深積雪="#")], "end", True,
     [("flag", "jma_doubtful:snow_depth_cm"), ("value", "snow_depth_cm", NAN)]),
    ("etrn-period-star", "etrn", [real("7", 最高気温="1.0 *")], "end", True,
     [("rejected", "unreadable value '1.0 *'")]),
    # --- NOAA GHCN-Daily long extract (MSP, renamed header) ------------------------
    ("ghcn-non-numeric", "ghcn", [f"{G7},TMAX,x,,,W,2400"], "end", True,
     [("rejected", "value 'x' is not an integer")]),
    ("ghcn-nan-and-inf-text", "ghcn", [f"{G7},TMAX,nan,,,W,2400", "20140108,TMIN,inf,,,W,"],
     "end", True, [("rejected", "value 'nan' is not an integer"),
                   ("rejected", "value 'inf' is not an integer")]),
    ("ghcn-impossible-temperature", "ghcn", [f"{G7},TMAX,800,,,W,2400"], "end", True,
     [("flag", "range:air_temp_max_c"), ("value", "air_temp_max_c", 80.0)]),
    ("ghcn-future", "ghcn", ["20990107,TMAX,-149,,,W,2400"], "end", True,
     [("flag", "future")]),
    # A year datetime64[ns] cannot hold refused the whole file (bug).
    ("ghcn-year-2999", "ghcn", ["29990107,TMAX,-149,,,W,2400"], "end", True,
     [("rejected", "date '29990107': year 2999 is outside the years read")]),
    ("ghcn-out-of-order", "ghcn", ["20140101,TMAX,-171,,,W,2400"], "end", True,
     [("flag", "out_of_order")]),
    ("ghcn-duplicate", "ghcn", ["20140106,TMAX,-243,,,W,2400"], "end", True,
     [("rejected", "second TMAX for USW00014922 on 2014-01-06")]),
    ("ghcn-conflicting-duplicate", "ghcn", ["20140106,TMAX,-100,,,W,2400"], "end", True,
     [("rejected", "second TMAX for USW00014922 on 2014-01-06"),
      ("flag", "duplicate_conflict")]),
    ("ghcn-unreadable-date", "ghcn", ["2014-01-07,TMAX,-149,,,W,2400"], "end", True,
     [("rejected", "date '2014-01-07' is not YYYYMMDD")]),
    ("ghcn-short-row", "ghcn", [f"{G7},TMAX,-149"], "start", True,
     [("rejected", "expected 7 fields, got 3")]),
    ("ghcn-long-row", "ghcn", [f"{G7},TMAX,-149,,,W,2400,9,9"], "end", True,
     [("rejected", "expected 7 fields, got 9")]),
    ("ghcn-last-line-cut-in-a-value", "ghcn", [f"{G7},TMAX,-149,,,W,24"], "end", False,
     [("flag", "unterminated_line")]),
    ("ghcn-last-line-cut-at-a-separator", "ghcn", [f"{G7},TMAX,-149,"], "end", False,
     [("rejected", "expected 7 fields, got 4" + CUT)]),
    ("ghcn-last-line-without-line-end", "ghcn", [f"{G7},TMAX,-149,,,W,2400"], "end",
     False, [("flag", "unterminated_line"), ("value", "air_temp_max_c", -14.9)]),
    ("ghcn-missing-9999", "ghcn", [f"{G7},TMAX,-9999,,,W,2400", f"{G7},TMIN,-260,,,W,2400"],
     "end", True, [("value", "air_temp_max_c", NAN), ("value", "air_temp_min_c", -26.0)],
     1),
    ("ghcn-qflag", "ghcn", [f"{G7},TMAX,-149,,I,W,2400"], "end", True,
     [("flag", "ghcn_qflag_I:air_temp_max_c"), ("value", "air_temp_max_c", -14.9)]),
    ("ghcn-mflag-trace", "ghcn", [f"{G7},SNOW,3,T,,W,"], "end", True,
     [("flag", "ghcn_trace:snowfall_cm"), ("value", "snowfall_cm", 0.0)]),
    ("ghcn-sflag", "ghcn", [f"{G7},SNWD,150,,,X,"], "end", True,
     [("value", "snow_depth_cm", 15.0), ("unflagged",)]),
    # --- Sukayu daily table (tab-separated) ----------------------------------------
    ("sukayu-non-numeric", "sukayu", [real("2016-01-25", temp_avg="x")], "end",
     True, [("rejected", "temp_avg 'x' is not a number")]),
    ("sukayu-nan-and-inf-text", "sukayu",
     [real("2016-01-25", temp_low="nan"), real("2016-01-26", snowfall="inf")], "end",
     True, [("rejected", "temp_low 'nan' is not a number"),
            ("rejected", "snowfall 'inf' is not a number")]),
    ("sukayu-impossible-temperature", "sukayu",
     [real("2016-01-25", temp_hgh="80.0")], "end", True,
     [("flag", "range:air_temp_max_c")]),
    ("sukayu-future", "sukayu",
     [real("2016-01-25", obs_date="2099-01-25T23:59:59+09:00")], "end", True,
     [("flag", "future")]),
    # A year datetime64[ns] cannot hold refused the whole file (bug).
    ("sukayu-year-2999", "sukayu",
     [real("2016-01-25", obs_date="2999-01-25T23:59:59+09:00")], "end", True,
     [("rejected", "obs_date '2999-01-25': year 2999 is outside the years read")]),
    ("sukayu-out-of-order", "sukayu", [real("2016-01-19")], "end", True,
     [("flag", "out_of_order")]),
    ("sukayu-duplicate", "sukayu", [real("2016-01-24")], "end", True,
     [("rejected", "duplicate of line 6")]),
    ("sukayu-conflicting-duplicate", "sukayu",
     [real("2016-01-24", temp_avg="-1.0")], "end", True,
     [("rejected", "conflicts with line 6"), ("flag", "duplicate_conflict")]),
    ("sukayu-unreadable-date", "sukayu", [real("2016-01-25", obs_date="soon")],
     "end", True, [("rejected", "obs_date 'soon' is not YYYY-MM-DDThh:mm:ss+hh:mm")]),
    ("sukayu-short-row", "sukayu", ["14380\t2016-01-25T23:59:59+09:00\t1453733999"],
     "start", True, [("rejected", "expected 28 fields, got 3")]),
    ("sukayu-long-row", "sukayu", [real("2016-01-25", c28="9")], "end", True,
     [("rejected", "expected 28 fields, got 29")]),
    ("sukayu-no-phenomenon-mark", "sukayu", [real("2016-01-25", snowfall="--")],
     "end", True, [("rejected", "snowfall '--' is not a number")]),
    ("sukayu-last-line-cut-in-a-value", "sukayu",
     [real("2016-01-25", hum_min="7")], "end", False,
     [("flag", "unterminated_line")]),
    ("sukayu-last-line-cut-at-a-separator", "sukayu",
     [real("2016-01-25", hum_min=None)], "end", False,
     [("rejected", "expected 28 fields, got 27" + CUT)]),
    ("sukayu-last-line-without-line-end", "sukayu", [real("2016-01-25")], "end",
     False, [("flag", "unterminated_line"), ("value", "snow_depth_cm", 256.0)]),
]


@dataclasses.dataclass
class Source:
    """The real file's header and data lines (decoded, without line ends)."""

    header_lines: list
    columns: list
    data: list


_SOURCES = {}


def source(shared_data, spec):
    """The real file of ``spec``, read once per session."""
    if spec.source not in _SOURCES:
        raw = (shared_data / spec.source).read_bytes().decode(spec.encoding)
        lines = raw.replace("\r\n", "\n").split("\n")
        head = lines[:spec.header]
        names = head[-1].split(spec.separator) if spec.header == 1 else []
        _SOURCES[spec.source] = Source(head, names, lines[spec.header:])
    return _SOURCES[spec.source]


def fault_line(spec, src, item):
    """A literal fault line, or a real line with cells replaced (None drops a cell)."""
    if isinstance(item, str):
        return item
    _, key, cells = item
    # The day (etrn) is the first field; Sukayu's obs_date the second, after the index.
    if spec is SPECS["sukayu"]:
        line = next(text for text in src.data
                    if text.split(spec.separator)[1:2] == [f"{key}T23:59:59+09:00"])
    else:
        line = next(text for text in src.data if text.split(spec.separator)[0] == key)
    fields = line.split(spec.separator)
    for name, text in cells.items():
        index = int(name[1:]) if re.fullmatch(r"c\d+", name) else src.columns.index(name)
        if index == len(fields):
            fields.append(text)
        else:
            fields[index] = text
    return spec.separator.join(field for field in fields if field is not None)


def expected_records(spec, src, lines):
    """Key -> {column: value} of the records of the good lines, from the real text."""
    records = {}
    for line in lines:
        fields = line.split(spec.separator)
        records.setdefault(spec.key(fields), []).append(fields)
    return {key: {column: read(src.columns, rows) for column, read in spec.columns.items()}
            for key, rows in records.items()}


def stored(db, spec, run):
    """What one ingest run stored: key -> (values by column, flags) of its rows, and
    its rejection reasons (one connection: opening one costs more than the reads)."""
    key = "observed_at" if spec.table == "weather_hourly_obs" else "local_date"
    columns = list(spec.columns)
    with store.reader(db) as con:
        rows = con.execute(f"SELECT {key}, {', '.join(columns)}, qc_flags "
                           f"FROM {spec.table} WHERE ingest_run_id = ?", [run]).fetchall()
        reasons = [reason for (reason,) in con.execute(
            "SELECT reason FROM rejected_inputs WHERE ingest_run_id = ? ORDER BY line",
            [run]).fetchall()]
    out = {}
    for row in rows:
        when = row[0]
        when = pd.Timestamp(when).tz_convert("UTC") if key == "observed_at" else when
        out[when] = ({c: (NAN if v is None else v) for c, v in zip(columns, row[1:-1])},
                     list(row[-1]))
    return out, reasons


def write_slice(tmp_path, spec, src, good, fault, placed, terminated):
    """The slice of one case in tmp, in the real file's encoding and line ends."""
    rows = fault + good if placed == "start" else good + fault
    text = spec.newline.join(src.header_lines + rows) + (spec.newline if terminated else "")
    path = tmp_path / spec.name
    path.write_bytes(text.encode(spec.encoding))
    return path


def same(a, b):
    """Equal values, NaN equal to NaN (a NULL read back)."""
    return (math.isnan(a) and math.isnan(b)) if math.isnan(b) else a == pytest.approx(b)


@pytest.fixture(scope="module")
def history(tmp_path_factory):
    """(data home, database, known sites) shared by this module's cases: each case
    reads back only its own run's rows (a fresh database per case costs most of an
    ingest)."""
    home = tmp_path_factory.mktemp("reader-rows") / "home"
    home.mkdir()
    return home, home / "history.duckdb", sites.list_sites(home)


def key_of(spec, line):
    """The record key of a data line, None when it cannot be read."""
    try:
        return spec.key(line.split(spec.separator))
    except (ValueError, IndexError, AttributeError):
        return None


def ingest_slice(history, tmp_path, shared_data, fmt, fault, placed="end",
                 terminated=True):
    """Write and ingest one case: (spec, expected good records, fault lines, report,
    stored reasons, stored rows)."""
    spec = SPECS[fmt]
    src = source(shared_data, spec)
    good = [line for line in src.data if spec.good.fullmatch(line)]
    records = expected_records(spec, src, good)
    assert len(records) == 5, f"the slice of {spec.source} changed"
    fault = [fault_line(spec, src, item) for item in fault]
    path = write_slice(tmp_path, spec, src, good, fault, placed, terminated)
    report = ingest(history, "weather", path)
    assert report.error == "", report.error
    rows, reasons = stored(history[1], spec, report.ingest_run_id)
    return spec, records, fault, report, reasons, rows


def assert_good_records_loaded(records, rows):
    """Every good record stored with the real file's values, in canonical units."""
    for key, values in records.items():
        assert key in rows, (key, sorted(rows))
        for column, value in values.items():
            assert same(rows[key][0][column], value), (key, column, rows[key][0], value)


@pytest.mark.parametrize("name, fmt, fault, placed, terminated, expected, records",
                         [case + (None,) * (7 - len(case)) for case in CASES],
                         ids=[case[0] for case in CASES])
def test_a_bad_row_of_a_real_format_is_accounted_for(history, tmp_path, shared_data, name,
                                                      fmt, fault, placed, terminated,
                                                      expected, records):
    """Reason, flag or the marker's value; the real rows load as written; counts add up."""
    spec, good, fault, report, reasons, rows = ingest_slice(
        history, tmp_path, shared_data, fmt, fault, placed, terminated)
    # Each fault line is one record, unless the case says (GHCN lines of one date).
    assert_counts(report, len(good) + (records or len(fault)))
    assert len(reasons) == report.rejected
    assert all(reason.strip() and "\n" not in reason for reason in reasons), reasons
    # Only a rejection on a last line without a line end says the line may be cut.
    assert not terminated or not any(CUT in reason for reason in reasons), reasons
    assert sum(1 for _, flags in rows.values() if flags) == report.flagged
    assert_good_records_loaded(good, rows)
    fault_keys = {key_of(spec, line) for line in fault} - {None}
    fault_rows = [rows[key] for key in fault_keys - set(good) if key in rows]
    touched = [rows[key] for key in fault_keys if key in rows]
    for outcome, *what in expected:
        if outcome == "rejected":
            assert any(what[0] in reason for reason in reasons), reasons
        elif outcome == "flag":
            assert any(what[0] in flags for _, flags in touched), (what[0], touched)
        elif outcome == "unflagged":
            assert len(fault_rows) == 1 and fault_rows[0][1] == [], fault_rows
        else:
            column, value = what
            assert len(fault_rows) == 1, fault_rows
            assert same(fault_rows[0][0][column], value), (column, fault_rows[0][0])


def test_a_ghcn_long_file_cut_after_a_dates_first_lines_flags_that_date(
        history, tmp_path, shared_data):
    """GHCN long: cut after 6 January's SNOW line, that date (its line: TMAX) is flagged."""
    spec = SPECS["ghcn"]
    src = source(shared_data, spec)
    good = [line for line in src.data if spec.good.fullmatch(line)]
    last = next(i for i, line in enumerate(good) if line.startswith("20140106,SNOW,"))
    path = tmp_path / spec.name
    # No line end after SNOW: the date's SNWD line may never have arrived.
    path.write_text("\n".join(src.header_lines + good[:last + 1]), encoding="ascii")
    report = ingest(history, "weather", path)
    rows, _ = stored(history[1], spec, report.ingest_run_id)
    assert_counts(report, 5)
    assert report.rejected == 0
    assert report.flagged == sum(1 for _, flags in rows.values() if flags)
    sixth = rows[datetime.date(2014, 1, 6)]
    assert sixth[1] == ["ghcn_trace:snowfall_cm", "unterminated_line"]
    assert math.isnan(sixth[0]["snow_depth_cm"]) and sixth[0]["air_temp_max_c"] == -24.3
    records = expected_records(spec, src, good)
    del records[datetime.date(2014, 1, 6)]
    assert_good_records_loaded(records, rows)


def dly_line(element, values):
    """A .dly record of MSP, January 2014: values by day [tenths of °C or mm]."""
    days = "".join(f"{values.get(day, -9999):>5}   " for day in range(1, 32))
    return f"USW00014922201401{element}{days}".rstrip()


def test_a_dly_value_cut_on_the_last_line_flags_its_day(history, tmp_path, shared_data):
    """GHCN .dly: SNWD of the 31st cut ("410" -> "41") is flagged, not loaded as clean."""
    by_element = {}
    for line in source(shared_data, SPECS["ghcn"]).data:
        fields = line.split(",")
        if fields[0].startswith("201401") and fields[1] in ("TMAX", "SNWD"):
            by_element.setdefault(fields[1], {})[int(fields[0][6:])] = int(fields[2])
    assert by_element["SNWD"][31] == 410
    text = "\n".join(dly_line(element, by_element[element]) for element in ("TMAX", "SNWD"))
    path = tmp_path / "USW00014922.dly"
    path.write_text(text[:-1], encoding="ascii")  # cut inside day 31's value
    report = ingest(history, "weather", path)
    assert report.format == "ghcn-dly"
    assert_counts(report, 31)
    with store.reader(history[1]) as con:
        rows = dict((day, (depth, list(flags))) for day, depth, flags in con.execute(
            "SELECT local_date, snow_depth_cm, qc_flags FROM weather_daily_obs "
            "WHERE ingest_run_id = ?", [report.ingest_run_id]).fetchall())
    assert rows[datetime.date(2014, 1, 31)][1] == ["unterminated_line"]
    assert rows[datetime.date(2014, 1, 30)][0] == by_element["SNWD"][30] / 10


ONAHAMA = "weather/jma_etrn_scraped/福島県小名浜2020_1_4.csv"


def onahama(shared_data):
    """The lines of the hourly etrn table of Onahama, 4 January 2020, and its mean [°C]
    (the 24 hours' mean, JMA's daily mean), from the real text."""
    lines = (shared_data / ONAHAMA).read_text(encoding="utf-8").split("\n")[:25]
    column = lines[0].split(",").index("気温")
    return lines, sum(float(line.split(",")[column]) for line in lines[1:]) / 24


@pytest.mark.parametrize("edit, terminated, rejected, flags, mean", [
    ("none", True, [], [], "real"),
    # Hour 24's last cell cut (20.0 -> 20.): the day is made of it, so it is flagged.
    ("cut-last-value", False, [], ["unterminated_line"], "real"),
    # Hour 12 unreadable: rejected, and the day has no mean of 23 hours.
    ("bad-hour", True, ["column air_temp_mean_c: unreadable value 'warm'"], [], None),
    ("hour-25", True, ["hour '25' is not in 1..24"], [], "real"),
    ("hour-twice", True, ["hour 24 already given"], [], "real"),
], ids=["as-is", "cut-last-value", "bad-hour", "hour-25", "hour-twice"])
def test_a_bad_hour_of_an_etrn_hourly_table(history, tmp_path, shared_data, edit,
                                            terminated, rejected, flags, mean):
    """etrn hourly: one day of 24 lines; a bad hour is rejected and never averaged in."""
    lines, real_mean = onahama(shared_data)
    column = lines[0].split(",").index("気温")
    if edit == "cut-last-value":
        lines[-1] = lines[-1][:-1]
    elif edit == "bad-hour":
        cells = lines[12].split(",")
        cells[column] = "warm"
        lines[12] = ",".join(cells)
    elif edit == "hour-25":
        lines.append("25" + lines[-1][2:])
    elif edit == "hour-twice":
        lines.append(lines[-1])
    path = tmp_path / ONAHAMA.rsplit("/", 1)[1]
    path.write_text("\n".join(lines) + ("\n" if terminated else ""), encoding="utf-8")
    report = ingest(history, "weather", path)
    # Records in: the day, and each line not taken into it.
    assert_counts(report, 1 + len(rejected))
    assert [reason for _, reason in stored_reasons(history[1], path)] == rejected
    with store.reader(history[1]) as con:
        (day, stored_mean, stored_flags), = con.execute(
            "SELECT local_date, air_temp_mean_c, qc_flags FROM weather_daily_obs "
            "WHERE ingest_run_id = ?", [report.ingest_run_id]).fetchall()
    assert day == datetime.date(2020, 1, 4)
    assert list(stored_flags) == flags
    if mean is None:
        assert stored_mean is None
    else:
        assert stored_mean == pytest.approx(real_mean)


def test_an_etrn_table_of_a_year_out_of_range_is_refused_with_its_reason(
        history, tmp_path, shared_data):
    """etrn: year 2999 in the file name refuses the file with a clear one-line reason."""
    path = tmp_path / "石狩地方札幌2999_1.csv"
    path.write_bytes((shared_data / SPECS["etrn"].source).read_bytes())
    report = ingest(history, "weather", path)
    assert report.rejected == 1 and report.accepted == report.flagged == 0
    (line, reason), = stored_reasons(history[1], path)
    assert line is None and "\n" not in reason
    assert reason == (f"{path}: year 2999 is outside the years read (1678-2261), in the "
                      "file name")


def test_an_etrn_table_of_a_future_month_is_flagged_future(history, tmp_path, shared_data):
    """etrn: the month comes from the file name; a month to come flags every day."""
    spec = SPECS["etrn"]
    text = (shared_data / spec.source).read_text(encoding="utf-8")
    path = tmp_path / "石狩地方札幌2099_1.csv"
    path.write_text(text, encoding="utf-8")
    report = ingest(history, "weather", path)
    days = len([line for line in text.split("\n")[1:] if line.strip()])
    assert report.flagged == days == 31 and report.accepted == report.rejected == 0
    with store.reader(history[1]) as con:
        flags = con.execute("SELECT qc_flags FROM weather_daily_obs "
                            "WHERE ingest_run_id = ?", [report.ingest_run_id]).fetchall()
    assert all("future" in list(row) for (row,) in flags)


MULTI = "weather/jma_obsdl/multi-stn.csv"
# Cells of each station's values on a multi-stn.csv line (temperature, depth).
MULTI_CELLS = {"旭川": (1, 3), "札幌": (6, 8)}
M6 = "2021/3/10 6:00:00"
BAD_DATE = "bad date '2021/3/40 6:00:00': day is out of range for month"


@pytest.mark.parametrize("fault, terminated, reasons, loaded", [
    # 札幌's depth unreadable: its record is rejected, 旭川's record of the line loads.
    (f"{M6},1.5,8,72,0,8,1.9,8,4x7,0,8", True,
     ["札幌 積雪(cm): not a number: '4x7'"], {"旭川": (1.5, 72.0, [])}),
    ("2021/3/40 6:00:00,1.5,8,72,0,8,1.9,8,47,0,8", True,
     [f"旭川: {BAD_DATE}", f"札幌: {BAD_DATE}"], {}),
    (f"{M6},1.5,8,72,0,8,1.9", False,
     [f"旭川: expected 11 fields, found 7{CUT}", f"札幌: expected 11 fields, found 7{CUT}"],
     {}),
    (f"{M6},1.5,8,72,0,8,1.9,8,4x7,0,8", False,
     [f"札幌 積雪(cm): not a number: '4x7'{CUT}"],
     {"旭川": (1.5, 72.0, ["unterminated_line"])}),
], ids=["one-station-cell", "bad-date", "cut-short", "cut-with-one-station-cell"])
def test_a_bad_record_of_a_multi_station_line_is_that_stations_record(
        env, tmp_path, shared_data, fault, terminated, reasons, loaded):
    """multi-stn.csv: a line holds a record per station; each is rejected on its own."""
    home, db, _ = env
    sites.add_site(home, "asahikawa", "Asia/Tokyo")
    config = home / "sites" / "asahikawa.toml"
    config.write_text(config.read_text().replace("names = []", 'names = ["旭川"]'))
    known = sites.list_sites(home)
    lines = (shared_data / MULTI).read_bytes().decode("cp932").split("\r\n")
    good = [line for line in lines if re.fullmatch(r"2021/3/10 [1-5]:00:00,.*", line)]
    path = tmp_path / "multi-stn.csv"
    path.write_bytes(("\r\n".join(lines[:5] + good + [fault])
                      + ("\r\n" if terminated else "")).encode("cp932"))
    report = ingest((home, db, known), "weather", path)
    # Records in: one per station and line.
    assert_counts(report, 2 * (len(good) + 1))
    assert [reason for _, reason in stored_reasons(db, path)] == reasons
    with store.reader(db) as con:
        rows = {(site, pd.Timestamp(when).tz_convert("UTC")): (temp, depth, list(flags))
                for site, when, temp, depth, flags in con.execute(
                    "SELECT site_id, observed_at, air_temp_c, snow_depth_cm, qc_flags "
                    "FROM weather_hourly_obs WHERE ingest_run_id = ?",
                    [report.ingest_run_id]).fetchall()}
    site_of = {"旭川": "asahikawa", "札幌": "sapporo-tollgate"}
    expected = {}
    for line in good:
        cells = line.split(",")
        for station, (temp, depth) in MULTI_CELLS.items():
            expected[(site_of[station], jst(cells[0], HOURLY_STAMP))] = (
                number(cells[temp]), number(cells[depth]), [])
    for station, values in loaded.items():
        expected[(site_of[station], jst(M6, HOURLY_STAMP))] = values
    assert rows == expected
    assert report.flagged == sum(1 for *_, flags in rows.values() if flags)
