"""Crash safety: ``kill -9`` the nightly flow at random points; the history survives.

Every trial runs ``corrugation nightly --json`` in a fresh process on a fresh copy
of one small night (weather, traffic, 4 frames per camera) and SIGKILLs it at a
point drawn with a seeded RNG; in 7 of the 14 trials the rerun is killed too (a
crash during the recovery), so there are 21 kills. The kills are spread over the
three phases by watching the child from outside, never by hooks in the code: its
Prefect log lines
(each task's end) and the files it writes (evidence frames, report pages) mark
where it is, and a kill lands at a random delay after a marker, drawn uniformly
over the time the uninterrupted reference run spent in that phase. The phase is
then classified from the markers the trial itself showed before the kill.

After each kill:

1. the database (a copy of the file and its WAL) opens read-write, and passes an
   integrity check (:func:`storekit.integrity_check`: DuckDB has no integrity pragma; block
   checksums are verified as blocks are read, so every table is read in full,
   with its storage info; the natural keys are unique, no row refers to an ingest
   run that is not logged, the tables are those of the migrations applied; then
   CHECKPOINT);
2. the night lock is free (the killed process's lock file does not refuse);
3. the run log does not call the night complete unless it is;
4. after the trial's last kill, a plain rerun (no ``--force``) completes the
   night, and every table (paths relative to the home, wall-clock columns left
   out) and every report and evidence file equals the uninterrupted reference
   run's.

The children talk to the session's Prefect server (``prefect_api``, tests/conftest.py),
not a temporary server each (10-20 s apiece). Two trials run at a time, in separate
homes.
"""

import collections
import concurrent.futures
import dataclasses
import datetime
import json
import os
import pathlib
import random
import shutil
import signal
import struct
import subprocess
import sys
import time

import duckdb
import nightkit
import pytest
from nightkit import NIGHT, SITE
from storekit import integrity_check

from corrugation.pipeline import night
from corrugation.pipeline import sites, store

DAY = datetime.date.fromisoformat(NIGHT)
#: Kills, the seed of the kill points, and the trials whose rerun is killed too
#: (so 21 kills take 14 final reruns: the file keeps to its time budget).
TRIALS = 21
SEED = 20260115
DOUBLE_KILLS = 7
#: Trials run at a time (each in its own home).
PARALLEL = 2
#: Columns that hold the wall clock, not the inputs (left out of the comparison).
CLOCK_COLUMNS = {("ingest_runs", "started_at"), ("schema_migrations", "applied_at")}
#: Longest wait for one run [s] (a run takes about 8 s here).
RUN_TIMEOUT_S = 180.0

#: Where a run is, in order: (marker, phase of the time after it). Log markers are
#: Prefect's "Task run '<name>' - Finished" lines; file markers are outputs.
MARKERS = (
    ("start", "startup"),
    ("flow", "ingest"),
    ("task:log night started", "ingest"),
    ("task:ingest weather weather", "ingest"),
    ("task:ingest traffic traffic", "ingest"),
    ("task:ingest photos gate-north", "ingest"),
    ("task:ingest photos gate-south", "detection"),
    ("task:analyse gate-north", "detection"),
    ("file:evidence gate-north", "detection"),
    ("task:analyse gate-south", "writes"),
    ("file:evidence gate-south", "writes"),
    ("file:report day", "writes"),
    ("file:report summary", "writes"),
    ("file:season page", "writes"),
    ("flow finished", "after the flow"),  # the run log written; Prefect's teardown
    ("exit", None),
)
MARKER_INDEX = {name: i for i, (name, _) in enumerate(MARKERS)}
PHASES = ("ingest", "detection", "writes")


# ---------------------------------------------------------------- the night's inputs

def build_home(home):
    """A data home with the night's drop folders and calibrated cameras."""
    for camera, calibration in nightkit.write_night_drop(home / "drop" / SITE).items():
        sites.write_calibration(home, SITE, camera, calibration)


