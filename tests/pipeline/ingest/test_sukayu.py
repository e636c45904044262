"""Tests of corrugation.pipeline.ingest.sukayu."""

import math

import pandas as pd
import pytest

from corrugation.pipeline.ingest.records import COLUMNS, FormatError
from corrugation.pipeline.ingest.sukayu import read_sukayu, sniff_sukayu

SUKAYU = "weather/jma_sukayu/sukayu_historical_obs_daily.csv"
HEADER = "\t".join(["", "obs_date", "obs_time", "temp_avg", "temp_avg_7dcra", "temp_hgh",
                    "temp_low", "snowfall", "snowdepth"])


@pytest.fixture(scope="module")
def sukayu(shared_data):
    """The whole Sukayu export, read once."""
    return read_sukayu(shared_data / SUKAYU, timezone="Asia/Tokyo")


def write(tmp_path, rows):
    """Write a small export with the reader's columns and one rolling mean."""
    path = tmp_path / "sukayu.csv"
    path.write_text("\n".join([HEADER, *rows]) + "\n", encoding="utf-8")
    return path


def test_whole_file(sukayu):
    """All 17,895 days load, 1976-06-03 to 2025-09-07, one per line, none rejected."""
    frame = sukayu.frame
    assert sukayu.kind == "weather_daily" and sukayu.format == "sukayu"
    assert list(frame.columns) == COLUMNS["weather_daily"]
    assert sukayu.rejected == []
    assert len(frame) == 17895
    assert frame["local_date"].iloc[0] == pd.Timestamp("1976-06-03")
    assert frame["local_date"].iloc[-1] == pd.Timestamp("2025-09-07")
    assert frame["local_date"].is_unique
    assert frame["line"].tolist() == list(range(2, 17897))
    assert (frame["station"] == "酸ヶ湯").all()
    assert frame["qc_flags"].map(len).sum() == 0


@pytest.mark.parametrize("date, mean, high, low, snowfall, depth, line", [
    ("2016-01-19", -5.6, -3.3, -8.0, 29.0, 235.0, 14377),
    ("2016-01-20", -6.4, -5.6, -7.6, 7.0, 223.0, 14378),
    ("2016-01-21", -7.5, -6.3, -9.3, 45.0, 263.0, 14379),
    ("2016-01-22", -9.7, -8.3, -10.9, 0.0, 254.0, 14380),
    ("2016-01-23", -9.6, -7.8, -10.9, 0.0, 241.0, 14381),
    ("2016-01-24", -8.3, -5.7, -10.5, 1.0, 232.0, 14382),
    ("2016-01-25", -8.9, -7.8, -10.0, 30.0, 256.0, 14383),
])
def test_field_week_january_2016(sukayu, date, mean, high, low, snowfall, depth, line):
    """19-25 Jan 2016: deep snow (2.2-2.6 m) and means of -5.6 to -9.7 °C, as in the file."""
    row = sukayu.frame.set_index("local_date").loc[pd.Timestamp(date)]
    got = row[["air_temp_mean_c", "air_temp_max_c", "air_temp_min_c", "snowfall_cm",
               "snow_depth_cm"]].astype(float).tolist()
    assert got == [mean, high, low, snowfall, depth]
    assert row["line"] == line


def test_rolling_means_not_read(sukayu):
    """The mean of 19 Jan 2016 is the day's -5.6 °C, not the author's 7-day -7.6 °C."""
    row = sukayu.frame.set_index("local_date").loc[pd.Timestamp("2016-01-19")]
    assert row["air_temp_mean_c"] == -5.6
    assert any("temp_avg_7dcra" in note for note in sukayu.notes)


def test_deepest_snow(sukayu):
    """The record depth is 566 cm on 26 Feb 2013 (line 13320)."""
    frame = sukayu.frame
    deepest = frame.loc[frame["snow_depth_cm"].idxmax()]
    assert deepest["snow_depth_cm"] == 566.0
    assert deepest["local_date"] == pd.Timestamp("2013-02-26")
    assert deepest["line"] == 13320


@pytest.mark.parametrize("column, empty", [
    ("air_temp_mean_c", 120),
    ("air_temp_max_c", 118),
    ("air_temp_min_c", 118),
    ("snowfall_cm", 6025),
    ("snow_depth_cm", 5732),
])
def test_empty_cells_stay_nan(sukayu, column, empty):
    """Empty cells are NaN, never 0: the counts are the file's empty cells."""
    assert sukayu.frame[column].isna().sum() == empty


def test_first_day_has_no_snow_or_temperature(sukayu):
    """3 Jun 1976 has only precipitation in the file, so every read value is NaN."""
    row = sukayu.frame.iloc[0]
    assert all(math.isnan(row[c]) for c in ["air_temp_mean_c", "air_temp_max_c",
                                            "air_temp_min_c", "snowfall_cm",
                                            "snow_depth_cm"])


def test_date_part_in_written_offset(tmp_path):
    """The local date is the date part as written, whatever the offset."""
    path = write(tmp_path, [
        "0\t2016-01-19T23:59:59+09:00\t1\t-5.6\t-7.6\t-3.3\t-8.0\t29.0\t235.0",
        "1\t2016-01-20T00:30:00-05:00\t1\t-6.4\t-7.7\t-5.6\t-7.6\t\t223.0",
    ])
    frame = read_sukayu(path, timezone="Asia/Tokyo").frame
    assert frame["local_date"].tolist() == [pd.Timestamp("2016-01-19"),
                                            pd.Timestamp("2016-01-20")]
    assert math.isnan(frame["snowfall_cm"].iloc[1])


