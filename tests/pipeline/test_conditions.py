"""Tests of corrugation.pipeline.conditions: the field study's three conditions."""

import dataclasses
import datetime

import numpy as np
import pandas as pd
import pytest

from corrugation.pipeline import conditions, sites, store
from corrugation.pipeline.ingest import load
from corrugation.pipeline.ingest.jma_obsdl import read_jma_obsdl

TZ = "Asia/Tokyo"
DAY = datetime.date(2016, 1, 19)
THRESHOLDS = dict(sites.DEFAULT_THRESHOLDS)


def weather(temps=None, depth=None, snowfall=True):
    """Hourly weather 16-19 Jan 2016 (JST): 6 cm of snow early on the 17th lifts the
    depth from 60 to 66 cm, then it settles 1 cm every 12 h; -5 degC except the
    ``temps`` {hour ending (1-24) on the 19th: degC or NaN}; ``depth`` likewise
    overrides depths on the 19th; a value None drops the hour's row."""
    ends = pd.date_range("2016-01-16 01:00", "2016-01-20 00:00", freq="h", tz=TZ)
    peak = pd.Timestamp("2016-01-17 06:00", tz=TZ)
    snow_hours = (ends > pd.Timestamp("2016-01-17 00:00", tz=TZ)) & (ends <= peak)
    rise = np.clip((ends - pd.Timestamp("2016-01-17 00:00", tz=TZ)) / pd.Timedelta("1h"), 0, 6)
    settle = np.floor(np.clip((ends - peak) / pd.Timedelta("1h"), 0, None) / 12)
    frame = pd.DataFrame({
        "observed_at": ends.tz_convert("UTC"),
        "air_temp_c": -5.0,
        "snow_depth_cm": 60.0 + rise - settle,
        "snowfall_cm": np.where(snow_hours, 1.0, 0.0) if snowfall else np.nan,
    })
    frame["qc_flags"] = [[] for _ in range(len(frame))]
    drop = []
    for column, overrides in (("air_temp_c", temps or {}), ("snow_depth_cm", depth or {})):
        for hour, value in overrides.items():
            at = pd.Timestamp(DAY, tz=TZ) + pd.Timedelta(hours=hour)
            row = frame.index[frame["observed_at"] == at.tz_convert("UTC")][0]
            if value is None:
                drop.append(row)
            else:
                frame.loc[row, column] = value
    return frame.drop(index=drop).reset_index(drop=True)


def traffic(vehicles_by_hour):
    """Hourly counts on the 19th: {hour ending (1-24): vehicles/h}."""
    starts = [pd.Timestamp(DAY, tz=TZ) + pd.Timedelta(hours=h - 1) for h in vehicles_by_hour]
    return pd.DataFrame({"hour_start": pd.DatetimeIndex(starts).tz_convert("UTC"),
                         "vehicles": [float(v) for v in vehicles_by_hour.values()],
                         "qc_flags": [[] for _ in vehicles_by_hour]})


def day_result(frame, counts=None, **overrides):
    """The result of the 19th on hourly weather."""
    thresholds = THRESHOLDS | overrides
    [result] = conditions.evaluate(frame, None, counts, thresholds, TZ, DAY, DAY)
    assert result["mode"] == "hourly"
    return result


def test_defaults_are_the_papers_and_documented_choices():
    """The paper's numbers, plus the two keys this project chose."""
    assert THRESHOLDS["snow_depth_min_cm"] == 55.0
    assert (THRESHOLDS["air_temp_min_c"], THRESHOLDS["air_temp_max_c"]) == (-2.0, 0.0)
    assert THRESHOLDS["traffic_onset_vehicles_per_h"] == 70.0
    assert THRESHOLDS["traffic_strong_vehicles_per_h"] == 140.0
    assert THRESHOLDS["min_trigger_hours"] == 2
    assert THRESHOLDS["snow_decline_window_hours"] == 24


def test_temperatures_exactly_at_0_and_minus_2_are_in_the_band():
    """-2 and 0 degC both pass: two hours at the band's ends trigger the day."""
    result = day_result(weather({13: 0.0, 14: -2.0}))
    assert result["temperature"] == "pass" and result["snow"] == "pass"
    assert result["triggered"] and result["hours"] == 2
    assert len(result["qualifying_hours"]) == 2
    assert "2 h in [-2, 0] °C" in result["temperature_detail"]