def late_frame(home, camera="gate-north", hhmmss="153000"):
    """Copy a frame as one more, later file of the camera (a JPEG comment makes its
    bytes differ): the late data a forced rerun is for."""
    folder = home / "drop" / SITE / "cameras" / camera / NIGHT
    source = sorted(folder.glob("*.jpg"))[0].read_bytes()
    body = b"late frame"
    data = source[:2] + b"\xff\xfe" + struct.pack(">H", len(body) + 2) + body + source[2:]
    (folder / f"{camera}_{NIGHT.replace('-', '')}_{hhmmss}.jpg").write_bytes(data)


# ---------------------------------------------------------------- one run, watched

class Night:
    """``corrugation nightly`` of the test night in ``home``, in its own session,
    with the markers it has shown so far (monotonic time of each)."""

    def __init__(self, home, api_url, force=False):
        self.home = pathlib.Path(home)
        env = {**os.environ, "PREFECT_API_URL": api_url,
               "PREFECT_HOME": str(self.home.parent / f"{self.home.name}-prefect"),
               "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
               "PREFECT_LOGGING_LEVEL": "INFO"}
        for name in ("CORRUGATION_HOME", "CORRUGATION_DB"):
            env.pop(name, None)
        command = [str(pathlib.Path(sys.executable).with_name("corrugation")), "nightly",
                   "--home", str(self.home), "--site", SITE, "--date", NIGHT, "--json"]
        self.seen = {"start": time.monotonic()}
        # Outputs an earlier, killed run left count only once this run rewrites them.
        self._since = time.time() - 0.01
        runs = len(list(self.home.parent.glob(f"{self.home.name}-stderr-*.txt")))
        self.stderr_path = self.home.parent / f"{self.home.name}-stderr-{runs}.txt"
        self._stderr = open(self.stderr_path, "wb")
        self.proc = subprocess.Popen(command + (["--force"] if force else []), env=env,
                                     stdout=subprocess.PIPE, stderr=self._stderr,
                                     start_new_session=True)
        self._read_at = 0
        self._files = {
            "file:evidence gate-north": self.home / "evidence" / SITE / "gate-north" / NIGHT,
            "file:evidence gate-south": self.home / "evidence" / SITE / "gate-south" / NIGHT,
            "file:report day": self.home / "reports" / SITE / f"{NIGHT}.html",
            "file:report summary": self.home / "reports" / SITE / f"{NIGHT}.md",
            "file:season page": self.home / "reports" / SITE / "index.html"}

    def poll(self):
        """Note the markers that appeared since the last poll; True once exited."""
        now = time.monotonic()
        with open(self.stderr_path, "rb") as handle:
            handle.seek(self._read_at)
            chunk = handle.read()
        complete = chunk[:chunk.rfind(b"\n") + 1]
        self._read_at += len(complete)
        for line in complete.decode(errors="replace").splitlines():
            if "Beginning flow run" in line:
                self.seen.setdefault("flow", now)
            elif "Flow run '" in line and "Finished in state" in line:
                self.seen.setdefault("flow finished", now)
            elif "Task run '" in line and "Finished in state" in line:
                name = line.split("Task run '", 1)[1].split("'", 1)[0]
                if name.startswith("analyse "):
                    name = " ".join(name.split()[:2])
                self.seen.setdefault(f"task:{name}", now)
        for marker, path in self._files.items():
            if marker not in self.seen and self._written(path):
                self.seen[marker] = now
        exited = self.proc.poll() is not None
        if exited:
            self.seen.setdefault("exit", now)
        return exited

    def _written(self, path):
        """Whether this run has written the file (or a file in the folder)."""
        try:
            if path.is_dir():
                return any(p.stat().st_mtime >= self._since for p in path.iterdir())
            return path.stat().st_mtime >= self._since
        except OSError:  # not there (yet), or replaced while looked at
            return False

    def last_marker(self):
        """The furthest marker seen, in :data:`MARKERS` order."""
        return max(self.seen, key=MARKER_INDEX.__getitem__)

    def finish(self):
        """Wait for the run's end: (exit code, its JSON summary or None)."""
        out, _ = self.proc.communicate(timeout=RUN_TIMEOUT_S)
        self.poll()
        self._stderr.close()
        try:
            return self.proc.returncode, json.loads(out)
        except ValueError:
            return self.proc.returncode, None

    def kill(self):
        """SIGKILL the run's process (only it: what it started is left, as a real
        kill -9 leaves it) and reap it."""
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()
        self.proc.stdout.close()  # unread: a child it left may still hold the pipe
        self._stderr.close()

    def stderr(self):
        return self.stderr_path.read_text(errors="replace")


