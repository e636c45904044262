"""The ``corrugation`` command line.

Every failure ends in one line on stderr, ``corrugation: error: <cause>``, never a
traceback, with an exit code from the one table in :mod:`corrugation.errors`
(docs/RELIABILITY.md, "Exit codes"): 2 for a user error (bad number, missing file,
contradictory flags, a size over its budget), 75 for a history busy for the whole
wait (retry), 74 for a failed write (disk full), 65 for a ``--db`` that is not a
DuckDB database, 130/143 for a flow command stopped by SIGINT/SIGTERM, 70 for a bug.
Set ``CORRUGATION_DEBUG=1`` to see a bug's traceback instead.
"""

import argparse
import base64
import datetime
import decimal
import json
import math
import os
import pathlib
import re
import sys
import warnings

import numpy as np

from corrugation import errors
from corrugation import display
from corrugation.display import one_line, visible
from corrugation.errors import UserError
from corrugation.model.parameters import TrackParameters
from corrugation.model.profile import WAVELENGTH_BAND_M

DEFAULTS = TrackParameters()
#: Depth of the rig's sand bed [m] (paper: "a 5-cm thick roadbed layer"); a record
#: whose heights span more than twice that is almost surely in the wrong unit.
RIG_BED_DEPTH_M = 0.05
#: Crest-to-trough of a road profile, long waves removed, above which its heights are
#: almost surely in the wrong unit [m]: washboard crests are centimetres high (the
#: risk's hazard height is 1 cm, the wheel rig's largest crest-to-trough 3.9 cm in
#: the validation series); 20 cm is five times the largest.
ROAD_RIPPLE_MAX_M = 0.2


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UserError(f"{self.prog}: {message}")


def _finite(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}")
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, not {text!r}")
    return value


