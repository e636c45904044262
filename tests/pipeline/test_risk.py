"""Tests of corrugation.pipeline.risk and snow_fit: triggered days to risk and advice."""

import dataclasses
import datetime
import json

import numpy as np
import pandas as pd
import pytest

from corrugation.model import fleet
from corrugation.pipeline import conditions, risk, sites, snow_fit, store
from corrugation.pipeline.ingest import load

TZ = "Asia/Tokyo"
DAY = datetime.date(2016, 1, 19)

#: Small ensembles keep the tests quick; the defaults are exercised by the benchmark.
#: The scale limit is lifted so that 80 passages stand for the day's 1,106 vehicles:
#: these tests check bookkeeping, not the scaled heights.
SMALL = {"ensemble_members": 12, "advice_members": 4, "max_simulated_passages": 80,
         "max_passage_scale": 20.0, "road_length_m": 20.0}
#: Contract columns of the risk_daily view.
CONTRACT_COLUMNS = {
    "site_id", "local_date", "triggered", "risk_level", "predicted_height_m",
    "predicted_wavelength_m", "height_low_m", "height_high_m", "passages_to_hazard",
    "passages", "camera_evidence", "explanation", "advice_json", "growth_json"}


def weather_csv(path):
    """Canonical hourly weather, 16-19 Jan 2016 (JST): 6 cm of snow early on the 17th
    lift the depth from 60 to 66 cm, then it settles 1 cm every 12 h; -5 degC except
    the hours ending 12:00-18:00 on the 19th, at -1 degC (the day's trigger)."""
    ends = pd.date_range("2016-01-16 01:00", "2016-01-20 00:00", freq="h", tz=TZ)
    start, peak = pd.Timestamp("2016-01-17 00:00", tz=TZ), pd.Timestamp("2016-01-17 06:00",
                                                                         tz=TZ)
    rise = np.clip((ends - start) / pd.Timedelta("1h"), 0, 6)
    settle = np.floor(np.clip((ends - peak) / pd.Timedelta("1h"), 0, None) / 12)
    warm = (ends >= pd.Timestamp("2016-01-19 12:00", tz=TZ)) & (
        ends <= pd.Timestamp("2016-01-19 18:00", tz=TZ))
    pd.DataFrame({"observed_at": [t.isoformat() for t in ends],
                  "air_temp_c": np.where(warm, -1.0, -5.0),
                  "snow_depth_cm": 60.0 + rise - settle,
                  "snowfall_cm": np.where((ends > start) & (ends <= peak), 1.0, 0.0)}
                 ).to_csv(path, index=False)
    return path


def traffic_csv(path, day=DAY):
    """Hourly counts of a day (varying, so that no persistence flag hides them)."""
    starts = [pd.Timestamp(day, tz=TZ) + pd.Timedelta(hours=h) for h in range(24)]
    counts = [60 + 7 * h for h in range(24)]
    pd.DataFrame({"hour_start": [s.isoformat() for s in starts],
                  "vehicles": counts}).to_csv(path, index=False)
    return path


def add_ripple_day(db, site_id, day, onset=None, wavelength_m=None, frames_ok=10):
    """A ripple_day_results row as the detector would write it."""
    row = {"site_id": site_id, "camera_id": "cam", "local_date": day, "timezone": TZ,
           "frames": frames_ok, "frames_ok": frames_ok, "frames_present": 5 if onset else 0,
           "onset_at": onset, "present_from_start": False, "growth_stop_at": None,
           "peak_at": None, "max_score": 0.9, "wavelength_m": wavelength_m,
           "wavelength_px": None, "calibrated": wavelength_m is not None,
           "evidence_paths": [], "smooth_window_min": 30.0, "presence_threshold": 0.5,
           "sustain_frames": 3, "growth_fraction": 0.9, "model_version": "test",
           "analysed_at": pd.Timestamp("2016-01-20", tz="UTC")}
    with store.writer(db) as con:
        con.execute("DELETE FROM ripple_day_results WHERE site_id = ? AND local_date = ?",
                    [site_id, day])
        con.execute(f"INSERT INTO ripple_day_results ({', '.join(row)}) VALUES "
                    f"({', '.join('?' for _ in row)})", list(row.values()))


