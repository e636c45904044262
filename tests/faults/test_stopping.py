"""SIGTERM and SIGINT stop the flow commands cleanly: at the next safe point, with
the night logged as not complete, Prefect's temporary server stopped (no process
left in the command's session) and exit 143 or 130; a rerun completes the night.

Before, ``nightly`` died on SIGTERM at once and left its temporary Prefect server
running (a child of init), and ``backfill`` went on to the next night.

Every stopped child runs the installed command in a session of its own, with its
own temporary Prefect server (the thing that must not be orphaned), and its output in
files (an orphan holding a pipe would hang the test). The signal goes to the
command's process only, as ``kill PID`` or systemd's main-process stop sends it,
once the child has logged that a night started (Prefect's task line
``log night started``) or, for ``serve``, that its server is starting: the test
watches the output and never sleeps a fixed time.
"""

import datetime
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import nightkit
import pytest
from nightkit import NIGHT, SITE

from corrugation.pipeline import night
from corrugation.pipeline import sites

from test_crash_safety import leftover_processes

pytestmark = pytest.mark.slow

CORRUGATION = str(pathlib.Path(sys.executable).with_name("corrugation"))
#: Longest wait for one child to reach a marker or to exit [s] (a night takes about
#: 10 s, Prefect's server 6-30 s to start on a busy 2-core machine).
WAIT_S = 300.0
#: Longest wait for the processes of an exited command to be gone [s]: the
#: detector's pool workers check for their owner every second.
LEFTOVER_WAIT_S = 15.0
#: Prefect's line at the end of a night's first task (INFO logging).
NIGHT_STARTED = "Task run 'log night started' - Finished"


def build_home(home):
    """A data home with the test night's drop folders and calibrated cameras."""
    for camera, calibration in nightkit.write_night_drop(home / "drop" / SITE).items():
        sites.write_calibration(home, SITE, camera, calibration)
    return home


