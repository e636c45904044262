"""Tests of corrugation.sample_season: a short season, ingested and evaluated for real."""

import datetime
import hashlib
import json
import pathlib

import pytest

from corrugation import sample_season
from corrugation.pipeline import conditions, sites
from corrugation.pipeline.ingest import load
from corrugation.pipeline.vision import detect, scenes

#: A short season: the story's first three days (the third triggers), a frame an hour.
DAYS = 3
INTERVAL_MIN = 60
#: Frames checked by the detector: late on the triggered day, and a morning of a day
#: without ripples.
LATE_FRAME = "20260114_150000"
MORNING_FRAME = "20260112_100000"
#: Largest relative wavelength error of the detector on a rippled frame [-].
WAVELENGTH_TOLERANCE = 0.10
#: The detector's frame-by-frame false alarms on the smooth days stay below this
#: share (about 5 % over the whole fortnight), and it finds ripples in at least this
#: share of the triggered day's frames once they have grown [-].
MAX_FALSE_ALARM_SHARE = 0.15
MIN_HIT_SHARE = 0.75


def generate(root, workers=2, progress=None):
    return sample_season.generate_season(root, days=DAYS, frame_interval_min=INTERVAL_MIN,
                                         workers=workers, progress=progress)


#: (done, total) calls of the season fixture's progress callback.
PROGRESS = []


@pytest.fixture(scope="module")
def season(tmp_path_factory):
    return generate(tmp_path_factory.mktemp("season"),
                    progress=lambda done, total: PROGRESS.append((done, total)))


