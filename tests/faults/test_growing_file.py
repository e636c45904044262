"""Fault injection: a file that grows while it is read.

A CSV being appended to while ingest reads it must never leave a corrupt row: the
file is either refused whole ("changed while it was read", nothing of it loaded) or
loaded whole, and once it stops changing a later run loads every row as written.
"""

import threading
import time

import pandas as pd
import pytest

from corrugation.pipeline import store
from corrugation.pipeline.ingest import canonical_weather, traffic

from faultkit import assert_counts, ingest, stored_reasons

HEADERS = {"weather": "observed_at,air_temp_c,snow_depth_cm,snowfall_cm\n",
           "traffic": "hour_start,vehicles\n"}
READERS = {"weather": (canonical_weather, "read_canonical_weather"),
           "traffic": (traffic, "read_canonical_traffic")}
TABLE = {"weather": ("weather_hourly_obs", "observed_at", "air_temp_c"),
         "traffic": ("traffic_hourly_obs", "hour_start", "vehicles")}


def row(kind, hour):
    """The file's row of one hour (hours from 2016-01-19 01:00 JST, 0-based)."""
    day, h = divmod(hour + 1, 24)
    stamp = f"2016-01-{19 + day:02d}T{h:02d}:00:00+09:00"
    if kind == "weather":
        return f"{stamp},-1.{hour % 10},{60 + hour % 5},0.5\n"
    return f"{stamp},{100 + hour}\n"


def loaded(db, kind):
    """{instant: value} of the table."""
    table, time_column, value = TABLE[kind]
    with store.reader(db) as con:
        return dict(con.execute(f"SELECT {time_column}, {value} FROM {table}").fetchall())


@pytest.mark.parametrize("kind", ["weather", "traffic"])
@pytest.mark.parametrize("when", ["before-the-read", "after-the-read"])
def test_growth_while_read_refuses_the_file_then_it_loads_whole(env, tmp_path, monkeypatch,
                                                                kind, when):
    """A half-written line appended while the reader runs: refused whole, nothing
    loaded; the completed file on the next run: every row, as written."""
    path = tmp_path / f"{kind}.csv"
    path.write_text(HEADERS[kind] + "".join(row(kind, h) for h in range(5)))
    tail = row(kind, 5)
    module, name = READERS[kind]
    real = getattr(module, name)

    def growing_reader(*args, **kwargs):
        if when == "before-the-read":
            with open(path, "a") as handle:
                handle.write(tail[: len(tail) // 2])
        result = real(*args, **kwargs)
        if when == "after-the-read":
            with open(path, "a") as handle:
                handle.write(tail[: len(tail) // 2])
        return result

    monkeypatch.setattr(module, name, growing_reader)
    report = ingest(env, kind, path, format_name="canonical")
    assert "the file changed while it was read" in report.error
    assert report.rejected == 1 and report.accepted == report.flagged == 0
    assert any("changed while it was read" in r for _, r in stored_reasons(env[1], path))
    assert loaded(env[1], kind) == {}
    monkeypatch.setattr(module, name, real)
    with open(path, "a") as handle:  # the writer finishes the line
        handle.write(tail[len(tail) // 2:])
    again = ingest(env, kind, path, format_name="canonical")
    assert again.error == "" and (again.accepted, again.flagged, again.rejected) == (6, 0, 0)
    assert len(loaded(env[1], kind)) == 6


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["weather", "traffic"])
def test_a_file_appended_by_another_thread_never_gives_a_corrupt_row(env, tmp_path, kind):
    """A writer thread appends rows in pieces while ingest runs again and again: every
    stored value is the value the finished file has for that hour, every run's counts
    add up, and the last run, on the finished file, has every row."""
    rows = 150
    path = tmp_path / f"{kind}.csv"
    path.write_text(HEADERS[kind] + row(kind, 0))
    done = threading.Event()

    def writer():
        for hour in range(1, rows):
            text = row(kind, hour)
            with open(path, "a") as handle:
                handle.write(text[:7])
                handle.flush()
                time.sleep(0.002)  # a reader may see half a line
                handle.write(text[7:])
            time.sleep(0.008)  # ... or a stable file between lines
        done.set()

    expected_by_time = {pd.Timestamp(row(kind, h).split(",")[0]):
                        float(row(kind, h).split(",")[1]) for h in range(rows)}
    table, time_column, value = TABLE[kind]
    _, db, _ = env

    def check_no_corrupt_row():
        """Every stored value without a QC flag is the finished file's value."""
        with store.reader(db) as con:
            for instant, number, flags in con.execute(
                    f"SELECT {time_column}, {value}, qc_flags FROM {table}").fetchall():
                if not flags:
                    assert number == pytest.approx(expected_by_time[pd.Timestamp(instant)])

    thread = threading.Thread(target=writer)
    thread.start()
    reports = []
    try:
        while not done.is_set() and len(reports) < 200:
            reports.append(ingest(env, kind, path, format_name="canonical"))
            if not reports[-1].error:
                check_no_corrupt_row()
    finally:
        thread.join()
    final = ingest(env, kind, path, format_name="canonical")
    assert final.error == "" and final.rejected == 0 and final.flagged == 0
    assert final.accepted == rows
    refused = sum(bool(r.error) for r in reports)
    assert all("changed while it was read" in r.error for r in reports if r.error)
    print(f"{kind}: {len(reports)} runs during the writes, {refused} refused as changing, "
          f"{len(reports) - refused} loaded")
    with store.reader(db) as con:
        stored = con.execute(f"SELECT {value}, qc_flags FROM {table} ORDER BY "
                             f"{time_column}").fetchall()
    expected = [float(row(kind, h).split(",")[1]) for h in range(rows)]
    assert [v for v, _ in stored] == pytest.approx(expected)
    assert all(flags == [] for _, flags in stored)  # the last run replaced every row
    assert_counts(final, rows)
