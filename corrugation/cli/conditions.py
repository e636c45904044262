"""The conditions commands: conditions, calibrate-conditions, outlook."""

import pathlib

from corrugation.cli import arguments, output
from corrugation.errors import UserError


def cmd_conditions(args):
    from corrugation.pipeline import conditions
    from corrugation.pipeline import sites as site_configs
    from corrugation.pipeline.ingest import records
    home, db = arguments.home_paths(args)
    site = site_configs.get_site(home, args.site)
    records.check_period(args.start, args.end, ("--start", "--end"), UserError)
    results = conditions.evaluate_site(db, site, args.start, args.end)
    if args.json:
        output.print_json([{key: r[key] for key in conditions.JSON_KEYS} for r in results])
        return 0
    columns = ["date", "mode", "snow", "temperature", "traffic", "triggered", "severity",
               "hours"]
    output.print_table(columns, [[r["date"], r["mode"], r["snow"], r["temperature"],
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
    home, db = arguments.home_paths(args)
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
        output.print_json(report)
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
    home, db = arguments.home_paths(args)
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
        output.print_json({key: result[key] for key in conditions.JSON_KEYS + conditions.OUTLOOK_JSON_KEYS})
        return 0
    print(f"{site.id} outlook for {day.isoformat()} (forecast issued "
          f"{result['issued_at'].tz_convert(site.timezone).isoformat()}; not an "
          f"observation)")
    output.print_table(["date", "source", "snow", "temperature", "traffic", "triggered",
                  "severity", "hours"],
                 [[day, "forecast", result["snow"], result["temperature"], result["traffic"],
                   "yes" if result["triggered"] else "no", result["severity"],
                   result["hours"]]])
    print(result["explanation"])
    print(f"stored in the view conditions_outlook of {db}")
    return 0


def register(sub):
    """The conditions commands on the CLI's subparsers."""
    cnd = sub.add_parser(
        "conditions", help="evaluate the field study's snow, temperature and traffic test",
        description="Evaluate each local date of a site from the history against the "
        "paper's conditions (snow depth above 55 cm after fresh snowfall and a declining "
        "accumulation; air temperature in [-2, 0] degC; traffic from 70 vehicles/h, "
        "strong above 140), hourly where hourly weather exists and daily otherwise. "
        "Thresholds come from the site config. Results go to the view daily_conditions "
        "(re-evaluating a date replaces its row).")
    cnd.add_argument("--site", required=True, help="site id (see corrugation sites)")
    cnd.add_argument("--start", required=True, type=arguments.date, metavar="YYYY-MM-DD",
                     help="first local date")
    cnd.add_argument("--end", required=True, type=arguments.date, metavar="YYYY-MM-DD",
                     help="last local date (inclusive)")
    cnd.add_argument("--json", action="store_true",
                     help="print a JSON list, one object per date")
    arguments.home_arguments(cnd)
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
    cac.add_argument("--start", type=arguments.date, metavar="YYYY-MM-DD",
                     help="first local date (default: the first labelled date)")
    cac.add_argument("--end", type=arguments.date, metavar="YYYY-MM-DD",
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
    arguments.home_arguments(cac)
    cac.set_defaults(handler=cmd_calibrate_conditions)

    out = sub.add_parser(
        "outlook", help="the conditions outlook of a day from the latest weather forecast",
        description="Run the conditions engine on the newest ingested forecast (canonical "
        "weather CSV with issued_at and kind = forecast) of a local date, with the "
        "observations known at the issue time for the look-back windows. Shown and "
        "stored apart from the observations (view conditions_outlook).")
    out.add_argument("--site", required=True, help="site id (see corrugation sites)")
    out.add_argument("--date", type=arguments.date, metavar="YYYY-MM-DD",
                     help="local date forecast (default: tomorrow at the site)")
    out.add_argument("--issued-before", metavar="ISO8601",
                     help="use the newest forecast issued at or before this instant "
                     "(without an offset: the site's local time)")
    out.add_argument("--json", action="store_true", help="print one JSON object")
    arguments.home_arguments(out)
    out.set_defaults(handler=cmd_outlook)
