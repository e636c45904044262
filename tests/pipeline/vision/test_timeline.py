"""Tests of corrugation.pipeline.vision.timeline (and migration 2 of the store)."""

import datetime
import pathlib

import cv2
import daykit
import numpy as np
import pandas as pd
import pytest

from corrugation.pipeline import sites, store
from corrugation.pipeline.ingest import load
from corrugation.pipeline.vision import presence, scenes, timeline, training

ZONE = "Asia/Tokyo"
DAY = datetime.date(2017, 3, 21)


def day_frames(scores, *, start="12:00", step_min=10, ok=None, wavelength_m=0.5):
    """A synthetic day: one frame every ``step_min`` minutes with these scores."""
    n = len(scores)
    times = (pd.Timestamp(f"{DAY} {start}", tz=ZONE)
             + pd.to_timedelta(np.arange(n) * step_min, unit="min"))
    ok = [True] * n if ok is None else ok
    return pd.DataFrame({
        "captured_at": times, "frame_ok": ok,
        "ripple_score": [s if good else None for s, good in zip(scores, ok)],
        "wavelength_m": [wavelength_m if good else None for good in ok],
        "wavelength_px": [12.0 if good else None for good in ok],
        "path": [f"/frames/{i:03d}.jpg" for i in range(n)]})


def ramp_scores():
    """12:00-18:00 every 10 min: 0.05 until 14:30, a linear rise to 1 by 15:30."""
    minutes = np.arange(37) * 10  # since 12:00
    rise = np.clip((minutes - 150) / 60, 0, 1)
    return list(0.05 + 0.95 * rise)


def at(hhmm):
    return pd.Timestamp(f"{DAY} {hhmm}", tz=ZONE)


def summarise(frames, **kwargs):
    window = kwargs.pop("smooth_window", timeline.SMOOTH_WINDOW)
    return timeline.day_summary(timeline.ripple_timeline(frames, smooth_window=window),
                                **kwargs)


# --- timeline and day summary -----------------------------------------------------------

def test_onset_is_the_first_sustained_presence():
    """A rise through the threshold gives the onset where the smoothed score crosses it."""
    summary = summarise(day_frames(ramp_scores()))
    # 15:00 is the first frame at 0.525 >= 0.5; 14:50 is 0.37.
    assert summary["onset_at"] == at("15:00")
    assert summary["present_from_start"] is False
    assert summary["frames"] == summary["frames_ok"] == 37
    assert summary["frames_present"] == 19  # 15:00 to 18:00
    assert summary["wavelength_m"] == pytest.approx(0.5)
    assert summary["max_score"] == pytest.approx(1.0)


def test_growth_stop_is_where_the_score_reaches_its_plateau():
    """Growth stops at the first frame at 90 % of the post-onset maximum, after onset."""
    summary = summarise(day_frames(ramp_scores()))
    assert summary["growth_stop_at"] == at("15:30")  # 15:20 is at 0.84 < 0.9
    assert summary["growth_stop_at"] > summary["onset_at"]
    assert summary["peak_at"] == at("15:30")
    roles = [item["roles"] for item in summary["evidence"]]
    assert roles == [["onset"], ["growth_stop", "peak"]]
    assert [item["captured_at"] for item in summary["evidence"]] == [at("15:00"), at("15:30")]
    assert summary["evidence"][0]["path"] == "/frames/018.jpg"


def test_growth_stop_follows_the_ripple_contrast_not_the_saturated_score():
    """With a contrast column, growth stops where the shading plateaus, after the score."""
    frames = day_frames(ramp_scores())
    minutes = np.arange(37) * 10
    # Shading grows from 15:00 to 17:00 (the score saturated at 15:30), then holds.
    frames["ripple_contrast"] = 0.01 + 0.09 * np.clip((minutes - 180) / 120, 0, 1)
    summary = summarise(frames)
    assert summary["onset_at"] == at("15:00")
    # 90 % of the 0.10 plateau is 0.091: first reached at 16:50 (0.0925).
    assert summary["growth_stop_at"] == at("16:50")
    smooth = timeline.ripple_timeline(frames)["contrast_smooth"]
    assert smooth.iloc[:18].isna().all() and smooth.iloc[18:].notna().all()


