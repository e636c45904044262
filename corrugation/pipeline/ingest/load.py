"""Ingest one input into the history: detect, read, route, QC, load, record.

Every input row ends up accepted, accepted with QC flags, or rejected with a reason
stored in ``rejected_inputs``; an input that cannot be read at all is recorded as
one rejection of the whole file, and so is a file that changed while it was read
(its size or modification time moved between hashing and the end of the read).
Each input loads in one transaction, so a failure leaves nothing half-written, and
the inputs of one command are independent.
"""

import dataclasses
import hashlib
import pathlib

import pandas as pd

from corrugation.pipeline import inputs, qc, store
from corrugation.pipeline import sites as sites_module
from corrugation.pipeline.ingest import canonical_weather, formats, records
from corrugation.pipeline.ingest.records import UNTERMINATED, FormatError, shorten

#: Natural key (besides site and source) and compared values, per kind.
KEYS = {
    "weather_hourly": (["station", "observed_at"], ["air_temp_c", "snow_depth_cm",
                                                    "snowfall_cm"]),
    "weather_forecast_hourly": (["station", "issued_at", "observed_at"],
                                ["air_temp_c", "snow_depth_cm", "snowfall_cm"]),
    "weather_daily": (["station", "local_date"], ["air_temp_mean_c", "air_temp_min_c",
                                                  "air_temp_max_c", "snow_depth_cm",
                                                  "snowfall_cm"]),
    "traffic_hourly": (["station", "hour_start"], ["vehicles"]),
}
TIME_COLUMN = {"weather_hourly": "observed_at", "weather_forecast_hourly": "observed_at",
               "weather_daily": "local_date",
               "traffic_hourly": "hour_start", "photos": "captured_at"}


@dataclasses.dataclass
class IngestReport:
    """What one input did to the history (the CLI prints it)."""

    source_path: str
    kind: str
    format: str = ""
    site_ids: tuple = ()
    accepted: int = 0
    flagged: int = 0
    rejected: int = 0
    notes: list = dataclasses.field(default_factory=list)
    rejections: list = dataclasses.field(default_factory=list)
    error: str = ""
    repeated: bool = False
    ingest_run_id: str = ""

    def to_dict(self):
        """JSON-ready, with at most the first 20 rejections."""
        out = dataclasses.asdict(self)
        out["site_ids"] = list(self.site_ids)
        out["rejections"] = [{"line": line, "reason": reason}
                             for line, reason in self.rejections[:20]]
        return out


def content_sha256(path):
    """SHA-256 of a file's bytes, or of a directory tree's files and names."""
    path = pathlib.Path(path)
    digest = hashlib.sha256()
    if path.is_dir():
        for child in sorted(p for p in path.rglob("*") if p.is_file()):
            digest.update(str(child.relative_to(path)).encode() + b"\0")
            digest.update(_file_digest(child).encode())
        return digest.hexdigest()
    return _file_digest(path)


def _file_digest(path):
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _file_state(path):
    """Size and modification time of a file (None for a directory: a photo tree's
    frames are checked one by one, a cut frame is refused as truncated)."""
    if path.is_dir():
        return None
    state = path.stat()
    return state.st_size, state.st_mtime_ns


def _encoding_hint(path):
    """'; not UTF-8 text ...' when the file's head does not decode as UTF-8, else ''."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(64 * 1024)
    except OSError:
        return ""
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 3:  # not just a character cut by the 64 KiB limit
            return (f"; it is not UTF-8 text (byte {exc.start}: {exc.reason}): is the "
                    f"file in another encoding, or not text?")
    return ""


def run_id(kind, format_name, site_id, camera_id, sha256):
    """Deterministic id of an ingest: the same input loaded the same way twice is
    the same run, so a repeat leaves the database content unchanged."""
    key = "|".join([kind, format_name, site_id, camera_id or "", sha256])
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def _route(frame, site, sites, rejections, notes):
    """Site of each row: the asked site for a one-station file, else by station name."""
    stations = list(frame["station"].unique())
    if len(stations) <= 1:
        station = stations[0] if stations else ""
        if station and site.station_names and station not in site.station_names:
            notes.append(f"station {station!r} is not among site {site.id}'s station "
                         f"names ({', '.join(site.station_names)}): loaded into {site.id} "
                         f"as asked")
        return pd.Series(site.id, index=frame.index)
    by_name = {}
    for other in sites.values():
        for name in other.station_names:
            by_name.setdefault(name, other.id)
    routed = frame["station"].map(by_name)
    for i in routed[routed.isna()].index:
        rejections.append((int(frame.at[i, "line"]),
                           f"station {frame.at[i, 'station']!r} is in no site's "
                           f"[station] names (add it to a site config to load it)"))
    return routed


#: Added to the reason of any rejection on a last line without a line end, whatever
#: rejected it (its fields, a cell, a duplicate): the likely cause. A row of that line
#: that was accepted is flagged ``UNTERMINATED`` instead (it may have been cut inside
#: its last value, a count of "135" read as "1", which no parse can tell).
CUT_NOTE = (" (the last line has no line end: cut short, or the file was still being "
            "written)")


def unterminated_last_line(path):
    """1-based number of the file's last line when it has no line end, else None."""
    path = pathlib.Path(path)
    if path.is_dir():
        return None
    with open(path, "rb") as handle:
        if handle.seek(0, 2) == 0:
            return None
        handle.seek(-1, 2)
        if handle.read(1) in (b"\n", b"\r"):
            return None  # the usual case: only the last byte is read
        handle.seek(0)
        data = handle.read()
    # Line ends as universal newlines count them: LF, CRLF, lone CR.
    return data.count(b"\n") + data.count(b"\r") - data.count(b"\r\n") + 1


