"""Season backfill under load: peak memory of 100,000+ frames, history query times.

Run: ``.venv/bin/python benchmarks/bench_load.py`` (47 min on a shared 2-core VM,
about 25 min when it is quiet, 7.2 GB of frames in a temporary folder; ``--quick``
is a 3-day smoke run of about a minute).

The season
    The toll-gate site (``sapporo-tollgate``, two cameras) over :data:`DEFAULT_DAYS`
    days from :data:`SEASON_START`, each camera with ``--frames-per-camera-day``
    frames spread evenly over the daylight hours 08:00-16:00 local: 120 x 2 x 420 =
    100,800 frames by default. The weather is the sample season's fortnight
    (:mod:`corrugation.sample_season`) repeated, so the conditions trigger on some
    days of every fortnight, and the traffic is the sample season's weekly profile.
    Which days get ripples, and from which hour, is the conditions engine's own
    rule (:func:`sample_season.ripple_onsets`), as in the sample season.

    Rendering 100,000 frames would take about a day on two cores, so each camera
    renders :data:`SMOOTH_FRAMES` smooth frames (through the day's light) and
    :data:`RIPPLED_FRAMES` rippled ones (growing contrast) at the sample season's
    960 x 720, once; every file is one of them with a JPEG comment naming its
    camera and time, since the catalogue refuses exact copies (same SHA-256). A
    frame's time is in its name (``<camera>_<YYYYMMDD>_<HHMMSS>.jpg``), one folder
    per camera and local day, as the drop folders expect
    (:mod:`corrugation.pipeline.night`). The weather and traffic are one CSV
    each for the whole season, ingested again every night (an unchanged file is
    the same ingest run).

Memory
    ``corrugation backfill`` runs in a fresh process with its own ``PREFECT_HOME``
    (Prefect's temporary server starts inside it). Every :data:`SAMPLE_S` the
    resident set of each process of its tree is read (psutil): the flow process,
    Prefect's server and the detector's pool workers. Printed: the peak of each
    role, the peak of the tree's sum, the kernel's peak of the largest process
    (``getrusage``), and the flow process's and the tree's resident set over the
    nights. Bounded means the peak over the last :data:`WINDOW_NIGHTS` nights is
    at most ``growth_limit`` (1.25) times the peak over the first ones: memory that
    grew with the nights would show there, side by side in one run.

Queries
    Against the full season's database: every query of the day report
    (:func:`report.read_day`, one by one, timed as the report runs them: through
    ``report._frame``), of the season page (:func:`report.read_season`), the
    nightly flow's run-log look-up (:func:`nightly.logged_night`) and the day's
    frame list (:func:`timeline.day_frames`), for the season's last day and its
    last triggered day. Each runs :data:`QUERY_WARMUP` times untimed, then
    ``--query-runs`` times; printed: median and 95th percentile [ms] and the
    ratio of the slower of the two to the 100 ms target.
"""

import argparse
import concurrent.futures
import dataclasses
import datetime
import os
import pathlib
import re
import resource
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time

import cv2
import numpy as np
import pandas as pd
import psutil

from corrugation import sample_season
from corrugation.pipeline import sites
from corrugation.pipeline.vision import scenes

SITE = sample_season.SITE_ID
CAMERAS = tuple(camera for camera, _, _ in sample_season.CAMERAS)
#: First day of the season: a Monday in the past (ingest flags future timestamps).
SEASON_START = datetime.date(2025, 12, 1)
DEFAULT_DAYS = 120
DEFAULT_FRAMES_PER_CAMERA_DAY = 420
#: The issue's size of a season backfill [frames].
TARGET_FRAMES = 100_000
#: Local hours the frames are spread over [h]: daylight all season in Sapporo.
FIRST_FRAME_H, LAST_FRAME_H = 8.0, 16.0
#: Distinct rendered frames per camera: smooth ones through the day's light, and
#: rippled ones from onset to full contrast.
SMOOTH_FRAMES = 12
RIPPLED_FRAMES = 12
#: The light of the rendered frames: mid-January, Japan time.
RENDER_DAY_OF_YEAR = 15
UTC_OFFSET_H = 9.0
#: Interval of the resident-set samples [s].
SAMPLE_S = 0.5
#: Nights at the start and at the end whose peaks are compared.
WINDOW_NIGHTS = 10
#: The issue's ceiling of a history query [ms], untimed and timed runs of each.
QUERY_TARGET_MS = 100.0
QUERY_WARMUP = 2
DEFAULT_QUERY_RUNS = 20
MIB = 1024 * 1024


