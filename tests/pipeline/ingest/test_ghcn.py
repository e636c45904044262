"""Tests of corrugation.pipeline.ingest.ghcn."""

import csv
import math

import pandas as pd
import pytest

from corrugation.pipeline.ingest.ghcn import (read_ghcn_dly, read_ghcn_long, sniff_ghcn_dly,
                                              sniff_ghcn_long)
from corrugation.pipeline.ingest.records import COLUMNS, FormatError

LONG = "weather/ghcn_daily/USW00014922_MSP_2014_long.csv"
STATION = "USW00014922"
VALUES = ["air_temp_mean_c", "air_temp_min_c", "air_temp_max_c", "snow_depth_cm",
          "snowfall_cm"]


@pytest.fixture(scope="module")
def long_result(shared_data):
    """The shared long file, read once."""
    return read_ghcn_long(shared_data / LONG, timezone="America/Chicago")


def dly_record(station, year, month, element, days):
    """One .dly line; ``days`` maps day -> (value, mflag, qflag, sflag), others -9999."""
    text = f"{station}{year:04d}{month:02d}{element}"
    for day in range(1, 32):
        value, mflag, qflag, sflag = days.get(day, (-9999, " ", " ", " "))
        text += f"{value:5d}{mflag or ' '}{qflag or ' '}{sflag or ' '}"
    return text


@pytest.fixture
def january_dly(shared_data, tmp_path):
    """A .dly file of the long file's raw January 2014 TMAX, TMIN, SNOW, SNWD and PRCP."""
    days = {}
    with open(shared_data / LONG, newline="") as handle:
        for row in csv.DictReader(handle):
            if row["date"].startswith("201401"):
                days.setdefault(row["attr"], {})[int(row["date"][6:])] = (
                    int(row["value"]), row["a"], row["b"], row["c"])
    lines = [dly_record(STATION, 2014, 1, element, days[element]).rstrip()
             for element in ("TMAX", "TMIN", "PRCP", "SNOW", "SNWD")]
    path = tmp_path / f"{STATION}.dly"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_long_file_span(long_result):
    """401 days, 2014-01-01 to 2015-02-05 without a gap, none rejected."""
    frame = long_result.frame
    assert long_result.kind == "weather_daily" and long_result.format == "ghcn-long"
    assert list(frame.columns) == COLUMNS["weather_daily"]
    assert long_result.rejected == []
    assert frame["local_date"].tolist() == list(pd.date_range("2014-01-01", "2015-02-05"))
    assert (frame["station"] == STATION).all()
    assert frame["line"].iloc[[0, 1, -1]].tolist() == [2, 13, 4229]


@pytest.mark.parametrize("date, tmax, tmin, snow, snwd, line", [
    # 20140101: TMAX -171, TMIN -221, SNOW 0, SNWD 150 (tenths °C, mm).
    ("2014-01-01", -17.1, -22.1, 0.0, 15.0, 2),
    # 20140115: TMAX -38, TMIN -182, SNOW 13, SNWD 250.
    ("2014-01-15", -3.8, -18.2, 1.3, 25.0, 147),
    # 20140130: SNOW 163 mm, the largest of January.
    ("2014-01-30", -2.1, -19.9, 16.3, 30.0, 303),
])
def test_long_conversions(long_result, date, tmax, tmin, snow, snwd, line):
    """Tenths of °C become °C and mm become cm at known dates."""
    row = long_result.frame.set_index("local_date").loc[pd.Timestamp(date)]
    assert row[["air_temp_max_c", "air_temp_min_c", "snowfall_cm",
                "snow_depth_cm"]].astype(float).tolist() == [tmax, tmin, snow, snwd]
    assert row["line"] == line


def test_deepest_snow(long_result):
    """SNWD peaks at 610 mm = 61.0 cm on 21 Feb 2014, once."""
    frame = long_result.frame
    assert frame["snow_depth_cm"].max() == 61.0
    assert (frame["snow_depth_cm"] == 61.0).sum() == 1
    deepest = frame.loc[frame["snow_depth_cm"].idxmax()]
    assert deepest["local_date"] == pd.Timestamp("2014-02-21")


def test_no_tavg_no_mean(long_result):
    """Without TAVG the mean stays NaN rather than being made up from TMAX and TMIN."""
    assert long_result.frame["air_temp_mean_c"].isna().all()
    assert any("no TAVG" in note for note in long_result.notes)
    assert any("PRCP (401)" in note for note in long_result.notes)


