"""Ripple detector benchmarks: accuracy on held-out families, speed against decoding.

Run: ``.venv/bin/python benchmarks/bench_detector.py`` (``make bench-detector``).

Held-out families
    Renders the training recipe (``--train-frames``, every scene family of
    ``corrugation.pipeline.vision.training.FAMILIES`` in its share) and, from other
    seeds and snow surfaces, ``--family-frames`` evaluation frames of each family.
    Each family is scored by a model fitted on the training windows of all the
    other families (``heldout.leave_one_family_out``: the family is unseen), and by
    the shipped model (or ``--model``). Prints per family and mode the frames
    analysed, precision, recall, the share of smooth frames flagged and ROC AUC
    (within the family; for the look-alike negatives, against the core family's
    rippled frames). Target: ROC AUC >= 0.95 on every held-out family.

First model's split
    Renders the held-out split of the first model (``training.HELDOUT_V1``:
    conditions outside the core's ranges) and runs
    :func:`detect.analyze_frame` with the shipped model, calibrated with each frame's
    exact camera and uncalibrated. Prints precision and recall at the model's
    threshold, ROC AUC, and the median and 90th percentile of the relative
    wavelength error on rippled frames that passed QC (calibrated). Targets: ROC AUC
    >= 0.95 and median wavelength error <= 10 % on calibrated frames. With
    ``../shared/data/images/textures`` present, the real textures' scores are
    printed too (uncalibrated and as a calibrated top view; all should read "no
    ripples").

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
import functools
import os
import pathlib
import statistics
import sys
import tempfile
import time

import cv2
import numpy as np
from sklearn.metrics import precision_score, recall_score, roc_auc_score

from corrugation.pipeline.vision import detect, features, heldout, presence, scenes, training

#: Pixel size of a texture photo read as a calibrated top view [m]: 2.5 cm, so
#: its 512 px span 12.8 m, as the paving negatives are read.
TEXTURE_PIXEL_M = training.PAVING_PIXEL_M


def families(train_frames, family_frames, seed, workers, model):
    """Held-out family tables (printed)."""
    started = time.perf_counter()
    drawn = training.draw_scenes("train", train_frames, 0)
    train = training.labelled_windows([s for _, s in drawn], workers=workers,
                                      families=[f for f, _ in drawn])
    evaluation = {}
    for family in training.FAMILIES:
        specs = training.scene_specs(family, family_frames, seed)
        evaluation[family] = training.labelled_windows(specs, workers=workers,
                                                       paving=False)["frames"]
    print(f"held-out families: {train_frames} training frames (seed 0) and"
          f" {family_frames} frames of each of {len(evaluation)} families (seed {seed})"
          f" rendered and measured in {time.perf_counter() - started:.0f} s")
    left_out = heldout.leave_one_family_out(train, evaluation)
    shipped = heldout.model_family_metrics(model, evaluation)
    for mode in presence.MODES:
        print(f"{mode}: left-out = fitted without the family; model = {model.version}"
              f" (AUC of a family without ripples: against the core's rippled frames)")
        print(f"  {'family':<10} {'frames':>7} | {'left-out: P':>11} {'R':>5} {'flag':>5}"
              f" {'AUC':>6} | {'model: P':>8} {'R':>5} {'flag':>5} {'AUC':>6}")
        for family in evaluation:
            a, b = left_out[family][mode], shipped[family][mode]
            print(f"  {family:<10} {a['analysed']:>3}/{a['frames']:<3} |"
                  f" {_fmt(a['precision']):>11} {_fmt(a['recall']):>5}"
                  f" {_fmt(a['flagged']):>5} {_fmt(a['roc_auc'], 3):>6} |"
                  f" {_fmt(b['precision']):>8} {_fmt(b['recall']):>5}"
                  f" {_fmt(b['flagged']):>5} {_fmt(b['roc_auc'], 3):>6}")
        worst = min((left_out[f][mode]["roc_auc"], f) for f in evaluation
                    if left_out[f][mode]["roc_auc"] is not None)
        print(f"  lowest left-out AUC {worst[0]:.3f} ({worst[1]}; target >= 0.95)")


def _fmt(value, digits=2):
    """A metric, or '-' when undefined."""
    return "-" if value is None else f"{value:.{digits}f}"


def accuracy(n_frames, seed, workers, model):
    """Held-out accuracy table of the first model's split (printed)."""
    specs = training.scene_specs("heldout", n_frames, seed)
    started = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool:
        rows = list(pool.map(functools.partial(_score_frame, model=model), specs,
                             chunksize=4))
    print(f"first model's held-out split: {n_frames} frames rendered and analysed in"
          f" {time.perf_counter() - started:.0f} s (model {model.version})")
    print(f"{'mode':<13} {'frames ok':>9} {'precision':>9} {'recall':>7} {'ROC AUC':>8}"
          f" {'median λ err':>13} {'p90 λ err':>10}")
    for mode in presence.MODES:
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
            image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            top = [model.score(features.ripple_features(
                image, pixel_size_m=TEXTURE_PIXEL_M, band_m=band), "calibrated")
                for band in detect.sub_bands(detect.ROAD_BAND_M)]
            print(f"  texture {path.name:<11} uncalibrated score"
                  f" {'-' if score is None else f'{score:.3f}':>6}  {verdict};"
                  f" as a top view {max(top):.3f}"
                  f" ({'ripples' if max(top) >= model.threshold('calibrated') else 'no ripples'})")


def _score_frame(spec, model):
    image, truth = scenes.render_scene(spec)
    row = {"present": truth.ripple_present, "wavelength_m": truth.ripple_wavelength_m}
    for mode, calibration in (("calibrated", training.truth_calibration(truth)),
                              ("uncalibrated", None)):
        row[mode] = detect.analyze_frame(image, calibration, model=model)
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
                        help="frames of the first model's held-out split (default 200)")
    parser.add_argument("--train-frames", type=int, default=400,
                        help="training frames of the held-out family fits (default 400)")
    parser.add_argument("--family-frames", type=int, default=30,
                        help="evaluation frames per family (default 30)")
    parser.add_argument("--seed", type=int, default=1, help="held-out seed (default 1)")
    parser.add_argument("--model", help="model file to score (default: the shipped one)")
    parser.add_argument("--files", type=int, default=24,
                        help="JPEG files for the speed part (default 24)")
    parser.add_argument("--repeats", type=int, default=4,
                        help="passes over the files per timing (default 4)")
    parser.add_argument("--skip-families", action="store_true")
    parser.add_argument("--skip-accuracy", action="store_true")
    parser.add_argument("--skip-speed", action="store_true")
    args = parser.parse_args(argv)
    workers = os.cpu_count() or 1
    model = presence.load_model(args.model) if args.model else presence.default_model()
    if not args.skip_families:
        families(args.train_frames, args.family_frames, args.seed, workers, model)
    if not args.skip_accuracy:
        accuracy(args.frames, args.seed, workers, model)
    if not args.skip_speed:
        speed(args.files, args.repeats, workers)
    return 0


if __name__ == "__main__":
    sys.exit(main())
