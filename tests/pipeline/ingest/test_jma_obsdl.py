"""Tests of corrugation.pipeline.ingest.jma_obsdl on the real JMA exports.

Expected figures were read off the raw files (iconv -f cp932) before being written here.
"""

import re
import time

import numpy as np
import pandas as pd
import pytest

from corrugation.pipeline.ingest.jma_obsdl import read_jma_obsdl, sniff_jma_obsdl
from corrugation.pipeline.ingest.records import COLUMNS, FormatError

JMA = "weather/jma_obsdl"
ASAHIKAWA = "旭川"
SAPPORO = "札幌"
# standard.csv, line 718: the first hour of "no snow" (現象なし情報 1, value 0).
LINE_NO_SNOW = 718
TEXT_NO_SNOW = "2020/10/30 17:00:00,7.9,8,1,0,1,8,1"


def utc(text):
    """A UTC timestamp from ISO text."""
    return pd.Timestamp(text, tz="UTC")


def copy_with_line(shared_data, tmp_path, name, line_number, text):
    """Write to tmp_path a copy of a JMA file with one line (1-based) replaced by text."""
    raw = (shared_data / JMA / name).read_bytes().decode("cp932")
    lines = raw.splitlines(keepends=True)
    ending = lines[line_number - 1][len(lines[line_number - 1].rstrip("\r\n")):]
    lines[line_number - 1] = text + ending
    path = tmp_path / name
    path.write_bytes("".join(lines).encode("cp932"))
    return path


def row_at(frame, line, station=ASAHIKAWA):
    """The frame's row for one source line and station."""
    rows = frame[(frame["line"] == line) & (frame["station"] == station)]
    assert len(rows) == 1
    return rows.iloc[0]


@pytest.fixture(scope="module")
def standard(shared_data):
    """standard.csv, read once."""
    return read_jma_obsdl(shared_data / JMA / "standard.csv")


@pytest.mark.parametrize("name, overlap, depths", [
    ("asahikawa-temp-snow.csv", 5112, 4400),
    ("with-pref.csv", 5112, 4400),
    ("split-date.csv", 5112, 4400),
    ("web-format.csv", 5112, 4400),
    ("discontinuous.csv", 15, 0),
    # 2021-03-10 01:00 to 2021-05-02 00:00 JST (lines 6-1277): 53 days of 24 hours.
    ("multi-stn.csv", 1272, 1272),
])
def test_variants_give_the_standard_series(shared_data, standard, name, overlap, depths):
    """Every variant gives standard.csv's hours, temperatures and depths where both cover."""
    variant = read_jma_obsdl(shared_data / JMA / name).frame
    variant = variant[variant["station"] == ASAHIKAWA]
    merged = standard.frame.merge(variant, on="observed_at", suffixes=("", "_variant"))
    assert len(merged) == overlap
    for column in ("air_temp_c", "snow_depth_cm"):
        np.testing.assert_array_equal(merged[column], merged[f"{column}_variant"])
    assert merged["snow_depth_cm"].notna().sum() == depths


def test_standard_rows_span_and_contract(standard):
    """standard.csv: 5,112 hourly rows of 旭川, 2020-10-01 01:00 to 2021-05-02 00:00 JST."""
    frame = standard.frame
    assert standard.kind == "weather_hourly"
    assert standard.format == "jma-obsdl"   # the --format name
    assert list(frame.columns) == COLUMNS["weather_hourly"]
    assert str(frame["observed_at"].dtype) == "datetime64[ns, UTC]"
    assert len(frame) == 5112
    assert standard.rejected == []
    assert set(frame["station"]) == {ASAHIKAWA}
    assert frame["observed_at"].iloc[0] == utc("2020-09-30T16:00")
    assert frame["observed_at"].iloc[-1] == utc("2021-05-01T15:00")
    assert (frame["observed_at"].diff().dropna() == pd.Timedelta(hours=1)).all()
    assert frame["snowfall_cm"].isna().all()
    assert frame["line"].tolist() == list(range(6, 5118))