def leftover_processes(session):
    """Process ids still in the session a killed run led (its own children)."""
    found = []
    for entry in pathlib.Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == session and fields[0] != "Z":  # session id, not a zombie
            found.append(int(entry.name))
    return found


def end_processes(pids, timeout_s=10.0):
    """SIGKILL these processes (ours) and wait until they are gone."""
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    deadline = time.monotonic() + timeout_s
    while any(pathlib.Path(f"/proc/{pid}").exists() for pid in pids):
        if time.monotonic() > deadline:
            break
        time.sleep(0.05)


# ---------------------------------------------------------------- what is compared

def content(home):
    """Every base table's rows, sorted, with the home's path as ``HOME`` and the
    clock columns left out; plus every report and evidence file's bytes."""
    home = pathlib.Path(home)
    prefix = str(home.resolve())
    con = duckdb.connect(str(home / "history.duckdb"), read_only=True)
    try:
        con.execute("SET TimeZone = 'UTC'")
        tables = {}
        for (table,) in con.execute("SELECT table_name FROM duckdb_tables() "
                                    "ORDER BY 1").fetchall():
            columns = [c for (c,) in con.execute(
                "SELECT column_name FROM duckdb_columns() WHERE table_name = ? "
                "ORDER BY column_index", [table]).fetchall()
                if (table, c) not in CLOCK_COLUMNS]
            rows = con.execute(f"SELECT {', '.join(columns)} FROM {table}").fetchall()
            tables[table] = sorted(repr(row).replace(prefix, "HOME") for row in rows)
    finally:
        con.close()
    files = {str(p.relative_to(home)): p.read_bytes().replace(prefix.encode(), b"HOME")
             for folder in ("reports", "evidence") for p in sorted((home / folder).rglob("*"))
             if p.is_file()}
    return tables, files


def lock_is_free(home):
    """Whether the night's lock can be taken (the killed run's does not refuse)."""
    try:
        with night.night_lock(home, SITE, DAY):
            return True
    except night.NightBusy:
        return False


# ---------------------------------------------------------------- reference and trials

@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """A home with the night's inputs, never run."""
    home = tmp_path_factory.mktemp("pristine") / "home"
    build_home(home)
    return home


@pytest.fixture(scope="module")
def reference(tmp_path_factory, pristine, prefect_api):
    """The uninterrupted run: its content, its marker times [s after start], home."""
    home = tmp_path_factory.mktemp("reference") / "home"
    shutil.copytree(pristine, home)
    run = Night(home, prefect_api)
    while not run.poll():
        time.sleep(0.005)
    code, summary = run.finish()
    assert code == 0 and summary and summary[0]["complete"], run.stderr()[-3000:]
    times = {m: t - run.seen["start"] for m, t in run.seen.items()}
    missing = [m for m, _ in MARKERS if m not in times]
    assert not missing, f"markers never seen: {missing}\n{run.stderr()[-3000:]}"
    return content(home), times, home


