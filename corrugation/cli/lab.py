"""The lab commands: simulate, rig, reproduce, analyze-profile."""

import math
import pathlib

import numpy as np

from corrugation import display, errors
from corrugation.cli import arguments, output
from corrugation.errors import UserError
from corrugation.model.profile import WAVELENGTH_BAND_M


#: Depth of the rig's sand bed [m] (paper: "a 5-cm thick roadbed layer"); a record
#: whose heights span more than twice that is almost surely in the wrong unit.
RIG_BED_DEPTH_M = 0.05


#: Crest-to-trough of a road profile, long waves removed, above which its heights are
#: almost surely in the wrong unit [m]: washboard crests are centimetres high (the
#: risk's hazard height is 1 cm, the wheel rig's largest crest-to-trough 3.9 cm in
#: the validation series); 20 cm is five times the largest.
ROAD_RIPPLE_MAX_M = 0.2


#: ``reproduce``'s budget of seeds per point: 28 points x 1,000 seeds are 28,000
#: runs of the paper's 72,000 steps, a few minutes on 2 cores (the paper used 5).
REPRODUCE_MAX_SEEDS = 1_000


def _print_rows(rows):
    """(name, value) rows, names aligned, indented under a title."""
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")


def _print_summary(title, summary):
    print(title)
    rows = [
        ("wave number (spectral peak)", f"{summary['wave_number']}"),
        ("wave number (crossings)", f"{summary['wave_number_crossings']}"),
        ("wavelength", f"{summary['wavelength_m'] * 100:.2f} cm"
         if math.isfinite(summary["wavelength_m"]) else "-"),
        ("peak-to-peak", f"{summary['peak_to_peak_m'] * 1e3:.2f} mm"),
        ("rms, last revolution", f"{summary['rms_m'] * 1e3:.2f} mm"),
        ("revolutions", f"{summary['revolutions']}"),
        ("transient", (f"{summary['transient_revolutions']} revolutions"
                       + (f" ({summary['transient_s']:.0f} s)"
                          if summary.get("transient_s") is not None else ""))
         if summary["transient_revolutions"] else "-"),
        ("pattern drift", f"{summary['drift_direction']} "
         f"({summary['drift_m_per_revolution'] * 1e3:+.1f} mm per revolution)"),
    ]
    if "impacts_per_revolution" in summary:
        rows.append(("impacts, last revolution", f"{summary['impacts_per_revolution']}"))
    if "volume_drift_m2" in summary:
        rows.append(("sand volume drift", f"{summary['volume_drift_m2']:.2e} m^2"))
    _print_rows(rows)
    if not summary["has_ripples"]:
        print("  no ripples: the final surface stays within 0.1 mm")


def cmd_simulate(args):
    from corrugation.model.track import simulate
    params = arguments.track_parameters(args, rpm=args.rpm, duration_s=args.duration, dt_s=args.dt,
                         seed=args.seed)
    result = simulate(params)
    if args.json:
        output.print_json(result.to_dict())
        return 0
    _print_summary(f"Lab track: {params.rpm:g} rpm ({params.track_speed_m_s:.3f} m/s), "
                   f"f = {params.natural_frequency_hz:.2f} Hz "
                   f"(k = {params.spring_n_per_m:.3g} N/m, M = {params.mass_kg:g} kg), "
                   f"{params.duration_s:g} s", result.summary)
    return 0


#: Largest rig run the command accepts: passes [-] and bed cells [-] (a run of the
#: shared series' 80 passes over 2,230 cells takes under a second; these bound one
#: run to about a minute).
RIG_MAX_PASSES = 5000


RIG_MAX_CELLS = 200_000


