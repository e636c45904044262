"""The DuckDB history: schema, migrations, idempotent loads, read-only queries.

One DuckDB file holds everything (``paths.database_path``). Writers open a
connection for one operation, load inside one transaction and close at once, so the
file lock is held briefly; readers open ``read_only=True``. Observations live in
``*_obs`` tables keyed by their natural key (site, source, instant or date, or a
content hash); users' SQL goes to the stable views (``weather_hourly``,
``weather_daily``, ``traffic_hourly``, ``photos``, ``ripple_timeline``,
``ripple_days``) and to the run log (``ingest_runs``, ``rejected_inputs``). The ripple
detector's results live in ``ripple_frame_results`` and ``ripple_day_results``,
written by ``vision.timeline.analyze_camera_day`` (one day replaced per call). The
conditions engine's verdicts live in ``conditions_results`` (view
``daily_conditions``), written by ``conditions.evaluate_site``. Weather forecasts
live apart from the observations, in ``weather_forecast_hourly_obs`` (view
``weather_forecast_hourly``), and the engine's verdicts on them in
``conditions_outlook_results`` (view ``conditions_outlook``), written by
``conditions.outlook``. The risk assessment's days live in ``risk_results`` (view
``risk_daily``), written by ``risk.assess_day``. docs/SCHEMA.md documents every
table and view.

DuckDB lets one process hold the file for writing, or any number of processes for
reading, never both at once. An opener that finds the file locked against it
waits, retrying with backoff, at most :data:`READER_WAIT_S` for a reader and
:data:`WRITER_WAIT_S` for a writer, then raises :class:`StoreBusy` ("busy, retry").
So a reader sees only what writers committed, and a write outlasts a user's query
instead of being lost to it.
"""

import contextlib
import fcntl
import json
import os
import pathlib
import random
import re
import threading
import time

import duckdb
import pandas as pd

from corrugation import errors
from corrugation.display import exception_line

