"""Tests of corrugation.pipeline.ingest.jma_etrn."""

import math

import pandas as pd
import pytest

from corrugation.pipeline.ingest.jma_etrn import read_jma_etrn, sniff_jma_etrn
from corrugation.pipeline.ingest.records import COLUMNS, FormatError

ETRN = "weather/jma_etrn_scraped"
AMEDAS_HEADER = (",降水量合計 (mm),最大1時間降水量 (mm),最大10分間降水量 (mm),平均気温,最高気温,"
                 "最低気温,平均風速 (m/s),最大風速 (m/s),最大風向,最大瞬間風速 (m/s),"
                 "最大瞬間風速風向,最多風向,日照時間 (h),降雪合計 (cm),最深積雪 (cm)")
HOURLY_HEADER = ",降水量 (mm),気温,風速 (m/s),風向,日照時間 (h),降雪 (cm),積雪 (cm)"


def amedas_row(day, mean="-5.0", high="-1.0", low="-9.0", snowfall="3.0", depth="80.0"):
    """One AMeDAS daily row with the read cells given and the others plausible."""
    return (f"{day},1.0,0.5,0.5,{mean},{high},{low},1.0,2.0,西,3.0,西,西,1.0,"
            f"{snowfall},{depth}")


def write(tmp_path, name, header, rows):
    """Write a scraped table to ``tmp_path / name``."""
    path = tmp_path / name
    path.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("name, station, layout, rows", [
    ("上川地方幌加内2020_1.csv", "幌加内", "automatic", 31),
    ("上川地方旭川2020_1.csv", "旭川", "staffed", 31),
    ("後志地方倶知安2020_1.csv", "倶知安", "staffed", 31),
    ("石狩地方札幌2020_1.csv", "札幌", "staffed", 31),
    ("石狩地方江別2020_1.csv", "江別", "automatic", 31),
    ("福島県小名浜2020_1_4.csv", "小名浜", "staffed", 1),
])
def test_reads_all_six_files(shared_data, name, station, layout, rows):
    """Every shared table reads whole, with its station, layout and canonical columns."""
    result = read_jma_etrn(shared_data / ETRN / name, timezone="Asia/Tokyo")
    frame = result.frame
    assert result.kind == "weather_daily" and result.format == "jma-etrn"
    assert list(frame.columns) == COLUMNS["weather_daily"]
    assert result.rejected == []
    assert len(frame) == rows
    assert (frame["station"] == station).all()
    assert result.notes[0].startswith(layout)
    assert str(frame["local_date"].dtype) == "datetime64[ns]"
    assert frame["line"].tolist() == list(range(2, 2 + rows))
    if rows == 31:
        assert frame["local_date"].tolist() == list(pd.date_range("2020-01-01", "2020-01-31"))


@pytest.mark.parametrize("name, date, mean, high, low, snowfall, depth, line", [
    # Staffed order: ...,平均気温,最高気温,最低気温,...,降雪合計 (cm),最深積雪,天気概況...
    ("石狩地方札幌2020_1.csv", "2020-01-20", -0.8, 1.1, -2.4, 26.0, 35.0, 21),
    ("上川地方旭川2020_1.csv", "2020-01-24", -8.4, -3.6, -13.5, 20.0, 50.0, 25),
    # AMeDAS order: ...,平均気温,最高気温,最低気温,...,日照時間 (h),降雪合計 (cm),最深積雪 (cm)
    ("上川地方幌加内2020_1.csv", "2020-01-24", -8.7, -3.6, -18.8, 28.0, 127.0, 25),
    ("石狩地方江別2020_1.csv", "2020-01-19", -9.6, -2.2, -17.6, math.nan, math.nan, 20),
])
def test_values_mapped_by_header_name(shared_data, name, date, mean, high, low, snowfall,
                                      depth, line):
    """Both column orders give the raw file's values at a known date."""
    frame = read_jma_etrn(shared_data / ETRN / name, timezone="Asia/Tokyo").frame
    row = frame.set_index("local_date").loc[pd.Timestamp(date)]
    got = row[["air_temp_mean_c", "air_temp_max_c", "air_temp_min_c", "snowfall_cm",
               "snow_depth_cm"]].astype(float).tolist()
    assert got == pytest.approx([mean, high, low, snowfall, depth], nan_ok=True)
    assert row["line"] == line


@pytest.mark.parametrize("name, depth, date", [
    ("上川地方幌加内2020_1.csv", 127.0, "2020-01-24"),
    ("上川地方旭川2020_1.csv", 51.0, "2020-01-25"),
    ("後志地方倶知安2020_1.csv", 83.0, "2020-01-21"),
    ("石狩地方札幌2020_1.csv", 39.0, "2020-01-21"),
])
def test_maximum_snow_depth(shared_data, name, depth, date):
    """The deepest snow of the month and its first date match the raw column."""
    frame = read_jma_etrn(shared_data / ETRN / name, timezone="Asia/Tokyo").frame
    assert frame["snow_depth_cm"].max() == depth
    assert frame.loc[frame["snow_depth_cm"].idxmax(), "local_date"] == pd.Timestamp(date)