def test_standard_maximum_depth_and_missing_counts(standard):
    """Deepest snow 109 cm (one hour); 712 depths and 1 temperature are missing."""
    frame = standard.frame
    assert frame["snow_depth_cm"].max() == 109.0
    assert (frame["snow_depth_cm"] == 109.0).sum() == 1
    assert frame["snow_depth_cm"].isna().sum() == 712
    assert frame["air_temp_c"].isna().sum() == 1
    assert (frame["snow_depth_cm"] == 0.0).sum() == 1363


def test_known_value_at_known_time(standard):
    """Line 3673, 2021/3/2 20:00:00 JST, is -5.4 degC and 109 cm at 11:00 UTC."""
    row = row_at(standard.frame, 3673)
    assert row["observed_at"] == utc("2021-03-02T11:00")
    assert row["air_temp_c"] == -5.4
    assert row["snow_depth_cm"] == 109.0
    assert row["qc_flags"] == []


@pytest.mark.parametrize("name, line", [
    ("standard.csv", 29),        # 2020/10/2 00:00:00
    ("split-date.csv", 29),      # 2020,10,1,24
    ("web-format.csv", 28),      # 2020年10月1日24時
])
def test_hour_24_is_the_next_midnight(shared_data, name, line):
    """Hour 24 of 2020-10-01 JST, however written, is 2020-10-01T15:00Z (12.4 degC)."""
    frame = read_jma_obsdl(shared_data / JMA / name).frame
    row = frame[frame["observed_at"] == utc("2020-10-01T15:00")].iloc[0]
    assert row["line"] == line
    assert row["air_temp_c"] == 12.4
    hours = frame["observed_at"]
    assert hours.is_unique and hours.is_monotonic_increasing


def test_timezone_argument_is_not_used(shared_data, standard):
    """JMA stamps are JST whatever site zone the caller passes."""
    other = read_jma_obsdl(shared_data / JMA / "standard.csv", timezone="America/Chicago")
    pd.testing.assert_series_equal(other.frame["observed_at"],
                                   standard.frame["observed_at"])


@pytest.mark.parametrize("line, depth", [
    (717, np.nan),   # 2020/10/30 16:00, quality 1 (missing), empty cell
    (LINE_NO_SNOW, 0.0),   # 2020/10/30 17:00, 0 with 現象なし情報 1
    (947, 1.0),      # 2020/11/9 6:00, the first snow, 1 cm
])
def test_no_phenomenon_is_zero_and_missing_is_nan(standard, line, depth):
    """A depth of 'no snow' is 0 cm, a missing one NaN, never 0."""
    value = row_at(standard.frame, line)["snow_depth_cm"]
    np.testing.assert_equal(value, depth)


@pytest.mark.parametrize("text, depth, zeros", [
    ("2020/10/30 17:00:00,7.9,8,1,,1,8,1", 0.0, 1),     # empty, 現象なし情報 1
    ("2020/10/30 17:00:00,7.9,8,1,,,8,1", np.nan, 0),   # empty, no flag: missing
    ("2020/10/30 17:00:00,7.9,8,1,,1,1,1", np.nan, 0),  # quality 1 wins over the flag
])
def test_empty_depth_cell(shared_data, tmp_path, text, depth, zeros):
    """An empty depth is 0 cm only when 現象なし情報 is 1 and the quality not missing."""
    path = copy_with_line(shared_data, tmp_path, "standard.csv", LINE_NO_SNOW, text)
    result = read_jma_obsdl(path)
    np.testing.assert_equal(row_at(result.frame, LINE_NO_SNOW)["snow_depth_cm"], depth)
    assert any(f"{zeros} values" in note for note in result.notes) == bool(zeros)


@pytest.mark.parametrize("quality, temperature, flags", [
    ("8", 7.9, []),
    ("5", 7.9, []),
    ("4", 7.9, ["jma_insufficient:air_temp_c"]),
    ("2", 7.9, ["jma_doubtful:air_temp_c"]),
    ("1", np.nan, []),
    ("0", np.nan, []),
    ("3", 7.9, ["jma_quality_unknown:air_temp_c"]),
])
def test_quality_codes(shared_data, tmp_path, quality, temperature, flags):
    """Quality 1 and 0 blank the value, 4 and 2 flag it, 5 and 8 pass it unflagged."""
    text = TEXT_NO_SNOW.replace(",7.9,8,", f",7.9,{quality},")
    path = copy_with_line(shared_data, tmp_path, "standard.csv", LINE_NO_SNOW, text)
    row = row_at(read_jma_obsdl(path).frame, LINE_NO_SNOW)
    np.testing.assert_equal(row["air_temp_c"], temperature)
    assert row["qc_flags"] == flags
    assert row["snow_depth_cm"] == 0.0


