"""Tests of corrugation.pipeline.ingest.traffic."""

import pandas as pd
import pytest

from corrugation.pipeline.ingest.records import COLUMNS, FormatError
from corrugation.pipeline.ingest.traffic import (
    read_canonical_traffic, read_passages, read_uci_hourly, sniff_canonical_traffic,
    sniff_passages, sniff_uci_hourly)

CHICAGO = "America/Chicago"
UCI_HEADER = ("holiday,temp,rain_1h,snow_1h,clouds_all,weather_main,weather_description,"
              "date_time,traffic_volume\n")


def utc(text):
    return pd.Timestamp(text, tz="UTC")


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def by_line(result):
    return result.frame.set_index("line")


# ----------------------------------------------------------------------------- real file

@pytest.fixture(scope="module")
def uci_path(shared_data):
    """The UCI I-94 hourly counts in ../shared/data."""
    return shared_data / "traffic" / "Metro_Interstate_Traffic_Volume.csv"


@pytest.fixture(scope="module")
def uci(uci_path):
    """The UCI file read once for the module, as an America/Chicago site."""
    return read_uci_hourly(uci_path, timezone=CHICAGO)


def test_uci_every_row_kept(uci):
    """All 48,204 data rows are returned, none rejected, in canonical columns."""
    assert list(uci.frame.columns) == COLUMNS["traffic_hourly"]
    assert len(uci.frame) == 48204
    assert uci.rejected == []
    assert uci.frame["line"].tolist() == list(range(2, 48206))
    assert str(uci.frame["hour_start"].dtype) == "datetime64[ns, UTC]"
    assert (uci.frame["station"] == "").all()
    assert uci.format == "uci-hourly"


def test_uci_duplicated_hours_not_collapsed(uci):
    """5,445 hours are on several rows (7,629 extra rows), all kept and noted."""
    per_hour = uci.frame.groupby("hour_start").size()
    assert (per_hour > 1).sum() == 5445
    assert int(uci.frame.duplicated("hour_start").sum()) == 7629
    assert any("5445 hours appear on more than one row (7629 extra rows)" in note
               for note in uci.notes)


def test_uci_span_and_maximum(uci):
    """First and last hours in UTC, and the 7,280 vehicles/h maximum at its hour."""
    frame = uci.frame
    assert frame["hour_start"].min() == utc("2012-10-02 14:00")  # 09:00 CDT
    assert frame["hour_start"].max() == utc("2018-10-01 04:00")  # 2018-09-30 23:00 CDT
    assert frame["vehicles"].min() == 0
    assert frame["vehicles"].max() == 7280
    peak = frame.loc[frame["vehicles"].idxmax()]
    assert peak["line"] == 31617  # 2017-03-09 16:00:00 CST
    assert peak["hour_start"] == utc("2017-03-09 22:00")


@pytest.mark.parametrize("line, hour_start, vehicles", [
    (2, "2012-10-02 14:00", 5545),      # 2012-10-02 09:00 CDT, first row
    (31617, "2017-03-09 22:00", 7280),  # 2017-03-09 16:00 CST, winter: UTC-6
    (48205, "2018-10-01 04:00", 954),   # 2018-09-30 23:00 CDT, last row
])
def test_uci_known_values(uci, line, hour_start, vehicles):
    """Known rows of the raw file land on the right UTC hour with their count."""
    row = by_line(uci).loc[line]
    assert row["hour_start"] == utc(hour_start)
    assert row["vehicles"] == vehicles


@pytest.mark.parametrize("lines, before, daylight, after, after_utc", [
    # 2012-11-04: 00:00 CDT on line 879, 01:00 on 880-881, 02:00 CST on 882
    ((880, 881), 879, "2012-11-04 06:00", 882, "2012-11-04 08:00"),
    # 2015-11-01: the next row is 03:00 CST
    ((19276,), 19275, "2015-11-01 06:00", 19277, "2015-11-01 09:00"),
    ((27864, 27865), 27863, "2016-11-06 06:00", 27866, "2016-11-06 08:00"),
    ((38676, 38677, 38678, 38679, 38680), 38675, "2017-11-05 06:00", 38681,
     "2017-11-05 08:00"),
])
def test_uci_fall_back_rows(uci, lines, before, daylight, after, after_utc):
    """The repeated local 01:00 of each November in the file is the daylight-time hour."""
    rows = by_line(uci)
    assert (rows.loc[list(lines), "hour_start"] == utc(daylight)).all()
    assert rows.loc[before, "hour_start"] == utc(daylight) - pd.Timedelta(hours=1)
    assert rows.loc[after, "hour_start"] == utc(after_utc)
    # No row becomes the standard-time 01:00: the duplicates stay duplicates.
    assert not (uci.frame["hour_start"] == utc(daylight) + pd.Timedelta(hours=1)).any()
    assert any("10 rows at a local time repeated" in note and str(lines[0]) in note
               for note in uci.notes)


