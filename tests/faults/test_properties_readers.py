"""Generated inputs (Hypothesis): every reader, the QC and the timestamp parsers.

Each reader gets files made from its format's own header and sample rows, with
cells replaced by generated text (numbers, markers, dates from year 1 to 9999,
garbage) and whole lines replaced by generated text. The properties:

* the reader returns a ``ReadResult`` or raises its documented channel
  (``FormatError``, a ``ValueError``, or ``UnicodeDecodeError`` for the text
  readers; ``ValueError`` for the lab profile); nothing else escapes;
* no row is kept with a missing instant, an instant outside ``records.YEARS`` or
  a line number outside the file; counts are exact where a row is a line
  (canonical weather, canonical traffic): rows in = kept + rejected;
* QC keeps or rejects every row (rows in = rows out + duplicates rejected) and
  never raises on NaN, infinities or repeated times;
* the frame-name and CLI-date parsers give None / a refusal, or a time inside
  ``records.YEARS``.

Examples per CI run: the ``ci`` profile (tests/faults/conftest.py), 200 per test;
each ``*_deep`` test, marked slow and long, runs 300 more (``make test`` leaves the
long ones out, CI's second run, ``make test-long``, runs them). Failing examples found while
writing these are kept as ``@example`` regression cases.
"""

import argparse
import datetime
import io
import os
import pathlib
import tempfile

import numpy as np
import pandas as pd
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from PIL import Image

from corrugation.cli.arguments import date as cli_date
from corrugation.pipeline.ingest import (canonical_weather, ghcn, jma_etrn, jma_obsdl,
                                         lab_profile, load, photos, sukayu, traffic)
from corrugation.pipeline.ingest.records import YEARS, FormatError

DEEP = 300
ZONE = "Asia/Tokyo"

# -------------------------------------------------------------------- generated text

#: Cells a field may become: markers the formats use, numbers at the edges, garbage.
MARKERS = ["", "-1.5", "0", "61", "nan", "inf", "-inf", "-9999", "///", "×", "--", "#",
           "]", ")", "x", "1e308", "-0", "99999999", "4", "8", "1", "2"]
cells = st.one_of(st.sampled_from(MARKERS),
                  st.text(alphabet="0123456789-+.eE:T/ xZ", max_size=14),
                  st.floats(allow_nan=True, allow_infinity=True).map(repr))
#: Dates and instants of any year, in the layouts the readers write.
days = st.dates(min_value=datetime.date(1, 1, 1), max_value=datetime.date(9999, 12, 31))
stamps = st.one_of(
    days.map(lambda d: f"{d.year:04d}-{d.month:02d}-{d.day:02d}"),
    days.map(lambda d: f"{d.year}/{d.month}/{d.day} 6:00:00"),
    days.map(lambda d: f"{d.year:04d}{d.month:02d}{d.day:02d}"),
    days.map(lambda d: f"{d.year:04d}-{d.month:02d}-{d.day:02d}T06:00:00+09:00"),
    days.map(lambda d: f"{d.year:04d}-{d.month:02d}-{d.day:02d} 06:00:00"),
    st.sampled_from(["yesterday", "2021/2/30 6:00:00", "2016-13-01", "24:00", ""]))
#: A whole line of generated text (no line end, no quote: a row stays one line).
junk_lines = st.text(alphabet=st.characters(blacklist_characters='\r\n"\x00',
                                            blacklist_categories=("Cs",)), max_size=60)


def mutated_lines(samples, separator, date_field=None):
    """Lines made from ``samples`` (a format's data lines) with generated cells, a
    generated date in field ``date_field``, or replaced by generated text."""
    def mutate(args):
        base, changes, stamp = args
        fields = base.split(separator)
        for index, cell in changes:
            fields[index % len(fields)] = cell
        if date_field is not None and stamp is not None:
            fields[date_field] = stamp
        return separator.join(fields)
    line = st.tuples(st.sampled_from(samples),
                     st.lists(st.tuples(st.integers(0, 40), cells), max_size=4),
                     st.none() | stamps).map(mutate)
    return st.lists(st.one_of(line, line, line, junk_lines), min_size=0, max_size=12)


def written(name, text, encoding="utf-8"):
    """``text`` written to a fresh temporary folder as ``name``; (folder, path)."""
    folder = tempfile.TemporaryDirectory()
    path = pathlib.Path(folder.name) / name
    path.write_bytes(text.encode(encoding, errors="replace"))
    return folder, path


def check_result(result, lines_in):
    """The kept rows have an instant inside YEARS and a line inside the file."""
    frame = result.frame
    time = next(c for c in ("observed_at", "local_date", "hour_start") if c in frame)
    assert frame[time].notna().all(), frame[time]
    years = frame[time].dt.year
    assert ((years >= YEARS[0] - 1) & (years <= YEARS[1] + 1)).all(), years
    assert frame["line"].between(1, lines_in).all()
    for rejection in result.rejected:
        assert rejection.line is None or 1 <= rejection.line <= lines_in
        assert "\n" not in rejection.reason


