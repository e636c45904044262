"""Tests of corrugation.flows.nightly: the nightly and backfill flows end to end."""

import datetime
import json
import shutil

import pytest

from corrugation.pipeline import night
from corrugation.pipeline import paths

#: The test night's site and date (as the conftest's drop folders).
SITE, NIGHT = "sapporo-tollgate", "2026-01-15"

pytestmark = pytest.mark.usefixtures("prefect_server")


@pytest.fixture(scope="module")
def flows():
    """The flows module (imported once Prefect's settings are in place)."""
    from corrugation.flows import nightly
    return nightly


def published_markdown(key):
    """The newest Prefect artifact's Markdown under ``key``."""
    from prefect import get_client
    from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterKey
    from prefect.client.schemas.sorting import ArtifactSort
    with get_client(sync_client=True) as client:
        found = client.read_artifacts(
            artifact_filter=ArtifactFilter(key=ArtifactFilterKey(any_=[key])),
            sort=ArtifactSort.CREATED_DESC, limit=1)
    return found[0].data if found else None


def run_night(flows, home, **options):
    """The nightly flow of the test night, in ``home``."""
    return flows.nightly(SITE, NIGHT, home=str(home), **options)


def test_a_night_runs_end_to_end_and_a_rerun_changes_nothing(flows, night_home, checksums,
                                                               files_under):
    """Ingest, frames, conditions, risk and report; rerun with --force gives the same
    database content and report bytes; rerun without --force is skipped."""
    summary = run_night(flows, night_home)
    assert summary["complete"], summary["missing"]
    assert summary["triggered"] is True
    assert summary["frames"] == {"gate-north": {"frames": 4, "unusable": 0},
                                 "gate-south": {"frames": 4, "unusable": 0}}
    db = paths.database_path(None, night_home)
    first = checksums(db)
    from corrugation.pipeline import store
    with store.reader(db) as con:
        days = con.execute("SELECT camera_id, frames, frames_ok FROM ripple_days "
                           "ORDER BY camera_id").fetchall()
        risk = con.execute("SELECT triggered, risk_level FROM risk_daily").fetchall()
        log = con.execute("SELECT complete, missing FROM nightly_runs").fetchall()
    assert days == [("gate-north", 4, 4), ("gate-south", 4, 4)]
    assert risk == [(True, summary["risk_level"])]
    assert log == [(True, [])]
    report_files = files_under(night_home / "reports")
    assert f"{SITE}/{NIGHT}.html" in report_files and f"{SITE}/index.html" in report_files
    markdown = report_files[f"{SITE}/{NIGHT}.md"].decode()
    assert published_markdown(f"corrugation-risk-{SITE}") == markdown

    again = run_night(flows, night_home, force=True)
    assert again["complete"] and not again["skipped"]
    assert checksums(db) == first
    assert files_under(night_home / "reports") == report_files

    skipped = run_night(flows, night_home)
    assert skipped["skipped"] and skipped["complete"]
    assert (skipped["triggered"], skipped["risk_level"], skipped["report"]) == (
        summary["triggered"], summary["risk_level"], summary["report"])
    assert checksums(db) == first