@pytest.mark.parametrize("standard_line, standard_utc, daylight_line, daylight_utc", [
    (4188, "2013-03-10 06:00", 4189, "2013-03-10 08:00"),    # 00:00 CST, 03:00 CDT
    (12784, "2014-03-09 07:00", 12785, "2014-03-09 08:00"),  # 01:00 CST, 03:00 CDT
    (31674, "2017-03-12 07:00", 31675, "2017-03-12 08:00"),
    (42236, "2018-03-11 07:00", 42238, "2018-03-11 08:00"),
])
def test_uci_spring_forward_rows(uci, standard_line, standard_utc, daylight_line,
                                 daylight_utc):
    """Around each March change local 01:00 CST and 03:00 CDT are consecutive UTC hours."""
    rows = by_line(uci)
    assert rows.loc[standard_line, "hour_start"] == utc(standard_utc)
    assert rows.loc[daylight_line, "hour_start"] == utc(daylight_utc)


def test_uci_gaps_counted(uci):
    """11,976 hours are missing between the first and last hour, and the note says so."""
    hours = uci.frame["hour_start"]
    span = (hours.max() - hours.min()) / pd.Timedelta(hours=1) + 1
    assert span - hours.nunique() == 11976
    assert any(note.startswith("11976 hours missing between the first hour "
                               "2012-10-02T14:00Z and the last 2018-10-01T04:00Z")
               for note in uci.notes)


def test_uci_weather_columns_ignored_with_note(uci):
    """Weather columns are not read and a note names them with their units."""
    note = next(note for note in uci.notes if note.startswith("ignored columns"))
    for name in ("temp [K]", "rain_1h [mm]", "snow_1h [mm]", "weather_main", "holiday"):
        assert name in note
    assert "traffic_volume" not in note


def test_uci_real_file_sniffed(uci_path):
    """Only the uci_hourly sniffer claims the real file."""
    assert sniff_uci_hourly(uci_path)
    assert not sniff_passages(uci_path)
    assert not sniff_canonical_traffic(uci_path)


def test_uci_real_file_refused_by_other_readers(uci_path):
    """The passages and canonical readers refuse the UCI file."""
    with pytest.raises(FormatError, match="holds counts"):
        read_passages(uci_path, timezone=CHICAGO)
    with pytest.raises(FormatError, match="no column hour_start"):
        read_canonical_traffic(uci_path, timezone=CHICAGO)


# ----------------------------------------------------------------------------- uci_hourly

@pytest.mark.parametrize("row, reason", [
    ("None,270.1,0,0,90,Snow,light snow,2013-03-10 02:00:00,400",
     "local time 2013-03-10 02:00:00 does not exist in America/Chicago"),
    ("None,270.1,0,0,90,Snow,light snow,2013-03-10 04:00:00,-5",
     "negative vehicle count -5"),
    ("None,270.1,0,0,90,Snow,light snow,2013-03-10 04:00:00,many",
     "vehicle count 'many' is not a finite number"),
    ("None,270.1,0,0,90,Snow,light snow,2013-03-10 04:00:00,", "missing vehicle count"),
    ("None,270.1,0,0,90,Snow,light snow,10/03/2013 04:00,12", "not an ISO 8601"),
    ("None,270.1,0,0,2013-03-10 04:00:00,12", "expected 9 fields, got 6"),
])
def test_uci_bad_rows_rejected(tmp_path, row, reason):
    """Bad rows are rejected with their line and reason; the good row is kept."""
    path = write(tmp_path, "uci.csv", UCI_HEADER + row + "\n"
                 "None,270.1,0,0,90,Snow,light snow,2013-03-10 05:00:00,12.5\n")
    result = read_uci_hourly(path, timezone=CHICAGO)
    assert len(result.rejected) == 1
    assert result.rejected[0].line == 2
    assert reason in result.rejected[0].reason
    assert result.frame["line"].tolist() == [3]
    assert result.frame["vehicles"].tolist() == [12.5]  # a non-integer count is kept
    assert result.frame["hour_start"].tolist() == [utc("2013-03-10 10:00")]