def test_growth_fraction_moves_the_growth_stop():
    """A lower plateau fraction stops growth earlier."""
    summary = summarise(day_frames(ramp_scores()), growth_fraction=0.8)
    assert summary["growth_stop_at"] == at("15:20")


def test_no_presence_day():
    """A day below the threshold has no onset, no growth stop and only a peak frame."""
    scores = [0.1 + 0.01 * (i % 5) for i in range(30)]
    summary = summarise(day_frames(scores))
    assert summary["onset_at"] is None and summary["growth_stop_at"] is None
    assert summary["present_from_start"] is False
    assert summary["frames_present"] == 0 and summary["wavelength_m"] is None
    assert 0.1 <= summary["max_score"] <= 0.14
    assert [item["roles"] for item in summary["evidence"]] == [["peak"]]


def test_isolated_spikes_make_no_onset():
    """Single high frames, and a pair, among low ones are not a sustained presence."""
    scores = [0.05] * 30
    scores[5] = scores[12] = 0.99
    scores[20] = scores[21] = 0.99
    smoothed = summarise(day_frames(scores))
    assert smoothed["onset_at"] is None
    # Without smoothing the sustain rule alone keeps the pair from making an onset.
    raw = summarise(day_frames(scores), smooth_window="1min")
    assert raw["onset_at"] is None and raw["max_score"] == pytest.approx(0.99)
    # Three in a row do, when only the frames count...
    scores[22] = 0.99
    assert summarise(day_frames(scores), smooth_window="1min",
                     sustain_duration=0)["onset_at"] == at("15:20")
    # ...but 20 minutes are not the sustained hour an onset needs by default.
    short = summarise(day_frames(scores), smooth_window="1min")
    assert short["onset_at"] is None and short["onset_status"] == "none"
    assert short["onset_note"] == ("no sustained presence: the longest presence held "
                                   "20 min, short of the 60 min over at least 3 frames "
                                   "an onset needs")


def test_failed_frames_are_ignored():
    """Failed frames take no part in smoothing, presence, peak or the sustain run."""
    scores = ramp_scores()
    ok = [True] * len(scores)
    for i in (6, 25, 26):  # 13:00 and 16:10, 16:20
        ok[i] = False
    frames = day_frames(scores, ok=ok)
    frames.loc[6, "ripple_score"] = 0.99  # a bogus score on a failed frame
    line = timeline.ripple_timeline(frames)
    assert line.loc[[6, 25, 26], "score_smooth"].isna().all()
    assert not line.loc[[6, 25, 26], "present"].any()
    summary = timeline.day_summary(line)
    assert summary["onset_at"] == at("15:00") and summary["growth_stop_at"] == at("15:30")
    assert summary["frames"] == 37 and summary["frames_ok"] == 34
    assert summary["frames_present"] == 17
    # A failed frame inside a run neither breaks nor counts towards it.
    scores = [0.05] * 10 + [0.95] * 3 + [0.05] * 10
    ok = [True] * len(scores)
    ok[11] = False
    unsmoothed = summarise(day_frames(scores, ok=ok), smooth_window="1min",
                           sustain_duration=0)
    assert unsmoothed["onset_at"] is None  # two usable high frames only
    scores[13] = 0.95
    unsmoothed = summarise(day_frames(scores, ok=ok), smooth_window="1min",
                           sustain_duration=0)
    assert unsmoothed["onset_at"] == at("13:40")


def test_all_failed_day():
    """A day whose frames all failed QC has counts and nothing else."""
    summary = summarise(day_frames([0.9] * 5, ok=[False] * 5))
    assert (summary["frames"], summary["frames_ok"], summary["frames_present"]) == (5, 0, 0)
    assert summary["onset_at"] is None and summary["peak_at"] is None
    assert summary["max_score"] is None and summary["evidence"] == []


def test_empty_day():
    """No frames: zero counts."""
    summary = summarise(day_frames([]))
    assert summary["frames"] == 0 and summary["evidence"] == []