def test_temperatures_just_outside_the_band_fail():
    """0.1 and -2.1 degC are outside: nothing triggers and temperature fails."""
    result = day_result(weather({13: 0.1, 14: -2.1}))
    assert result["temperature"] == "fail" and not result["triggered"]
    assert result["severity"] == "none" and result["hours"] == 0
    assert "temperature" in result["explanation"] and "not triggered" in result["explanation"]


@pytest.mark.parametrize("gap", [np.nan, None], ids=["empty value", "missing row"])
def test_gap_in_a_qualifying_spell_is_unknown_not_a_pass(gap):
    """A missing hour in the middle of a 3-hour spell, with 3 hours needed: the day is
    not triggered, but temperature is unknown (not fail) and the day is a watch."""
    result = day_result(weather({12: -1.0, 13: gap, 14: -1.0}), min_trigger_hours=3)
    assert not result["triggered"]
    assert result["temperature"] == "unknown"
    assert result["severity"] == "watch"
    assert "not ruled out" in result["explanation"]
    assert result["hours"] == 2  # the two known hours met everything
    assert any("1 h without temperature" in c for c in result["caveats"])


def test_gap_does_not_hide_a_full_spell_elsewhere():
    """With 2 hours needed, the known part of the spell after the gap triggers."""
    result = day_result(weather({12: -1.0, 13: np.nan, 14: -1.0, 15: -0.5}))
    assert result["triggered"] and result["hours"] == 3


def test_snow_depth_zero_fails_and_missing_depth_is_unknown():
    """A depth of 0 cm (JMA's no-phenomenon, which the readers give as 0) fails the
    snow condition; an empty depth is unknown."""
    all_day = range(1, 25)
    zero = day_result(weather({13: -1.0, 14: -1.0}, depth={h: 0.0 for h in all_day}))
    assert zero["snow"] == "fail" and "max depth 0 cm <= 55 cm" in zero["snow_detail"]
    assert not zero["triggered"]
    missing = day_result(weather({13: -1.0, 14: -1.0}, depth={h: np.nan for h in all_day}))
    assert missing["snow"] == "unknown" and "no snow depth" in missing["snow_detail"]
    assert not missing["triggered"] and missing["severity"] == "watch"


def test_depth_must_be_strictly_above_55_cm():
    """55 cm is not above 55 cm."""
    result = day_result(weather({13: -1.0, 14: -1.0}, depth={h: 55.0 for h in range(1, 25)}))
    assert result["snow"] == "fail" and not result["triggered"]


def test_rising_depth_is_not_a_declining_accumulation():
    """Snow still piling up on the day (depth above every earlier depth) fails."""
    rising = {h: 70.0 + h for h in range(1, 25)}
    result = day_result(weather({13: -1.0, 14: -1.0}, depth=rising))
    assert result["snow"] == "fail" and "depth declining in 0 h" in result["snow_detail"]


def test_no_fresh_snowfall_fails():
    """Without snow in the window before, deep snow alone is not enough."""
    frame = weather({13: -1.0, 14: -1.0})
    frame["snowfall_cm"] = 0.0
    result = day_result(frame)
    assert result["snow"] == "fail" and not result["triggered"]


def test_fresh_snowfall_derived_from_depth_says_so():
    """Without a snowfall element the 6 cm rise of depth is the fresh snow, and the
    result carries the caveat; with snowfall given there is none."""
    derived = day_result(weather({13: -1.0, 14: -1.0}, snowfall=False))
    assert derived["triggered"]
    assert conditions.CAVEAT_DERIVED in derived["caveats"]
    assert "depth increases" in derived["snow_detail"]
    assert conditions.CAVEAT_DERIVED in derived["explanation"]
    given = day_result(weather({13: -1.0, 14: -1.0}))
    assert conditions.CAVEAT_DERIVED not in given["caveats"]


def test_noisy_depth_does_not_add_up_to_fresh_snow():
    """A depth going up and down by 1 cm is not 'fresh snow' of many cm."""
    frame = weather({13: -1.0, 14: -1.0}, snowfall=False)
    frame["snow_depth_cm"] = 60.0 + (np.arange(len(frame)) % 2)
    result = day_result(frame)
    assert result["snow"] == "fail" and not result["triggered"]