def test_uci_without_count_column_refused(tmp_path):
    """A file without traffic_volume is not uci_hourly."""
    path = write(tmp_path, "weather.csv", "date_time,temp\n2013-03-10 05:00:00,270\n")
    with pytest.raises(FormatError, match="no column traffic_volume"):
        read_uci_hourly(path, timezone=CHICAGO)


# ----------------------------------------------------------------------------- passages

PASSAGE_LOG = """timestamp,direction,class
2016-01-19T08:05:00,N,car
2016-01-19T08:40:10,S,truck
2016-01-19 08:59:59,N,car
2016-01-19T11:15:00,S,car
2016-01-19T11:20:00,N,bus
"""


def test_passages_hourly_counts_and_zero_hours(tmp_path):
    """Vehicles are counted per hour; empty hours between passages are real zeros."""
    result = read_passages(write(tmp_path, "log.csv", PASSAGE_LOG), timezone=CHICAGO)
    frame = result.frame
    assert list(frame.columns) == COLUMNS["traffic_hourly"]
    assert frame["hour_start"].tolist() == [utc(f"2016-01-19 {h}:00")
                                            for h in (14, 15, 16, 17)]
    assert frame["vehicles"].tolist() == [3, 0, 0, 2]
    assert frame["line"].tolist() == [2, 5, 5, 5]  # a zero hour: the next passage's line
    assert result.rejected == []
    assert any("2 hours without a passage" in note for note in result.notes)
    assert any("direction, class not split" in note for note in result.notes)


@pytest.mark.parametrize("stamps", [
    ("2016-01-19T08:05:00", "2016-01-19T09:10:00"),              # local (CST, UTC-6)
    ("2016-01-19T14:05:00Z", "2016-01-19T15:10:00z"),
    ("2016-01-19T23:05:00+09:00", "2016-01-20T00:10:00+0900"),
    ("2016-01-19T08:05:00.250-06:00", "2016-01-19T09:10:00-06"),
])
def test_passages_offsets(tmp_path, stamps):
    """Local, Z and offset timestamps of the same instants give the same hours."""
    text = "passed_at,vehicle_class\n" + "".join(f"{s},car\n" for s in stamps)
    frame = read_passages(write(tmp_path, "log.csv", text), timezone=CHICAGO).frame
    assert frame["hour_start"].tolist() == [utc("2016-01-19 14:00"),
                                            utc("2016-01-19 15:00")]
    assert frame["vehicles"].tolist() == [1, 1]


def test_passages_fall_back_clock_going_back(tmp_path):
    """In a chronological log, the clock going back in the repeated hour means CST."""
    text = ("time\n"
            "2016-11-06T01:10:00\n"     # 01:10 CDT = 06:10Z
            "2016-11-06T01:50:00\n"     # 01:50 CDT = 06:50Z
            "2016-11-06T01:05:00\n"     # clock went back: 01:05 CST = 07:05Z
            "2016-11-06T01:55:00\n"     # 01:55 CST = 07:55Z
            "2016-11-06T02:10:00\n")    # 02:10 CST = 08:10Z
    result = read_passages(write(tmp_path, "log.csv", text), timezone=CHICAGO)
    frame = result.frame
    assert frame["hour_start"].tolist() == [utc(f"2016-11-06 0{h}:00") for h in (6, 7, 8)]
    assert frame["vehicles"].tolist() == [2, 2, 1]
    assert frame["line"].tolist() == [2, 4, 6]
    assert any("2 put in the second (standard-time) pass" in note for note in result.notes)


