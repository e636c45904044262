"""Readers of NOAA GHCN-Daily, in its long ("by_year") and fixed-width (``.dly``) layouts.

Both layouts hold one value per station, date and element; the readers pivot the
elements into one canonical row per station and date.

Long layout (``read_ghcn_long``)
    Comma-separated, one element value per line. NOAA's ``by_year`` files have no header
    and eight fields: station id, date ``YYYYMMDD``, element, value, M-flag, Q-flag,
    S-flag, observation time ``HHMM``. The shared extract drops the id and renames the
    other seven ``date,attr,value,a,b,c,d``; its station id is then taken from the file
    name (``USW00014922_MSP_2014_long.csv`` -> ``USW00014922``), or ``""`` when the name
    starts with none. Missing values are simply absent rows.
Fixed-width layout (``read_ghcn_dly``)
    One line per station, month and element (GHCN-Daily readme, section III): ID columns
    1-11, YEAR 12-15, MONTH 16-17, ELEMENT 18-21, then for each day 1..31 VALUE (5
    characters), MFLAG, QFLAG, SFLAG (one each), so a full line has 269 characters.
    ``-9999`` marks a missing value and fills the days a month does not have.
Elements read (others, PRCP, AWND, WT**..., are skipped and counted in the notes)
    TMAX, TMIN, TAVG [tenths of °C] -> ``air_temp_max_c``, ``air_temp_min_c``,
    ``air_temp_mean_c`` [°C]; SNOW [mm of snowfall] -> ``snowfall_cm``; SNWD [mm of
    depth] -> ``snow_depth_cm`` [cm]. Without TAVG the mean stays NaN: it is not
    computed from TMAX and TMIN.
Flags
    A non-blank Q-flag means the value failed a NOAA quality check: it is kept and
    flagged ``ghcn_qflag_<letter>:<column>``. M-flag ``T`` on SNOW or SNWD is a trace:
    the value is 0 and flagged ``ghcn_trace:<column>``. Flags name their column so that
    QC sets aside that value and not the whole day (``docs/SCHEMA.md``). Other M-flags
    (``H`` from hourly values, ``L`` lagged, ``P`` missing presumed zero...) say how a
    value was measured, not whether it passed QC: they are counted in the notes, not
    flagged. The S-flag (data source) and the observation time are not read.
Rows
    ``local_date`` is the GHCN observation date (the station's local day) as naive
    midnight, so the ``timezone`` argument is unused. ``line`` is the line of the first
    row of a read element (TMAX, TMIN, TAVG, SNOW, SNWD) that gave a value for that
    station and date; in a ``.dly`` file, that is the first such station-month-element
    line. When the file's last line has no line end (it may be cut inside a value),
    the rows holding one of its values are flagged ``unterminated_line``, since their
    ``line`` may name another. A second value of the same element for a station and
    date cannot sit in the row: it is rejected, naming the line kept; when the two
    values differ, the kept row is also flagged ``duplicate_conflict``, as the other
    readers' rows are.
"""

import calendar
import collections
import dataclasses
import datetime
import math
import pathlib
import re

import pandas as pd

from corrugation.pipeline.ingest.records import (COLUMNS, UNTERMINATED, FormatError,
                                                 ReadResult, Rejection, year_outside)

FORMAT_LONG = "ghcn-long"
FORMAT_DLY = "ghcn-dly"
KIND = "weather_daily"
SNIFF_BYTES = 64 * 1024

TENTHS_PER_DEGREE_C = 10
MM_PER_CM = 10
# Element -> (canonical column, divisor to the canonical unit). Dividing by 10, not
# multiplying by 0.1, gives the nearest double: -171 / 10 == -17.1 exactly as written.
ELEMENTS = {
    "TMAX": ("air_temp_max_c", TENTHS_PER_DEGREE_C),
    "TMIN": ("air_temp_min_c", TENTHS_PER_DEGREE_C),
    "TAVG": ("air_temp_mean_c", TENTHS_PER_DEGREE_C),
    "SNOW": ("snowfall_cm", MM_PER_CM),
    "SNWD": ("snow_depth_cm", MM_PER_CM),
}
MISSING_VALUE = -9999
MFLAG_TRACE = "T"
TRACE_ELEMENTS = ("SNOW", "SNWD")
FLAG_TRACE = "ghcn_trace"
FLAG_QFLAG_PREFIX = "ghcn_qflag_"
FLAG_DUPLICATE_CONFLICT = "duplicate_conflict"

