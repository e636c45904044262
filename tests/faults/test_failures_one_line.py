"""One line for every failure, with its cause, and an exit code from the one table.

The table is ``corrugation.errors`` (docs/RELIABILITY.md, "Exit codes"). Cases: a
``--db`` that is not a DuckDB database (it reported a successful ingest of a CSV
and stored nothing), a full disk at commit (a traceback), a worker's exception in
the pool helper (replaced by an AttributeError), flow commands on a home that does
not exist yet (Prefect warned it could not create its home), a bug (a traceback),
Ctrl-C in a command without a safe point.
"""

import json
import os
import pathlib
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap

import pytest

from corrugation import errors
from corrugation.cli import main

CORRUGATION = str(pathlib.Path(sys.executable).with_name("corrugation"))
DOCS = pathlib.Path(__file__).resolve().parents[2] / "docs" / "RELIABILITY.md"
WEATHER = "observed_at,air_temp_c\n2016-01-19T01:00:00+09:00,-1\n"


def weather_hours(path, hours, start_hour=0):
    """A canonical weather CSV of ``hours`` consecutive hours from 2016-01-01."""
    import datetime
    first = datetime.datetime(2016, 1, 1, 1) + datetime.timedelta(hours=start_hour)
    lines = ["observed_at,air_temp_c,snow_depth_cm,snowfall_cm"]
    lines += [f"{(first + datetime.timedelta(hours=i)):%Y-%m-%dT%H:00:00}+09:00,-1.5,60,0.5"
              for i in range(hours)]
    path.write_text("\n".join(lines) + "\n")
    return path


def run(capfd, *argv):
    """The CLI in-process: (exit code, stdout, stderr)."""
    code = main(list(argv))
    out, err = capfd.readouterr()
    return code, out, err


def child(*argv, env=None, timeout=180, **kwargs):
    """The installed command in a child process: CompletedProcess (text)."""
    return subprocess.run([CORRUGATION, *argv], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})}, **kwargs)


def test_the_exit_code_table_in_the_docs_is_the_codes_table():
    """docs/RELIABILITY.md's table lists exactly the codes of corrugation.errors."""
    text = DOCS.read_text(encoding="utf-8")
    section = text[text.index("## Exit codes"):]
    section = section[:section.index("\n## ", 4)]
    documented = {int(code) for code in re.findall(r"^\| (\d+) \|", section, re.M)}
    codes = {value for name, value in vars(errors).items()
             if name.isupper() and isinstance(value, int) and not name.startswith("_")}
    assert documented == codes


def non_duckdb_files(tmp_path):
    """(label, path) of files that are not DuckDB databases."""
    csv = tmp_path / "history.csv"
    csv.write_text(WEATHER)
    junk = tmp_path / "junk.duckdb"
    junk.write_bytes(os.urandom(4096))
    lite = tmp_path / "lite.db"
    with sqlite3.connect(lite) as con:
        con.execute("CREATE TABLE x (a)")
    tiny = tmp_path / "tiny.duckdb"
    tiny.write_bytes(b"DU")
    return [("csv", csv), ("random", junk), ("sqlite", lite), ("short", tiny)]


def test_a_db_that_is_not_duckdb_is_refused_in_one_line(tmp_path, capfd):
    """``--db`` naming a CSV (DuckDB opened it as an empty in-memory database, so
    ingest said "1 accepted" and stored nothing), random bytes, a SQLite file or a
    short file: ingest, query and conditions exit 65 with one line, print nothing
    successful, and leave the file as it was. A folder is a usage error (2)."""
    data = tmp_path / "w.csv"
    data.write_text(WEATHER)
    for label, db in non_duckdb_files(tmp_path):
        before = db.read_bytes()
        for argv in (["ingest", "weather", str(data), "--site", "sapporo-tollgate",
                      "--json"], ["query", "SELECT 1"],
                     ["conditions", "--site", "sapporo-tollgate", "--start",
                      "2016-01-19", "--end", "2016-01-19"]):
            code, out, err = run(capfd, *argv, "--home", str(tmp_path / "home"),
                                 "--db", str(db))
            assert code == errors.DATA_ERROR, (label, argv, err)
            assert out == "" and err.count("\n") == 1 and "not a valid DuckDB" in err
        assert db.read_bytes() == before, label
        assert not db.with_name(db.name + ".wal").exists()
    folder = tmp_path / "a-folder"
    folder.mkdir()
    code, out, err = run(capfd, "ingest", "weather", str(data), "--site",
                         "sapporo-tollgate", "--db", str(folder))
    assert code == errors.USAGE and out == "" and "is a folder" in err
    assert err.count("\n") == 1