# ------------------------------------------------------------------------ season

def season_weather(start, days, site):
    """Hourly weather of ``days`` days from ``start``: the sample fortnight repeated.

    The first fortnight has the site's look-back days before it; each later one
    starts again from the story's snowpack (a few cm of jump, a day of settling).
    """
    lookback = sample_season.lookback_days(site.thresholds)
    story = len(sample_season.DAY_STORY)
    parts = []
    for first in range(0, days, story):
        parts.append(sample_season.weather_hours(
            start + datetime.timedelta(days=first), min(story, days - first),
            lookback if first == 0 else 0, site.timezone))
    return pd.concat(parts, ignore_index=True)


def write_weather(path, weather, timezone):
    """The canonical hourly weather CSV of the season."""
    local = pd.to_datetime(weather["observed_at"]).dt.tz_convert(timezone)
    lines = ["observed_at,air_temp_c,snow_depth_cm,snowfall_cm,station"]
    lines += [f"{moment.isoformat()},{temp:.1f},{int(depth)},{int(snow)},"
              f"{sample_season.STATION}"
              for moment, temp, depth, snow in zip(local, weather["air_temp_c"],
                                                   weather["snow_depth_cm"],
                                                   weather["snowfall_cm"])]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_traffic(path, traffic):
    """The canonical hourly traffic CSV of the season."""
    lines = ["hour_start,vehicles"]
    lines += [f"{pd.Timestamp(start).isoformat()},{int(count)}"
              for start, count in zip(traffic["hour_start"], traffic["vehicles"])]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def frame_seconds(per_day):
    """Local times of a camera's frames [s after midnight], evenly over daylight."""
    span = (LAST_FRAME_H - FIRST_FRAME_H) * 3600
    return [int(FIRST_FRAME_H * 3600 + round(i * span / per_day)) for i in range(per_day)]


def _pool_specs(camera):
    """The SceneSpecs of a camera's distinct frames: smooth, then rippled."""
    base = dataclasses.replace(sample_season.camera_spec(camera),
                               day_of_year=RENDER_DAY_OF_YEAR, utc_offset_h=UTC_OFFSET_H)
    smooth = [dataclasses.replace(base, seed=i, vehicle_count=i % 3,
                                  hour=FIRST_FRAME_H + (LAST_FRAME_H - FIRST_FRAME_H)
                                  * (i + 0.5) / SMOOTH_FRAMES)
              for i in range(SMOOTH_FRAMES)]
    growth = sample_season.RIPPLE_GROWTH_HOURS
    rippled = [dataclasses.replace(
        base, seed=100 + i, hour=14.0, vehicle_count=i % 2, ripple_wavelength_m=0.5,
        ripple_contrast=scenes.ripple_contrast_at(
            growth * (i + 1) / RIPPLED_FRAMES, 0.0, growth,
            sample_season.RIPPLE_FINAL_CONTRAST))
        for i in range(RIPPLED_FRAMES)]
    return smooth + rippled


def _render(spec):
    image, _ = scenes.render_scene(spec)
    return cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY,
                                        sample_season.JPEG_QUALITY])[1].tobytes()


def with_comment(jpeg, text):
    """The JPEG with a COM segment after its start marker: other bytes, same pixels."""
    body = text.encode()
    return jpeg[:2] + b"\xff\xfe" + struct.pack(">H", len(body) + 2) + body + jpeg[2:]


