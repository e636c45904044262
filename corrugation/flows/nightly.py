"""The nightly flow, the backfill flow and their served deployments.

``nightly(site_id, date)`` takes in what arrived in the site's drop folders
(:mod:`corrugation.pipeline.night`), analyses the day's frames, evaluates the
conditions, simulates the risk of a triggered day, writes the report and logs the
night. Every step is a plain pipeline function; this module only orders them,
retries what can fail transiently, and keeps one failing source from losing the
rest of the night:

* ingest (weather, traffic, each camera's day folder): one task per source, one
  after the other (DuckDB has one writer); a source that fails after its retries
  is named in the report's "missing" list and the night goes on;
* frame analysis: one task per camera and local hour (a batch, not a task per
  frame), run concurrently on the task runner; the tasks read files and return
  results, they do not write, so a Dask cluster can run them;
* the conditions, each camera's day, the risk and the report are written by the
  flow's own process, in that order: a camera day's onset status weighs the
  date's conditions (:func:`~corrugation.pipeline.vision.timeline.day_summary`),
  the risk weighs what the cameras saw.

Stopping: SIGTERM or SIGINT (:mod:`corrugation.flows.stopping`) stops a run at
its next safe point (before the night, after each source's ingest, each batch of
frames, each camera's day, the conditions and the risk), where it logs the night
as not complete (:data:`~corrugation.pipeline.night.STOPPED`) and returns its
summary with ``stopped`` set; a backfill stops before its next night. A rerun
computes the night again.

Crash safety: before it changes anything a run logs its night as not complete
(:func:`~corrugation.pipeline.night.begin_night`); only its last step logs it
complete. Every write is one transaction and every output is rewritten whole by
a rerun, so a run killed at any point leaves a database that opens, and the next
run (no ``--force`` needed) completes the night with the content an uninterrupted
run gives (tests/faults/test_crash_safety.py).

Idempotency: the frames' ``analysed_at`` is the night's nominal run time
(:func:`~corrugation.pipeline.night.nominal_run_time`), ingest runs are keyed by
content, and every result table replaces the day's rows, so a rerun of a date
leaves the same database content and writes the same report.

Import this module after :func:`corrugation.flows.prefect_environment`.
"""

import datetime
import os
import pathlib

from prefect import flow, task
from prefect.artifacts import create_markdown_artifact
from prefect.cache_policies import NO_CACHE

from corrugation import display, errors
from corrugation.flows import stopping
from corrugation.pipeline import night
from corrugation.pipeline import inputs, paths, sites
from corrugation.pipeline.ingest import records
from corrugation.pipeline.store import StoreBusy, StoreError

#: Retries of a task that may fail transiently (a locked database, a file being
#: written), and the pause before each [s].
RETRIES = 2
RETRY_DELAY_S = 2.0


def _site(home, site_id):
    return sites.get_site(pathlib.Path(home), site_id)


@task(retries=RETRIES, retry_delay_seconds=RETRY_DELAY_S, cache_policy=NO_CACHE,
      task_run_name="ingest {kind} {label}")
def ingest_source(home, db, site_id, kind, files, label, camera_id=None):
    """Ingest a source's files (photos: one folder); their reports as dicts."""
    from corrugation.pipeline.ingest.load import ingest_path
    site_map = sites.list_sites(pathlib.Path(home))
    site = site_map[site_id]
    reports = []
    for path in files:
        report = ingest_path(pathlib.Path(db), kind, path, site, site_map,
                             camera_id=camera_id)
        reports.append(report.to_dict())
    return reports


@task(retries=RETRIES, retry_delay_seconds=RETRY_DELAY_S, cache_policy=NO_CACHE,
      task_run_name="log night started")
def log_night_started(db, site_id, day):
    """Log the night as not complete before it changes anything (crash safety)."""
    night.begin_night(pathlib.Path(db), site_id, day)


@task(cache_policy=NO_CACHE, task_run_name="analyse {camera_id} {label}")
def analyze_frames(home, site_id, camera_id, frame_paths, label, in_process=False,
                   model_file=None):
    """Ripple analysis of a batch of frames (read only: no database), with the
    camera's model file (None: the shipped model)."""
    from corrugation.pipeline.vision import detect, presence
    calibration = _site(home, site_id).calibrations.get(camera_id)
    model = None if model_file is None else presence.load_model(model_file)
    if in_process:  # a Dask worker: its own processes are the parallelism
        return [detect.analyze_path(p, calibration, model=model) for p in frame_paths]
    return detect.analyze_paths(frame_paths, calibration, model=model)