def kill_points(times, rng, trials=TRIALS):
    """(target phase, marker, delay [s]) per trial: phases in turn, then a marker of
    the phase drawn by the time the reference spent after it, and a delay uniform
    over that time."""
    spans = collections.defaultdict(list)
    for (marker, phase), (following, _) in zip(MARKERS, MARKERS[1:]):
        if phase in PHASES:
            spans[phase].append((marker, max(times[following] - times[marker], 0.001)))
    phases = [PHASES[i % len(PHASES)] for i in range(trials)]
    rng.shuffle(phases)
    points = []
    for phase in phases:
        markers, weights = zip(*spans[phase])
        marker = rng.choices(markers, weights)[0]
        points.append((phase, marker, rng.uniform(0, dict(spans[phase])[marker])))
    return points


@dataclasses.dataclass
class Kill:
    """One kill and what it left."""

    trial: int
    target: str                 # the phase aimed at
    marker: str                 # the marker the delay counts from
    delay_s: float
    rerun: bool                 # whether the killed run was itself a rerun
    phase: str = None           # the phase the kill landed in (None: it had exited)
    after: str = None           # the last marker the killed run showed
    leftovers: int = 0          # processes of the killed run still alive after it
    rows: dict = None           # integrity_check's counts (None: no database yet)
    lock_free: bool = None
    log: dict = None            # the run log's row after the kill
    wal: bool = False           # whether it left a write-ahead log to replay
    torn: list = None           # outputs it left cut short (the rerun rewrites them)


def torn_outputs(home):
    """Report pages without their end tag and evidence JPEGs without their end
    marker: files a kill cut while they were written."""
    home = pathlib.Path(home)
    pages = [p for p in (home / "reports").rglob("*.html")
             if not p.read_bytes().rstrip().endswith(b"</html>")]
    frames = [p for p in (home / "evidence").rglob("*.jpg")
              if not p.read_bytes().endswith(b"\xff\xd9")]
    return sorted(str(p.relative_to(home)) for p in pages + frames)


def kill_at(run, kill):
    """Watch ``run`` and SIGKILL it ``kill.delay_s`` after ``kill.marker`` (or a later
    marker) shows; note where it was."""
    while not run.poll():
        reached = [run.seen[m] for m in run.seen
                   if MARKER_INDEX[m] >= MARKER_INDEX[kill.marker]]
        if reached and time.monotonic() >= min(reached) + kill.delay_s:
            kill.after = run.last_marker()
            run.kill()
            kill.phase = dict(MARKERS)[kill.after]
            return
        time.sleep(0.005)
    kill.after = "exit"
    run.finish()


def one_trial(index, points, pristine, api_url, workdir, attempts=3):
    """Copy the night; run it and kill it at each point in turn (the second kill hits
    the rerun), checking after each; then a last rerun.

    A first run that ends before its kill (this machine ran faster than during the
    reference) is run again from a fresh copy with half the delay. Returns (kills,
    runs that ended before their kill, the last rerun's (code, summary), content).
    """
    home = workdir / f"trial-{index:02d}" / "home"
    kills, early = [], 0
    for number, (target, marker, delay) in enumerate(points):
        for _ in range(attempts):
            if number == 0:
                shutil.rmtree(home, ignore_errors=True)
                shutil.copytree(pristine, home)
            kill = Kill(index, target, marker, delay, rerun=number > 0)
            run = Night(home, api_url)
            kill_at(run, kill)
            if kill.phase is not None or number > 0:
                break
            early += 1
            delay /= 2
        if kill.phase is None and number > 0:
            early += 1
            break  # the rerun completed the night: nothing left to kill
        left = leftover_processes(run.proc.pid)
        kill.leftovers = len(left)
        end_processes(left)
        kill.wal = (home / "history.duckdb.wal").exists()
        kill.torn = torn_outputs(home)
        kill.rows = integrity_check(home / "history.duckdb", home.parent / f"check-{number}")
        kill.lock_free = lock_is_free(home)
        if kill.rows and "nightly_run_results" in kill.rows:
            kill.log = night.logged_night(home / "history.duckdb", SITE, DAY)
        kills.append(kill)
        if kill.log and kill.log["complete"]:
            break  # killed after its last step: a rerun would only skip the night
    final = Night(home, api_url)
    code, summary = final.finish()
    if code != 0:
        summary = final.stderr()[-3000:]  # for the failure's message
    return kills, early, (code, summary), content(home)