RENAMED_HEADER = ["date", "attr", "value", "a", "b", "c", "d"]
BY_YEAR_FIELDS = 8
# .dly columns, 0-based slices of the readme's 1-based positions.
DLY_ID = slice(0, 11)
DLY_YEAR = slice(11, 15)
DLY_MONTH = slice(15, 17)
DLY_ELEMENT = slice(17, 21)
DLY_FIRST_DAY = 21
DLY_DAY_WIDTH = 8  # VALUE (5) + MFLAG + QFLAG + SFLAG
DLY_VALUE_WIDTH = 5
DLY_DAYS = 31
DLY_LINE_LENGTH = DLY_FIRST_DAY + DLY_DAYS * DLY_DAY_WIDTH

# Two-letter country code, network code, eight-character station number.
_STATION = re.compile(r"[A-Z]{2}[A-Z0-9]{9}")
_STATION_IN_NAME = re.compile(r"(?P<id>[A-Z]{2}[A-Z0-9]{9})(?![A-Za-z0-9])")
_BY_YEAR_ROW = re.compile(r"[A-Z]{2}[A-Z0-9]{9},\d{8},[A-Z0-9]{4},-?\d+,")
_DLY_LINE = re.compile(r"[A-Z]{2}[A-Z0-9]{9}\d{4}(?:0[1-9]|1[0-2])[A-Z0-9]{4}[ \d-]{4}\d")
_DATE = re.compile(r"\d{8}")
_ELEMENT = re.compile(r"[A-Z0-9]{4}")
_INTEGER = re.compile(r"-?\d+")

_FLOAT_COLUMNS = ["air_temp_mean_c", "air_temp_min_c", "air_temp_max_c", "snow_depth_cm",
                  "snowfall_cm"]


@dataclasses.dataclass
class _Pivot:
    """Element values gathered into one row per (station, date)."""

    rows: dict = dataclasses.field(default_factory=dict)
    rejected: list = dataclasses.field(default_factory=list)
    skipped: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    mflags: collections.Counter = dataclasses.field(default_factory=collections.Counter)

    def add(self, station, date, element, value, mflag, qflag, line):
        """Put one element value in its row.

        Parameters
        ----------
        station : str
            GHCN station id.
        date : datetime.date
            Observation date.
        element : str
            GHCN element code, a key of ``ELEMENTS``.
        value : int
            Raw value [tenths of °C or mm]; ``MISSING_VALUE`` when missing.
        mflag, qflag : str
            Measurement and quality flags, blank when none.
        line : int
            1-based line of the value in the file.
        """
        if value == MISSING_VALUE:
            return
        column, divisor = ELEMENTS[element]
        row = self.rows.setdefault((station, date), {"line": line, "flags": set(),
                                                     "sources": {}})
        trace = mflag == MFLAG_TRACE and element in TRACE_ELEMENTS
        # GHCN writes a trace as 0 already; set it so a stray value cannot leak.
        read = 0 if trace else value / divisor
        if column in row["sources"]:
            kept = row["sources"][column]
            if read == row[column]:
                self.rejected.append(Rejection(line, f"second {element} for {station} on "
                                                     f"{date:%Y-%m-%d}, a duplicate of "
                                                     f"line {kept} (line {kept} kept)"))
                return
            # As qc.deduplicate does for the other readers: which of the two values is
            # right cannot be told, so the kept one is flagged, not trusted.
            row["flags"].add(FLAG_DUPLICATE_CONFLICT)
            self.rejected.append(Rejection(
                line, f"second {element} for {station} on {date:%Y-%m-%d} conflicts "
                      f"with line {kept} ({read:g} vs {row[column]:g}); line {kept} kept "
                      f"and flagged {FLAG_DUPLICATE_CONFLICT}"))
            return
        if qflag.strip():
            row["flags"].add(f"{FLAG_QFLAG_PREFIX}{qflag.strip()}:{column}")
        if trace:
            row["flags"].add(f"{FLAG_TRACE}:{column}")
        elif mflag.strip():
            self.mflags[f"{element} {mflag.strip()}"] += 1
        row[column] = read
        row["sources"][column] = line

    def flag_cut(self, lines):
        """Flag ``UNTERMINATED`` on the rows holding a value of the file's last line
        when it has no line end (``lines`` as :func:`_read_lines` gives them).

        Ingest flags a row whose own ``line`` is the cut one; a row whose first line
        is another (a date's TMAX above its cut SNWD) only the reader can see.
        """
        if not lines or not lines[-1].strip():
            return  # the text ended with a line end: nothing cut
        cut = len(lines)
        for row in self.rows.values():
            if row["line"] != cut and cut in row["sources"].values():
                row["flags"].add(UNTERMINATED)

    def skip(self, element):
        """Count one row (long) or line (``.dly``) of an element not read."""
        self.skipped[element] += 1

    def result(self, format_name, notes):
        """The canonical frame and notes, rows sorted by station and date."""
        records = []
        for (station, date), row in sorted(self.rows.items()):
            record = {"station": station, "local_date": pd.Timestamp(date),
                      "qc_flags": sorted(row["flags"]), "line": row["line"]}
            for column in _FLOAT_COLUMNS:
                record[column] = row.get(column, math.nan)
            records.append(record)
        frame = pd.DataFrame(records, columns=COLUMNS[KIND])
        frame["station"] = frame["station"].astype(str)
        frame["local_date"] = pd.to_datetime(frame["local_date"]).astype("datetime64[ns]")
        frame[_FLOAT_COLUMNS] = frame[_FLOAT_COLUMNS].astype("float64")
        frame["line"] = frame["line"].astype("int64")
        notes = list(notes)
        notes.append("TMAX/TMIN/TAVG tenths of °C -> °C, SNOW/SNWD mm -> cm")
        if not frame.empty and frame["air_temp_mean_c"].isna().all():
            notes.append("no TAVG: air_temp_mean_c left NaN (not derived from TMAX/TMIN)")
        if self.skipped:
            notes.append("elements not read: " + ", ".join(
                f"{element} ({count})" for element, count in sorted(self.skipped.items())))
        if self.mflags:
            notes.append("M-flags kept as measurement notes, not flagged: " + ", ".join(
                f"{key} ({count})" for key, count in sorted(self.mflags.items())))
        notes.append("line = first TMAX/TMIN/TAVG/SNOW/SNWD row of each station and date")
        return ReadResult(kind=KIND, frame=frame, rejected=self.rejected, notes=notes,
                          format=format_name)


