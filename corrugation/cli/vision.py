"""The camera commands: calibrate, detect, ripples, label, train-detector."""

import pathlib
import re
import sys

from corrugation import display
from corrugation.cli import arguments, output
from corrugation.errors import UserError


def cmd_calibrate(args):
    import cv2

    from corrugation.pipeline import paths
    from corrugation.pipeline import sites as site_configs
    from corrugation.pipeline.vision import calibration as calib
    from corrugation.pipeline.vision import decoding
    home, _ = arguments.home_paths(args)
    site = site_configs.get_site(home, args.site)
    image_path = pathlib.Path(args.image)
    try:
        frame, _, _ = decoding.read_image(image_path, cv2.IMREAD_COLOR)
    except ValueError as exc:
        raise UserError(f"--image {image_path}: {exc}") from None
    height, width = frame.shape[:2]
    try:
        marked = calib.calibrate_from_marks(frame, args.points, args.polygon, args.travel)
    except calib.NoTopView as exc:
        raise UserError(f"{exc}; nothing written")
    calibration, view, polygon = (marked.calibration, marked.view,
                                  marked.calibration.road_polygon_px)
    preview_path = pathlib.Path(args.preview) if args.preview else (
        home / "calibration" / f"{site.id}-{paths.file_safe(args.camera)}-preview.png")
    try:
        ok, encoded = cv2.imencode(preview_path.suffix or ".png", marked.preview_bgr)
    except cv2.error:
        ok = False
    if not ok:
        raise UserError(f"--preview {preview_path}: cannot write a {preview_path.suffix!r}"
                        " image; use .png")
    new_camera, source = args.camera not in site.cameras, site.path
    site = site_configs.write_calibration(home, site.id, args.camera, calibration)
    preview_path.parent.mkdir(parents=True, exist_ok=True)
    preview_path.write_bytes(encoded.tobytes())
    (near, far), (left, right) = view.along_range_m, view.across_range_m
    rows, cols = view.image.shape
    print(f"calibrated camera {args.camera} of site {site.id}"
          f"{' (new camera)' if new_camera else ''} in {site.path}"
          f"{f' (a copy of {source})' if site.path != source else ''}")
    print(f"  frame {width}x{height} px, 4 points, polygon of {len(polygon)} vertices,"
          f" travel ({calibration.travel_direction[0]:.3g},"
          f" {calibration.travel_direction[1]:.3g})")
    print(f"  top view: along {near:.2f} to {far:.2f} m, across {left:.2f} to {right:.2f} m"
          f" ({far - near:.1f} x {right - left:.1f} m), {view.pixel_size_m:g} m/px"
          f" ({cols}x{rows} px, {view.mask.mean():.0%} in the road region)")
    print(f"wrote {preview_path}")
    return 0


def _camera_calibration(args, spec, context):
    """The calibration of camera ``spec`` ("SITE:CAMERA"); ``context`` prefixes errors."""
    from corrugation.pipeline import sites

    site_id, _, camera_id = spec.partition(":")
    if not site_id or not camera_id:
        raise UserError(f"{context}: give SITE:CAMERA, e.g. sapporo-tollgate:gate-north")
    home, _ = arguments.home_paths(args)
    return sites.camera_calibration(sites.get_site(home, site_id), camera_id)


def cmd_detect(args):
    from corrugation.pipeline.vision import detect, presence

    calibration = (_camera_calibration(args, args.camera, f"--camera {args.camera!r}")
                   if args.camera else None)
    band = arguments.band(args)
    model = presence.load_model(args.model) if args.model else presence.default_model()
    progress = (display.ProgressReport("detect")
                if len(args.images) >= 20 and not args.json else None)
    results = detect.analyze_paths(args.images, calibration, model=model,
                                   band_m=band, progress=progress)
    keys = ("path", "frame_ok", "reason", "ripple_present", "ripple_score",
            "wavelength_px", "wavelength_m")
    if args.json:
        output.print_json([{key: result[key] for key in keys} for result in results])
        return 0
    rows = []
    for r in results:
        verdict = ("-" if not r["frame_ok"] else "ripples" if r["ripple_present"]
                   else "no ripples")
        rows.append((r["path"], verdict,
                     "-" if r["ripple_score"] is None else f"{r['ripple_score']:.2f}",
                     "-" if r["wavelength_m"] is None or not r["frame_ok"]
                     else f"{r['wavelength_m']:.2f}",
                     "-" if r["wavelength_px"] is None else f"{r['wavelength_px']:.1f}",
                     r["reason"] or ""))
    output.print_table(("path", "verdict", "score", "wavelength_m", "wavelength_px", "reason"),
                 rows)
    return 0


