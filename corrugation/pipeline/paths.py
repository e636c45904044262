"""Where the data home and the history database are.

The data home holds the user's site files and, by default, the DuckDB history:
``--home DIR``, else ``$CORRUGATION_HOME``, else ``$XDG_DATA_HOME/corrugation``
(``~/.local/share/corrugation``). The database is ``--db PATH``, else
``$CORRUGATION_DB``, else ``HOME/history.duckdb``.
"""

import os
import pathlib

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