def _head(path):
    """The first 64 KB of ``path`` as text, None when unreadable."""
    try:
        with pathlib.Path(path).open("rb") as handle:
            return handle.read(SNIFF_BYTES).decode("ascii")
    except (OSError, UnicodeDecodeError):
        return None


def _first_nonblank_line(text):
    """The first line of a text that is not blank (a file's header)."""
    for line in text.split("\n"):
        if line.strip():
            return line.rstrip("\r")
    return ""


def _read_lines(path):
    """The file's lines (end-of-line removed); FormatError when not ASCII text."""
    try:
        text = pathlib.Path(path).read_bytes().decode("ascii")
    except UnicodeDecodeError as error:
        raise FormatError(f"{path}: not ASCII text (byte {error.start})") from None
    return [line.rstrip("\r") for line in text.split("\n")]


def _parse_date(text):
    if not _DATE.fullmatch(text):
        raise ValueError(f"date {text!r} is not YYYYMMDD")
    try:
        date = datetime.date(int(text[:4]), int(text[4:6]), int(text[6:]))
    except ValueError as error:
        raise ValueError(f"date {text!r}: {error}") from None
    if year_outside(date.year):
        raise ValueError(f"date {text!r}: {year_outside(date.year)}")
    return date


def sniff_ghcn_long(path):
    """Whether ``path`` is a GHCN-Daily long file (reads at most 64 KB).

    Parameters
    ----------
    path : str or pathlib.Path
        File to test.

    Returns
    -------
    bool
        True for the renamed header ``date,attr,value,a,b,c,d`` or a first line shaped
        like a ``by_year`` row (station id, date, element, value...).
    """
    text = _head(path)
    if text is None:
        return False
    first = _first_nonblank_line(text)
    return (first.replace(" ", "").split(",") == RENAMED_HEADER
            or bool(_BY_YEAR_ROW.match(first)))