#: Ordered migrations: (version, description, SQL). Never edit a released one;
#: append a new version instead. The observation tables carry no PRIMARY KEY: their
#: natural keys (``TABLES``) are kept unique by :func:`load`, the one writer, which
#: deletes and inserts by key in one transaction; a key index made a repeated load
#: of the I-94 file four times slower.
MIGRATIONS = [
    (1, "observation tables, run log and the users' views", """
CREATE TABLE ingest_runs (
    ingest_run_id VARCHAR PRIMARY KEY,
    started_at TIMESTAMPTZ NOT NULL,
    kind VARCHAR NOT NULL,
    source_path VARCHAR NOT NULL,
    format VARCHAR NOT NULL,
    site_id VARCHAR,
    source_sha256 VARCHAR NOT NULL,
    accepted INTEGER NOT NULL,
    flagged INTEGER NOT NULL,
    rejected INTEGER NOT NULL
);
CREATE TABLE rejected_inputs (
    ingest_run_id VARCHAR NOT NULL,
    source_path VARCHAR NOT NULL,
    line INTEGER,
    reason VARCHAR NOT NULL
);
CREATE TABLE weather_hourly_obs (
    site_id VARCHAR NOT NULL,
    source VARCHAR NOT NULL,
    observed_at TIMESTAMPTZ NOT NULL,
    local_date DATE NOT NULL,
    air_temp_c DOUBLE,
    snow_depth_cm DOUBLE,
    snowfall_cm DOUBLE,
    qc_flags VARCHAR[] NOT NULL,
    ingest_run_id VARCHAR NOT NULL
);
CREATE TABLE weather_daily_obs (
    site_id VARCHAR NOT NULL,
    source VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    air_temp_mean_c DOUBLE,
    air_temp_min_c DOUBLE,
    air_temp_max_c DOUBLE,
    snow_depth_cm DOUBLE,
    snowfall_cm DOUBLE,
    qc_flags VARCHAR[] NOT NULL,
    ingest_run_id VARCHAR NOT NULL
);
CREATE TABLE traffic_hourly_obs (
    site_id VARCHAR NOT NULL,
    source VARCHAR NOT NULL,
    hour_start TIMESTAMPTZ NOT NULL,
    vehicles DOUBLE,
    qc_flags VARCHAR[] NOT NULL,
    ingest_run_id VARCHAR NOT NULL
);
CREATE TABLE photo_frames (
    site_id VARCHAR NOT NULL,
    camera_id VARCHAR NOT NULL,
    sha256 VARCHAR NOT NULL,
    captured_at TIMESTAMPTZ NOT NULL,
    path VARCHAR NOT NULL,
    bytes BIGINT NOT NULL,
    time_source VARCHAR NOT NULL,
    status VARCHAR NOT NULL,
    qc_flags VARCHAR[] NOT NULL,
    ingest_run_id VARCHAR NOT NULL
);
-- A value is flagged for an element when a flag names that element ("range:air_temp_c")
-- or names no element at all ("duplicate_conflict" applies to the whole row).
CREATE MACRO qc_flagged(flags, element) AS
    len(list_filter(flags, lambda f: NOT contains(f, ':') OR ends_with(f, ':' || element))) > 0;
CREATE VIEW weather_hourly AS
SELECT site_id, observed_at, local_date, air_temp_c, snow_depth_cm, snowfall_cm,
       source, qc_flags
FROM (SELECT *, row_number() OVER (PARTITION BY site_id, observed_at
                                   ORDER BY len(qc_flags), source) AS pick
      FROM weather_hourly_obs)
WHERE pick = 1;
CREATE VIEW weather_daily AS
SELECT site_id, local_date, air_temp_mean_c, air_temp_min_c, air_temp_max_c,
       snow_depth_cm, snowfall_cm, source, qc_flags, 'daily' AS origin,
       CAST(NULL AS INTEGER) AS hours
FROM weather_daily_obs
UNION ALL
SELECT site_id, local_date,
       avg(air_temp_c) FILTER (WHERE NOT qc_flagged(qc_flags, 'air_temp_c')),
       min(air_temp_c) FILTER (WHERE NOT qc_flagged(qc_flags, 'air_temp_c')),
       max(air_temp_c) FILTER (WHERE NOT qc_flagged(qc_flags, 'air_temp_c')),
       max(snow_depth_cm) FILTER (WHERE NOT qc_flagged(qc_flags, 'snow_depth_cm')),
       sum(snowfall_cm) FILTER (WHERE NOT qc_flagged(qc_flags, 'snowfall_cm')),
       source || ' (hourly)',
       list_filter([
           CASE WHEN count(*) < 24 THEN 'incomplete_day:' || count(*) || 'h' END,
           CASE WHEN count(*) FILTER (WHERE len(qc_flags) > 0) > 0
                THEN 'ignored_flagged_hours:'
                     || count(*) FILTER (WHERE len(qc_flags) > 0) END
       ], lambda f: f IS NOT NULL),
       'hourly', CAST(count(*) AS INTEGER)
FROM weather_hourly_obs
GROUP BY site_id, source, local_date;
CREATE VIEW traffic_hourly AS
SELECT site_id, hour_start, vehicles, source, qc_flags
FROM (SELECT *, row_number() OVER (PARTITION BY site_id, hour_start
                                   ORDER BY len(qc_flags), source) AS pick
      FROM traffic_hourly_obs)
WHERE pick = 1;
CREATE VIEW photos AS
SELECT site_id, camera_id, captured_at, path, sha256, status, bytes, time_source
FROM photo_frames;
"""),
    (2, "ripple detections: per-frame results, day summaries and their views", """
CREATE TABLE ripple_frame_results (
    site_id VARCHAR NOT NULL,
    camera_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    captured_at TIMESTAMPTZ NOT NULL,
    path VARCHAR NOT NULL,
    sha256 VARCHAR NOT NULL,
    frame_ok BOOLEAN NOT NULL,
    reason VARCHAR,
    ripple_present BOOLEAN,
    ripple_score DOUBLE,
    score_smooth DOUBLE,
    wavelength_m DOUBLE,
    wavelength_px DOUBLE,
    wavelength_smooth_m DOUBLE,
    wavelength_smooth_px DOUBLE,
    contrast_smooth DOUBLE,
    calibrated BOOLEAN NOT NULL,
    peak_to_background DOUBLE,
    autocorrelation DOUBLE,
    orientation_ratio DOUBLE,
    cross_periodicity DOUBLE,
    harmonicity DOUBLE,
    band_energy DOUBLE,
    strip_agreement DOUBLE,
    ripple_contrast DOUBLE,
    ripple_count DOUBLE,
    wave_angle_deg DOUBLE,
    model_version VARCHAR NOT NULL,
    analysed_at TIMESTAMPTZ NOT NULL
);
CREATE TABLE ripple_day_results (
    site_id VARCHAR NOT NULL,
    camera_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    timezone VARCHAR NOT NULL,
    frames INTEGER NOT NULL,
    frames_ok INTEGER NOT NULL,
    frames_present INTEGER NOT NULL,
    onset_at TIMESTAMPTZ,
    present_from_start BOOLEAN NOT NULL,
    growth_stop_at TIMESTAMPTZ,
    peak_at TIMESTAMPTZ,
    max_score DOUBLE,
    wavelength_m DOUBLE,
    wavelength_px DOUBLE,
    calibrated BOOLEAN NOT NULL,
    evidence_paths VARCHAR[] NOT NULL,
    smooth_window_min DOUBLE NOT NULL,
    presence_threshold DOUBLE NOT NULL,
    sustain_frames INTEGER NOT NULL,
    growth_fraction DOUBLE NOT NULL,
    model_version VARCHAR NOT NULL,
    analysed_at TIMESTAMPTZ NOT NULL
);
CREATE VIEW ripple_timeline AS
SELECT site_id, camera_id, local_date, captured_at, frame_ok, reason, ripple_present,
       ripple_score, score_smooth, wavelength_m, wavelength_smooth_m, wavelength_px,
       wavelength_smooth_px, calibrated, peak_to_background, autocorrelation,
       orientation_ratio, cross_periodicity, harmonicity, band_energy, strip_agreement,
       ripple_contrast, contrast_smooth, ripple_count, wave_angle_deg, path, sha256, model_version, analysed_at
FROM ripple_frame_results;
CREATE VIEW ripple_days AS
SELECT site_id, camera_id, local_date, frames, frames_ok, frames_present, onset_at,
       present_from_start, growth_stop_at, peak_at, max_score, wavelength_m,
       wavelength_px, calibrated, evidence_paths, timezone, smooth_window_min,
       presence_threshold, sustain_frames, growth_fraction, model_version, analysed_at
FROM ripple_day_results;
"""),
    (3, "conditions engine: per-site daily results and their view", """
CREATE TABLE conditions_results (
    site_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    mode VARCHAR NOT NULL,
    snow VARCHAR NOT NULL,
    snow_detail VARCHAR NOT NULL,
    temperature VARCHAR NOT NULL,
    temperature_detail VARCHAR NOT NULL,
    traffic VARCHAR NOT NULL,
    traffic_detail VARCHAR NOT NULL,
    triggered BOOLEAN NOT NULL,
    severity VARCHAR NOT NULL,
    hours INTEGER,
    qualifying_hours TIMESTAMPTZ[] NOT NULL,
    caveats VARCHAR[] NOT NULL,
    explanation VARCHAR NOT NULL,
    thresholds VARCHAR NOT NULL
);
CREATE VIEW daily_conditions AS
SELECT site_id, local_date, mode, snow, temperature, traffic, triggered, severity,
       hours, explanation, snow_detail, temperature_detail, traffic_detail,
       qualifying_hours, caveats, thresholds
FROM conditions_results;
"""),
    (4, "weather forecasts and the conditions outlook run on them", """
CREATE TABLE weather_forecast_hourly_obs (
    site_id VARCHAR NOT NULL,
    source VARCHAR NOT NULL,
    issued_at TIMESTAMPTZ NOT NULL,
    observed_at TIMESTAMPTZ NOT NULL,
    local_date DATE NOT NULL,
    air_temp_c DOUBLE,
    snow_depth_cm DOUBLE,
    snowfall_cm DOUBLE,
    qc_flags VARCHAR[] NOT NULL,
    ingest_run_id VARCHAR NOT NULL
);
CREATE VIEW weather_forecast_hourly AS
SELECT site_id, issued_at, observed_at, local_date, air_temp_c, snow_depth_cm,
       snowfall_cm, source, qc_flags
FROM (SELECT *, row_number() OVER (PARTITION BY site_id, issued_at, observed_at
                                   ORDER BY len(qc_flags), source) AS pick
      FROM weather_forecast_hourly_obs)
WHERE pick = 1;
CREATE TABLE conditions_outlook_results (
    site_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    issued_at TIMESTAMPTZ NOT NULL,
    mode VARCHAR NOT NULL,
    snow VARCHAR NOT NULL,
    snow_detail VARCHAR NOT NULL,
    temperature VARCHAR NOT NULL,
    temperature_detail VARCHAR NOT NULL,
    traffic VARCHAR NOT NULL,
    traffic_detail VARCHAR NOT NULL,
    triggered BOOLEAN NOT NULL,
    severity VARCHAR NOT NULL,
    hours INTEGER,
    qualifying_hours TIMESTAMPTZ[] NOT NULL,
    caveats VARCHAR[] NOT NULL,
    explanation VARCHAR NOT NULL,
    thresholds VARCHAR NOT NULL,
    forecast_hours INTEGER NOT NULL,
    observed_hours INTEGER NOT NULL
);
CREATE VIEW conditions_outlook AS
SELECT site_id, local_date, issued_at, 'forecast' AS source, mode, snow, temperature,
       traffic, triggered, severity, hours, explanation, snow_detail,
       temperature_detail, traffic_detail, qualifying_hours, caveats, thresholds,
       forecast_hours, observed_hours
FROM conditions_outlook_results;
"""),
    (5, "risk assessment: per-site daily simulated ripples, risk level and advice", """
CREATE TABLE risk_results (
    site_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    triggered BOOLEAN NOT NULL,
    severity VARCHAR NOT NULL,
    risk_level VARCHAR NOT NULL,
    predicted_height_m DOUBLE,
    predicted_wavelength_m DOUBLE,
    height_low_m DOUBLE,
    height_high_m DOUBLE,
    wavelength_low_m DOUBLE,
    wavelength_high_m DOUBLE,
    hazard_height_m DOUBLE NOT NULL,
    passages_to_hazard INTEGER,
    probability_hazard DOUBLE,
    vehicles DOUBLE NOT NULL,
    passages INTEGER NOT NULL,
    passage_scale DOUBLE NOT NULL,
    ensemble_members INTEGER NOT NULL,
    qualifying_hours INTEGER NOT NULL,
    camera_evidence VARCHAR NOT NULL,
    observed_wavelength_m DOUBLE,
    explanation VARCHAR NOT NULL,
    advice_json VARCHAR NOT NULL,
    growth_json VARCHAR NOT NULL,
    caveats VARCHAR[] NOT NULL,
    snow_json VARCHAR NOT NULL,
    model_version VARCHAR NOT NULL
);
CREATE VIEW risk_daily AS
SELECT site_id, local_date, triggered, severity, risk_level, predicted_height_m,
       predicted_wavelength_m, height_low_m, height_high_m, wavelength_low_m,
       wavelength_high_m, hazard_height_m, passages_to_hazard, probability_hazard,
       vehicles, passages, passage_scale, ensemble_members, qualifying_hours,
       camera_evidence, observed_wavelength_m, explanation, advice_json, growth_json,
       caveats, snow_json, model_version
FROM risk_results;
"""),
    (6, "nightly run log: per site and date, complete or what was missing", """
CREATE TABLE nightly_run_results (
    site_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    complete BOOLEAN NOT NULL,
    missing VARCHAR[] NOT NULL,
    triggered BOOLEAN,
    risk_level VARCHAR,
    report_path VARCHAR
);
CREATE VIEW nightly_runs AS
SELECT site_id, local_date, complete, missing, triggered, risk_level, report_path
FROM nightly_run_results;
"""),
    (7, "frame labels: every mark an operator made, and the current label per frame", """
CREATE TABLE frame_label_marks (
    mark BIGINT NOT NULL,
    site_id VARCHAR NOT NULL,
    camera_id VARCHAR NOT NULL,
    sha256 VARCHAR NOT NULL,
    path VARCHAR NOT NULL,
    label VARCHAR NOT NULL,
    wavelength_m DOUBLE,
    labelled_at TIMESTAMPTZ NOT NULL,
    labeller VARCHAR NOT NULL
);
CREATE VIEW frame_labels AS
SELECT site_id, camera_id, path, sha256, label, wavelength_m, labelled_at, labeller
FROM (SELECT *, row_number() OVER (PARTITION BY site_id, camera_id, sha256
                                   ORDER BY mark DESC) AS pick
      FROM frame_label_marks)
WHERE pick = 1;
"""),
    (8, "per-site detector models: the registry of trained presence models", """
CREATE TABLE detector_model_results (
    site_id VARCHAR NOT NULL,
    camera_id VARCHAR,
    version INTEGER NOT NULL,
    model_version VARCHAR NOT NULL,
    created_at TIMESTAMPTZ NOT NULL,
    labelled_frames INTEGER NOT NULL,
    cv_roc_auc DOUBLE,
    default_roc_auc DOUBLE,
    metrics VARCHAR NOT NULL,
    training_data_sha256 VARCHAR NOT NULL,
    file VARCHAR NOT NULL
);
CREATE VIEW detector_models AS
SELECT site_id, camera_id, version, model_version, created_at, labelled_frames,
       cv_roc_auc, default_roc_auc, metrics, training_data_sha256, file
FROM detector_model_results;
"""),
    (9, "ripple days: onset status (onset, doubtful, none) and the model used", """
ALTER TABLE ripple_day_results ADD COLUMN onset_status VARCHAR;
ALTER TABLE ripple_day_results ADD COLUMN candidate_onset_at TIMESTAMPTZ;
ALTER TABLE ripple_day_results ADD COLUMN onset_note VARCHAR;
ALTER TABLE ripple_day_results ADD COLUMN sustain_min DOUBLE;
ALTER TABLE ripple_day_results ADD COLUMN wavelength_band_low_m DOUBLE;
ALTER TABLE ripple_day_results ADD COLUMN wavelength_band_high_m DOUBLE;
ALTER TABLE ripple_day_results ADD COLUMN model_file VARCHAR;
UPDATE ripple_day_results
SET onset_status = CASE WHEN onset_at IS NULL THEN 'none' ELSE 'onset' END,
    candidate_onset_at = onset_at;
CREATE OR REPLACE VIEW ripple_days AS
SELECT site_id, camera_id, local_date, frames, frames_ok, frames_present, onset_at,
       present_from_start, growth_stop_at, peak_at, max_score, wavelength_m,
       wavelength_px, calibrated, evidence_paths, timezone, smooth_window_min,
       presence_threshold, sustain_frames, growth_fraction, model_version, analysed_at,
       onset_status, candidate_onset_at, onset_note, sustain_min, wavelength_band_low_m,
       wavelength_band_high_m, model_file
FROM ripple_day_results;
"""),
]


