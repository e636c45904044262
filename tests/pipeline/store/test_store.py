"""Tests of corrugation.pipeline.store."""

import duckdb
import pytest

from corrugation.pipeline import store


@pytest.fixture
def db(tmp_path):
    """A new, migrated history database."""
    path = tmp_path / "history.duckdb"
    with store.writer(path):
        pass
    return path


def test_migrations_create_the_documented_views(db):
    """A new database gets every table and view users' SQL relies on."""
    with store.reader(db) as con:
        names = {r[0] for r in con.execute(
            "SELECT table_name FROM information_schema.tables").fetchall()}
        assert {"weather_hourly", "weather_daily", "traffic_hourly", "photos",
                "ingest_runs", "rejected_inputs"} <= names
        assert store.schema_version(con) == store.MIGRATIONS[-1][0]
        columns = [r[0] for r in con.execute("DESCRIBE weather_hourly").fetchall()]
        assert columns == ["site_id", "observed_at", "local_date", "air_temp_c",
                           "snow_depth_cm", "snowfall_cm", "source", "qc_flags"]
        kinds = dict(con.execute("SELECT column_name, data_type FROM "
                                 "information_schema.columns WHERE table_name = "
                                 "'weather_hourly'").fetchall())
        assert kinds["observed_at"] == "TIMESTAMP WITH TIME ZONE"


def test_migrating_twice_changes_nothing(db):
    """Opening a migrated database for writing applies no migration again."""
    with store.writer(db) as con:
        assert con.execute("SELECT count(*) FROM schema_migrations").fetchone()[0] == \
            len(store.MIGRATIONS)


def test_newer_schema_is_refused(db):
    """A database from a newer program is not touched."""
    with store.writer(db) as con:
        con.execute("INSERT INTO schema_migrations (version, description) VALUES (99, 'x')")
    with pytest.raises(store.StoreError, match="newer"):
        with store.writer(db):
            pass


def test_reader_needs_an_existing_database(tmp_path):
    """Reading a history that does not exist says how to make one."""
    with pytest.raises(store.StoreError, match="ingest something first"):
        with store.reader(tmp_path / "none.duckdb"):
            pass


def test_reader_is_read_only(db):
    """A reader connection cannot write."""
    with store.reader(db) as con:
        with pytest.raises(duckdb.Error):
            con.execute("DELETE FROM ingest_runs")


@pytest.mark.parametrize("sql, message", [
    ("INSERT INTO ingest_runs VALUES ('x')", "read-only"),
    ("DROP VIEW photos", "read-only"),
    ("ATTACH '/tmp/other.duckdb'", "attach"),
    ("INSTALL httpfs", "extensions"),
    ("LOAD json", "extensions"),
    ("COPY ingest_runs TO '/tmp/x.csv'", "files"),
    ("SET threads = 1", "only SELECT"),
    ("SELECT * FROM read_csv('/etc/passwd')", "not files"),
    ("SELECT * FROM glob('/etc/*')", "not files"),
    ("SELECT 1; DELETE FROM ingest_runs", "read-only"),
])
def test_query_refuses_anything_but_reading_the_history(db, sql, message):
    """Writes, attaches, extensions and file access are refused with a reason."""
    with pytest.raises(store.QueryRefused, match=message):
        store.query(db, sql)


def test_query_reads(db):
    """SELECT, DESCRIBE and SHOW run and return columns and rows."""
    columns, rows = store.query(db, "SELECT 1 AS one, 'a' AS letter")
    assert columns == ["one", "letter"] and rows == [(1, "a")]
    columns, rows = store.query(db, "DESCRIBE photos")
    assert ("site_id",) == rows[0][:1]
    assert store.query(db, "SHOW TABLES")[1]


def test_query_sql_error_is_one_line(db):
    """A typo gives a one-line SQL error."""
    with pytest.raises(store.StoreError, match="SQL error") as info:
        store.query(db, "SELEC 1")
    assert "\n" not in str(info.value)


def test_load_refuses_rows_that_repeat_a_key(db):
    """A frame repeating a natural key is refused whole, so keys stay unique."""
    import pandas as pd
    frame = pd.DataFrame({
        "site_id": ["s", "s"], "source": ["x", "x"],
        "hour_start": pd.to_datetime(["2016-01-19T00:00Z"] * 2), "vehicles": [1.0, 2.0],
        "qc_flags": [[], []], "ingest_run_id": ["r", "r"]})
    run = {"ingest_run_id": "r", "started_at": pd.Timestamp.now(tz="UTC").to_pydatetime(),
           "kind": "traffic_hourly", "source_path": "/x.csv", "format": "canonical",
           "site_id": "s", "source_sha256": "0", "accepted": 2, "flagged": 0,
           "rejected": 0}
    with store.writer(db) as con:
        with pytest.raises(store.StoreError, match="natural key"):
            store.load(con, "traffic_hourly", frame, run, [])
        assert con.execute("SELECT count(*) FROM ingest_runs").fetchone()[0] == 0


def test_a_query_is_stopped_at_its_time_limit(db):
    """A runaway query ends with one line at its limit instead of holding off writers."""
    with pytest.raises(store.StoreError, match="query stopped after 0.2 s"):
        store.query(db, "SELECT count(*) FROM range(1000000000000) a", time_limit_s=0.2)
    columns, rows = store.query(db, "SELECT 1 AS one", time_limit_s=0.2)
    assert rows == [(1,)]


def test_a_writer_replaces_an_empty_file_left_by_a_killed_create(tmp_path):
    """A zero-byte database (a kill while DuckDB created it) is cleared, not fatal."""
    db = tmp_path / "history.duckdb"
    db.touch()
    with store.writer(db) as con:
        assert store.schema_version(con) > 0
    assert db.stat().st_size > 0