def test_single_frame_day():
    """One frame cannot sustain presence; with sustain 1 it is an onset from the start."""
    frames = day_frames([0.9])
    summary = summarise(frames)
    assert summary["onset_at"] is None and summary["max_score"] == pytest.approx(0.9)
    assert summary["frames_present"] == 1 and summary["wavelength_m"] == pytest.approx(0.5)
    one = summarise(frames, sustain_frames=1, sustain_duration=0)
    assert one["onset_at"] == at("12:00") and one["present_from_start"] is True
    assert one["growth_stop_at"] is None  # the last frame: still rising, for all we know
    assert [item["roles"] for item in one["evidence"]] == [["onset", "peak"]]


def test_ripples_from_the_start_and_still_growing():
    """Onset on the first frame is flagged; a score rising to the end has no growth stop."""
    scores = list(np.linspace(0.6, 1.0, 10))
    summary = summarise(day_frames(scores), smooth_window="1min")
    assert summary["onset_at"] == at("12:00") and summary["present_from_start"] is True
    assert summary["growth_stop_at"] == at("13:10")  # 0.911 >= 0.9, 3 frames before the end
    rising = summarise(day_frames([0.05] * 5 + [0.6, 0.7, 0.98]), smooth_window="1min",
                       sustain_duration=0)
    assert rising["onset_at"] == at("12:50") and rising["growth_stop_at"] is None


def test_timeline_sorts_and_smooths():
    """Rows are sorted by time; the smoothed score is a centred time-window median."""
    frames = day_frames([0.1, 0.9, 0.1, 0.2, 0.3], step_min=15)
    line = timeline.ripple_timeline(frames.iloc[::-1])
    assert line["captured_at"].is_monotonic_increasing
    assert list(line.index) == list(range(5))
    # +-15 min around each frame: its neighbours and itself.
    assert line["score_smooth"].tolist() == pytest.approx([0.5, 0.1, 0.2, 0.2, 0.25])
    assert line["present"].tolist() == [False, True, False, False, False]
    assert line["wavelength_smooth_m"].isna().tolist() == [True, False, True, True, True]
    wider = timeline.ripple_timeline(frames, smooth_window="2h")
    assert wider["score_smooth"].tolist() == pytest.approx([0.2] * 5)


def test_wavelength_smoothing_uses_present_frames_only():
    """The smoothed and the day's wavelength ignore frames that are not present."""
    frames = day_frames([0.9, 0.1, 0.9, 0.9], step_min=10)
    frames["wavelength_m"] = [0.5, 3.0, 0.6, 0.7]
    line = timeline.ripple_timeline(frames)
    assert line["wavelength_smooth_m"].tolist()[0] == pytest.approx(0.5)  # 3.0 left out
    assert np.isnan(line["wavelength_smooth_m"].tolist()[1])
    assert line["wavelength_smooth_m"].tolist()[2] == pytest.approx(0.65)  # 0.6 and 0.7
    assert timeline.day_summary(line)["wavelength_m"] == pytest.approx(0.6)


def test_timeline_checks_its_input():
    """Missing columns and naive times are refused; bad thresholds too."""
    frames = day_frames([0.1, 0.2])
    with pytest.raises(ValueError, match="wavelength_px"):
        timeline.ripple_timeline(frames.drop(columns="wavelength_px"))
    with pytest.raises(ValueError, match="tz-aware"):
        timeline.ripple_timeline(frames.assign(
            captured_at=frames["captured_at"].dt.tz_localize(None)))
    line = timeline.ripple_timeline(frames)
    with pytest.raises(ValueError, match="sustain_frames"):
        timeline.day_summary(line, sustain_frames=0)
    with pytest.raises(ValueError, match="growth_fraction"):
        timeline.day_summary(line, growth_fraction=1.5)
    with pytest.raises(ValueError, match="sustain_duration"):
        timeline.day_summary(line, sustain_duration="-1min")
    with pytest.raises(ValueError, match="0 < low < high"):
        timeline.day_summary(line, wavelength_band_m=(1.0, 0.2))


# --- onsets that resist false alarms -----------------------------------------------------