def test_discontinuous_homogeneity_break_and_missing_hour(shared_data, standard):
    """discontinuous.csv: the depth's 均質番号 goes 1 -> 2 at 9:00 JST; 12:00 is missing."""
    frame = read_jma_obsdl(shared_data / JMA / "discontinuous.csv").frame
    assert len(frame) == 15
    flagged = frame[frame["qc_flags"].str.len() > 0]
    assert flagged["line"].tolist() == [14]
    assert flagged["qc_flags"].iloc[0] == ["jma_homogeneity_break:snow_depth_cm"]
    assert flagged["observed_at"].iloc[0] == utc("2020-10-01T00:00")
    missing = frame[frame["air_temp_c"].isna()]
    assert missing["observed_at"].tolist() == [utc("2020-10-01T03:00")]
    # The same hours in standard.csv, one homogeneity number throughout, carry no break.
    assert not standard.frame["qc_flags"].str.len().any()


def test_multi_station_file(shared_data):
    """multi-stn.csv gives 2,736 hours for each of 旭川 and 札幌, each from its own columns."""
    result = read_jma_obsdl(shared_data / JMA / "multi-stn.csv")
    frame = result.frame
    assert frame["station"].value_counts().to_dict() == {ASAHIKAWA: 2736, SAPPORO: 2736}
    first_a, first_s = row_at(frame, 6, ASAHIKAWA), row_at(frame, 6, SAPPORO)
    assert first_a["observed_at"] == first_s["observed_at"] == utc("2021-03-09T16:00")
    assert (first_a["air_temp_c"], first_a["snow_depth_cm"]) == (2.3, 72.0)
    assert (first_s["air_temp_c"], first_s["snow_depth_cm"]) == (2.0, 47.0)
    # 2021/5/18 18:00: 旭川's temperature is missing (quality 1), 札幌's is 18.7.
    assert np.isnan(row_at(frame, 1679, ASAHIKAWA)["air_temp_c"])
    assert row_at(frame, 1679, SAPPORO)["air_temp_c"] == 18.7
    assert frame.loc[frame["station"] == SAPPORO, "snow_depth_cm"].max() == 47.0
    assert frame.loc[frame["station"] == ASAHIKAWA, "snow_depth_cm"].max() == 74.0


def test_daily_values(shared_data):
    """daily.csv: 213 days of mean temperature and deepest snow, the JST date at midnight."""
    result = read_jma_obsdl(shared_data / JMA / "daily.csv")
    frame = result.frame
    assert result.kind == "weather_daily"
    assert list(frame.columns) == COLUMNS["weather_daily"]
    assert str(frame["local_date"].dtype) == "datetime64[ns]"
    assert len(frame) == 213
    assert frame["local_date"].iloc[0] == pd.Timestamp("2020-10-01")
    assert frame["local_date"].iloc[-1] == pd.Timestamp("2021-05-01")
    first = row_at(frame, 7)   # 2020/10/1,13.4,5,0,1,8: quality 5 is not flagged
    assert (first["air_temp_mean_c"], first["snow_depth_cm"], first["qc_flags"]) == \
        (13.4, 0.0, [])
    deep = row_at(frame, 47)   # 2020/11/10,-0.5,8,14,0,8
    assert (deep["air_temp_mean_c"], deep["snow_depth_cm"]) == (-0.5, 14.0)
    assert frame["snow_depth_cm"].max() == 109.0
    for column in ("air_temp_min_c", "air_temp_max_c", "snowfall_cm"):
        assert frame[column].isna().all()
    assert row_at(frame, 35)["qc_flags"] == ["jma_insufficient:snow_depth_cm"]
    # 2020/10/3 has quality 3, outside JMA's list: kept, flagged and noted.
    assert row_at(frame, 9)["qc_flags"] == ["jma_quality_unknown:snow_depth_cm"]
    assert row_at(frame, 9)["snow_depth_cm"] == 5.0
    assert any("(3)" in note for note in result.notes)


