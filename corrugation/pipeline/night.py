"""The night's bookkeeping: drop folders, the run lock, the run log.

The nightly flow (``corrugation.flows.nightly``) only orchestrates; what it needs
besides the pipeline's steps lives here, as plain functions:

* **Drop folders.** Where the field's files arrive, per site under the data home:
  ``HOME/drop/<site>/weather/`` and ``HOME/drop/<site>/traffic/`` (any files,
  ingested by format detection) and ``HOME/drop/<site>/cameras/<camera>/`` (the
  camera's frames, in a ``YYYY-MM-DD`` folder per local day or flat). A site
  config may name other folders in ``[drop]`` (``weather``, ``traffic`` and a
  ``[drop.cameras]`` table; relative paths are relative to the data home).
  Files are taken only from inside their folder: a symbolic link that leads out
  of it is skipped with a note, so a drop folder cannot make the night read
  files elsewhere.
* **The run lock.** One nightly run per site and date at a time: a second is
  refused at once with a clear message (:class:`NightBusy`) instead of racing the
  first for the database.
* **The run log** (table ``nightly_runs``, view ``nightly_runs``): per site and
  date, whether the night completed and what was missing. Its content depends only
  on the inputs, so a rerun leaves it unchanged. A run logs its night as not
  complete (:data:`UNFINISHED`) before it changes anything, so a run killed half
  way (``kill -9``, a power cut) never leaves a "complete" row over a half-rewritten
  night: the next run, without ``--force``, computes the night again.
"""

import contextlib
import dataclasses
import datetime
import fcntl
import os
import pathlib

from corrugation import errors
from corrugation.pipeline import inputs, store

#: Local time of the nightly run [h]: 02:00, after the day's last frames and the
#: weather service's hourly file for midnight.
NIGHTLY_HOUR = 2


#: The run log's ``missing`` entry of a night whose run started and has not
#: finished (killed, or still running); the run's end replaces it.
UNFINISHED = ("the nightly run did not finish (killed or still running): run the night"
              " again")


#: The run log's ``missing`` entry of a night a stop signal ended at a safe point.
STOPPED = ("the nightly run was stopped by {signal} before it finished: run the night"
           " again")


def stopped_reason(signal_name):
    """:data:`STOPPED` for the signal of that name (``SIGTERM``)."""
    return STOPPED.format(signal=signal_name)


class NightBusy(errors.CorrugationError, RuntimeError):
    """Another nightly run of the same site and date holds the lock.

    Exit 2, not 75 (busy, retry): the run that holds it is computing the same
    night, so a retry has nothing left to do.
    """


@dataclasses.dataclass(frozen=True)
class DropFolders:
    """A site's drop folders (see the module docstring)."""

    weather: pathlib.Path
    traffic: pathlib.Path
    cameras: dict


def drop_folders(home, site):
    """The site's drop folders.

    Parameters
    ----------
    home : pathlib.Path
        The data home.
    site : sites.Site
        The site (its cameras, and its file's ``[drop]`` table, ``Site.drop``).

    Returns
    -------
    DropFolders
    """
    home = pathlib.Path(home)
    config = site.drop
    base = home / "drop" / site.id

    def folder(value, default):
        # The defaults already lie under the home: joining them again doubled a
        # relative --home (h/h/drop/...), and the night found no files.
        if not value:
            return default
        path = pathlib.Path(value).expanduser()
        return path if path.is_absolute() else home / path

    cameras = config.get("cameras", {})
    return DropFolders(
        weather=folder(config.get("weather"), base / "weather"),
        traffic=folder(config.get("traffic"), base / "traffic"),
        cameras={camera: folder(cameras.get(camera), base / "cameras" / camera)
                 for camera in site.cameras})


def files_in(folder):
    """The entries to ingest inside ``folder`` (recursively), sorted, and skip notes.

    Returned: every regular file, and every entry that ingest must refuse with a
    stored reason rather than skip in silence (a FIFO, a socket, a device, a link
    loop, a dangling link: :func:`corrugation.pipeline.inputs.refusal` says why),
    so nothing here is opened and one bad entry does not stop the others. A file
    (or folder) reached through a symbolic link that resolves outside ``folder``
    is not returned; a note says so. Hidden files (a leading ``.``, as partial
    uploads often are) are left for a later night.

    Parameters
    ----------
    folder : pathlib.Path
        A drop folder; absent is empty.

    Returns
    -------
    tuple
        (list of pathlib.Path, list of str).
    """
    folder = pathlib.Path(folder)
    root, reason = inputs.resolved(folder)
    if reason or not folder.is_dir():
        # The folder itself a loop, a dangling link or a file: said, not raised.
        absent = reason == "no such file or directory"
        return [], [] if absent else [f"{folder}: {reason or 'not a directory'}, not read"]
    files, notes = [], []
    # os.walk does not descend into linked folders; linked files are checked here.
    for parent, folders, names in os.walk(folder, followlinks=False):
        parent = pathlib.Path(parent)
        folders[:] = sorted(f for f in folders if not f.startswith("."))
        for name in folders:
            if (parent / name).is_symlink():
                notes.append(f"{parent / name}: a linked folder, not followed")
        for name in sorted(names):
            path = parent / name
            if name.startswith("."):
                continue
            real, unresolved = inputs.resolved(path)
            if unresolved is None and not real.is_relative_to(root):
                notes.append(f"{path}: a link out of the drop folder {folder}, skipped")
            else:
                files.append(path)
    return sorted(files), notes