#: Observation table, natural key and loaded columns, per canonical kind.
TABLES = {
    "weather_hourly": ("weather_hourly_obs", ("site_id", "source", "observed_at"),
                       ("site_id", "source", "observed_at", "local_date", "air_temp_c",
                        "snow_depth_cm", "snowfall_cm", "qc_flags", "ingest_run_id")),
    "weather_daily": ("weather_daily_obs", ("site_id", "source", "local_date"),
                      ("site_id", "source", "local_date", "air_temp_mean_c",
                       "air_temp_min_c", "air_temp_max_c", "snow_depth_cm",
                       "snowfall_cm", "qc_flags", "ingest_run_id")),
    "traffic_hourly": ("traffic_hourly_obs", ("site_id", "source", "hour_start"),
                       ("site_id", "source", "hour_start", "vehicles", "qc_flags",
                        "ingest_run_id")),
    "weather_forecast_hourly": (
        "weather_forecast_hourly_obs", ("site_id", "source", "issued_at", "observed_at"),
        ("site_id", "source", "issued_at", "observed_at", "local_date", "air_temp_c",
         "snow_depth_cm", "snowfall_cm", "qc_flags", "ingest_run_id")),
    "photos": ("photo_frames", ("site_id", "camera_id", "sha256"),
               ("site_id", "camera_id", "sha256", "captured_at", "path", "bytes",
                "time_source", "status", "qc_flags", "ingest_run_id")),
}