def trial_plan(points, double=DOUBLE_KILLS):
    """The kill points grouped into trials: the first ``double`` trials get two (the
    second kills the rerun of the first), the rest one."""
    plan, rest = [], list(points)
    for _ in range(double):
        plan.append([rest.pop(0), rest.pop(0)])
    return plan + [[point] for point in rest]


@pytest.mark.slow
@pytest.mark.long
def test_kill_9_at_random_points_then_a_rerun_gives_the_uninterrupted_night(
        reference, pristine, prefect_api, tmp_path):
    """21 SIGKILL points over ingest, detection and writes (7 of them in a rerun):
    each leaves a database that passes the integrity check, a free lock and no false
    "complete" in the run log; a plain rerun reaches the reference content, reports
    and evidence frames byte for byte."""
    expected, times, _ = reference
    plan = trial_plan(kill_points(times, random.Random(SEED)))
    with concurrent.futures.ThreadPoolExecutor(PARALLEL) as pool:
        trials = list(pool.map(lambda ip: one_trial(*ip, pristine, prefect_api, tmp_path),
                               enumerate(plan)))
    kills = [kill for trial_kills, _, _, _ in trials for kill in trial_kills]
    for kill in kills:
        label = f"trial {kill.trial} kill ({kill.phase}, after {kill.after})"
        assert kill.phase is not None, f"{label}: the run ended before its kill"
        assert kill.lock_free, f"{label}: the killed run's lock refuses the next run"
        assert kill.leftovers == 0, f"{label}: {kill.leftovers} processes outlived it"
        if kill.log is not None and kill.log["complete"]:
            assert MARKER_INDEX[kill.after] >= MARKER_INDEX["file:report summary"], (
                f"{label}: logged complete before the report was written")
    for index, (trial_kills, _, (code, summary), (tables, files)) in enumerate(trials):
        last = trial_kills[-1]
        finished = (len(trial_kills) < len(plan[index])
                    or bool(last.log and last.log["complete"]))
        assert code == 0 and summary[0]["complete"], f"trial {index}: rerun {code} {summary}"
        assert summary[0]["skipped"] == bool(finished), f"trial {index}: {summary}"
        assert tables == expected[0], f"trial {index}: tables differ from the reference"
        assert files == expected[1], f"trial {index}: reports or evidence differ"
    landed = collections.Counter(kill.phase for kill in kills)
    assert len(kills) >= TRIALS - 2 and all(landed[phase] for phase in PHASES), landed
    print(f"\ncrash trials: {len(kills)} kills in {len(trials)} trials "
          f"({sum(early for _, early, _, _ in trials)} runs ended before their kill) "
          f"({sum(k.rerun for k in kills)} of a rerun); by phase {dict(landed)}; by last "
          f"marker {dict(collections.Counter(k.after for k in kills))}; "
          f"{sum(k.rows is not None for k in kills)} left a database, "
          f"{sum(bool(k.log) for k in kills)} a run-log row "
          f"({sum(bool(k.log and k.log['complete']) for k in kills)} complete); "
          f"{sum(k.lock_free for k in kills)} free locks; {sum(k.wal for k in kills)} "
          f"left a WAL; torn outputs {[k.torn for k in kills if k.torn]}")


