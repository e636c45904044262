"""Tests of corrugation.cli.flows: the flow commands' arguments, defaults and output.

The flows themselves stand in as a recording fake of :mod:`corrugation.flows.nightly`
(so no Prefect server starts); tests/flows runs them for real.
"""

import datetime
import json
import pathlib
import sys
import types
import zoneinfo

import pytest

import corrugation.flows
from corrugation import demo, errors
from corrugation.cli import flows as commands
from corrugation.cli import main
from corrugation.cli.main import build_parser
from corrugation.pipeline import night, paths

SITE = "sapporo-tollgate"


def run(capsys, *argv):
    """Run the CLI in-process; return (exit code, stdout, stderr)."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def summary(day="2026-01-15", **changes):
    """A night's summary as the nightly flow returns it: complete, nothing missing."""
    return {"site": SITE, "date": day, "skipped": False, "stopped": None,
            "complete": True, "frames": {"cam-a": {"frames": 4, "unusable": 1}},
            "triggered": True, "risk_level": "moderate", "missing": [],
            "report": "/reports/x.html"} | changes


class FakeFlows(types.ModuleType):
    """corrugation.flows.nightly's interface, recording each call."""

    def __init__(self, nights=None, backfilled=None, busy=False):
        super().__init__("corrugation.flows.nightly")
        self.calls = []
        self._nights, self._backfilled, self._busy = nights or {}, backfilled, busy

    def nightly(self, site_id, date, **options):
        self.calls.append(("nightly", site_id, date, options))
        if self._busy:
            raise night.NightBusy(f"a nightly run of {site_id} for {date} is already running")
        return self._nights.get(date, summary(date))

    def backfill(self, site_id, start, end, **options):
        self.calls.append(("backfill", site_id, start, end, options))
        if self._busy:
            raise night.NightBusy(f"a nightly run of {site_id} is already running")
        return self._backfilled or [summary(start)]

    def deployments(self, chosen, *, cron, home, db, reports=None):
        self.calls.append(("deployments", [s.id for s in chosen], cron, home, db))
        return [types.SimpleNamespace(name=f"nightly-{s.id}") for s in chosen]

    def serve_deployments(self, served):
        self.calls.append(("serve", [d.name for d in served]))


@pytest.fixture
def prefect_env(monkeypatch, tmp_path):
    """Prefect's variables set to this test's (restored after): the flow commands
    keep variables the user set, so the test knows where Prefect's home goes."""
    monkeypatch.setenv("PREFECT_HOME", str(tmp_path / "prefect"))
    for name, value in (("PREFECT_SERVER_ANALYTICS_ENABLED", "false"),
                        ("PREFECT_LOGGING_LEVEL", "WARNING"),
                        ("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90")):
        monkeypatch.setenv(name, value)
    monkeypatch.delenv("CORRUGATION_DB", raising=False)
    monkeypatch.delenv("CORRUGATION_HOME", raising=False)
    return tmp_path / "prefect"


@pytest.fixture
def fake_flows(monkeypatch, prefect_env):
    """Install a FakeFlows as corrugation.flows.nightly; returns a function that
    installs one with the given summaries."""
    def install(**kwargs):
        fake = FakeFlows(**kwargs)
        monkeypatch.setitem(sys.modules, "corrugation.flows.nightly", fake)
        monkeypatch.setattr(corrugation.flows, "nightly", fake, raising=False)
        return fake
    return install


def test_the_cli_tests_are_collected_from_their_own_folder():
    """tests/cli/ is collected without an __init__.py: this module is its file."""
    assert pathlib.Path(__file__).parent.name == "cli"
    assert commands.__name__ == "corrugation.cli.flows"


# ------------------------------------------------------------------ backfill


@pytest.mark.parametrize("start, end", [("2026-01-10", "2026-01-09"),
                                        ("2027-01-01", "2026-12-31")])
def test_backfill_refuses_a_start_after_its_end(capsys, tmp_path, prefect_env, start, end):
    """--start after --end: one line naming both dates, exit 2, nothing created."""
    home = tmp_path / "home"
    code, out, err = run(capsys, "backfill", "--site", SITE, "--start", start, "--end", end,
                         "--home", str(home))
    assert code == errors.USAGE and out == ""
    assert err.count("\n") == 1
    assert f"--start {start} is after --end {end}" in err
    assert not home.exists() and not prefect_env.exists()