@pytest.fixture(scope="module")
def truth(season):
    return json.loads(season.paths["truth"].read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def history(season, tmp_path_factory):
    """The season ingested into a fresh history: (db, site, reports)."""
    home = tmp_path_factory.mktemp("home")
    site = sites.get_site(home, sample_season.SITE_ID)
    known = sites.list_sites(home)
    db = home / "history.duckdb"
    reports = [load.ingest_path(db, "weather", season.paths["weather"], site, known),
               load.ingest_path(db, "traffic", season.paths["traffic"], site, known)]
    reports += [load.ingest_path(db, "photos", folder, site, known, camera_id=camera)
                for camera, folder in sorted(season.paths["cameras"].items())]
    return db, site, reports


def digests(root):
    root = pathlib.Path(root)
    return {str(path.relative_to(root)): hashlib.sha256(path.read_bytes()).hexdigest()
            for path in sorted(root.rglob("*")) if path.is_file()}


def frame_path(season, camera, stamp):
    day = datetime.datetime.strptime(stamp, "%Y%m%d_%H%M%S").date()
    return season.paths["cameras"][camera] / day.isoformat() / f"{camera}_{stamp}.jpg"


def test_generation_is_deterministic(season, tmp_path):
    """Two generations, on two workers and on one, write byte-identical files."""
    again = generate(tmp_path / "again", workers=1)
    first, second = digests(season.root), digests(again.root)
    assert first == second
    assert sum(name.endswith(".jpg") for name in first) == season.frame_count


def test_progress_counts_up_to_all_frames(season):
    assert PROGRESS[-1] == (season.frame_count, season.frame_count)
    assert [done for done, _ in PROGRESS] == sorted(done for done, _ in PROGRESS)


def test_season_summary(season, truth):
    """The Season and truth.json agree; the third day of the story triggers."""
    assert season.site_id == "sapporo-tollgate"
    assert season.days == [datetime.date(2026, 1, 12) + datetime.timedelta(days=i)
                           for i in range(DAYS)]
    assert season.ripple_days == [datetime.date(2026, 1, 14)]
    assert [d["date"] for d in truth["days"] if d["triggered"]] == ["2026-01-14"]
    ripple_day = truth["days"][2]
    low, high = sample_season.RIPPLE_WAVELENGTH_RANGE_M
    assert low <= ripple_day["wavelength_m"] <= high
    assert ripple_day["onset_local"] is not None
    assert set(season.cameras) == set(truth["cameras"]) == {"gate-north", "gate-south"}


def test_ingests_cleanly(history, season):
    """Weather, traffic and both cameras' frames load through the real ingest, none rejected."""
    _, _, reports = history
    weather, traffic, *photos = reports
    lookback = sample_season.lookback_days(sites.DEFAULT_THRESHOLDS)
    hours = (DAYS + lookback) * 24
    for report in reports:
        assert not report.error, report.error
        assert report.rejected == 0, report.rejections
    assert weather.accepted == hours and traffic.accepted == hours
    assert sum(report.accepted for report in photos) == season.frame_count


def test_engine_triggers_the_truth_days(history, truth):
    """The conditions engine, on the ingested history, triggers exactly truth.json's days."""
    db, site, _ = history
    start = datetime.date.fromisoformat(truth["days"][0]["date"])
    end = datetime.date.fromisoformat(truth["days"][-1]["date"])
    results = conditions.evaluate_site(db, site, start, end)
    assert ({r["date"].isoformat(): r["triggered"] for r in results}
            == {d["date"]: d["triggered"] for d in truth["days"]})


def test_frames_only_in_daylight_at_the_interval(season, truth):
    """Every frame is on the interval grid with the sun up; every such time has a frame."""
    position = (scenes.SAPPORO_LATITUDE_DEG, scenes.SAPPORO_LONGITUDE_DEG,
                scenes.JST_UTC_OFFSET_H)
    assert truth["timezone"] == "Asia/Tokyo"
    for folder in season.paths["cameras"].values():
        for day in season.days:
            stamps = sorted(path.stem.rsplit("_", 1)[1]
                            for path in (folder / day.isoformat()).glob("*.jpg"))
            minutes = [int(s[:2]) * 60 + int(s[2:4]) for s in stamps]
            assert all(m % INTERVAL_MIN == 0 for m in minutes)
            for minute in minutes:
                elevation, _ = scenes.solar_position(minute / 60, day.timetuple().tm_yday,
                                                     *position)
                assert elevation > sample_season.MIN_SUN_ELEVATION_DEG
            assert minutes == sample_season.daylight_times(day, INTERVAL_MIN, *position)
            # Sapporo in January: no frame before 07:00 or after 17:00.
            assert 7 * 60 <= minutes[0] and minutes[-1] <= 17 * 60
    assert sum(d["frames"] for d in truth["days"]) == season.frame_count


@pytest.mark.parametrize("camera", ["gate-north", "gate-south"])
def test_detector_finds_the_ripples(season, truth, camera):
    """Late on the triggered day the detector sees ripples at the true wavelength; a
    morning frame of a day without them reads smooth."""
    wavelength = truth["days"][2]["wavelength_m"]
    late = detect.analyze_path(frame_path(season, camera, LATE_FRAME),
                               season.cameras[camera])
    assert late["ripple_present"] is True
    assert abs(late["wavelength_m"] - wavelength) <= WAVELENGTH_TOLERANCE * wavelength
    morning = detect.analyze_path(frame_path(season, camera, MORNING_FRAME),
                                  season.cameras[camera])
    assert morning["frame_ok"] and morning["ripple_present"] is False


def test_days_outside_the_story_are_refused(tmp_path):
    with pytest.raises(ValueError, match="fortnight"):
        sample_season.generate_season(tmp_path, days=15)


def test_detector_agrees_with_the_truth_on_most_frames(season, truth):
    """Frame by frame: few false alarms on the smooth days, ripples found once grown."""
    grown = {}
    for day in truth["days"]:
        if day["onset_local"] is not None:
            hours, minutes = map(int, day["onset_local"].split(":"))
            grown[day["date"]] = hours + minutes / 60 + sample_season.RIPPLE_GROWTH_HOURS
    smooth, rippled = [], []
    for camera, folder in sorted(season.paths["cameras"].items()):
        for path in sorted(folder.rglob("*.jpg")):
            stamp = path.stem.rsplit("_", 1)[1]
            hour = int(stamp[:2]) + int(stamp[2:4]) / 60
            result = detect.analyze_path(path, season.cameras[camera])
            if not result["frame_ok"]:
                continue
            if path.parent.name not in grown:
                smooth.append(result["ripple_present"])
            elif hour >= grown[path.parent.name]:
                rippled.append(result["ripple_present"])
    assert smooth and rippled
    assert sum(smooth) / len(smooth) <= MAX_FALSE_ALARM_SHARE
    assert sum(rippled) / len(rippled) >= MIN_HIT_SHARE