#: Frames of a day from which ``ripples`` reports its progress on stderr.
RIPPLES_PROGRESS_FRAMES = 20


def _local_time(instant, zone):
    """A timeline instant as the site's local clock time, or "-"."""
    return "-" if instant is None else f"{instant.tz_convert(zone):%H:%M %Z}"


#: How ``ripples`` names where its model came from.
MODEL_SOURCES = {"default": "the shipped default model",
                 "site": "this camera's registered site model (view detector_models)",
                 "file": "--model"}


def cmd_ripples(args):
    import shlex

    from corrugation.pipeline import sites as site_configs
    from corrugation.pipeline.vision import presence, site_models, timeline

    home, db = arguments.home_paths(args)
    site = site_configs.get_site(home, args.site)
    # As ingest: a site that lists cameras takes only those; one that lists none
    # (a fresh ``sites add``) takes a safe camera id its photos were ingested under.
    camera = site_configs.check_camera(site, args.camera)
    history = "".join(f" --{flag} {shlex.quote(value)}"
                      for flag, value in (("home", args.home), ("db", args.db)) if value)
    ingest_hint = (f"corrugation ingest photos DIR --site {site.id} --camera "
                   f"{shlex.quote(camera)}{history}")
    if not db.is_file():
        raise UserError(f"no history at {db} yet: ingest the camera's frames first "
                        f"({ingest_hint})")
    if args.model:
        model, chosen = presence.load_model(args.model), {
            "source": "file", "file": str(pathlib.Path(args.model).resolve())}
    else:
        model, chosen = site_models.camera_model(db, site.id, camera)
    calibration = site.calibrations.get(camera)
    report = None if args.json else display.ProgressReport("ripples", unit="frames")

    def progress(done, total):
        if report is not None and total >= RIPPLES_PROGRESS_FRAMES:
            report(done, total)

    summary = timeline.analyze_camera_day(
        db, site.id, camera, args.date, timezone=site.timezone, calibration=calibration,
        model=model, evidence_dir=args.evidence_dir, progress=progress,
        wavelength_band_m=timeline.plausible_wavelength_band_m(site),
        model_file=chosen["file"])
    summary["model_source"] = chosen["source"]
    if args.json:
        output.print_json(summary)
        return 0
    zone = site.timezone
    day = summary["local_date"].isoformat()
    print(f"{site.id} camera {camera}, {day} ({summary['timezone']} local day): "
          + ("calibrated analysis (wavelengths in m)" if summary["calibrated"] else
             "uncalibrated analysis (wavelengths in px; calibrate the camera for metres"
             " with corrugation calibrate)"))
    if not summary["frames"]:
        print(f"  no frames of camera {camera} on {day} in {db}: ingest them first:")
        print(f"  {ingest_hint}")
        return 0
    onset = _local_time(summary["onset_at"], zone)
    if summary["onset_status"] == "doubtful":
        onset = (f"none: doubtful, a candidate at "
                 f"{_local_time(summary['candidate_onset_at'], zone)}")
    elif summary["onset_at"] is None:
        onset = "none (no sustained ripple presence)"
    elif summary["present_from_start"]:
        onset += " (ripples already at the day's first usable frame)"
    growth = _local_time(summary["growth_stop_at"], zone)
    if summary["growth_stop_at"] is None and summary["onset_at"] is not None:
        growth = "not reached (the score was still rising at the last frame)"
    peak = ("-" if summary["peak_at"] is None else
            f"{_local_time(summary['peak_at'], zone)}, smoothed score "
            f"{summary['max_score']:.2f}")
    unit = "m" if summary["calibrated"] else "px"
    wavelength = summary[f"wavelength_{unit}"]
    rows = [("frames", f"{summary['frames']} ({summary['frames_ok']} passed QC, "
                       f"{summary['frames_present']} with ripples)"),
            ("onset", onset), ("why", summary["onset_note"]),
            ("growth stop", growth), ("peak", peak),
            ("wavelength", "- (no frame with ripples)" if wavelength is None
             else f"{wavelength:.2f} {unit}" if unit == "m" else f"{wavelength:.1f} px"),
            ("model", f"{summary['model_version']} ({MODEL_SOURCES[chosen['source']]})")]
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")
    roles = {item["image"]: " + ".join(item["roles"]).replace("_", " ")
             for item in summary["evidence"]}
    print("evidence frames:" if summary["evidence_paths"] else "evidence frames: none")
    for path in summary["evidence_paths"]:
        print(f"  {path} ({roles.get(path, '')})")
    sql_camera = camera.replace("'", "''")
    where = f"site_id = '{site.id}' AND camera_id = '{sql_camera}' AND local_date = '{day}'"
    print("per-frame results and the day row are in the history:")
    print(f"  corrugation query \"SELECT captured_at, ripple_score, score_smooth, "
          f"ripple_present FROM ripple_timeline WHERE {where} ORDER BY captured_at\""
          f"{history}")
    print(f"  corrugation query \"SELECT * FROM ripple_days WHERE {where}\"{history}")
    return 0


