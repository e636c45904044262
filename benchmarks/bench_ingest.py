"""Speed of ingest into the DuckDB history, measured side by side in one run.

Run with ``make bench-ingest`` (or ``.venv/bin/python benchmarks/bench_ingest.py``);
needs ``../shared/data``. Prints, for this machine, now:

* rows per second from CSV into DuckDB (read, QC and load, in a fresh database)
  for the largest shared files, against the target of 200,000 rows/s;
* photos per second for cataloguing with hashing (walk, SHA-256, EXIF, load) of
  1,000 generated JPEGs of about 300 KB, against the target of 1,000 photos/s.

Each figure is the median of five runs, each into a new (created and migrated)
database; rows are the file's data lines.
"""

import io
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np
from PIL import Image

from corrugation.pipeline import sites, store
from corrugation.pipeline.ingest.load import ingest_path

SHARED = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data"
FILES = [  # (kind, path under shared/data, site)
    ("traffic", "traffic/Metro_Interstate_Traffic_Volume.csv", "bench-minneapolis"),
    ("weather", "weather/jma_sukayu/sukayu_historical_obs_daily.csv", "sapporo-tollgate"),
    ("weather", "weather/jma_obsdl/standard.csv", "sapporo-tollgate"),
    ("weather", "weather/ghcn_daily/USW00014922_MSP_2014_long.csv", "bench-minneapolis"),
]
#: Runs per figure; the median is printed (this machine is shared and noisy).
REPEATS = 5
PHOTOS = 1000
PHOTO_BYTES = 300_000


def timed_ingest(home, kind, path, site_id, **kwargs):
    known = sites.list_sites(home)
    times, report = [], None
    for attempt in range(REPEATS):
        # A nightly run loads into an existing history: create and migrate it first.
        db = home / f"bench-{attempt}-{time.monotonic_ns()}.duckdb"
        with store.writer(db):
            pass
        start = time.perf_counter()
        report = ingest_path(db, kind, path, known[site_id], known, **kwargs)
        times.append(time.perf_counter() - start)
        db.unlink()
    return statistics.median(times), report


def data_lines(path):
    """Non-blank lines after the header (the JMA export's header is 5-7 lines, but
    its few header lines do not move the rate)."""
    with open(path, "rb") as handle:
        return sum(1 for line in handle if line.strip()) - 1


def make_photos(folder, count, size):
    """JPEGs of about ``size`` bytes with EXIF DateTimeOriginal, like a camera's."""
    rng = np.random.default_rng(0)
    side = 505
    pixels = rng.integers(0, 256, (side, side, 3), dtype=np.uint8)
    exif = Image.Exif()
    exif.get_ifd(0x8769)[36867] = "2016:01:19 17:00:00"
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, "JPEG", quality=95, exif=exif)
    body = buffer.getvalue()
    for i in range(count):
        # Distinct content per frame (a comment segment), so no two hash alike.
        data = body[:2] + b"\xff\xfe\x00\x10" + f"frame{i:09d}".encode()[:14] + body[2:]
        (folder / f"IMG_{i:05d}.jpg").write_bytes(data)
    return len(body)


def main():
    if not SHARED.is_dir():
        sys.exit(f"needs the shared data at {SHARED}")
    with tempfile.TemporaryDirectory() as tmp:
        home = pathlib.Path(tmp)
        sites.add_site(home, "bench-minneapolis", "America/Chicago")
        print(f"CSV into DuckDB (read, QC, load; median of {REPEATS} into a new database)")
        print(f"  {'file':<44} {'rows':>7} {'seconds':>8} {'rows/s':>9}")
        rates = {}
        for kind, relative, site_id in FILES:
            seconds, report = timed_ingest(home, kind, SHARED / relative, site_id)
            rows = data_lines(SHARED / relative)
            rates[rows] = rows / seconds
            print(f"  {relative.split('/')[-1]:<44} {rows:>7} {seconds:>8.3f} "
                  f"{rows / seconds:>9.0f}")
        tiny = home / "one-row.csv"
        tiny.write_text("observed_at,air_temp_c\n2016-01-19T00:00Z,-1\n")
        fixed, _ = timed_ingest(home, "weather", tiny, "sapporo-tollgate")
        largest = rates[max(rates)]
        verdict = "meets" if largest >= 200_000 else "MISSES"
        print(f"  largest file {largest:,.0f} rows/s: {verdict} the target "
              f"(>= 200,000 rows/s)")
        print(f"  fixed cost of one input (a one-row file: open, migrate check, "
              f"commit, close): {fixed * 1e3:.0f} ms, which is most of a small file's time")

        frames = home / "frames"
        frames.mkdir()
        size = make_photos(frames, PHOTOS, PHOTO_BYTES)
        seconds, report = timed_ingest(home, "photos", frames, "sapporo-tollgate",
                                       camera_id="gate-north")
        rate = report.accepted / seconds
        verdict = "meets" if rate >= 1000 else "MISSES"
        print(f"Photo catalogue: {report.accepted} JPEGs of {size / 1000:.0f} KB, "
              f"{seconds:.3f} s, {rate:,.0f} photos/s: {verdict} the target "
              f"(>= 1,000 photos/s)")


if __name__ == "__main__":
    main()