def test_traces(long_result):
    """32 SNOW and 18 SNWD traces (M-flag T) on 48 days: value 0, flag on that column."""
    frame = long_result.frame.set_index("local_date")
    flags = frame["qc_flags"].explode().value_counts()
    assert flags.to_dict() == {"ghcn_trace:snowfall_cm": 32, "ghcn_trace:snow_depth_cm": 18}
    assert (frame["qc_flags"].map(len) > 0).sum() == 48
    # 20140104,SNOW,0,T: a trace of snowfall.
    assert frame.loc[pd.Timestamp("2014-01-04"), "snowfall_cm"] == 0.0
    assert frame.loc[pd.Timestamp("2014-01-04"), "qc_flags"] == ["ghcn_trace:snowfall_cm"]
    # 20140327,SNWD,0,T: a trace of snow on the ground.
    assert frame.loc[pd.Timestamp("2014-03-27"), "snow_depth_cm"] == 0.0
    assert "ghcn_trace:snow_depth_cm" in frame.loc[pd.Timestamp("2014-03-27"), "qc_flags"]


def test_absent_elements_are_nan(long_result):
    """2015-02-05 has no SNOW or SNWD rows: NaN, not 0."""
    row = long_result.frame.set_index("local_date").loc[pd.Timestamp("2015-02-05")]
    assert math.isnan(row["snowfall_cm"]) and math.isnan(row["snow_depth_cm"])
    assert row["air_temp_max_c"] == -7.1


def test_by_year_layout_flags_and_damage(tmp_path):
    """by_year rows: station ids, Q- and M-flags, TAVG, duplicates and damaged lines."""
    lines = [
        "USW00014922,20140101,TMAX,-171,,,W,2400",
        "USW00014922,20140101,TMIN,-221,,I,W,2400",
        "USW00014922,20140101,TAVG,-195,H,,W,",
        "USW00014922,20140101,PRCP,3,T,,W,2400",
        "USW00014922,20140101,SNOW,0,T,,W,",
        "USC00218450,20140101,SNWD,305,,,7,",
        "USW00014922,20140101,TMAX,-160,,,W,2400",  # line 7: a second TMAX
        "USW00014922,2014013,TMIN,-10,,,W,",        # line 8: 7-digit date
        "USW00014922,20140102,TMAX",                # line 9: 4 fields
        "USW0001492,20140102,TMAX,1,,,W,",          # line 10: 10-character id
        "USW00014922,20140102,TMAX,1.5,,,W,",       # line 11: not tenths
        "USW00014922,20140102,TMIN,-9999,,,W,",     # missing: no value, no row
    ]
    path = tmp_path / "2014.csv"
    path.write_text("\n".join(lines) + "\n")
    result = read_ghcn_long(path, timezone="America/Chicago")
    assert [r.line for r in result.rejected] == [7, 8, 9, 10, 11]
    assert "line 1 kept" in result.rejected[0].reason
    frame = result.frame
    assert frame["station"].tolist() == ["USC00218450", STATION]
    assert frame["line"].tolist() == [6, 1]
    usc, usw = frame.iloc[0], frame.iloc[1]
    assert usc["snow_depth_cm"] == 30.5
    assert usw[VALUES].astype(float).tolist() == pytest.approx(
        [-19.5, -22.1, -17.1, math.nan, 0.0], nan_ok=True)
    # The second TMAX (line 7) differs from the kept one: it is flagged as in every
    # reader; the reader sorts a row's flags, so the order is fixed.
    assert "flagged duplicate_conflict" in result.rejected[0].reason
    assert usw["qc_flags"] == ["duplicate_conflict", "ghcn_qflag_I:air_temp_min_c",
                               "ghcn_trace:snowfall_cm"]
    assert any("TAVG H (1)" in note for note in result.notes)


def test_renamed_header_without_id_in_name(tmp_path):
    """A renamed-header file whose name carries no station id gets station ''."""
    path = tmp_path / "msp.csv"
    path.write_text("date,attr,value,a,b,c,d\n20140101,TMAX,-171,,,W,2400\n")
    frame = read_ghcn_long(path, timezone="America/Chicago").frame
    assert frame["station"].tolist() == [""]
    assert frame["air_temp_max_c"].tolist() == [-17.1]