def cmd_rig(args):
    from corrugation.model import rig
    if args.passes < 1:
        raise UserError(f"--passes must be >= 1, not {args.passes}")
    errors.check_budget("--passes", args.passes, RIG_MAX_PASSES, "passes",
                        "about a minute of one core")
    for flag in ("speed_m_s", "wheel_mass_kg", "track_length_m", "wheel_radius_m",
                 "wheel_width_m"):
        if not getattr(args, flag) > 0:
            raise UserError(f"--{flag.replace('_', '-')} must be > 0, not "
                            f"{getattr(args, flag):g}")
    params = rig.RigParameters(
        speed_m_s=args.speed_m_s, wheel_mass_kg=args.wheel_mass_kg,
        bed_density_kg_m3=args.bed_density_kg_m3, track_length_m=args.track_length_m,
        passes=args.passes, seed=args.seed, wheel_radius_m=args.wheel_radius_m,
        wheel_width_m=args.wheel_width_m)
    errors.check_budget(f"a {args.track_length_m:g} m track", params.cells, RIG_MAX_CELLS,
                        "cells", "90 times the rig's 2,230; the bed and its history "
                        "held per pass")
    result = rig.simulate_rig(params)
    if args.json:
        output.print_json(result)
        return 0
    rms = result["rms_per_pass_m"]
    print(f"Wheel rig: a {params.wheel_mass_kg:g} kg free wheel at {params.speed_m_s:g} m/s "
          f"on {params.material.name} of {params.bed_density_kg_m3:g} kg/m^3, "
          f"{params.passes} passes round a {params.track_length_m:g} m track")
    step = max(1, len(rms) // 8)
    for i in sorted(set(range(step - 1, len(rms), step)) | {0, len(rms) - 1}):
        print(f"  pass {i + 1:>4}  rms {rms[i] * 1e3:6.2f} mm")
    wavelength = result["wavelength_m"]
    rows = [("crest to trough", f"{result['crest_trough_m'] * 1e3:.1f} mm (1-99 %)"),
            ("wavelength", "-" if wavelength is None else f"{wavelength:.3f} m"),
            ("ripples", "yes" if result["has_ripples"] else "no"),
            ("wheel off the bed", f"{result['off_ground_fraction']:.0%} of the last pass"),
            ("load variation", f"{result['load_variation']:.2f} of the weight (rms)")]
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")
    return 0


def _register_rig(sub):
    from corrugation.model import rig
    cmd = sub.add_parser(
        "rig", help="a free wheel on a circular sand bed (the washboard wheel rig)",
        description="Simulate the washboard wheel rig: a free wheel (no spring; its "
        "weight presses the bed) rolls round a circular dry-sand bed at constant speed. "
        "The bed yields (bearing failure, compaction, the grains' inertia, the angle of "
        "repose); after every pass it is measured as the rig's laser profiles are "
        "(waves longer than half the track removed). docs/MODEL.md gives the bed law "
        "and its calibration on the rig's measured speed series.")
    cmd.add_argument("--speed-m-s", type=arguments.finite, required=True, metavar="V",
                     help="wheel speed [m/s]")
    cmd.add_argument("--wheel-mass-kg", type=arguments.finite, default=rig.DEFAULT_WHEEL_MASS_KG,
                     metavar="KG", help="mass of the wheel, its load [kg] (default "
                     f"{rig.DEFAULT_WHEEL_MASS_KG:g})")
    cmd.add_argument("--bed-density-kg-m3", type=arguments.finite,
                     default=rig.DEFAULT_BED_DENSITY_KG_M3, metavar="RHO",
                     help="bulk density of the prepared bed [kg/m^3] (default "
                     f"{rig.DEFAULT_BED_DENSITY_KG_M3:g})")
    cmd.add_argument("--track-length-m", type=arguments.finite, default=rig.DEFAULT_TRACK_LENGTH_M,
                     metavar="L", help="circumference of the bed [m] (default "
                     f"{rig.DEFAULT_TRACK_LENGTH_M:g})")
    cmd.add_argument("--passes", type=int, default=rig.DEFAULT_PASSES,
                     help=f"revolutions (default {rig.DEFAULT_PASSES})")
    cmd.add_argument("--seed", type=int, default=0, help="seed of the bed's roughness")
    cmd.add_argument("--wheel-radius-m", type=arguments.finite, default=rig.DEFAULT_WHEEL_RADIUS_M,
                     metavar="R", help="wheel radius [m] (default "
                     f"{rig.DEFAULT_WHEEL_RADIUS_M:g}, an assumption)")
    cmd.add_argument("--wheel-width-m", type=arguments.finite, default=rig.DEFAULT_WHEEL_WIDTH_M,
                     metavar="W", help="wheel width [m] (default "
                     f"{rig.DEFAULT_WHEEL_WIDTH_M:g}, an assumption)")
    cmd.add_argument("--json", action="store_true", help="print one JSON object")
    cmd.set_defaults(handler=cmd_rig)


def _print_reproduction(rep, written):
    print(f"Paper Fig. 14 study: {len(rep.points)} points x {rep.seeds} seeds")
    print(f"  {'rpm':>4} {'f [Hz]':>6} {'n':>5} {'paper':>6} {'error':>7} "
          f"{'impacts':>7}  branch     seeds")
    for p in rep.points:
        print(f"  {p['rpm']:>4g} {p['frequency_hz']:>6g} {p['wave_number']:>5g} "
              f"{p['paper_wave_number']:>6.1f} {p['relative_error']:>+7.1%} "
              f"{p['impacts_per_revolution']:>7g}  {p['branch']:<10} "
              f"{' '.join(str(n) for n in p['wave_numbers'])}")
    print("Fits of n = alpha f^beta (eq. 8)")
    print(f"  {'rpm':>4} {'alpha':>8} {'beta':>7} {'paper alpha':>12} {'paper beta':>11} "
          f"{'all-point beta':>15}")
    for key, fit in rep.fits.items():
        paper = rep.paper_fits.get(key, {})
        every = rep.fits_all_points.get(key, {})
        print(f"  {key:>4} {fit['alpha']:>8.3f} {fit['beta']:>7.3f} "
              f"{paper.get('alpha', math.nan):>12.4f} {paper.get('beta', math.nan):>11.4f} "
              f"{every.get('beta', math.nan):>15.3f}")
    print("Checks against the paper")
    for c in rep.checks:
        print(f"  [{'PASS' if c['passed'] else 'FAIL'}] {c['name']}: {c['detail']}")
    print("Where this differs from the paper")
    for line in rep.differences:
        print(f"  {line}")
    for path in written:
        print(f"wrote {path}")


def cmd_reproduce(args):
    from corrugation.model.reproduction import (FIG12_FREQUENCIES_HZ,
                                                FIG13_FREQUENCIES_HZ, reproduce)
    from corrugation.model.track import simulate
    if args.seeds < 1:
        raise UserError(f"--seeds must be >= 1, not {args.seeds}")
    errors.check_budget("--seeds", args.seeds, REPRODUCE_MAX_SEEDS, "seeds per point",
                        "cli.lab.REPRODUCE_MAX_SEEDS: 28,000 runs, a few minutes on 2 cores")
    rep = reproduce(seeds=args.seeds, progress=display.ProgressReport("reproduce"))
    written = []
    if not args.no_figures:
        from corrugation import plots
        out = pathlib.Path(args.output_dir)
        out.mkdir(parents=True, exist_ok=True)
        runs = {f: simulate(arguments.DEFAULTS.replace(frequency_hz=f))
                for f in sorted(set(FIG12_FREQUENCIES_HZ) | set(FIG13_FREQUENCIES_HZ))}
        written = [
            plots.profiles_figure([runs[f] for f in FIG12_FREQUENCIES_HZ],
                                  out / "fig12_profiles.png"),
            plots.running_spectra_figure([runs[f] for f in FIG13_FREQUENCIES_HZ],
                                         out / "fig13_running_spectra.png"),
            plots.wave_number_figure(rep, out / "fig14_wave_number.png"),
        ]
    if args.json:
        output.print_json(rep.to_dict() | {"figures": [str(p) for p in written]})
    else:
        _print_reproduction(rep, written)
    return 0 if rep.passed else 1


def _record_kind(args, record, speed):
    """What a record is: ``--kind`` wins; a time record, or any record with a track
    speed, is a rig record; a distance record is one road profile when no track
    length is given, or when it is shorter than one revolution of the given one
    (a record of one revolution within a sample spacing is that revolution)."""
    from corrugation.model import pattern
    if args.kind:
        return args.kind
    if record.kind == "time" or speed is not None:
        return record.kind
    if args.track_length_m is None:
        return "road"
    s = record.abscissa
    if s.size < 2 or not np.all(np.diff(s) > 0):
        return "road"  # resample_evenly turns a reversed profile round, or says why not
    if pattern.whole_revolutions(s, args.track_length_m) >= 1:
        return "distance"
    output.warn(f"{record.source} covers less than one revolution of {args.track_length_m:g} m: "
          f"measured as one road profile (--kind distance refuses it instead)")
    return "road"


def _measure_rows(measure):
    """Text rows of a profile measure (road profile or a revolution)."""
    low, high = measure.crest_trough_percentiles
    if measure.has_ripples:
        verdict = (f"yes: {measure.peak_to_background:.3g} x the noise background "
                   f"(threshold {measure.ripple_threshold:.3g}, "
                   f"{measure.false_alarm_rate:.0%} false alarms)")
    elif math.isfinite(measure.peak_wavelength_m):
        verdict = (f"no: the strongest wave, {measure.peak_wavelength_m * 100:.1f} cm, is "
                   f"{measure.peak_to_background:.3g} x the noise background "
                   f"(threshold {measure.ripple_threshold:.3g}): noise")
    else:
        verdict = "no: flat once the long waves are removed"
    return [
        ("long waves removed", f"longer than {measure.long_wave_cutoff_m:.3g} m"),
        ("rms", f"{measure.rms_m * 1e3:.2f} mm"),
        (f"crest-to-trough ({low:g}-{high:g} %)", f"{measure.crest_trough_m * 1e3:.2f} mm"),
        ("wavelength", f"{measure.wavelength_m * 100:.2f} cm ({measure.wave_number:.4g} "
         f"waves)" if measure.has_ripples else "-"),
        ("ripples", verdict),
    ]


def _analyze_road(args, path, record, band):
    """analyze-profile of one road profile: resampled evenly, then measured."""
    from corrugation.model import profile
    grid, height = profile.resample_evenly(record.abscissa, record.height_m)
    measure = profile.measure_profile(height, float(grid[1] - grid[0]), periodic=False,
                                      long_wave_cutoff_m=args.long_wave_cutoff_m,
                                      wavelength_band_m=band)
    if measure.crest_trough_m > ROAD_RIPPLE_MAX_M:
        output.warn(f"a crest-to-trough of {measure.crest_trough_m:.3g} m is no washboard "
              f"(above {ROAD_RIPPLE_MAX_M:g} m): check the height unit "
              f"(--height-unit, or a unit in the header)")
    missing = len(record.missing_lines)
    out = {"source": str(path), "kind": "road", "samples": int(record.abscissa.size),
           "missing_samples": missing, **measure.to_dict()}
    figure = None
    if not args.no_figures:
        from corrugation import plots
        outdir = pathlib.Path(args.output_dir)
        outdir.mkdir(parents=True, exist_ok=True)
        figure = plots.road_profile_figure(record.abscissa, record.height_m, grid, height,
                                           measure, path.name,
                                           outdir / f"{path.stem}_road_profile.png")
        out["figure"] = str(figure)
    if args.json:
        output.print_json(out)
        return 0
    print(f"{path}: road profile, {record.abscissa.size} samples"
          + (f" ({missing} missing heights bridged)" if missing else "")
          + f", {measure.length_m:.4g} m every {measure.spacing_m * 100:.3g} cm")
    _print_rows(_measure_rows(measure))
    if figure:
        print(f"wrote {figure}")
    return 0


def _revolution_measure(profile_m, track_length_m, cutoff_m, band):
    """The periodic measure of one revolution, or None (with a warning) when its
    cells cannot resolve the band."""
    from corrugation.model import profile
    try:
        return profile.measure_profile(profile_m, track_length_m / len(profile_m),
                                       periodic=True, long_wave_cutoff_m=cutoff_m,
                                       wavelength_band_m=band)
    except ValueError as exc:
        output.warn(f"final revolution not measured: {exc}")
        return None


def cmd_analyze_profile(args):
    from corrugation.model import pattern
    from corrugation.pipeline import inputs
    from corrugation.pipeline.ingest.lab_profile import read_lab_profile
    track_length = args.track_length_m or arguments.DEFAULTS.circumference_m
    if not track_length > 0:
        raise UserError(f"--track-length-m must be > 0, not {track_length}")
    speed = args.speed_m_s
    if args.rpm is not None:
        if not args.rpm > 0:
            raise UserError(f"--rpm must be > 0, not {args.rpm:g}")
        speed = args.rpm * track_length / 60.0
    if speed is not None and not speed > 0:
        raise UserError(f"--speed-m-s must be > 0, not {speed:g}")
    if args.long_wave_cutoff_m is not None and not args.long_wave_cutoff_m > 0:
        raise UserError(f"--long-wave-cutoff-m must be > 0, not {args.long_wave_cutoff_m:g}")
    band = arguments.band(args)
    if args.kind == "road" and (speed is not None or args.compare_simulation):
        raise UserError("--kind road: a road profile has no track speed or simulation "
                        "(drop --rpm, --speed-m-s, --compare-simulation)")
    path = inputs.regular_file(args.file, max_bytes=inputs.MAX_INPUT_BYTES)
    maybe_road = args.kind in (None, "road") and speed is None
    record = read_lab_profile(
        path, kind="distance" if args.kind == "road" else args.kind or (
            "time" if speed else None),
        height_unit=args.height_unit, keep_missing_heights=maybe_road)
    if not record.header and not args.kind and speed is None:
        output.warn(f"{path} has no header: first column read as distance [m] "
              f"(a time series needs --rpm or --speed-m-s)")
    kind = _record_kind(args, record, speed)
    if kind == "road":
        return _analyze_road(args, path, record, band)
    if record.missing_lines:
        raise UserError(f"{path} line {record.missing_lines[0]}: missing height (a rig "
                        f"record must be complete; --kind road bridges gaps)")
    history, summary = pattern.analyze_record(record.kind, record.abscissa,
                                              record.height_m, track_length, speed)
    if summary["peak_to_peak_m"] > 2 * RIG_BED_DEPTH_M:
        output.warn(f"heights span {summary['peak_to_peak_m']:.3g} m, more than the rig's "
              f"{RIG_BED_DEPTH_M * 100:g} cm sand bed allows: check the height unit "
              f"(--height-unit, or a unit in the header)")
    simulation = sim_params = None
    if args.compare_simulation:  # its settings (and budget) are checked before any output
        if speed is None:
            raise UserError("--compare-simulation needs --rpm or --speed-m-s")
        rpm = speed * 60.0 / track_length
        duration = max(summary["revolutions"] * track_length / speed, 60.0 / rpm)
        sim_params = arguments.track_parameters(args, rpm=rpm, track_radius_m=track_length / (2 * math.pi),
                                 duration_s=duration)
    final = _revolution_measure(history[-1], track_length, args.long_wave_cutoff_m, band)
    out = {"source": str(path), "kind": record.kind, "track_length_m": track_length,
           "speed_m_s": speed, **summary,
           "final_revolution": final.to_dict() if final else None}
    if sim_params is not None:
        from corrugation.model.track import simulate
        simulation = simulate(sim_params)
        simulated = _revolution_measure(simulation.final_profile_m, track_length,
                                        args.long_wave_cutoff_m, band)
        out["simulation"] = simulation.to_dict() | {
            "final_revolution": simulated.to_dict() if simulated else None}
    figure = None
    if not args.no_figures:
        from corrugation import plots
        outdir = pathlib.Path(args.output_dir)
        outdir.mkdir(parents=True, exist_ok=True)
        figure = plots.record_figure(history, track_length, path.name,
                                     outdir / f"{path.stem}_running_spectrum.png",
                                     simulation)
        out["figure"] = str(figure)
    if args.json:
        output.print_json(out)
        return 0
    _print_summary(f"{path}: {record.kind} record, {record.abscissa.size} samples, "
                   f"track {track_length:.4g} m"
                   + (f" at {speed:.3f} m/s" if speed else ""), summary)
    if final is not None:
        print("Final revolution, measured as the wheel-rig validation figures are")
        _print_rows(_measure_rows(final))
    if simulation is not None:
        p = simulation.parameters
        _print_summary(f"Simulation with the same settings: {p.rpm:.3g} rpm, "
                       f"f = {p.natural_frequency_hz:.2f} Hz", simulation.summary)
    if figure:
        print(f"wrote {figure}")
    return 0


def register(sub):
    """The lab commands on the CLI's subparsers."""
    sim = sub.add_parser("simulate", help="run the lab-track spring-mass model once",
                         description="Run the paper's spring-mass model on the rotating "
                         "track (eqs. 1-8); defaults from Table 2.")
    sim.add_argument("--rpm", type=arguments.finite, default=arguments.DEFAULTS.rpm,
                     help=f"track speed [rpm] (default {arguments.DEFAULTS.rpm:g})")
    arguments.oscillator_arguments(sim)
    sim.add_argument("--duration", type=arguments.finite, metavar="S", default=arguments.DEFAULTS.duration_s,
                     help=f"simulated time [s] (default {arguments.DEFAULTS.duration_s:g})")
    sim.add_argument("--dt", type=arguments.finite, metavar="S", default=arguments.DEFAULTS.dt_s,
                     help=f"time step [s] (default {arguments.DEFAULTS.dt_s:g})")
    sim.add_argument("--seed", type=int, default=0, help="seed of the initial noise")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(handler=cmd_simulate)
    _register_rig(sub)

    rep = sub.add_parser("reproduce", help="rerun the paper's Fig. 12-14 study",
                         description="Rerun the paper's numerical study and compare "
                         "with its fits; writes Figs. 12-14 into the output directory.")
    rep.add_argument("--seeds", type=arguments.count, default=5,
                     help=f"seeds of the initial noise per point (default 5, at most "
                     f"{REPRODUCE_MAX_SEEDS:,})")
    arguments.figure_arguments(rep)
    rep.set_defaults(handler=cmd_reproduce)

    ana = sub.add_parser("analyze-profile",
                         help="wave number and growth of a rig record, or a road profile",
                         description="Analyse a sand-height record of the rotating "
                         "track: a time series (time, height) with the track speed, or a "
                         "spatial profile (distance, height); or one road profile "
                         "(distance, height) from a laser or drone survey.")
    ana.add_argument("file", help="CSV or whitespace-separated text")
    speed = ana.add_mutually_exclusive_group()
    speed.add_argument("--rpm", type=arguments.finite, help="track speed [rpm]")
    speed.add_argument("--speed-m-s", type=arguments.finite, metavar="V", help="track speed [m/s]")
    ana.add_argument("--track-length-m", type=arguments.finite, metavar="L",
                     help=f"length of one revolution [m] (default "
                     f"{arguments.DEFAULTS.circumference_m:.4f}, the rig's 50 cm diameter)")
    ana.add_argument("--kind", choices=("time", "distance", "road"),
                     help="time or distance: a rig record split into revolutions; road: "
                     "one road profile (distance, height). Default: time if the header "
                     "says so or a speed is given; otherwise road, unless "
                     "--track-length-m is given and the record covers a revolution")
    ana.add_argument("--long-wave-cutoff-m", type=arguments.finite, metavar="L",
                     help="remove waves longer than this before measuring [m] (default: "
                     "road, the shorter of 2 m and half the profile; a revolution, half "
                     "the track)")
    ana.add_argument("--band", nargs=2, type=arguments.finite, default=WAVELENGTH_BAND_M,
                     metavar=("MIN_M", "MAX_M"),
                     help="wavelengths searched for the dominant wave [m] (default "
                     f"{WAVELENGTH_BAND_M[0]:g} {WAVELENGTH_BAND_M[1]:g}, the wheel-rig "
                     "validation band; the paper's 1.57 m rig makes shorter ripples "
                     "from about 3.5 Hz at 9 rpm)")
    ana.add_argument("--height-unit", choices=("m", "cm", "mm", "um"),
                     help="unit of the heights when the header does not say (default m)")
    ana.add_argument("--compare-simulation", action="store_true",
                     help="also simulate the same settings and overlay (Fig. 11)")
    arguments.oscillator_arguments(ana)
    arguments.figure_arguments(ana)
    ana.set_defaults(handler=cmd_analyze_profile)
