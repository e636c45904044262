"""Concurrency: readers and writers of the history in separate processes.

DuckDB's file lock is per process, so every case runs its other party as a real
child process (``python -c`` on the package's own functions, or the installed
``corrugation`` command). What must hold (issue 8):

* a read while the history is written returns a state some writer committed, or
  fails with :class:`~corrugation.pipeline.store.StoreBusy` ("busy, retry") after
  its bounded wait; never another error, never a partial state;
* a write that meets a reader (or another writer) waits and lands: no lost write;
* a report page read while it is rewritten is the old or the new file, whole;
* a second nightly run of the same site and date is refused while one runs.
"""

import collections
import datetime
import json
import os
import pathlib
import subprocess
import sys
import time

import pytest

from corrugation.pipeline import night
from corrugation.pipeline import report, store
from corrugation.pipeline.ingest import load

from faultkit import SITE

CORRUGATION = pathlib.Path(sys.executable).parent / "corrugation"
HEADER = "observed_at,air_temp_c,snow_depth_cm,snowfall_cm\n"
DAY = datetime.date(2016, 1, 19)
#: `corrugation query` runs during the writes (each starts a Python process).
CLI_READS = 3
#: Rewrites of the day report's two files while they are read.
REWRITES = 300

#: The committed state a reader sees: runs, the rows the runs say they loaded, and
#: the rows there are. A state is consistent when the last two agree with the runs.
STATE_SQL = ("SELECT (SELECT count(*) FROM ingest_runs) AS runs, "
             "(SELECT coalesce(sum(accepted + flagged), 0) FROM ingest_runs) AS declared, "
             "(SELECT count(*) FROM weather_hourly_obs) AS loaded")

# A child that ingests the weather files of a folder, one ingest_path (one writer
# connection, one transaction) each, in name order, and prints each one done.
WRITER_LOOP = """
import pathlib, random, sys, time
from corrugation.pipeline import sites
from corrugation.pipeline.ingest import load
home, db, folder = map(pathlib.Path, sys.argv[1:4])
known = sites.list_sites(home)
for path in sorted(folder.glob("*.csv")):
    done = load.ingest_path(db, "weather", path, known[sys.argv[4]], known)
    assert not done.error, done.error
    print(path.name, flush=True)
    time.sleep(random.uniform(0, 0.02))  # vary where the readers meet the lock
"""

# A child that holds a writer or a reader connection until its stdin closes.
HOLD = """
import sys
from corrugation.pipeline import store
opened = store.writer if sys.argv[1] == "writer" else store.reader
with opened(sys.argv[2]) as con:
    con.execute("SELECT count(*) FROM ingest_runs").fetchall()
    print("held", flush=True)
    sys.stdin.read()
"""

# A child that writes a day's report (and the season page) with each of the two
# data-quality lists in turn, saying so after the first, then rewrites the day's
# two files with write_atomic, as the report writers do, many times over
# (rendering a report takes about a second).
REPORT_LOOP = """
import datetime, json, pathlib, sys
from corrugation.pipeline import paths, report, sites
home, db, out = map(pathlib.Path, sys.argv[1:4])
site = sites.list_sites(home)[sys.argv[4]]
texts = []
for missing in json.loads(sys.argv[6]):
    written = report.write_day_report(db, site, datetime.date(2016, 1, 19), out_dir=out,
                                      missing=missing)
    report.write_season_page(db, site, out_dir=out)
    texts.append({path: path.read_text(encoding="utf-8")
                  for path in (written["html"], written["markdown"])})
    if len(texts) == 1:
        print("written", flush=True)  # every file exists from here on
for i in range(int(sys.argv[5])):
    for path, text in texts[i % 2].items():
        paths.write_atomic(path, text)
print("done", flush=True)
"""

# A child that holds a site-date's nightly lock until its stdin closes.
HOLD_NIGHT = """
import datetime, sys
from corrugation.pipeline import night
with night.night_lock(sys.argv[1], sys.argv[2], datetime.date.fromisoformat(sys.argv[3])):
    print("held", flush=True)
    sys.stdin.read()
"""


