"""Loading canonical rows: idempotent by natural key, with the run log."""

import pandas as pd

from corrugation.pipeline.store.connections import StoreError, transaction
from corrugation.pipeline.store.schema import FLAG_SEPARATOR, TABLES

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
