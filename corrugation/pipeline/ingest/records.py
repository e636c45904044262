"""What every reader returns: canonical rows, rejected rows, notes.

Readers parse one source format and nothing more: they do not open the database and
do not run QC (``pipeline.qc`` does, on the canonical rows). Each reader is a function
``read_<format>(path, *, timezone) -> ReadResult``; ``timezone`` is the site's IANA
zone, used for local timestamps a file writes without an offset.

Canonical frames (one row per observation, columns in this order; numbers are float64
with NaN for missing, never 0 for missing):

``weather_hourly``
    station (str), observed_at (datetime64[ns, UTC]: end of the hour, or the instant
    of observation), air_temp_c, snow_depth_cm, snowfall_cm (snow that fell in the
    hour ending at observed_at), qc_flags (list of str), line (int, 1-based line of the
    source file).
``weather_forecast_hourly``
    station, issued_at (datetime64[ns, UTC]: when the forecast was issued), then as
    ``weather_hourly`` with observed_at the end of the forecast hour (its valid
    time). Forecasts never go into the observation tables.
``weather_daily``
    station, local_date (datetime64[ns], midnight of the local date), air_temp_mean_c,
    air_temp_min_c, air_temp_max_c, snow_depth_cm (deepest of the day),
    snowfall_cm (the day's total), qc_flags, line.
``traffic_hourly``
    station, hour_start (datetime64[ns, UTC]), vehicles (float, count in the hour
    starting at hour_start), qc_flags, line.
``photos``
    camera_id (str or None), captured_at (datetime64[ns, UTC]), path (absolute str),
    sha256 (hex str), bytes (int), status ("ok"), time_source ("exif" or
    "filename"), qc_flags, line (None).

``station`` is the source's own station name or id ("旭川", "USW00014922", "" when a
file names none); ingest maps it to a site. ``qc_flags`` carries what the source
itself says about a value (for example JMA's quality "insufficient data"); the flag
vocabulary is in docs/SCHEMA.md.
"""

import dataclasses

import numpy as np
import pandas as pd

COLUMNS = {
    "weather_hourly": ["station", "observed_at", "air_temp_c", "snow_depth_cm",
                       "snowfall_cm", "qc_flags", "line"],
    "weather_forecast_hourly": ["station", "issued_at", "observed_at", "air_temp_c",
                                "snow_depth_cm", "snowfall_cm", "qc_flags", "line"],
    "weather_daily": ["station", "local_date", "air_temp_mean_c", "air_temp_min_c",
                      "air_temp_max_c", "snow_depth_cm", "snowfall_cm", "qc_flags",
                      "line"],
    "traffic_hourly": ["station", "hour_start", "vehicles", "qc_flags", "line"],
    "photos": ["camera_id", "captured_at", "path", "sha256", "bytes", "status",
               "time_source", "qc_flags", "line"],
}


#: Years whose dates a canonical frame holds: its instants are datetime64[ns], which
#: span 1677-09-21 to 2262-04-11. A row dated in another year (a typed 2999 or 0001)
#: is rejected with :func:`year_outside`'s reason; left in, it would make the frame
#: fail, refusing its whole file, or wrap round to another date.
YEARS = (pd.Timestamp.min.year + 1, pd.Timestamp.max.year - 1)


def year_outside(year):
    """Why a row of ``year`` cannot be read, or None when ``year`` is in :data:`YEARS`."""
    if YEARS[0] <= year <= YEARS[1]:
        return None
    return f"year {year} is outside the years read ({YEARS[0]}-{YEARS[1]})"


def hour_ending_local_dates(instants, timezone):
    """Local date of the hour ending at each instant: JMA's day runs from the hour
    ending 01:00 to the hour ending 24:00, so an observation at 00:00 belongs to the
    day before.

    Parameters
    ----------
    instants : array_like of tz-aware datetimes
        Hour ends.
    timezone : str
        The site's IANA zone.

    Returns
    -------
    pandas.Series
        Naive local midnights (datetime64), one per instant.
    """
    shifted = pd.Series(instants) - pd.Timedelta(microseconds=1)
    return shifted.dt.tz_convert(timezone).dt.tz_localize(None).dt.normalize()


def check_period(start, end, names=("start", "end"), error=ValueError):
    """Refuse a period whose first day comes after its last: the one rule of every
    ``--start``/``--end`` and every ``start``/``end`` argument.

    Parameters
    ----------
    start, end : datetime.date
        First and last day.
    names : tuple of str, optional
        What the two are called where they were given (``("--start", "--end")`` on
        the command line).
    error : type, optional
        The exception to raise (a ``ValueError`` by default).
    """
    if start > end:
        raise error(f"{names[0]} {start.isoformat()} is after {names[1]} {end.isoformat()}")


def years_outside(years):
    """:func:`year_outside` of each of ``years`` (array-like, NaN for none), None where
    the year is read or absent; an object array."""
    years = np.asarray(years, dtype=float)
    reasons = np.full(len(years), None, dtype=object)
    outside = (years < YEARS[0]) | (years > YEARS[1])
    reasons[outside] = [year_outside(int(year)) for year in years[outside]]
    return reasons


#: Longest reason a rejection keeps [characters]: the cell a reason quotes is cut,
#: so a field of 128 KiB (or a line of a megabyte) does not become a stored and
#: printed "one-line" reason of that size.
MAX_REASON_CHARS = 400


def shorten(reason, limit=MAX_REASON_CHARS):
    """``reason`` cut to ``limit`` characters, saying how much was cut."""
    if len(reason) <= limit:
        return reason
    return f"{reason[:limit]}... ({len(reason) - limit:,} more characters)"


#: QC flag of a row on a file's last line when that line has no line end (it may be
#: cut inside its last value). Ingest flags the rows whose ``line`` is that line; a
#: reader that builds one row from several lines (GHCN's elements, an etrn day of 24
#: hours) flags the rows whose other lines include it, as only it knows them.
UNTERMINATED = "unterminated_line"


@dataclasses.dataclass(frozen=True)
class Rejection:
    """One input row (or file, ``line`` None) that could not be used, and why."""

    line: int | None
    reason: str


@dataclasses.dataclass
class ReadResult:
    """A parsed source file.

    Attributes
    ----------
    kind : str
        A key of :data:`COLUMNS`.
    frame : pandas.DataFrame
        Canonical rows with exactly the columns of ``COLUMNS[kind]``.
    rejected : list of Rejection
        Rows that could not be parsed, with their line and a reason.
    notes : list of str
        What the reader did that a user should know (a conversion, a derived value,
        an element it skipped).
    format : str
        Name of the format read, as ``--format`` takes it.
    """

    kind: str
    frame: pd.DataFrame
    rejected: list
    notes: list
    format: str

    def __post_init__(self):
        expected = COLUMNS[self.kind]
        if list(self.frame.columns) != expected:
            raise ValueError(f"{self.format} reader gave columns {list(self.frame.columns)}, "
                             f"expected {expected}")


class FormatError(ValueError):
    """The file is not in the format asked for, or cannot be read at all."""
