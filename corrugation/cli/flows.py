"""The flow commands: ``nightly``, ``backfill``, ``serve`` and ``demo``.

Each imports Prefect only when it runs (Prefect must see its settings,
:func:`corrugation.flows.prefect_environment`, before its first import); the other
commands never import it.

Each creates the data home if it does not exist yet (or says in one line why it
cannot, exit 73), and stops cleanly on SIGTERM or SIGINT
(:mod:`corrugation.flows.stopping`): the night in progress is logged as not
complete, Prefect's temporary server stops with the command, and the exit code is
143 or 130.
"""

import contextlib
import functools
import json
import logging
import sys

from corrugation import errors
from corrugation.cli import arguments
from corrugation.errors import UserError
from corrugation.flows import prefect_environment, stopping
from corrugation.pipeline import night
from corrugation.pipeline import paths, sites
from corrugation.pipeline.ingest import records

#: The nightly schedule served by default: 02:00 in each site's own time zone.
DEFAULT_CRON = "0 2 * * *"

#: Nights a backfill runs without ``--max-nights``: a year and a day. A longer
#: range is most likely a typo (1900-2100 would start 73,000 nights, each with a
#: Prefect flow run of several seconds), so it must be asked for.
BACKFILL_MAX_NIGHTS = 366

#: The demo's data home, relative to the working directory.
DEMO_HOME = "corrugation-demo"


def register(sub):
    """The flow commands on the CLI's subparsers."""

    def runner_arguments(parser):
        parser.add_argument("--runner", choices=("threads", "dask"), default="threads",
                            help="task runner for the frame analysis: threads on this"
                                 " machine (default; the detector's process pool uses"
                                 " every core) or a Dask cluster")
        parser.add_argument("--dask-address", metavar="ADDRESS",
                            help="scheduler of an existing Dask cluster (with --runner"
                                 " dask; default: a local cluster of 2 workers)")
        parser.add_argument("--reports", metavar="DIR",
                            help="reports folder (default HOME/reports)")

    nig = sub.add_parser("nightly", help="run the nightly flow once",
                         description="Take in the drop folders' new files, analyse the "
                         "day's frames, evaluate the conditions, assess the risk and "
                         "write the report, for one local date (default: yesterday in "
                         "each site's time zone).")
    nig.add_argument("--site", help="the site (default: every site with a drop folder)")
    nig.add_argument("--date", type=arguments.date, help="local date YYYY-MM-DD")
    nig.add_argument("--force", action="store_true",
                     help="recompute a night the run log has as complete")
    nig.add_argument("--json", action="store_true", help="print JSON")
    runner_arguments(nig)
    arguments.home_arguments(nig)
    nig.set_defaults(handler=cmd_nightly)

    bak = sub.add_parser("backfill", help="run the nightly flow over a date range",
                         description="The nightly flow for each local date from --start "
                         "to --end, skipping nights already complete unless --force.")
    bak.add_argument("--site", required=True)
    bak.add_argument("--start", required=True, type=arguments.date)
    bak.add_argument("--end", required=True, type=arguments.date)
    bak.add_argument("--force", action="store_true")
    bak.add_argument("--max-nights", type=int, metavar="N",
                     help=f"run up to N nights (a range of more than "
                          f"{BACKFILL_MAX_NIGHTS} nights needs it)")
    bak.add_argument("--json", action="store_true", help="print JSON")
    runner_arguments(bak)
    arguments.home_arguments(bak)
    bak.set_defaults(handler=cmd_backfill)

    srv = sub.add_parser("serve", help="serve the nightly deployments on their schedule",
                         description="Serve one nightly deployment per site, run by cron "
                         "in the site's time zone (default 02:00); the schedules stay "
                         "active when this stops. docs/OPERATIONS.md: systemd and a "
                         "standalone Prefect server.")
    srv.add_argument("--site", action="append",
                     help="a site to serve (repeatable; default every site)")
    srv.add_argument("--cron", default=DEFAULT_CRON,
                     help=f"cron schedule in each site's time zone (default {DEFAULT_CRON!r})")
    srv.add_argument("--reports", metavar="DIR", help="reports folder (default HOME/reports)")
    arguments.home_arguments(srv)
    srv.set_defaults(handler=cmd_serve)

    dem = sub.add_parser("demo", help="generate the sample season and run it end to end",
                         description="Generate the embedded sample season (a Sapporo-like"
                         " fortnight at the toll gate: weather, traffic, two cameras), "
                         "ingest it through the drop folders, run the nightly flow for "
                         "each day and print where the reports and the history are.")
    dem.add_argument("--home", metavar="DIR", default=DEMO_HOME,
                     help=f"the demo's data home (default ./{DEMO_HOME}; not your own "
                          "data home, which the demo leaves alone)")
    dem.add_argument("--db", metavar="PATH",
                     help="history database (default HOME/history.duckdb)")
    dem.set_defaults(handler=cmd_demo)


