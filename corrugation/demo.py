"""The one-command demo: the sample season, end to end.

:func:`run_demo` generates the embedded sample season
(:func:`corrugation.sample_season.generate_season`) into the toll-gate site's drop
folders under a data home, writes the two cameras' calibrations into the site's
config there, runs the nightly flow for every day of the fortnight (the backfill
flow), and prints where the reports and the history are, with one example query
and its answer. Everything is deterministic, so a second run finds every night
complete and changes nothing.
"""

import datetime
import pathlib
import sys
import time

from corrugation import display, sample_season
from corrugation.pipeline import night
from corrugation.pipeline import sites, store

#: The site the sample season is recorded at (shipped in corrugation/data/sites).
DEMO_SITE = "sapporo-tollgate"

#: The query the demo prints, and runs, to show the history.
EXAMPLE_QUERY = (
    "SELECT c.local_date, c.triggered, c.severity, r.risk_level, "
    "round(r.predicted_height_m * 1000, 1) AS height_mm, "
    "round(r.predicted_wavelength_m, 2) AS wavelength_m "
    "FROM daily_conditions c LEFT JOIN risk_daily r USING (site_id, local_date) "
    "WHERE c.site_id = 'sapporo-tollgate' ORDER BY c.local_date")


def run_demo(home, db, *, out=sys.stdout, days=len(sample_season.DAY_STORY),
             frame_interval_min=sample_season.FRAME_INTERVAL_MIN):
    """Generate, ingest and run the sample season; 0 when every night completed.

    Parameters
    ----------
    home : pathlib.Path
        The demo's data home (drop folders, site config copy, reports, Prefect).
    db : pathlib.Path
        The history database.
    out : file
        Where the narrative goes (progress bars go to standard error).
    days : int
        Days of the season (the fortnight by default; fewer for a quick look).
    frame_interval_min : int
        Minutes between a camera's frames [min].

    Returns
    -------
    int
        0 when every night completed, 1 otherwise.
    """
    from corrugation.flows import nightly as flows
    from corrugation.flows import stopping
    started = time.perf_counter()
    # Absolute, so the printed paths and the example query work from anywhere.
    home, db = pathlib.Path(home).resolve(), pathlib.Path(db).resolve()
    site = sites.get_site(home, DEMO_SITE)
    root = night.drop_folders(home, site).weather.parent
    print(f"generating the sample season into {root} ...", file=out, flush=True)
    report = display.ProgressReport("sample season", "frames")

    def progress(done, total):
        report(done, total)
        stopping.check()  # a safe point: the season is written again by a rerun

    season = sample_season.generate_season(
        root, days=days, frame_interval_min=frame_interval_min, progress=progress)
    print(f"  {len(season.days)} days, {season.frame_count} frames of "
          f"{len(season.cameras)} cameras; ripples expected on "
          f"{', '.join(d.isoformat() for d in season.ripple_days) or 'no day'}",
          file=out, flush=True)
    for camera, calibration in season.cameras.items():
        site = sites.write_calibration(home, site.id, camera, calibration)
    print(f"  camera calibrations written to {site.path}", file=out, flush=True)

    print(f"running the nightly flow for {season.days[0].isoformat()} to "
          f"{season.days[-1].isoformat()} ...", file=out, flush=True)
    summaries = flows.backfill(site.id, season.days[0].isoformat(),
                               season.days[-1].isoformat(), home=str(home), db=str(db))
    stopping.raise_if_stopped(summaries)
    incomplete = [s for s in summaries if not s["complete"]]
    for summary in summaries:
        level = summary["risk_level"] or "-"
        flag = "triggered" if summary["triggered"] else "not triggered"
        done = " (already complete)" if summary["skipped"] else ""
        print(f"  {summary['date']}: {flag:<14} risk {level}{done}", file=out)
    for summary in incomplete:
        for item in summary["missing"]:
            print(f"  {summary['date']} missing: {item}", file=out)

    reports = home / "reports" / site.id
    print(f"\nreports:  {reports / 'index.html'} (one page per day beside it)", file=out)
    print(f"history:  {db}", file=out)
    print("example:  corrugation query --home " + _quoted(str(home)) + " "
          + _quoted(EXAMPLE_QUERY), file=out)
    columns, rows = store.query(db, EXAMPLE_QUERY)
    _print_rows(columns, rows, out)
    print(f"done in {time.perf_counter() - started:.0f} s", file=out)
    return 1 if incomplete else 0


def _quoted(text):
    return "'" + text.replace("'", "'\\''") + "'"


def _print_rows(columns, rows, out):
    def cell(value):
        if value is None:
            return "-"
        if isinstance(value, datetime.date):
            return value.isoformat()
        return str(value)
    table = [columns] + [[cell(v) for v in row] for row in rows]
    widths = [max(len(r[i]) for r in table) for i in range(len(columns))]
    for r in table:
        print("  " + "  ".join(v.ljust(w) for v, w in zip(r, widths)), file=out)
