"""Tests of corrugation.pipeline.store.schema: migrations as numbered SQL files."""

import duckdb
import pytest

from corrugation.pipeline import store
from corrugation.pipeline.store import schema


def test_the_shipped_migrations_are_numbered_and_described():
    """Versions 1..n, each with its description and some SQL."""
    versions = [version for version, _, _ in store.MIGRATIONS]
    assert versions == list(range(1, len(versions) + 1)) and len(versions) >= 9
    assert all(description and sql.strip() for _, description, sql in store.MIGRATIONS)
    assert store.MIGRATIONS[0][1] == "observation tables, run log and the users' views"


def test_a_new_history_is_at_the_newest_version(tmp_path):
    """Migrating an empty database applies every file, in order, once."""
    con = duckdb.connect(str(tmp_path / "h.duckdb"))
    store.migrate(con)
    store.migrate(con)
    assert store.schema_version(con) == store.MIGRATIONS[-1][0]
    rows = con.execute("SELECT version, description FROM schema_migrations "
                       "ORDER BY version").fetchall()
    assert rows == [(v, d) for v, d, _ in store.MIGRATIONS]


@pytest.mark.parametrize("files, message", [
    ({"0001_a.sql": "-- a\nSELECT 1;", "0003_c.sql": "-- c\nSELECT 1;"}, "without gaps"),
    ({"0001_a.sql": "SELECT 1;"}, "first line must be"),
])
def test_a_bad_migrations_folder_is_refused(tmp_path, files, message):
    """A gap in the numbers or a file without its description line is refused."""
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    with pytest.raises(ValueError, match=message):
        schema.read_migrations(tmp_path)
