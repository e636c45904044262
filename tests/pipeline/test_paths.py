"""Tests of corrugation.pipeline.paths: the data home, the database and whole writes."""

import errno
import os
import pathlib

import pytest

from corrugation.pipeline import paths

VARIABLES = ("CORRUGATION_HOME", "CORRUGATION_DB", "XDG_DATA_HOME")


@pytest.fixture
def clean_env(monkeypatch, tmp_path):
    """No CORRUGATION_* or XDG_DATA_HOME variable, and HOME a fresh folder."""
    for name in VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "user"))
    return monkeypatch


def test_data_home_default_is_under_local_share(clean_env, tmp_path):
    """With nothing set the home is ~/.local/share/corrugation."""
    assert paths.data_home() == tmp_path / "user" / ".local" / "share" / "corrugation"


def test_data_home_follows_xdg_data_home(clean_env, tmp_path):
    """XDG_DATA_HOME replaces ~/.local/share."""
    clean_env.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert paths.data_home() == tmp_path / "xdg" / "corrugation"


def test_data_home_variable_beats_xdg(clean_env, tmp_path):
    """CORRUGATION_HOME is the home itself, ahead of XDG_DATA_HOME."""
    clean_env.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    clean_env.setenv("CORRUGATION_HOME", str(tmp_path / "mine"))
    assert paths.data_home() == tmp_path / "mine"


def test_data_home_argument_beats_the_variable(clean_env, tmp_path):
    """--home wins over CORRUGATION_HOME, and ~ in it is the user's home."""
    clean_env.setenv("CORRUGATION_HOME", str(tmp_path / "mine"))
    assert paths.data_home("~/given") == tmp_path / "user" / "given"
    assert paths.data_home(tmp_path / "given") == tmp_path / "given"


def test_an_empty_variable_counts_as_unset(clean_env, tmp_path):
    """CORRUGATION_HOME= (empty) falls through to the default, not to the cwd."""
    clean_env.setenv("CORRUGATION_HOME", "")
    assert paths.data_home() == tmp_path / "user" / ".local" / "share" / "corrugation"


def test_database_defaults_to_the_home(clean_env, tmp_path):
    """Without --db or CORRUGATION_DB the history is HOME/history.duckdb."""
    assert paths.database_path(home=tmp_path / "h") == tmp_path / "h" / paths.DATABASE_NAME
    clean_env.setenv("CORRUGATION_HOME", str(tmp_path / "env-home"))
    assert paths.database_path() == tmp_path / "env-home" / paths.DATABASE_NAME


def test_database_variable_and_argument(clean_env, tmp_path):
    """CORRUGATION_DB beats the home's file; --db beats both, ~ expanded."""
    clean_env.setenv("CORRUGATION_DB", str(tmp_path / "env.duckdb"))
    assert paths.database_path(home=tmp_path / "h") == tmp_path / "env.duckdb"
    assert paths.database_path("~/given.duckdb", tmp_path / "h") == (
        tmp_path / "user" / "given.duckdb")


def test_locations_pairs_home_and_database(clean_env, tmp_path):
    """locations(home, db) is (data_home(home), database_path(db, home))."""
    home, db = paths.locations(tmp_path / "h")
    assert (home, db) == (tmp_path / "h", tmp_path / "h" / paths.DATABASE_NAME)
    home, db = paths.locations(tmp_path / "h", tmp_path / "other.duckdb")
    assert (home, db) == (tmp_path / "h", tmp_path / "other.duckdb")


@pytest.mark.parametrize("text", ["sapporo-tollgate", "cam_1.north", "A-Z_0.9"])
def test_file_safe_keeps_safe_names(text):
    """Letters, digits, '.', '-' and '_' pass unchanged."""
    assert paths.file_safe(text) == text


@pytest.mark.parametrize("text", [
    "a/b", "..\\..\\x", "cam 1", "a\nb", "a\x00b", "tab\there", "\x1b[31m", "札幌",
    "café", "a:b*c?", "semi;colon", "quote'\"",
])
def test_file_safe_replaces_every_unsafe_character(text):
    """Separators, control characters, spaces and non-ASCII each become one '_'."""
    safe = paths.file_safe(text)
    assert len(safe) == len(text)
    assert all(c.isascii() and (c.isalnum() or c in "._-") for c in safe)
    assert all(s == t for s, t in zip(safe, text) if t.isascii() and (t.isalnum() or t in "._-"))
    assert "/" not in safe and "\\" not in safe


@pytest.mark.parametrize("text", [".", "..", "..."])
def test_file_safe_never_names_this_or_the_parent_folder(tmp_path, text):
    """A name of dots alone ('..' would climb a folder as an evidence path part)
    is made of '_': joined under a folder it stays inside that folder."""
    safe = paths.file_safe(text)
    assert safe not in (".", "..")
    joined = (tmp_path / "evidence" / safe / "day").resolve()
    assert joined.parent.parent == (tmp_path / "evidence").resolve()


def test_write_atomic_replaces_the_whole_file(tmp_path):
    """A shorter new content leaves none of the old bytes, and no temporary file."""
    path = tmp_path / "report.html"
    path.write_bytes(b"x" * 10_000)
    assert paths.write_atomic(path, b"<html>new</html>") == path
    assert path.read_bytes() == b"<html>new</html>"
    assert os.listdir(tmp_path) == ["report.html"]


def test_write_atomic_writes_text_as_utf8(tmp_path):
    """A str is written as UTF-8."""
    path = paths.write_atomic(tmp_path / "page.html", "札幌 −3 °C")
    assert path.read_bytes() == "札幌 −3 °C".encode("utf-8")


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_write_atomic_gives_a_plain_writes_mode(tmp_path, umask):
    """The file's mode is the one open(path, 'w') gives under the same umask."""
    previous = os.umask(umask)
    try:
        written = paths.write_atomic(tmp_path / "atomic.txt", "a")
        plain = tmp_path / "plain.txt"
        plain.write_text("a")
    finally:
        os.umask(previous)
    assert written.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777


def test_a_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    """A disk full at the flush: the old file is whole, the temporary file is gone,
    and the error reaches the caller; the temporary file was hidden meanwhile."""
    path = tmp_path / "report.html"
    path.write_text("old page")
    seen = []

    def disk_full(descriptor):
        seen.extend(os.listdir(tmp_path))
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(os, "fsync", disk_full)
    with pytest.raises(OSError, match="No space left"):
        paths.write_atomic(path, "new page " * 1000)
    monkeypatch.undo()
    assert path.read_text() == "old page"
    assert os.listdir(tmp_path) == ["report.html"]
    temporary = [name for name in seen if name != "report.html"]
    assert len(temporary) == 1 and temporary[0].startswith(".")
    assert not pathlib.PurePath(temporary[0]).match("*.html")


def test_data_that_cannot_be_written_keeps_the_old_file(tmp_path):
    """Data neither bytes nor text fails before the rename: old file kept, no leftover."""
    path = tmp_path / "frame.jpg"
    path.write_bytes(b"old")
    with pytest.raises(TypeError):
        paths.write_atomic(path, 12345)
    assert path.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["frame.jpg"]