def pick_frame(second, ripple):
    """Index in a camera's pool of the frame at ``second`` of a day.

    Parameters
    ----------
    second : int
        Local time [s after midnight].
    ripple : dict or None
        The day's ripples (:func:`sample_season.day_ripples`), None when smooth.

    Returns
    -------
    int
    """
    hour = second / 3600
    if ripple is not None and hour >= ripple["onset_h"]:
        grown = (hour - ripple["onset_h"]) / sample_season.RIPPLE_GROWTH_HOURS
        return SMOOTH_FRAMES + min(int(grown * RIPPLED_FRAMES), RIPPLED_FRAMES - 1)
    slot = (hour - FIRST_FRAME_H) / (LAST_FRAME_H - FIRST_FRAME_H) * SMOOTH_FRAMES
    return min(max(int(slot), 0), SMOOTH_FRAMES - 1)


def build_season(home, *, days, per_day, workers, start=SEASON_START):
    """Write the season's drop folders and camera calibrations under ``home``.

    Parameters
    ----------
    home : pathlib.Path
        The data home (created).
    days, per_day : int
        Days of the season, frames per camera and day.
    workers : int
        Processes rendering the distinct frames.
    start : datetime.date
        First day.

    Returns
    -------
    dict
        ``dates`` (list of datetime.date), ``ripple_days`` (those with ripples),
        ``frames`` (files written).
    """
    site = sample_season.shipped_site()
    drop = home / "drop" / SITE
    dates = [start + datetime.timedelta(days=i) for i in range(days)]
    weather = season_weather(start, days, site)
    traffic = sample_season.traffic_hours(
        start, days, sample_season.lookback_days(site.thresholds), site.timezone)
    onsets = sample_season.ripple_onsets(weather, traffic, site, dates)
    ripples = sample_season.day_ripples(onsets, weather, site.timezone)
    for kind in ("weather", "traffic"):
        (drop / kind).mkdir(parents=True)
    write_weather(drop / "weather" / f"{SITE}-weather.csv", weather, site.timezone)
    write_traffic(drop / "traffic" / f"{SITE}-traffic.csv", traffic)
    specs = {camera: _pool_specs(camera) for camera in CAMERAS}
    with concurrent.futures.ProcessPoolExecutor(workers) as pool:
        encoded = {camera: list(pool.map(_render, specs[camera])) for camera in CAMERAS}
    seconds = frame_seconds(per_day)
    written = 0
    for camera in CAMERAS:
        sites.write_calibration(home, SITE, camera, sample_season.camera_calibration(camera))
        for day in dates:
            folder = drop / "cameras" / camera / day.isoformat()
            folder.mkdir(parents=True)
            for second in seconds:
                moment = datetime.datetime.combine(day, datetime.time()) + \
                    datetime.timedelta(seconds=second)
                name = f"{camera}_{moment:%Y%m%d_%H%M%S}"
                jpeg = with_comment(encoded[camera][pick_frame(second, ripples[day])], name)
                (folder / f"{name}.jpg").write_bytes(jpeg)
                written += 1
    return {"dates": dates, "ripple_days": [d for d in dates if ripples[d] is not None],
            "frames": written}


# ------------------------------------------------------------------------ memory

@dataclasses.dataclass
class MemoryLog:
    """Resident sets of a process tree, sampled while it runs [bytes]."""

    peaks: dict = dataclasses.field(default_factory=dict)   # role -> peak of one process
    tree_peak: int = 0
    samples: int = 0
    #: (night index, seconds since start, flow process RSS, tree RSS) at each sample.
    series: list = dataclasses.field(default_factory=list)


def _role(process, root_pid):
    """Which part of the backfill a process is (flow, Prefect server, worker, other)."""
    if process.pid == root_pid:
        return "flow process"
    try:
        command = " ".join(process.cmdline())
    except psutil.Error:
        return "other"
    if "uvicorn" in command or "prefect" in command and "server" in command:
        return "Prefect server"
    if "forkserver" in command or "multiprocessing" in command:
        return "detector pool worker"
    return "other"