#: The full-disk scenario, run inside a private mount namespace on a small tmpfs.
DISK_FULL = textwrap.dedent("""
    import json, os, subprocess, sys
    mount, results, small, big = sys.argv[1:5]
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", mount], check=True)
    home = os.path.join(mount, "home")
    def cli(*argv):
        done = subprocess.run([sys.argv[5], *argv, "--home", home], capture_output=True,
                              text=True)
        return [done.returncode, done.stdout, done.stderr]
    steps = {"first": cli("ingest", "weather", small, "--site", "sapporo-tollgate")}
    filler = os.path.join(mount, "filler")
    with open(filler, "wb") as handle:
        try:
            while True:
                handle.write(b"\\0" * 65536)
                handle.flush()
        except OSError:
            pass
    steps["full"] = cli("ingest", "weather", big, "--site", "sapporo-tollgate")
    steps["read"] = cli("query", "SELECT count(*) AS n FROM weather_hourly",
                        "--format", "json")
    os.remove(filler)
    steps["again"] = cli("ingest", "weather", big, "--site", "sapporo-tollgate")
    steps["after"] = cli("query", "SELECT count(*) AS n FROM weather_hourly",
                         "--format", "json")
    with open(results, "w") as out:
        json.dump(steps, out)
""")


def private_mount_namespace():
    """The ``unshare`` command line of a private mount namespace, or None."""
    if not shutil.which("unshare"):
        return None
    for command in (["unshare", "--mount"],
                    ["unshare", "--user", "--map-root-user", "--mount"]):
        probe = subprocess.run(command + ["true"], capture_output=True)
        if probe.returncode == 0:
            return command
    return None


def assert_write_failure_then_recovery(steps, big_hours):
    """The write failed with one line and exit 74; the history kept its one hour and
    opened; once there was room, the same ingest loaded every hour."""
    assert steps["first"][0] == 0, steps["first"]
    code, out, err = steps["full"]
    assert code == errors.IO_ERROR, (code, err)
    assert out == "" and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("corrugation: error: ") and "stored nothing" in err
    assert json.loads(steps["read"][1]) == [{"n": 1}], steps["read"]
    assert steps["again"][0] == 0, steps["again"]
    assert json.loads(steps["after"][1]) == [{"n": 1 + big_hours}]


@pytest.mark.slow
def test_a_full_disk_at_commit_is_one_line_and_the_history_survives(tmp_path):
    """ENOSPC at the commit of an ingest (a real 8 MB tmpfs filled up, in a private
    mount namespace): exit 74, one line; the earlier content is intact; after
    space is freed the same ingest loads."""
    namespace = private_mount_namespace()
    if namespace is None:
        pytest.skip("no private mount namespace here (unshare); the EFBIG case below "
                    "covers the failed write")
    mount = tmp_path / "mnt"
    mount.mkdir()
    small = tmp_path / "small.csv"
    small.write_text(WEATHER)
    big = weather_hours(tmp_path / "big.csv", 20_000, start_hour=24 * 400)
    script = tmp_path / "disk_full.py"
    script.write_text(DISK_FULL)
    done = subprocess.run(namespace + [sys.executable, str(script), str(mount),
                                       str(tmp_path / "steps.json"), str(small), str(big),
                                       CORRUGATION], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    steps = json.loads((tmp_path / "steps.json").read_text())
    assert "No space left on device" in steps["full"][2]
    assert_write_failure_then_recovery(steps, 20_000)


@pytest.mark.slow
def test_a_write_over_the_file_size_limit_is_one_line_and_the_history_survives(tmp_path):
    """EFBIG at commit (RLIMIT_FSIZE of 256 KiB on the child, SIGXFSZ ignored, so
    the WAL cannot grow): exit 74, one line; the history keeps its content, and
    without the limit the same ingest loads. Needs no privileges."""
    home = tmp_path / "home"
    small = tmp_path / "small.csv"
    small.write_text(WEATHER)
    big = weather_hours(tmp_path / "big.csv", 20_000, start_hour=24 * 400)
    first = child("ingest", "weather", str(small), "--site", "sapporo-tollgate",
                  "--home", str(home))
    steps = {"first": [first.returncode, first.stdout, first.stderr]}

    def limited():
        import resource
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (256 * 1024, 256 * 1024))
    for name, argv, limit in (
            ("full", ["ingest", "weather", str(big)], limited),
            ("read", ["query", "SELECT count(*) AS n FROM weather_hourly", "--format",
                      "json"], None),
            ("again", ["ingest", "weather", str(big)], None),
            ("after", ["query", "SELECT count(*) AS n FROM weather_hourly", "--format",
                       "json"], None)):
        site = ["--site", "sapporo-tollgate"] if argv[0] == "ingest" else []
        done = child(*argv, *site, "--home", str(home), preexec_fn=limit)
        steps[name] = [done.returncode, done.stdout, done.stderr]
    assert "File too large" in steps["full"][2]
    assert_write_failure_then_recovery(steps, 20_000)


WORKER_FAILS = textwrap.dedent("""
    import sys
    from corrugation.parallel import ordered_map

    def fail(x):
        if x == 3:
            raise LookupError(f"item {x} is bad")
        return x

    if __name__ == "__main__":
        try:
            ordered_map(fail, range(8), workers=2, processes=sys.argv[1] == "processes")
        except Exception as exc:
            print(type(exc).__name__, exc)
""")