#: Port of the labelling page unless --port says otherwise.
LABEL_PORT = 8741


def cmd_label(args):
    import datetime
    import getpass
    import socket

    from corrugation.pipeline import label_page, store
    from corrugation.pipeline import sites as site_configs
    from corrugation.pipeline.ingest import records

    home, db = arguments.home_paths(args)
    site = site_configs.get_site(home, args.site)
    if args.camera and site.cameras and args.camera not in site.cameras:
        raise UserError(f"site {site.id} has no camera {args.camera!r} "
                        f"(cameras: {', '.join(site.cameras)})")
    if args.date and (args.start or args.end):
        raise UserError("give --date or --start and --end, not both")
    if bool(args.start) != bool(args.end):
        raise UserError("--start and --end go together")
    if args.start:
        records.check_period(args.start, args.end, ("--start", "--end"), UserError)
    if not 0 < args.port < 65536:
        raise UserError(f"--port {args.port}: give 1 to 65535")
    if not db.is_file():
        raise UserError(f"no history at {db} yet: ingest the site's frames first "
                        f"(corrugation ingest photos DIR --site {site.id} --camera CAM)")
    with store.writer(db):  # the label tables exist before the page reads them
        pass
    if args.start:
        days = [args.start + datetime.timedelta(days=i)
                for i in range((args.end - args.start).days + 1)]
    elif args.date:
        days = [args.date]
    else:
        with store.reader(db) as con:
            newest = con.execute(
                "SELECT max(captured_at) FROM photos WHERE site_id = ? AND (? IS NULL OR "
                "camera_id = ?)", [site.id, args.camera, args.camera]).fetchone()[0]
        if newest is None:
            raise UserError(f"site {site.id} has no catalogued frames"
                            + (f" of camera {args.camera}" if args.camera else "")
                            + ": ingest them first (corrugation ingest photos ...)")
        days = [newest.astimezone(site.zone).date()]
    labeller = args.labeller or getpass.getuser() or "operator"
    # The socket is bound here, so that a port in use is one line and an exit code,
    # and uvicorn serves on exactly this socket.
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        listener.bind((label_page.HOST, args.port))
    except OSError as exc:
        listener.close()
        raise UserError(f"port {args.port} on {label_page.HOST} is in use "
                        f"({exc.strerror}): give another with --port") from None
    listener.listen(64)
    import uvicorn
    app = label_page.create_app(db, site, days, camera_id=args.camera, labeller=labeller)
    span = days[0].isoformat() + (f" to {days[-1].isoformat()}" if len(days) > 1 else "")
    print(f"labelling page of {site.id}, {span}: http://{label_page.HOST}:{args.port}/ "
          f"(labeller {labeller}; Ctrl+C stops it)", flush=True)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False,
                                           lifespan="off"))
    try:
        server.run(sockets=[listener])
    except KeyboardInterrupt:  # uvicorn shuts down, then raises Ctrl+C on: done
        pass
    print("labelling page stopped; every confirmed mark is in the history "
          "(view frame_labels)", flush=True)
    return 0