def spawn(code, *args):
    """A child Python process running ``code`` with ``args``, pipes on every stream."""
    return subprocess.Popen([sys.executable, "-c", code, *map(str, args)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_held(child):
    """Block until the child says it holds its lock."""
    line = child.stdout.readline()
    assert line.strip() == "held", child.stderr.read()


def release(child):
    """Close the child's stdin so it lets go and finishes; it must exit cleanly."""
    _, err = child.communicate(timeout=60)
    assert child.returncode == 0, err


def weather_files(folder, sizes, first_hour=0, prefix="w"):
    """One canonical weather CSV per size, of that many consecutive new hours; the
    cumulative row counts (the committed states, in name order)."""
    folder.mkdir(parents=True, exist_ok=True)
    start = datetime.datetime(2016, 1, 1,
                              tzinfo=datetime.timezone(datetime.timedelta(hours=9)))
    hour, states = first_hour, [0]
    for index, size in enumerate(sizes):
        lines = []
        for _ in range(size):
            stamp = (start + datetime.timedelta(hours=hour)).isoformat()
            lines.append(f"{stamp},-{hour % 7}.5,{40 + hour % 5},0.5\n")
            hour += 1
        (folder / f"{prefix}{index:03d}.csv").write_text(HEADER + "".join(lines))
        states.append(states[-1] + size)
    return states


def assert_busy(message, holder_pid, doing):
    """The busy error: one line that says busy, who holds the history, and retry."""
    assert "\n" not in message.strip()
    assert "is busy" in message and "retry" in message, message
    assert f"process {holder_pid} " in message and doing in message, message


def content(db):
    """The loaded rows and the run log without its clock column, sorted."""
    with store.reader(db) as con:
        rows = con.execute("SELECT * FROM weather_hourly_obs ORDER BY ALL").fetchall()
        runs = con.execute("SELECT * EXCLUDE (started_at) FROM ingest_runs "
                           "ORDER BY ALL").fetchall()
    return rows, runs


@pytest.mark.slow
def test_reads_while_the_history_is_written_see_a_committed_state_or_busy(env, tmp_path):
    """While a child process ingests 30 files, every store.query and `corrugation
    query` returns a committed state (never a partial one, never going back) or
    says busy, retry; afterwards every write is there."""
    home, db, _ = env
    sizes = [1 + i % 4 for i in range(30)]
    states = weather_files(tmp_path / "drop", sizes)
    with store.writer(db):
        pass  # the schema exists before the first read
    writer = spawn(WRITER_LOOP, home, db, tmp_path / "drop", SITE)
    outcomes = collections.Counter()
    last_runs, attempt, cli, cli_floor = 0, 0, None, 0

    def check(runs, declared, rows, floor):
        """A committed state, and not older than one read before (``floor`` runs):
        a committed write is never undone."""
        assert declared == rows == states[runs], (runs, declared, rows)
        assert runs >= floor, (runs, floor)
        return runs

    def finish(cli):
        """The outcome of a `corrugation query`: a committed state, or exit 75."""
        out, err = cli.communicate(timeout=60)
        if cli.returncode == 0:
            check(*json.loads(out)[0].values(), cli_floor)
            outcomes["cli read"] += 1
        else:
            assert cli.returncode == 75, err
            assert err.startswith("corrugation: error: the history")
            assert_busy(err, writer.pid, "is writing it")
            outcomes["cli busy"] += 1

    while writer.poll() is None:
        time.sleep(0.005)  # leave the writer its share of the CPU
        # Half the reads try once (so some meet the writer's lock), half wait.
        wait = 0 if attempt % 2 == 0 else None
        attempt += 1
        try:
            _, [state] = store.query(db, STATE_SQL, wait_s=wait)
        except store.StoreBusy as exc:
            assert_busy(str(exc), writer.pid, "is writing it")
            outcomes["busy, tried once" if wait == 0 else "busy after the wait"] += 1
            continue
        last_runs = check(*state, last_runs)
        outcomes["read, tried once" if wait == 0 else "read, with waiting"] += 1
        if cli is not None and cli.poll() is not None:
            finish(cli)
            cli = None
        if cli is None and outcomes["cli read"] + outcomes["cli busy"] < CLI_READS:
            cli_floor = last_runs
            cli = subprocess.Popen([CORRUGATION, "query", STATE_SQL, "--format", "json",
                                    "--home", home], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True)
    if cli is not None:
        finish(cli)
    out, err = writer.communicate()
    assert writer.returncode == 0, err
    assert len(out.split()) == len(sizes)  # every ingest committed
    _, [state] = store.query(db, STATE_SQL)
    assert state == (len(sizes), states[-1], states[-1])
    print(f"reads during {len(sizes)} writes: {dict(outcomes)}")
    assert sum(outcomes.values()) > 0


def test_a_held_writer_makes_readers_fail_busy_and_retry_later(env, tmp_path, monkeypatch):
    """While another process holds the history for writing, store.query, the report
    and `corrugation query` (exit 75) each say busy, retry, in one line, and
    write nothing; once it is released they read."""
    home, db, known = env
    weather_files(tmp_path / "drop", [3])
    load.ingest_path(db, "weather", tmp_path / "drop" / "w000.csv", known[SITE], known)
    holder = spawn(HOLD, "writer", db)
    wait_held(holder)
    try:
        with pytest.raises(store.StoreBusy) as busy:
            store.query(db, STATE_SQL, wait_s=0.3)
        assert_busy(str(busy.value), holder.pid, "is writing it")
        monkeypatch.setattr(store.connections, "READER_WAIT_S", 0.3)
        with pytest.raises(store.StoreBusy):
            report.write_day_report(db, known[SITE], DAY, out_dir=tmp_path / "reports")
        assert not list((tmp_path / "reports").glob("*/*"))
        monkeypatch.undo()
        done = subprocess.run([CORRUGATION, "query", STATE_SQL, "--home", home],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 75 and done.stdout == ""
        assert done.stderr.startswith(f"corrugation: error: the history {db} is busy")
        assert_busy(done.stderr, holder.pid, "is writing it")
    finally:
        release(holder)
    assert store.query(db, STATE_SQL)[1] == [(1, 3, 3)]


def test_a_writer_waits_for_a_reader_and_its_write_lands(env, tmp_path):
    """A `corrugation ingest` started while another process reads the history waits
    for it instead of failing, and loads exactly what an undisturbed ingest loads."""
    home, db, known = env
    weather_files(tmp_path / "drop", [2, 5])
    first, second = sorted((tmp_path / "drop").glob("*.csv"))
    load.ingest_path(db, "weather", first, known[SITE], known)
    reference = tmp_path / "reference.duckdb"
    for path in (first, second):
        load.ingest_path(reference, "weather", path, known[SITE], known)
    holder = spawn(HOLD, "reader", db)
    wait_held(holder)
    try:
        with pytest.raises(store.StoreBusy) as busy:
            with store.writer(db, wait_s=0):
                pass
        assert_busy(str(busy.value), holder.pid, "is reading it")
        ingest = subprocess.Popen([CORRUGATION, "ingest", "weather", second, "--site",
                                   SITE, "--home", home], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
        time.sleep(1.0)  # let it reach the lock: it cannot finish while the reader holds
        assert ingest.poll() is None
    finally:
        release(holder)
    _, err = ingest.communicate(timeout=60)
    assert ingest.returncode == 0, err
    assert content(db) == content(reference)


@pytest.mark.slow
def test_two_writers_at_once_lose_no_write(env, tmp_path):
    """Two processes ingesting at the same time (two nights of different dates, or
    a night and a manual ingest) both finish, and every row of both is there."""
    home, db, _ = env
    a = weather_files(tmp_path / "a", [1 + i % 3 for i in range(15)], prefix="a")
    b = weather_files(tmp_path / "b", [1 + i % 5 for i in range(15)],
                      first_hour=10_000, prefix="b")
    with store.writer(db):
        pass
    writers = [spawn(WRITER_LOOP, home, db, tmp_path / folder, SITE) for folder in "ab"]
    for child in writers:
        out, err = child.communicate(timeout=120)
        assert child.returncode == 0, err
        assert len(out.split()) == 15
    assert store.query(db, STATE_SQL)[1] == [(30, a[-1] + b[-1], a[-1] + b[-1])]


def test_only_a_lock_conflict_is_retried(tmp_path, monkeypatch):
    """A file that is not a database fails at once with its own error, not busy."""
    junk = tmp_path / "history.duckdb"
    junk.write_bytes(os.urandom(5000))

    def no_retry(seconds):
        raise AssertionError("a non-lock error was retried")
    monkeypatch.setattr(store.connections.time, "sleep", no_retry)
    for opened in (store.reader, store.writer):
        with pytest.raises(store.StoreError, match="not a valid DuckDB database") as error:
            with opened(junk):
                pass
        assert not isinstance(error.value, store.StoreBusy)


@pytest.mark.slow
def test_a_report_read_while_it_is_rewritten_is_always_whole(env, tmp_path):
    """Reading the day report, its Markdown and the season page in a loop while a
    child process writes them and rewrites the day's files 300 times gives the old
    or the new bytes, never a torn file, and leaves no temporary file behind."""
    home, db, known = env
    weather_files(tmp_path / "drop", [24], first_hour=18 * 24)  # the 19th, local
    load.ingest_path(db, "weather", tmp_path / "drop" / "w000.csv", known[SITE], known)
    variants = [["weather: no new file"],
                [f"camera gate-{i}: {i} unreadable frames" for i in range(200)]]
    expected = collections.defaultdict(set)
    for index, missing in enumerate(variants):
        out = tmp_path / f"reference-{index}"
        report.write_day_report(db, known[SITE], DAY, out_dir=out, missing=missing)
        report.write_season_page(db, known[SITE], out_dir=out)
        for path in (out / SITE).iterdir():
            expected[path.name].add(path.read_bytes())
    assert all(len(expected[f"{DAY}.{ext}"]) == 2 for ext in ("html", "md"))
    live = tmp_path / "reports"
    child = spawn(REPORT_LOOP, home, db, live, SITE, REWRITES, json.dumps(variants))
    assert child.stdout.readline().strip() == "written", child.stderr.read()
    reads = collections.Counter()
    while child.poll() is None:
        for name, versions in expected.items():
            try:
                data = (live / SITE / name).read_bytes()
            except FileNotFoundError:  # a replaced file must never be missing
                reads["missing"] += 1
                continue
            reads["whole" if data in versions else "torn"] += 1
    out, err = child.communicate()
    assert child.returncode == 0, err
    print(f"report reads during {REWRITES} rewrites: {dict(reads)}")
    assert reads["torn"] == reads["missing"] == 0 and reads["whole"] > 0
    assert sorted(p.name for p in (live / SITE).iterdir()) == sorted(expected)


def test_a_second_night_in_another_process_is_refused(tmp_path):
    """While one process runs a site-date's night, another is refused with a clear
    message; other dates are not; a killed run leaves no stale lock."""
    other = DAY + datetime.timedelta(days=1)
    holder = spawn(HOLD_NIGHT, tmp_path, SITE, DAY)
    try:
        wait_held(holder)
        with pytest.raises(night.NightBusy, match=f"a nightly run of {SITE} for {DAY} "
                           "is already running"):
            with night.night_lock(tmp_path, SITE, DAY):
                pass
        with night.night_lock(tmp_path, SITE, other):
            pass
    finally:
        holder.kill()  # as kill -9 of the nightly: the kernel drops its lock
        holder.communicate(timeout=60)
    with night.night_lock(tmp_path, SITE, DAY) as path:
        assert path.read_text().strip() == str(os.getpid())