def presence_day(high_frames, *, score=0.95, wavelength_m=0.5, step_min=10):
    """Two hours low, ``high_frames`` frames at ``score``, two hours low again."""
    low = [0.05] * 12
    return day_frames(low + [score] * high_frames + low, step_min=step_min,
                      wavelength_m=wavelength_m)


@pytest.mark.parametrize("high_frames, sustain_min, onset", [
    (4, 60, False),    # 30 min: the demo's longest false alarms held 40 min
    (6, 60, False),    # 50 min
    (7, 60, True),     # 60 min from the first to the last frame
    (7, 90, False),
    (4, 30, True),
    (4, 0, True),      # the frame count alone (3)
    (2, 0, False),
])
def test_an_onset_needs_presence_sustained_over_the_stated_time(high_frames, sustain_min,
                                                                onset):
    """The smoothed score must hold for sustain_duration from first to last frame."""
    summary = summarise(presence_day(high_frames), smooth_window="1min",
                        sustain_duration=pd.Timedelta(minutes=sustain_min))
    assert (summary["onset_at"] is not None) is onset
    assert summary["onset_status"] == ("onset" if onset else "none")
    if onset:
        assert summary["onset_at"] == at("14:00")
        assert summary["candidate_onset_at"] == summary["onset_at"]
    else:
        assert summary["candidate_onset_at"] is None
        assert summary["onset_note"].startswith("no sustained presence")


def test_the_default_sustained_time_is_an_hour():
    """Without settings, 50 minutes of presence are no onset and 60 minutes are."""
    assert timeline.SUSTAIN_DURATION == pd.Timedelta(minutes=60)
    assert summarise(presence_day(6), smooth_window="1min")["onset_at"] is None
    assert summarise(presence_day(7), smooth_window="1min")["onset_at"] == at("14:00")


@pytest.mark.parametrize("wavelength_m, onset, note", [
    (0.5, True, "wavelength 0.50 m within the plausible 0.20-1.00 m"),
    (1.3, False, "at 1.30 m, outside the plausible 0.20-1.00 m"),
    (0.15, False, "at 0.15 m, outside the plausible 0.20-1.00 m"),
    (None, True, "wavelength not checked (none in metres)"),
], ids=["plausible", "too long", "too short", "uncalibrated"])
def test_an_onset_needs_a_plausible_wavelength(wavelength_m, onset, note):
    """A sustained presence whose crests are not washboard's is no onset."""
    frames = presence_day(12, wavelength_m=wavelength_m)
    summary = summarise(frames, smooth_window="1min", wavelength_band_m=(0.2, 1.0))
    assert (summary["onset_at"] is not None) is onset
    assert note in summary["onset_note"]


def test_a_later_run_with_a_plausible_wavelength_is_the_onset():
    """A first run at an implausible wavelength is passed over for a later one."""
    frames = day_frames([0.05] * 3 + [0.95] * 8 + [0.05] * 3 + [0.95] * 8)
    frames.loc[3:10, "wavelength_m"] = 1.4
    summary = summarise(frames, smooth_window="1min", wavelength_band_m=(0.2, 1.0))
    assert summary["onset_at"] == at("14:20")
    assert "outside the plausible" not in summary["onset_note"]


@pytest.mark.parametrize("high_frames, score, ruled_out, status", [
    (8, 0.62, "temperature fail", "doubtful"),   # 70 min at 0.62: weak
    (24, 0.62, "temperature fail", "doubtful"),  # long but marginal
    (9, 0.97, "temperature fail", "doubtful"),   # clear but only 80 min
    (24, 0.97, "temperature fail", "onset"),     # 3.8 h at 0.97: strong
    (8, 0.62, False, "onset"),                   # the conditions did not rule it out
    (8, 0.62, True, "doubtful"),
])
def test_a_weak_presence_on_a_day_the_conditions_ruled_out_is_doubtful(
        high_frames, score, ruled_out, status):
    """Doubtful: conditions ruled out and the evidence weak; no onset then."""
    summary = summarise(presence_day(high_frames, score=score), smooth_window="1min",
                        conditions_ruled_out=ruled_out)
    assert summary["onset_status"] == status
    assert summary["candidate_onset_at"] == at("14:00")
    if status == "doubtful":
        assert summary["onset_at"] is None and summary["growth_stop_at"] is None
        assert [item["roles"] for item in summary["evidence"]] == [["peak"]]
        assert summary["onset_note"].startswith("doubtful: the conditions ruled ripples "
                                                "out")
        assert (f"({ruled_out})" in summary["onset_note"]) is isinstance(ruled_out, str)
    else:
        assert summary["onset_at"] == at("14:00")