def read_or_refuse(reader, path, lines_in, **kwargs):
    """Run ``reader``; a refusal through the documented channel is fine."""
    try:
        result = reader(path, **kwargs)
    except (FormatError, UnicodeDecodeError):
        return None
    check_result(result, lines_in)
    return result


def twice(check, strategy, *examples):
    """(the ci test, the deep test: marked slow and long) of one property."""
    test = given(strategy)(check)
    for value in examples:
        test = example(value)(test)
    deep = settings(max_examples=DEEP)(given(strategy)(check))
    return test, pytest.mark.long(pytest.mark.slow(deep))


# -------------------------------------------------------------------- canonical CSVs

WEATHER_HEADER = "observed_at,air_temp_c,snow_depth_cm,snowfall_cm,station"
WEATHER_ROWS = ["2016-01-19T01:00:00+09:00,-1.5,61,0.5,Sapporo",
                "2016-01-19T02:00:00+09:00,-0.8,,0.0,Sapporo"]


def check_canonical_weather(lines):
    """Canonical weather: refused whole or every data line kept or rejected once."""
    text = WEATHER_HEADER + "\n" + "\n".join(lines) + "\n"
    folder, path = written("w.csv", text)
    with folder:
        result = read_or_refuse(canonical_weather.read_canonical_weather, path,
                                len(lines) + 1, timezone=ZONE)
    if result is not None:
        data = [line for line in lines if line.strip() and not line.lstrip().startswith("#")]
        assert len(result.frame) + len(result.rejected) == len(data)


test_canonical_weather, test_canonical_weather_deep = twice(
    check_canonical_weather, mutated_lines(WEATHER_ROWS, ",", date_field=0),
    ["0001-01-01T00:00:00+09:00,1,1,1,a"], ["2262-01-01T00:00:00+09:00,1,1,1,a"],
    ["9999-12-31T23:00:00,1,1,1,a"])

TRAFFIC_HEADER = "station,hour_start,vehicles"
TRAFFIC_ROWS = ["I-94 W,2016-01-19T17:00:00Z,412", "I-94 W,2016-01-19 13:00:00,97"]


def check_canonical_traffic(lines):
    """Canonical traffic: refused whole or every non-empty line kept or rejected;
    kept counts are finite and not negative."""
    folder, path = written("t.csv", TRAFFIC_HEADER + "\n" + "\n".join(lines) + "\n")
    with folder:
        result = read_or_refuse(traffic.read_canonical_traffic, path, len(lines) + 1,
                                timezone=ZONE)
    if result is not None:
        assert len(result.frame) + len(result.rejected) == sum(1 for line in lines if line)
        vehicles = result.frame["vehicles"]
        assert (np.isfinite(vehicles) & (vehicles >= 0)).all()


test_canonical_traffic, test_canonical_traffic_deep = twice(
    check_canonical_traffic, mutated_lines(TRAFFIC_ROWS, ",", date_field=1),
    ["a,1678-01-01T00:00:00Z,5", "a,2016-01-19T00:00:00Z,5"])

UCI_HEADER = ("holiday,temp,rain_1h,snow_1h,clouds_all,weather_main,weather_description,"
              "date_time,traffic_volume")
UCI_ROWS = ["None,288.28,0.0,0.0,40,Clouds,scattered clouds,2012-10-02 09:00:00,5545",
            "None,289.36,0.0,0.0,75,Clouds,broken clouds,2012-10-02 10:00:00,4516"]


def check_uci(lines):
    """UCI hourly: refused whole, or kept rows valid (instant, line, count)."""
    folder, path = written("u.csv", UCI_HEADER + "\n" + "\n".join(lines) + "\n")
    with folder:
        result = read_or_refuse(traffic.read_uci_hourly, path, len(lines) + 1,
                                timezone="America/Chicago")
    if result is not None:
        assert (result.frame["vehicles"] >= 0).all()


test_uci_hourly, test_uci_hourly_deep = twice(
    check_uci, mutated_lines(UCI_ROWS, ",", date_field=7))

PASSAGE_HEADER = "timestamp,direction,vehicle_class"
PASSAGE_ROWS = ["2016-01-19 07:03:12,north,car", "2016-01-19 08:10:00,south,truck"]