#: Joins a row's QC flags on their way into DuckDB (the ASCII unit separator, which
#: no flag contains).
FLAG_SEPARATOR = "\x1f"


class StoreError(errors.CorrugationError, ValueError):
    """A problem with the history database or a query, reported in one line."""


class StoreBusy(StoreError):
    """Another process held the history's lock for the whole wait: retry later."""

    exit_code = errors.BUSY


class NotAHistory(StoreError):
    """The file named as the history is not a DuckDB database (``--db`` wrong)."""

    exit_code = errors.DATA_ERROR


class StoreWriteError(StoreError):
    """A write to the history failed (disk full, an I/O error); it stored nothing."""

    exit_code = errors.IO_ERROR


#: Longest a reader (a query, a report) waits for a writer to close the file [s]:
#: the nightly's writes each hold it well under a second, and a person waiting on
#: ``corrugation query`` should hear "busy, retry" within seconds.
READER_WAIT_S = 5.0
#: Longest a writer waits for the other processes to close the file [s]: a write
#: must outlast a user's long query rather than be lost to it.
WRITER_WAIT_S = 120.0
#: Longest a user's query may run [s]: an open reader holds off every writer, so
#: a query is stopped well inside :data:`WRITER_WAIT_S` and the night's write lands.
QUERY_TIME_LIMIT_S = 60.0
#: First pause between two attempts to open a locked file [s], doubled after each
#: attempt up to :data:`LOCK_RETRY_MAX_S`; each pause is shortened by up to half at
#: random, so that waiting processes do not retry in step.
LOCK_RETRY_FIRST_S = 0.02
LOCK_RETRY_MAX_S = 0.5
#: DuckDB's message when another process holds a conflicting lock on the file.
_LOCK_CONFLICT = "Could not set lock on file"
#: The holder DuckDB names: "Conflicting lock is held in <program> (PID <n>)".
_LOCK_HOLDER = re.compile(
    r"Conflicting lock is held in (?P<program>.+?) \(PID (?P<pid>\d+)\)")


def schema_version(con):
    """Highest applied migration, 0 for a new database."""
    # duckdb_tables() answers in a tenth of the time information_schema takes.
    exists = con.execute("SELECT count(*) FROM duckdb_tables() "
                         "WHERE table_name = 'schema_migrations'").fetchone()[0]
    if not exists:
        return 0
    return con.execute("SELECT coalesce(max(version), 0) FROM schema_migrations").fetchone()[0]


def migrate(con):
    """Apply the migrations this database lacks, each in its own transaction."""
    newest = MIGRATIONS[-1][0]
    if schema_version(con) == newest:
        return
    con.execute("CREATE TABLE IF NOT EXISTS schema_migrations ("
                "version INTEGER PRIMARY KEY, description VARCHAR NOT NULL, "
                "applied_at TIMESTAMPTZ NOT NULL DEFAULT current_timestamp)")
    current = schema_version(con)
    if current > newest:
        raise StoreError(f"the database is at schema version {current}, newer than this "
                         f"program's {newest}: upgrade corrugation")
    for version, description, sql in MIGRATIONS:
        if version <= current:
            continue
        with transaction(con):
            con.execute(sql)
            con.execute("INSERT INTO schema_migrations (version, description) VALUES (?, ?)",
                        [version, description])


@contextlib.contextmanager
def writer(db_path, *, wait_s=None):
    """A read-write connection for one operation, with the schema up to date.

    Parameters
    ----------
    db_path : str or pathlib.Path
        The history database (created if absent).
    wait_s : float, optional
        Longest wait for other processes to close the file [s]; default
        :data:`WRITER_WAIT_S`.

    Raises
    ------
    StoreBusy
        Another process still held the file after ``wait_s``.
    NotAHistory
        The file exists and is not a DuckDB database.
    StoreWriteError
        A write failed (disk full, an I/O error): DuckDB keeps what was committed
        before, and the failed operation stored nothing.
    StoreError
        The file cannot be opened for any other reason.
    """
    db_path = pathlib.Path(db_path)
    db_path.parent.mkdir(parents=True, exist_ok=True)
    clear_empty_database(db_path)
    con = _connect(db_path, read_only=False,
                   wait_s=WRITER_WAIT_S if wait_s is None else wait_s)
    try:
        with _writes(db_path):
            con.execute("SET TimeZone = 'UTC'")
            migrate(con)
            yield con
    finally:
        with _writes(db_path):
            con.close()  # may checkpoint, which writes