def _quality_control(kind, frame, now, cut_line=None):
    """QC of canonical rows. Forecasts get the duplicate, unit and range checks only:
    their hours are in the future by design, and the step, persistence and order
    checks follow one series in time, which the overlapping issues of a forecast
    file are not."""
    notes = []
    rejections = []
    if kind in KEYS:
        key, values = KEYS[kind]
        frame, rejections = qc.deduplicate(frame, key, values)
    time_column = TIME_COLUMN[kind]
    cut = {}
    if cut_line is not None and kind != "photos":
        cut = {UNTERMINATED: (frame["line"] == cut_line).to_numpy()}
        if cut[UNTERMINATED].any():
            notes.append(f"line {cut_line}, the last, has no line end: it may be cut "
                         f"short (or the file was still being written), its row is "
                         f"flagged {UNTERMINATED}")
    if kind == "weather_forecast_hourly":
        units, unit_notes = qc.check_temperature_units(frame)
        return (qc.apply_flags(frame, cut, units,
                               qc.check_range(frame, qc.RANGES["weather_hourly"])),
                rejections, notes + unit_notes)
    found = [cut, qc.check_future(frame, time_column, now)]
    if kind in ("weather_hourly", "weather_daily"):
        units, unit_notes = qc.check_temperature_units(frame)
        notes += unit_notes
        found.append(units)
    if kind in qc.RANGES:
        found.append(qc.check_range(frame, qc.RANGES[kind]))
    if kind in ("weather_hourly", "traffic_hourly"):
        found.append(qc.check_step(frame, time_column))
        found.append(qc.check_persistence(frame, time_column))
    if kind != "photos":
        found.append(qc.check_order(frame, time_column))
    return qc.apply_flags(frame, *found), rejections, notes


def _read(path, kind, format_name, site, camera_id):
    mapping = site.columns.get("weather") if kind == "weather" else None
    if format_name:
        fmt = formats.find_format(kind, format_name)
    elif mapping and canonical_weather.sniff_canonical_weather(path, mapping):
        # The site maps another layout onto the canonical columns: try that first.
        fmt = formats.find_format(kind, "canonical")
    else:
        fmt = formats.detect_format(kind, path)
        if fmt is None:
            names = ", ".join(f.name for f in formats.formats_for(kind))
            raise FormatError(f"not a {kind} format this program reads "
                              f"(tried {names}; give --format to force one)"
                              + _encoding_hint(path))
    kwargs = {"timezone": site.timezone}
    if fmt.kind == "photos":
        kwargs["camera_id"] = camera_id
    elif fmt.name == "canonical" and mapping:
        kwargs["columns"] = mapping
        kwargs["units"] = site.units.get("weather")
    return fmt, fmt.read(path, **kwargs)


def _store_columns(frame, kind, provider, site, sites, camera_id, identifier):
    """Add what the tables need beyond the canonical frame: source, local date,
    camera and run id."""
    # One source name per station, mapped: cheaper than string arithmetic per row.
    station = frame["station"].fillna("")
    names = {s: provider + (f":{s}" if s else "") for s in station.unique()}
    frame["source"] = station.map(names)
    if kind in ("weather_hourly", "weather_forecast_hourly"):
        dates = pd.Series(pd.NaT, index=frame.index, dtype="datetime64[ns]")
        for site_id, rows in frame.groupby("site_id").groups.items():
            zone = (sites.get(site_id) or site).timezone
            dates.loc[rows] = records.hour_ending_local_dates(frame.loc[rows, "observed_at"],
                                                              zone)
        frame["local_date"] = dates
    if "local_date" in frame:
        frame["local_date"] = frame["local_date"].dt.date
    if kind == "photos":
        frame["camera_id"] = camera_id
    frame["ingest_run_id"] = identifier
    return frame