def watch(process, log, night, stop):
    """Sample the tree of ``process`` into ``log`` until ``stop`` is set."""
    started = time.perf_counter()
    roles = {}
    while not stop.wait(SAMPLE_S):
        try:
            tree = [process] + process.children(recursive=True)
        except psutil.Error:
            return
        total, flow = 0, 0
        for member in tree:
            try:
                rss = member.memory_info().rss
            except psutil.Error:
                continue
            role = roles.setdefault(member.pid, _role(member, process.pid))
            log.peaks[role] = max(log.peaks.get(role, 0), rss)
            total += rss
            flow = rss if member.pid == process.pid else flow
        log.tree_peak = max(log.tree_peak, total)
        log.samples += 1
        log.series.append((night[0], time.perf_counter() - started, flow, total))


def follow_progress(stream, night, tail):
    """Read the backfill's standard error: the night index from its progress bar."""
    bar = re.compile(r"\] (\d+)/(\d+) ")
    while chunk := stream.read1(4096):
        text = chunk.decode(errors="replace")
        tail.append(text)
        del tail[:-50]
        found = bar.findall(text)
        if found:
            night[0] = int(found[-1][0])


def run_backfill(home, db, dates):
    """``corrugation backfill`` over ``dates`` in a fresh process, its memory sampled.

    Returns
    -------
    tuple
        (MemoryLog, wall time [s], return code, standard output, the end of
        standard error).
    """
    corrugation = pathlib.Path(sys.executable).with_name("corrugation")
    env = {**os.environ, "PREFECT_HOME": str(home / "prefect"),
           "PREFECT_SERVER_ANALYTICS_ENABLED": "false"}
    env.pop("PREFECT_API_URL", None)
    command = [str(corrugation), "backfill", "--site", SITE, "--start",
               dates[0].isoformat(), "--end", dates[-1].isoformat(), "--home", str(home),
               "--db", str(db)]
    log, night, tail, stop = MemoryLog(), [0], [], threading.Event()
    started = time.perf_counter()
    child = subprocess.Popen(command, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE)
    sampler = threading.Thread(target=watch, args=(psutil.Process(child.pid), log, night,
                                                   stop), daemon=True)
    reader = threading.Thread(target=follow_progress, args=(child.stderr, night, tail),
                              daemon=True)
    sampler.start()
    reader.start()
    out = child.stdout.read().decode(errors="replace")
    child.wait()
    elapsed = time.perf_counter() - started
    stop.set()
    sampler.join()
    reader.join()
    return log, elapsed, child.returncode, out, "".join(tail)[-3000:]