@pytest.fixture
def history(tmp_path):
    """A site with the 19th triggered from 12:00 to 18:00 (JST), traffic, conditions."""
    site = sites.add_site(tmp_path, "test-road", TZ)
    db = tmp_path / "history.duckdb"
    known = sites.list_sites(tmp_path)
    load.ingest_path(db, "weather", weather_csv(tmp_path / "w.csv"), site, known,
                     format_name="canonical")
    load.ingest_path(db, "traffic", traffic_csv(tmp_path / "t.csv"), site, known,
                     format_name="canonical")
    conditions.evaluate_site(db, site, datetime.date(2016, 1, 18), DAY)
    small = dataclasses.replace(site, risk=site.risk | SMALL)
    return tmp_path, db, small


def stored(db, day):
    with store.reader(db) as con:
        frame = con.execute("SELECT * FROM risk_daily WHERE local_date = ?", [day]).df()
    return frame


def test_triggered_day_is_simulated_and_stored(history):
    """A triggered day gets a prediction, a band, a growth curve and ranked advice."""
    _, db, site = history
    result = risk.assess_day(db, site, DAY)
    assert set(risk.JSON_KEYS) <= set(result)
    assert result["triggered"] and result["risk_level"] in risk.RISK_LEVELS[1:]
    low, high = result["height_band_m"]
    assert low <= result["predicted_height_m"] <= high
    # Qualifying hours end 12:00-18:00 JST: the counts of the hours from 11:00 on.
    assert result["vehicles"] == sum(60 + 7 * h for h in range(11, 18))
    assert result["passages"] == SMALL["max_simulated_passages"]
    assert result["passage_scale"] == pytest.approx(result["vehicles"] / 80)
    assert result["ensemble_members"] == SMALL["ensemble_members"]
    assert result["camera_evidence"] == risk.NO_CAMERA
    row = stored(db, DAY).iloc[0]
    assert row["risk_level"] == result["risk_level"]
    assert row["height_low_m"] == pytest.approx(low)
    growth = json.loads(row["growth_json"])
    assert growth[-1]["passage"] == round(result["vehicles"])
    assert all(g["low_m"] <= g["height_m"] <= g["high_m"] for g in growth)
    assert "qualifying hour" in row["explanation"]


def test_reassessing_a_day_stores_the_same_content(history):
    """Fixed seeds from site and date: a re-run replaces the row with equal content."""
    _, db, site = history
    first = risk.assess_day(db, site, DAY)
    before = stored(db, DAY)
    second = risk.assess_day(db, site, DAY)
    after = stored(db, DAY)
    assert first == second
    pd.testing.assert_frame_equal(before, after)
    with store.reader(db) as con:
        assert con.execute("SELECT count(*) FROM risk_results").fetchone()[0] == 1


def test_untriggered_day_is_stored_without_simulation(history):
    """Not triggered: risk none, nothing simulated, still one row."""
    _, db, site = history
    day = datetime.date(2016, 1, 18)
    result = risk.assess_day(db, site, day)
    assert not result["triggered"] and result["risk_level"] == "none"
    assert result["passages"] == 0 and result["advice"] == []
    row = stored(db, day).iloc[0]
    assert not row["triggered"] and row["passages"] == 0
    assert pd.isna(row["predicted_height_m"]) and json.loads(row["growth_json"]) == []


def test_view_has_the_contract_columns_and_no_wall_clock(history):
    """risk_daily offers the documented columns; no computed_at."""
    _, db, site = history
    risk.assess_day(db, site, DAY)
    columns = set(stored(db, DAY).columns)
    assert CONTRACT_COLUMNS <= columns
    assert not any(c.endswith("_at") for c in columns)