def cmd_train_detector(args):
    import datetime
    import hashlib

    from corrugation.pipeline.vision import classifier, presence, training

    if args.site:
        return _train_site_detector(args)
    if args.camera or args.synthetic_weight is not None:
        raise UserError("--camera and --synthetic-weight need --site (a site's model "
                        "trains on its frame labels)")
    if args.out is None:
        raise UserError("give --out PATH (the model file to write), or --site SITE to "
                        "train and register a site's own model")
    args.frames = TRAIN_FRAMES if args.frames is None else args.frames
    if args.frames < 0:
        raise UserError(f"--frames {args.frames}: give 0 or more")
    if args.frames == 0 and not args.labels:
        raise UserError("--frames 0 needs --labels: there would be nothing to train on")
    # The labels are checked before anything long runs.
    photos = _labelled_photos(args) if args.labels else []
    samples = {"calibrated": ([], []), "uncalibrated": ([], [])}
    recipe = {}
    if args.frames:
        specs = training.scene_specs("train", args.frames, args.seed)
        print(f"rendering and measuring {len(specs)} synthetic frames (split 'train',"
              f" seed {args.seed})", file=sys.stderr)
        labelled = training.labelled_windows(specs, workers=args.workers,
                                             progress=display.ProgressReport("train-detector",
                                                                             "frames"),
                                             paving_seed=args.seed)
        samples = labelled["samples"]
        recipe = training.recipe("train", args.frames, args.seed)
    if photos:
        print(f"measuring {len(photos)} labelled photos from {args.labels}", file=sys.stderr)
        measured = training.photo_windows(photos, workers=args.workers,
                                          progress=display.ProgressReport("labelled photos",
                                                                          "frames"))
        for path, reason in measured["skipped"]:
            output.warn(f"{path}: skipped: {reason}")
        for mode, (features, labels) in measured["samples"].items():
            samples[mode][0].extend(features)
            samples[mode][1].extend(labels)
        recipe = {"synthetic": recipe or None, "labelled_photos": {
            "file": str(args.labels), "photos": len(photos),
            "skipped": len(measured["skipped"]),
            "sha256": hashlib.sha256(pathlib.Path(args.labels).read_bytes()).hexdigest()}}
    version = args.version or datetime.date.today().isoformat()
    model = classifier.fit_presence_model(samples, version=version, recipe=recipe,
                                          regularisation=args.regularisation)
    presence.save_model(model, args.out)
    print(f"wrote {args.out} (version {version})")
    for mode, m in model.metadata["metrics"].items():
        print(f"  {mode}: {m['samples']} windows ({m['rippled']} rippled),"
              f" cross-validated ROC AUC {m['cv_roc_auc']:.3f},"
              f" accuracy {m['cv_accuracy']:.3f}")
    return 0


#: Rendered frames of train-detector: for the shipped model, and mixed into a site's.
TRAIN_FRAMES = 400


SITE_TRAIN_FRAMES = 200