@contextlib.contextmanager
def _writes(db_path):
    """Turn DuckDB's failures to write the file into :class:`StoreWriteError`.

    An I/O error or a fatal error (DuckDB invalidates the database after a failed
    write) inside a writer is the machine's: the disk is full, or failing.
    """
    try:
        yield
    except (duckdb.IOException, duckdb.FatalException) as exc:
        raise StoreWriteError(f"could not write the history {db_path}: "
                              f"{exception_line(exc)}; this write stored nothing") from None


@contextlib.contextmanager
def reader(db_path, *, wait_s=None, config=None):
    """A read-only connection for one operation.

    While it is open no other process can write, so everything read through it
    is one committed state of the history.

    Parameters
    ----------
    db_path : str or pathlib.Path
        The history database.
    wait_s : float, optional
        Longest wait for a writer to close the file [s]; default
        :data:`READER_WAIT_S`.
    config : dict, optional
        DuckDB settings given when the connection opens.

    Raises
    ------
    StoreBusy
        A writer still held the file after ``wait_s``.
    StoreError
        No database at ``db_path``, or it cannot be opened for another reason.
    """
    db_path = pathlib.Path(db_path)
    if not db_path.is_file():
        raise StoreError(f"no history at {db_path} yet: ingest something first "
                         f"(corrugation ingest ...)")
    con = _connect(db_path, read_only=True,
                   wait_s=READER_WAIT_S if wait_s is None else wait_s, config=config)
    try:
        con.execute("SET TimeZone = 'UTC'")
        yield con
    finally:
        con.close()


def clear_empty_database(db_path):
    """Remove a zero-byte database file that no process holds.

    A process killed while DuckDB creates a new database can leave the file empty,
    and DuckDB refuses an empty file ("not a valid DuckDB database file") on every
    later open, so nothing could be written again. An empty file holds no history;
    one with a WAL beside it, or that a DuckDB process has open (its POSIX lock), is
    left alone.
    """
    path = pathlib.Path(db_path)
    try:
        if path.stat().st_size or path.with_name(path.name + ".wal").exists():
            return
        handle = open(path, "rb+")
    except FileNotFoundError:
        return
    with handle:
        try:
            fcntl.lockf(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return  # being created right now by another process
        if os.fstat(handle.fileno()).st_size == 0:
            path.unlink()


#: What every DuckDB database file holds at byte 8 of its header.
DUCKDB_MAGIC = b"DUCK"


def check_database_file(db_path):
    """Refuse a file that exists and is not a DuckDB database, before DuckDB opens it.

    DuckDB would open an existing CSV or Parquet file as an empty in-memory
    database, so every write would be lost, and a SQLite file through an extension
    it tries to download. A missing or empty file is left to the caller (a new
    history, :func:`clear_empty_database`).

    Raises
    ------
    NotAHistory
        Naming the file and what it holds instead.
    StoreError
        The path is a folder.
    """
    path = pathlib.Path(db_path)
    if path.is_dir():
        raise StoreError(f"{path} is a folder, not a history database file: give --db "
                         "a file (new or a DuckDB database)")
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(DUCKDB_MAGIC) + 8)
    except FileNotFoundError:
        return
    if head and head[8:8 + len(DUCKDB_MAGIC)] != DUCKDB_MAGIC:
        raise NotAHistory(f"{path} is not a valid DuckDB database file (it starts with "
                          f"{head[:16]!r}): give --db a history file, or a path where a "
                          "new one may be created")


def _connect(db_path, *, read_only, wait_s, config=None):
    """Open the file, retrying with backoff while another process holds its lock.

    Only a lock conflict is retried; any other I/O error fails at once. Raises
    :class:`StoreBusy` when the lock is still held after ``wait_s`` [s] (one
    attempt when ``wait_s`` is 0), and :class:`NotAHistory` for a file that is not
    a DuckDB database (checked before and, as DuckDB opens some files as an
    in-memory database, after opening).
    """
    check_database_file(db_path)
    deadline = time.monotonic() + wait_s
    pause = LOCK_RETRY_FIRST_S
    started = time.monotonic()
    while True:
        try:
            con = duckdb.connect(str(db_path), read_only=read_only,
                                 config=dict(config or {}))
        except duckdb.IOException as exc:
            if _LOCK_CONFLICT not in str(exc):
                action = "reading" if read_only else "writing"
                raise StoreError(f"cannot open {db_path} for {action}: {exc}")
            left = deadline - time.monotonic()
            if left <= 0:
                raise StoreBusy(_busy_message(db_path, exc, read_only,
                                              time.monotonic() - started)) from None
            time.sleep(min(left, pause * random.uniform(0.5, 1.0)))
            pause = min(2 * pause, LOCK_RETRY_MAX_S)
            continue
        if con.execute("SELECT path FROM duckdb_databases() WHERE database_name = "
                       "current_database()").fetchone()[0] is None:
            con.close()
            raise NotAHistory(f"{db_path}: DuckDB opened it as an in-memory database, "
                              "so nothing would be stored: give --db a DuckDB file")
        return con


def _busy_message(db_path, exc, read_only, waited_s):
    """One line: the history is busy, who holds it (as DuckDB names it), retry."""
    text = " ".join(str(exc).split())
    holder = _LOCK_HOLDER.search(text)
    who = ("another process" if holder is None else
           f"process {holder['pid']} ({pathlib.Path(holder['program']).name})")
    # A reader is refused only by a writer; DuckDB tells a writer when the holder
    # only reads ("you would be able to open this database in read-only mode").
    doing = ("is writing it" if read_only or "read-only mode" not in text
             else "is reading it")
    return (f"the history {db_path} is busy: {who} {doing}; still locked after "
            f"{waited_s:.1f} s of retries, retry in a moment")