def test_passages_bad_rows_rejected_and_not_counted(tmp_path):
    """Unparseable, nonexistent and short rows are rejected with their lines."""
    text = ("timestamp,direction\n"
            "2016-03-13T01:30:00,N\n"
            "yesterday,N\n"
            "2016-03-13T02:30:00,N\n"   # skipped by the spring-forward change
            "\n"
            "2016-03-13T03:10:00\n"
            "2016-03-13T03:20:00,S\n")
    result = read_passages(write(tmp_path, "log.csv", text), timezone=CHICAGO)
    assert [(r.line, r.reason.split(" ")[0]) for r in result.rejected] == [
        (3, "time"), (4, "local"), (6, "expected")]
    assert "does not exist in America/Chicago" in result.rejected[1].reason
    # 01:30 CST = 07:30Z, 03:20 CDT = 08:20Z: consecutive UTC hours, no zero between.
    assert result.frame["hour_start"].tolist() == [utc("2016-03-13 07:00"),
                                                   utc("2016-03-13 08:00")]
    assert result.frame["vehicles"].tolist() == [1, 1]
    assert result.frame["line"].tolist() == [2, 7]


def test_passages_stations_counted_apart(tmp_path):
    """Each station has its own hours and zero hours, between its own passages."""
    text = ("site_id,timestamp\n"
            "B,2016-01-19T10:00:00Z\n"
            "A,2016-01-19T10:30:00Z\n"
            "A,2016-01-19T12:30:00Z\n"
            "B,2016-01-19T10:59:00Z\n")
    frame = read_passages(write(tmp_path, "log.csv", text), timezone="UTC").frame
    assert frame["station"].tolist() == ["A", "A", "A", "B"]
    assert frame["vehicles"].tolist() == [1, 0, 1, 2]
    assert frame["line"].tolist() == [3, 4, 4, 2]


def test_passages_local_hours_in_half_hour_zone(tmp_path):
    """Hours are local clock hours: in India they start at :30 UTC."""
    text = "timestamp\n2016-01-19T10:05:00\n2016-01-19T10:55:00\n2016-01-19T11:05:00\n"
    frame = read_passages(write(tmp_path, "log.csv", text), timezone="Asia/Kolkata").frame
    assert frame["hour_start"].tolist() == [utc("2016-01-19 04:30"),
                                            utc("2016-01-19 05:30")]
    assert frame["vehicles"].tolist() == [2, 1]


def test_passages_empty_log(tmp_path):
    """A log with only its header gives an empty canonical frame."""
    result = read_passages(write(tmp_path, "log.csv", "timestamp,direction\n"),
                           timezone=CHICAGO)
    assert result.frame.empty
    assert list(result.frame.columns) == COLUMNS["traffic_hourly"]


def test_passages_without_time_column_refused(tmp_path):
    """A log without a time column is refused with the names it looked for."""
    with pytest.raises(FormatError, match="no time column"):
        read_passages(write(tmp_path, "log.csv", "when,direction\nx,N\n"), timezone=CHICAGO)


# ----------------------------------------------------------------------------- canonical

@pytest.mark.parametrize("stamp", [
    "2016-01-19T17:00:00Z",
    "2016-01-19T17:00:00+00:00",
    "2016-01-20T02:00:00+09:00",
    "2016-01-19T11:00:00-0600",
    "2016-01-19 11:00:00",          # local CST
    "2016-01-19T11:00",
])
def test_canonical_offsets(tmp_path, stamp):
    """Offsets, Z and local times all give the same UTC hour."""
    path = write(tmp_path, "counts.csv", f"hour_start,vehicles\n{stamp},412\n")
    result = read_canonical_traffic(path, timezone=CHICAGO)
    assert result.rejected == []
    assert result.frame["hour_start"].tolist() == [utc("2016-01-19 17:00")]
    assert result.frame["vehicles"].tolist() == [412.0]
    assert result.frame["station"].tolist() == [""]
    assert result.format == "canonical"


@pytest.mark.parametrize("column", ["station", "site_id"])
def test_canonical_station_column(tmp_path, column):
    """The optional station or site_id column fills station."""
    path = write(tmp_path, "counts.csv", f"{column},hour_start,vehicles\n"
                 "I-94 W,2016-01-19T17:00:00Z,3\nI-94 E,2016-01-19T17:00:00Z,4\n")
    frame = read_canonical_traffic(path, timezone=CHICAGO).frame
    assert frame["station"].tolist() == ["I-94 W", "I-94 E"]