def _count(text):
    """argparse type: a whole number, also written as ``1e6``."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}")
    if not (math.isfinite(value) and value.is_integer()):
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}")
    return int(value)


#: ``vehicle-study``'s budgets. A point simulates ``--passages`` traversals of the
#: 20 m road (2,500 cells) for each of ``suspension.DEFAULT_SEEDS`` seeds: the
#: default 12 points x 300 passages take about 8 s of one core, so the budget of
#: traversals (points x passages), 55 x the default, is about 4 minutes on 2 cores.
STUDY_MAX_POINTS = 200
STUDY_MAX_PASSAGES = 10_000
STUDY_MAX_TRAVERSALS = 200_000
#: ``reproduce``'s budget of seeds per point: 28 points x 1,000 seeds are 28,000
#: runs of the paper's 72,000 steps, a few minutes on 2 cores (the paper used 5).
REPRODUCE_MAX_SEEDS = 1_000


def _numbers(count, form):
    """argparse type: ``count`` comma-separated finite numbers, like ``form``."""
    def parse(text):
        parts = text.split(",")
        if len(parts) != count:
            raise argparse.ArgumentTypeError(f"expected {form}, not {text!r}")
        try:
            values = tuple(float(part) for part in parts)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {form} numbers, not {text!r}")
        if not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f"{text!r}: numbers must be finite")
        return values
    return parse


def _band(args):
    """``--band MIN_M MAX_M`` checked: a wavelength band [m]."""
    if not 0 < args.band[0] < args.band[1]:
        raise UserError(f"--band {args.band[0]:g} {args.band[1]:g}: give 0 < MIN_M < MAX_M")
    return tuple(args.band)


def _warn(message):
    print(f"corrugation: warning: {visible(one_line(str(message)))}", file=sys.stderr)




def _json(obj):
    def default(value):
        if hasattr(value, "isoformat"):  # datetime, date, pandas.Timestamp
            return value.isoformat()
        if hasattr(value, "item"):
            return value.item()
        raise TypeError(f"not JSON serialisable: {type(value).__name__}")
    print(json.dumps(_nan_to_none(obj), default=default, allow_nan=False))


def _nan_to_none(obj):
    """JSON has no inf or NaN (a flat surface's wavelength is infinite): null."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_nan_to_none(v) for v in obj]
    return obj


def _oscillator_arguments(parser, frequency_default=None):
    spring = parser.add_mutually_exclusive_group()
    spring.add_argument("--frequency", type=_finite, metavar="HZ",
                        default=frequency_default,
                        help="natural frequency f of eq. 7 [Hz] (Table 2: 2.52)")
    spring.add_argument("--spring", type=_finite, metavar="N_PER_M",
                        help=f"spring constant k [N/m] (Table 2: {DEFAULTS.spring_n_per_m:g})")
    parser.add_argument("--mass", type=_finite, metavar="KG", default=DEFAULTS.mass_kg,
                        help=f"oscillator mass M [kg] (default {DEFAULTS.mass_kg:g})")
    parser.add_argument("--damping", type=_finite, metavar="NS_PER_M",
                        default=DEFAULTS.damping_n_s_per_m,
                        help=f"damping c [N s/m] (default {DEFAULTS.damping_n_s_per_m:g})")


def _parameters(args, **overrides):
    fields = dict(mass_kg=args.mass, damping_n_s_per_m=args.damping, **overrides)
    if args.frequency is not None:
        return TrackParameters.from_frequency(args.frequency, **fields)
    if args.spring is not None:
        fields["spring_n_per_m"] = args.spring
    return TrackParameters(**fields)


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
    params = _parameters(args, rpm=args.rpm, duration_s=args.duration, dt_s=args.dt,
                         seed=args.seed)
    result = simulate(params)
    if args.json:
        _json(result.to_dict())
        return 0
    _print_summary(f"Lab track: {params.rpm:g} rpm ({params.track_speed_m_s:.3f} m/s), "
                   f"f = {params.natural_frequency_hz:.2f} Hz "
                   f"(k = {params.spring_n_per_m:.3g} N/m, M = {params.mass_kg:g} kg), "
                   f"{params.duration_s:g} s", result.summary)
    return 0


# --- Road mode: risk, vehicle-study, fit-site (issue 6) ---------------------------

def _range_type(unit, example):
    """argparse type factory: ``LOW:HIGH`` numbers in ``unit``, 0 < LOW < HIGH."""
    def parse(text):
        parts = text.split(":")
        if len(parts) != 2:
            raise argparse.ArgumentTypeError(
                f"expected LOW:HIGH in {unit}, e.g. {example}, not {text!r}")
        try:
            low, high = (float(p) for p in parts)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected LOW:HIGH numbers in {unit}, not {text!r}")
        if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
            raise argparse.ArgumentTypeError(f"need 0 < LOW < HIGH, not {text!r}")
        return low, high
    return parse


#: ``LOW:HIGH`` natural frequencies [Hz] and speeds [km/h].
_frequency_range = _range_type("Hz", "1:5.6")
_speed_range = _range_type("km/h", "4:60")


def _mm(value):
    return "-" if value is None else f"{value * 1e3:.1f} mm"


def cmd_risk(args):
    from corrugation.pipeline import risk
    from corrugation.pipeline import sites as site_configs
    home, db = _paths(args)
    site = site_configs.get_site(home, args.site)
    result = risk.assess_day(db, site, args.date, progress=None if args.json else
                             display.progress("risk"))
    if args.json:
        _json(result)
        return 0
    low, high = result["height_band_m"]
    print(f"{result['site']} {result['date']}: risk {result['risk_level']}"
          f" (triggered: {'yes' if result['triggered'] else 'no'})")
    if result["triggered"]:
        wavelength = result["predicted_wavelength_m"]
        rows = [("predicted height", f"{_mm(result['predicted_height_m'])}"
                 f" (10-90 %: {_mm(low)} to {_mm(high)})"),
                ("predicted wavelength", "-" if wavelength is None else f"{wavelength:.2f} m"),
                ("passages to hazard", f"{result['passages_to_hazard'] or 'not reached'}"
                 f" (hazard {_mm(result['hazard_height_m'])})"),
                ("vehicles", f"{result['vehicles']:.0f} in {result['qualifying_hours']} h"
                 f" ({result['passages']} simulated, x{result['passage_scale']:.2f})"),
                ("cameras", result["camera_evidence"])]
        width = max(len(name) for name, _ in rows)
        for name, value in rows:
            print(f"  {name:<{width}}  {value}")
        print("Advice the measurements support, ranked by simulated effect on the height")
        for item in result["advice"]:
            effect = ("not simulated" if item["effect"] is None
                      else f"{item['effect']:+.0%}")
            rank = f"{item['rank']}." if item["rank"] is not None else "unconfirmed:"
            print(f"  {rank} {item['action']}: {effect} ({item['detail']})")
        for item in result["withheld_advice"]:
            print(f"  not offered: {item['action']} ({item['variant']}): simulated "
                  f"{item['effect']:+.0%}, against the measurements' sign")
    print(f"risk {result['risk_level']}: {result['risk_reason']}")
    print(result["explanation"])
    print(f"stored in the view risk_daily of {db}")
    return 0


def cmd_vehicle_study(args):
    from corrugation.model import road, suspension
    _check_study_size(args.points, args.passages)
    if not args.speed_kmh > 0:
        raise UserError(f"--speed-kmh must be > 0, not {args.speed_kmh:g}")
    for name in ("mass_kg", "unsprung_mass_kg"):
        if not getattr(args, name) > 0:
            raise UserError(f"--{name.replace('_', '-')} must be > 0")
    if args.damping_ratio < 0 or args.tyre_stiffness < 0:
        raise UserError("--damping-ratio and --tyre-stiffness must be >= 0")
    study = suspension.vehicle_study(args.frequency_range, speed_kmh=args.speed_kmh,
                                     points=args.points, passages=args.passages,
                                     mass_kg=args.mass_kg, damping_ratio=args.damping_ratio,
                                     unsprung_mass_kg=args.unsprung_mass_kg,
                                     tyre_stiffness_n_per_m=args.tyre_stiffness)
    if args.json:
        _json(study)
        return 0
    print(f"Road vehicle study: {args.mass_kg:g} kg quarter car, damping ratio "
          f"{args.damping_ratio:g}, a {args.unsprung_mass_kg:g} kg wheel on a "
          f"{args.tyre_stiffness / 1e3:g} kN/m tyre, {study['speed_kmh']:g} km/h, "
          f"{args.passages} passages over a {road.RoadParameters().length_m:g} m stretch")
    print(f"  {'f [Hz]':>7} {'hop [Hz]':>9} {'waves':>6} {'wavelength':>11} {'height':>9} "
          f"{'off snow':>9} {'load var.':>10} {'sine accel.':>13}")
    for p in study["points"]:
        wl = "-" if not math.isfinite(p["wavelength_m"]) else f"{p['wavelength_m']:.2f} m"
        print(f"  {p['frequency_hz']:>7.2f} {p['wheel_hop_hz']:>9.2f} {p['wave_number']:>6} {wl:>11} "
              f"{p['predicted_height_m'] * 1e3:>6.1f} mm "
              f"{p['off_ground_fraction']:>9.1%} {p['load_variation']:>10.2f} "
              f"{p['vertical_acceleration_m_s2']:>7.1f} m/s^2")
    fit = study["fit"]
    if fit:
        print(f"eq. 8 fit: n = {fit['alpha']:.3f} f^{fit['beta']:.3f} (r2 {fit['r2']:.3f})")
    hop = study["fit_wheel_hop"]
    if hop:
        print(f"  in the wheel-hop frequency: n = {hop['alpha']:.3f} f_hop^{hop['beta']:.3f}"
              f" (r2 {hop['r2']:.3f})")
    low, high = study["recommended_frequency_hz"]
    print(f"suspension band with the least wheel-load variation on the ripples it "
          f"leaves: {low:.2f}-{high:.2f} Hz")
    return 0


def _check_study_size(points, passages):
    """The budgets of a study's points and passages (one-line refusals)."""
    if points < 2:
        raise UserError(f"--points must be >= 2, not {points}")
    if passages < 1:
        raise UserError(f"--passages must be >= 1, not {passages}")
    errors.check_budget("--points", points, STUDY_MAX_POINTS, "points",
                        "cli.STUDY_MAX_POINTS")
    errors.check_budget("--passages", passages, STUDY_MAX_PASSAGES, "passages",
                        "cli.STUDY_MAX_PASSAGES")
    errors.check_budget("--points x --passages", points * passages,
                        STUDY_MAX_TRAVERSALS, "traversals",
                        "cli.STUDY_MAX_TRAVERSALS: about 4 minutes on 2 cores")


def cmd_speed_study(args):
    from corrugation.model import speed
    _check_study_size(args.points, args.passages)
    study = speed.speed_study(args.speed_range, points=args.points, passages=args.passages,
                              progress=None if args.json else display.progress("speed-study",
                                                                        "speeds"))
    if args.json:
        _json(study)
        return 0
    print(f"Road speed study: the reference car, {study['passages']} passages per speed, "
          f"over the default snow")
    print(f"  {'speed':>10} {'ripples':>8} {'wavelength':>11} {'height':>9} "
          f"{'off snow':>9} {'load var.':>10}")
    for p in study["points"]:
        wl = "-" if p["wavelength_m"] is None else f"{p['wavelength_m']:.2f} m"
        print(f"  {p['speed_kmh']:>5.1f} km/h {'yes' if p['has_ripples'] else 'no':>8} "
              f"{wl:>11} {p['predicted_height_m'] * 1e3:>6.1f} mm "
              f"{p['off_ground_fraction']:>9.1%} {p['load_variation']:>10.2f}")
    onset = study["onset_speed_kmh"]
    print("onset speed: " + ("none in the range" if onset is None else f"{onset:.1f} km/h")
          + f" (the road mode's eq. 5 critical speed, {study['critical_speed_kmh']:g} km/h,"
          " is an input: this onset is not a model output)")
    for name, met in study["checks"].items():
        print(f"  {'met' if met else 'NOT met'}: {name.replace('_', ' ')}")
    print("unvalidated: the road mode's heights and onset are not checked against road "
          "measurements (docs/MODEL.md)")
    return 0


def cmd_fit_site(args):
    import datetime
    from corrugation.pipeline import sites as site_configs
    from corrugation.pipeline import snow_fit
    home, db = _paths(args)
    site = site_configs.get_site(home, args.site)
    fit = snow_fit.fit_site(db, site, progress=None if args.json else display.progress("fit-site",
                                                                                  "points"))
    written = None
    if not args.dry_run:
        dates = [o["date"] for o in fit["observations"]]
        note = (f"corrugation fit-site {datetime.date.today().isoformat()}, "
                f"{len(dates)} day(s) {dates[0]}..{dates[-1]}")
        written = site_configs.write_snow(home, site.id, fit["snow"], note).path
    if args.json:
        _json({"site": site.id, "observations": [
            {k: v for k, v in o.items() if k != "vehicles"} for o in fit["observations"]],
            "best": fit["best"], "snow": fit["snow"], "previous": fit["previous"],
            "deformation_fitted": fit["deformation_fitted"], "written": written})
        return 0
    print(f"Snow fit of {site.id} on {len(fit['observations'])} observed ripple day(s)")
    for obs, pred in zip(fit["observations"], fit["best"]["predictions"]):
        seen = ("-" if obs["wavelength_m"] is None else f"{obs['wavelength_m']:.2f} m")
        model = ("-" if pred["wavelength_m"] is None else f"{pred['wavelength_m']:.2f} m")
        print(f"  {obs['date']}: wavelength seen {seen}, model {model}; passages to "
              f"onset seen {obs['passages_to_onset'] or '-'}, model "
              f"{pred['passages_to_visible']:.0f}")
    for key, value in fit["snow"].items():
        print(f"  {key}: {fit['previous'][key]:.4g} -> {value:.4g}")
    print(f"  squared log error {fit['best']['error']:.3f}")
    if not fit["deformation_fitted"]:
        print("  deformation coefficient kept: no day has a growth time (every onset "
              "came before the first qualifying hour, or no traffic was counted)")
    print(f"wrote [snow] of {written}" if written else "not written (--dry-run)")
    return 0


def _register_road_commands(sub):
    """The road-mode subcommands: risk, vehicle-study, speed-study, fit-site."""
    from corrugation.model import road, speed, suspension
    rsk = sub.add_parser(
        "risk", help="a triggered day's simulated ripples, risk level and advice",
        description="Simulate the day's qualifying hours with its traffic on the site's "
        "road (an ensemble over the snow parameters), predict ripple height and "
        "wavelength, the passages to the hazard height, a risk level combined with the "
        "cameras' evidence, and ranked advice. Stored in the view risk_daily "
        "(re-running a day replaces its row). Needs corrugation conditions for the date.")
    rsk.add_argument("--site", required=True, help="site id (see corrugation sites)")
    rsk.add_argument("--date", required=True, type=_date, metavar="YYYY-MM-DD",
                     help="the site's local date")
    rsk.add_argument("--json", action="store_true", help="print one JSON object")
    _home_arguments(rsk)
    rsk.set_defaults(handler=cmd_risk)

    veh = sub.add_parser(
        "vehicle-study", help="Fig. 14 for a road vehicle: ripples against suspension",
        description="Sweep a road vehicle's suspension frequency (eq. 7 of its body), "
        "simulate the wheel on that suspension and its tyre (wheel hop), count the "
        "ripples it leaves on the default snow, fit eq. 8 (n = alpha f^beta) and give "
        "the suspension band with the lowest ripples.")
    veh.add_argument("--frequency-range", type=_frequency_range, metavar="LOW:HIGH",
                     default=suspension.DEFAULT_FREQUENCY_RANGE_HZ,
                     help="suspension frequencies [Hz] (default 1:5.6, the paper's Fig. 14)")
    veh.add_argument("--speed-kmh", type=_finite, metavar="V",
                     default=suspension.DEFAULT_SPEED_KMH,
                     help=f"vehicle speed [km/h] (default {suspension.DEFAULT_SPEED_KMH:g},"
                     " the default fleet's car at a gate)")
    veh.add_argument("--points", type=_count, default=suspension.DEFAULT_POINTS,
                     help=f"frequencies swept (default {suspension.DEFAULT_POINTS}, at most "
                     f"{STUDY_MAX_POINTS})")
    veh.add_argument("--passages", type=_count, default=suspension.DEFAULT_PASSAGES,
                     help=f"passages per frequency (default {suspension.DEFAULT_PASSAGES}, at "
                     f"most {STUDY_MAX_PASSAGES:,}; points x passages at most "
                     f"{STUDY_MAX_TRAVERSALS:,})")
    veh.add_argument("--mass-kg", type=_finite, default=road.REFERENCE_SPRUNG_MASS_KG,
                     help="quarter-car sprung mass [kg] (default "
                     f"{road.REFERENCE_SPRUNG_MASS_KG:g}, a car)")
    veh.add_argument("--damping-ratio", type=_finite, default=0.3,
                     help="suspension damping ratio [-] (default 0.3)")
    veh.add_argument("--unsprung-mass-kg", type=_finite,
                     default=road.REFERENCE_UNSPRUNG_MASS_KG,
                     help="unsprung mass of a wheel [kg] (default "
                     f"{road.REFERENCE_UNSPRUNG_MASS_KG:g})")
    veh.add_argument("--tyre-stiffness", type=_finite, metavar="N_PER_M",
                     default=road.REFERENCE_TYRE_STIFFNESS_N_PER_M,
                     help="tyre vertical stiffness [N/m] (default "
                     f"{road.REFERENCE_TYRE_STIFFNESS_N_PER_M:g})")
    veh.add_argument("--json", action="store_true", help="print one JSON object")
    veh.set_defaults(handler=cmd_vehicle_study)

    spd = sub.add_parser(
        "speed-study", help="ripples, their height and the ride against vehicle speed",
        description="Sweep the reference car's speed, simulate the ripples its passages "
        "leave on the default snow (the road mode), measure their wavelength and crest "
        "to trough, drive the same car over them (time off the snow, wheel-load "
        "variation) and give the onset speed. The road mode's onset is its eq. 5 "
        "critical speed, an input: the output says so, and which road targets hold.")
    spd.add_argument("--speed-range", type=_speed_range, metavar="LOW:HIGH",
                     default=speed.DEFAULT_SPEED_RANGE_KMH,
                     help="speeds [km/h] (default {:g}:{:g})".format(
                         *speed.DEFAULT_SPEED_RANGE_KMH))
    spd.add_argument("--points", type=_count, default=speed.DEFAULT_POINTS,
                     help=f"speeds swept (default {speed.DEFAULT_POINTS}, at most "
                     f"{STUDY_MAX_POINTS})")
    spd.add_argument("--passages", type=_count, default=speed.DEFAULT_PASSAGES,
                     help=f"passages per speed (default {speed.DEFAULT_PASSAGES}, at most "
                     f"{STUDY_MAX_PASSAGES:,}; points x passages at most "
                     f"{STUDY_MAX_TRAVERSALS:,})")
    spd.add_argument("--json", action="store_true", help="print one JSON object")
    spd.set_defaults(handler=cmd_speed_study)

    fit = sub.add_parser(
        "fit-site", help="calibrate a site's snow parameters to its observed ripples",
        description="Fit the contact and deformation coefficients of the site's snow "
        "(eqs. 3 and 4) to the ripple wavelength and the passages to onset observed by "
        "its cameras (view ripple_days, with traffic); writes them to the site's [snow] "
        "table (a shipped site is copied to HOME/sites first). Exit 2 without "
        "observations.")
    fit.add_argument("--site", required=True, help="site id (see corrugation sites)")
    fit.add_argument("--dry-run", action="store_true",
                     help="report the fit without writing the site config")
    fit.add_argument("--json", action="store_true", help="print one JSON object")
    _home_arguments(fit)
    fit.set_defaults(handler=cmd_fit_site)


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
        _json(result)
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


def _register_rig_command(sub):
    from corrugation.model import rig
    cmd = sub.add_parser(
        "rig", help="a free wheel on a circular sand bed (the washboard wheel rig)",
        description="Simulate the washboard wheel rig: a free wheel (no spring; its "
        "weight presses the bed) rolls round a circular dry-sand bed at constant speed. "
        "The bed yields (bearing failure, compaction, the grains' inertia, the angle of "
        "repose); after every pass it is measured as the rig's laser profiles are "
        "(waves longer than half the track removed). docs/MODEL.md gives the bed law "
        "and its calibration on the rig's measured speed series.")
    cmd.add_argument("--speed-m-s", type=_finite, required=True, metavar="V",
                     help="wheel speed [m/s]")
    cmd.add_argument("--wheel-mass-kg", type=_finite, default=rig.DEFAULT_WHEEL_MASS_KG,
                     metavar="KG", help="mass of the wheel, its load [kg] (default "
                     f"{rig.DEFAULT_WHEEL_MASS_KG:g})")
    cmd.add_argument("--bed-density-kg-m3", type=_finite,
                     default=rig.DEFAULT_BED_DENSITY_KG_M3, metavar="RHO",
                     help="bulk density of the prepared bed [kg/m^3] (default "
                     f"{rig.DEFAULT_BED_DENSITY_KG_M3:g})")
    cmd.add_argument("--track-length-m", type=_finite, default=rig.DEFAULT_TRACK_LENGTH_M,
                     metavar="L", help="circumference of the bed [m] (default "
                     f"{rig.DEFAULT_TRACK_LENGTH_M:g})")
    cmd.add_argument("--passes", type=int, default=rig.DEFAULT_PASSES,
                     help=f"revolutions (default {rig.DEFAULT_PASSES})")
    cmd.add_argument("--seed", type=int, default=0, help="seed of the bed's roughness")
    cmd.add_argument("--wheel-radius-m", type=_finite, default=rig.DEFAULT_WHEEL_RADIUS_M,
                     metavar="R", help="wheel radius [m] (default "
                     f"{rig.DEFAULT_WHEEL_RADIUS_M:g}, an assumption)")
    cmd.add_argument("--wheel-width-m", type=_finite, default=rig.DEFAULT_WHEEL_WIDTH_M,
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
                        "cli.REPRODUCE_MAX_SEEDS: 28,000 runs, a few minutes on 2 cores")
    rep = reproduce(seeds=args.seeds, progress=display.progress("reproduce"))
    written = []
    if not args.no_figures:
        from corrugation import plots
        out = pathlib.Path(args.output_dir)
        out.mkdir(parents=True, exist_ok=True)
        runs = {f: simulate(DEFAULTS.replace(frequency_hz=f))
                for f in sorted(set(FIG12_FREQUENCIES_HZ) | set(FIG13_FREQUENCIES_HZ))}
        written = [
            plots.profiles_figure([runs[f] for f in FIG12_FREQUENCIES_HZ],
                                  out / "fig12_profiles.png"),
            plots.running_spectra_figure([runs[f] for f in FIG13_FREQUENCIES_HZ],
                                         out / "fig13_running_spectra.png"),
            plots.wave_number_figure(rep, out / "fig14_wave_number.png"),
        ]
    if args.json:
        _json(rep.to_dict() | {"figures": [str(p) for p in written]})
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
    _warn(f"{record.source} covers less than one revolution of {args.track_length_m:g} m: "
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
        _warn(f"a crest-to-trough of {measure.crest_trough_m:.3g} m is no washboard "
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
        _json(out)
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
        _warn(f"final revolution not measured: {exc}")
        return None


def cmd_analyze_profile(args):
    from corrugation.model import pattern
    from corrugation.pipeline import inputs
    from corrugation.pipeline.ingest.lab_profile import read_lab_profile
    track_length = args.track_length_m or DEFAULTS.circumference_m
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
    band = _band(args)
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
        _warn(f"{path} has no header: first column read as distance [m] "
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
        _warn(f"heights span {summary['peak_to_peak_m']:.3g} m, more than the rig's "
              f"{RIG_BED_DEPTH_M * 100:g} cm sand bed allows: check the height unit "
              f"(--height-unit, or a unit in the header)")
    simulation = sim_params = None
    if args.compare_simulation:  # its settings (and budget) are checked before any output
        if speed is None:
            raise UserError("--compare-simulation needs --rpm or --speed-m-s")
        rpm = speed * 60.0 / track_length
        duration = max(summary["revolutions"] * track_length / speed, 60.0 / rpm)
        sim_params = _parameters(args, rpm=rpm, track_radius_m=track_length / (2 * math.pi),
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
        _json(out)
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


def _figure_arguments(parser):
    parser.add_argument("--output-dir", default="reports", metavar="DIR",
                        help="where figures go (default reports)")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _home_arguments(parser):
    parser.add_argument("--home", metavar="DIR",
                        help="data home (default $CORRUGATION_HOME, else "
                        "~/.local/share/corrugation)")
    parser.add_argument("--db", metavar="PATH",
                        help="history database (default $CORRUGATION_DB, else "
                        "HOME/history.duckdb)")


def _paths(args):
    from corrugation.pipeline import paths
    return paths.locations(args.home, args.db)


def _print_ingest(report):
    sites = ", ".join(report.site_ids) or "-"
    again = " (already ingested: content unchanged)" if report.repeated else ""
    print(f"{report.source_path}: {report.format} {report.kind} -> {sites}: "
          f"{report.accepted} accepted, {report.flagged} flagged, "
          f"{report.rejected} rejected{again}")
    for note in report.notes:
        print(f"  note: {note}")
    for line, reason in report.rejections[:5]:
        print(f"  rejected {'line ' + str(line) if line is not None else 'file'}: {reason}")
    if len(report.rejections) > 5:
        print(f"  ... {len(report.rejections) - 5} more in rejected_inputs "
              f"(ingest_run_id '{report.ingest_run_id}')")


def cmd_ingest(args):
    from corrugation.pipeline import sites as site_configs
    from corrugation.pipeline.ingest.load import ingest_path
    home, db = _paths(args)
    site = site_configs.get_site(home, args.site)
    every_site = site_configs.list_sites(home)
    if args.format:
        from corrugation.pipeline.ingest.formats import find_format
        find_format(args.kind, args.format)
    if args.kind == "photos" and not args.camera and len(site.cameras) != 1:
        raise UserError(f"photos need --camera (site {site.id} has cameras: "
                        f"{', '.join(site.cameras) or 'none'})")
    if args.camera and args.kind != "photos":
        raise UserError("--camera applies to photos only")
    if args.camera:
        site_configs.check_camera(site, args.camera)
    reports = []
    for path in args.paths:
        report = ingest_path(db, args.kind, path, site, every_site,
                             format_name=args.format, camera_id=args.camera)
        reports.append(report)
        if report.error:
            print(f"corrugation: error: {report.error}", file=sys.stderr)
        elif not args.json:
            _print_ingest(report)
    if args.json:
        _json({"database": str(db), "inputs": [r.to_dict() for r in reports],
               "accepted": sum(r.accepted for r in reports),
               "flagged": sum(r.flagged for r in reports),
               "rejected": sum(r.rejected for r in reports)})
    return 1 if any(r.error for r in reports) else 0


def cmd_query(args):
    from corrugation.pipeline import store
    _, db = _paths(args)
    with store.open_query(db, args.sql, max_rows=args.max_rows) as result:
        rows = result.rows()
        if args.format == "json":
            _print_json_rows(result.columns, rows)
        elif args.format == "csv":
            import csv
            writer = csv.writer(sys.stdout)
            writer.writerow(result.columns)
            writer.writerows([_cell_text(v) for v in row] for row in rows)
        else:
            shown = [row for _, row in zip(range(QUERY_TABLE_ROWS), rows)]
            total = len(shown) + sum(1 for _ in rows)
            _print_table(result.columns, shown, total=total,
                         capped=result.capped and args.max_rows)
    if result.capped and args.format != "table":
        _warn(f"output capped at {args.max_rows:,} rows: the query has more; narrow it "
              f"(WHERE, LIMIT) or raise --max-rows (up to "
              f"{store.QUERY_MAX_ROWS_LIMIT:,})")
    return 0


#: Rows ``query`` prints as a table (the rest are counted: ``--format csv`` gives all).
QUERY_TABLE_ROWS = 200


def _print_json_rows(columns, rows):
    """The rows as one JSON list of objects, written as they stream in."""
    sys.stdout.write("[")
    for index, row in enumerate(rows):
        item = {name: _json_value(value) for name, value in zip(columns, row)}
        sys.stdout.write((", " if index else "") + json.dumps(item, allow_nan=False))
    sys.stdout.write("]\n")


def _json_value(value):
    """A value of any DuckDB type as JSON can carry it (docs/SCHEMA.md, "Query output").

    Numbers stay numbers: DECIMAL as an integer when whole, else a double (JSON
    readers parse numbers as doubles), HUGEINT exactly; NaN and infinities are
    null (JSON has none). Instants, dates and times are ISO 8601, an INTERVAL an
    ISO 8601 duration (DuckDB gives months as 30 days), a BLOB base64, a UUID or
    BIT its text; LIST and ARRAY are lists, STRUCT and MAP objects (a MAP's keys as
    text; one with composite keys comes as ``{"key": [...], "value": [...]}``).
    """
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, decimal.Decimal):
        return int(value) if value == value.to_integral_value() else float(value)
    if isinstance(value, datetime.timedelta):
        return _iso_duration(value)
    if isinstance(value, (bytes, bytearray, memoryview)):
        return base64.b64encode(bytes(value)).decode("ascii")
    if isinstance(value, dict):
        return {_json_key(k): _json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_value(v) for v in value]
    if hasattr(value, "isoformat"):  # datetime, date, time, pandas.Timestamp
        return value.isoformat()
    if hasattr(value, "item"):  # a NumPy scalar
        return _json_value(value.item())
    return str(value)  # UUID, and whatever DuckDB adds


def _json_key(key):
    value = _json_value(key)
    return value if isinstance(value, str) else json.dumps(value)


def _iso_duration(delta):
    """A timedelta as an ISO 8601 duration: ``P423DT4H5M6.789S``, ``-PT1S``."""
    sign, delta = ("-", -delta) if delta < datetime.timedelta(0) else ("", delta)
    hours, rest = divmod(delta.seconds, 3600)
    minutes, seconds = divmod(rest, 60)
    second = (f"{seconds}.{delta.microseconds:06d}".rstrip("0") if delta.microseconds
              else f"{seconds}")
    clock = "".join(f"{n}{unit}" for n, unit in ((hours, "H"), (minutes, "M")) if n)
    clock += f"{second}S" if seconds or delta.microseconds else ""
    day = f"{delta.days}D" if delta.days else ""
    if not day and not clock:
        clock = "0S"
    return f"{sign}P{day}" + (f"T{clock}" if clock else "")


def _cell_text(value):
    """A value of any DuckDB type as the text of a CSV or table cell.

    As :func:`_json_value`, except: exact digits for DECIMAL, ``nan``/``inf`` as
    written, a BLOB as DuckDB writes it (``\\xAA`` for each byte that is not
    printable ASCII), a list of plain values ``;``-separated (the QC flags), other
    nested values as JSON.
    """
    if value is None:
        return ""
    if isinstance(value, (float, decimal.Decimal)):
        return str(value)
    if isinstance(value, (bytes, bytearray, memoryview)):
        return "".join(chr(b) if 32 <= b < 127 and b != 92 else f"\\x{b:02X}"
                       for b in bytes(value))
    if isinstance(value, (list, tuple)) and not any(
            isinstance(v, (list, tuple, dict)) for v in value):
        return ";".join(_cell_text(v) for v in value)
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(_json_value(value), ensure_ascii=False, allow_nan=False)
    converted = _json_value(value)
    return converted if isinstance(converted, str) else str(converted)


def _print_table(columns, rows, *, total=None, capped=0):
    """Rows as an aligned text table; every cell and name made :func:`visible`.

    ``total`` is the number of rows of the result, when more than ``rows`` (those
    shown); ``capped`` the row cap the result met, if it met one.
    """
    text = [[visible(_cell_text(v)) for v in row] for row in rows]
    names = [visible(c) for c in columns]
    widths = [max([len(c)] + [len(r[i]) for r in text]) for i, c in enumerate(names)]
    print("  ".join(c.ljust(w) for c, w in zip(names, widths)))
    print("  ".join("-" * w for w in widths))
    for r in text:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths)))
    total = len(rows) if total is None else total
    more = (f", first {len(rows)} shown; use --format csv for all" if total > len(rows)
            else "")
    if capped:
        more += (f"; capped at --max-rows {capped:,}: the query has more (narrow it, or"
                 f" raise --max-rows)")
    print(f"({total:,} row{'s' if total != 1 else ''}{more})")


def cmd_sites(args):
    from corrugation.pipeline import sites as site_configs
    home, _ = _paths(args)
    if args.action == "add":
        if not args.site or not args.timezone:
            raise UserError("sites add needs SITE and --timezone TZ")
        site = site_configs.add_site(home, args.site, args.timezone, args.name)
        print(f"created site {site.id} ({site.timezone}) in {site.path}")
        return 0
    if args.site or args.timezone or args.name:
        raise UserError("to create a site: corrugation sites add SITE --timezone TZ")
    listed = site_configs.list_sites(home)
    if args.json:
        _json([{"id": s.id, "name": s.name, "timezone": s.timezone,
                "stations": list(s.station_names), "cameras": list(s.cameras),
                "thresholds": s.thresholds, "path": s.path} for s in listed.values()])
        return 0
    for s in listed.values():
        cameras = ", ".join(s.cameras) or "no cameras"
        print(f"{s.id:<20} {s.timezone:<18} {visible(s.name)} ({visible(cameras)}; "
              f"{visible(s.path)})")
    return 0


def cmd_calibrate(args):
    import cv2

    from corrugation.pipeline import paths
    from corrugation.pipeline import sites as site_configs
    from corrugation.pipeline.vision import calibration as calib
    from corrugation.pipeline.vision import decoding
    home, _ = _paths(args)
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
    home, _ = _paths(args)
    return sites.camera_calibration(sites.get_site(home, site_id), camera_id)


def cmd_detect(args):
    from corrugation.pipeline.vision import detect, presence

    calibration = (_camera_calibration(args, args.camera, f"--camera {args.camera!r}")
                   if args.camera else None)
    band = _band(args)
    model = presence.load_model(args.model) if args.model else presence.default_model()
    progress = display.progress("detect") if len(args.images) >= 20 and not args.json else None
    results = detect.analyze_paths(args.images, calibration, model=model,
                                   band_m=band, progress=progress)
    keys = ("path", "frame_ok", "reason", "ripple_present", "ripple_score",
            "wavelength_px", "wavelength_m")
    if args.json:
        _json([{key: result[key] for key in keys} for result in results])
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
    _print_table(("path", "verdict", "score", "wavelength_m", "wavelength_px", "reason"),
                 rows)
    return 0


#: Frames of a day from which ``ripples`` reports its progress on stderr.
RIPPLES_PROGRESS_FRAMES = 20


def _date(text):
    """argparse type: a ``YYYY-MM-DD`` calendar date in the years the history holds
    (``records.YEARS``)."""
    import datetime

    from corrugation.pipeline.ingest.records import year_outside
    try:
        if not re.fullmatch(r"\d{4}-\d{2}-\d{2}", text):
            raise ValueError
        day = datetime.date.fromisoformat(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a YYYY-MM-DD date: {text!r}") from None
    if year_outside(day.year):
        raise argparse.ArgumentTypeError(f"{text!r}: {year_outside(day.year)}")
    return day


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

    home, db = _paths(args)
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
    report = None if args.json else display.progress("ripples", unit="frames")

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
        _json(summary)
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

    home, db = _paths(args)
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


def cmd_conditions(args):
    from corrugation.pipeline import conditions
    from corrugation.pipeline import sites as site_configs
    from corrugation.pipeline.ingest import records
    home, db = _paths(args)
    site = site_configs.get_site(home, args.site)
    records.check_period(args.start, args.end, ("--start", "--end"), UserError)
    results = conditions.evaluate_site(db, site, args.start, args.end)
    if args.json:
        _json([{key: r[key] for key in conditions.JSON_KEYS} for r in results])
        return 0
    columns = ["date", "mode", "snow", "temperature", "traffic", "triggered", "severity",
               "hours"]
    _print_table(columns, [[r["date"], r["mode"], r["snow"], r["temperature"],
                            r["traffic"], "yes" if r["triggered"] else "no",
                            r["severity"], "-" if r["hours"] is None else r["hours"]]
                           for r in results])
    for r in results:
        if r["triggered"] or r["severity"] != "none":
            print(r["explanation"])
    print(f"stored in the view daily_conditions of {db}")
    return 0


def cmd_calibrate_conditions(args):
    import datetime

    from corrugation.pipeline import conditions_calibration as calibration
    from corrugation.pipeline import sites as site_configs
    from corrugation.pipeline.ingest import records
    home, db = _paths(args)
    site = site_configs.get_site(home, args.site)
    if args.start and args.end:
        records.check_period(args.start, args.end, ("--start", "--end"), UserError)
    labels = calibration.read_labels_csv(args.labels, site.id) if args.labels else None
    report, days = calibration.calibrate_site(db, site, args.start, args.end, labels)
    out = pathlib.Path(args.out) if args.out else home / "calibration" / f"{site.id}-conditions"
    report["files"] = calibration.write_evidence(report, days, out)
    changes = {k: e["proposed"] for k, e in report["model"]["proposal"].items() if e["changed"]}
    report["applied"] = bool(args.apply and changes)
    report["site_path"] = site.path
    cv = report["model"]["cv"]
    if report["applied"]:
        note = f"corrugation calibrate-conditions {datetime.date.today().isoformat()}"
        report["site_path"] = site_configs.write_thresholds(home, site.id, changes, note).path
    if args.json:
        _json(report)
        return 0
    rule = report["rule"]
    labelled = report["labels"]
    print(f"{site.id}, {report['period']['start'].isoformat()} to "
          f"{report['period']['end'].isoformat()}: {labelled['days']} labelled days "
          f"({labelled['ripple_days']} with ripples; labels from {labelled['source']})")
    scores = [("rule", "tp {tp}, fp {fp}, fn {fn}, tn {tn}".format(**rule)),
              ("precision, recall", ", ".join("-" if v is None else f"{v:.2f}"
                                              for v in (rule["precision"], rule["recall"]))),
              ("lead time", "- (no hit)" if not rule["lead_time_days"]["count"] else
               f"median {rule['lead_time_days']['median']:g} d over "
               f"{rule['lead_time_days']['count']} hits" + (
                   f"; median {rule['lead_time_h']['median']:.1f} h to the onset"
                   if rule["lead_time_h"]["count"] else "")),
              (f"{cv['folds']}-fold CV", "balanced accuracy tree {:.2f} vs rule {:.2f}; "
               "ROC AUC tree {:.2f} vs rule {:.2f}".format(
                   *(cv[k]["mean"] for k in ("tree_balanced_accuracy",
                                             "rule_balanced_accuracy", "tree_roc_auc",
                                             "rule_roc_auc"))))]
    width = max(len(name) for name, _ in scores)
    for name, value in scores:
        print(f"  {name:<{width}}  {value}")
    print("proposed thresholds:" if changes else "proposed thresholds: no change")
    for key, entry in report["model"]["proposal"].items():
        if entry["changed"]:
            print(f"  {key}: {entry['current']} -> {entry['proposed']} ({entry['note']})")
    if changes and not report["model"]["tree_beats_rule"]:
        print("  caution: in cross-validation the tree does not beat the current rule;"
              " more labelled days would tell")
    print(f"proposal and evidence in {out}")
    if report["applied"]:
        print(f"applied to {report['site_path']}")
    elif changes:
        print("the site config is unchanged (--apply writes the proposal into it)")
    return 0


def cmd_outlook(args):
    import datetime

    import pandas as pd

    from corrugation.pipeline import conditions
    from corrugation.pipeline import sites as site_configs
    from corrugation.pipeline.ingest.records import YEARS, year_outside
    home, db = _paths(args)
    site = site_configs.get_site(home, args.site)
    day = args.date or (datetime.datetime.now(site.zone).date() + datetime.timedelta(days=1))
    issued_before = None
    if args.issued_before:
        try:
            issued_before = pd.Timestamp(args.issued_before)
        except pd.errors.OutOfBoundsDatetime:
            issued_before = None
        except ValueError:
            raise UserError(f"--issued-before: not an ISO 8601 instant: "
                            f"{args.issued_before!r}") from None
        if issued_before is None or year_outside(issued_before.year):
            raise UserError(f"--issued-before {args.issued_before!r}: outside the years "
                            f"read ({YEARS[0]}-{YEARS[1]})")
        if issued_before.tzinfo is None:
            issued_before = issued_before.tz_localize(site.timezone)
    result = conditions.outlook(db, site, day, issued_before)
    if args.json:
        _json({key: result[key] for key in conditions.JSON_KEYS + conditions.OUTLOOK_JSON_KEYS})
        return 0
    print(f"{site.id} outlook for {day.isoformat()} (forecast issued "
          f"{result['issued_at'].tz_convert(site.timezone).isoformat()}; not an "
          f"observation)")
    _print_table(["date", "source", "snow", "temperature", "traffic", "triggered",
                  "severity", "hours"],
                 [[day, "forecast", result["snow"], result["temperature"], result["traffic"],
                   "yes" if result["triggered"] else "no", result["severity"],
                   result["hours"]]])
    print(result["explanation"])
    print(f"stored in the view conditions_outlook of {db}")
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
                                             progress=display.progress("train-detector", "frames"),
                                             paving_seed=args.seed)
        samples = labelled["samples"]
        recipe = training.recipe("train", args.frames, args.seed)
    if photos:
        print(f"measuring {len(photos)} labelled photos from {args.labels}", file=sys.stderr)
        measured = training.photo_windows(photos, workers=args.workers,
                                          progress=display.progress("labelled photos", "frames"))
        for path, reason in measured["skipped"]:
            _warn(f"{path}: skipped: {reason}")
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

    home, db = _paths(args)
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
        reporters.setdefault(label, display.progress(f"train-detector: {label}", "frames"))(
            done, total)

    try:
        trained = site_models.train_site_model(
            db, site, args.camera, synthetic_frames=frames, seed=args.seed,
            synthetic_weight=weight, extra_photos=extra,
            regularisation=args.regularisation, workers=args.workers, progress=progress)
    except site_models.NotEnoughLabels as exc:
        raise UserError(str(exc)) from None
    for path, reason in trained["skipped"]:
        _warn(f"{path}: skipped: {reason}")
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
    _print_table(("model", "roc_auc", "precision", "recall", "wavelength_error"), rows)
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



def build_parser():
    from corrugation.pipeline import store
    parser = _Parser(prog="corrugation",
                     description="Washboard corrugation on snowy and icy roads.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="run the lab-track spring-mass model once",
                         description="Run the paper's spring-mass model on the rotating "
                         "track (eqs. 1-8); defaults from Table 2.")
    sim.add_argument("--rpm", type=_finite, default=DEFAULTS.rpm,
                     help=f"track speed [rpm] (default {DEFAULTS.rpm:g})")
    _oscillator_arguments(sim)
    sim.add_argument("--duration", type=_finite, metavar="S", default=DEFAULTS.duration_s,
                     help=f"simulated time [s] (default {DEFAULTS.duration_s:g})")
    sim.add_argument("--dt", type=_finite, metavar="S", default=DEFAULTS.dt_s,
                     help=f"time step [s] (default {DEFAULTS.dt_s:g})")
    sim.add_argument("--seed", type=int, default=0, help="seed of the initial noise")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(handler=cmd_simulate)
    _register_rig_command(sub)
    _register_road_commands(sub)

    rep = sub.add_parser("reproduce", help="rerun the paper's Fig. 12-14 study",
                         description="Rerun the paper's numerical study and compare "
                         "with its fits; writes Figs. 12-14 into the output directory.")
    rep.add_argument("--seeds", type=_count, default=5,
                     help=f"seeds of the initial noise per point (default 5, at most "
                     f"{REPRODUCE_MAX_SEEDS:,})")
    _figure_arguments(rep)
    rep.set_defaults(handler=cmd_reproduce)

    ana = sub.add_parser("analyze-profile",
                         help="wave number and growth of a rig record, or a road profile",
                         description="Analyse a sand-height record of the rotating "
                         "track: a time series (time, height) with the track speed, or a "
                         "spatial profile (distance, height); or one road profile "
                         "(distance, height) from a laser or drone survey.")
    ana.add_argument("file", help="CSV or whitespace-separated text")
    speed = ana.add_mutually_exclusive_group()
    speed.add_argument("--rpm", type=_finite, help="track speed [rpm]")
    speed.add_argument("--speed-m-s", type=_finite, metavar="V", help="track speed [m/s]")
    ana.add_argument("--track-length-m", type=_finite, metavar="L",
                     help=f"length of one revolution [m] (default "
                     f"{DEFAULTS.circumference_m:.4f}, the rig's 50 cm diameter)")
    ana.add_argument("--kind", choices=("time", "distance", "road"),
                     help="time or distance: a rig record split into revolutions; road: "
                     "one road profile (distance, height). Default: time if the header "
                     "says so or a speed is given; otherwise road, unless "
                     "--track-length-m is given and the record covers a revolution")
    ana.add_argument("--long-wave-cutoff-m", type=_finite, metavar="L",
                     help="remove waves longer than this before measuring [m] (default: "
                     "road, the shorter of 2 m and half the profile; a revolution, half "
                     "the track)")
    ana.add_argument("--band", nargs=2, type=_finite, default=WAVELENGTH_BAND_M,
                     metavar=("MIN_M", "MAX_M"),
                     help="wavelengths searched for the dominant wave [m] (default "
                     f"{WAVELENGTH_BAND_M[0]:g} {WAVELENGTH_BAND_M[1]:g}, the wheel-rig "
                     "validation band; the paper's 1.57 m rig makes shorter ripples "
                     "from about 3.5 Hz at 9 rpm)")
    ana.add_argument("--height-unit", choices=("m", "cm", "mm", "um"),
                     help="unit of the heights when the header does not say (default m)")
    ana.add_argument("--compare-simulation", action="store_true",
                     help="also simulate the same settings and overlay (Fig. 11)")
    _oscillator_arguments(ana)
    _figure_arguments(ana)
    ana.set_defaults(handler=cmd_analyze_profile)

    ing = sub.add_parser("ingest", help="load weather, traffic or photos into the history",
                         description="Load input files into the DuckDB history; the "
                         "format is detected unless --format is given. Prints accepted / "
                         "flagged / rejected counts per input.")
    ing.add_argument("kind", choices=("weather", "traffic", "photos"))
    ing.add_argument("paths", nargs="+", metavar="PATH",
                     help="input files (for photos: directories of frames)")
    ing.add_argument("--site", required=True, help="site id (see corrugation sites)")
    ing.add_argument("--camera", help="camera id, for photos")
    ing.add_argument("--format", help="force a format: jma-obsdl, jma-etrn, sukayu, "
                     "ghcn-long, ghcn-dly, canonical (weather); uci-hourly, passages, "
                     "canonical (traffic); frames (photos)")
    ing.add_argument("--json", action="store_true", help="print one JSON object")
    _home_arguments(ing)
    ing.set_defaults(handler=cmd_ingest)

    qry = sub.add_parser("query", help="run read-only SQL on the history",
                         description="Run read-only SQL on the history: the views "
                         "weather_hourly, weather_daily, traffic_hourly, photos, "
                         "ripple_timeline, ripple_days, daily_conditions, conditions_outlook, "
                         "weather_forecast_hourly, risk_daily, frame_labels, "
                         "detector_models, nightly_runs, ingest_runs, rejected_inputs "
                         "(docs/SCHEMA.md).",
                         epilog="Exit codes: 0 the rows were printed; 2 the query was "
                         "refused or failed (one line on stderr); 65 the history is not a "
                         "DuckDB database; 75 the history stayed "
                         "locked by a writer (the nightly flow) for the whole wait of a few "
                         "seconds (corrugation.pipeline.store.READER_WAIT_S): retry in "
                         "a moment. A query is stopped after 60 s, or when it needs more "
                         f"than {store.QUERY_MEMORY_LIMIT} of memory (exit 2), so that it "
                         "cannot hold off the nightly writes; it never writes, not even "
                         "temporary files. Control characters in the table's cells are "
                         "shown as escapes (\\x1b).")
    qry.add_argument("sql", help="SQL text, e.g. \"SELECT * FROM weather_daily LIMIT 5\"")
    qry.add_argument("--format", choices=("table", "csv", "json"), default="table")
    qry.add_argument("--max-rows", type=int, metavar="N", default=store.QUERY_MAX_ROWS,
                     help=f"rows returned at most (default {store.QUERY_MAX_ROWS:,}, up to "
                     f"{store.QUERY_MAX_ROWS_LIMIT:,}); a result with more says it was "
                     "capped (the table's last line, a warning on stderr for csv and "
                     "json)")
    _home_arguments(qry)
    qry.set_defaults(handler=cmd_query)

    sit = sub.add_parser("sites", help="list sites, or add one",
                         description="List the site configurations, or create one with "
                         "default thresholds: corrugation sites add SITE --timezone TZ.")
    sit.add_argument("action", nargs="?", choices=("list", "add"), default="list")
    sit.add_argument("site", nargs="?", help="id of the site to add")
    sit.add_argument("--timezone", metavar="TZ", help="IANA time zone, e.g. Asia/Tokyo")
    sit.add_argument("--name", metavar="TEXT", help="human name of the site")
    sit.add_argument("--json", action="store_true", help="print JSON")
    _home_arguments(sit)
    sit.set_defaults(handler=cmd_sites)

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
                     type=_numbers(4, "u,v,x,y"),
                     help="four marks: image column,row [px] and road x,y [m], e.g. "
                     "412,655,-3.5,10 (road x, y in any planar frame in metres)")
    cal.add_argument("--polygon", nargs="+", metavar="U,V", type=_numbers(2, "u,v"),
                     help="road region to analyse, at least 3 image column,row [px] "
                     "(default: the convex hull of the four points)")
    cal.add_argument("--travel", metavar="DX,DY", type=_numbers(2, "dx,dy"),
                     default=(0.0, 1.0),
                     help="travel direction in road coordinates (default 0,1: along +y)")
    cal.add_argument("--preview", metavar="PATH",
                     help="preview PNG (default HOME/calibration/SITE-CAMERA-preview.png)")
    _home_arguments(cal)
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
    det.add_argument("--band", nargs=2, type=_finite, default=(0.2, 1.5),
                     metavar=("MIN_M", "MAX_M"),
                     help="corrugation band [m] for calibrated cameras (default 0.2 1.5)")
    det.add_argument("--model", metavar="PATH",
                     help="presence model file (default: the shipped one)")
    _home_arguments(det)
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
    rip.add_argument("--date", required=True, type=_date, metavar="YYYY-MM-DD",
                     help="the site's local date")
    rip.add_argument("--evidence-dir", metavar="DIR",
                     help="where the evidence JPEGs go (default: beside the database, "
                     "evidence/SITE/CAMERA/DATE)")
    rip.add_argument("--model", metavar="PATH",
                     help="presence model file (default: the shipped one)")
    rip.add_argument("--json", action="store_true", help="print one JSON object")
    _home_arguments(rip)
    rip.set_defaults(handler=cmd_ripples)

    cnd = sub.add_parser(
        "conditions", help="evaluate the field study's snow, temperature and traffic test",
        description="Evaluate each local date of a site from the history against the "
        "paper's conditions (snow depth above 55 cm after fresh snowfall and a declining "
        "accumulation; air temperature in [-2, 0] degC; traffic from 70 vehicles/h, "
        "strong above 140), hourly where hourly weather exists and daily otherwise. "
        "Thresholds come from the site config. Results go to the view daily_conditions "
        "(re-evaluating a date replaces its row).")
    cnd.add_argument("--site", required=True, help="site id (see corrugation sites)")
    cnd.add_argument("--start", required=True, type=_date, metavar="YYYY-MM-DD",
                     help="first local date")
    cnd.add_argument("--end", required=True, type=_date, metavar="YYYY-MM-DD",
                     help="last local date (inclusive)")
    cnd.add_argument("--json", action="store_true",
                     help="print a JSON list, one object per date")
    _home_arguments(cnd)
    cnd.set_defaults(handler=cmd_conditions)

    cac = sub.add_parser(
        "calibrate-conditions", help="score the conditions rule on labelled days and "
        "propose thresholds",
        description="Score the site's conditions rule against labelled days (the "
        "cameras' ripple days, or --labels CSV): confusion matrix, precision, recall and "
        "lead time; fit a shallow decision tree on daily aggregates with "
        "cross-validation and propose recalibrated thresholds. Writes proposal.toml, "
        "evidence.json, days.csv and tree.txt; the site config changes only with "
        "--apply.")
    cac.add_argument("--site", required=True, help="site id (see corrugation sites)")
    cac.add_argument("--start", type=_date, metavar="YYYY-MM-DD",
                     help="first local date (default: the first labelled date)")
    cac.add_argument("--end", type=_date, metavar="YYYY-MM-DD",
                     help="last local date, inclusive (default: the last labelled date)")
    cac.add_argument("--labels", metavar="CSV",
                     help="labelled days: columns date, ripples (1/0, true/false, "
                     "yes/no) and optionally site (default: the view ripple_days)")
    cac.add_argument("--apply", action="store_true",
                     help="write the proposed thresholds into the site config (a shipped "
                     "site is copied to HOME/sites first)")
    cac.add_argument("--out", metavar="DIR",
                     help="where the proposal and evidence go (default "
                     "HOME/calibration/SITE-conditions)")
    cac.add_argument("--json", action="store_true", help="print one JSON object")
    _home_arguments(cac)
    cac.set_defaults(handler=cmd_calibrate_conditions)

    out = sub.add_parser(
        "outlook", help="the conditions outlook of a day from the latest weather forecast",
        description="Run the conditions engine on the newest ingested forecast (canonical "
        "weather CSV with issued_at and kind = forecast) of a local date, with the "
        "observations known at the issue time for the look-back windows. Shown and "
        "stored apart from the observations (view conditions_outlook).")
    out.add_argument("--site", required=True, help="site id (see corrugation sites)")
    out.add_argument("--date", type=_date, metavar="YYYY-MM-DD",
                     help="local date forecast (default: tomorrow at the site)")
    out.add_argument("--issued-before", metavar="ISO8601",
                     help="use the newest forecast issued at or before this instant "
                     "(without an offset: the site's local time)")
    out.add_argument("--json", action="store_true", help="print one JSON object")
    _home_arguments(out)
    out.set_defaults(handler=cmd_outlook)

    lab = sub.add_parser(
        "label", help="label a site's own frames in a local web page",
        description="Serve a labelling page on 127.0.0.1: the catalogued frames of the "
        "chosen days with the detector's score, wavelength and frame-QC reason, the "
        "least sure first, and the day's ripple timeline; mark each as ripples, no "
        "ripples or unusable with a click or a key. Each mark is saved at once in the "
        "history (view frame_labels); train-detector --site trains on them.")
    lab.add_argument("--site", required=True, help="site id (see corrugation sites)")
    lab.add_argument("--camera", help="only this camera (default: every camera)")
    lab.add_argument("--date", type=_date, metavar="YYYY-MM-DD",
                     help="the local day (default: the newest day with frames)")
    lab.add_argument("--start", type=_date, metavar="YYYY-MM-DD", help="first local day")
    lab.add_argument("--end", type=_date, metavar="YYYY-MM-DD",
                     help="last local day (inclusive)")
    lab.add_argument("--port", type=int, default=LABEL_PORT,
                     help=f"port on 127.0.0.1 (default {LABEL_PORT})")
    lab.add_argument("--labeller", help="who labels (default: the user name)")
    _home_arguments(lab)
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
    trn.add_argument("--synthetic-weight", type=_finite, metavar="W",
                     help="with --site: total weight of the rendered frames against the "
                     "labelled ones (default 0.5, site_models.SYNTHETIC_WEIGHT)")
    trn.add_argument("--seed", type=int, default=0, help="seed of the recipe (default 0)")
    trn.add_argument("--version", help="version written to the file (default: today)")
    trn.add_argument("--regularisation", type=_finite, default=1.0,
                     help="inverse L2 strength C of the logistic regression (default 1)")
    trn.add_argument("--labels", metavar="CSV",
                     help="labelled photos to train on as well: columns path, "
                     "ripple_present (true/false) and optionally camera (SITE:CAM, a "
                     "calibrated camera); paths relative to the CSV")
    trn.add_argument("--workers", type=int, help="processes (default: all CPUs)")
    _home_arguments(trn)
    trn.set_defaults(handler=cmd_train_detector)

    from corrugation.flows import commands as flow_commands
    flow_commands.add_commands(sub, _home_arguments, _date)
    return parser


def main(argv=None):
    """Entry point of the ``corrugation`` console script: the exit code.

    Every failure is one line on stderr with its cause and the code of
    :func:`corrugation.errors.exit_code`; warnings of skipped things (a site file
    that does not parse) are one line each.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("default", errors.CorrugationWarning)
        shown = warnings.showwarning

        def show(message, category, *args, **kwargs):
            if issubclass(category, errors.CorrugationWarning):
                _warn(message)
            else:
                shown(message, category, *args, **kwargs)
        warnings.showwarning = show
        try:
            args = build_parser().parse_args(argv)
            return args.handler(args)
        except KeyboardInterrupt:
            print("corrugation: error: interrupted (SIGINT)", file=sys.stderr)
            return errors.INTERRUPTED
        except Exception as exc:
            code = errors.exit_code(exc)
            if code == errors.SOFTWARE and os.environ.get("CORRUGATION_DEBUG") == "1":
                raise
            text = str(exc) if code != errors.SOFTWARE else (
                f"internal error, please report it ({type(exc).__name__}: {exc}); "
                "CORRUGATION_DEBUG=1 shows the traceback")
            print(f"corrugation: error: {visible(one_line(text))}", file=sys.stderr)
            return code


if __name__ == "__main__":
    sys.exit(main())
