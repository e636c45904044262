"""Users' SQL on the history: the query guard (DuckDB's own statement types) and
streamed, capped, read-only results."""

import contextlib
import json
import threading

import duckdb

from corrugation import errors
from corrugation.display import exception_line
from corrugation.pipeline.store.connections import QUERY_TIME_LIMIT_S, StoreError, reader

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