@pytest.mark.parametrize("verdict, ruled_out", [
    ((True, "warning", "pass", "pass", "pass"), False),
    ((False, "watch", "pass", "unknown", "pass"), False),
    ((False, "none", "pass", "fail", "pass"), "temperature fail"),
    ((False, "none", "fail", "fail", "pass"), "snow fail, temperature fail"),
    ((False, "none", "pass", "pass", "pass"), "the conditions never held together"),
])
def test_conditions_ruled_out(verdict, ruled_out):
    """Only a verdict with no unknown in the way rules ripples out, and says how."""
    assert timeline.conditions_ruled_out(*verdict) == ruled_out


def test_observed_days_flag_doubtful_days_until_a_label_confirms_them(tmp_path):
    """observed_days keeps every camera day; an unconfirmed doubtful day is flagged
    and has no onset, a confirmed one takes its candidate onset; a ripples label on
    another day, or a no-ripples label, confirms nothing."""
    db = tmp_path / "history.duckdb"
    with store.writer(db):
        pass
    days = [datetime.date(2026, 1, d) for d in (18, 19, 20)]
    for day in days[:2]:
        daykit.store_day(db, "road", "cam", day, "doubtful", onset="12:10")
    daykit.store_day(db, "road", "cam", days[2], "onset", onset="11:00")
    daykit.label_frame(db, "road", "cam", days[0], "no_ripples")
    daykit.label_frame(db, "road", "cam", days[2], "ripples")
    with store.reader(db) as con:
        observed = timeline.observed_days(con, "road")
    assert observed["doubtful"].tolist() == [True, True, False]
    assert observed["confirmed"].tolist() == [False, False, False]
    assert observed["onset_at"].isna().tolist() == [True, True, False]
    daykit.label_frame(db, "road", "cam", days[1], "ripples", hhmm="15:00")
    with store.reader(db) as con:
        observed = timeline.observed_days(con, "road")
    assert observed["doubtful"].tolist() == [True, False, False]
    assert observed["confirmed"].tolist() == [False, True, False]
    assert observed.loc[1, "onset_at"] == pd.Timestamp("2026-01-19 12:10", tz=daykit.ZONE)


def test_the_plausible_band_is_the_sites(tmp_path):
    """The band comes from the site's [ripples] table, else the default."""
    site = sites.add_site(tmp_path, "road", ZONE)
    assert timeline.plausible_wavelength_band_m(site) == (0.2, 1.0)
    path = pathlib.Path(site.path)
    path.write_text(path.read_text() + "\n[ripples]\nwavelength_band_m = [0.3, 0.8]\n")
    assert timeline.plausible_wavelength_band_m(sites.get_site(tmp_path, "road")) == (0.3,
                                                                                      0.8)


# --- drawing ----------------------------------------------------------------------------

RESULT = {"frame_ok": True, "reason": None, "ripple_present": True, "ripple_score": 0.93,
          "wavelength_m": 0.52, "wavelength_px": 14.0,
          "region_px": [(100.0, 300.0), (540.0, 300.0), (600.0, 470.0), (40.0, 470.0)]}


@pytest.mark.parametrize("result", [
    RESULT,
    {**RESULT, "ripple_present": False, "ripple_score": 0.1, "wavelength_m": None},
    {"frame_ok": False, "reason": "too dark: mean luminance 20 < 35",
     "ripple_present": None, "ripple_score": None, "wavelength_m": None,
     "wavelength_px": None, "region_px": None},
])
def test_draw_detection_draws_on_a_copy(result):
    """The drawing has the frame's shape, differs from it and leaves it unchanged."""
    image = np.full((480, 640, 3), 128, np.uint8)
    drawn = timeline.draw_detection(image, result, caption="onset 15:00")
    assert drawn.shape == image.shape and drawn.dtype == np.uint8
    assert (drawn != image).any()
    assert (image == 128).all()