def test_advice_is_ranked_with_its_evidence(history):
    """Offered measures the measurements confirm come first, ranked by effect; the
    unconfirmed ones follow unranked (heating last); every item carries its
    evidence, and a withheld one contradicts a confirmed sign."""
    _, db, site = history
    result = risk.assess_day(db, site, DAY)
    advice, withheld = result["advice"], result["withheld_advice"]
    ranked = [a for a in advice if a["rank"] is not None]
    assert [a["rank"] for a in ranked] == list(range(1, len(ranked) + 1))
    assert advice[:len(ranked)] == ranked and all(a["confirmed"] for a in ranked)
    assert [a["effect"] for a in ranked] == sorted(a["effect"] for a in ranked)
    rest = advice[len(ranked):]
    assert rest and all(a["status"] == "unconfirmed" and not a["confirmed"] for a in rest)
    assert rest[-1]["action"] == "pavement heating" and rest[-1]["effect"] is None
    for item in advice + withheld:
        assert item["evidence"] and item["evidence_sign"] in (-1, 1)
    for item in withheld:
        assert item["confirmed"] and item["effect_sign"] == -item["evidence_sign"]
    actions = {a["action"] for a in advice + withheld}
    assert {"softer suspension", "stiffer suspension", "speed limit",
            "traffic regulation", "pavement heating"} <= actions
    for item in advice + withheld:
        if item["action"] == "speed limit":
            assert 0 < item["height_ceiling_m"]


@pytest.mark.parametrize("action, effect, status", [
    ("speed limit", 0.5, "withheld"),
    ("speed limit", -0.3, "offered"),
    ("traffic regulation", 0.02, "offered"),
    ("traffic regulation", 0.4, "withheld"),
    ("softer suspension", -0.2, "unconfirmed"),
    ("stiffer suspension", -0.2, "unconfirmed"),
    ("pavement heating", None, "unconfirmed"),
])
def test_a_measure_is_judged_by_the_measurements(action, effect, status):
    """A confirmed sign the simulation contradicts withholds the measure; an
    unconfirmed one is never offered as confirmed."""
    judged = risk.with_evidence({"action": action, "effect": effect})
    assert judged["status"] == status
    assert judged["confirmed"] == risk.MEASURE_EVIDENCE[action]["confirmed"]


@pytest.mark.parametrize("onset, wavelength, evidence", [
    (pd.Timestamp("2016-01-19 08:00", tz="UTC"), 0.8, risk.RIPPLES_SEEN),
    (None, None, risk.CLEAN_ROAD),
])
def test_camera_evidence_is_read_and_stored(history, onset, wavelength, evidence):
    """An onset on a camera is 'ripples seen'; usable frames without one, 'clean road'."""
    _, db, site = history
    add_ripple_day(db, site.id, DAY, onset=onset, wavelength_m=wavelength)
    result = risk.assess_day(db, site, DAY)
    assert result["camera_evidence"] == evidence
    assert result["observed_wavelength_m"] == wavelength


@pytest.mark.parametrize("height, probability, evidence, level", [
    (0.012, 0.7, risk.NO_CAMERA, "high"),
    (0.008, 0.5, risk.NO_CAMERA, "high"),
    (0.006, 0.1, risk.NO_CAMERA, "moderate"),
    (0.002, 0.25, risk.NO_CAMERA, "moderate"),
    (0.002, 0.1, risk.NO_CAMERA, "low"),
    (0.002, 0.1, risk.RIPPLES_SEEN, "moderate"),
    (0.006, 0.1, risk.RIPPLES_SEEN, "moderate"),
    (0.012, 0.7, risk.RIPPLES_SEEN, "high"),
    (0.012, 0.7, risk.CLEAN_ROAD, "moderate"),
    (0.002, 0.1, risk.CLEAN_ROAD, "low"),
])
def test_risk_level_table(height, probability, evidence, level):
    """The documented rule: predicted height and probability against the hazard; the
    cameras raise a low day to moderate, never to high, and a clean road lowers."""
    got, reason = risk.risk_level(True, height, probability, 0.01, evidence)
    assert got == level
    assert reason.startswith(level) and "10 mm hazard" in reason