@pytest.mark.parametrize("row, reason", [
    ("2016-01-19T17:30:00Z,4", "is not the start of an hour"),
    ("2016-01-19T17:00:00Z,-1", "negative vehicle count -1"),
    ("2016-01-19T17:00:00Z,n/a", "vehicle count 'n/a' is not a finite number"),
    ("2016-01-19T17:00:00Z,inf", "vehicle count 'inf' is not a finite number"),
    ("2016-01-19T17:00:00Z,", "missing vehicle count"),
    (",4", "missing time"),
    ("2016-03-13T02:00:00,4", "does not exist in America/Chicago"),
    ("2016-01-19,4", "not an ISO 8601 date and time"),
])
def test_canonical_bad_rows_rejected(tmp_path, row, reason):
    """Bad rows are rejected with the line and the reason."""
    path = write(tmp_path, "counts.csv", f"hour_start,vehicles\n{row}\n"
                 "2016-01-19T18:00:00Z,7.5\n")
    result = read_canonical_traffic(path, timezone=CHICAGO)
    assert [r.line for r in result.rejected] == [2]
    assert reason in result.rejected[0].reason
    assert result.frame["vehicles"].tolist() == [7.5]


def test_canonical_fall_back_local_and_offset(tmp_path):
    """A repeated local 01:00 is the daylight hour; an offset reaches the second one."""
    path = write(tmp_path, "counts.csv", "hour_start,vehicles\n"
                 "2016-11-06 01:00:00,10\n2016-11-06T01:00:00-06:00,11\n")
    result = read_canonical_traffic(path, timezone=CHICAGO)
    assert result.frame["hour_start"].tolist() == [utc("2016-11-06 06:00"),
                                                   utc("2016-11-06 07:00")]
    assert any("1 rows at a local time repeated" in note for note in result.notes)


def test_canonical_both_station_columns_refused(tmp_path):
    """station and site_id together are ambiguous and refused."""
    path = write(tmp_path, "counts.csv", "hour_start,vehicles,station,site_id\n")
    with pytest.raises(FormatError, match="both station and site_id"):
        read_canonical_traffic(path, timezone=CHICAGO)


# ----------------------------------------------------------------------------- sniffers

@pytest.mark.parametrize("text, expected", [
    (UCI_HEADER + "None,288.28,0,0,40,Clouds,scattered clouds,2012-10-02 09:00:00,5545\n",
     (True, False, False)),
    (PASSAGE_LOG, (False, True, False)),
    ("hour_start,vehicles\n2016-01-19T17:00:00Z,412\n", (False, False, True)),
    ("site_id,hour_start,vehicles\nA,2016-01-19T17:00:00Z,412\n", (False, False, True)),
    ("hour_start,vehicles,speed\n2016-01-19T17:00:00Z,412,80\n", (False, False, False)),
    ("timestamp,direction\nnot a time,N\n", (False, False, False)),
    ("ts\n2016-01-19T08:05:00Z", (False, True, False)),  # one passage, no final newline
    ("date,tmax\n2014-01-01,-12\n", (False, False, False)),
])
def test_sniffers_claim_only_their_format(tmp_path, text, expected):
    """Each sniffer is True for its own format only."""
    path = write(tmp_path, "file.csv", text)
    assert (sniff_uci_hourly(path), sniff_passages(path),
            sniff_canonical_traffic(path)) == expected


def test_sniffers_refuse_binary_and_directories(tmp_path):
    """A binary file or a directory is no traffic format."""
    binary = tmp_path / "photo.jpg"
    binary.write_bytes(b"\xff\xd8\xff\xe0\x00\x10JFIF\x00" + b"\x00" * 100)
    for path in (binary, tmp_path):
        assert not (sniff_uci_hourly(path) or sniff_passages(path)
                    or sniff_canonical_traffic(path))


def test_sniffers_read_at_most_64_kb(tmp_path):
    """A header after 64 KB of blank lines is not seen."""
    path = write(tmp_path, "late.csv", "\n" * 70_000 + "hour_start,vehicles\n"
                 "2016-01-19T17:00:00Z,1\n")
    assert not sniff_canonical_traffic(path)


# ----------------------------------------------------------------------------- plain files

UCI_ROWS = ("None,270.1,0,0,90,Snow,light snow,2013-03-10 04:00:00,400\n",
            "None,270.1,0,0,90,Snow,light snow,2013-03-10 05:00:00,12.5\n",
            "None,270.1,0,0,90,Snow,light snow,2013-03-10 07:00:00,-3\n")


def write_bytes(tmp_path, name, text):
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8"))
    return path