def test_draw_detection_outlines_the_region():
    """The region's outline is drawn where region_px says, in the presence colour."""
    image = np.full((480, 640, 3), 128, np.uint8)
    drawn = timeline.draw_detection(image, RESULT)
    edge = drawn[299:302, 320].astype(int)  # the top edge, y = 300 (anti-aliased)
    assert np.abs(edge - timeline.PRESENT_BGR).sum(axis=1).min() < 40
    assert (drawn[400, 320] == 128).all()  # inside the region: untouched
    grey = timeline.draw_detection(np.full((48, 64), 10, np.uint8), RESULT)
    assert grey.shape == (48, 64, 3)  # a label shrunk to fit a tiny frame


# --- the store ----------------------------------------------------------------------------

def test_migration_2_applies_to_a_version_1_database(tmp_path, monkeypatch):
    """A database made before migration 2 gets the ripple tables and keeps its rows."""
    db = tmp_path / "history.duckdb"
    with monkeypatch.context() as patch:
        patch.setattr(store.schema, "MIGRATIONS", store.MIGRATIONS[:1])
        with store.writer(db) as con:
            con.execute("INSERT INTO photo_frames VALUES ('s', 'c', 'abc', "
                        "'2017-03-21 06:00:00+00', '/x.jpg', 1, 'exif', 'ok', [], 'r')")
            assert store.schema_version(con) == 1
    with store.writer(db) as con:
        assert store.schema_version(con) == store.MIGRATIONS[-1][0]
        assert con.execute("SELECT count(*) FROM photos").fetchone()[0] == 1
        views = {name: [r[0] for r in con.execute(f"DESCRIBE {name}").fetchall()]
                 for name in ("ripple_timeline", "ripple_days")}
        tables = {name: [r[0] for r in con.execute(f"DESCRIBE {name}").fetchall()]
                  for name in ("ripple_frame_results", "ripple_day_results")}
    assert tables["ripple_frame_results"] == list(timeline.FRAME_COLUMNS)
    assert tables["ripple_day_results"] == list(timeline.DAY_COLUMNS)
    assert set(views["ripple_timeline"]) == set(timeline.FRAME_COLUMNS)
    assert set(views["ripple_days"]) == set(timeline.DAY_COLUMNS)


def test_analysis_of_a_version_1_database_migrates_it(tmp_path, monkeypatch):
    """Analysing a day of a database without the ripple tables creates them; a frame
    whose file is gone is a failed frame with its reason."""
    db = tmp_path / "history.duckdb"
    with monkeypatch.context() as patch:
        patch.setattr(store.schema, "MIGRATIONS", store.MIGRATIONS[:1])
        with store.writer(db) as con:
            con.execute("INSERT INTO photo_frames VALUES ('s', 'c', 'abc', "
                        "'2017-03-21 06:00:00+00', ?, 1, 'exif', 'ok', [], 'r')",
                        [str(tmp_path / "gone.jpg")])
    summary = timeline.analyze_camera_day(db, "s", "c", DAY, timezone=ZONE)
    assert (summary["frames"], summary["frames_ok"], summary["evidence_paths"]) == (1, 0, [])
    with store.reader(db) as con:
        assert store.schema_version(con) == store.MIGRATIONS[-1][0]
        assert con.execute("SELECT frame_ok, starts_with(reason, 'unreadable') FROM "
                           "ripple_timeline").fetchall() == [(False, True)]


# --- a rendered day, end to end -------------------------------------------------------

#: The rendered day: frames every half hour from 12:00 to 18:00, ripples from 14:30.
E2E_HOURS = np.arange(12.0, 18.01, 0.5)
E2E_ONSET_HOUR = 14.5
#: Onsets may be detected this much before the true one [h] (the smoothing window).
ONSET_TOLERANCE_H = 0.5