def test_split_daily_date_reads_like_daily(shared_data, tmp_path):
    """A daily export with its date split over 年,月,日 gives the same frame."""
    raw = (shared_data / JMA / "daily.csv").read_bytes().decode("cp932").splitlines()
    split = raw[:2] + [",," + line if not line.startswith("年月日") else
                       "年,月,日" + line[len("年月日"):] for line in raw[2:6]]
    split += [line.replace("/", ",", 2) for line in raw[6:]]
    path = tmp_path / "split-daily.csv"
    path.write_bytes("\r\n".join(split).encode("cp932"))
    expected = read_jma_obsdl(shared_data / JMA / "daily.csv").frame
    pd.testing.assert_frame_equal(read_jma_obsdl(path).frame, expected)


def test_web_format_marks(shared_data):
    """web-format.csv: '///' is NaN (712 depths, 1 temperature) and '--' is 0 cm (1,363)."""
    result = read_jma_obsdl(shared_data / JMA / "web-format.csv")
    frame = result.frame
    assert len(frame) == 5112
    assert frame["snow_depth_cm"].isna().sum() == 712
    assert (frame["snow_depth_cm"] == 0.0).sum() == 1363
    assert frame.loc[frame["air_temp_c"].isna(), "line"].tolist() == [16]
    assert any("1363 values" in note for note in result.notes)


@pytest.mark.parametrize("cell, temperature, flags", [
    ("12.1 ]", 12.1, ["jma_insufficient:air_temp_c"]),
    ("12.1 )", 12.1, []),
    ("#", np.nan, ["jma_doubtful:air_temp_c"]),
])
def test_web_format_quality_marks(shared_data, tmp_path, cell, temperature, flags):
    """The web tables' ']' flags insufficient data, ')' passes, '#' is doubtful and NaN."""
    path = copy_with_line(shared_data, tmp_path, "web-format.csv", 5,
                          f"2020年10月1日1時,{cell},///")
    row = row_at(read_jma_obsdl(path).frame, 5)
    np.testing.assert_equal(row["air_temp_c"], temperature)
    assert row["qc_flags"] == flags


def test_no_phenomenon_mark_on_a_temperature_is_rejected(shared_data, tmp_path):
    """'--' means 'no snow' for a depth but is no temperature: that line is rejected."""
    path = copy_with_line(shared_data, tmp_path, "web-format.csv", 5,
                          "2020年10月1日1時,--,///")
    result = read_jma_obsdl(path)
    assert [(rejection.line, "not a number" in rejection.reason)
            for rejection in result.rejected] == [(5, True)]
    assert len(result.frame) == 5111


def test_mixed_line_endings(shared_data, tmp_path, standard):
    """A file mixing CRLF and LF lines reads like the original, line numbers included."""
    lines = (shared_data / JMA / "standard.csv").read_bytes().split(b"\n")
    mixed = b"".join(line + (b"\r\n" if number % 2 else b"\n")
                     for number, line in enumerate(lines[:-1]))
    path = tmp_path / "mixed.csv"
    path.write_bytes(mixed)
    pd.testing.assert_frame_equal(read_jma_obsdl(path).frame, standard.frame)


@pytest.mark.parametrize("name", ["han-jun.csv", "month.csv"])
def test_aggregates_are_refused(shared_data, name):
    """Half-month and monthly exports are refused, pointing at the daily export."""
    with pytest.raises(FormatError, match="not ingested.*日別値"):
        read_jma_obsdl(shared_data / JMA / name)


@pytest.mark.parametrize("name, element", [
    ("sunshine-data-asahikawa.csv", "日照時間(時間)"),
    ("sunshine-data-sapporo.csv", "日照時間(時間)"),
    ("sunshine-data-tokyo.csv", "日照時間(時間)"),
    ("wind.csv", "風速(m/s)"),
])
def test_files_of_other_elements_are_refused(shared_data, name, element):
    """A file with none of our elements is refused, naming the elements it holds."""
    with pytest.raises(FormatError, match=f"holds {re.escape(element)}") as error:
        read_jma_obsdl(shared_data / JMA / name)
    assert name in str(error.value)