def read_ghcn_long(path, *, timezone=None):
    """Read a GHCN-Daily long file (``by_year`` rows, or the renamed-header extract).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    timezone : str, optional
        Unused: GHCN dates are the station's local observation days.

    Returns
    -------
    ReadResult
        Kind ``weather_daily``, one row per station and date: temperatures [°C], snow
        depth and snowfall [cm].

    Raises
    ------
    FormatError
        When the first line is neither the renamed header nor a ``by_year`` row.
    """
    path = pathlib.Path(path)
    lines = _read_lines(path)
    first = _first_nonblank_line("\n".join(lines))
    if first.replace(" ", "").split(",") == RENAMED_HEADER:
        match = _STATION_IN_NAME.match(path.name)
        station = match["id"] if match else ""
        start, width = lines.index(first) + 1, len(RENAMED_HEADER)
        notes = ["renamed-header layout (no id column); station "
                 + (f"{station} from the file name" if station else "unknown: ''")]
    elif _BY_YEAR_ROW.match(first):
        station, start, width = None, 0, BY_YEAR_FIELDS
        notes = ["by_year layout (station id in the first column)"]
    else:
        raise FormatError(f"{path}: first line is neither 'date,attr,value,a,b,c,d' nor "
                          "a GHCN by_year row")
    pivot = _Pivot()
    for line, text in enumerate(lines[start:], start=start + 1):
        if not text.strip():
            continue
        fields = [field.strip() for field in text.split(",")]
        try:
            if len(fields) != width:
                raise ValueError(f"expected {width} fields, got {len(fields)}")
            if station is None:
                row_station, fields = fields[0], fields[1:]
                if not _STATION.fullmatch(row_station):
                    raise ValueError(f"station id {row_station!r} is not 11 characters "
                                     "of GHCN form")
            else:
                row_station = station
            date_text, element, value, mflag, qflag = fields[:5]
            date = _parse_date(date_text)
            if not _ELEMENT.fullmatch(element):
                raise ValueError(f"element {element!r} is not a 4-character code")
            if not _INTEGER.fullmatch(value):
                raise ValueError(f"value {value!r} is not an integer")
        except ValueError as error:
            pivot.rejected.append(Rejection(line, str(error)))
            continue
        if element in ELEMENTS:
            pivot.add(row_station, date, element, int(value), mflag, qflag, line)
        else:
            pivot.skip(element)
    pivot.flag_cut(lines)
    return pivot.result(FORMAT_LONG, notes)


def sniff_ghcn_dly(path):
    """Whether ``path`` is a GHCN-Daily ``.dly`` file (reads at most 64 KB).

    Parameters
    ----------
    path : str or pathlib.Path
        File to test.

    Returns
    -------
    bool
        True when the first line starts with an 11-character id, a year, a month, a
        4-character element and a 5-character value.
    """
    text = _head(path)
    return text is not None and bool(_DLY_LINE.match(_first_nonblank_line(text)))


def read_ghcn_dly(path, *, timezone=None):
    """Read a GHCN-Daily fixed-width ``.dly`` file.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.dly`` file (any number of stations).
    timezone : str, optional
        Unused: GHCN dates are the station's local observation days.

    Returns
    -------
    ReadResult
        Kind ``weather_daily``, one row per station and date with a value: temperatures
        [°C], snow depth and snowfall [cm].

    Raises
    ------
    FormatError
        When the first line is not a ``.dly`` record.
    """
    path = pathlib.Path(path)
    lines = _read_lines(path)
    if not _DLY_LINE.match(_first_nonblank_line("\n".join(lines))):
        raise FormatError(f"{path}: first line is not a GHCN .dly record")
    pivot = _Pivot()
    for line, text in enumerate(lines, start=1):
        if not text.strip():
            continue
        if not _DLY_LINE.match(text):
            pivot.rejected.append(Rejection(line, "not a .dly record (ID, YEAR, MONTH, "
                                                  "ELEMENT, VALUE1 in columns 1-26)"))
            continue
        # Trailing blanks (empty flags of day 31) are often trimmed; pad them back.
        text = text.ljust(DLY_LINE_LENGTH)
        station, element = text[DLY_ID], text[DLY_ELEMENT]
        if element not in ELEMENTS:
            pivot.skip(element)
            continue
        year, month = int(text[DLY_YEAR]), int(text[DLY_MONTH])
        if year_outside(year):
            pivot.rejected.append(Rejection(line, year_outside(year)))
            continue
        days_in_month = calendar.monthrange(year, month)[1]
        for day in range(1, DLY_DAYS + 1):
            start = DLY_FIRST_DAY + (day - 1) * DLY_DAY_WIDTH
            value = text[start:start + DLY_VALUE_WIDTH].strip()
            mflag, qflag = text[start + DLY_VALUE_WIDTH], text[start + DLY_VALUE_WIDTH + 1]
            if not _INTEGER.fullmatch(value):
                pivot.rejected.append(Rejection(line, f"day {day}: value {value!r} is not "
                                                      "an integer"))
                continue
            if day > days_in_month:
                if int(value) != MISSING_VALUE:
                    pivot.rejected.append(Rejection(
                        line, f"day {day}: {year:04d}-{month:02d} has {days_in_month} "
                              f"days but the value is {value}"))
                continue
            pivot.add(station, datetime.date(year, month, day), element, int(value), mflag,
                      qflag, line)
    pivot.flag_cut(lines)
    return pivot.result(FORMAT_DLY, [f".dly layout, {DLY_LINE_LENGTH}-character records"])