def test_not_triggered_is_none_whatever_the_cameras_say():
    """No conditions, no risk, even with ripples on camera."""
    assert risk.risk_level(False, 0.05, 1.0, 0.01, risk.RIPPLES_SEEN)[0] == "none"


def test_no_high_day_below_the_hazard():
    """A median far below the hazard is never high, whatever the cameras saw."""
    for evidence in (risk.RIPPLES_SEEN, risk.NO_CAMERA, risk.CLEAN_ROAD):
        assert risk.risk_level(True, 0.003, 0.3, 0.01, evidence)[0] != "high"


def test_unknown_traffic_hours_are_taken_at_the_onset_level():
    """A qualifying hour without a count is simulated at the onset level, said so."""
    end = pd.Timestamp("2016-01-19 13:00", tz=TZ).tz_convert("UTC")
    condition = {"qualifying_hours": [end, end + pd.Timedelta(hours=1)]}
    traffic = pd.DataFrame({"hour_start": [end - pd.Timedelta(hours=1)],
                            "vehicles": [90.0], "qc_flags": [[]]})
    vehicles, caveats = risk.vehicles_per_qualifying_hour(
        condition, traffic, sites.DEFAULT_THRESHOLDS, TZ, DAY)
    assert vehicles == [90.0, 70.0]
    assert "traffic unknown in 1 qualifying hour" in caveats[0]


def test_day_without_conditions_is_an_error(history):
    """The conditions must run first; the message says how."""
    _, db, site = history
    with pytest.raises(ValueError, match="corrugation conditions"):
        risk.assess_day(db, site, datetime.date(2016, 2, 1))


def test_day_seed_depends_on_site_and_date():
    """Fixed per site-day, different between days and sites."""
    assert risk.day_seed("a", DAY) == risk.day_seed("a", DAY)
    assert risk.day_seed("a", DAY) != risk.day_seed("b", DAY)
    assert risk.day_seed("a", DAY) != risk.day_seed("a", DAY + datetime.timedelta(1))


def test_site_tables_reach_the_simulation(tmp_path):
    """[snow], [snow.uncertainty], [fleet.*] and [risk] of a site file are used."""
    sites.add_site(tmp_path, "custom", TZ)
    path = tmp_path / "sites" / "custom.toml"
    path.write_text(path.read_text() + """
[risk]
hazard_height_m = 0.02

[snow]
critical_speed_kmh = 6.0

[snow.uncertainty]
height_limit_factor = [0.9, 1.1]

[fleet.truck]
share = 1.0
frequency_hz = {mean = 2.5, sd = 0.1}
speed_kmh = {mean = 30.0, sd = 3.0}
mass_kg = 2000.0
damping_ratio = 0.2
unsprung_mass_kg = 250.0
""")
    site = sites.get_site(tmp_path, "custom")
    assert site.risk["hazard_height_m"] == 0.02
    assert risk.site_snow(site).critical_speed_kmh == 6.0
    assert risk.site_uncertainty(site)["height_limit_factor"] == (0.9, 1.1)
    [truck] = risk.site_fleet(site)
    assert (truck.name, truck.frequency_mean_hz, truck.mass_kg) == ("truck", 2.5, 2000.0)
    assert truck.unsprung_mass_kg == 250.0


def test_an_unknown_snow_field_is_named(tmp_path):
    """A [snow] key the model does not have (e.g. a retired one) is refused by name."""
    sites.add_site(tmp_path, "custom", TZ)
    path = tmp_path / "sites" / "custom.toml"
    path.write_text(path.read_text() + "[snow]\nfroude_length_m = 0.3\n")
    with pytest.raises(ValueError, match="unknown field froude_length_m"):
        risk.site_snow(sites.get_site(tmp_path, "custom"))