def test_the_night_uses_a_cameras_registered_model_and_says_so(flows, night_home,
                                                               tmp_path):
    """A site model trained on gate-north's labelled frames of other days and
    registered as beating the default is the model of gate-north's night (its
    version in ripple_timeline and ripple_days, its file in ripple_days); gate-south
    keeps the shipped default; the report and its summary say which model each
    camera used."""
    import daykit

    from corrugation.pipeline import sites, store
    from corrugation.pipeline.ingest import load
    from corrugation.pipeline.vision import presence, site_models
    shipped = presence.default_model().version
    site = sites.get_site(night_home, SITE)
    db = paths.database_path(None, night_home)
    days = (datetime.date(2026, 1, 10), datetime.date(2026, 1, 11))
    folder = tmp_path / "labelled"
    folder.mkdir()
    daykit.render_days(folder, "gate-north", days)
    assert not load.ingest_path(db, "photos", folder, site, sites.list_sites(night_home),
                                camera_id="gate-north").error
    daykit.label_rendered(db, SITE, "gate-north", days)
    trained = site_models.train_site_model(db, site, "gate-north", synthetic_frames=0,
                                           workers=1)
    row = site_models.register_model(db, night_home, SITE, "gate-north", trained)
    with store.writer(db) as con:  # as a model that beat the default would be
        con.execute("UPDATE detector_model_results SET cv_roc_auc = 0.97, "
                    "default_roc_auc = 0.81")
    summary = run_night(flows, night_home)
    assert summary["complete"], summary["missing"]
    with store.reader(db) as con:
        used = con.execute("SELECT camera_id, model_version, model_file FROM ripple_days "
                           "WHERE local_date = ? ORDER BY camera_id", [NIGHT]).fetchall()
        versions = con.execute("SELECT DISTINCT camera_id, model_version FROM "
                               "ripple_timeline WHERE local_date = ? ORDER BY 1",
                               [NIGHT]).fetchall()
    assert used == [("gate-north", "sapporo-tollgate-gate-north-v1", row["file"]),
                    ("gate-south", shipped, None)]
    assert versions == [("gate-north", "sapporo-tollgate-gate-north-v1"),
                        ("gate-south", shipped)]
    html = (night_home / "reports" / SITE / f"{NIGHT}.html").read_text()
    cameras = html[html.index('id="cameras"'):html.index('id="conditions"')]
    assert ("camera model sapporo-tollgate-gate-north-v1, trained on the site&#39;s own "
            "frames: cross-validated ROC AUC 0.97 against the default&#39;s 0.81 on 8 "
            "labelled frames") in cameras
    assert f"the shipped default model {shipped}" in cameras
    markdown = (night_home / "reports" / SITE / f"{NIGHT}.md").read_text()
    assert "- gate-north: " in markdown and "camera model sapporo-tollgate-gate-north-v1" \
        in markdown


def test_a_broken_camera_does_not_lose_the_night(flows, night_home):
    """A camera whose frames are all unreadable is reported missing; the other camera,
    the conditions and the report still come out, and the night is not complete."""
    folder = night_home / "drop" / SITE / "cameras" / "gate-south" / NIGHT
    for frame in folder.iterdir():
        frame.write_bytes(b"not a jpeg")
    summary = run_night(flows, night_home)
    assert not summary["complete"]
    assert any("gate-south" in item for item in summary["missing"]), summary["missing"]
    assert summary["frames"]["gate-north"] == {"frames": 4, "unusable": 0}
    assert summary["triggered"] is True and summary["report"]
    html = (night_home / "reports" / SITE / f"{NIGHT}.html").read_text()
    assert "gate-south" in html
    assert not night.logged_night(paths.database_path(None, night_home), SITE,
                                  datetime.date.fromisoformat(NIGHT))["complete"]


def test_a_missing_weather_source_is_named_and_the_rest_is_kept(flows, night_home):
    """Without weather the conditions cannot be evaluated: the night says so, and the
    frames are still analysed and stored."""
    shutil.rmtree(night_home / "drop" / SITE / "weather")
    summary = run_night(flows, night_home)
    assert not summary["complete"]
    assert any(item.startswith("conditions") for item in summary["missing"])
    assert summary["frames"]["gate-north"]["frames"] == 4


def test_a_camera_day_folder_linked_out_of_the_drop_is_not_followed(flows, night_home,
                                                                     tmp_path):
    """A camera's day folder that is a link out of its drop folder is named missing and
    not ingested; the other camera's night goes on."""
    folder = night_home / "drop" / SITE / "cameras" / "gate-south" / NIGHT
    outside = tmp_path / "outside"
    shutil.move(folder, outside)
    folder.symlink_to(outside, target_is_directory=True)
    summary = run_night(flows, night_home)
    assert any("link out of the drop" in item for item in summary["missing"])
    assert summary["frames"]["gate-north"]["frames"] == 4
    assert summary["frames"].get("gate-south", {"frames": 0})["frames"] == 0