def _train_site_detector(args):
    """train-detector --site: fit, cross-validate and register a site's own model."""
    from corrugation.pipeline import sites as site_configs
    from corrugation.pipeline.vision import site_models

    home, db = arguments.home_paths(args)
    site = site_configs.get_site(home, args.site)
    if args.out is not None:
        raise UserError("--out does not go with --site: a site's model is written to "
                        f"{home / site_models.MODELS_FOLDER} and registered in the "
                        "history (view detector_models)")
    if args.camera and site.cameras and args.camera not in site.cameras:
        raise UserError(f"site {site.id} has no camera {args.camera!r} "
                        f"(cameras: {', '.join(site.cameras)})")
    frames = SITE_TRAIN_FRAMES if args.frames is None else args.frames
    if frames < 0:
        raise UserError(f"--frames {frames}: give 0 or more")
    weight = (site_models.SYNTHETIC_WEIGHT if args.synthetic_weight is None
              else args.synthetic_weight)
    if weight < 0:
        raise UserError(f"--synthetic-weight {weight:g}: give 0 or more")
    if not db.is_file():
        raise UserError(f"no history at {db} yet: ingest and label the site's frames "
                        f"first (corrugation label --site {site.id})")
    extra = _labelled_photos(args) if args.labels else []
    reporters = {}

    def progress(label, done, total):
        reporters.setdefault(
            label, display.ProgressReport(f"train-detector: {label}", "frames"))(done, total)

    try:
        trained = site_models.train_site_model(
            db, site, args.camera, synthetic_frames=frames, seed=args.seed,
            synthetic_weight=weight, extra_photos=extra,
            regularisation=args.regularisation, workers=args.workers, progress=progress)
    except site_models.NotEnoughLabels as exc:
        raise UserError(str(exc)) from None
    for path, reason in trained["skipped"]:
        output.warn(f"{path}: skipped: {reason}")
    row = site_models.register_model(db, home, site.id, args.camera, trained)
    metrics = trained["metrics"]
    print(f"registered {row['model_version']} (view detector_models): {row['file']}")
    print(f"  trained on {metrics['labelled_frames']} labelled frames of "
          f"{metrics['days']} days ({metrics['rippled_frames']} with ripples), "
          f"{frames} rendered frames at weight {weight:g}"
          + (f", {len(extra)} photos from {args.labels}" if extra else ""))
    print(f"  {metrics['cv_folds']}-fold cross-validation grouped by local day, on the "
          f"same labelled frames:")
    rows = []
    for name, key in (("site model", "site_model"), ("default model", "default_model")):
        m = metrics[key]
        rows.append((name, f"{m['roc_auc']:.3f}",
                     "-" if m["precision"] is None else f"{m['precision']:.3f}",
                     f"{m['recall']:.3f}",
                     "-" if m["wavelength_error_median"] is None
                     else f"{m['wavelength_error_median']:.1%} ({m['wavelength_frames']})"))
    output.print_table(("model", "roc_auc", "precision", "recall", "wavelength_error"), rows)
    cameras = [args.camera] if args.camera else list(site.cameras) or ["every camera"]
    if row["cv_roc_auc"] > row["default_roc_auc"]:
        print(f"  it beats the default: the nightly flow and ripples use it for "
              f"{', '.join(cameras)}" + ("" if args.camera else
                                         " (unless a camera has its own better model)"))
    else:
        print("  it does not beat the default's ROC AUC: the default model stays in use")
    return 0


def _labelled_photos(args):
    """(path, label, calibration) rows of a --labels CSV (path,ripple_present[,camera])."""
    import csv

    from corrugation.pipeline import inputs
    from corrugation.pipeline.conditions_calibration import (FALSE_WORDS, TRUE_WORDS,
                                                             parse_ripples)

    labels_path = inputs.regular_file(args.labels, max_bytes=inputs.MAX_LABELS_BYTES,
                                      label=f"--labels {args.labels}")
    try:
        text = labels_path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"--labels {labels_path}: cannot read: {exc}")
    reader = csv.DictReader(text.splitlines())
    try:
        missing = {"path", "ripple_present"} - set(reader.fieldnames or ())
        rows = list(reader)
    except csv.Error as exc:  # a field over the csv module's limit, a NUL
        raise UserError(f"--labels {labels_path}, line {reader.line_num}: {exc}") from None
    if missing:
        raise UserError(f"--labels {labels_path}: needs the columns path, ripple_present"
                        f" (and optionally camera as SITE:CAM); missing {sorted(missing)}")
    calibrations = {}
    photos = []
    for line, row in enumerate(rows, start=2):
        label = parse_ripples(row["ripple_present"] or "")
        if label is None:
            raise UserError(f"--labels {labels_path}, line {line}: ripple_present"
                            f" {row['ripple_present']!r} is not one of "
                            f"{', '.join(TRUE_WORDS + FALSE_WORDS)}")
        camera = (row.get("camera") or "").strip()
        if camera and camera not in calibrations:
            calibrations[camera] = _camera_calibration(
                args, camera, f"--labels {labels_path}, line {line}: camera {camera!r}")
        path = pathlib.Path(row["path"])
        photos.append((path if path.is_absolute() else labels_path.parent / path, label,
                       calibrations.get(camera)))
    if not photos:
        raise UserError(f"--labels {labels_path}: no rows")
    return photos