def _sites_to_run(home, site_id):
    known = sites.list_sites(home)
    if site_id:
        return [sites.get_site(home, site_id)]
    chosen = [s for s in known.values() if (home / "drop" / s.id).is_dir()]
    if not chosen:
        raise UserError(f"no site has a drop folder under {home / 'drop'}: give --site")
    return chosen


@contextlib.contextmanager
def _dask_address(args):
    """The Dask scheduler to use (None for threads), a local cluster started if asked."""
    if args.runner != "dask":
        yield None
        return
    if args.dask_address:
        yield args.dask_address
        return
    import logging

    from distributed import LocalCluster
    # The cluster's start and stop are not the user's business; its errors are.
    logging.getLogger("distributed").setLevel(logging.WARNING)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.WARNING) as cluster:
        yield cluster.scheduler_address


class _ReportedByTheCommand(logging.Filter):
    """Drop Prefect's log of a flow run failed by one of our errors (with its
    traceback): the command reports that error itself, in one line."""

    def filter(self, record):
        raised = record.exc_info[1] if record.exc_info else None
        return not isinstance(raised, errors.CorrugationError)


def _stoppable(command):
    """Run a flow command with the stop handlers in place (SIGTERM, SIGINT), and
    its errors in one line (not also in Prefect's log of the failed flow run)."""
    @functools.wraps(command)
    def run(args):
        stopping.reset()
        flow_runs = logging.getLogger("prefect.flow_runs")
        reported = _ReportedByTheCommand()
        flow_runs.addFilter(reported)
        with stopping.on_signals():
            try:
                return command(args)
            except BaseException as exc:
                # Prefect's own SIGTERM handler, if a signal met it between a flow
                # engine's start and our flow body, raises TerminationSignal.
                if type(exc).__name__ == "TerminationSignal":
                    raise errors.Interrupted(exc.signal) from None
                raise
            finally:
                flow_runs.removeFilter(reported)
    return run


def _home(args):
    """(data home, database) of a flow command, the home created, Prefect set up."""
    home, db = paths.locations(args.home, args.db)
    prefect_environment(home)
    return home, db


@_stoppable
def cmd_nightly(args):
    home, db = _home(args)
    from corrugation.flows import nightly as flows
    chosen = _sites_to_run(home, args.site)
    summaries = []
    with _dask_address(args) as address:
        for site in chosen:
            day = args.date or night.yesterday(site.timezone)
            summaries.append(_run_night(flows, site.id, day, home, db, args, address))
            if summaries[-1]["stopped"]:
                break
    if args.json:
        print(json.dumps(summaries, indent=2))
    else:
        for summary in summaries:
            _print_night(summary)
    stopping.raise_if_stopped(summaries)
    return 0 if all(s["complete"] for s in summaries) else 1


