"""Reader of the Sukayu (酸ヶ湯, Aomori) daily history of ``Sukayu-Data-Science``.

``sukayu_historical_obs_daily.csv`` of GitHub ``BorisAnthony/Sukayu-Data-Science`` holds
JMA's daily values for the AMeDAS station Sukayu (酸ヶ湯, AMeDAS number 31482, etrn
block 1079) from 3 June 1976, one row per day, as the author stored them in SQLite and
exported them.

Layout
    Tab-separated, one header line, UTF-8. The first column is an unnamed row index
    (0, 1, 2...), ignored. ``obs_date`` is the end of the observed day in local time
    with its offset, ``1976-06-03T23:59:59+09:00``: the local date is the date part as
    written (no conversion, so the site's time zone is not needed). ``obs_time`` is the
    same instant in Unix seconds, not read.
Columns read
    ``temp_avg``, ``temp_hgh``, ``temp_low`` [°C] (daily mean, maximum, minimum),
    ``snowfall`` [cm] (the day's snowfall), ``snowdepth`` [cm] (the day's deepest snow).
Columns not read
    ``*_7dcra`` and ``*_7dcra_std`` are the author's 7-day centred rolling means and
    their spreads, and ``temp_amp`` / ``wind_speed_amp`` his amplitudes: derived values,
    not observations. Wind, sunshine, precipitation and humidity are not needed.
Missing values
    An empty cell, nothing else (no ``--``, ``///`` or quality marks: the author kept the
    numbers only, so ``qc_flags`` is always empty). Snow cells are empty through most of
    every summer (JMA's ``--``, no snow, and gaps look the same here); they stay NaN,
    never 0.
"""

import datetime
import math
import pathlib
import re

import numpy as np
import pandas as pd

from corrugation.pipeline.ingest.records import (COLUMNS, YEARS, FormatError, ReadResult,
                                                 Rejection, year_outside)

FORMAT = "sukayu"
KIND = "weather_daily"
STATION = "酸ヶ湯"
SEPARATOR = "\t"
SNIFF_BYTES = 64 * 1024
DATE_COLUMN = "obs_date"
# Source column -> canonical column; the values are already in °C and cm.
VALUE_COLUMNS = {
    "temp_avg": "air_temp_mean_c",
    "temp_low": "air_temp_min_c",
    "temp_hgh": "air_temp_max_c",
    "snowdepth": "snow_depth_cm",
    "snowfall": "snowfall_cm",
}
ROLLING_MARK = "_7dcra"

_OBS_DATE = re.compile(r"(?P<date>\d{4}-\d{2}-\d{2})T\d{2}:\d{2}:\d{2}(?:[+-]\d{2}:\d{2}|Z)")
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?")

_TAB = ord(SEPARATOR)
_NEWLINE = ord("\n")
# obs_date as the export writes every one, byte by byte: a 0 stands for any digit and
# the + of the offset for either sign.
_STAMP = b"0000-00-00T00:00:00+00:00"
_STAMP_DIGITS = [index for index, byte in enumerate(_STAMP) if byte == ord("0")]
_STAMP_MARKS = [index for index, byte in enumerate(_STAMP) if byte not in b"0+"]
_STAMP_MARK_BYTES = np.frombuffer(_STAMP, dtype=np.uint8)[_STAMP_MARKS]
_STAMP_SIGN = _STAMP.index(b"+")
_SIGNS = list(b"+-")
# Year, month and day among the stamp's digits.
_YEAR, _MONTH, _DAY = slice(0, 4), slice(4, 6), slice(6, 8)
# Value cells of up to 7 bytes are keyed by an integer: their bytes, little-endian,
# and their length in the eighth byte. Longer ones go through _read_line.
_KEY_BYTES = 7
_KEY_LENGTH_SHIFT = 8 * _KEY_BYTES
_KEY_MASKS = np.array([(1 << (8 * length)) - 1 for length in range(_KEY_BYTES + 1)],
                      dtype=np.uint64)