def test_dly_agrees_with_long(long_result, january_dly):
    """The .dly built from the raw January 2014 values reads to the long reader's series."""
    dly = read_ghcn_dly(january_dly, timezone="America/Chicago")
    assert dly.format == "ghcn-dly" and dly.rejected == []
    january = long_result.frame[long_result.frame["local_date"] < "2014-02-01"]
    assert len(dly.frame) == len(january) == 31
    columns = ["station", "local_date", *VALUES, "qc_flags"]
    pd.testing.assert_frame_equal(dly.frame[columns].reset_index(drop=True),
                                  january[columns].reset_index(drop=True))
    # Every date's first element record is the TMAX line, line 1.
    assert (dly.frame["line"] == 1).all()
    assert any("PRCP (1)" in note for note in dly.notes)


def test_dly_missing_and_damaged(tmp_path):
    """-9999 is missing; bad values, impossible days and broken lines are rejected."""
    lines = [
        dly_record(STATION, 2014, 2, "TMAX", {1: (-100, " ", " ", "W"),
                                               2: (-90, " ", "X", "W"),
                                               29: (5, " ", " ", "W")}),
        dly_record(STATION, 2014, 2, "SNWD", {1: (300, " ", " ", "W")}),
        "not a dly record",
    ]
    lines[1] = lines[1][:37] + "  a0 " + lines[1][42:]  # day 3 of SNWD damaged
    path = tmp_path / "damaged.dly"
    path.write_text("\n".join(lines) + "\n")
    result = read_ghcn_dly(path, timezone="America/Chicago")
    assert [(r.line, r.reason.split(":")[0]) for r in result.rejected] == [
        (1, "day 29"), (2, "day 3"), (3, "not a .dly record (ID, YEAR, MONTH, ELEMENT, VALUE1 "
                                         "in columns 1-26)")]
    frame = result.frame.set_index("local_date")
    assert frame.index.tolist() == [pd.Timestamp("2014-02-01"), pd.Timestamp("2014-02-02")]
    assert frame.loc[pd.Timestamp("2014-02-01"), "air_temp_max_c"] == -10.0
    assert frame.loc[pd.Timestamp("2014-02-01"), "snow_depth_cm"] == 30.0
    assert frame.loc[pd.Timestamp("2014-02-02"), "qc_flags"] == [
        "ghcn_qflag_X:air_temp_max_c"]
    assert math.isnan(frame.loc[pd.Timestamp("2014-02-02"), "snow_depth_cm"])


@pytest.mark.parametrize("reader, relative, message", [
    (read_ghcn_long, "weather/jma_sukayu/sukayu_historical_obs_daily.csv", "neither"),
    (read_ghcn_long, "traffic/Metro_Interstate_Traffic_Volume.csv", "neither"),
    (read_ghcn_long, "weather/jma_etrn_scraped/石狩地方札幌2020_1.csv", "not ASCII"),
    (read_ghcn_dly, LONG, "not a GHCN .dly record"),
])
def test_other_formats_raise(shared_data, reader, relative, message):
    """Another format's file raises FormatError naming the file."""
    path = shared_data / relative
    with pytest.raises(FormatError, match=message) as info:
        reader(path, timezone="America/Chicago")
    assert str(path) in str(info.value)


@pytest.mark.parametrize("relative, long, dly", [
    (LONG, True, False),
    ("weather/jma_sukayu/sukayu_historical_obs_daily.csv", False, False),
    ("weather/jma_etrn_scraped/石狩地方札幌2020_1.csv", False, False),
    ("weather/jma_etrn_scraped/福島県小名浜2020_1_4.csv", False, False),
    ("weather/jma_obsdl/standard.csv", False, False),
    ("traffic/Metro_Interstate_Traffic_Volume.csv", False, False),
])
def test_sniff_shared_files(shared_data, relative, long, dly):
    """Each sniffer accepts its own layout only."""
    assert sniff_ghcn_long(shared_data / relative) is long
    assert sniff_ghcn_dly(shared_data / relative) is dly


def test_sniff_dly_and_by_year(january_dly, tmp_path):
    """A .dly file sniffs as .dly only; a by_year file as long only."""
    assert sniff_ghcn_dly(january_dly) and not sniff_ghcn_long(january_dly)
    by_year = tmp_path / "2014.csv"
    by_year.write_text("USW00014922,20140101,TMAX,-171,,,W,2400\n")
    assert sniff_ghcn_long(by_year) and not sniff_ghcn_dly(by_year)
