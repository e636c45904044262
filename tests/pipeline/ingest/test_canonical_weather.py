"""Tests of corrugation.pipeline.ingest.canonical_weather."""

import numpy as np
import pandas as pd
import pytest

from corrugation.pipeline.ingest.canonical_weather import (read_canonical_weather,
                                                           sniff_canonical_weather)
from corrugation.pipeline.ingest.records import FormatError


def write(tmp_path, text, name="w.csv"):
    """Write a CSV into tmp_path."""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_offsets_utc_and_local_times(tmp_path):
    """Offsets and Z are taken as written; naive stamps are the site's local time."""
    path = write(tmp_path, "# note\nobserved_at,air_temp_c\n"
                 "2016-01-19T12:00:00+09:00,-1\n2016-01-19T04:00:00Z,-2\n"
                 "2016-01-19T14:00:00,-3\n")
    result = read_canonical_weather(path, timezone="Asia/Tokyo")
    assert result.kind == "weather_hourly"
    assert result.frame["observed_at"].tolist() == list(pd.to_datetime(
        ["2016-01-19T03:00Z", "2016-01-19T04:00Z", "2016-01-19T05:00Z"]))
    assert result.frame["line"].tolist() == [3, 4, 5]
    assert result.frame["snow_depth_cm"].isna().all()


def test_missing_stays_missing_and_bad_rows_are_rejected(tmp_path):
    """Empty cells are NaN, not 0; unreadable rows are rejected with their line."""
    path = write(tmp_path, "observed_at,air_temp_c,snow_depth_cm\n"
                 "2016-01-19T00:00Z,-1,\n2016-01-19T01:00Z,x,3\nnot a time,1,1\n"
                 "2016-01-19T02:30Z,1,1\n")
    result = read_canonical_weather(path, timezone="UTC")
    assert len(result.frame) == 1 and np.isnan(result.frame["snow_depth_cm"][0])
    assert [r.line for r in result.rejected] == [3, 4, 5]
    assert "not on the whole hour" in result.rejected[2].reason


def test_dst_gap_is_rejected_not_guessed(tmp_path):
    """A local time that daylight saving skips is refused with a reason."""
    path = write(tmp_path, "observed_at,air_temp_c\n2016-03-27T02:00:00,1\n"
                 "2016-03-27T03:00:00,2\n")
    result = read_canonical_weather(path, timezone="Europe/Oslo")
    assert len(result.frame) == 1
    assert "daylight saving" in result.rejected[0].reason


def test_daily_records(tmp_path):
    """A local_date column makes daily records."""
    path = write(tmp_path, "local_date,air_temp_min_c,air_temp_max_c,snowfall_cm,station\n"
                 "2016-01-19,-3.5,0.4,4,Sapporo\n")
    result = read_canonical_weather(path, timezone="Asia/Tokyo")
    assert result.kind == "weather_daily"
    row = result.frame.iloc[0]
    assert (row["station"], row["air_temp_max_c"], row["snowfall_cm"]) == ("Sapporo", 0.4, 4.0)
    assert row["local_date"] == pd.Timestamp("2016-01-19")


def test_site_column_mapping_and_units(tmp_path):
    """A site's [columns]/[units] read another layout, converting units."""
    path = write(tmp_path, "Time,TempF,Depth_mm\n2016-01-19 00:00,32,550\n")
    result = read_canonical_weather(
        path, timezone="UTC", columns={"observed_at": "Time", "air_temp_c": "TempF",
                                       "snow_depth_cm": "Depth_mm"},
        units={"air_temp_c": "degF", "snow_depth_cm": "mm"})
    assert result.frame["air_temp_c"][0] == pytest.approx(0.0)
    assert result.frame["snow_depth_cm"][0] == pytest.approx(55.0)
    assert sniff_canonical_weather(path, {"observed_at": "Time"})
    assert not sniff_canonical_weather(path)


def test_not_canonical_is_a_format_error(tmp_path):
    """A CSV without the time column is refused as a whole."""
    with pytest.raises(FormatError, match="observed_at"):
        read_canonical_weather(write(tmp_path, "a,b\n1,2\n"), timezone="UTC")


FORECAST_CSV = ("issued_at,kind,observed_at,air_temp_c,snow_depth_cm\n"
                "2016-01-18T18:00:00+09:00,forecast,2016-01-19T01:00:00+09:00,-1.5,62\n"
                "2016-01-18T18:00,forecast,2016-01-19T02:00:00+09:00,-1.0,62\n")


def test_forecast_rows_carry_their_issue_time(tmp_path):
    """kind = forecast makes a forecast file; issued_at is read like observed_at."""
    result = read_canonical_weather(write(tmp_path, FORECAST_CSV), timezone="Asia/Tokyo")
    assert result.kind == "weather_forecast_hourly" and not result.rejected
    assert result.frame["issued_at"].tolist() == [pd.Timestamp("2016-01-18T09:00Z")] * 2
    assert result.frame["observed_at"].tolist() == list(pd.to_datetime(
        ["2016-01-18T16:00Z", "2016-01-18T17:00Z"]))


@pytest.mark.parametrize("row, reason", [
    (",forecast,2016-01-19T03:00:00+09:00,-1,62", "no issued_at"),
    ("yesterday,forecast,2016-01-19T03:00:00+09:00,-1,62", "unreadable issued_at"),
    ("2016-01-18T18:00:00+09:00,guess,2016-01-19T03:00:00+09:00,-1,62",
     "'guess' is not one of observed, forecast"),
    ("2016-01-18T18:00:00+09:00,observed,2016-01-19T03:00:00+09:00,-1,62",
     "observed row in a file of forecasts"),
], ids=["no issue time", "bad issue time", "unknown kind", "observed among forecasts"])
def test_bad_forecast_rows_are_rejected(tmp_path, row, reason):
    """A forecast row without an issue time, an unknown kind, or an observation in
    a forecast file is rejected with its line; the good rows still load."""
    result = read_canonical_weather(write(tmp_path, FORECAST_CSV + row + "\n"),
                                    timezone="Asia/Tokyo")
    assert result.kind == "weather_forecast_hourly" and len(result.frame) == 2
    assert [r.line for r in result.rejected] == [4] and reason in result.rejected[0].reason


def test_kind_observed_stays_an_observation(tmp_path):
    """A kind column saying observed (or empty) keeps the file an observation file."""
    path = write(tmp_path, "kind,observed_at,air_temp_c\nobserved,2016-01-19T01:00Z,-1\n"
                 ",2016-01-19T02:00Z,-2\n")
    result = read_canonical_weather(path, timezone="UTC")
    assert result.kind == "weather_hourly" and len(result.frame) == 2


def test_daily_forecasts_are_a_format_error(tmp_path):
    """Forecast rows need hourly valid times."""
    path = write(tmp_path, "issued_at,kind,local_date,air_temp_mean_c\n"
                 "2016-01-18T18:00Z,forecast,2016-01-19,-1\n")
    with pytest.raises(FormatError, match="hourly forecasts only"):
        read_canonical_weather(path, timezone="UTC")