# Zero bytes after the text, so that a window read from any field stays in the buffer.
_PADDING = bytes(len(_STAMP))


def _header_columns(line):
    return [cell.strip() for cell in line.rstrip("\r\n").split(SEPARATOR)]


def _is_header(columns):
    return DATE_COLUMN in columns and all(name in columns for name in VALUE_COLUMNS)


def sniff_sukayu(path):
    """Whether ``path`` looks like the Sukayu daily export (reads at most 64 KB).

    Parameters
    ----------
    path : str or pathlib.Path
        File to test.

    Returns
    -------
    bool
        True when the first line is a tab-separated header naming ``obs_date`` and the
        temperature and snow columns.
    """
    try:
        with pathlib.Path(path).open("rb") as handle:
            head = handle.read(SNIFF_BYTES)
    except OSError:
        return False
    try:
        first = head.split(b"\n", 1)[0].decode("utf-8-sig")
    except UnicodeDecodeError:
        return False
    return SEPARATOR in first and _is_header(_header_columns(first))


def _read_line(text, n_fields, positions):
    """One data line -> (date, values by canonical column), None if blank.

    Raises ValueError with the reason when the line cannot be read.
    """
    if not text.strip():
        return None
    cells = text.split(SEPARATOR)
    if len(cells) != n_fields:
        raise ValueError(f"expected {n_fields} fields, got {len(cells)}")
    return _parse_row(cells, positions)


def _parse_row(cells, positions):
    """One data row -> (date, values by canonical column); ValueError with the reason."""
    match = _OBS_DATE.fullmatch(cells[positions[DATE_COLUMN]].strip())
    if not match:
        raise ValueError(f"obs_date {cells[positions[DATE_COLUMN]]!r} is not "
                         "YYYY-MM-DDThh:mm:ss+hh:mm")
    try:
        date = datetime.date.fromisoformat(match["date"])
    except ValueError as error:
        raise ValueError(f"obs_date {match['date']!r}: {error}") from None
    if year_outside(date.year):
        raise ValueError(f"obs_date {match['date']!r}: {year_outside(date.year)}")
    return date, {column: _value(cells[positions[source]], source)
                  for source, column in VALUE_COLUMNS.items()}


def _value(cell, source):
    """A value cell -> float, NaN if empty; ValueError if it is not a number."""
    text = cell.strip()
    if text == "":
        return math.nan
    if _NUMBER.fullmatch(text):
        return float(text)
    raise ValueError(f"{source} {text!r} is not a number")


def read_sukayu(path, *, timezone=None):
    """Read the Sukayu daily export.

    Parameters
    ----------
    path : str or pathlib.Path
        The tab-separated file.
    timezone : str, optional
        Unused: ``obs_date`` carries its own offset and the local date is its date part.

    Returns
    -------
    ReadResult
        Kind ``weather_daily``, station ``酸ヶ湯``: temperatures [°C], snow depth and
        snowfall [cm], ``line`` the 1-based line of the row.

    Raises
    ------
    FormatError
        When the file is not UTF-8 text or its header lacks ``obs_date`` or a
        temperature or snow column.
    """
    path = pathlib.Path(path)
    try:
        # Universal newlines: every line ends in "\n", whether the file wrote CRLF,
        # CR or LF.
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as error:
        raise FormatError(f"{path}: not UTF-8 text ({error.reason})") from None
    # partition, not splitlines(): the latter also breaks at form feeds and Unicode
    # separators, which would shift the line numbers.
    header = _header_columns(text.partition("\n")[0])
    if not _is_header(header):
        raise FormatError(f"{path}: header lacks {DATE_COLUMN} or one of "
                          f"{', '.join(VALUE_COLUMNS)} (tab-separated)")
    positions = {name: header.index(name) for name in (DATE_COLUMN, *VALUE_COLUMNS)}
    lines, dates, values, reasons = _read_lines(text, len(header), positions)
    rejected = [Rejection(int(lines[row]), reasons[row])
                for row in np.flatnonzero(pd.notna(reasons))]
    accepted = ~np.isnat(dates)
    values = values[accepted]
    blank = dict(zip(VALUE_COLUMNS.values(), np.isnan(values).sum(axis=0).tolist()))
    unread = [name for name in header[1:] if name not in positions]
    rolling = [name for name in unread if ROLLING_MARK in name]
    other = [name for name in unread if ROLLING_MARK not in name]
    notes = ["no JMA quality marks in this export: qc_flags empty",
             "empty cells kept NaN: " + ", ".join(f"{column} {count}"
                                                  for column, count in blank.items())]
    if rolling:
        notes.append(f"not read: {', '.join(rolling)} (the author's 7-day centred rolling "
                     "means, not observations)")
    if other:
        notes.append(f"not read: {', '.join(other)}")
    return ReadResult(kind=KIND, frame=_daily_frame(dates[accepted], values,
                                                    lines[accepted]),
                      rejected=rejected, notes=notes, format=FORMAT)


