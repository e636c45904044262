"""Where the data home and the history database are.

The data home holds the user's site files and, by default, the DuckDB history:
``--home DIR``, else ``$CORRUGATION_HOME``, else ``$XDG_DATA_HOME/corrugation``
(``~/.local/share/corrugation``). The database is ``--db PATH``, else
``$CORRUGATION_DB``, else ``HOME/history.duckdb``. Files written under them
(reports, evidence frames) are written whole (:func:`write_atomic`).
"""

import os
import pathlib
import secrets

DATABASE_NAME = "history.duckdb"


def data_home(home=None):
    """The data home folder (not created here)."""
    if home:
        return pathlib.Path(home).expanduser()
    if os.environ.get("CORRUGATION_HOME"):
        return pathlib.Path(os.environ["CORRUGATION_HOME"]).expanduser()
    base = os.environ.get("XDG_DATA_HOME") or pathlib.Path.home() / ".local" / "share"
    return pathlib.Path(base) / "corrugation"


def locations(home=None, db=None):
    """(data home, history database) from the ``--home`` and ``--db`` options."""
    return data_home(home), database_path(db, home)


def database_path(db=None, home=None):
    """The history database file (not created here)."""
    if db:
        return pathlib.Path(db).expanduser()
    if os.environ.get("CORRUGATION_DB"):
        return pathlib.Path(os.environ["CORRUGATION_DB"]).expanduser()
    return data_home(home) / DATABASE_NAME


def file_safe(text):
    """``text`` as a file-name part: characters other than ASCII letters, digits,
    ``.``, ``-`` and ``_`` become ``_`` (site and camera ids name files), and a name
    of dots alone becomes ``_`` s too: a camera listed as ``..`` in a site file
    would otherwise name the parent folder of its evidence path."""
    safe = "".join(c if c.isascii() and (c.isalnum() or c in "._-") else "_" for c in text)
    return "_" * len(safe) if safe.strip(".") == "" else safe


def write_atomic(path, data):
    """Write ``data`` (bytes, or text as UTF-8) to ``path`` so that a reader, or a
    crash, sees the old file or the new one, never part of either.

    The bytes go to a hidden temporary file in the same folder (named so no report
    or frame glob matches it), are flushed to disk, and replace ``path`` in one
    rename, so a browser or a copy job reading a page while the nightly rewrites it
    never sees half a page, and a killed run leaves no torn file. The file gets the
    mode a plain write would (``0o666`` less the umask).
    """
    path = pathlib.Path(path)
    temporary = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    if isinstance(data, str):
        data = data.encode("utf-8")
    descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    # The rename itself lasts across a power cut only once the folder is on disk.
    folder = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(folder)
    finally:
        os.close(folder)
    return path