@pytest.mark.parametrize("name, blanks", [
    ("上川地方幌加内2020_1.csv", 0),
    ("上川地方旭川2020_1.csv", 11),
    ("後志地方倶知安2020_1.csv", 13),
    ("石狩地方札幌2020_1.csv", 15),
    ("石狩地方江別2020_1.csv", 31),
])
def test_blank_snowfall_stays_nan(shared_data, name, blanks):
    """Blank snowfall cells (the scraper's '--', '///' and '#') are NaN, never 0."""
    result = read_jma_etrn(shared_data / ETRN / name, timezone="Asia/Tokyo")
    assert result.frame["snowfall_cm"].isna().sum() == blanks
    blank_notes = [note for note in result.notes if "snowfall_cm" in note and "blank" in note]
    assert len(blank_notes) == (blanks > 0)


def test_real_quality_marks(shared_data):
    """Horokanai's '4 )' snowfall is kept as normal 4 cm; ']' on wind columns flags nothing."""
    result = read_jma_etrn(shared_data / ETRN / "上川地方幌加内2020_1.csv",
                           timezone="Asia/Tokyo")
    frame = result.frame.set_index("local_date")
    quasi = frame.loc[pd.Timestamp("2020-01-21")]
    assert quasi["snowfall_cm"] == 4.0 and quasi["qc_flags"] == []
    assert quasi["line"] == 22
    assert "1 quasi-normal ')' snowfall_cm values kept as normal" in " ".join(result.notes)
    # 5 Jan has '0.3 ]', '北 ]'... on the wind columns only, which are not read.
    assert frame.loc[pd.Timestamp("2020-01-05"), "qc_flags"] == []
    assert (frame["qc_flags"].str.len() > 0).sum() == 0


@pytest.mark.parametrize("snowfall, value, flags", [
    ("0.3 ]", 0.3, ["jma_insufficient:snowfall_cm"]),
    ("4 )", 4.0, []),
    ("--", 0.0, []),
    ("×", math.nan, []),
    ("///", math.nan, []),
    ("#", math.nan, ["jma_doubtful:snowfall_cm"]),
    ("", math.nan, []),
    ("12.0", 12.0, []),
])
def test_quality_marks(tmp_path, snowfall, value, flags):
    """Each JMA mark in a snow cell gives its value and flag."""
    path = write(tmp_path, "石狩地方試験2020_2.csv", AMEDAS_HEADER,
                 [amedas_row(1, snowfall=snowfall)])
    row = read_jma_etrn(path, timezone="Asia/Tokyo").frame.iloc[0]
    assert row["snowfall_cm"] == pytest.approx(value, nan_ok=True)
    assert row["qc_flags"] == flags
    assert row["local_date"] == pd.Timestamp("2020-02-01") and row["station"] == "試験"


def test_flags_name_their_column(tmp_path):
    """Marks on several cells of one day flag each marked column, in sorted order."""
    path = write(tmp_path, "石狩地方試験2020_2.csv", AMEDAS_HEADER,
                 [amedas_row(1, mean="-3.1 ]", low="#", snowfall="2 )", depth="90 ]")])
    result = read_jma_etrn(path, timezone="Asia/Tokyo")
    row = result.frame.iloc[0]
    assert (row["air_temp_mean_c"], row["snow_depth_cm"], row["snowfall_cm"]) == (
        -3.1, 90.0, 2.0)
    assert math.isnan(row["air_temp_min_c"])
    assert row["qc_flags"] == ["jma_doubtful:air_temp_min_c",
                               "jma_insufficient:air_temp_mean_c",
                               "jma_insufficient:snow_depth_cm"]
    assert any("quasi-normal ')' snowfall_cm" in note for note in result.notes)


def test_damaged_rows_rejected_with_lines(tmp_path):
    """Unreadable rows become rejections with their line; the others still load."""
    rows = [
        amedas_row(1),
        amedas_row("x"),                      # line 3: no day number
        amedas_row(3) + ",extra",             # line 4: 17 columns
        amedas_row(4, mean="--"),             # line 5: '--' is no temperature
        amedas_row(5, snowfall="3.0 *"),      # line 6: '*' never stands in a daily value
        amedas_row(30),                       # line 7: no 30 February 2020
        amedas_row(29),
    ]
    result = read_jma_etrn(write(tmp_path, "石狩地方試験2020_2.csv", AMEDAS_HEADER, rows),
                           timezone="Asia/Tokyo")
    assert [r.line for r in result.rejected] == [3, 4, 5, 6, 7]
    assert "column air_temp_mean_c" in result.rejected[2].reason
    assert result.frame["line"].tolist() == [2, 8]
    assert result.frame["local_date"].tolist() == [pd.Timestamp("2020-02-01"),
                                                   pd.Timestamp("2020-02-29")]