def test_traffic_unknown_triggers_on_weather_with_a_caveat():
    """No counts: triggered on weather alone, traffic unknown, severity watch."""
    result = day_result(weather({13: -1.0, 14: -1.0}))
    assert result["triggered"] and result["traffic"] == "unknown"
    assert result["severity"] == "watch"
    assert conditions.CAVEAT_TRAFFIC in result["caveats"]
    assert "traffic unknown" in result["explanation"]


@pytest.mark.parametrize("vehicles, status, triggered, severity", [
    (150, "pass", True, "warning"),
    (140, "pass", True, "watch"),    # strong means above 140
    (70, "pass", True, "watch"),     # the onset level counts
    (69, "fail", False, "none"),
])
def test_traffic_levels(vehicles, status, triggered, severity):
    """Traffic at, above and below the onset and strong levels."""
    counts = traffic({h: vehicles for h in range(1, 25)})
    result = day_result(weather({13: -1.0, 14: -1.0}), counts)
    assert (result["traffic"], result["triggered"], result["severity"]) == (
        status, triggered, severity)
    assert conditions.CAVEAT_TRAFFIC not in result["caveats"]
    assert f"peak {vehicles} vehicles/h" in result["traffic_detail"]


def test_qc_flagged_temperature_is_unknown():
    """A value flagged for its element is ignored (unknown), and the result says so."""
    frame = weather({13: -1.0, 14: -1.0})
    at = (pd.Timestamp(DAY, tz=TZ) + pd.Timedelta(hours=13)).tz_convert("UTC")
    frame.loc[frame["observed_at"] == at, "qc_flags"] = pd.Series(
        [["range:air_temp_c"]], index=frame.index[frame["observed_at"] == at])
    result = day_result(frame)
    assert not result["triggered"] and result["temperature"] == "unknown"
    assert any("QC-flagged" in c for c in result["caveats"])


def test_thresholds_are_overridable():
    """A site with a colder band triggers on -5 degC."""
    result = day_result(weather(), air_temp_min_c=-6.0, air_temp_max_c=-4.0)
    assert result["triggered"] and result["temperature"] == "pass"


def daily_frame(means, lows, highs, depths, snowfalls):
    dates = pd.date_range("2020-01-06", periods=len(means), freq="D")
    return pd.DataFrame({"local_date": dates, "air_temp_mean_c": means,
                         "air_temp_min_c": lows, "air_temp_max_c": highs,
                         "snow_depth_cm": depths, "snowfall_cm": snowfalls,
                         "qc_flags": [[] for _ in means]})


def test_daily_mode():
    """Daily data: the mean in the band passes; a range missing the band fails; a mean
    outside with the range reaching the band is unknown; hours are None."""
    frame = daily_frame(means=[-6, -5, -1.0, -3.0, -8.0],
                        lows=[-9, -8, -3, -6, -10], highs=[-3, -2, 1, -1, -5],
                        depths=[60, 66, 64, 62, 61], snowfalls=[2, 6, 0, 1, 3])
    results = conditions.evaluate(None, frame, None, THRESHOLDS, TZ,
                                  datetime.date(2020, 1, 8), datetime.date(2020, 1, 10))
    assert [r["mode"] for r in results] == ["daily"] * 3
    assert [r["temperature"] for r in results] == ["pass", "unknown", "fail"]
    assert [r["snow"] for r in results] == ["pass", "pass", "pass"]
    assert [r["triggered"] for r in results] == [True, False, False]
    assert [r["severity"] for r in results] == ["watch", "watch", "none"]
    assert all(r["hours"] is None for r in results)
    assert all(conditions.CAVEAT_TRAFFIC in r["caveats"] for r in results)


def test_date_without_weather_is_all_unknown():
    """A date with no weather at all is reported, every condition unknown."""
    [result] = conditions.evaluate(weather(), None, None, THRESHOLDS, TZ,
                                   datetime.date(2016, 2, 1), datetime.date(2016, 2, 1))
    assert result["mode"] == "none" and not result["triggered"]
    assert {result[k] for k in ("snow", "temperature", "traffic")} == {"unknown"}


