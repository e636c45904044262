"""Synthetic frame renderer and sample-season benchmarks.

Run: ``.venv/bin/python benchmarks/bench_render.py [--season]``.

Frames
    Renders a day of the sample season's ``gate-north`` camera (frames every 20
    minutes from 08:00, ripples growing from noon, 0-2 vehicles) with
    :func:`scenes.render_scene` on one core (OpenCV and BLAS single-threaded), at
    1280 x 960 and 960 x 720, after a warm-up of each size (the camera's caches,
    compiled kernels). Prints the mean and median CPU time per frame (CPU time, not
    wall time: the machine is shared). Target: <= 0.12 s per frame at the demo's size
    (:data:`sample_season.IMAGE_SIZE_PX`).

Season (``--season``)
    Times :func:`sample_season.generate_season` of the whole fortnight on two worker
    processes into a temporary folder, wall clock, and prints the frame count.
    Target: <= 90 s.
"""

import argparse
import dataclasses
import statistics
import tempfile
import time

import cv2
import threadpoolctl

from corrugation import sample_season
from corrugation.pipeline.vision import scenes

#: Frame sizes timed [px].
SIZES_PX = ((1280, 960), (960, 720))
#: The timed day: first frame [h], frames, spacing [h], ripple onset [h].
FIRST_HOUR, FRAMES, SPACING_H, ONSET_HOUR = 8.0, 24, 1 / 3, 12.0
#: Vehicles in view cycle through 0 .. VEHICLE_CYCLE - 1 [-].
VEHICLE_CYCLE = 3
#: Frames of the season's workers.
SEASON_WORKERS = 2


def day_specs(size):
    """The timed frames of one camera at a frame size."""
    base = dataclasses.replace(sample_season.camera_spec("gate-north"),
                               image_width_px=size[0], image_height_px=size[1],
                               day_of_year=sample_season.DEFAULT_START.timetuple().tm_yday,
                               ripple_wavelength_m=0.5)
    hours = [FIRST_HOUR + i * SPACING_H for i in range(FRAMES)]
    return [dataclasses.replace(
        base, hour=hour, seed=i, vehicle_count=i % VEHICLE_CYCLE,
        ripple_contrast=scenes.ripple_contrast_at(hour, ONSET_HOUR,
                                                  sample_season.RIPPLE_GROWTH_HOURS,
                                                  sample_season.RIPPLE_FINAL_CONTRAST))
        for i, hour in enumerate(hours)]


def time_frames(size):
    """CPU seconds per frame of :func:`day_specs`, after a warm-up."""
    specs = day_specs(size)
    for spec in (specs[0], specs[-1]):   # without and with ripples
        scenes.render_scene(spec)
    times = []
    for spec in specs:
        start = time.process_time()
        scenes.render_scene(spec)
        times.append(time.process_time() - start)
    return times


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--season", action="store_true",
                        help="also time the generation of the whole fortnight")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    with threadpoolctl.threadpool_limits(1):
        for size in SIZES_PX:
            times = time_frames(size)
            print(f"render_scene {size[0]}x{size[1]}: mean {statistics.mean(times):.3f} s, "
                  f"median {statistics.median(times):.3f} s per frame (CPU, one core)")
    if args.season:
        with tempfile.TemporaryDirectory() as root:
            start = time.perf_counter()
            season = sample_season.generate_season(root, workers=SEASON_WORKERS)
            elapsed = time.perf_counter() - start
        print(f"generate_season: {season.frame_count} frames of "
              f"{sample_season.IMAGE_SIZE_PX[0]}x{sample_season.IMAGE_SIZE_PX[1]} in "
              f"{elapsed:.1f} s on {SEASON_WORKERS} workers")


if __name__ == "__main__":
    main()