def _range(nights, first=datetime.date(2025, 1, 1)):
    """(--start, --end) of ``nights`` nights."""
    return first.isoformat(), (first + datetime.timedelta(days=nights - 1)).isoformat()


@pytest.mark.parametrize("nights, max_nights, runs", [
    (commands.BACKFILL_MAX_NIGHTS, None, True),
    (commands.BACKFILL_MAX_NIGHTS + 1, None, False),
    (commands.BACKFILL_MAX_NIGHTS + 1, commands.BACKFILL_MAX_NIGHTS + 1, True),
    (1000, 2000, True),
    (31, 30, False),
    (1, 1, True),
])
def test_backfill_night_budget(capsys, tmp_path, fake_flows, nights, max_nights, runs):
    """A range of up to BACKFILL_MAX_NIGHTS runs unasked; a longer one needs
    --max-nights of at least its length; a range over --max-nights is refused
    in one line before the home or Prefect is touched."""
    fake = fake_flows()
    start, end = _range(nights)
    home = tmp_path / "home"
    argv = ["backfill", "--site", SITE, "--start", start, "--end", end, "--home", str(home)]
    if max_nights is not None:
        argv += ["--max-nights", str(max_nights)]
    code, out, err = run(capsys, *argv)
    if runs:
        assert code == 0, err
        assert [c[:4] for c in fake.calls] == [("backfill", SITE, start, end)]
        return
    assert code == errors.USAGE and out == "" and err.count("\n") == 1
    assert fake.calls == [] and not home.exists()
    assert f"{nights:,} nights" in err
    if max_nights is None:
        assert f"--max-nights {nights}" in err
    else:
        assert f"over the budget of {max_nights:,} nights" in err


def test_backfill_passes_its_options_to_the_flow(capsys, tmp_path, fake_flows):
    """--force, --reports, --home and --db reach the backfill flow as given."""
    fake = fake_flows()
    home, db = tmp_path / "home", tmp_path / "other.duckdb"
    code, _, err = run(capsys, "backfill", "--site", SITE, "--start", "2026-01-14",
                       "--end", "2026-01-15", "--force", "--reports", str(tmp_path / "r"),
                       "--home", str(home), "--db", str(db))
    assert code == 0, err
    (_, _, _, _, options), = fake.calls
    assert options == {"home": str(home), "db": str(db), "reports": str(tmp_path / "r"),
                       "force": True, "dask_address": None}
    assert home.is_dir()


@pytest.mark.parametrize("nights, code", [
    ([summary("2026-01-14"), summary("2026-01-15", skipped=True)], 0),
    ([summary("2026-01-14"), summary("2026-01-15", complete=False,
                                     missing=["weather"], report=None)], 1),
])
def test_backfill_counts_the_nights(capsys, tmp_path, fake_flows, nights, code):
    """The text line counts computed, skipped and incomplete nights, the incomplete
    ones are detailed, and the exit code is 1 when any night is incomplete."""
    fake_flows(backfilled=nights)
    got, out, _ = run(capsys, "backfill", "--site", SITE, "--start", "2026-01-14",
                      "--end", "2026-01-15", "--home", str(tmp_path / "home"))
    computed = sum(n["complete"] and not n["skipped"] for n in nights)
    skipped = sum(n["skipped"] for n in nights)
    incomplete = len(nights) - computed - skipped
    assert got == code
    assert out.splitlines()[0] == (f"{SITE}: {len(nights)} nights, {computed} computed, "
                                   f"{skipped} skipped (already complete), "
                                   f"{incomplete} incomplete")
    assert ("missing: weather" in out) == bool(incomplete)


def test_backfill_json_is_the_flows_summaries(capsys, tmp_path, fake_flows):
    """--json prints the summaries the flow returned, as a JSON list."""
    nights = [summary("2026-01-14"), summary("2026-01-15", skipped=True)]
    fake_flows(backfilled=nights)
    code, out, _ = run(capsys, "backfill", "--site", SITE, "--start", "2026-01-14",
                       "--end", "2026-01-15", "--json", "--home", str(tmp_path / "home"))
    assert code == 0 and json.loads(out) == nights


