"""The history commands: ingest, query, sites."""

import json
import sys

from corrugation.cli import arguments, output
from corrugation.display import visible
from corrugation.errors import UserError
from corrugation.pipeline import store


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
    home, db = arguments.home_paths(args)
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
        output.print_json({"database": str(db), "inputs": [r.to_dict() for r in reports],
               "accepted": sum(r.accepted for r in reports),
               "flagged": sum(r.flagged for r in reports),
               "rejected": sum(r.rejected for r in reports)})
    return 1 if any(r.error for r in reports) else 0


def cmd_query(args):
    from corrugation.pipeline import store
    _, db = arguments.home_paths(args)
    with store.open_query(db, args.sql, max_rows=args.max_rows) as result:
        rows = result.rows()
        if args.format == "json":
            _print_json_rows(result.columns, rows)
        elif args.format == "csv":
            import csv
            writer = csv.writer(sys.stdout)
            writer.writerow(result.columns)
            writer.writerows([output.cell_text(v) for v in row] for row in rows)
        else:
            shown = [row for _, row in zip(range(QUERY_TABLE_ROWS), rows)]
            total = len(shown) + sum(1 for _ in rows)
            output.print_table(result.columns, shown, total=total,
                         capped=result.capped and args.max_rows)
    if result.capped and args.format != "table":
        output.warn(f"output capped at {args.max_rows:,} rows: the query has more; narrow it "
              f"(WHERE, LIMIT) or raise --max-rows (up to "
              f"{store.QUERY_MAX_ROWS_LIMIT:,})")
    return 0


#: Rows ``query`` prints as a table (the rest are counted: ``--format csv`` gives all).
QUERY_TABLE_ROWS = 200


def _print_json_rows(columns, rows):
    """The rows as one JSON list of objects, written as they stream in."""
    sys.stdout.write("[")
    for index, row in enumerate(rows):
        item = {name: output.json_value(value) for name, value in zip(columns, row)}
        sys.stdout.write((", " if index else "") + json.dumps(item, allow_nan=False))
    sys.stdout.write("]\n")


def cmd_sites(args):
    from corrugation.pipeline import sites as site_configs
    home, _ = arguments.home_paths(args)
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
        output.print_json([{"id": s.id, "name": s.name, "timezone": s.timezone,
                "stations": list(s.station_names), "cameras": list(s.cameras),
                "thresholds": s.thresholds, "path": s.path} for s in listed.values()])
        return 0
    for s in listed.values():
        cameras = ", ".join(s.cameras) or "no cameras"
        print(f"{s.id:<20} {s.timezone:<18} {visible(s.name)} ({visible(cameras)}; "
              f"{visible(s.path)})")
    return 0


def register(sub):
    """The history commands on the CLI's subparsers."""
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
    arguments.home_arguments(ing)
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
    arguments.home_arguments(qry)
    qry.set_defaults(handler=cmd_query)

    sit = sub.add_parser("sites", help="list sites, or add one",
                         description="List the site configurations, or create one with "
                         "default thresholds: corrugation sites add SITE --timezone TZ.")
    sit.add_argument("action", nargs="?", choices=("list", "add"), default="list")
    sit.add_argument("site", nargs="?", help="id of the site to add")
    sit.add_argument("--timezone", metavar="TZ", help="IANA time zone, e.g. Asia/Tokyo")
    sit.add_argument("--name", metavar="TEXT", help="human name of the site")
    sit.add_argument("--json", action="store_true", help="print JSON")
    arguments.home_arguments(sit)
    sit.set_defaults(handler=cmd_sites)
