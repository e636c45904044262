"""Tests of corrugation.pipeline.ingest.records: the canonical rows' time rules."""

import datetime

import pandas as pd
import pytest

from corrugation.pipeline.ingest import records


@pytest.mark.parametrize("instant, expected", [
    ("2016-01-19T15:30Z", "2016-01-20"),   # 00:30 JST: the next local day
    ("2016-01-19T14:30Z", "2016-01-19"),   # 23:30 JST
    ("2016-01-19T15:00Z", "2016-01-19"),   # 00:00 JST ends hour 24 of the 19th
    ("2016-01-19T15:01Z", "2016-01-20"),
])
def test_hour_ending_local_dates(instant, expected):
    """The hour ending at an instant belongs to the site's local day (JMA's 01-24 h)."""
    dates = records.hour_ending_local_dates(pd.Series(pd.to_datetime([instant])), "Asia/Tokyo")
    assert str(dates.iloc[0].date()) == expected


def test_hour_ending_local_dates_keep_the_index():
    """Dates line up with the rows they were computed for."""
    instants = pd.Series(pd.to_datetime(["2016-01-19T15:30Z", "2016-01-19T14:30Z"]),
                         index=[7, 3])
    assert list(records.hour_ending_local_dates(instants, "Asia/Tokyo").index) == [7, 3]


def test_a_period_must_not_end_before_it_starts():
    """check_period names the two ends as given, with the error class asked for."""
    day = datetime.date(2016, 1, 19)
    records.check_period(day, day)
    with pytest.raises(ValueError, match="start 2016-01-20 is after end 2016-01-19"):
        records.check_period(day + datetime.timedelta(days=1), day)

    class Refused(Exception):
        pass
    with pytest.raises(Refused, match="--start 2016-01-20 is after --end 2016-01-19"):
        records.check_period(day + datetime.timedelta(days=1), day, ("--start", "--end"),
                             Refused)