def test_backfill_of_an_unknown_site_is_one_line(capsys, tmp_path, fake_flows):
    """An unknown --site is refused in one line (exit 2) before any flow runs."""
    fake = fake_flows()
    code, _, err = run(capsys, "backfill", "--site", "nowhere", "--start", "2026-01-14",
                       "--end", "2026-01-15", "--home", str(tmp_path / "home"))
    assert code == errors.USAGE and err.count("\n") == 1 and "nowhere" in err
    assert fake.calls == []


@pytest.mark.parametrize("command", ["nightly", "backfill"])
def test_a_night_already_running_is_one_line(capsys, tmp_path, fake_flows, command):
    """A night another run holds (NightBusy) is one line, exit 2, no traceback."""
    fake_flows(busy=True)
    argv = ([command, "--site", SITE, "--date", "2026-01-15"] if command == "nightly" else
            [command, "--site", SITE, "--start", "2026-01-15", "--end", "2026-01-15"])
    code, out, err = run(capsys, *argv, "--home", str(tmp_path / "home"))
    assert code == errors.USAGE and out == ""
    assert err.count("\n") == 1 and "already running" in err


# ------------------------------------------------------------------ nightly


def test_nightly_without_drop_folders_is_one_line(capsys, tmp_path, fake_flows, prefect_env):
    """No --site and no drop folder: one line saying what to give, exit 2; the
    home and the Prefect home the user set are created, and no flow runs."""
    fake = fake_flows()
    home = tmp_path / "new" / "home"
    code, out, err = run(capsys, "nightly", "--home", str(home))
    assert code == errors.USAGE and out == ""
    assert err.count("\n") == 1
    assert f"no site has a drop folder under {home / 'drop'}" in err and "--site" in err
    assert home.is_dir() and prefect_env.is_dir() and not (home / "prefect").exists()
    assert fake.calls == []


def test_nightly_runs_the_sites_with_a_drop_folder_for_their_yesterday(capsys, tmp_path,
                                                                       fake_flows):
    """Without --site: each site with a drop folder, for yesterday in its time zone."""
    fake = fake_flows()
    home = tmp_path / "home"
    (home / "drop" / SITE).mkdir(parents=True)
    before = datetime.datetime.now(zoneinfo.ZoneInfo("Asia/Tokyo")).date()
    code, _, err = run(capsys, "nightly", "--home", str(home))
    after = datetime.datetime.now(zoneinfo.ZoneInfo("Asia/Tokyo")).date()
    assert code == 0, err
    (_, site, day, options), = fake.calls
    assert site == SITE
    assert day in {(d - datetime.timedelta(days=1)).isoformat() for d in (before, after)}
    assert options == {"home": str(home), "db": str(home / paths.DATABASE_NAME),
                       "reports": None, "force": False, "in_process": False}


@pytest.mark.parametrize("night_summary, code, lines", [
    (summary(), 0, ["sapporo-tollgate 2026-01-15: complete",
                    "  camera cam-a: 4 frames, 1 unusable",
                    "  conditions: triggered; risk: moderate",
                    "  report: /reports/x.html"]),
    (summary(complete=False, triggered=None, risk_level=None, missing=["traffic"],
             report=None), 1,
     ["sapporo-tollgate 2026-01-15: incomplete", "  camera cam-a: 4 frames, 1 unusable",
      "  conditions: not evaluated; risk: not assessed", "  missing: traffic"]),
    (summary(skipped=True), 0,
     ["sapporo-tollgate 2026-01-15: skipped (already complete; --force recomputes)"]),
])
def test_nightly_prints_each_night(capsys, tmp_path, fake_flows, night_summary, code, lines):
    """The text output states the night, its cameras, conditions, risk, gaps and
    report; exit 0 when complete, 1 when not."""
    fake_flows(nights={"2026-01-15": night_summary})
    got, out, _ = run(capsys, "nightly", "--site", SITE, "--date", "2026-01-15",
                      "--home", str(tmp_path / "home"))
    assert got == code
    assert out.splitlines() == lines