@flow(name="corrugation-nightly")
def nightly(site_id: str, date: str | None = None, home: str | None = None,
            db: str | None = None, reports: str | None = None, force: bool = False,
            in_process: bool = False) -> dict:
    """One site's night: ingest, frames, conditions, risk, report, log.

    Parameters
    ----------
    site_id : str
        The site.
    date : str, optional
        Its local date (``YYYY-MM-DD``); default yesterday at the site.
    home, db, reports : str, optional
        Data home, history database, reports folder; defaults as the CLI's
        (``HOME/reports`` for the reports).
    force : bool
        Recompute a night the log says is complete.
    in_process : bool
        Analyse frames inside the task (on a Dask worker) rather than on the
        process pool.

    Returns
    -------
    dict
        ``site``, ``date``, ``skipped``, ``complete``, ``missing``, ``triggered``,
        ``risk_level``, ``report`` (the HTML path), ``frames`` per camera and
        ``stopped`` (the signal's name when a stop signal ended the run at a safe
        point, else None).
    """
    with stopping.on_signals():
        return _night(site_id, date, home, db, reports, force, in_process)


def _night(site_id, date, home, db, reports, force, in_process):
    """The body of :func:`nightly`, with the stop handlers in place."""
    home = paths.data_home(home)
    db = paths.database_path(db, home)
    reports = pathlib.Path(reports) if reports else home / "reports"
    site = _site(home, site_id)
    day = (datetime.date.fromisoformat(date) if date
           else night.yesterday(site.timezone))
    summary = {"site": site.id, "date": day.isoformat(), "skipped": False,
               "complete": False, "missing": [], "triggered": None, "risk_level": None,
               "report": None, "frames": {}, "stopped": None}
    if stopping.asked():  # asked before the night began: nothing of it to log
        summary["stopped"] = errors.signal_name(stopping.asked())
        return summary
    with night.night_lock(home, site.id, day):
        logged = None if force else night.logged_night(db, site.id, day)
        if logged and logged["complete"]:
            summary.update(skipped=True, complete=True, triggered=logged["triggered"],
                           risk_level=logged["risk_level"], report=logged["report_path"])
            return summary
        missing = summary["missing"]
        try:
            log_night_started(str(db), site.id, day)
        except StoreError as exc:  # the night goes on; it just cannot be complete
            missing.append(f"run log: the night's start not logged ({exc})")
        try:
            stopping.check()
            folders = night.drop_folders(home, site)
            _ingest_all(home, db, site, day, folders, missing)
            triggered = _conditions(db, site, day, missing)
            stopping.check()
            _frames_all(home, db, site, day, missing, in_process, summary)
            stopping.check()
            level = None if triggered is None else _risk(db, site, day, missing)
            stopping.check()
        except errors.Interrupted as stop:
            return _stopped(db, site, day, summary, stop)
        summary.update(triggered=triggered, risk_level=level)
        try:
            report = _report(db, site, day, reports, missing)
        except StoreBusy as exc:  # the night's results are stored; only the page waits
            report = None
            missing.append(f"report: not written ({exc})")
        summary["report"] = report
        summary["complete"] = not missing
        night.record_night(db, site.id, day, complete=not missing, missing=missing,
                           triggered=triggered, risk_level=level, report_path=report)
    return summary


def _stopped(db, site, day, summary, stop):
    """Log a night a stop signal ended at a safe point as not complete."""
    name = errors.signal_name(stop.signum)
    reason = night.stopped_reason(name)
    summary.update(stopped=name, complete=False, missing=summary["missing"] + [reason])
    try:
        night.record_night(db, site.id, day, complete=False, missing=[reason],
                           triggered=None, risk_level=None, report_path=None)
    except StoreError:  # the row begin_night wrote says not complete as well
        pass
    return summary