def test_a_second_night_of_the_same_date_is_refused(flows, night_home):
    """While one run holds the site-date's lock, another is refused at once."""
    day = datetime.date.fromisoformat(NIGHT)
    with night.night_lock(night_home, SITE, day):
        with pytest.raises(night.NightBusy, match="already running"):
            run_night(flows, night_home)


def test_backfill_skips_complete_nights(flows, night_home, capsys):
    """A backfill computes each date; a second one skips the complete night and
    recomputes the one that missed its frames (no camera filed the 14th)."""
    first = flows.backfill(SITE, "2026-01-14", NIGHT, home=str(night_home))
    assert [s["date"] for s in first] == ["2026-01-14", NIGHT]
    assert not any(s["skipped"] for s in first)
    assert [s["complete"] for s in first] == [False, True]
    assert any("no frames" in item for item in first[0]["missing"])
    second = flows.backfill(SITE, "2026-01-14", NIGHT, home=str(night_home))
    assert [s["skipped"] for s in second] == [False, True]
    assert "2/2" in capsys.readouterr().err


def test_the_dask_runner_gives_the_same_night(flows, night_home, tmp_path, checksums):
    """Frame analysis on a local two-worker Dask cluster stores what threads store."""
    from distributed import LocalCluster
    other = tmp_path / "dask-home"
    shutil.copytree(night_home, other)
    run_night(flows, night_home)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        on_dask = flows.nightly.with_options(
            task_runner=flows.dask_runner(cluster.scheduler_address))
        summary = on_dask(SITE, NIGHT, home=str(other), in_process=True)
    assert summary["complete"], summary["missing"]
    ours = checksums(paths.database_path(None, night_home))
    theirs = checksums(paths.database_path(None, other))
    # Frame paths and evidence paths differ by home; compare the frame results' scores.
    for table in ("conditions_results", "risk_results"):
        assert ours[table] == theirs[table]
    assert (ours["ripple_frame_results"].count("True")
            == theirs["ripple_frame_results"].count("True"))


def test_deployments_run_nightly_at_two_in_the_site_zone(flows, night_home, monkeypatch):
    """`serve` builds one deployment per site on cron 0 2 * * * in the site's zone and
    does not pause the schedules on shutdown."""
    from corrugation.pipeline import sites
    site = sites.get_site(night_home, SITE)
    deployments = flows.deployments([site], cron="0 2 * * *", home=night_home,
                                    db=night_home / "history.duckdb")
    (deployment,) = deployments
    assert deployment.name == f"nightly-{SITE}"
    schedule = deployment.schedules[0].schedule
    assert schedule.cron == "0 2 * * *" and schedule.timezone == "Asia/Tokyo"
    assert deployment.parameters["site_id"] == SITE and "date" not in deployment.parameters
    served = {"d": []}

    class Runner:  # Prefect's runner, as serve_deployments drives it
        def __init__(self, **kw):
            served["kw"] = kw

        def add_deployment(self, deployment):
            served["d"].append(deployment)

        async def start(self):
            served["started"] = True
    import prefect.runner
    monkeypatch.setattr(prefect.runner, "Runner", Runner)
    flows.serve_deployments(deployments)
    assert served["kw"] == {"pause_on_shutdown": False} and served["d"] == deployments
    assert served["started"]


def test_cli_nightly_prints_the_night_and_a_json_summary(night_home, capsys):
    """`corrugation nightly --json` runs the night and prints its summary."""
    from corrugation import cli
    code = cli.main(["nightly", "--site", SITE, "--date", NIGHT, "--home", str(night_home),
                     "--json"])
    out = capsys.readouterr().out
    assert code == 0
    (summary,) = json.loads(out)
    assert summary["site"] == SITE and summary["complete"]