def test_other_elements_are_skipped_with_a_note(shared_data, tmp_path, standard):
    """Of 気温 and an element not ours, 気温 is read and the other named in a note."""
    element_line = "年月日時,気温(℃),気温(℃),気温(℃),降水量(mm),降水量(mm),降水量(mm),降水量(mm)"
    path = copy_with_line(shared_data, tmp_path, "standard.csv", 4, element_line)
    result = read_jma_obsdl(path)
    np.testing.assert_array_equal(result.frame["air_temp_c"], standard.frame["air_temp_c"])
    assert result.frame["snow_depth_cm"].isna().all()
    assert any("降水量(mm)" in note for note in result.notes)


@pytest.mark.parametrize("text, reason", [
    ("2020/10/30 17:00:00,7.9x,8,1,0,1,8,1", "not a number"),
    ("2020/10/30 17:00:00,nan,8,1,0,1,8,1", "not a number"),
    ("2020/10/30 17:00:00,7.9,8,1,0,1,8", "expected 8 fields, found 7"),
    ("2020/13/30 17:00:00,7.9,8,1,0,1,8,1", "bad date"),
    ("2020/10/30 25:00:00,7.9,8,1,0,1,8,1", "bad date"),
    ("garbage,7.9,8,1,0,1,8,1", "bad date"),
    ("2020/10/30 17:00:00,7.9,x,1,0,1,8,1", "not an integer"),
    (",,,,,,,", "bad date"),
])
def test_damaged_line_is_rejected_and_the_rest_kept(shared_data, tmp_path, standard,
                                                    text, reason):
    """A damaged line becomes a rejection with its line number; the other lines load."""
    path = copy_with_line(shared_data, tmp_path, "standard.csv", LINE_NO_SNOW, text)
    result = read_jma_obsdl(path)
    assert [rejection.line for rejection in result.rejected] == [LINE_NO_SNOW]
    assert reason in result.rejected[0].reason
    assert len(result.frame) == len(standard.frame) - 1
    assert LINE_NO_SNOW not in set(result.frame["line"])
    kept = standard.frame[standard.frame["line"] != LINE_NO_SNOW].reset_index(drop=True)
    pd.testing.assert_frame_equal(result.frame, kept)


@pytest.mark.parametrize("path", [
    "traffic/Metro_Interstate_Traffic_Volume.csv",
    "weather/jma_obsdl/ame_master_20210707.csv",   # JMA's station list, not an export
    "images/textures/brick.png",
])
def test_non_obsdl_file_is_refused(shared_data, path):
    """A file that is no obsdl export raises FormatError naming it."""
    with pytest.raises(FormatError, match="not a JMA obsdl export") as error:
        read_jma_obsdl(shared_data / path)
    assert path.rsplit("/", 1)[-1] in str(error.value)


@pytest.mark.parametrize("path, expected", [
    *[(f"{JMA}/{name}", True) for name in (
        "standard.csv", "asahikawa-temp-snow.csv", "with-pref.csv", "split-date.csv",
        "web-format.csv", "multi-stn.csv", "discontinuous.csv", "daily.csv",
        "han-jun.csv", "month.csv", "wind.csv", "sunshine-data-tokyo.csv")],
    ("traffic/Metro_Interstate_Traffic_Volume.csv", False),
    (f"{JMA}/ame_master_20210707.csv", False),
    ("images/textures/brick.png", False),
])
def test_sniff(shared_data, path, expected):
    """sniff_jma_obsdl recognizes the exports and nothing else."""
    assert sniff_jma_obsdl(shared_data / path) is expected


def test_reads_well_under_a_second(shared_data):
    """standard.csv (5,112 lines) reads in under a second."""
    start = time.perf_counter()
    read_jma_obsdl(shared_data / JMA / "standard.csv")
    assert time.perf_counter() - start < 1.0


