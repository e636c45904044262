"""Fault injection, row level: one bad row (or a few) among good ones.

Each case writes a canonical weather or traffic CSV of five good hours plus the
fault, ingests it through ``ingest_path`` and checks the fault's stored reason (a
``rejected_inputs`` row or a QC flag), that the five good hours loaded with their
values, and that rows in = accepted + flagged + rejected.
"""

import pytest

from corrugation.pipeline import store

from faultkit import assert_counts, ingest, stored_reasons

WEATHER_HEADER = "observed_at,air_temp_c,snow_depth_cm,snowfall_cm"
TRAFFIC_HEADER = "hour_start,vehicles"
GOOD = {
    "weather": [f"2016-01-19T{h:02d}:00:00+09:00,-1.{h},6{h},0.5" for h in range(1, 6)],
    "traffic": [f"2016-01-19T{h:02d}:00:00+09:00,{100 + 7 * h}" for h in range(1, 6)],
}
HOUR6 = "2016-01-19T06:00:00+09:00"

# (id, kind, fault lines, placed "end" or "start", file ends with a line end,
#  expected: list of ("rejected", text in the stored reason) or ("flag", QC flag))
CASES = [
    ("weather-non-numeric", "weather", [f"{HOUR6},x,60,0"], "end", True,
     [("rejected", "air_temp_c: not a number 'x'")]),
    ("weather-nan-text", "weather", [f"{HOUR6},nan,60,0"], "end", True,
     [("rejected", "not a number 'nan'")]),
    ("weather-infinite", "weather", [f"{HOUR6},inf,60,0"], "end", True,
     [("flag", "range:air_temp_c")]),
    ("weather-impossible-temperature", "weather", [f"{HOUR6},80,60,0"], "end", True,
     [("flag", "range:air_temp_c")]),
    ("weather-negative-snow-depth", "weather", [f"{HOUR6},-1,-5,0"], "end", True,
     [("flag", "range:snow_depth_cm")]),
    ("weather-impossible-snowfall", "weather", [f"{HOUR6},-1,66,500"], "end", True,
     [("flag", "range:snowfall_cm")]),
    ("weather-future", "weather", ["2099-01-19T06:00:00+09:00,-1,60,0"], "end", True,
     [("flag", "future")]),
    ("weather-year-out-of-range", "weather",
     ["2999-01-19T06:00:00+09:00,-1,60,0", "0001-01-19T07:00:00,-1,60,0"], "end", True,
     [("rejected", "observed_at '2999-01-19T06:00:00+09:00': year 2999 is outside the "
                   "years read (1678-2261)"),
      ("rejected", "observed_at '0001-01-19T07:00:00': year 1 is outside")]),
    ("weather-out-of-order", "weather", ["2016-01-18T06:00:00+09:00,-1,60,0"], "end", True,
     [("flag", "out_of_order")]),
    ("weather-duplicate", "weather", [GOOD["weather"][-1]], "end", True,
     [("rejected", "duplicate of line 6")]),
    ("weather-conflicting-duplicate", "weather", ["2016-01-19T05:00:00+09:00,-3,60,0"],
     "end", True, [("flag", "duplicate_conflict"), ("rejected", "conflicts with line 6")]),
    ("weather-unreadable-time", "weather", ["yesterday,-1,60,0"], "end", True,
     [("rejected", "unreadable observed_at 'yesterday'")]),
    ("weather-off-the-hour", "weather", ["2016-01-19T06:30:00+09:00,-1,60,0"], "end", True,
     [("rejected", "not on the whole hour")]),
    ("weather-short-row", "weather", ["2016-01-19T00:00:00+09:00,-1"], "start", True,
     [("rejected", "expected 4 fields, got 2")]),
    ("weather-long-row", "weather", [f"{HOUR6},-1,60,0,7,8"], "end", True,
     [("rejected", "expected 4 fields, got 6")]),
    ("weather-truncated-last-line-at-a-comma", "weather", [f"{HOUR6},-1.2"], "end", False,
     [("rejected", "expected 4 fields, got 2 (the last line has no line end")]),
    ("weather-truncated-last-line-in-a-value", "weather", [f"{HOUR6},-1.2,66,0."], "end",
     False, [("flag", "unterminated_line")]),
    ("weather-truncated-last-line-in-the-time", "weather", ["2016-01-19T06:0"], "end",
     False, [("rejected", "expected 4 fields, got 1")]),
    ("traffic-non-numeric", "traffic", [f"{HOUR6},lots"], "end", True,
     [("rejected", "vehicle count 'lots' is not a finite number")]),
    ("traffic-infinite", "traffic", [f"{HOUR6},inf"], "end", True,
     [("rejected", "is not a finite number")]),
    ("traffic-negative", "traffic", [f"{HOUR6},-5"], "end", True,
     [("rejected", "negative vehicle count -5")]),
    ("traffic-impossible-count", "traffic", [f"{HOUR6},99999999"], "end", True,
     [("flag", "range:vehicles")]),
    ("traffic-future", "traffic", ["2099-01-19T06:00:00+09:00,100"], "end", True,
     [("flag", "future")]),
    ("traffic-year-out-of-range", "traffic",
     ["2999-01-19T06:00:00+09:00,100", "2999-01-19 07:00:00,100"], "end", True,
     [("rejected", "time '2999-01-19T06:00:00+09:00': year 2999 is outside the years "
                   "read (1678-2261)"),
      ("rejected", "time '2999-01-19 07:00:00': year 2999 is outside")]),
    ("traffic-out-of-order", "traffic", ["2016-01-18T06:00:00+09:00,100"], "end", True,
     [("flag", "out_of_order")]),
    ("traffic-duplicate", "traffic", [GOOD["traffic"][-1]], "end", True,
     [("rejected", "duplicate of line 6")]),
    ("traffic-conflicting-duplicate", "traffic", ["2016-01-19T05:00:00+09:00,3"], "end",
     True, [("flag", "duplicate_conflict"), ("rejected", "conflicts with line 6")]),
    ("traffic-unreadable-time", "traffic", ["soon,100"], "end", True,
     [("rejected", "time 'soon' is not an ISO 8601 date and time")]),
    ("traffic-short-row", "traffic", ["2016-01-19T00:00:00+09:00"], "start", True,
     [("rejected", "expected 2 fields, got 1")]),
    ("traffic-long-row", "traffic", [f"{HOUR6},12,7"], "end", True,
     [("rejected", "expected 2 fields, got 3")]),
    ("traffic-truncated-last-line-in-a-value", "traffic", [f"{HOUR6},1"], "end", False,
     [("flag", "unterminated_line")]),
    ("traffic-truncated-last-line-at-a-comma", "traffic", [f"{HOUR6},"], "end", False,
     [("rejected", "missing vehicle count (the last line has no line end")]),
]