def run_exists(con, ingest_run_id):
    """Whether this exact input (same content, kind, format, site) was loaded before."""
    return con.execute("SELECT count(*) FROM ingest_runs WHERE ingest_run_id = ?",
                       [ingest_run_id]).fetchone()[0] > 0


def record_run(con, run, rejections):
    """Record an ingest run and its rejections, unless the same run is recorded.

    The caller holds the transaction. A run already recorded keeps its first row,
    so a repeated load of the same input leaves the database content unchanged.

    Parameters
    ----------
    con : duckdb.DuckDBPyConnection
        A :func:`writer` connection.
    run : dict
        The ``ingest_runs`` row.
    rejections : list of tuple
        ``(line, reason)`` of the rows (or, with line None, the file) refused.
    """
    if run_exists(con, run["ingest_run_id"]):
        return
    names = list(run)
    con.execute(f"INSERT INTO ingest_runs ({', '.join(names)}) VALUES "
                f"({', '.join('?' for _ in names)})", [run[n] for n in names])
    if rejections:
        refused = pd.DataFrame({
            "ingest_run_id": run["ingest_run_id"], "source_path": run["source_path"],
            "line": pd.array([None if line is None else int(line)
                              for line, _ in rejections], dtype="Int64"),
            "reason": [reason for _, reason in rejections]})
        con.register("refused", refused)
        try:
            con.execute("INSERT INTO rejected_inputs SELECT ingest_run_id, source_path, "
                        "line, reason FROM refused")
        finally:
            con.unregister("refused")


@contextlib.contextmanager
def transaction(con):
    """One transaction: committed on success, rolled back on any error."""
    con.execute("BEGIN TRANSACTION")
    try:
        yield con
    except BaseException:
        try:
            con.execute("ROLLBACK")
        except duckdb.Error:  # a failed write invalidated the database: nothing to undo
            pass
        raise
    try:
        con.execute("COMMIT")
    except duckdb.Error as exc:  # DuckDB could not write the commit to its WAL
        raise StoreWriteError(f"could not commit to the history: {exception_line(exc)}; "
                              "this write stored nothing") from None


def load(con, kind, frame, run, rejections):
    """Upsert canonical rows by natural key and record the run, in one transaction.

    Parameters
    ----------
    con : duckdb.DuckDBPyConnection
        A :func:`writer` connection.
    kind : str
        A key of :data:`TABLES`.
    frame : pandas.DataFrame
        Rows with the table's loaded columns.
    run : dict
        The ``ingest_runs`` row (see :func:`record_run`).
    rejections : list of tuple
        ``(line, reason)`` of the rows refused.
    """
    table, key, columns = TABLES[kind]
    if frame.duplicated(list(key)).any():
        raise StoreError(f"{run['source_path']}: rows repeat a natural key "
                         f"({', '.join(key)}) after QC; nothing loaded")
    match = " AND ".join(f"{table}.{k} = incoming.{k}" for k in key)
    # Flags travel as text and become lists in SQL: converting tens of thousands of
    # (mostly empty) Python lists costs DuckDB more than splitting a few strings.
    # Typed as text even when empty or all None (else pandas makes it a float column).
    incoming = frame[list(columns)].assign(qc_flags=pd.Series(
        [FLAG_SEPARATOR.join(flags) if len(flags) else None for flags in frame["qc_flags"]],
        index=frame.index, dtype=object))
    selected = ", ".join(
        f"CASE WHEN qc_flags IS NULL THEN []::VARCHAR[] "
        f"ELSE string_split(qc_flags, chr({ord(FLAG_SEPARATOR)})) END" if c == "qc_flags"
        else c for c in columns)
    with transaction(con):
        if len(incoming):  # an input whose every row was refused loads nothing
            con.register("incoming", incoming)
            try:
                con.execute(f"DELETE FROM {table} USING incoming WHERE {match}")
                con.execute(f"INSERT INTO {table} ({', '.join(columns)}) "
                            f"SELECT {selected} FROM incoming")
            finally:
                con.unregister("incoming")
        record_run(con, run, rejections)


#: DuckDB's statement type of a read: SELECT, which also covers WITH, FROM, VALUES,
#: TABLE, DESCRIBE, SHOW, SUMMARIZE and UNPIVOT. EXPLAIN is judged by the statement
#: it explains (EXPLAIN ANALYZE runs it). Every other type is refused.
QUERY_READ_TYPE = "SELECT"
#: Why each other statement type is refused (the default: only reads run here).
QUERY_REFUSALS = {
    "INSERT": "the history is read-only here", "UPDATE": "the history is read-only here",
    "DELETE": "the history is read-only here", "CREATE": "the history is read-only here",
    "DROP": "the history is read-only here", "ALTER": "the history is read-only here",
    "MERGE_INTO": "the history is read-only here",
    "CREATE_FUNC": "the history is read-only here",
    "ATTACH": "queries may not attach other databases",
    "DETACH": "queries may not detach databases",
    "LOAD": "queries may not install or load extensions",
    "EXTENSION": "queries may not install or load extensions",
    "COPY": "queries may not read or write files",
    "COPY_DATABASE": "queries may not read or write files",
    "EXPORT": "queries may not read or write files",
    "CALL": "a CALL (CHECKPOINT, a procedure) is not a read",
}
#: Query nodes of DuckDB's parse tree (``json_serialize_sql``) that read; any other
#: (``DELETE_QUERY_NODE`` in ``WITH d AS (DELETE ... RETURNING *) SELECT ...``) writes,
#: although the statement's type is SELECT.
QUERY_READ_NODES = frozenset({"SELECT_NODE", "SET_OPERATION_NODE", "RECURSIVE_CTE_NODE",
                              "CTE_NODE"})
#: Table functions a SELECT may not call, and why.
QUERY_REFUSED_FUNCTIONS = {
    "checkpoint": "a checkpoint writes the database",
    "force_checkpoint": "a checkpoint writes the database",
    "json_execute_serialized_sql": "it runs SQL this check cannot see",
    "duckdb_secrets": "queries may read only the history database, not secrets",
}
#: Table functions whose first argument is SQL text: the text must be a string
#: constant, and is checked as a statement itself.
QUERY_SQL_FUNCTIONS = frozenset({"query"})