def _ingest_all(home, db, site, day, folders, missing):
    """Ingest the weather, traffic and camera drops; failures go to ``missing``."""
    sources = []
    for kind, folder in (("weather", folders.weather), ("traffic", folders.traffic)):
        files, notes = night.files_in(folder)
        missing.extend(notes)
        sources.append((kind, files, kind, None))
    for camera, folder in folders.cameras.items():
        day_folder = night.camera_day_folder(folder, day)
        real, unresolved = inputs.resolved(day_folder)
        if unresolved is None and not inputs.inside(real, folder):
            missing.append(f"camera {camera}: {day_folder} is a link out of the drop "
                           f"folder {folder}, not followed")
        elif os.path.lexists(day_folder):
            # A folder, or a loop, a dangling link or a FIFO in its place: ingest
            # stores why it is not read, and the other sources go on.
            sources.append(("photos", [day_folder], camera, camera))
    for kind, files, label, camera in sources:
        stopping.check()
        try:
            reports = ingest_source(str(home), str(db), site.id, kind, files, label,
                                    camera_id=camera)
        except (StoreError, OSError) as exc:
            missing.append(f"{label}: not ingested ({exc})")
            continue
        for report in reports:
            if report["error"]:
                missing.append(f"{label}: {report['error']}")


def _frames_all(home, db, site, day, missing, in_process, summary):
    """Analyse each camera's day in hourly batches and store its timeline, each
    camera with its model (:func:`site_models.camera_model`)."""
    from corrugation.pipeline.vision import site_models, timeline
    stamp = night.nominal_run_time(day, site.timezone)
    for camera in site.cameras:
        stopping.check()
        try:
            frame_paths = timeline.day_frames(db, site.id, camera, day,
                                              timezone=site.timezone)
            model, chosen = site_models.camera_model(db, site.id, camera)
        except (StoreError, ValueError) as exc:
            missing.append(f"camera {camera}: {exc}")
            continue
        batches = _hourly_batches(frame_paths)
        futures = [analyze_frames.submit(str(home), site.id, camera, batch, label,
                                         in_process=in_process, model_file=chosen["file"])
                   for label, batch in batches]
        try:
            results = []
            for future in futures:
                results.extend(future.result())
                stopping.check()  # the batches not started are cancelled on the way out
            timeline.analyze_camera_day(
                db, site.id, camera, day, timezone=site.timezone,
                calibration=site.calibrations.get(camera), now=stamp, results=results,
                wavelength_band_m=timeline.plausible_wavelength_band_m(site),
                model=model, model_file=chosen["file"])
        except errors.Interrupted:
            raise
        except Exception as exc:  # one camera's failure must not lose the night
            missing.append(f"camera {camera}: not analysed ({type(exc).__name__}: {exc})")
            continue
        unusable = sum(not r["frame_ok"] for r in results)
        summary["frames"][camera] = {"frames": len(results), "unusable": unusable}
        if not results:
            missing.append(f"camera {camera}: no frames for {day.isoformat()}")


def _hourly_batches(frame_paths):
    """(label, paths) per run of :data:`BATCH_FRAMES` frames (about a camera-hour)."""
    return [(f"frames {i + 1}-{min(i + BATCH_FRAMES, len(frame_paths))}",
             frame_paths[i:i + BATCH_FRAMES])
            for i in range(0, len(frame_paths), BATCH_FRAMES)]


#: Frames per analysis task: an hour of a camera at one frame per minute.
BATCH_FRAMES = 60


def _conditions(db, site, day, missing):
    """Evaluate the date's conditions: triggered (None when not evaluated)."""
    from corrugation.pipeline import conditions
    try:
        return conditions.evaluate_site(db, site, day, day)[0]["triggered"]
    except (StoreError, ValueError) as exc:
        missing.append(f"conditions: not evaluated ({exc})")
        return None


def _risk(db, site, day, missing):
    """Assess the date's risk: its level (None when not assessed)."""
    from corrugation.pipeline import risk
    try:
        return risk.assess_day(db, site, day)["risk_level"]
    except (StoreError, ValueError) as exc:
        missing.append(f"risk: not assessed ({exc})")
        return None