@pytest.mark.parametrize("extra, match", [
    ("[risk]\nhazard_mm = 3\n", "unknown risk key"),
    ("[snow]\nwheel_radius_m = \"big\"\n", "snow.wheel_radius_m"),
    ("[fleet.car]\nshare = 1.0\nfrequency_hz = {mean = 1.2}\nspeed_kmh = {mean = 20}\n"
     "mass_kg = 300\ndamping_ratio = 0.3\ntyre_stiffness_n_per_m = \"soft\"\n",
     "fleet.car.tyre_stiffness_n_per_m"),
    ("[fleet.car]\nshare = 1.0\n", "fleet.car.frequency_hz"),
])
def test_bad_site_tables_are_refused(tmp_path, extra, match):
    """A malformed road table fails to load, naming the key."""
    sites.add_site(tmp_path, "custom", TZ)
    path = tmp_path / "sites" / "custom.toml"
    path.write_text(path.read_text() + extra)
    with pytest.raises(ValueError, match=match):
        sites.load_site(path)


def test_fit_site_without_observations_is_an_error(history):
    """No ripple days with an onset: NoObservations, a ValueError."""
    _, db, site = history
    with pytest.raises(snow_fit.NoObservations, match="no observed ripple days"):
        snow_fit.fit_site(db, site)


def test_fit_site_follows_the_observed_growth(history):
    """An early onset is fitted with faster-growing snow than a late one; the fit is
    written to the site's [snow] with its note."""
    home, db, site = history
    site = dataclasses.replace(site, risk=site.risk | {"max_simulated_passages": 1200})
    fits = {}
    for onset in ("2016-01-19 03:00", "2016-01-19 09:00"):  # 12:00 and 18:00 JST
        add_ripple_day(db, site.id, DAY, onset=pd.Timestamp(onset, tz="UTC"))
        fits[onset] = snow_fit.fit_site(db, site, factors=(0.25, 1.0, 4.0), members=3)
    early, late = (fits[k] for k in sorted(fits))
    # The counts from 11:00 (the first qualifying hour) up to each onset.
    assert early["observations"][0]["passages_to_onset"] == 60 + 7 * 11
    assert late["observations"][0]["passages_to_onset"] == sum(60 + 7 * h for h in range(11, 18))
    assert early["deformation_fitted"] and late["deformation_fitted"]
    key = "deformation_coefficient_n_per_m"
    predicted = [f["best"]["predictions"][0]["passages_to_visible"] for f in (early, late)]
    assert predicted[0] < predicted[1]
    assert early["snow"] != late["snow"]
    assert early["best"]["error"] == min(g["error"] for g in early["grid"])
    written = sites.write_snow(home, site.id, late["snow"], "test fit")
    assert written.snow[key] == pytest.approx(late["snow"][key])
    assert "# test fit" in (home / "sites" / "test-road.toml").read_text()


def test_fit_site_uses_an_observed_wavelength(history):
    """A calibrated camera's wavelength enters the fit's error."""
    _, db, site = history
    add_ripple_day(db, site.id, DAY, onset=pd.Timestamp("2016-01-19 07:00", tz="UTC"),
                   wavelength_m=1.5)
    fit = snow_fit.fit_site(db, site, factors=(1.0,), members=2)
    [obs] = fit["observations"]
    assert obs["wavelength_m"] == 1.5
    [point] = fit["grid"]
    predicted = point["predictions"][0]["wavelength_m"]
    passages = point["predictions"][0]["passages_to_visible"]
    expected = (np.log(predicted / 1.5) ** 2
                + np.log(passages / obs["passages_to_onset"]) ** 2)
    assert point["error"] == pytest.approx(expected)


def test_default_passage_cap_is_the_models():
    """The site default and the model default cap agree."""
    assert sites.DEFAULT_RISK["max_simulated_passages"] == fleet.DEFAULT_MAX_PASSAGES


