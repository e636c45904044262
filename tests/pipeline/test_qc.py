"""Tests of corrugation.pipeline.qc."""

import duckdb
import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from corrugation.pipeline import qc, store

#: The history's first migration, where the ``qc_flagged`` macro is defined.
_MACRO_CONNECTION = duckdb.connect()
_MACRO_CONNECTION.execute(next(sql for _, _, sql in store.MIGRATIONS if "qc_flagged" in sql))


def hourly(values, start="2016-01-19T00:00Z", column="air_temp_c", station="s"):
    """Hourly canonical-like rows of one element."""
    times = pd.date_range(start, periods=len(values), freq="h")
    return pd.DataFrame({"station": station, "observed_at": times, column: values,
                         "qc_flags": [[] for _ in values],
                         "line": np.arange(2, 2 + len(values))})


def flagged(frame, flag):
    """Lines whose flags contain ``flag``."""
    return [int(l) for l, f in zip(frame["line"], frame["qc_flags"]) if flag in f]


def checked(frame, check, *args):
    """The frame with one check's flags applied."""
    return qc.apply_flags(frame, check(frame, *args))


def test_range_flags_only_out_of_range_values():
    """Values outside the element's range get range:<element>; NaN is not flagged."""
    frame = hourly([-1.0, 80.0, np.nan, -70.0])
    frame = qc.apply_flags(frame, qc.check_range(frame, qc.RANGES["weather_hourly"]))
    assert flagged(frame, "range:air_temp_c") == [3, 5]


def test_step_flags_a_spike_once_and_a_step_at_its_start():
    """A spike flags the spiked hour only; a lasting jump flags its first hour."""
    spike = checked(hourly([-1.0, -1.2, 20.0, -1.3, -1.1]), qc.check_step, "observed_at")
    assert flagged(spike, "step:air_temp_c") == [4]
    step = checked(hourly([-1.0, -1.2, 15.0, 15.5, 15.2]), qc.check_step, "observed_at")
    assert flagged(step, "step:air_temp_c") == [4]


def test_step_ignores_gaps():
    """Hours that are not consecutive are not compared."""
    frame = hourly([-1.0, 20.0])
    frame.loc[1, "observed_at"] += pd.Timedelta(hours=5)
    assert flagged(checked(frame, qc.check_step, "observed_at"), "step:air_temp_c") == []


def test_persistence_flags_a_stuck_sensor():
    """12 identical hourly temperatures are a stuck sensor; 11 are not."""
    frame = checked(hourly([-1.0] * 12 + [-2.0] + [-3.0] * 11), qc.check_persistence,
                    "observed_at")
    assert flagged(frame, "persistence:air_temp_c") == list(range(2, 14))


def test_persistence_leaves_zero_traffic_alone():
    """A night of zero counts is real; six identical non-zero counts are stuck."""
    frame = hourly([0.0] * 8 + [42.0] * 6, column="vehicles")
    frame = frame.rename(columns={"observed_at": "hour_start"})
    frame = checked(frame, qc.check_persistence, "hour_start")
    assert flagged(frame, "persistence:vehicles") == list(range(10, 16))


def test_deduplicate_rejects_repeats_and_flags_conflicts():
    """Exact repeats are rejected; a conflict keeps the first row and flags it."""
    frame = hourly([1.0, 2.0, 3.0])
    frame = pd.concat([frame, frame.iloc[[0]].assign(line=9),
                       frame.iloc[[1]].assign(line=10, air_temp_c=5.0)], ignore_index=True)
    kept, rejections = qc.deduplicate(frame, ["station", "observed_at"], ["air_temp_c"])
    assert kept["line"].tolist() == [2, 3, 4]
    assert kept["qc_flags"].tolist() == [[], ["duplicate_conflict"], []]
    assert rejections[0] == (9, "duplicate of line 2")
    assert rejections[1][0] == 10 and "conflicts with line 3" in rejections[1][1]


def test_order_and_future():
    """A row earlier than one before it in the file is out of order; after now, future."""
    frame = hourly([1.0, 2.0, 3.0])
    frame.loc[2, "observed_at"] = frame.loc[0, "observed_at"] - pd.Timedelta(hours=1)
    frame = checked(frame, qc.check_order, "observed_at")
    assert flagged(frame, "out_of_order") == [4]
    frame = checked(frame, qc.check_future, "observed_at", pd.Timestamp("2016-01-19T00:30Z"))
    assert flagged(frame, "future") == [3]


@pytest.mark.parametrize("values, snow_cm, unit", [
    ([271.1, 272.0, 273.4], 0.0, "kelvin"),
    ([62.0, 75.5, 81.0], 0.0, "fahrenheit"),
    ([28.0, 30.5, 33.0], 60.0, "fahrenheit"),
])
def test_temperature_units(values, snow_cm, unit):
    """Temperatures that only make sense in kelvin or degF are flagged with a note."""
    frame = hourly(values).assign(snow_depth_cm=snow_cm)
    found, notes = qc.check_temperature_units(frame)
    frame = qc.apply_flags(frame, found)
    assert all(f"unit_{unit}:air_temp_c" in f for f in frame["qc_flags"])
    assert unit in notes[0]


@pytest.mark.parametrize("values, snow_cm", [([-5.0, -1.0, 2.0], 60.0),
                                             ([28.0, 30.5, 33.0], 0.0)])
def test_celsius_temperatures_pass_unit_check(values, snow_cm):
    """Winter degC with snow, and a hot summer without, raise no unit flag."""
    found, notes = qc.check_temperature_units(hourly(values).assign(snow_depth_cm=snow_cm))
    assert not notes and not any(mask.any() for mask in found.values())


_FLAG = st.one_of(st.sampled_from(["duplicate_conflict", "future", "range:air_temp_c",
                                   "step:snow_depth_cm", "persistence:vehicles"]),
                  st.text(alphabet="abc:_", max_size=8))


@settings(max_examples=200, deadline=None)
@given(flags=st.lists(_FLAG, max_size=5),
       element=st.sampled_from(["air_temp_c", "snow_depth_cm", "vehicles", "c"]))
def test_flagged_is_the_history_macro(flags, element):
    """qc.flagged and the history's SQL macro qc_flagged agree on any flag list."""
    con = _MACRO_CONNECTION
    in_sql = con.execute("SELECT qc_flagged(?::VARCHAR[], ?)", [flags, element]).fetchone()[0]
    assert qc.flagged(flags, element) is bool(in_sql)


@pytest.mark.parametrize("flags", [None, float("nan"), []])
def test_no_flags_mark_nothing(flags):
    """A row read without flags (None, NaN) or with none marks no value."""
    assert qc.flagged(flags, "air_temp_c") is False
