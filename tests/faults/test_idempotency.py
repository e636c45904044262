"""Idempotency: the same inputs ingested twice leave every table byte-for-byte equal.

The nightly flow's rerun (ingest, frames, conditions, risk, report and log) is
checked over every table by tests/flows/test_flows_nightly.py
(``test_a_night_runs_end_to_end_and_a_rerun_changes_nothing``); this covers the
ingest command itself, on inputs with every kind of fault, and the day analysis.
"""

import datetime
import shutil

from corrugation.cli import main
from corrugation.pipeline import conditions, store
from corrugation.pipeline.vision import timeline

from faultkit import SITE, jpeg_bomb, jpeg_bytes, table_checksums

WEATHER = ("observed_at,air_temp_c,snow_depth_cm,snowfall_cm\n"
           + "".join(f"2016-01-19T{h:02d}:00:00+09:00,-1.{h},6{h},0.5\n" for h in range(1, 9))
           + "2016-01-19T09:00:00+09:00,oops,60,0\n"        # rejected
           + "2016-01-19T08:00:00+09:00,-4,60,0\n"          # conflicting duplicate
           + "2099-01-19T09:00:00+09:00,-1,60,0\n"          # future: flagged
           + "2016-01-19T10:00:00+09:00,-1,61,0.")           # cut last line: flagged
TRAFFIC = ("hour_start,vehicles\n"
           + "".join(f"2016-01-19T{h:02d}:00:00+09:00,{100 + h}\n" for h in range(0, 9))
           + "2016-01-19T09:00:00+09:00,-3\n2016-01-19T09:00\n")


def inputs(tmp_path):
    """A weather file, a traffic file, an unreadable file and a camera folder, all
    with faults; the CLI argument lists that ingest them."""
    (tmp_path / "w.csv").write_text(WEATHER)
    (tmp_path / "t.csv").write_text(TRAFFIC)
    (tmp_path / "broken.csv").write_bytes(b"\x00\xff" * 50)
    camera = tmp_path / "gate-north"
    camera.mkdir()
    for minute in range(0, 60, 10):
        (camera / f"20160119_12{minute:02d}00.jpg").write_bytes(jpeg_bytes(320, 240, minute))
    (camera / "20160119_130000.jpg").write_bytes(jpeg_bytes(seed=7)[:900])
    (camera / "20160119_131000.jpg").write_bytes(jpeg_bomb())
    shutil.copy(camera / "20160119_120000.jpg", camera / "20160119_132000.jpg")
    return [["weather", str(tmp_path / "w.csv"), str(tmp_path / "broken.csv")],
            ["traffic", str(tmp_path / "t.csv")],
            ["photos", str(camera), "--camera", "gate-north"]]


def ingest_all(home, commands, capsys):
    for argv in commands:
        main(["ingest", *argv, "--site", SITE, "--home", str(home)])
    capsys.readouterr()


def test_ingesting_everything_twice_leaves_every_table_unchanged(env, tmp_path, capsys):
    """Checksums of every base table (run log and rejections included) after one
    and after two ingests are equal; started_at keeps the first run's time."""
    home, db, _ = env
    commands = inputs(tmp_path)
    ingest_all(home, commands, capsys)
    first = table_checksums(db)
    with store.reader(db) as con:
        started = con.execute("SELECT ingest_run_id, started_at FROM ingest_runs "
                              "ORDER BY 1").fetchall()
        counts = con.execute("SELECT sum(accepted), sum(flagged), sum(rejected) "
                             "FROM ingest_runs").fetchone()
    assert len(started) == 4 and counts == (22, 3, 8)
    assert first["weather_hourly_obs"][0] == 10 and first["photo_frames"][0] == 6
    ingest_all(home, commands, capsys)
    assert table_checksums(db) == first
    with store.reader(db) as con:
        assert con.execute("SELECT ingest_run_id, started_at FROM ingest_runs "
                           "ORDER BY 1").fetchall() == started


def test_analysing_a_day_and_evaluating_it_twice_changes_nothing(env, tmp_path, capsys):
    """The ripple day (stamped with the night's nominal time) and the conditions,
    run twice over the same history: every table's checksum is unchanged."""
    home, db, known = env
    ingest_all(home, inputs(tmp_path), capsys)
    site = known[SITE]
    day = datetime.date(2016, 1, 19)
    stamp = datetime.datetime(2016, 1, 20, 2, tzinfo=datetime.timezone.utc)

    def analyse():
        timeline.analyze_camera_day(db, SITE, "gate-north", day, timezone=site.timezone,
                                    now=stamp, workers=1, evidence_dir=tmp_path / "ev")
        conditions.evaluate_site(db, site, day, day)

    analyse()
    first = table_checksums(db)
    assert first["ripple_frame_results"][0] == 6 and first["conditions_results"][0] == 1
    evidence = sorted((p.name, p.read_bytes()) for p in (tmp_path / "ev").rglob("*.jpg"))
    analyse()
    assert table_checksums(db) == first
    assert sorted((p.name, p.read_bytes()) for p in (tmp_path / "ev").rglob("*.jpg")) == evidence