def camera_day_folder(folder, day):
    """The folder of a camera's frames of one local day: ``folder/YYYY-MM-DD`` when
    the camera files by day, else the whole camera folder."""
    dated = pathlib.Path(folder) / day.isoformat()
    return dated if dated.is_dir() else pathlib.Path(folder)


def nominal_run_time(day, timezone):
    """The instant of the date's nightly run: :data:`NIGHTLY_HOUR` the next local day.

    Results stamped with it (``analysed_at``) are the same on every rerun, so a
    rerun leaves the history's content unchanged.
    """
    import zoneinfo
    zone = zoneinfo.ZoneInfo(timezone) if isinstance(timezone, str) else timezone
    return datetime.datetime.combine(day + datetime.timedelta(days=1),
                                     datetime.time(NIGHTLY_HOUR), tzinfo=zone)


def yesterday(timezone, now=None):
    """The local date before today at the site."""
    import zoneinfo
    zone = zoneinfo.ZoneInfo(timezone) if isinstance(timezone, str) else timezone
    now = now or datetime.datetime.now(datetime.timezone.utc)
    return now.astimezone(zone).date() - datetime.timedelta(days=1)


@contextlib.contextmanager
def night_lock(home, site_id, day):
    """Hold the lock of one site's night, or raise :class:`NightBusy` at once.

    The lock is an ``flock`` on ``HOME/locks/nightly-<site>-<date>.lock``, which
    the kernel releases when its holder exits, however it dies: the file (holding
    the last holder's process id, for the operator) may stay, but a killed run's
    lock never refuses the next run. The descriptor is closed on ``exec`` and the
    detector's process pool is started by a fork server, so the workers a killed
    run leaves behind do not hold it either.
    """
    folder = pathlib.Path(home) / "locks"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"nightly-{site_id}-{day.isoformat()}.lock"
    handle = open(path, "a+")
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise NightBusy(f"a nightly run of {site_id} for {day.isoformat()} is already"
                            f" running (lock {path}); wait for it to finish") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        yield path
    finally:
        handle.close()


def logged_night(db_path, site_id, day):
    """The run log's row of a site and date (dict), or None when it never ran."""
    db_path = pathlib.Path(db_path)
    if not db_path.is_file():
        return None
    with store.reader(db_path) as con:
        tables = {row[0] for row in con.execute(
            "SELECT table_name FROM information_schema.tables").fetchall()}
        if "nightly_run_results" not in tables:
            return None
        found = con.execute("SELECT complete, missing, triggered, risk_level, report_path "
                            "FROM nightly_run_results WHERE site_id = ? AND local_date = ?",
                            [site_id, day]).fetchone()
    if found is None:
        return None
    return dict(zip(("complete", "missing", "triggered", "risk_level", "report_path"), found))


def begin_night(db_path, site_id, day):
    """Log the night as started and not complete, before its run changes anything.

    A forced rerun of a complete night that is then killed would otherwise leave
    the old "complete" row over results and a report it had half replaced, and the
    next run would skip the night. The run's :func:`record_night` replaces this row.
    """
    record_night(db_path, site_id, day, complete=False, missing=[UNFINISHED],
                 triggered=None, risk_level=None, report_path=None)


def record_night(db_path, site_id, day, *, complete, missing, triggered, risk_level,
                 report_path):
    """Replace the site-date's row of the run log (``nightly_runs``)."""
    with store.writer(db_path) as con:
        with store.transaction(con):
            con.execute("DELETE FROM nightly_run_results WHERE site_id = ? AND "
                        "local_date = ?", [site_id, day])
            con.execute("INSERT INTO nightly_run_results (site_id, local_date, complete, "
                        "missing, triggered, risk_level, report_path) VALUES "
                        "(?, ?, ?, ?::VARCHAR[], ?, ?, ?)",
                        [site_id, day, complete, list(missing), triggered, risk_level,
                         None if report_path is None else str(report_path)])