OBS = {"weather": ("weather_hourly_obs", "observed_at", "air_temp_c"),
       "traffic": ("traffic_hourly_obs", "hour_start", "vehicles")}


def write_case(tmp_path, name, kind, fault, placed, terminated):
    """The CSV of one case; its path and number of data rows."""
    header = WEATHER_HEADER if kind == "weather" else TRAFFIC_HEADER
    rows = fault + GOOD[kind] if placed == "start" else GOOD[kind] + fault
    text = "\n".join([header] + rows) + ("\n" if terminated else "")
    path = tmp_path / f"{name}.csv"
    path.write_text(text, encoding="utf-8")
    return path, len(rows)


@pytest.mark.parametrize("name, kind, fault, placed, terminated, expected", CASES,
                         ids=[case[0] for case in CASES])
def test_a_bad_row_is_accounted_for_and_the_rest_loads(env, tmp_path, name, kind, fault,
                                                       placed, terminated, expected):
    """Stored reason or flag; the five good hours loaded as written; counts add up."""
    path, rows_in = write_case(tmp_path, name, kind, fault, placed, terminated)
    report = ingest(env, kind, path)
    assert report.error == "" and report.format == "canonical"
    assert_counts(report, rows_in)
    db = env[1]
    reasons = [reason for _, reason in stored_reasons(db, path)]
    assert len(reasons) == report.rejected
    table, time_column, value = OBS[kind]
    with store.reader(db) as con:
        flags = [f for (row,) in con.execute(f"SELECT qc_flags FROM {table}").fetchall()
                 for f in row]
        assert sum(1 for (row,) in con.execute(f"SELECT qc_flags FROM {table}").fetchall()
                   if row) == report.flagged
        good = con.execute(
            f"SELECT {value} FROM {table} WHERE {time_column} BETWEEN "
            f"'2016-01-18T16:00:00Z' AND '2016-01-18T20:00:00Z' ORDER BY {time_column}"
        ).fetchall()
    expected_values = [float(row.split(",")[1]) for row in GOOD[kind]]
    assert [v for (v,) in good] == pytest.approx(expected_values)
    # Only a rejection on a last line without a line end says the line may be cut.
    assert not terminated or not any("no line end" in reason for reason in reasons)
    for outcome, text in expected:
        if outcome == "rejected":
            assert any(text in reason for reason in reasons), reasons
            assert all(reason.strip() and "\n" not in reason for reason in reasons)
        else:
            assert text in flags, flags