def check_passages(lines):
    """Passage logs: refused whole, or hourly counts of at most the passages read,
    with at most MAX_SILENT_HOURS zero hours per passage."""
    folder, path = written("p.csv", PASSAGE_HEADER + "\n" + "\n".join(lines) + "\n")
    with folder:
        result = read_or_refuse(traffic.read_passages, path, len(lines) + 1,
                                timezone=ZONE)
    if result is not None:
        assert result.frame["vehicles"].sum() <= len(lines)
        assert len(result.frame) <= (traffic.MAX_SILENT_HOURS + 1) * max(1, len(lines))


test_passages, test_passages_deep = twice(
    check_passages, mutated_lines(PASSAGE_ROWS, ",", date_field=0),
    ["1678-06-15 12:00:00,n,car", "2016-01-19 01:10:00,n,car"])

# -------------------------------------------------------------------- real formats

SHARED = pathlib.Path(__file__).resolve().parents[2].parent / "shared" / "data" / "weather"


def needs_shared(check):
    """The property skips without ../shared/data, unless CI requires it."""
    def run(lines):
        if not SHARED.is_dir():
            if os.environ.get("CORRUGATION_REQUIRE_SHARED_DATA") == "1":
                pytest.fail(f"CORRUGATION_REQUIRE_SHARED_DATA=1 but {SHARED} is missing")
            pytest.skip(f"real data not found at {SHARED}")
        check(lines)
    run.__doc__, run.__name__ = check.__doc__, check.__name__
    return run


def _head(relative, count, encoding="utf-8-sig"):
    path = SHARED / relative
    if not path.is_file():
        return [""] * count
    return path.read_bytes().decode(encoding).splitlines()[:count]


OBSDL = _head("jma_obsdl/standard.csv", 8, "cp932")


@needs_shared
def check_obsdl(lines):
    """JMA obsdl (cp932): refused whole, or kept rows valid."""
    text = "\r\n".join(OBSDL[:5] + lines) + "\r\n"
    folder, path = written("obsdl.csv", text, "cp932")
    with folder:
        read_or_refuse(jma_obsdl.read_jma_obsdl, path, len(lines) + 5)


test_jma_obsdl, test_jma_obsdl_deep = twice(
    check_obsdl, mutated_lines(OBSDL[5:], ",", date_field=0),
    ["9999/1/15 6:00:00,1,8,1,,,1,1"], ["2262/1/1 1:00:00,1,8,1,,,1,1"])

ETRN = _head("jma_etrn_scraped/石狩地方札幌2020_1.csv", 4)


@needs_shared
def check_etrn(lines):
    """JMA etrn daily table: refused whole, or kept rows valid."""
    folder, path = written("石狩地方札幌2020_1.csv", "\n".join(ETRN[:1] + lines) + "\n")
    with folder:
        read_or_refuse(jma_etrn.read_jma_etrn, path, len(lines) + 1)


test_jma_etrn, test_jma_etrn_deep = twice(check_etrn, mutated_lines(ETRN[1:], ",", 0))

SUKAYU = _head("jma_sukayu/sukayu_historical_obs_daily.csv", 4)


@needs_shared
def check_sukayu(lines):
    """Sukayu daily table: refused whole, or kept rows valid."""
    folder, path = written("sukayu.csv", "\n".join(SUKAYU[:1] + lines) + "\n")
    with folder:
        read_or_refuse(sukayu.read_sukayu, path, len(lines) + 1)


test_sukayu, test_sukayu_deep = twice(
    check_sukayu, mutated_lines(SUKAYU[1:], "\t", date_field=1))

GHCN = _head("ghcn_daily/USW00014922_MSP_2014_long.csv", 6)


@needs_shared
def check_ghcn_long(lines):
    """GHCN-Daily long: refused whole, or kept rows valid."""
    folder, path = written("ghcn.csv", "\n".join(GHCN[:1] + lines) + "\n")
    with folder:
        read_or_refuse(ghcn.read_ghcn_long, path, len(lines) + 1)


test_ghcn_long, test_ghcn_long_deep = twice(
    check_ghcn_long, mutated_lines(GHCN[1:], ",", date_field=0), ["29990107,TMAX,-1,,,W,"])


def dly_line(station, year, month, element, values):
    """One fixed-width .dly line with generated day values."""
    text = f"{station:<11}{year:04d}{month:02d}{element:<4}"
    for day in range(31):
        text += f"{values[day % len(values)]:>5}"[:5] + "   "
    return text


dly_lines = st.lists(st.one_of(
    st.builds(dly_line, st.sampled_from(["USW00014922", "JA000047412", "x"]),
              st.integers(0, 9999), st.integers(0, 13),
              st.sampled_from(["TMAX", "TMIN", "SNOW", "SNWD", "PRCP", "XXXX"]),
              st.lists(st.one_of(st.integers(-99999, 99999).map(str), cells),
                       min_size=1, max_size=31)),
    junk_lines), max_size=8)


