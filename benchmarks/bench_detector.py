"""Ripple detector benchmarks: accuracy on held-out frames, speed against JPEG decoding.

Run: ``.venv/bin/python benchmarks/bench_detector.py`` (``make bench-detector``).

Accuracy
    Renders the held-out split of ``corrugation.pipeline.vision.training`` (conditions
    outside the training recipe's ranges, see that module) and runs
    :func:`detect.analyze_frame` with the shipped model, calibrated with each frame's
    exact camera and uncalibrated. Prints precision and recall at the model's
    threshold, ROC AUC, and the median and 90th percentile of the relative
    wavelength error on rippled frames that passed QC (calibrated). Targets: ROC AUC
    >= 0.95 and median wavelength error <= 10 % on calibrated frames. With
    ``../shared/data/images/textures`` present, the real textures' scores are
    printed too (uncalibrated; all should read "no ripples").

Speed
    Writes 1280 x 960 JPEG frames of the default camera, then, in one run and
    alternating, times bare decoding (``cv2.imread`` in colour, full size, on a
    thread pool: OpenCV's decoder releases the GIL) and the detector
    (:func:`detect.analyze_paths`: reduced decode, QC, road views, features, model,
    on the shared process pool, whose workers are kept between calls), both with one
    worker per CPU and OpenCV's own threading off so the pools alone use the cores.
    A warm-up run of each comes first (the pool's start, caches, compiled kernels).
    Prints frames/s of both and their ratio.
    Target: the detector at >= 70 % of decode-only throughput.
"""

import argparse
import concurrent.futures
import dataclasses
import os
import pathlib
import statistics
import sys
import tempfile
import time

import cv2
import numpy as np
from sklearn.metrics import precision_score, recall_score, roc_auc_score

from corrugation.pipeline.vision import detect, presence, scenes, training


def accuracy(n_frames, seed, workers):
    """Held-out accuracy table (printed)."""
    specs = training.scene_specs("heldout", n_frames, seed)
    model = presence.default_model()
    started = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool:
        rows = list(pool.map(_score_frame, specs, chunksize=4))
    print(f"held-out split: {n_frames} frames rendered and analysed in"
          f" {time.perf_counter() - started:.0f} s (model {model.version})")
    print(f"{'mode':<13} {'frames ok':>9} {'precision':>9} {'recall':>7} {'ROC AUC':>8}"
          f" {'median λ err':>13} {'p90 λ err':>10}")
    for mode in ("calibrated", "uncalibrated"):
        ok = [r for r in rows if r[mode]["frame_ok"]]
        truth = np.array([r["present"] for r in ok])
        score = np.array([r[mode]["ripple_score"] for r in ok])
        said = np.array([r[mode]["ripple_present"] for r in ok])
        errors = [abs(r[mode]["wavelength_m"] / r["wavelength_m"] - 1) for r in ok
                  if r["present"] and r[mode]["wavelength_m"] is not None]
        median = f"{100 * np.median(errors):.1f} %" if errors else "-"
        p90 = f"{100 * np.percentile(errors, 90):.1f} %" if errors else "-"
        print(f"{mode:<13} {len(ok):>4}/{len(rows):<4} {precision_score(truth, said):>9.3f}"
              f" {recall_score(truth, said):>7.3f} {roc_auc_score(truth, score):>8.3f}"
              f" {median:>13} {p90:>10}")
    textures = pathlib.Path(__file__).resolve().parents[2] / "shared/data/images/textures"
    if textures.is_dir():
        for path in sorted(textures.glob("*.png")):
            result = detect.analyze_path(path, model=model)
            verdict = ("QC: " + result["reason"] if not result["frame_ok"] else
                       "ripples" if result["ripple_present"] else "no ripples")
            score = result["ripple_score"]
            print(f"  texture {path.name:<11} score"
                  f" {'-' if score is None else f'{score:.3f}':>6}  {verdict}")


def _score_frame(spec):
    image, truth = scenes.render_scene(spec)
    row = {"present": truth.ripple_present, "wavelength_m": truth.ripple_wavelength_m}
    for mode, calibration in (("calibrated", training.truth_calibration(truth)),
                              ("uncalibrated", None)):
        row[mode] = detect.analyze_frame(image, calibration)
    return row


def speed(n_files, repeats, workers):
    """Decode-only versus detector throughput (printed)."""
    cv2.setNumThreads(1)
    base = scenes.SceneSpec(ripple_wavelength_m=0.5, hour=16.0)
    with tempfile.TemporaryDirectory() as folder:
        paths = []
        for i in range(n_files):
            spec = dataclasses.replace(base, seed=i, hour=12.0 + 6.0 * i / n_files,
                                       ripple_wavelength_m=None if i % 3 == 0 else 0.5,
                                       jpeg_quality=None)
            image, truth = scenes.render_scene(spec)
            path = pathlib.Path(folder) / f"frame-{i:03d}.jpg"
            cv2.imwrite(str(path), image, [cv2.IMWRITE_JPEG_QUALITY, 90])
            paths.append(path)
        calibration = training.truth_calibration(truth)
        model = presence.default_model()
        work = paths * repeats

        def decode():
            with concurrent.futures.ThreadPoolExecutor(workers) as pool:
                list(pool.map(lambda p: cv2.imread(str(p), cv2.IMREAD_COLOR), work))

        timings = {"decode": [], "calibrated": [], "uncalibrated": []}
        runs = {"decode": decode,
                "calibrated": lambda: detect.analyze_paths(work, calibration, model=model,
                                                           workers=workers),
                "uncalibrated": lambda: detect.analyze_paths(work, model=model,
                                                             workers=workers)}
        for name in runs:  # warm-up: caches, thread pools, lazy imports
            runs[name]()
        for _ in range(3):
            for name, run in runs.items():
                started = time.perf_counter()
                run()
                timings[name].append(len(work) / (time.perf_counter() - started))
    decode_rate = statistics.median(timings["decode"])
    print(f"speed: {len(paths)} JPEG files of 1280 x 960, {repeats} passes each, {workers}"
          f" workers (decoding: threads; detector: analyze_paths' pool), median of 3"
          f" alternating runs")
    print(f"  decode only (full size, colour) {decode_rate:8.1f} frames/s")
    for name in ("calibrated", "uncalibrated"):
        rate = statistics.median(timings[name])
        print(f"  detector, {name:<12}          {rate:8.1f} frames/s"
              f"   ratio to decode-only {rate / decode_rate:.2f} (target >= 0.70)")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200,
                        help="held-out frames for the accuracy part (default 200)")
    parser.add_argument("--seed", type=int, default=1, help="held-out seed (default 1)")
    parser.add_argument("--files", type=int, default=24,
                        help="JPEG files for the speed part (default 24)")
    parser.add_argument("--repeats", type=int, default=4,
                        help="passes over the files per timing (default 4)")
    parser.add_argument("--skip-accuracy", action="store_true")
    parser.add_argument("--skip-speed", action="store_true")
    args = parser.parse_args(argv)
    workers = os.cpu_count() or 1
    if not args.skip_accuracy:
        accuracy(args.frames, args.seed, workers)
    if not args.skip_speed:
        speed(args.files, args.repeats, workers)
    return 0


if __name__ == "__main__":
    sys.exit(main())