def _run_night(flows, site_id, day, home, db, args, address):
    night_flow = flows.nightly if address is None else flows.nightly.with_options(
        task_runner=flows.dask_runner(address))
    try:
        return night_flow(site_id, day.isoformat(), home=str(home), db=str(db),
                          reports=args.reports, force=args.force,
                          in_process=address is not None)
    except night.NightBusy as exc:
        raise UserError(str(exc))


def _print_night(summary):
    state = ("skipped (already complete; --force recomputes)" if summary["skipped"]
             else f"stopped by {summary['stopped']}" if summary.get("stopped")
             else "complete" if summary["complete"] else "incomplete")
    print(f"{summary['site']} {summary['date']}: {state}")
    if summary["skipped"]:
        return
    for camera, counts in summary["frames"].items():
        print(f"  camera {camera}: {counts['frames']} frames, {counts['unusable']} unusable")
    triggered = {None: "not evaluated", True: "triggered", False: "not triggered"}
    print(f"  conditions: {triggered[summary['triggered']]}; risk: "
          f"{summary['risk_level'] or 'not assessed'}")
    for item in summary["missing"]:
        print(f"  missing: {item}")
    if summary["report"]:
        print(f"  report: {summary['report']}")


@_stoppable
def cmd_backfill(args):
    home, db = paths.locations(args.home, args.db)
    records.check_period(args.start, args.end, ("--start", "--end"), UserError)
    nights = (args.end - args.start).days + 1
    if args.max_nights is not None:
        errors.check_budget("--start..--end", nights, args.max_nights, "nights",
                            "--max-nights")
    elif nights > BACKFILL_MAX_NIGHTS:
        raise UserError(f"--start {args.start.isoformat()} to --end {args.end.isoformat()}"
                        f" is {nights:,} nights, more than the {BACKFILL_MAX_NIGHTS} a "
                        f"backfill runs unasked: give --max-nights {nights} to run them")
    home, db = _home(args)
    sites.get_site(home, args.site)
    from corrugation.flows import nightly as flows
    with _dask_address(args) as address:
        try:
            summaries = flows.backfill(args.site, args.start.isoformat(),
                                       args.end.isoformat(), home=str(home), db=str(db),
                                       reports=args.reports, force=args.force,
                                       dask_address=address)
        except night.NightBusy as exc:
            raise UserError(str(exc))
    if args.json:
        print(json.dumps(summaries, indent=2))
    else:
        done = sum(s["complete"] and not s["skipped"] for s in summaries)
        skipped = sum(s["skipped"] for s in summaries)
        print(f"{args.site}: {len(summaries)} nights, {done} computed, {skipped} skipped"
              f" (already complete), {len(summaries) - done - skipped} incomplete")
        for summary in summaries:
            if not summary["complete"]:
                _print_night(summary)
    stopping.raise_if_stopped(summaries)
    return 0 if all(s["complete"] for s in summaries) else 1


def cmd_serve(args):
    stopping.reset()
    served = []
    with stopping.on_signals():
        home, db = _home(args)
        from corrugation.flows import nightly as flows
        chosen = ([sites.get_site(home, s) for s in args.site] if args.site
                  else list(sites.list_sites(home).values()))
        deployments = flows.deployments(chosen, cron=args.cron, home=home, db=db,
                                        reports=args.reports)
        for site, deployment in zip(chosen, deployments):
            served.append(deployment.name)
            print(f"serving {deployment.name}: {args.cron!r} in {site.timezone}",
                  flush=True)
        flows.serve_deployments(deployments)
    if stopping.asked():
        raise errors.Interrupted(stopping.asked(), f"stopped by "
                                 f"{errors.signal_name(stopping.asked())}: served "
                                 f"{', '.join(served)} (the schedules stay active)")
    return 0


@_stoppable
def cmd_demo(args):
    home, _ = _home(args)
    # The demo's history is its own (as --help says): a CORRUGATION_DB the user set
    # for their real history would otherwise receive the sample season.
    db = paths.database_path(args.db or home / paths.DATABASE_NAME)
    from corrugation import demo
    return demo.run_demo(home, db, out=sys.stdout)
