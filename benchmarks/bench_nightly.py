"""One night end to end: 2 cameras x 1 frame per minute x 24 h at 1280 x 960.

Run: ``.venv/bin/python benchmarks/bench_nightly.py`` (``make bench-nightly``).

Builds a data home with the toll-gate site's drop folders: a day of hourly weather
that triggers the conditions, hourly traffic, and 1,440 JPEG frames per camera.
Rendering 2,880 frames would take longer than the night itself, so each camera's
frames cycle through :data:`DISTINCT_FRAMES` rendered daylight frames (ripples
growing through the afternoon), every file made unique by a JPEG comment with its
time, since the catalogue refuses exact copies. Every frame is a daylight frame:
none is rejected early as too dark, so the detector does its whole work on each
(a real day's night frames would make the night shorter).

Then it times ``corrugation nightly`` as a user runs it, in a fresh process: the
start of Prefect's temporary server, ingest of all 2,880 frames and the weather and
traffic, the frame analysis, the conditions, the risk ensemble and the report.
Prints the wall time of each run and its ratio to the 90 s target.
"""

import argparse
import dataclasses
import os
import pathlib
import struct
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np

from corrugation.pipeline import sites
from corrugation.pipeline.vision import scenes, training

SITE = "sapporo-tollgate"
DAY = "2026-01-15"
#: Frames rendered per camera; the day's 1,440 cycle through them.
DISTINCT_FRAMES = 24
TARGET_S = 90.0


def _weather(folder):
    rows = ["observed_at,air_temp_c,snow_depth_cm,snowfall_cm,station"]
    for hour in range(1, 4 * 24 + 1):
        day = 12 + (hour - 1) // 24
        local = (hour - 1) % 24
        fresh = day == 14 and local < 4
        depth = 61 + (4 if (day, local) >= (14, 4) else 0) - (1 if (day, local) >= (15, 12) else 0)
        temp = -1.0 + 0.1 * (local % 3) if day == 15 and 10 <= local <= 16 else -6.0 + 0.1 * (local % 4)
        end = np.datetime64(f"2026-01-{day:02d}T{local:02d}:00") + np.timedelta64(1, "h")
        rows.append(f"{end}:00+09:00,{temp:.1f},{depth},{1 if fresh else 0},Sapporo")
    (folder / "weather.csv").write_text("\n".join(rows) + "\n")


def _traffic(folder):
    rows = ["hour_start,vehicles"]
    for day in range(12, 16):
        for hour in range(24):
            count = (150 if 9 <= hour < 18 else 20) + (hour * 7 + day) % 11
            rows.append(f"2026-01-{day:02d}T{hour:02d}:00:00+09:00,{count}")
    (folder / "traffic.csv").write_text("\n".join(rows) + "\n")


def _with_comment(jpeg, text):
    """The JPEG with a COM segment after its start marker: other bytes, same pixels."""
    body = text.encode()
    return jpeg[:2] + b"\xff\xfe" + struct.pack(">H", len(body) + 2) + body + jpeg[2:]


def _camera(folder, height_m, seed):
    folder.mkdir(parents=True)
    base = scenes.SceneSpec(ripple_wavelength_m=0.5, camera_height_m=height_m)
    encoded = []
    for i in range(DISTINCT_FRAMES):
        hour = 10.0 + 7.0 * i / DISTINCT_FRAMES
        spec = dataclasses.replace(base, hour=hour, seed=seed + i,
                                   ripple_contrast=scenes.ripple_contrast_at(hour, 14.0, 2.0, 0.6))
        image, truth = scenes.render_scene(spec)
        encoded.append(cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes())
    for minute in range(24 * 60):
        stamp = f"{DAY.replace('-', '')}_{minute // 60:02d}{minute % 60:02d}00"
        jpeg = _with_comment(encoded[minute % DISTINCT_FRAMES], stamp)
        (folder / f"{folder.parent.name}_{stamp}.jpg").write_bytes(jpeg)
    return training.truth_calibration(truth)


def build_home(home):
    """The drop folders and calibrated cameras of the benchmark night."""
    drop = home / "drop" / SITE
    for name in ("weather", "traffic"):
        (drop / name).mkdir(parents=True)
    _weather(drop / "weather")
    _traffic(drop / "traffic")
    for camera, height, seed in (("gate-north", 6.0, 0), ("gate-south", 7.5, 100)):
        calibration = _camera(drop / "cameras" / camera / DAY, height, seed)
        sites.write_calibration(home, SITE, camera, calibration)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1,
                        help="timed runs (each in a fresh home; default 1)")
    args = parser.parse_args(argv)
    corrugation = pathlib.Path(sys.executable).with_name("corrugation")
    print(f"one night: 2 cameras x 1,440 frames (1280 x 960, {DISTINCT_FRAMES} distinct"
          f" per camera), {os.cpu_count()} CPUs; target <= {TARGET_S:.0f} s")
    for run in range(args.runs):
        with tempfile.TemporaryDirectory() as folder:
            home = pathlib.Path(folder) / "home"
            started = time.perf_counter()
            build_home(home)
            print(f"  run {run + 1}: drop folders built in {time.perf_counter() - started:.0f} s")
            env = {**os.environ, "PREFECT_HOME": str(home / "prefect"),
                   "PREFECT_SERVER_ANALYTICS_ENABLED": "false"}
            env.pop("PREFECT_API_URL", None)
            started = time.perf_counter()
            done = subprocess.run([str(corrugation), "nightly", "--site", SITE, "--date", DAY,
                                   "--home", str(home)], env=env, capture_output=True,
                                  text=True)
            elapsed = time.perf_counter() - started
            if done.returncode not in (0, 1):
                sys.stderr.write(done.stdout + done.stderr)
                return done.returncode
            print("    " + "\n    ".join(done.stdout.strip().splitlines()))
            print(f"  run {run + 1}: corrugation nightly {elapsed:6.1f} s, ratio to the"
                  f" target {elapsed / TARGET_S:.2f} ({'meets' if elapsed <= TARGET_S else 'misses'}"
                  f" it)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