def canonical_csv(path, frame):
    """Write hourly weather as the canonical CSV the ingest reads."""
    out = frame.assign(observed_at=frame["observed_at"].dt.tz_convert(TZ).map(
        lambda t: t.isoformat()))
    out[["observed_at", "air_temp_c", "snow_depth_cm", "snowfall_cm"]].to_csv(path,
                                                                             index=False)
    return path


def test_evaluate_site_stores_and_replaces(tmp_path):
    """Results land in daily_conditions; re-evaluating replaces, never duplicates."""
    site = sites.add_site(tmp_path, "test-road", TZ)
    db = tmp_path / "history.duckdb"
    path = canonical_csv(tmp_path / "w.csv", weather({13: -1.0, 14: -1.0}))
    report = load.ingest_path(db, "weather", path, site, sites.list_sites(tmp_path),
                              format_name="canonical")
    assert not report.error
    first = conditions.evaluate_site(db, site, datetime.date(2016, 1, 18), DAY)
    assert [r["triggered"] for r in first] == [False, True]
    conditions.evaluate_site(db, site, datetime.date(2016, 1, 18), DAY)
    colder = dataclasses.replace(site, thresholds=site.thresholds | {"air_temp_max_c": -3.0})
    again = conditions.evaluate_site(db, colder, DAY, DAY)
    assert not again[0]["triggered"]
    with store.reader(db) as con:
        rows = con.execute("SELECT local_date, triggered, hours, caveats, qualifying_hours "
                           "FROM daily_conditions ORDER BY local_date").fetchall()
        assert con.execute("SELECT count(*) FROM conditions_results").fetchone()[0] == 2
    assert [str(r[0]) for r in rows] == ["2016-01-18", "2016-01-19"]
    assert rows[1][1] is False and rows[1][2] == 0 and rows[1][4] == []
    assert conditions.CAVEAT_TRAFFIC in rows[1][3]


def test_evaluate_site_errors(tmp_path):
    """Start after end, and a period without weather, are one-line errors."""
    site = sites.add_site(tmp_path, "test-road", TZ)
    db = tmp_path / "history.duckdb"
    with pytest.raises(store.StoreError, match="no history"):
        conditions.evaluate_site(db, site, DAY, DAY)
    path = canonical_csv(tmp_path / "w.csv", weather())
    load.ingest_path(db, "weather", path, site, sites.list_sites(tmp_path),
                     format_name="canonical")
    with pytest.raises(ValueError, match="after end"):
        conditions.evaluate_site(db, site, DAY, datetime.date(2016, 1, 1))
    with pytest.raises(ValueError, match="no weather of site test-road"):
        conditions.evaluate_site(db, site, datetime.date(2017, 1, 1),
                                 datetime.date(2017, 1, 2))


# Real weather from ../shared/data.

def ingest(shared_data, tmp_path, relative, site_id, stations=()):
    """A site (shipped if it exists, else added) with one real file ingested."""
    known = sites.list_sites(tmp_path)
    site = known.get(site_id) or sites.add_site(tmp_path, site_id, TZ)
    if stations:
        site = dataclasses.replace(site, station_names=tuple(stations))
    db = tmp_path / "history.duckdb"
    report = load.ingest_path(db, "weather", shared_data / relative, site,
                              sites.list_sites(tmp_path))
    assert not report.error and report.site_ids == (site.id,)
    return db, site


def test_sukayu_field_week_triggers_nothing(shared_data, tmp_path):
    """Sukayu, 19-25 Jan 2016: 2.2-2.6 m of snow, but -3 to -11 degC all week."""
    db, site = ingest(shared_data, tmp_path,
                      "weather/jma_sukayu/sukayu_historical_obs_daily.csv", "sukayu")
    results = conditions.evaluate_site(db, site, datetime.date(2016, 1, 19),
                                       datetime.date(2016, 1, 25))
    assert len(results) == 7
    assert not any(r["triggered"] for r in results)
    assert {r["mode"] for r in results} == {"daily"}
    assert {r["temperature"] for r in results} == {"fail"}
    assert {r["severity"] for r in results} == {"none"}
    assert "whole day outside [-2, 0] °C" in results[0]["temperature_detail"]


