"""The road-mode commands: risk, vehicle-study, speed-study, fit-site."""

import math

from corrugation import display, errors
from corrugation.cli import arguments, output
from corrugation.errors import UserError


#: ``vehicle-study``'s budgets. A point simulates ``--passages`` traversals of the
#: 20 m road (2,500 cells) for each of ``suspension.DEFAULT_SEEDS`` seeds: the
#: default 12 points x 300 passages take about 8 s of one core, so the budget of
#: traversals (points x passages), 55 x the default, is about 4 minutes on 2 cores.
STUDY_MAX_POINTS = 200


STUDY_MAX_PASSAGES = 10_000


STUDY_MAX_TRAVERSALS = 200_000


def cmd_risk(args):
    from corrugation.pipeline import risk
    from corrugation.pipeline import sites as site_configs
    home, db = arguments.home_paths(args)
    site = site_configs.get_site(home, args.site)
    result = risk.assess_day(db, site, args.date, progress=None if args.json else
                             display.ProgressReport("risk"))
    if args.json:
        output.print_json(result)
        return 0
    low, high = result["height_band_m"]
    print(f"{result['site']} {result['date']}: risk {result['risk_level']}"
          f" (triggered: {'yes' if result['triggered'] else 'no'})")
    if result["triggered"]:
        wavelength = result["predicted_wavelength_m"]
        rows = [("predicted height", f"{output.mm(result['predicted_height_m'])}"
                 f" (10-90 %: {output.mm(low)} to {output.mm(high)})"),
                ("predicted wavelength", "-" if wavelength is None else f"{wavelength:.2f} m"),
                ("passages to hazard", f"{result['passages_to_hazard'] or 'not reached'}"
                 f" (hazard {output.mm(result['hazard_height_m'])})"),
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
        output.print_json(study)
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
                        "cli.road.STUDY_MAX_POINTS")
    errors.check_budget("--passages", passages, STUDY_MAX_PASSAGES, "passages",
                        "cli.road.STUDY_MAX_PASSAGES")
    errors.check_budget("--points x --passages", points * passages,
                        STUDY_MAX_TRAVERSALS, "traversals",
                        "cli.road.STUDY_MAX_TRAVERSALS: about 4 minutes on 2 cores")


def _study_size_arguments(parser, swept, each, points, passages):
    """``--points`` and ``--passages`` of a study, with the budgets
    :func:`_check_study_size` holds them to."""
    parser.add_argument("--points", type=arguments.count, default=points,
                        help=f"{swept} swept (default {points}, at most {STUDY_MAX_POINTS})")
    parser.add_argument("--passages", type=arguments.count, default=passages,
                        help=f"passages per {each} (default {passages}, at most "
                        f"{STUDY_MAX_PASSAGES:,}; points x passages at most "
                        f"{STUDY_MAX_TRAVERSALS:,})")


def cmd_speed_study(args):
    from corrugation.model import speed
    _check_study_size(args.points, args.passages)
    study = speed.speed_study(args.speed_range, points=args.points, passages=args.passages,
                              progress=None if args.json
                              else display.ProgressReport("speed-study", "speeds"))
    if args.json:
        output.print_json(study)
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
    home, db = arguments.home_paths(args)
    site = site_configs.get_site(home, args.site)
    fit = snow_fit.fit_site(db, site, progress=None if args.json
                            else display.ProgressReport("fit-site", "points"))
    written = None
    if not args.dry_run:
        dates = [o["date"] for o in fit["observations"]]
        note = (f"corrugation fit-site {datetime.date.today().isoformat()}, "
                f"{len(dates)} day(s) {dates[0]}..{dates[-1]}")
        written = site_configs.write_snow(home, site.id, fit["snow"], note).path
    if args.json:
        output.print_json({"site": site.id, "observations": [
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


def register(sub):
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
    rsk.add_argument("--date", required=True, type=arguments.date, metavar="YYYY-MM-DD",
                     help="the site's local date")
    rsk.add_argument("--json", action="store_true", help="print one JSON object")
    arguments.home_arguments(rsk)
    rsk.set_defaults(handler=cmd_risk)

    veh = sub.add_parser(
        "vehicle-study", help="Fig. 14 for a road vehicle: ripples against suspension",
        description="Sweep a road vehicle's suspension frequency (eq. 7 of its body), "
        "simulate the wheel on that suspension and its tyre (wheel hop), count the "
        "ripples it leaves on the default snow, fit eq. 8 (n = alpha f^beta) and give "
        "the suspension band with the lowest ripples.")
    veh.add_argument("--frequency-range", type=arguments.frequency_range, metavar="LOW:HIGH",
                     default=suspension.DEFAULT_FREQUENCY_RANGE_HZ,
                     help="suspension frequencies [Hz] (default 1:5.6, the paper's Fig. 14)")
    veh.add_argument("--speed-kmh", type=arguments.finite, metavar="V",
                     default=suspension.DEFAULT_SPEED_KMH,
                     help=f"vehicle speed [km/h] (default {suspension.DEFAULT_SPEED_KMH:g},"
                     " the default fleet's car at a gate)")
    _study_size_arguments(veh, "frequencies", "frequency", suspension.DEFAULT_POINTS,
                          suspension.DEFAULT_PASSAGES)
    veh.add_argument("--mass-kg", type=arguments.finite, default=road.REFERENCE_SPRUNG_MASS_KG,
                     help="quarter-car sprung mass [kg] (default "
                     f"{road.REFERENCE_SPRUNG_MASS_KG:g}, a car)")
    veh.add_argument("--damping-ratio", type=arguments.finite, default=0.3,
                     help="suspension damping ratio [-] (default 0.3)")
    veh.add_argument("--unsprung-mass-kg", type=arguments.finite,
                     default=road.REFERENCE_UNSPRUNG_MASS_KG,
                     help="unsprung mass of a wheel [kg] (default "
                     f"{road.REFERENCE_UNSPRUNG_MASS_KG:g})")
    veh.add_argument("--tyre-stiffness", type=arguments.finite, metavar="N_PER_M",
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
    spd.add_argument("--speed-range", type=arguments.speed_range, metavar="LOW:HIGH",
                     default=speed.DEFAULT_SPEED_RANGE_KMH,
                     help="speeds [km/h] (default {:g}:{:g})".format(
                         *speed.DEFAULT_SPEED_RANGE_KMH))
    _study_size_arguments(spd, "speeds", "speed", speed.DEFAULT_POINTS,
                          speed.DEFAULT_PASSAGES)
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
    arguments.home_arguments(fit)
    fit.set_defaults(handler=cmd_fit_site)