def copy_with_lines(shared_data, tmp_path, name, texts):
    """Write to tmp_path a copy of a JMA file with lines (1-based keys) replaced."""
    raw = (shared_data / JMA / name).read_bytes().decode("cp932")
    lines = raw.splitlines(keepends=True)
    for line_number, text in texts.items():
        line = lines[line_number - 1]
        lines[line_number - 1] = text + line[len(line.rstrip("\r\n")):]
    path = tmp_path / name
    path.write_bytes("".join(lines).encode("cp932"))
    return path


def test_each_damaged_line_rejected_for_its_first_unreadable_cell(shared_data, tmp_path,
                                                                  standard):
    """Lines are read stamp first, then each element's codes before its value."""
    damaged = {
        100: "garbage,nan,8,1,0,1,8,1",                    # stamp before values
        200: ",,,,,,,",
        300: "2020/10/13 14:00:00,bad,8,1,0,1,q,1",        # 気温 before 積雪
        400: "2020/10/17 18:00:00,7.9,8,1,bad,1,q,1",      # 積雪 quality before value
        500: "2020/10/21 13:00:00,7.9,x,1,0,1,8,1",
        600: "2020/10/25 17:00:00,7.9,8,1,0,1,8",
        700: "2020/10/29 23:00:00,7.9,8,1,0,1,8,1,",
        800: "2020/2/30 1:00:00,7.9,8,1,0,1,8,1",
    }
    path = copy_with_lines(shared_data, tmp_path, "standard.csv", damaged)
    result = read_jma_obsdl(path)
    assert [(rejection.line, rejection.reason) for rejection in result.rejected] == [
        (100, "bad date 'garbage'"),
        (200, "bad date ''"),
        (300, "旭川 気温(℃): not a number: 'bad'"),
        (400, "旭川 積雪(cm): code 'q' is not an integer"),
        (500, "旭川 気温(℃): code 'x' is not an integer"),
        (600, "expected 8 fields, found 7"),
        (700, "expected 8 fields, found 9"),
        (800, "bad date '2020/2/30 1:00:00': day is out of range for month"),
    ]
    kept = standard.frame[~standard.frame["line"].isin(damaged)].reset_index(drop=True)
    pd.testing.assert_frame_equal(result.frame, kept)


def test_quoted_fields_read_like_plain_ones(shared_data, tmp_path, standard):
    """A file quoting every field gives standard.csv's frame; a quoted comma is one cell."""
    raw = (shared_data / JMA / "standard.csv").read_bytes().decode("cp932")
    lines = raw.split("\n")
    quoted = [lines[0]] + [",".join(f'"{field}"' for field in line.split(","))
                           if line else "" for line in lines[1:]]
    quoted[LINE_NO_SNOW - 1] = quoted[LINE_NO_SNOW - 1].replace('"7.9"', '"7,9"')
    path = tmp_path / "quoted.csv"
    path.write_bytes("\n".join(quoted).encode("cp932"))
    result = read_jma_obsdl(path)
    assert [(rejection.line, rejection.reason) for rejection in result.rejected] == [
        (LINE_NO_SNOW, "旭川 気温(℃): not a number: '7,9'")]
    kept = standard.frame[standard.frame["line"] != LINE_NO_SNOW].reset_index(drop=True)
    pd.testing.assert_frame_equal(result.frame, kept)


def test_quoted_line_end_makes_one_line_numbered_at_its_end(shared_data, tmp_path,
                                                           standard):
    """A quoted field carrying over a line end joins two lines, numbered as csv does."""
    path = copy_with_lines(shared_data, tmp_path, "standard.csv", {
        LINE_NO_SNOW: '2020/10/30 17:00:00,"7.9', LINE_NO_SNOW + 1: '",8,1,0,1,8,1'})
    result = read_jma_obsdl(path)
    assert result.rejected == []
    expected = standard.frame[standard.frame["line"] != LINE_NO_SNOW + 1].copy()
    expected.loc[expected["line"] == LINE_NO_SNOW, "line"] = LINE_NO_SNOW + 1
    pd.testing.assert_frame_equal(result.frame, expected.reset_index(drop=True))