def test_damaged_rows_rejected_with_lines(tmp_path):
    """Unreadable rows become rejections with their line; the others still load."""
    rows = [
        "0\t2016-01-19T23:59:59+09:00\t1\t-5.6\t-7.6\t-3.3\t-8.0\t29.0\t235.0",
        "1\t2016-01-20\t1\t-6.4\t-7.7\t-5.6\t-7.6\t7.0\t223.0",            # line 3: no time
        "2\t2016-01-21T23:59:59+09:00\t1\t-7.5\t-7.5\t-6.3\t-9.3\t45.0",   # line 4: 8 fields
        "3\t2016-01-22T23:59:59+09:00\t1\t-9.7\t-8.0\t-8.3\t-10.9\t0.0\t2S4",  # line 5
        "4\t2016-02-30T23:59:59+09:00\t1\t-9.6\t-8.0\t-7.8\t-10.9\t0.0\t241.0",  # line 6
        "",
        "5\t2016-01-24T23:59:59+09:00\t1\t-8.3\t-7.9\t-5.7\t-10.5\t1.0\t232.0",
    ]
    result = read_sukayu(write(tmp_path, rows), timezone="Asia/Tokyo")
    assert [r.line for r in result.rejected] == [3, 4, 5, 6]
    assert "snowdepth '2S4'" in result.rejected[2].reason
    assert "2016-02-30" in result.rejected[3].reason
    assert result.frame["line"].tolist() == [2, 8]


@pytest.mark.parametrize("relative", [
    "weather/ghcn_daily/USW00014922_MSP_2014_long.csv",
    "weather/jma_etrn_scraped/石狩地方札幌2020_1.csv",
])
def test_other_formats_raise(shared_data, relative):
    """Another format's file raises FormatError naming the file."""
    path = shared_data / relative
    with pytest.raises(FormatError, match="header lacks obs_date") as info:
        read_sukayu(path, timezone="Asia/Tokyo")
    assert str(path) in str(info.value)


@pytest.mark.parametrize("relative, expected", [
    (SUKAYU, True),
    ("weather/ghcn_daily/USW00014922_MSP_2014_long.csv", False),
    ("weather/jma_etrn_scraped/石狩地方札幌2020_1.csv", False),
    ("weather/jma_etrn_scraped/上川地方幌加内2020_1.csv", False),
    ("weather/jma_obsdl/standard.csv", False),
    ("traffic/Metro_Interstate_Traffic_Volume.csv", False),
])
def test_sniff(shared_data, relative, expected):
    """The sniffer accepts the Sukayu export and refuses the other formats' files."""
    assert sniff_sukayu(shared_data / relative) is expected


ROWS = [
    "0\t2016-01-19T23:59:59+09:00\t1\t-5.6\t-7.6\t-3.3\t-8.0\t29.0\t235.0",
    "1\t2016-01-20T23:59:59+09:00\t1\t-6.4\t-7.7\t-5.6\t-7.6\t7.0\t223.0",
    "2\t2016-01-21T23:59:59+09:00\t1\t-7.5\t-7.5\t-6.3\t-9.3\t45.0\t263.0",
]


def test_unusual_but_readable_rows_read_like_the_others(tmp_path):
    """A Z offset, padded or long cells and CRLF endings read like the plain rows."""
    plain = read_sukayu(write(tmp_path, ROWS), timezone="Asia/Tokyo")
    unusual = [
        "0\t 2016-01-19T14:59:59Z \t1\t-5.6\t-7.6\t-3.3\t-8.0\t29.0\t235.0",
        "1\t2016-01-20T23:59:59+09:00\t1\t   -6.4   \t-7.7\t-5.6\t-7.6\t 7.0\t223.0 ",
        ROWS[2],
    ]
    path = tmp_path / "crlf.csv"
    path.write_bytes(("\r\n".join([HEADER, *unusual]) + "\r\n").encode("utf-8"))
    result = read_sukayu(path, timezone="Asia/Tokyo")
    assert result.rejected == []
    pd.testing.assert_frame_equal(result.frame, plain.frame)
    assert result.notes == plain.notes


def test_row_rejected_for_its_first_unreadable_cell(tmp_path):
    """The date is read first, then the values in the reader's column order."""
    rows = [
        ROWS[0],
        "1\t2016-01-20T23:59:59+09:00\t1\t-6.4\t-7.7\thigh\tlow\t7.0\t223.0",
        "2\t2016-13-21T23:59:59+09:00\t1\tx\t-7.5\t-6.3\t-9.3\t45.0\t263.0",
        "3\t2016-01-22T23:59:59+09:00\t1\t-9.7\t-8.0\t-8.3\t-10.9\t0.0\t12345678x",
        "\t" * 8,
        ROWS[2].replace("2\t", "4\t", 1),
    ]
    result = read_sukayu(write(tmp_path, rows), timezone="Asia/Tokyo")
    assert [(rejection.line, rejection.reason) for rejection in result.rejected] == [
        (3, "temp_low 'low' is not a number"),
        (4, "obs_date '2016-13-21': month must be in 1..12"),
        (5, "snowdepth '12345678x' is not a number"),
    ]
    assert result.frame["line"].tolist() == [2, 7]
    assert "air_temp_mean_c 0" in result.notes[1]
