"""The history's schema: the migrations (numbered ``.sql`` files beside this module),
the observation tables' natural keys, and the applied schema version."""

import pathlib

#: Folder of the migrations: ``NNNN_name.sql``, the version its number, the first
#: line a ``--`` comment with its description.
MIGRATIONS_FOLDER = pathlib.Path(__file__).with_name("migrations")


def read_migrations(folder=MIGRATIONS_FOLDER):
    """The migrations of a folder, in order: (version, description, SQL)."""
    out = []
    for path in sorted(folder.glob("[0-9][0-9][0-9][0-9]_*.sql")):
        first, _, sql = path.read_text(encoding="utf-8").partition("\n")
        if not first.startswith("-- "):
            raise ValueError(f"{path}: the first line must be '-- <description>'")
        out.append((int(path.name[:4]), first[3:].strip(), sql))
    versions = [version for version, _, _ in out]
    if versions != list(range(1, len(versions) + 1)):
        raise ValueError(f"{folder}: migrations must be numbered 1, 2, ... without gaps, "
                         f"not {versions}")
    return out


#: Ordered migrations: (version, description, SQL). Never edit a released one;
#: append a new version instead. The observation tables carry no PRIMARY KEY: their
#: natural keys (``TABLES``) are kept unique by :func:`load`, the one writer, which
#: deletes and inserts by key in one transaction; a key index made a repeated load
#: of the I-94 file four times slower.
MIGRATIONS = read_migrations()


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


def schema_version(con):
    """Highest applied migration, 0 for a new database."""
    # duckdb_tables() answers in a tenth of the time information_schema takes.
    exists = con.execute("SELECT count(*) FROM duckdb_tables() "
                         "WHERE table_name = 'schema_migrations'").fetchone()[0]
    if not exists:
        return 0
    return con.execute("SELECT coalesce(max(version), 0) FROM schema_migrations").fetchone()[0]