class Command:
    """A ``corrugation`` command (or ``python -c``) in a session of its own, with its
    temporary Prefect server (or the server at ``prefect_api``), output to files."""

    def __init__(self, folder, argv, python=None, prefect_api=None):
        folder.mkdir(parents=True, exist_ok=True)
        runs = len(list(folder.glob("stdout-*.txt")))
        self.stdout_path = folder / f"stdout-{runs}.txt"
        self.stderr_path = folder / f"stderr-{runs}.txt"
        env = {name: value for name, value in os.environ.items()
               if not name.startswith(("PREFECT_", "CORRUGATION_"))}
        env.update(PREFECT_LOGGING_LEVEL="INFO", PREFECT_SERVER_ANALYTICS_ENABLED="false")
        if prefect_api:
            env["PREFECT_API_URL"] = prefect_api
        command = [sys.executable, "-c", python] if python else [CORRUGATION, *argv]
        with open(self.stdout_path, "wb") as out, open(self.stderr_path, "wb") as err:
            self.proc = subprocess.Popen(command, stdout=out, stderr=err, env=env,
                                         start_new_session=True)

    def text(self, which="stderr"):
        path = self.stderr_path if which == "stderr" else self.stdout_path
        return path.read_text(errors="replace")

    def wait_for(self, marker, count=1, which="stderr"):
        """Wait until ``marker`` has appeared ``count`` times in the output."""
        deadline = time.monotonic() + WAIT_S
        while self.text(which).count(marker) < count:
            if self.proc.poll() is not None:
                pytest.fail(f"exited {self.proc.returncode} before {marker!r}:\n"
                            + self.text()[-3000:])
            if time.monotonic() > deadline:
                pytest.fail(f"no {marker!r} after {WAIT_S:g} s:\n" + self.text()[-3000:])
            time.sleep(0.05)

    def stop(self, signum):
        os.kill(self.proc.pid, signum)

    def wait(self):
        """The exit code; then every process of the session must be gone (waiting
        at most LEFTOVER_WAIT_S), else they are killed and the test fails."""
        try:
            code = self.proc.wait(timeout=WAIT_S)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            pytest.fail("the command did not exit:\n" + self.text()[-3000:])
        deadline = time.monotonic() + LEFTOVER_WAIT_S
        while leftover_processes(self.proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = leftover_processes(self.proc.pid)
        if left:
            described = [_command_line(pid) for pid in left]
            for pid in left:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            pytest.fail(f"processes left after exit {code}: {described}")
        return code


def _command_line(pid):
    try:
        return pathlib.Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")[:120]
    except OSError:
        return b"?"


def last_error(command):
    """The command's one ``corrugation: error:`` line (there must be exactly one)."""
    lines = [line for line in command.text().splitlines()
             if line.startswith("corrugation: error:")]
    assert len(lines) == 1, command.text()[-3000:]
    assert "Traceback" not in command.text()
    return lines[0]


def stopped(folder, argv, signum, marker=NIGHT_STARTED, python=None, which="stderr"):
    """Run a command, send ``signum`` once ``marker`` shows, and check that it exits
    128 + signum with every process gone; the command."""
    run = Command(folder, argv, python=python)
    run.wait_for(marker, which=which)
    run.stop(signum)
    code = run.wait()
    assert code == 128 + signum, f"exit {code}:\n" + run.text()[-3000:]
    return run


def stop_line(name, day):
    """The one stderr line of a night stopped by the signal ``name``."""
    return (f"corrugation: error: stopped by {name}: {SITE} {day} is logged as not "
            "complete; run it again")


def test_sigterm_stops_nightly_logs_the_night_and_a_rerun_completes_it(tmp_path,
                                                                       prefect_api):
    """SIGTERM after the night began: exit 143, one line, the run log says not
    complete (stopped by SIGTERM), no process left (the server was orphaned
    before); the plain rerun completes the night (on the session's Prefect server:
    the stopped run's own server is what is tested)."""
    home = build_home(tmp_path / "home")
    argv = ["nightly", "--home", str(home), "--site", SITE, "--date", NIGHT, "--json"]
    run = stopped(tmp_path / "run", argv, signal.SIGTERM)
    assert last_error(run) == stop_line("SIGTERM", NIGHT)
    [summary] = json.loads(run.text("stdout"))
    assert summary["stopped"] == "SIGTERM" and not summary["complete"]
    logged = night.logged_night(home / "history.duckdb", SITE,
                                datetime.date.fromisoformat(NIGHT))
    assert logged["complete"] is False
    assert logged["missing"] == [night.stopped_reason("SIGTERM")]
    rerun = Command(tmp_path / "run", argv, prefect_api=prefect_api)
    assert rerun.wait() == 0, rerun.text()[-3000:]
    [summary] = json.loads(rerun.text("stdout"))
    assert summary["complete"] and not summary["skipped"] and summary["stopped"] is None
    logged = night.logged_night(home / "history.duckdb", SITE,
                                datetime.date.fromisoformat(NIGHT))
    assert logged["complete"] is True and logged["missing"] == []


def test_sigterm_stops_a_backfill_before_its_next_night(tmp_path):
    """SIGTERM during the first of two nights: exit 143, one line; the first night
    is logged as stopped by SIGTERM and the second is not run (the rerun of a
    stopped night is the nightly case's: a backfill runs the same flow)."""
    home = build_home(tmp_path / "home")
    first = "2026-01-14"  # weather and traffic, no frames: a quick night
    argv = ["backfill", "--home", str(home), "--site", SITE, "--start", first,
            "--end", NIGHT, "--json"]
    run = stopped(tmp_path / "run", argv, signal.SIGTERM)
    assert last_error(run) == stop_line("SIGTERM", first)
    summaries = json.loads(run.text("stdout"))
    assert [(s["date"], s["stopped"]) for s in summaries] == [(first, "SIGTERM")]
    db = home / "history.duckdb"
    day = datetime.date.fromisoformat
    assert night.logged_night(db, SITE, day(first))["missing"] == [
        night.stopped_reason("SIGTERM")]
    assert night.logged_night(db, SITE, day(NIGHT)) is None


def test_sigterm_stops_serve_and_its_temporary_server(tmp_path):
    """``serve`` stopped by SIGTERM once its temporary server is starting: exit 143,
    one line naming what was served, no process left."""
    home = build_home(tmp_path / "home")
    run = stopped(tmp_path / "run", ["serve", "--home", str(home), "--site", SITE],
                  signal.SIGTERM, marker="Starting temporary server")
    assert f"serving nightly-{SITE}" in run.text("stdout")
    assert last_error(run) == (f"corrugation: error: stopped by SIGTERM: served "
                               f"nightly-{SITE} (the schedules stay active)")


#: ``corrugation demo`` on a two-day season at one frame an hour (the full
#: fortnight takes minutes): the CLI's own path, only the season shortened.
SHORT_DEMO = """
import functools, sys
from corrugation import demo
demo.run_demo = functools.partial(demo.run_demo, days=2, frame_interval_min=60)
from corrugation.cli import main
sys.exit(main(["demo", "--home", {home!r}]))
"""


def test_sigint_stops_the_demo_on_a_new_home(tmp_path):
    """The demo on a home that does not exist yet (no warning that Prefect's home
    could not be created), stopped by SIGINT in its first night: exit 130, one line,
    the night logged as not complete, no process left."""
    home = tmp_path / "new" / "demo-home"
    run = stopped(tmp_path / "run", [], signal.SIGINT,
                  python=SHORT_DEMO.format(home=str(home)))
    assert "Failed to create the Prefect home" not in run.text()
    assert last_error(run) == stop_line("SIGINT", "2026-01-12")
    logged = night.logged_night(home / "history.duckdb", SITE, datetime.date(2026, 1, 12))
    assert logged["complete"] is False
    assert logged["missing"] == [night.stopped_reason("SIGINT")]