#: Rows a query returns at most unless ``--max-rows`` says otherwise: a person reads
#: far fewer, and a script that wants a whole table asks for it.
QUERY_MAX_ROWS = 10_000
#: The largest ``--max-rows``: a million rows of the widest view
#: (``ripple_timeline``, 29 columns) are about a gigabyte of text.
QUERY_MAX_ROWS_LIMIT = 1_000_000
#: Memory DuckDB may use for a user's query: the views of a 120-night season of
#: 100,800 frames are a 24 MB database, so a read needs far less; a runaway join
#: stops here ("out of memory", exit 2) instead of taking the machine's memory from
#: the nightly flow (about 1.3 GB, docs/RELIABILITY.md "Load").
QUERY_MEMORY_LIMIT = "1GiB"
#: Rows converted to Python objects at a time while a result streams out.
QUERY_BATCH_ROWS = 1_000

#: Settings of a user's query connection, given when it opens: no spilling to a
#: temporary directory (none is set, and none may be), DuckDB's memory held to
#: :data:`QUERY_MEMORY_LIMIT`, no extension installed or loaded on demand.
#: File access is then switched off and the configuration locked
#: (:func:`_lock_down`): those two must come after the rest, as DuckDB refuses to
#: change the temporary directory once file access is off.
QUERY_CONFIG = {
    "temp_directory": "",
    "max_temp_directory_size": "0B",
    "memory_limit": QUERY_MEMORY_LIMIT,
    "autoinstall_known_extensions": False,
    "autoload_known_extensions": False,
    "allow_community_extensions": False,
    "allow_persistent_secrets": False,
}


class QueryRefused(StoreError):
    """A user's query that is not a read of the history."""


def check_query(sql):
    """The statements of a user's SQL, each decided on by its DuckDB statement type.

    Every statement must be a read: of type SELECT, or an EXPLAIN [ANALYZE] of a
    SELECT (the statement it explains is found from DuckDB's tokens, so comments,
    case, whitespace and an option list do not hide it). A SELECT must hold only
    reading query nodes in its parse tree (no ``DELETE ... RETURNING`` inside a
    WITH), call no checkpoint, and give ``query()`` only constant SQL, itself
    checked. Anything that cannot be checked is refused.

    Parameters
    ----------
    sql : str
        One or more statements.

    Returns
    -------
    list of duckdb.Statement

    Raises
    ------
    QueryRefused
        With the reason, for anything but a read.
    StoreError
        For SQL that does not parse, or no statement.
    """
    statements = _parse(sql)
    if not statements:
        raise StoreError("no SQL statement given")
    with _checker() as checker:
        for statement in statements:
            _check_statement(checker, statement, depth=0)
    return statements


#: How deep ``query('...')`` may nest inside ``query('...')``.
_QUERY_NESTING = 4


def _parse(sql):
    try:
        return duckdb.extract_statements(sql)
    except duckdb.Error as exc:
        raise StoreError(f"SQL error: {exception_line(exc)}") from None


def _check_statement(con, statement, depth):
    kind = _statement_kind(statement)
    if kind == "EXPLAIN":
        explained = _explained(statement.query)
        if not explained:
            raise QueryRefused("refused EXPLAIN statement: what it explains cannot be "
                               "told apart; EXPLAIN a SELECT")
        for inner in explained:
            _check_statement(con, inner, depth)
        return
    if kind != QUERY_READ_TYPE:
        reason = QUERY_REFUSALS.get(
            kind, "only SELECT queries (and DESCRIBE, SHOW, SUMMARIZE, EXPLAIN) run here")
        raise QueryRefused(f"refused {kind} statement: {reason}")
    tree = json.loads(con().execute("SELECT json_serialize_sql(?)",
                                    [statement.query]).fetchone()[0])
    if tree.get("error"):
        raise QueryRefused(f"refused: this SELECT cannot be checked as a read "
                           f"({tree.get('error_message', 'no parse tree')})")
    for node in _nodes(tree):
        kind = node.get("type")
        if "cte_map" in node and "modifiers" in node and kind not in QUERY_READ_NODES:
            what = str(kind).removesuffix("_QUERY_NODE").removesuffix("_NODE")
            raise QueryRefused(f"refused {what} inside a SELECT: the history is "
                               "read-only here")
        if kind == "TABLE_FUNCTION":
            _check_table_function(con, node.get("function") or {}, depth)


def _check_table_function(con, function, depth):
    name = str(function.get("function_name", "")).lower()
    if name in QUERY_REFUSED_FUNCTIONS:
        raise QueryRefused(f"refused {name}(): {QUERY_REFUSED_FUNCTIONS[name]}")
    if name not in QUERY_SQL_FUNCTIONS:
        return
    arguments = function.get("arguments") or []
    literal = (arguments[0].get("expression") or {}).get("literal") if arguments else None
    if (not isinstance(literal, dict) or literal.get("kind") != "STRING"
            or depth >= _QUERY_NESTING):
        raise QueryRefused(f"refused {name}(): its SQL must be a string constant, "
                           "so that it can be checked")
    inner = _parse(literal["text"])
    if len(inner) != 1:
        raise QueryRefused(f"refused {name}(): it takes one statement")
    _check_statement(con, inner[0], depth + 1)


def _explained(text):
    """The statements an EXPLAIN may explain, found from DuckDB's own tokens.

    ``EXPLAIN``, then ``ANALYZE``/``ANALYSE`` or an option list in parentheses, then
    the statement; comments may come anywhere. As ``EXPLAIN (SELECT 1)`` has no
    option list but a statement in parentheses, both readings are taken: each one
    that parses as a single statement is returned (and each must be a read).
    """
    found = duckdb.tokenize(text)
    ends = [offset for offset, _ in found[1:]] + [len(text)]
    tokens = [(offset, kind, text[offset:end].strip().upper())
              for (offset, kind), end in zip(found, ends)
              if kind != duckdb.token_type.comment]
    if not tokens or tokens[0][2] != "EXPLAIN":
        return []
    at = 1
    if at < len(tokens) and tokens[at][2] in ("ANALYZE", "ANALYSE"):
        at += 1
    starts = [at]
    if at < len(tokens) and tokens[at][2].startswith("("):
        depth = 0
        for index in range(at, len(tokens)):
            if tokens[index][1] == duckdb.token_type.operator:
                depth += tokens[index][2].count("(") - tokens[index][2].count(")")
            if depth <= 0:
                starts.append(index + 1)
                break
    found = []
    for start in starts:
        if start >= len(tokens):
            continue
        try:
            parsed = duckdb.extract_statements(text[tokens[start][0]:])
        except duckdb.Error:
            continue
        if len(parsed) == 1:
            found.append(parsed[0])
    return found