def ingest_path(db_path, kind, path, site, sites, *, format_name=None, camera_id=None,
                now=None):
    """Ingest one file (or, for photos, one directory tree).

    Parameters
    ----------
    db_path : pathlib.Path
        The history database.
    kind : {"weather", "traffic", "photos"}
        What the input holds.
    path : str or pathlib.Path
        The input.
    site : Site
        The site asked for.
    sites : dict of str to Site
        All sites, to route multi-station files.
    format_name : str, optional
        Skip detection.
    camera_id : str, optional
        Camera of a photo directory.
    now : pandas.Timestamp, optional
        The present (UTC) for the future-timestamp check.

    Returns
    -------
    IngestReport
    """
    path = pathlib.Path(path)
    real, _ = inputs.resolved(path)  # a loop or a dangling link keeps its own name
    report = IngestReport(str(real or path.absolute()), kind)
    now = now or pd.Timestamp.now(tz="UTC")
    started = pd.Timestamp.now(tz="UTC")
    if kind == "photos" and not camera_id:
        camera_id = site.cameras[0] if len(site.cameras) == 1 else None
        if camera_id is None:
            report.error = (f"{path}: give --camera (site {site.id} has cameras: "
                            f"{', '.join(site.cameras) or 'none'})")
            return report
    if kind == "photos":
        try:
            sites_module.check_camera(site, camera_id)
        except ValueError as exc:  # nothing is stored under an id the site refuses
            report.error = f"{path}: {exc}"
            return report
    try:
        # Checked before anything opens it: a FIFO would block open() for ever.
        inputs.regular_folder(path) if kind == "photos" else inputs.regular_file(
            path, max_bytes=inputs.MAX_INPUT_BYTES)
        before = _file_state(path)
        sha = content_sha256(path)
        fmt, result = _read(path, kind, format_name, site, camera_id)
        cut_line = unterminated_last_line(path)
        if _file_state(path) != before:
            # The rows read may not be the bytes hashed: a half-written last line, or
            # a run id that names other content. Nothing of it loads; once the file
            # stops changing, a later run loads it whole.
            raise FormatError("the file changed while it was read (still being "
                              "written?): nothing loaded, ingest it again once complete")
    except (FormatError, ValueError, OSError, UnicodeError) as exc:
        message = str(exc)
        if isinstance(exc, UnicodeDecodeError):
            message = (f"not {exc.encoding} text (byte {exc.start}: {exc.reason}); "
                       f"is the file in another encoding?")
        report.error = shorten(message if message.startswith(str(path))
                               else f"{path}: {message}")
        _record_unreadable(db_path, kind, path, site, camera_id, report)
        return report
    report.format = fmt.name
    report.notes = list(result.notes)
    rejections = [(r.line, r.reason) for r in result.rejected]
    frame = result.frame.reset_index(drop=True)
    if result.kind == "photos":
        frame = frame.assign(station="")
    routed = _route(frame, site, sites, rejections, report.notes)
    known = routed.notna().to_numpy()
    frame = frame.assign(site_id=routed.to_numpy())
    if not known.all():
        frame = frame[known].reset_index(drop=True)
    frame, duplicates, qc_notes = _quality_control(result.kind, frame, now, cut_line)
    rejections += duplicates
    if cut_line is not None:
        rejections = [(line, reason + CUT_NOTE if line == cut_line else reason)
                      for line, reason in rejections]
    report.notes += qc_notes
    identifier = run_id(result.kind, fmt.name, site.id, camera_id, sha)
    frame = _store_columns(frame, result.kind, fmt.provider, site, sites, camera_id,
                           identifier)
    rejections = [(line, shorten(reason)) for line, reason in rejections]
    rejections.sort(key=lambda r: (r[0] is None, r[0] or 0))
    flagged = sum(1 for flags in frame["qc_flags"] if flags)
    report.kind = result.kind
    report.site_ids = tuple(sorted(frame["site_id"].unique()))
    report.accepted = len(frame) - flagged
    report.flagged = flagged
    report.rejected = len(rejections)
    report.rejections = rejections
    report.ingest_run_id = identifier
    run = {"ingest_run_id": identifier, "started_at": started.to_pydatetime(),
           "kind": result.kind, "source_path": report.source_path, "format": fmt.name,
           "site_id": site.id, "source_sha256": sha, "accepted": report.accepted,
           "flagged": flagged, "rejected": report.rejected}
    with store.writer(db_path) as con:
        report.repeated = store.run_exists(con, identifier)
        store.load(con, result.kind, frame, run, rejections)
    return report


def _record_unreadable(db_path, kind, path, site, camera_id, report):
    """Store a file that could not be read as one rejection, so it is not lost."""
    # Only an input that may be read is hashed: never a FIFO, a device or a file
    # over the size budget (the reason, in the run id, tells the runs apart).
    readable = inputs.refusal(path, folder=kind == "photos",
                              max_bytes=inputs.MAX_INPUT_BYTES) is None
    try:
        sha = content_sha256(path) if readable else "not read"
    except OSError:
        sha = "unreadable"
    identifier = run_id(kind, "unreadable", site.id, camera_id, sha + report.error)
    report.rejected = 1
    report.ingest_run_id = identifier
    run = {"ingest_run_id": identifier, "started_at": pd.Timestamp.now(tz="UTC").to_pydatetime(),
           "kind": kind, "source_path": report.source_path, "format": "unreadable",
           "site_id": site.id, "source_sha256": sha, "accepted": 0, "flagged": 0,
           "rejected": 1}
    with store.writer(db_path) as con:
        report.repeated = store.run_exists(con, identifier)
        with store.transaction(con):
            store.record_run(con, run, [(None, report.error)])