@pytest.fixture(scope="module")
def asahikawa(shared_data, tmp_path_factory):
    """standard.csv (Asahikawa, hourly, Oct 2020 - May 2021) ingested and evaluated."""
    tmp_path = tmp_path_factory.mktemp("asahikawa")
    db, site = ingest(shared_data, tmp_path, "weather/jma_obsdl/standard.csv", "asahikawa",
                      stations=["旭川"])
    results = conditions.evaluate_site(db, site, datetime.date(2020, 10, 1),
                                       datetime.date(2021, 5, 1))
    raw = read_jma_obsdl(shared_data / "weather/jma_obsdl/standard.csv").frame
    return results, raw.set_index("observed_at")


def test_asahikawa_triggers_only_days_meeting_depth_and_temperature(asahikawa):
    """Every triggered day's qualifying hours really have depth > 55 cm and -2 to 0
    degC in the raw file; every triggered day is explained."""
    results, raw = asahikawa
    assert len(results) == 213 and {r["mode"] for r in results} == {"hourly"}
    triggered = [r for r in results if r["triggered"]]
    assert 5 <= len(triggered) <= 40
    for r in triggered:
        assert r["snow"] == "pass" and r["temperature"] == "pass"
        assert r["traffic"] == "unknown" and r["severity"] == "watch"
        hours = raw.loc[pd.DatetimeIndex(r["qualifying_hours"])]
        assert len(hours) == r["hours"] >= THRESHOLDS["min_trigger_hours"]
        assert (hours["snow_depth_cm"] > 55).all()
        assert hours["air_temp_c"].between(-2.0, 0.0).all()
        assert r["explanation"].startswith(f"{r['date'].isoformat()}: corrugation "
                                           "conditions met")
        assert "max depth" in r["explanation"] and "°C" in r["explanation"]
        assert conditions.CAVEAT_DERIVED in r["caveats"]
        assert conditions.CAVEAT_TRAFFIC in r["caveats"]


def test_asahikawa_days_failing_depth_or_temperature_never_trigger(asahikawa):
    """A day whose depth never exceeds 55 cm, or with no two consecutive hours in the
    band, is not triggered."""
    results, raw = asahikawa
    local = (raw.index - pd.Timedelta(microseconds=1)).tz_convert(TZ).date
    for r in results:
        day = raw[local == r["date"]]
        band = day["air_temp_c"].between(-2.0, 0.0).to_numpy()
        if day["snow_depth_cm"].max() <= 55 or conditions.longest_run(band) < 2:
            assert not r["triggered"], r["explanation"]


def test_asahikawa_no_phenomenon_depth_is_zero_not_unknown(asahikawa):
    """31 Oct 2020: JMA wrote 'no phenomenon' (0 cm) all day: snow fails."""
    results, _ = asahikawa
    day = next(r for r in results if r["date"] == datetime.date(2020, 10, 31))
    assert day["snow"] == "fail" and "max depth 0 cm" in day["snow_detail"]


def test_hokkaido_january_2020_goes_through_the_daily_path(shared_data, tmp_path):
    """JMA's daily tables: daily mode, no hours; Asahikawa and Sapporo never exceed
    55 cm (51 and 39 cm), so snow fails every day there."""
    etrn = "weather/jma_etrn_scraped/"
    by_site = {}
    for name, site_id in (("上川地方旭川2020_1.csv", "asahikawa"),
                          ("石狩地方札幌2020_1.csv", "sapporo-tollgate"),
                          ("後志地方倶知安2020_1.csv", "kutchan"),
                          ("上川地方幌加内2020_1.csv", "horokanai")):
        db, site = ingest(shared_data, tmp_path, etrn + name, site_id)
        results = conditions.evaluate_site(db, site, datetime.date(2020, 1, 1),
                                           datetime.date(2020, 1, 31))
        by_site[site_id] = results
        assert len(results) == 31 and {r["mode"] for r in results} == {"daily"}
        assert all(r["hours"] is None for r in results)
        assert all("daily data" in " ".join(r["caveats"]) for r in results)
        for r in results:
            if r["triggered"]:
                assert r["snow"] == "pass" and r["temperature"] == "pass"
                assert r["explanation"].endswith(".")
        if site_id in ("asahikawa", "sapporo-tollgate"):
            assert {r["snow"] for r in results} <= {"fail", "unknown"}
            assert not any(r["triggered"] for r in results)
    # Kutchan, 9 Jan 2020: 57 cm (58 the day before) after 4 cm of snow, mean -1.8 degC.
    kutchan = {r["date"].day: r for r in by_site["kutchan"]}
    assert kutchan[9]["triggered"] and kutchan[9]["severity"] == "watch"
    assert "depth 57 cm > 55 cm" in kutchan[9]["explanation"]
    assert "mean -1.8 °C" in kutchan[9]["explanation"]