@pytest.mark.slow
@pytest.mark.long  # with the trials: it needs their reference night (about 50 s to build)
def test_a_forced_rerun_killed_in_its_report_leaves_the_night_to_finish(reference,
                                                                         prefect_api):
    """A --force rerun (for a late frame) killed while it writes the report leaves
    the night logged as not complete, so a plain run recomputes it: 5 frames, and
    whole report pages."""
    _, _, home = reference
    late_frame(home)
    report = home / "reports" / SITE / f"{NIGHT}.html"
    report.unlink()  # the forced run's own write marks the kill point
    run = Night(home, prefect_api, force=True)
    while not run.poll() and "file:report day" not in run.seen:
        time.sleep(0.002)
    assert "exit" not in run.seen, run.stderr()[-3000:]
    run.kill()
    end_processes(leftover_processes(run.proc.pid))
    logged = night.logged_night(home / "history.duckdb", SITE, DAY)
    assert not logged["complete"] and logged["missing"] == [night.UNFINISHED]
    code, summary = Night(home, prefect_api).finish()
    assert code == 0 and not summary[0]["skipped"] and summary[0]["complete"]
    assert summary[0]["frames"]["gate-north"] == {"frames": 5, "unusable": 0}
    assert report.read_text().rstrip().endswith("</html>")
    assert night.logged_night(home / "history.duckdb", SITE, DAY)["complete"]


def test_a_killed_holder_of_the_night_lock_does_not_refuse_the_next_run(tmp_path):
    """A process SIGKILLed while it holds the night lock leaves the lock file (with
    its pid) but not the lock: the next night_lock is granted at once."""
    holder = subprocess.Popen(
        [sys.executable, "-c", "import datetime, sys, time\n"
         "from corrugation.pipeline import night\n"
         f"with night.night_lock(sys.argv[1], {SITE!r}, datetime.date(2026, 1, 15)):\n"
         "    print('held', flush=True); time.sleep(60)\n", str(tmp_path)],
        stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    assert not lock_is_free(tmp_path)
    holder.kill()
    holder.wait()
    lock = tmp_path / "locks" / f"nightly-{SITE}-{NIGHT}.lock"
    assert lock.read_text().strip() == str(holder.pid)
    assert lock_is_free(tmp_path)


def test_begin_night_logs_the_night_as_not_complete(tmp_path):
    """begin_night replaces a complete row with an unfinished one; record_night
    replaces that at the run's end."""
    db = tmp_path / "history.duckdb"
    night.record_night(db, SITE, DAY, complete=True, missing=[], triggered=True,
                       risk_level="low", report_path="r.html")
    night.begin_night(db, SITE, DAY)
    assert night.logged_night(db, SITE, DAY) == {
        "complete": False, "missing": [night.UNFINISHED], "triggered": None,
        "risk_level": None, "report_path": None}
    night.record_night(db, SITE, DAY, complete=True, missing=[], triggered=True,
                       risk_level="low", report_path="r.html")
    assert night.logged_night(db, SITE, DAY)["complete"]


def test_an_empty_database_file_left_by_a_kill_does_not_stop_the_nights(tmp_path):
    """A kill while DuckDB creates the file can leave it empty (3 of 71 such kills in
    a loop), which DuckDB refuses for good; the next writer (here begin_night's)
    clears it and logs the night. A non-empty file is kept."""
    db = tmp_path / "history.duckdb"
    db.touch()
    with pytest.raises(duckdb.IOException, match="not a valid DuckDB database"):
        duckdb.connect(str(db))
    night.begin_night(db, SITE, DAY)
    assert night.logged_night(db, SITE, DAY)["missing"] == [night.UNFINISHED]
    size = db.stat().st_size
    store.clear_empty_database(db)
    assert db.stat().st_size == size > 0


def test_drop_folders_of_a_relative_home_lie_under_it(tmp_path, monkeypatch):
    """With a relative --home the default drop folders are HOME/drop/<site>/...,
    not HOME/HOME/drop/... (the night found no files); a relative [drop] path is
    still relative to the home."""
    monkeypatch.chdir(tmp_path)
    home = pathlib.Path("data")
    site = sites.get_site(home, SITE)
    site = dataclasses.replace(site, drop={"traffic": "elsewhere/traffic"})
    folders = night.drop_folders(home, site)
    assert folders.weather == home / "drop" / SITE / "weather"
    assert folders.traffic == home / "elsewhere" / "traffic"
    assert folders.cameras["gate-north"] == home / "drop" / SITE / "cameras" / "gate-north"