def _report(db, site, day, reports, missing):
    """Write the day's report and the season page; publish the Markdown summary."""
    from corrugation.pipeline import report
    written = report.write_day_report(db, site, day, out_dir=reports, missing=missing)
    report.write_season_page(db, site, out_dir=reports)
    create_markdown_artifact(markdown=written["markdown_text"],
                             key=report.artifact_key(site.id),
                             description=f"corrugation risk, {site.name}, {day.isoformat()}")
    return str(written["html"])


def dask_runner(address):
    """Prefect's Dask task runner on the cluster whose scheduler is at ``address``."""
    from prefect_dask import DaskTaskRunner
    return DaskTaskRunner(address=address)


@flow(name="corrugation-backfill")
def backfill(site_id: str, start: str, end: str, home: str | None = None,
             db: str | None = None, reports: str | None = None, force: bool = False,
             dask_address: str | None = None) -> list:
    """:func:`nightly` for each date from ``start`` to ``end`` (inclusive).

    Days the log has as complete are skipped unless ``force``. A progress bar goes
    to standard error. With ``dask_address`` every night's frame analysis runs on
    that Dask cluster. Returns the nights' summaries; after a stop signal
    (:mod:`~corrugation.flows.stopping`) the last one has ``stopped`` set, and the
    nights after it are not run.
    """
    with stopping.on_signals():
        return _backfill(site_id, start, end, home, db, reports, force, dask_address)


def _backfill(site_id, start, end, home, db, reports, force, dask_address):
    """The body of :func:`backfill`, with the stop handlers in place."""
    first, last = datetime.date.fromisoformat(start), datetime.date.fromisoformat(end)
    records.check_period(first, last)
    days = [first + datetime.timedelta(days=i) for i in range((last - first).days + 1)]
    night_flow = (nightly if dask_address is None
                  else nightly.with_options(task_runner=dask_runner(dask_address)))
    summaries = []
    report = display.ProgressReport("backfill", "nights")
    for index, day in enumerate(days):
        report(index, len(days), f"{site_id} {day.isoformat()}")
        summaries.append(night_flow(site_id, day.isoformat(), home=home, db=db,
                                    reports=reports, force=force,
                                    in_process=dask_address is not None))
        if summaries[-1]["stopped"]:
            report.stop()
            return summaries
    report(len(days), len(days))
    return summaries


def deployments(chosen_sites, *, cron, home, db, reports=None):
    """One nightly deployment per site, on ``cron`` in the site's own time zone.

    The flow's ``date`` is left out, so each scheduled run takes yesterday at the
    site.
    """
    from prefect.schedules import Cron
    return [nightly.to_deployment(
        name=f"nightly-{site.id}", schedule=Cron(cron, timezone=site.timezone),
        parameters={"site_id": site.id, "home": str(home), "db": str(db),
                    "reports": None if reports is None else str(reports)},
        description=f"corrugation nightly run of {site.name}",
        tags=["corrugation", site.id]) for site in chosen_sites]


def serve_deployments(served):
    """Serve the deployments until SIGTERM or SIGINT; their schedules stay active.

    A signal is only noted (:mod:`~corrugation.flows.stopping`; Prefect's runner
    would put its own SIGTERM handler in place, which is made to note too): an
    exception raised by a handler in the middle of the temporary server's start
    could lose the server's process and leave it running. A watcher in the serve
    loop then stops the runner the graceful way (it cancels the flow runs in
    progress, each of which stops at its own safe point) and this returns.
    """
    import asyncio
    import signal

    from prefect.runner import Runner
    if stopping.asked():
        return
    runner = Runner(pause_on_shutdown=False)
    for deployment in served:
        runner.add_deployment(deployment)
    runner.handle_sigterm = lambda *_: stopping.note(signal.SIGTERM)

    async def serve_until_stopped():
        watcher = asyncio.ensure_future(_stop_when_asked(runner))
        try:
            await runner.start()
        finally:
            watcher.cancel()

    asyncio.run(serve_until_stopped())


#: How often the serve loop looks for a stop signal [s].
STOP_POLL_S = 0.2


async def _stop_when_asked(runner, every_s=STOP_POLL_S):
    """Stop ``runner`` gracefully once a stop signal was noted (and it has started:
    Prefect's ``astop`` refuses a runner that has not)."""
    import asyncio
    while not (stopping.asked() and runner.started):
        await asyncio.sleep(every_s)
    await runner.astop()