def test_onahama_hourly_table(shared_data):
    """The '_4' file is the hourly table of 4 Jan: its mean is the mean of 24 hours."""
    result = read_jma_etrn(shared_data / ETRN / "福島県小名浜2020_1_4.csv",
                           timezone="Asia/Tokyo")
    row = result.frame.iloc[0]
    assert row["local_date"] == pd.Timestamp("2020-01-04")
    # The 24 hourly 気温 values sum to 146.4 °C.
    assert row["air_temp_mean_c"] == pytest.approx(146.4 / 24)
    assert math.isnan(row["air_temp_max_c"]) and math.isnan(row["air_temp_min_c"])
    assert math.isnan(row["snow_depth_cm"]) and math.isnan(row["snowfall_cm"])
    assert any("hourly table of 2020-01-04" in note for note in result.notes)


def test_hourly_aggregates_and_gaps(tmp_path):
    """Hourly depth gives the day's deepest, snowfall the sum; a gap leaves NaN."""
    rows = [f"{h},0.5,{-10 + h * 0.5},1.0,北,0.0,{1.0 if h <= 6 else 0.0},{100 + h}"
            for h in range(1, 25)]
    rows[11] = "12,0.5,×,1.0,北,0.0,0.0,112"  # temperature of hour 12 missing
    rows[12] = "13,0.5,-3.5,1.0,北,0.0,0.0,113 ]"  # depth of hour 13 insufficient
    rows.append("5,0.5,-7.5,1.0,北,0.0,1.0,105")  # line 26: hour 5 again
    result = read_jma_etrn(write(tmp_path, "青森県試験2021_2_3.csv", HOURLY_HEADER, rows),
                           timezone="Asia/Tokyo")
    assert [(r.line, r.reason) for r in result.rejected] == [(26, "hour 5 already given")]
    row = result.frame.iloc[0]
    assert row["local_date"] == pd.Timestamp("2021-02-03") and row["station"] == "試験"
    assert row["snow_depth_cm"] == 124.0 and row["snowfall_cm"] == 6.0
    assert math.isnan(row["air_temp_mean_c"])
    assert row["qc_flags"] == ["jma_insufficient:snow_depth_cm"]
    assert result.notes[0].startswith("automatic")


@pytest.mark.parametrize("name, content, message", [
    ("sapporo.csv", AMEDAS_HEADER + "\n" + amedas_row(1), "file name"),
    ("石狩地方試験2020_13.csv", AMEDAS_HEADER + "\n" + amedas_row(1), "month 13"),
    ("石狩地方試験2020_2_30.csv", HOURLY_HEADER, "no day 30"),
    ("石狩地方試験2020_2.csv", "date,attr,value\n20200201,TMAX,1", "header"),
    ("石狩地方試験2020_2.csv", ",降水量合計 (mm),日照時間 (h)\n1,0.0,1.0", "no temperature"),
    ("石狩地方試験2020_2.csv", ",平均気温,最深積雪 (mm)\n1,-1.0,10", "in mm"),
])
def test_not_the_format(tmp_path, name, content, message):
    """A file that is not a scraped etrn table raises FormatError naming it."""
    path = tmp_path / name
    path.write_text(content + "\n", encoding="utf-8")
    with pytest.raises(FormatError, match=message) as info:
        read_jma_etrn(path, timezone="Asia/Tokyo")
    assert str(path) in str(info.value)


def test_not_utf8(tmp_path):
    """A Shift_JIS file raises FormatError naming the file."""
    path = tmp_path / "石狩地方試験2020_2.csv"
    path.write_bytes((AMEDAS_HEADER + "\n").encode("cp932"))
    with pytest.raises(FormatError, match="not UTF-8") as info:
        read_jma_etrn(path, timezone="Asia/Tokyo")
    assert str(path) in str(info.value)


@pytest.mark.parametrize("relative, expected", [
    (f"{ETRN}/上川地方幌加内2020_1.csv", True),
    (f"{ETRN}/上川地方旭川2020_1.csv", True),
    (f"{ETRN}/後志地方倶知安2020_1.csv", True),
    (f"{ETRN}/石狩地方札幌2020_1.csv", True),
    (f"{ETRN}/石狩地方江別2020_1.csv", True),
    (f"{ETRN}/福島県小名浜2020_1_4.csv", True),
    ("weather/jma_sukayu/sukayu_historical_obs_daily.csv", False),
    ("weather/ghcn_daily/USW00014922_MSP_2014_long.csv", False),
    ("weather/jma_obsdl/standard.csv", False),
    ("weather/jma_obsdl/daily.csv", False),
    ("traffic/Metro_Interstate_Traffic_Volume.csv", False),
])
def test_sniff(shared_data, relative, expected):
    """The sniffer accepts the etrn tables and refuses the other formats' files."""
    assert sniff_jma_etrn(shared_data / relative) is expected


def test_sniff_needs_year_and_month_in_name(tmp_path):
    """An etrn table renamed without its year and month cannot be read, so is refused."""
    path = write(tmp_path, "sapporo.csv", AMEDAS_HEADER, [amedas_row(1)])
    assert sniff_jma_etrn(path) is False