def test_fit_site_without_a_growth_time_keeps_a_s_and_fits_the_wavelength(history):
    """Ripples seen before the first qualifying hour: only Â_S moves, to the wavelength."""
    _, db, site = history
    site = dataclasses.replace(site, risk=site.risk | {"max_simulated_passages": 1200})
    add_ripple_day(db, site.id, DAY, onset=pd.Timestamp("2016-01-19 01:00", tz="UTC"),
                   wavelength_m=0.45)
    fit = snow_fit.fit_site(db, site, factors=(0.5, 1.0, 2.0), members=2)
    assert fit["observations"][0]["passages_to_onset"] is None
    assert not fit["deformation_fitted"] and len(fit["grid"]) == 3
    key = "deformation_coefficient_n_per_m"
    assert fit["snow"][key] == fit["previous"][key]
    assert fit["best"]["predictions"][0]["wavelength_m"] == pytest.approx(0.45, rel=0.2)


# Real records: Asahikawa's JMA hourly weather with the UCI I-94 freeway counts.

ASAHIKAWA = "weather/jma_obsdl/asahikawa-temp-snow.csv"
I94 = "traffic/Metro_Interstate_Traffic_Volume.csv"
REAL_DAY = datetime.date(2021, 2, 18)
#: The I-94 weekday whose clock hours are replayed on REAL_DAY (a Thursday, as is
#: 18 Feb 2021).
I94_DAY = datetime.date(2017, 2, 16)


def test_a_real_day_with_freeway_traffic_is_simulated_unscaled_enough(shared_data,
                                                                     tmp_path):
    """Real weather and real (freeway-heavy) counts: the day's vehicles are the counts
    of its qualifying hours, each simulated passage stands for at most two, and the
    ripples come out washboard-spaced, within eq. 5's ceiling."""
    site = sites.add_site(tmp_path, "asahikawa", TZ)
    db = tmp_path / "history.duckdb"
    known = sites.list_sites(tmp_path)
    assert not load.ingest_path(db, "weather", shared_data / ASAHIKAWA, site, known).error
    raw = pd.read_csv(shared_data / I94, usecols=["date_time", "traffic_volume"])
    raw["date_time"] = pd.to_datetime(raw["date_time"])
    day = raw[raw["date_time"].dt.date == I94_DAY].drop_duplicates("date_time")
    counts = dict(zip(day["date_time"].dt.hour, day["traffic_volume"]))
    assert len(counts) == 24
    rows = ["hour_start,vehicles"] + [
        f"{REAL_DAY.isoformat()}T{hour:02d}:00:00+09:00,{n}" for hour, n in counts.items()]
    (tmp_path / "i94.csv").write_text("\n".join(rows) + "\n")
    assert not load.ingest_path(db, "traffic", tmp_path / "i94.csv", site, known,
                                format_name="canonical").error
    conditions.evaluate_site(db, site, REAL_DAY, REAL_DAY)
    quick = {"ensemble_members": 6, "advice_members": 2, "road_length_m": 10.0,
             "frequency_factors": [0.7], "speed_limits_kmh": [10.0]}
    result = risk.assess_day(db, dataclasses.replace(site, risk=site.risk | quick),
                             REAL_DAY)
    assert result["triggered"]
    with store.reader(db) as con:
        ends = con.execute("SELECT qualifying_hours FROM daily_conditions WHERE "
                           "local_date = ?", [REAL_DAY]).fetchone()[0]
    hours = [(risk.utc_instant(t).tz_convert(TZ) - pd.Timedelta(hours=1)).hour for t in ends]
    assert result["vehicles"] == sum(counts[h] for h in hours) > 10_000
    assert 1.0 < result["passage_scale"] <= fleet.MAX_PASSAGE_SCALE
    assert 0.2 < result["predicted_wavelength_m"] < 1.5
    ceiling = 2 * np.sqrt(2) * risk.site_snow(site).height_limit_m(30 / 3.6)
    assert 0 < result["predicted_height_m"] <= ceiling
