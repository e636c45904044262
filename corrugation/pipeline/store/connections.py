"""Connections to the history: one writer or many readers, waits and locks, and the
failures of opening, writing and committing."""

import contextlib
import fcntl
import os
import pathlib
import random
import re
import time

import duckdb

from corrugation import errors
from corrugation.display import exception_line
from corrugation.pipeline.store import schema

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


def migrate(con):
    """Apply the migrations this database lacks, each in its own transaction."""
    newest = schema.MIGRATIONS[-1][0]
    if schema.schema_version(con) == newest:
        return
    con.execute("CREATE TABLE IF NOT EXISTS schema_migrations ("
                "version INTEGER PRIMARY KEY, description VARCHAR NOT NULL, "
                "applied_at TIMESTAMPTZ NOT NULL DEFAULT current_timestamp)")
    current = schema.schema_version(con)
    if current > newest:
        raise StoreError(f"the database is at schema version {current}, newer than this "
                         f"program's {newest}: upgrade corrugation")
    for version, description, sql in schema.MIGRATIONS:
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