def read_both(tmp_path, reader, text, field):
    """Read ``text`` as written and with ``field`` quoted (which only the csv module takes)."""
    assert '"' not in text
    plain = reader(write_bytes(tmp_path, "plain.csv", text), timezone=CHICAGO)
    quoted = reader(write_bytes(tmp_path, "quoted.csv", text.replace(field, f'"{field}"', 1)),
                    timezone=CHICAGO)
    pd.testing.assert_frame_equal(plain.frame, quoted.frame)
    assert plain.rejected == quoted.rejected
    assert plain.notes == quoted.notes
    return plain


@pytest.mark.parametrize("text, lines, rejected", [
    (UCI_HEADER + "".join(UCI_ROWS), [2, 3], [(4, "negative vehicle count -3")]),
    (UCI_HEADER + UCI_ROWS[0] + "\n\n" + UCI_ROWS[1] + UCI_ROWS[2] + "\n\n",
     [2, 5], [(6, "negative vehicle count -3")]),
    (UCI_HEADER + UCI_ROWS[0] + "None,270.1,0\n" + UCI_ROWS[1] + UCI_ROWS[2][:-4] + ",,-3\n",
     [2, 4], [(3, "expected 9 fields, got 3"), (5, "expected 9 fields, got 10")]),
    (UCI_HEADER + UCI_ROWS[0] + "   \n" + UCI_ROWS[1], [2, 4],
     [(3, "expected 9 fields, got 1")]),
    (UCI_HEADER + UCI_ROWS[0].replace(",400", ", 400\t") + UCI_ROWS[1].replace(
        ",2013", ",\u00a02013"), [2, 3], []),
    ("\ufeff" + (UCI_HEADER + "".join(UCI_ROWS)).replace("\n", "\r\n"), [2, 3],
     [(4, "negative vehicle count -3")]),
])
def test_uci_plain_file_read_as_by_csv_module(tmp_path, text, lines, rejected):
    """Blank, short, long, padded, CRLF and BOM files read alike with and without quotes."""
    result = read_both(tmp_path, read_uci_hourly, text, "light snow")
    assert result.frame["line"].tolist() == lines
    assert result.frame["vehicles"].tolist() == [400, 12.5]
    assert [(r.line, r.reason) for r in result.rejected] == rejected


def test_passages_line_of_spaces_is_a_row(tmp_path):
    """In a one-column log a line of spaces is a row without time, not a blank line."""
    text = "ts\n2016-01-19T08:05:00Z\n  \n\n2016-01-19T09:05:00Z\n"
    result = read_both(tmp_path, read_passages, text, "2016-01-19T09:05:00Z")
    assert [(r.line, r.reason) for r in result.rejected] == [(3, "missing time")]
    assert result.frame["line"].tolist() == [2, 5]


def test_canonical_plain_file_read_as_by_csv_module(tmp_path):
    """Padded station names, a blank line and a short row read alike with and without quotes."""
    text = ("station,hour_start,vehicles\n A ,2016-01-19T17:00:00Z,3\n\n"
            "B,2016-01-19T18:00:00Z, 4\nC,2016-01-19T19:00:00Z\n")
    result = read_both(tmp_path, read_canonical_traffic, text, "B")
    assert result.frame["station"].tolist() == ["A", "B"]
    assert result.frame["line"].tolist() == [2, 4]
    assert [(r.line, r.reason) for r in result.rejected] == [(5, "expected 3 fields, got 2")]


def test_passages_quoted_newline_counts_lines(tmp_path):
    """A quoted field spanning two lines moves the next row's line number by two."""
    text = ('timestamp,direction\n2016-01-19T08:05:00,"N\nS"\n'
            "2016-01-19T08:10:00,S,extra\n2016-01-19T08:20:00,N\n")
    result = read_passages(write(tmp_path, "log.csv", text), timezone=CHICAGO)
    assert [(r.line, r.reason) for r in result.rejected] == [(4, "expected 2 fields, got 3")]
    assert result.frame["vehicles"].tolist() == [2]
    assert result.frame["line"].tolist() == [2]


def test_blank_first_line_is_no_header(tmp_path):
    """A file whose first line is blank has no header line, as the csv module reads it."""
    with pytest.raises(FormatError, match="no header line"):
        read_canonical_traffic(write(tmp_path, "counts.csv", "\nhour_start,vehicles\n"),
                               timezone=CHICAGO)