def print_memory(log, nights, rendered_peak, *, growth_limit=1.25):
    """The peaks, the series over the nights and the bounded verdict (printed).

    ``rendered_peak`` is ``getrusage``'s peak of the children before the backfill
    [KiB] (the frame renderers): the kernel's figure is the backfill's only above it.
    """
    kernel_peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    kernel = (f"{kernel_peak / 1024:6.0f} MiB" if kernel_peak > rendered_peak else
              f"<= {rendered_peak / 1024:.0f} MiB (the frame renderers' peak)")
    print(f"memory ({log.samples} samples every {SAMPLE_S} s of the backfill's process"
          f" tree):")
    for role in sorted(log.peaks):
        print(f"  peak RSS, {role:<22} {log.peaks[role] / MIB:8.0f} MiB")
    print(f"  peak RSS, largest process (kernel) {kernel}")
    print(f"  peak RSS, whole tree (sum)         {log.tree_peak / MIB:6.0f} MiB")
    per_night = {}
    for index, _, flow, total in log.series:
        got = per_night.setdefault(index, [0, 0])
        got[0], got[1] = max(got[0], flow), max(got[1], total)
    shown = sorted(per_night)
    step = max(1, len(shown) // 12)
    print("  night   flow process peak   tree peak  [MiB]")
    for index in shown[::step] + ([shown[-1]] if shown[::step][-1:] != shown[-1:] else []):
        label = str(index + 1) if index < nights else "after"
        print(f"  {label:>5}   {per_night[index][0] / MIB:17.0f}"
              f"   {per_night[index][1] / MIB:9.0f}")
    window = min(WINDOW_NIGHTS, max(1, nights // 3))
    first = [per_night[i] for i in shown if i < window]
    last = [per_night[i] for i in shown if i >= nights - window]
    if not first or not last:
        return
    # The slope over the nights after the first window (imports, compiled kernels
    # and caches fill up during it), given WINDOW_NIGHTS of them at least: what a
    # longer backfill would add per night.
    later = [i for i in shown if window <= i < nights]
    for name, column in (("flow process", 0), ("whole tree", 1)):
        early = max(row[column] for row in first)
        late = max(row[column] for row in last)
        ratio = late / early
        slope = (np.polyfit(later, [per_night[i][column] / MIB for i in later], 1)[0]
                 if len(later) >= WINDOW_NIGHTS else float("nan"))
        print(f"  {name:<12} peak, nights 1-{window}: {early / MIB:6.0f} MiB; nights"
              f" {nights - window + 1}-{nights}: {late / MIB:6.0f} MiB; ratio {ratio:.2f}"
              f" ({'bounded' if ratio <= growth_limit else 'grows'}: limit"
              f" {growth_limit:.2f}); trend after night {window}: {slope:+.2f} MiB/night")


# ------------------------------------------------------------------------ queries

def _label(sql):
    """A query's name: its first table or view."""
    found = re.search(r"\bFROM\s+(\w+)", sql, re.IGNORECASE)
    return found[1] if found else sql.split()[0]


def time_queries(db, runs, *, target_ms=QUERY_TARGET_MS):
    """Time the report's and the flow's history queries (printed); the worst ratio."""
    from corrugation.pipeline import night
    from corrugation.pipeline import report, store
    from corrugation.pipeline.vision import timeline
    site = sample_season.shipped_site()
    with store.reader(db) as con:
        last_day, frames = con.execute("SELECT max(local_date), count(*) FROM "
                                       "ripple_timeline WHERE site_id = ?",
                                       [SITE]).fetchone()
        triggered = con.execute("SELECT max(local_date) FROM daily_conditions WHERE "
                                "site_id = ? AND triggered", [SITE]).fetchone()[0]
    if last_day is None:
        print("queries: the database has no analysed frames")
        return None
    print(f"queries on {db} ({frames:,} analysed frames), {QUERY_WARMUP} warm-up and"
          f" {runs} timed runs each; target < {target_ms:.0f} ms")
    timings = {}
    original = report._frame
    current = {"call": "", "index": 0}

    def timed(con, sql, params):  # each query as read_day and read_season run it
        began = time.perf_counter()
        try:
            return original(con, sql, params)
        finally:
            current["index"] += 1
            key = f"{current['call']}: #{current['index']} {_label(sql)}"
            timings.setdefault(key, []).append(1e3 * (time.perf_counter() - began))

    report._frame = timed
    days = [last_day] + ([triggered] if triggered and triggered != last_day else [])
    calls = {}
    for day in days:
        tag = f"{day.isoformat()}{' (triggered)' if day == triggered else ''}"
        calls[f"read_day {tag}"] = lambda day=day: report.read_day(db, site, day)
        calls[f"day_frames {tag}"] = lambda day=day: timeline.day_frames(
            db, SITE, CAMERAS[0], day, timezone=site.timezone)
        calls[f"logged_night {tag}"] = lambda day=day: night.logged_night(db, SITE, day)
    calls["read_season"] = lambda: report.read_season(db, site)
    try:
        for name, call in calls.items():
            current["call"] = name
            for index in range(QUERY_WARMUP + runs):
                current["index"] = 0
                began = time.perf_counter()
                call()
                if index >= QUERY_WARMUP:
                    timings.setdefault(f"{name} (whole call)", []).append(
                        1e3 * (time.perf_counter() - began))
    finally:
        report._frame = original
    worst = 0.0
    print(f"  {'query':<62} {'median':>8} {'p95':>8} {'ratio':>6}")
    for name, values in timings.items():
        values = values[-runs:]  # the warm-up's queries went in first
        median = statistics.median(values)
        p95 = float(np.percentile(values, 95))
        whole = "whole call" in name
        worst = max(worst, p95 / target_ms) if not whole else worst
        print(f"  {name:<62} {median:6.1f} ms {p95:6.1f} ms {p95 / target_ms:6.2f}"
              f"{'' if whole else '  ' + ('meets' if p95 < target_ms else 'MISSES')}")
    print(f"  slowest single query: p95 at {worst:.2f} of the {target_ms:.0f} ms target"
          f" ({'meets' if worst < 1 else 'misses'} it); whole calls are shown for scale"
          f" (each opens its own connection and runs several queries)")
    return worst


# ------------------------------------------------------------------------ main

def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--days", type=int, default=DEFAULT_DAYS,
                        help=f"days of the season (default {DEFAULT_DAYS})")
    parser.add_argument("--frames-per-camera-day", type=int,
                        default=DEFAULT_FRAMES_PER_CAMERA_DAY,
                        help=f"frames per camera and day (default"
                             f" {DEFAULT_FRAMES_PER_CAMERA_DAY})")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="processes rendering the distinct frames (default: the"
                             " CPUs; the backfill's detector uses every CPU)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: 3 days of 60 frames per camera")
    parser.add_argument("--keep", metavar="DIR", type=pathlib.Path,
                        help="build the season in DIR (must not exist) and keep it")
    parser.add_argument("--skip-backfill", action="store_true",
                        help="only time the queries, on --db")
    parser.add_argument("--db", type=pathlib.Path,
                        help="with --skip-backfill: a backfilled history database")
    parser.add_argument("--query-runs", type=int, default=DEFAULT_QUERY_RUNS,
                        help=f"timed runs of each query (default {DEFAULT_QUERY_RUNS})")
    args = parser.parse_args(argv)
    if args.skip_backfill:
        if not args.db or not args.db.is_file():
            parser.error("--skip-backfill needs --db PATH of a backfilled database")
        time_queries(args.db, args.query_runs)
        return 0
    days, per_day = (3, 60) if args.quick else (args.days, args.frames_per_camera_day)
    frames = days * per_day * len(CAMERAS)
    print(f"season backfill: {days} days x {len(CAMERAS)} cameras x {per_day} frames ="
          f" {frames:,} frames (960 x 720, {SMOOTH_FRAMES + RIPPLED_FRAMES} distinct per"
          f" camera), {os.cpu_count()} CPUs"
          f"{'' if frames >= TARGET_FRAMES else f'; below the issue size {TARGET_FRAMES:,}'}")
    with tempfile.TemporaryDirectory() as scratch:
        root = args.keep or pathlib.Path(scratch)
        home = root / "home"
        db = home / "history.duckdb"
        began = time.perf_counter()
        season = build_season(home, days=days, per_day=per_day, workers=args.workers)
        print(f"  drop folders built in {time.perf_counter() - began:.0f} s:"
              f" {season['frames']:,} frames, {len(season['ripple_days'])} ripple days"
              f" (home {home})")
        rendered_peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        log, elapsed, code, out, errors = run_backfill(home, db, season["dates"])
        if code not in (0, 1):
            sys.stderr.write(out + errors)
            return code
        print("  " + "\n  ".join(out.strip().splitlines()))
        print(f"backfill: {days} nights, {season['frames']:,} frames in {elapsed:.0f} s"
              f" ({season['frames'] / elapsed:.1f} frames/s, {elapsed / days:.1f} s per"
              f" night), exit code {code}")
        print_memory(log, days, rendered_peak)
        time_queries(db, args.query_runs)
        if args.keep:
            print(f"kept: {root}; re-time the queries with --skip-backfill --db {db}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