@pytest.mark.parametrize("text", [
    "2020/10/1 9:00:00,12.9,8,1,,,1,x",     # rejected: moves no reference on
    "2020/10/1 9:00:00,12.9,8,1,,,1,",      # no number: neither breaks nor moves it on
])
def test_homogeneity_break_waits_for_a_number_on_an_accepted_line(shared_data, tmp_path,
                                                                  text):
    """With line 14's 均質番号 unreadable or empty, the 1 -> 2 break is flagged on line 15."""
    path = copy_with_line(shared_data, tmp_path, "discontinuous.csv", 14, text)
    frame = read_jma_obsdl(path).frame
    flagged = frame[frame["qc_flags"].str.len() > 0]
    assert flagged["line"].tolist() == [15]
    assert flagged["qc_flags"].iloc[0] == ["jma_homogeneity_break:snow_depth_cm"]


def test_damage_at_one_station_rejects_only_that_stations_record(shared_data, tmp_path):
    """A bad cell of 札幌 rejects 札幌's record of the line; 旭川's record of it loads."""
    name = "multi-stn.csv"
    path = copy_with_line(shared_data, tmp_path, name, 6,
                          "2021/3/10 1:00:00,2.3,8,72,0,8,2.0,8,4x7,0,8")
    result = read_jma_obsdl(path)
    assert [(rejection.line, rejection.reason) for rejection in result.rejected] == [
        (6, "札幌 積雪(cm): not a number: '4x7'")]
    whole = read_jma_obsdl(shared_data / JMA / name).frame
    kept = ~((whole["line"] == 6) & (whole["station"] == SAPPORO))
    pd.testing.assert_frame_equal(result.frame, whole[kept].reset_index(drop=True))
    assert row_at(result.frame, 6)["snow_depth_cm"] == 72.0


@pytest.mark.parametrize("text, reason", [
    ("2021/3/10 1:00:00,2.3,8,72", "expected 11 fields, found 4"),
    ("2021/3/40 1:00:00,2.3,8,72,0,8,2.0,8,47,0,8",
     "bad date '2021/3/40 1:00:00': day is out of range for month"),
])
def test_a_line_that_cannot_be_read_rejects_each_stations_record(shared_data, tmp_path,
                                                                  text, reason):
    """A multi-station line of bad width or date gives one rejection per station."""
    name = "multi-stn.csv"
    path = copy_with_line(shared_data, tmp_path, name, 6, text)
    result = read_jma_obsdl(path)
    assert [(rejection.line, rejection.reason) for rejection in result.rejected] == [
        (6, f"{ASAHIKAWA}: {reason}"), (6, f"{SAPPORO}: {reason}")]
    whole = read_jma_obsdl(shared_data / JMA / name).frame
    pd.testing.assert_frame_equal(result.frame,
                                  whole[whole["line"] != 6].reset_index(drop=True))


def test_download_stamp_in_a_web_format_file(shared_data, tmp_path):
    """Each stamp is read in whichever format it is written, the web file's included."""
    path = copy_with_line(shared_data, tmp_path, "web-format.csv", 5,
                          "2020/10/1 1:00:00,12.1,///")
    result = read_jma_obsdl(path)
    assert result.rejected == []
    whole = read_jma_obsdl(shared_data / JMA / "web-format.csv").frame
    pd.testing.assert_frame_equal(result.frame, whole)


@pytest.mark.parametrize("text, reason", [
    ("2020,10,1,25,12.1,8,,,1", "bad date '2020,10,1,25': hour 25"),
    ("2020,13,1,1,12.1,8,,,1", "bad date '2020,13,1,1': month must be in 1..12"),
    ("2020,1x,1,1,12.1,8,,,1", "bad date '2020/1x/1/1'"),
])
def test_damaged_split_date_is_rejected(shared_data, tmp_path, text, reason):
    """A split date with a bad part is rejected with the per-line reason; the rest loads."""
    path = copy_with_line(shared_data, tmp_path, "split-date.csv", 6, text)
    result = read_jma_obsdl(path)
    assert [(rejection.line, rejection.reason) for rejection in result.rejected] == [
        (6, reason)]
    whole = read_jma_obsdl(shared_data / JMA / "split-date.csv").frame
    pd.testing.assert_frame_equal(result.frame,
                                  whole[whole["line"] != 6].reset_index(drop=True))