@pytest.fixture(scope="module")
def rendered_day(tmp_path_factory):
    """A fixed camera's afternoon as ripples grow, as JPEGs catalogued in a history."""
    root = tmp_path_factory.mktemp("day")
    spec = scenes.SceneSpec(image_width_px=640, image_height_px=480,
                            ripple_wavelength_m=0.5)
    frames = scenes.render_day(spec, E2E_HOURS, onset_hour=E2E_ONSET_HOUR)
    folder = root / "frames"
    folder.mkdir()
    for hour, image, _ in frames:
        minutes = round(hour * 60)
        name = f"{DAY:%Y%m%d}_{minutes // 60:02d}{minutes % 60:02d}00.jpg"
        cv2.imwrite(str(folder / name), image)
    # 00:30 the next local day: the same UTC date as the afternoon, another local day.
    cv2.imwrite(str(folder / f"{DAY + datetime.timedelta(days=1):%Y%m%d}_003000.jpg"),
                frames[0][1], [cv2.IMWRITE_JPEG_QUALITY, 80])
    site = sites.Site(id="test-site", name="test", timezone=ZONE, cameras=("cam",))
    db = root / "history.duckdb"
    report = load.ingest_path(db, "photos", folder, site, {site.id: site}, camera_id="cam")
    assert report.accepted == len(frames) + 1 and not report.error
    return {"db": db, "calibration": training.truth_calibration(frames[0][2]),
            "frames": len(frames)}


def test_analyze_camera_day_end_to_end(rendered_day):
    """A rendered day gives an onset near the truth, rows in both views, evidence JPEGs;
    re-running it replaces the day's rows. Uses the shipped presence model."""
    db = rendered_day["db"]

    def run(**kwargs):
        return timeline.analyze_camera_day(
            db, "test-site", "cam", DAY.isoformat(), timezone=ZONE,
            calibration=rendered_day["calibration"], **kwargs)

    summary = run()
    n = rendered_day["frames"]
    assert summary["frames"] == n and summary["local_date"] == DAY
    assert summary["frames_ok"] >= n // 2 and summary["calibrated"] is True
    onset = summary["onset_at"]
    assert onset is not None
    onset_hour = (onset.tz_convert(ZONE) - at("00:00")) / pd.Timedelta(hours=1)
    assert E2E_ONSET_HOUR - ONSET_TOLERANCE_H <= onset_hour <= E2E_HOURS[-1]
    assert summary["growth_stop_at"] is None or summary["growth_stop_at"] >= onset
    assert summary["wavelength_m"] == pytest.approx(0.5, rel=0.15)
    assert summary["model_version"] == presence.default_model().version
    evidence = [pathlib.Path(p) for p in summary["evidence_paths"]]
    assert 1 <= len(evidence) <= 3 and all(p.is_file() for p in evidence)
    assert all(p.parent == db.parent / "evidence" / "test-site" / "cam" / DAY.isoformat()
               for p in evidence)
    assert cv2.imread(str(evidence[0])).shape == (480, 640, 3)

    def contents():
        with store.reader(db) as con:
            frames = con.execute(
                "SELECT captured_at, frame_ok, ripple_score, score_smooth FROM "
                "ripple_timeline ORDER BY captured_at").fetchall()
            days = con.execute(
                "SELECT frames, frames_ok, onset_at, growth_stop_at, evidence_paths, "
                "wavelength_m FROM ripple_days").fetchall()
        return frames, days

    frames, days = contents()
    assert len(frames) == n and len(days) == 1
    assert days[0][:4] == (n, summary["frames_ok"], onset.to_pydatetime(),
                           None if summary["growth_stop_at"] is None
                           else summary["growth_stop_at"].to_pydatetime())
    assert days[0][4] == summary["evidence_paths"]
    assert all(ok == (score is not None) for _, ok, score, _ in frames)

    again = run()
    assert contents() == (frames, days)
    assert again["onset_at"] == onset and again["evidence_paths"] == summary["evidence_paths"]
    assert sorted(p.name for p in evidence[0].parent.iterdir()) == sorted(
        p.name for p in evidence)

    # Other settings may pick other evidence frames: the earlier ones are removed.
    other = run(growth_fraction=0.5, sustain_frames=2)
    assert sorted(p.name for p in evidence[0].parent.iterdir()) == sorted(
        pathlib.Path(p).name for p in other["evidence_paths"])
    with store.reader(db) as con:
        assert con.execute("SELECT count(*), any_value(growth_fraction), "
                           "any_value(sustain_frames) FROM ripple_days").fetchone() == (1, 0.5, 2)