def check_ghcn_dly(lines):
    """GHCN-Daily .dly: refused whole, or kept rows valid."""
    folder, path = written("x.dly", "\n".join(lines) + "\n")
    with folder:
        read_or_refuse(ghcn.read_ghcn_dly, path, max(1, len(lines)))


test_ghcn_dly, test_ghcn_dly_deep = twice(check_ghcn_dly, dly_lines)

PROFILE_ROWS = ["0.0,0.0012", "0.01,0.0015", "0.02,-0.0003"]


def check_lab_profile(lines):
    """The rig's profile reader: a LabProfile of finite numbers, or a ValueError."""
    folder, path = written("p.csv", "distance_m,height_mm\n" + "\n".join(lines) + "\n")
    with folder:
        try:
            record = lab_profile.read_lab_profile(path)
        except ValueError:
            return
    assert np.isfinite(record.abscissa).all() and np.isfinite(record.height_m).all()


test_lab_profile, test_lab_profile_deep = twice(
    check_lab_profile, mutated_lines(PROFILE_ROWS, ","))

# -------------------------------------------------------------------- QC

qc_rows = st.lists(st.tuples(
    st.integers(0, 30),  # hour
    st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(np.nan)),
    st.one_of(st.floats(-10, 300), st.just(np.nan), st.just(np.inf)),
    st.sampled_from(["", "a", "b"])), max_size=30)


def check_qc(rows):
    """QC of hourly weather rows with NaN, infinities, repeats and disorder: every
    row is kept (with flags, each a string) or rejected as a duplicate."""
    frame = pd.DataFrame({
        "station": [r[3] for r in rows],
        "observed_at": pd.to_datetime([pd.Timestamp("2016-01-19", tz="UTC")
                                       + pd.Timedelta(hours=r[0]) for r in rows],
                                      utc=True).as_unit("ns"),
        "air_temp_c": [r[1] for r in rows], "snow_depth_cm": [r[2] for r in rows],
        "snowfall_cm": [0.0] * len(rows), "qc_flags": [[] for _ in rows],
        "line": list(range(2, len(rows) + 2))}, columns=[
            "station", "observed_at", "air_temp_c", "snow_depth_cm", "snowfall_cm",
            "qc_flags", "line"])
    out, rejections, _ = load._quality_control(
        "weather_hourly", frame, pd.Timestamp("2016-01-20", tz="UTC"),
        cut_line=len(rows) + 1)
    assert len(out) + len(rejections) == len(rows)
    assert all(isinstance(flag, str) for flags in out["qc_flags"] for flag in flags)


test_qc, test_qc_deep = twice(check_qc, qc_rows)

# -------------------------------------------------------------------- timestamps

@given(st.text(max_size=40) | stamps.map(lambda s: s.replace("-", "").replace(":", "")
                                        .replace(" ", "_").replace("T", "_") + ".jpg"))
def test_frame_name_times_are_none_or_inside_the_years_read(name):
    """A frame's file name gives no time, or one inside records.YEARS."""
    found = photos._filename_time(name)
    assert found is None or YEARS[0] <= found[0].year <= YEARS[1]


def exif_frame(text):
    exif = Image.Exif()
    exif.get_ifd(0x8769)[36867] = text
    buffer = io.BytesIO()
    Image.new("RGB", (8, 8)).save(buffer, "JPEG", exif=exif)
    return buffer.getvalue()


exif_texts = st.one_of(
    days.map(lambda d: f"{d.year:04d}:{d.month:02d}:{d.day:02d} 12:00:00"),
    st.text(alphabet=st.characters(max_codepoint=127, blacklist_characters="\x00"),
            max_size=25))


@settings(max_examples=100)
@given(exif_texts)
@example("0001:01:01 00:00:00")
@example("9999:12:31 23:59:59")
def test_an_exif_time_is_a_frame_time_inside_the_years_or_a_refusal(text):
    """A frame whose DateTimeOriginal is any text: catalogued inside records.YEARS or
    refused with a reason; frames in = catalogued + refused."""
    with tempfile.TemporaryDirectory() as folder:
        (pathlib.Path(folder) / "frame.jpg").write_bytes(exif_frame(text))
        result = photos.catalog_photos(folder, timezone=ZONE)
    assert len(result.frame) + len(result.rejected) == 1
    assert result.frame["captured_at"].dt.year.between(YEARS[0] - 1, YEARS[1] + 1).all()


@given(st.text(max_size=12) | days.map(datetime.date.isoformat))
@example("0001-01-01")
@example("9999-12-31")
def test_a_cli_date_is_inside_the_years_read_or_refused(text):
    """--date/--start/--end: a date inside records.YEARS, or a one-line refusal."""
    try:
        day = cli_date(text)
    except argparse.ArgumentTypeError as exc:
        assert "\n" not in str(exc)
        return
    assert YEARS[0] <= day.year <= YEARS[1]