def test_nightly_json_and_force(capsys, tmp_path, fake_flows):
    """--json prints the list of summaries; --force and --reports reach the flow."""
    fake = fake_flows()
    code, out, _ = run(capsys, "nightly", "--site", SITE, "--date", "2026-01-15", "--json",
                       "--force", "--reports", str(tmp_path / "r"),
                       "--home", str(tmp_path / "home"))
    assert code == 0 and json.loads(out) == [summary()]
    (_, _, _, options), = fake.calls
    assert options["force"] is True and options["reports"] == str(tmp_path / "r")


def test_nightly_of_an_unknown_site_is_one_line(capsys, tmp_path, fake_flows):
    """An unknown --site: one line naming it, exit 2, no flow run."""
    fake = fake_flows()
    code, _, err = run(capsys, "nightly", "--site", "nowhere", "--home", str(tmp_path / "h"))
    assert code == errors.USAGE and err.count("\n") == 1 and "nowhere" in err
    assert fake.calls == []


@pytest.mark.parametrize("date", ["2026-13-01", "tomorrow", "2026-02-30"])
def test_nightly_refuses_a_bad_date(capsys, tmp_path, prefect_env, date):
    """A --date that is no calendar date is a usage error naming it, before the home."""
    code, _, err = run(capsys, "nightly", "--date", date, "--home", str(tmp_path / "h"))
    assert code == errors.USAGE and err.count("\n") == 1 and date in err
    assert not (tmp_path / "h").exists()


# ------------------------------------------------------------------ serve, demo


@pytest.mark.parametrize("argv, cron", [([], commands.DEFAULT_CRON),
                                        (["--cron", "30 2 * * *"], "30 2 * * *")])
def test_serve_uses_the_cron_asked_or_the_documented_default(capsys, tmp_path, fake_flows,
                                                             argv, cron):
    """serve deploys each site on --cron, by default DEFAULT_CRON (02:00 local,
    as README and docs/OPERATIONS.md say), and says so per site."""
    assert commands.DEFAULT_CRON == "0 2 * * *"  # README: --cron "0 2 * * *"
    fake = fake_flows()
    home = tmp_path / "home"
    code, out, err = run(capsys, "serve", "--site", SITE, *argv, "--home", str(home))
    assert code == 0, err
    assert fake.calls[0][:3] == ("deployments", [SITE], cron)
    assert fake.calls[1] == ("serve", [f"nightly-{SITE}"])
    assert out == f"serving nightly-{SITE}: {cron!r} in Asia/Tokyo\n"


def test_readme_states_the_serve_default():
    """The README's serve line shows DEFAULT_CRON."""
    readme = pathlib.Path(__file__).parents[2] / "README.md"
    assert f'--cron "{commands.DEFAULT_CRON}"' in readme.read_text(encoding="utf-8")


def test_demo_defaults_to_its_own_home_in_the_working_folder(capsys, tmp_path, monkeypatch,
                                                             prefect_env):
    """demo without --home uses ./DEMO_HOME and its own database there, even with
    the user's CORRUGATION_HOME and CORRUGATION_DB set (the demo leaves them alone)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("CORRUGATION_HOME", str(tmp_path / "users-home"))
    monkeypatch.setenv("CORRUGATION_DB", str(tmp_path / "users.duckdb"))
    seen = []
    monkeypatch.setattr(demo, "run_demo", lambda home, db, out: seen.append((home, db)) or 0)
    assert build_parser().parse_args(["demo"]).home == commands.DEMO_HOME
    code, _, err = run(capsys, "demo")
    assert code == 0, err
    (home, db), = seen
    assert home.resolve() == tmp_path / commands.DEMO_HOME and home.is_dir()
    assert db.resolve() == tmp_path / commands.DEMO_HOME / paths.DATABASE_NAME
    assert not (tmp_path / "users-home").exists()


def test_demo_takes_a_db_given(capsys, tmp_path, monkeypatch, prefect_env):
    """demo --db PATH puts the demo's history there."""
    seen = []
    monkeypatch.setattr(demo, "run_demo", lambda home, db, out: seen.append((home, db)) or 0)
    code, _, _ = run(capsys, "demo", "--home", str(tmp_path / "d"),
                     "--db", str(tmp_path / "x.duckdb"))
    assert code == 0 and seen == [(tmp_path / "d", tmp_path / "x.duckdb")]