@pytest.mark.parametrize("pool", ["threads", "processes"])
def test_a_workers_exception_reaches_the_caller_as_itself(tmp_path, pool):
    """In a fresh process (where ``concurrent.futures.process`` is not imported yet,
    so the old ``except`` clause itself raised AttributeError), the caller gets the
    worker's LookupError with its message."""
    script = tmp_path / "worker_fails.py"
    script.write_text(WORKER_FAILS)
    done = subprocess.run([sys.executable, str(script), pool], capture_output=True,
                          text=True, timeout=120)
    assert done.stdout.strip() == "LookupError item 3 is bad", done.stderr


def test_a_flow_command_on_a_new_home_creates_it_without_prefect_warnings(tmp_path):
    """``nightly --home NEW/a/b`` (no --site, no drop folder yet): the home and
    Prefect's home are created; the one stderr line says what to give; Prefect
    no longer warns that it could not create its home."""
    home = tmp_path / "new" / "a" / "b"
    env = {name: value for name, value in os.environ.items()
           if not name.startswith(("PREFECT_", "CORRUGATION_"))}
    done = subprocess.run([CORRUGATION, "nightly", "--home", str(home)],
                          capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == errors.USAGE, done.stderr
    assert done.stderr.count("\n") == 1 and "no site has a drop folder" in done.stderr
    assert (home / "prefect").is_dir()


def test_a_home_that_cannot_be_created_is_one_line_exit_73(tmp_path):
    """A data home under a regular file: one line naming it, exit 73."""
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    env = {name: value for name, value in os.environ.items()
           if not name.startswith(("PREFECT_", "CORRUGATION_"))}
    for argv in (["nightly"], ["backfill", "--site", "sapporo-tollgate", "--start",
                               "2026-01-01", "--end", "2026-01-02"], ["demo"]):
        done = subprocess.run([CORRUGATION, *argv, "--home", str(blocker / "home")],
                              capture_output=True, text=True, timeout=120, env=env)
        assert done.returncode == errors.CANNOT_CREATE, (argv, done.stderr)
        assert done.stderr.count("\n") == 1
        assert "cannot create the data home" in done.stderr and str(blocker) in done.stderr


def test_a_bug_is_one_line_with_exit_70(capfd, monkeypatch):
    """An unexpected exception (a bug) is one line naming it, exit 70, and the
    traceback only with CORRUGATION_DEBUG=1."""
    from corrugation.cli import history

    def broken(args):
        raise TypeError("unsupported operand\nsecond line")
    monkeypatch.setattr(history, "cmd_sites", broken)
    monkeypatch.delenv("CORRUGATION_DEBUG", raising=False)
    code, out, err = run(capfd, "sites")
    assert code == errors.SOFTWARE and out == "" and err.count("\n") == 1
    assert "internal error" in err and "TypeError: unsupported operand second line" in err
    monkeypatch.setenv("CORRUGATION_DEBUG", "1")
    with pytest.raises(TypeError):
        main(["sites"])


#: ``corrugation sites`` whose handler is interrupted by Ctrl-C (a child process, so
#: that a KeyboardInterrupt the CLI lets through cannot end the test session).
CTRL_C = textwrap.dedent("""
    import sys
    from corrugation import cli
    from corrugation.cli import history

    def interrupted(args):
        raise KeyboardInterrupt
    history.cmd_sites = interrupted
    sys.exit(cli.main(["sites"]))
""")


def test_ctrl_c_in_a_command_without_a_safe_point_is_one_line_exit_130():
    """KeyboardInterrupt (SIGINT) in ``sites``, as in any command without a safe
    point: one line, exit 130, no traceback."""
    done = subprocess.run([sys.executable, "-c", CTRL_C], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == errors.INTERRUPTED and done.stdout == ""
    assert done.stderr == "corrugation: error: interrupted (SIGINT)\n"


@pytest.mark.slow
def test_a_second_run_of_a_night_is_one_line_exit_2(tmp_path, prefect_api):
    """While this process holds the night's lock, ``corrugation nightly`` of that
    night exits 2 with one stderr line; Prefect's log of the failed flow run, with
    its traceback (24 lines before), is not printed as well. (The child uses the
    session's Prefect server: the flow run is logged the same way.)"""
    import datetime

    from corrugation.pipeline import night
    home = tmp_path / "home"
    env = {name: value for name, value in os.environ.items()
           if not name.startswith(("PREFECT_", "CORRUGATION_"))}
    env.update(PREFECT_API_URL=prefect_api, PREFECT_SERVER_ANALYTICS_ENABLED="false")
    with night.night_lock(home, "sapporo-tollgate", datetime.date(2016, 1, 19)):
        done = subprocess.run([CORRUGATION, "nightly", "--home", str(home), "--site",
                               "sapporo-tollgate", "--date", "2016-01-19"],
                              capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == errors.USAGE, done.stderr
    # Prefect itself may still say at exit that its event worker is flushing.
    ours = [line for line in done.stderr.splitlines() if "EventsWorker" not in line]
    assert len(ours) == 1 and "is already running" in ours[0], done.stderr
    assert "Traceback" not in done.stderr