def _nodes(tree):
    """Every dict in a parse tree (``json_serialize_sql``'s JSON)."""
    stack = [tree]
    while stack:
        item = stack.pop()
        if isinstance(item, dict):
            yield item
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)


@contextlib.contextmanager
def _checker():
    """A function giving an in-memory connection that only parses
    (``json_serialize_sql``), opened on first use: most refusals need none."""
    opened = []

    def connection():
        if not opened:
            opened.append(duckdb.connect(":memory:", config=dict(QUERY_CONFIG)))
            _lock_down(opened[0])
        return opened[0]
    try:
        yield connection
    finally:
        for con in opened:
            con.close()


def _lock_down(con):
    """Switch off file access and lock the configuration of a query connection."""
    for setting in ("SET TimeZone = 'UTC'", "SET enable_external_access = false",
                    "SET lock_configuration = true"):
        con.execute(setting)


class QueryResult:
    """A user's query result, streamed: ``columns``, ``types`` and :meth:`rows`.

    :meth:`rows` yields at most ``max_rows`` rows; once it is exhausted,
    ``capped`` tells whether the query had more.
    """

    def __init__(self, result, max_rows, stopped):
        self._result = result
        self._stopped = stopped
        self.columns = [d[0] for d in result.description or []]
        self.types = [str(d[1]) for d in result.description or []]
        self.max_rows = max_rows
        self.capped = False

    def rows(self):
        """The rows, in batches of :data:`QUERY_BATCH_ROWS` from DuckDB."""
        left = self.max_rows
        while left > 0:
            with self._stopped():
                batch = self._result.fetchmany(min(QUERY_BATCH_ROWS, left))
            if not batch:
                return
            left -= len(batch)
            yield from batch
        with self._stopped():
            self.capped = bool(self._result.fetchmany(1))


@contextlib.contextmanager
def open_query(db_path, sql, *, max_rows=QUERY_MAX_ROWS, wait_s=None,
               time_limit_s=QUERY_TIME_LIMIT_S):
    """Run a user's read-only SQL on the history and stream its result.

    Only reads run (:func:`check_query`). The connection is read-only, has no
    temporary directory, no file access, no extension loading, its memory held to
    :data:`QUERY_MEMORY_LIMIT` and its configuration locked, so a query can write
    nothing anywhere and read nothing outside the database.

    Parameters
    ----------
    db_path : pathlib.Path
        The history database.
    sql : str
        One or more statements; the result of the last is returned.
    max_rows : int, optional
        Rows returned at most (default :data:`QUERY_MAX_ROWS`, at most
        :data:`QUERY_MAX_ROWS_LIMIT`).
    wait_s : float, optional
        Longest wait for a writer (the nightly flow) to close the file [s];
        default :data:`READER_WAIT_S`.
    time_limit_s : float, optional
        The query, and the reading of its result, is stopped after this long [s]
        (default :data:`QUERY_TIME_LIMIT_S`), so that it cannot hold off the writers.

    Yields
    ------
    QueryResult

    Raises
    ------
    QueryRefused
        With the reason, for anything but a read.
    StoreBusy
        A writer held the history for the whole wait: "busy, retry".
    StoreError
        For SQL errors, a query out of memory and one stopped at its time limit,
        in one line.
    """
    errors.check_budget("--max-rows", max_rows, QUERY_MAX_ROWS_LIMIT, "rows",
                        "the result is printed as text; narrow the query or export a "
                        "copy of the database")
    if max_rows < 1:
        raise StoreError(f"--max-rows must be >= 1, not {max_rows}")
    statements = check_query(sql)
    with reader(db_path, wait_s=wait_s, config=QUERY_CONFIG) as con:
        _lock_down(con)
        stopper = threading.Timer(time_limit_s, con.interrupt)
        stopper.start()

        @contextlib.contextmanager
        def stopped():
            try:
                yield
            except duckdb.InterruptException:
                raise StoreError(
                    f"query stopped after {time_limit_s:g} s, so that it does not hold off"
                    " the nightly writes: narrow it (WHERE, LIMIT) or query a copy of the"
                    " database") from None
            except duckdb.OutOfMemoryException as exc:
                raise StoreError(f"query out of memory: it may use {QUERY_MEMORY_LIMIT} "
                                 f"(store.QUERY_MEMORY_LIMIT); narrow it "
                                 f"({exception_line(exc)})") from None
            except duckdb.PermissionException as exc:
                raise QueryRefused(f"refused: queries may read only the history "
                                   f"database, not files or other databases "
                                   f"({exception_line(exc)})") from None
            except duckdb.Error as exc:
                raise StoreError(f"SQL error: {exception_line(exc)}") from None

        try:
            with stopped():
                result = None
                for statement in statements:
                    result = con.execute(statement.query)
            yield QueryResult(result, max_rows, stopped)
        finally:
            stopper.cancel()


def query(db_path, sql, *, max_rows=QUERY_MAX_ROWS, wait_s=None,
          time_limit_s=QUERY_TIME_LIMIT_S):
    """Run a user's read-only SQL on the history (see :func:`open_query`).

    Returns
    -------
    columns : list of str
    rows : list of tuple
        At most ``max_rows`` (:data:`QUERY_MAX_ROWS` by default).
    """
    with open_query(db_path, sql, max_rows=max_rows, wait_s=wait_s,
                    time_limit_s=time_limit_s) as result:
        return result.columns, list(result.rows())


def _statement_kind(statement):
    """The statement's type name; ``UNKNOWN`` for a type this duckdb module cannot
    name (``UPDATE EXTENSIONS`` raised a bare ValueError before)."""
    try:
        return statement.type.name
    except ValueError:
        return "UNKNOWN"