def conditions_verdict(db, day, *, triggered, severity, temperature):
    """Store a daily_conditions verdict of the test site's date (or remove it: None)."""
    with store.writer(db) as con:
        con.execute("DELETE FROM conditions_results WHERE site_id = 'test-site'")
        if triggered is not None:
            con.execute(
                "INSERT INTO conditions_results (site_id, local_date, mode, snow, "
                "snow_detail, temperature, temperature_detail, traffic, traffic_detail, "
                "triggered, severity, hours, qualifying_hours, caveats, explanation, "
                "thresholds) VALUES ('test-site', ?, 'hourly', 'pass', '', ?, '', 'pass', "
                "'', ?, ?, 0, [], [], '', '{}')", [day, temperature, triggered, severity])


def test_a_day_the_conditions_ruled_out_is_stored_doubtful(rendered_day):
    """The stored conditions of the date decide, with weak evidence, a doubtful day:
    no onset in ripple_days, the candidate and the note kept; a triggered date keeps
    the onset. Other settings are stored with the day."""
    db = rendered_day["db"]

    def run(**kwargs):
        return timeline.analyze_camera_day(
            db, "test-site", "cam", DAY, timezone=ZONE,
            calibration=rendered_day["calibration"], wavelength_band_m=(0.2, 1.0),
            strong_duration="12h", **kwargs)

    def stored():
        with store.reader(db) as con:
            return con.execute(
                "SELECT onset_status, onset_at, candidate_onset_at, onset_note, "
                "sustain_min, wavelength_band_low_m, wavelength_band_high_m, model_file "
                "FROM ripple_days WHERE local_date = ?", [DAY]).fetchone()

    try:
        conditions_verdict(db, DAY, triggered=False, severity="none", temperature="fail")
        doubtful = run()
        row = stored()
        assert doubtful["onset_status"] == row[0] == "doubtful"
        assert doubtful["onset_at"] is None and row[1] is None
        assert row[2] == doubtful["candidate_onset_at"].to_pydatetime()
        assert "(temperature fail)" in row[3] and row[3] == doubtful["onset_note"]
        assert row[4:] == (60.0, 0.2, 1.0, None)
        conditions_verdict(db, DAY, triggered=True, severity="warning", temperature="pass")
        onset = run(model_file="/models/x.json")
        assert onset["onset_status"] == "onset"
        assert onset["onset_at"] == doubtful["candidate_onset_at"]
        assert stored()[0] == "onset" and stored()[1] is not None
        assert stored()[7] == "/models/x.json"
    finally:
        conditions_verdict(db, DAY, triggered=None, severity=None, temperature=None)


def test_analyze_camera_day_without_frames(rendered_day, tmp_path):
    """A day without frames gets a day row with zero counts and no evidence."""
    summary = timeline.analyze_camera_day(
        rendered_day["db"], "test-site", "cam", DAY - datetime.timedelta(days=1),
        timezone=ZONE, evidence_dir=tmp_path / "evidence")
    assert summary["frames"] == 0 and summary["onset_at"] is None
    assert summary["evidence_paths"] == [] and summary["calibrated"] is False
    with store.reader(rendered_day["db"]) as con:
        row = con.execute("SELECT frames, evidence_paths FROM ripple_days WHERE "
                          "local_date = ?", [DAY - datetime.timedelta(days=1)]).fetchone()
    assert row == (0, [])
    with pytest.raises(ValueError, match="YYYY-MM-DD"):
        timeline.analyze_camera_day(rendered_day["db"], "test-site", "cam", "21/03/2017",
                                    timezone=ZONE)
    with pytest.raises(ValueError, match="time zone"):
        timeline.analyze_camera_day(rendered_day["db"], "test-site", "cam", DAY,
                                    timezone="Mars/Olympus")