def _read_lines(text, n_fields, positions):
    """Read the data lines (all lines after the header) of the whole text.

    A line with ``n_fields`` fields, an ``obs_date`` as the export writes it and value
    cells of at most :data:`_KEY_BYTES` bytes is read from the text's bytes, each
    distinct value once; any other line (blank, short, odd date) goes through
    :func:`_read_line`.

    Parameters
    ----------
    text : str
        The file, each line ending in a newline.
    n_fields : int
        Number of fields of the header, which every data line must have.
    positions : dict of str to int
        Column index of ``obs_date`` and of each of :data:`VALUE_COLUMNS`.

    Returns
    -------
    lines : numpy.ndarray of int
        1-based line number of each data line.
    dates : numpy.ndarray of datetime64[D]
        Local date of each line, NaT for a blank or rejected one.
    values : numpy.ndarray of float, shape (lines, len(VALUE_COLUMNS))
        Values in the order of :data:`VALUE_COLUMNS`.
    reasons : numpy.ndarray of object
        Why a line is rejected, None for the others.
    """
    # A closing newline ends the last line; tabs and newlines are single bytes in
    # UTF-8, never inside a character, so they cut the bytes where they cut the text.
    data = np.frombuffer(b"".join([text.encode("utf-8"), b"\n", _PADDING]), dtype=np.uint8)
    # Every tab and newline: field j of a data line lies between the line's delimiters
    # j and j + 1, the first being the newline that ends the line above.
    delimiters = np.flatnonzero((data == _TAB) | (data == _NEWLINE))
    line_ends = np.flatnonzero(data[delimiters] == _NEWLINE)
    before = line_ends[:-1]
    n_cells = np.diff(line_ends)
    n_lines = len(before)
    dates = np.full(n_lines, np.datetime64("NaT"), dtype="datetime64[D]")
    values = np.full((n_lines, len(VALUE_COLUMNS)), math.nan)
    reasons = np.full(n_lines, None, dtype=object)

    fitting = np.flatnonzero(n_cells == n_fields)
    date_at = before[fitting] + positions[DATE_COLUMN]
    written_dates = _written_dates(data, delimiters[date_at] + 1, delimiters[date_at + 1])
    value_at = before[fitting, None] + [positions[source] for source in VALUE_COLUMNS]
    value_starts, value_ends = delimiters[value_at] + 1, delimiters[value_at + 1]
    fast = ~np.isnat(written_dates) & (value_ends - value_starts <= _KEY_BYTES).all(axis=1)
    rows = fitting[fast]
    dates[rows] = written_dates[fast]
    column_reasons = []
    for index, source in enumerate(VALUE_COLUMNS):
        values[rows, index], why = _read_column(data, value_starts[fast, index],
                                                value_ends[fast, index], source)
        column_reasons.append(why)
    # A line is rejected for its first unreadable value, in the order they are read.
    unreadable = np.column_stack([pd.notna(why) for why in column_reasons])
    for row in np.flatnonzero(unreadable.any(axis=1)):
        reasons[rows[row]] = column_reasons[unreadable[row].argmax()][row]
        dates[rows[row]] = np.datetime64("NaT")

    slow = np.ones(n_lines, dtype=bool)
    slow[rows] = False
    for row in np.flatnonzero(slow):
        line_text = data[delimiters[before[row]] + 1:
                         delimiters[before[row] + n_cells[row]]].tobytes().decode("utf-8")
        try:
            parsed = _read_line(line_text, n_fields, positions)
        except ValueError as error:
            reasons[row] = str(error)
            continue
        if parsed is not None:
            dates[row] = parsed[0]
            values[row] = list(parsed[1].values())
    return np.arange(2, n_lines + 2), dates, values, reasons