# The outlook: the same engine on forecast weather.

ISSUED = pd.Timestamp("2016-01-18 18:00", tz=TZ)


def forecast_csv(path, frame, issued):
    """Write hours of ``frame`` as a canonical forecast CSV issued at ``issued``."""
    out = canonical_csv(path, frame)
    table = pd.read_csv(out)
    table.insert(0, "kind", "forecast")
    table.insert(0, "issued_at", issued.isoformat())
    table.to_csv(path, index=False)
    return path


@pytest.fixture
def forecast_site(tmp_path):
    """A site with observations up to the issue and two forecasts of the 19th: the
    18:00 issue meets the conditions (13:00-14:00 at -1 degC), the 06:00 one does not."""
    site = sites.add_site(tmp_path, "test-road", TZ)
    db = tmp_path / "history.duckdb"
    frame = weather({13: -1.0, 14: -1.0})
    ends = frame["observed_at"]
    known = sites.list_sites(tmp_path)
    paths = [canonical_csv(tmp_path / "obs.csv", frame[ends <= ISSUED]),
             forecast_csv(tmp_path / "f18.csv", frame[ends > ISSUED], ISSUED),
             forecast_csv(tmp_path / "f06.csv", weather()[ends > ISSUED - pd.Timedelta("12h")],
                          ISSUED - pd.Timedelta("12h"))]
    for path in paths:
        report = load.ingest_path(db, "weather", path, site, known, format_name="canonical")
        assert not report.error and not report.rejected
    return db, site


def test_outlook_on_a_forecast_meeting_the_conditions_triggers(forecast_site):
    """The newest issue triggers the 19th, marked forecast, with its issue time;
    the look-back came from the observations; stored in conditions_outlook only."""
    db, site = forecast_site
    result = conditions.outlook(db, site, DAY)
    assert result["source"] == "forecast" and result["issued_at"] == ISSUED
    assert result["triggered"] and result["hours"] == 2 and result["snow"] == "pass"
    assert result["explanation"].startswith("Outlook (forecast): 2016-01-19")
    assert result["observed_hours"] == 66 and result["forecast_hours"] == 30
    assert "forecast issued 2016-01-18T09:00:00+00:00" in result["caveats"][0]
    with store.reader(db) as con:
        rows = con.execute("SELECT local_date, issued_at, source, triggered "
                           "FROM conditions_outlook").fetchall()
        assert con.execute("SELECT count(*) FROM daily_conditions").fetchone()[0] == 0
        observed = con.execute("SELECT max(observed_at) FROM weather_hourly").fetchone()[0]
    assert len(rows) == 1 and rows[0][2] == "forecast" and rows[0][3] is True
    assert pd.Timestamp(observed) == ISSUED
    conditions.outlook(db, site, DAY)
    with store.reader(db) as con:
        assert con.execute("SELECT count(*) FROM conditions_outlook").fetchone()[0] == 1


def test_outlook_uses_the_issue_asked_for(forecast_site):
    """issued_before picks the older issue (-5 degC all day: temperature fails)."""
    db, site = forecast_site
    result = conditions.outlook(db, site, DAY, issued_before=ISSUED - pd.Timedelta("1h"))
    assert result["issued_at"] == ISSUED - pd.Timedelta("12h")
    assert not result["triggered"] and result["temperature"] == "fail"


