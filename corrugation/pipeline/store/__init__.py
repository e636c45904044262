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

The package, by concern: :mod:`.schema` (the migrations, numbered ``.sql`` files in
``migrations/``, and the tables' natural keys), :mod:`.connections` (writers and
readers, waits, locks, failures), :mod:`.loads` (idempotent loads and the run log)
and :mod:`.guard` (users' SQL, decided on DuckDB's statement types). Everything is
imported from here.
"""

from corrugation.pipeline.store.connections import (
    DUCKDB_MAGIC, LOCK_RETRY_FIRST_S, LOCK_RETRY_MAX_S, QUERY_TIME_LIMIT_S, READER_WAIT_S,
    WRITER_WAIT_S, NotAHistory, StoreBusy, StoreError, StoreWriteError,
    check_database_file, clear_empty_database, migrate, reader, transaction, writer)
from corrugation.pipeline.store.guard import (
    QUERY_BATCH_ROWS, QUERY_CONFIG, QUERY_MAX_ROWS, QUERY_MAX_ROWS_LIMIT,
    QUERY_MEMORY_LIMIT, QUERY_READ_NODES, QUERY_READ_TYPE, QUERY_REFUSALS,
    QUERY_REFUSED_FUNCTIONS, QUERY_SQL_FUNCTIONS, QueryRefused, QueryResult, check_query,
    open_query, query)
from corrugation.pipeline.store.loads import load, record_run, run_exists
from corrugation.pipeline.store.schema import (
    FLAG_SEPARATOR, MIGRATIONS, TABLES, schema_version)

__all__ = [
    "DUCKDB_MAGIC",
    "LOCK_RETRY_FIRST_S",
    "LOCK_RETRY_MAX_S",
    "QUERY_TIME_LIMIT_S",
    "READER_WAIT_S",
    "WRITER_WAIT_S",
    "NotAHistory",
    "StoreBusy",
    "StoreError",
    "StoreWriteError",
    "check_database_file",
    "clear_empty_database",
    "migrate",
    "reader",
    "transaction",
    "writer",
    "QUERY_BATCH_ROWS",
    "QUERY_CONFIG",
    "QUERY_MAX_ROWS",
    "QUERY_MAX_ROWS_LIMIT",
    "QUERY_MEMORY_LIMIT",
    "QUERY_READ_NODES",
    "QUERY_READ_TYPE",
    "QUERY_REFUSALS",
    "QUERY_REFUSED_FUNCTIONS",
    "QUERY_SQL_FUNCTIONS",
    "QueryRefused",
    "QueryResult",
    "check_query",
    "open_query",
    "query",
    "load",
    "record_run",
    "run_exists",
    "FLAG_SEPARATOR",
    "MIGRATIONS",
    "TABLES",
    "schema_version",
]