def _written_dates(data, starts, ends):
    """Local date of each ``obs_date`` byte range written as the export writes it.

    NaT where the range is not ``YYYY-MM-DDThh:mm:ss±hh:mm`` in ASCII with a valid
    date of :data:`records.YEARS`: :func:`_parse_row` reads, or rejects, those.
    """
    stamps = np.lib.stride_tricks.sliding_window_view(data, len(_STAMP))[starts]
    digits = stamps[:, _STAMP_DIGITS] - ord("0")   # wraps round below "0"
    year, month, day = (_number(digits[:, part]) for part in (_YEAR, _MONTH, _DAY))
    written = ((ends - starts == len(_STAMP)) & (digits <= 9).all(axis=1)
               & (stamps[:, _STAMP_MARKS] == _STAMP_MARK_BYTES).all(axis=1)
               & np.isin(stamps[:, _STAMP_SIGN], _SIGNS)
               & (year >= YEARS[0]) & (year <= YEARS[1])
               & (month >= 1) & (month <= 12) & (day >= 1))
    months = np.where(written, (year - 1970) * 12 + month - 1, 0).astype("datetime64[M]")
    first_days = months.astype("datetime64[D]")
    days_in_month = ((months + 1).astype("datetime64[D]") - first_days).astype(np.int64)
    written &= day <= days_in_month
    dates = first_days + np.where(written, day - 1, 0).astype("timedelta64[D]")
    dates[~written] = np.datetime64("NaT")
    return dates


def _number(digits):
    """The decimal number of each row of digit values."""
    return digits.astype(np.int64) @ 10 ** np.arange(digits.shape[1])[::-1]


def _read_column(data, starts, ends, source):
    """Values of one column's cells, and why any cannot be read (None where they can).

    The cells are byte ranges of ``data`` of at most :data:`_KEY_BYTES` bytes. The
    values repeat down the years: each distinct cell is read once.
    """
    lengths = (ends - starts).astype(np.uint64)
    windows = np.lib.stride_tricks.sliding_window_view(data, _KEY_BYTES + 1)[starts]
    keys = ((np.ascontiguousarray(windows).view("<u8").ravel() & _KEY_MASKS[lengths])
            | (lengths << np.uint64(_KEY_LENGTH_SHIFT)))
    codes, distinct = pd.factorize(keys)
    values = np.full(len(distinct), math.nan)
    reasons = np.full(len(distinct), None, dtype=object)
    for index, key in enumerate(distinct.tolist()):
        cell = key.to_bytes(_KEY_BYTES + 1, "little")[:key >> _KEY_LENGTH_SHIFT]
        try:
            values[index] = _value(cell.decode("utf-8"), source)
        except ValueError as error:
            reasons[index] = str(error)
    return values[codes], reasons[codes]


def _daily_frame(dates, values, lines):
    """The canonical ``weather_daily`` frame of the accepted lines, dtypes fixed."""
    data = {
        "station": pd.Series([STATION] * len(lines), dtype=object).astype(str),
        "local_date": pd.to_datetime(pd.Series(dates)).astype("datetime64[ns]"),
        **{column: values[:, index] for index, column in enumerate(VALUE_COLUMNS.values())},
        "qc_flags": pd.Series([[] for _ in range(len(lines))], dtype=object),
        "line": lines.astype("int64"),
    }
    return pd.DataFrame({column: data[column] for column in COLUMNS[KIND]})