def test_outlook_ignores_observations_after_the_issue(forecast_site, tmp_path):
    """Observed hours of the 19th (all -5 degC) do not change the outlook issued before."""
    db, site = forecast_site
    frame = weather()
    path = canonical_csv(tmp_path / "later.csv", frame[frame["observed_at"] > ISSUED])
    load.ingest_path(db, "weather", path, site, sites.list_sites(tmp_path),
                     format_name="canonical")
    result = conditions.outlook(db, site, DAY)
    assert result["triggered"] and result["observed_hours"] == 66
    assert not conditions.evaluate_site(db, site, DAY, DAY)[0]["triggered"]


def test_outlook_without_a_forecast_says_how_to_get_one(forecast_site):
    """No forecast of the date: one-line error naming the ingest."""
    db, site = forecast_site
    with pytest.raises(ValueError, match="no forecast of site test-road for 2016-01-25"):
        conditions.outlook(db, site, datetime.date(2016, 1, 25))


# Real traffic: the UCI I-94 hourly counts (Minneapolis-St Paul) through ingest.

I94 = "traffic/Metro_Interstate_Traffic_Volume.csv"
I94_TZ = "America/Chicago"
I94_DAY = datetime.date(2017, 1, 18)


def retimed(frame, day, timezone):
    """``frame`` (hourly weather about DAY in Tokyo) moved to the same local clock
    hours about ``day`` in ``timezone``."""
    local = frame["observed_at"].dt.tz_convert(TZ).dt.tz_localize(None)
    moved = (local + pd.Timedelta(days=(day - DAY).days)).dt.tz_localize(timezone)
    return frame.assign(observed_at=moved.dt.tz_convert("UTC"))


@pytest.fixture(scope="module")
def i94(shared_data, tmp_path_factory):
    """The I-94 counts ingested into a site in Minneapolis's zone, and the raw
    counts of 18 Jan 2017 by local hour start."""
    tmp_path = tmp_path_factory.mktemp("i94")
    site = sites.add_site(tmp_path, "i94", I94_TZ)
    db = tmp_path / "history.duckdb"
    report = load.ingest_path(db, "traffic", shared_data / I94, site,
                              sites.list_sites(tmp_path))
    assert not report.error and report.kind == "traffic_hourly"
    raw = pd.read_csv(shared_data / I94, usecols=["date_time", "traffic_volume"])
    raw["date_time"] = pd.to_datetime(raw["date_time"])
    day = raw[raw["date_time"].dt.date == I94_DAY].drop_duplicates("date_time")
    with store.reader(db) as con:
        _, _, counts = conditions.read_inputs(con, site.id, I94_DAY, I94_DAY, 0)
    return site, counts, day.set_index("date_time")["traffic_volume"]


@pytest.mark.parametrize("band_hours, levels, triggered, severity", [
    # Night hours 02:00-04:00 local carry 394 and 456 vehicles/h.
    ((3, 4), (70, 140), True, "warning"),   # the paper's levels: a freeway is busy
    ((3, 4), (500, 1000), False, "none"),   # both hours below a 500/h onset
    ((4, 5), (500, 1000), False, "none"),   # 456 then 950: one hour only
    ((5, 6), (500, 1000), True, "warning"),  # 950 and 2,763 (> 1,000: strong)
    ((5, 6), (500, 3000), True, "watch"),   # neither above a 3,000/h strong level
], ids=["paper levels", "night below onset", "one hour at onset", "strong",
        "onset only"])
def test_traffic_rule_reads_real_i94_counts(i94, band_hours, levels, triggered, severity):
    """The onset and strong levels test the real count of the hour ending at each
    weather hour (local clock of the site), read from the ingested UCI file."""
    site, counts, raw = i94
    frame = retimed(weather({h: -1.0 for h in band_hours}), I94_DAY, I94_TZ)
    thresholds = THRESHOLDS | {"traffic_onset_vehicles_per_h": levels[0],
                               "traffic_strong_vehicles_per_h": levels[1]}
    [result] = conditions.evaluate(frame, None, counts, thresholds, I94_TZ, I94_DAY, I94_DAY)
    assert result["triggered"] is triggered and result["severity"] == severity
    assert result["traffic"] == "pass"  # the day's busy hours pass either way
    assert f"peak {raw.max():.0f} vehicles/h" in result["traffic_detail"]
    assert f"{int((raw >= levels[0]).sum())} h at >= {levels[0]}" in result["traffic_detail"]
    assert conditions.CAVEAT_TRAFFIC not in " ".join(result["caveats"])