def register(sub):
    """The vision commands on the CLI's subparsers."""
    cal = sub.add_parser(
        "calibrate", help="calibrate a camera: road region, marks, travel direction",
        description="Write a camera's calibration into its site file: four image "
        "points with their road-plane coordinates (a homography to a metric top view), "
        "the road region and the travel direction. A shipped site is copied to "
        "HOME/sites first. Saves a preview: the frame with the calibration drawn beside "
        "the rectified road.")
    cal.add_argument("--site", required=True, help="site id (see corrugation sites)")
    cal.add_argument("--camera", required=True,
                     help="camera id; a camera the site does not list yet is added")
    cal.add_argument("--image", required=True, metavar="FRAME",
                     help="a frame of the camera: its size is the calibration's, and "
                     "the preview is drawn on it")
    cal.add_argument("--points", required=True, nargs=4, metavar="U,V,X,Y",
                     type=arguments.numbers(4, "u,v,x,y"),
                     help="four marks: image column,row [px] and road x,y [m], e.g. "
                     "412,655,-3.5,10 (road x, y in any planar frame in metres)")
    cal.add_argument("--polygon", nargs="+", metavar="U,V", type=arguments.numbers(2, "u,v"),
                     help="road region to analyse, at least 3 image column,row [px] "
                     "(default: the convex hull of the four points)")
    cal.add_argument("--travel", metavar="DX,DY", type=arguments.numbers(2, "dx,dy"),
                     default=(0.0, 1.0),
                     help="travel direction in road coordinates (default 0,1: along +y)")
    cal.add_argument("--preview", metavar="PATH",
                     help="preview PNG (default HOME/calibration/SITE-CAMERA-preview.png)")
    arguments.home_arguments(cal)
    # Values like -1,0 or -12.5,300,-3,6 are numbers, not options (argparse only
    # knows single negative numbers; the attribute is private but long-standing).
    cal._negative_number_matcher = re.compile(r"^-\d*\.?\d+(,-?\d*\.?\d+)*$")
    cal.set_defaults(handler=cmd_calibrate)

    det = sub.add_parser(
        "detect", help="detect ripples on photos of a road",
        description="Frame QC, ripple presence, score and wavelength of each image. "
        "Without --camera the default road region (the lower central part of the "
        "frame) is analysed in perspective-tolerant windows and wavelengths are in "
        "pixels only; with a calibrated camera the metric top view is analysed and "
        "wavelengths are also in metres. Unreadable files get frame_ok false.")
    det.add_argument("images", nargs="+", metavar="IMAGE", help="image files")
    det.add_argument("--camera", metavar="SITE:CAM",
                     help="a calibrated camera (see corrugation calibrate)")
    det.add_argument("--json", action="store_true",
                     help="print a JSON list, one object per image in input order")
    det.add_argument("--band", nargs=2, type=arguments.finite, default=(0.2, 1.5),
                     metavar=("MIN_M", "MAX_M"),
                     help="corrugation band [m] for calibrated cameras (default 0.2 1.5)")
    det.add_argument("--model", metavar="PATH",
                     help="presence model file (default: the shipped one)")
    arguments.home_arguments(det)
    det.set_defaults(handler=cmd_detect)

    rip = sub.add_parser(
        "ripples", help="a camera's day of ripple detections from the history",
        description="Run the ripple detector on one camera's frames of one local day "
        "(from the history's photos view), find the onset, growth stop and peak, draw "
        "the evidence frames, and store the per-frame rows (view ripple_timeline) and "
        "the day row (view ripple_days); re-running a day replaces its rows. A "
        "calibrated camera gives wavelengths in metres, otherwise in pixels.")
    rip.add_argument("--site", required=True, help="site id (see corrugation sites)")
    rip.add_argument("--camera", required=True, help="camera id of the site")
    rip.add_argument("--date", required=True, type=arguments.date, metavar="YYYY-MM-DD",
                     help="the site's local date")
    rip.add_argument("--evidence-dir", metavar="DIR",
                     help="where the evidence JPEGs go (default: beside the database, "
                     "evidence/SITE/CAMERA/DATE)")
    rip.add_argument("--model", metavar="PATH",
                     help="presence model file (default: the shipped one)")
    rip.add_argument("--json", action="store_true", help="print one JSON object")
    arguments.home_arguments(rip)
    rip.set_defaults(handler=cmd_ripples)

    lab = sub.add_parser(
        "label", help="label a site's own frames in a local web page",
        description="Serve a labelling page on 127.0.0.1: the catalogued frames of the "
        "chosen days with the detector's score, wavelength and frame-QC reason, the "
        "least sure first, and the day's ripple timeline; mark each as ripples, no "
        "ripples or unusable with a click or a key. Each mark is saved at once in the "
        "history (view frame_labels); train-detector --site trains on them.")
    lab.add_argument("--site", required=True, help="site id (see corrugation sites)")
    lab.add_argument("--camera", help="only this camera (default: every camera)")
    lab.add_argument("--date", type=arguments.date, metavar="YYYY-MM-DD",
                     help="the local day (default: the newest day with frames)")
    lab.add_argument("--start", type=arguments.date, metavar="YYYY-MM-DD", help="first local day")
    lab.add_argument("--end", type=arguments.date, metavar="YYYY-MM-DD",
                     help="last local day (inclusive)")
    lab.add_argument("--port", type=int, default=LABEL_PORT,
                     help=f"port on 127.0.0.1 (default {LABEL_PORT})")
    lab.add_argument("--labeller", help="who labels (default: the user name)")
    arguments.home_arguments(lab)
    lab.set_defaults(handler=cmd_label)

    trn = sub.add_parser(
        "train-detector", help="fit the ripple-presence model on rendered or own frames",
        description="Render the training recipe's labelled synthetic frames "
        "(corrugation.pipeline.vision.training, split 'train'), measure their road "
        "windows and fit the presence model; writes a JSON model file with the "
        "recipe and the cross-validated metrics. With --site: train on the site's "
        "labelled frames (corrugation label) plus the weighted recipe, cross-validate "
        "by local day against the default model, and register the model in the "
        "history (view detector_models); the nightly flow and ripples then use it "
        "where it beats the default.")
    trn.add_argument("--out", metavar="PATH",
                     help="model file to write (required without --site)")
    trn.add_argument("--site", help="train a site's own model on its frame labels")
    trn.add_argument("--camera", help="with --site: this camera's labels only (default: "
                     "every camera of the site, one site-wide model)")
    trn.add_argument("--frames", type=int, default=None,
                     help=f"synthetic frames to render (default {TRAIN_FRAMES}, with "
                     f"--site {SITE_TRAIN_FRAMES}; 0 with --labels or --site: train on "
                     "the labelled frames only)")
    trn.add_argument("--synthetic-weight", type=arguments.finite, metavar="W",
                     help="with --site: total weight of the rendered frames against the "
                     "labelled ones (default 0.5, site_models.SYNTHETIC_WEIGHT)")
    trn.add_argument("--seed", type=int, default=0, help="seed of the recipe (default 0)")
    trn.add_argument("--version", help="version written to the file (default: today)")
    trn.add_argument("--regularisation", type=arguments.finite, default=1.0,
                     help="inverse L2 strength C of the logistic regression (default 1)")
    trn.add_argument("--labels", metavar="CSV",
                     help="labelled photos to train on as well: columns path, "
                     "ripple_present (true/false) and optionally camera (SITE:CAM, a "
                     "calibrated camera); paths relative to the CSV")
    trn.add_argument("--workers", type=int, help="processes (default: all CPUs)")
    arguments.home_arguments(trn)
    trn.set_defaults(handler=cmd_train_detector)
