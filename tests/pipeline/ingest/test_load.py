"""Tests of corrugation.pipeline.ingest.load: ingest end to end."""

import pandas as pd
import pytest

from corrugation.pipeline import sites, store
from corrugation.pipeline.ingest import load

CSV = ("observed_at,air_temp_c,snow_depth_cm,snowfall_cm,station\n"
       "2016-01-19T12:00:00+09:00,-1.2,61,0.5,札幌\n"
       "2016-01-19T13:00:00+09:00,-0.8,,0.0,札幌\n"
       "2016-01-19T14:00:00+09:00,-1.0,60,0,札幌\n"
       "2016-01-19T14:00:00+09:00,-1.0,60,0,札幌\n"
       "2016-01-19T15:00:00+09:00,x,60,0,札幌\n")


@pytest.fixture
def env(tmp_path):
    """A data home, its database path and the known sites."""
    known = sites.list_sites(tmp_path)
    return tmp_path, tmp_path / "history.duckdb", known


def ingest(env, path, kind="weather", site="sapporo-tollgate", **kwargs):
    """Ingest one path into env's database."""
    home, db, known = env
    return load.ingest_path(db, kind, path, known[site], known, **kwargs)


def contents(db):
    """Every row of every table, for comparing states of the database."""
    with store.reader(db) as con:
        tables = [r[0] for r in con.execute(
            "SELECT table_name FROM information_schema.tables "
            "WHERE table_type = 'BASE TABLE' ORDER BY 1").fetchall()]
        return {t: sorted(map(repr, con.execute(f"SELECT * FROM {t}").fetchall()))
                for t in tables}


def test_counts_and_rows(env, tmp_path):
    """Accepted, flagged and rejected add up to the input rows, each with a reason."""
    path = tmp_path / "w.csv"
    path.write_text(CSV)
    report = ingest(env, path, format_name="canonical")
    assert (report.accepted, report.flagged, report.rejected) == (3, 0, 2)
    assert [line for line, _ in report.rejections] == [5, 6]
    with store.reader(env[1]) as con:
        rows = con.execute("SELECT source, local_date, snow_depth_cm FROM weather_hourly "
                           "ORDER BY observed_at").fetchall()
        assert rows[0][0] == "canonical:札幌" and str(rows[0][1]) == "2016-01-19"
        assert rows[1][2] is None  # missing stays missing
        assert con.execute("SELECT count(*) FROM rejected_inputs").fetchone()[0] == 2


def test_ingesting_twice_leaves_content_unchanged(env, tmp_path):
    """A repeated ingest of the same file changes no row of any table."""
    path = tmp_path / "w.csv"
    path.write_text(CSV)
    ingest(env, path, format_name="canonical")
    before = contents(env[1])
    again = ingest(env, path, format_name="canonical")
    assert again.repeated
    assert contents(env[1]) == before


def test_local_date_follows_the_hour_ending_convention(env, tmp_path):
    """An observation at local 00:00 belongs to the day before (JMA's hour 24)."""
    path = tmp_path / "w.csv"
    path.write_text("observed_at,air_temp_c\n2016-01-20T00:00:00+09:00,-1\n"
                    "2016-01-20T01:00:00+09:00,-2\n")
    ingest(env, path, format_name="canonical")
    with store.reader(env[1]) as con:
        dates = [str(r[0]) for r in con.execute(
            "SELECT local_date FROM weather_hourly ORDER BY observed_at").fetchall()]
    assert dates == ["2016-01-19", "2016-01-20"]


def test_multi_station_rows_go_to_their_sites(env, tmp_path):
    """Stations map to sites by their [station] names; unknown ones are rejected."""
    home, db, _ = env
    sites.add_site(home, "asahikawa", "Asia/Tokyo")
    text = (home / "sites" / "asahikawa.toml").read_text().replace(
        "names = []", 'names = ["旭川"]')
    (home / "sites" / "asahikawa.toml").write_text(text)
    known = sites.list_sites(home)
    path = tmp_path / "m.csv"
    path.write_text("observed_at,air_temp_c,station\n2021-03-10T01:00+09:00,2.0,旭川\n"
                    "2021-03-10T01:00+09:00,2.3,札幌\n2021-03-10T01:00+09:00,1.0,帯広\n")
    report = load.ingest_path(db, "weather", path, known["sapporo-tollgate"], known,
                              format_name="canonical")
    assert report.site_ids == ("asahikawa", "sapporo-tollgate")
    assert report.rejected == 1 and "帯広" in report.rejections[0][1]


def test_unreadable_file_is_recorded_and_others_still_load(env, tmp_path):
    """A file that cannot be read is one stored rejection; it does not stop others."""
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"\x00\xff\xfe")
    good = tmp_path / "w.csv"
    good.write_text(CSV)
    report = ingest(env, bad)
    assert report.error and "bad.bin" in report.error
    assert ingest(env, good, format_name="canonical").accepted == 3
    with store.reader(env[1]) as con:
        assert con.execute("SELECT format, rejected FROM ingest_runs WHERE source_path "
                           "LIKE '%bad.bin'").fetchall() == [("unreadable", 1)]


def test_a_failed_load_writes_nothing(env, tmp_path, monkeypatch):
    """A failure inside the load rolls back the rows and the run together."""
    path = tmp_path / "w.csv"
    path.write_text(CSV)

    def fail(*args):
        raise RuntimeError("disk full")
    monkeypatch.setattr(store.loads, "record_run", fail)
    with pytest.raises(RuntimeError):
        ingest(env, path, format_name="canonical")
    with store.reader(env[1]) as con:
        assert con.execute("SELECT count(*) FROM weather_hourly_obs").fetchone()[0] == 0


def test_daily_view_aggregates_clean_hours_only(env, tmp_path):
    """weather_daily's hourly aggregates skip flagged values and say how many."""
    path = tmp_path / "w.csv"
    rows = [f"2016-01-19T{h:02d}:00:00+09:00,{-1.0 - 0.1 * h:.1f},60,0.5" for h in range(1, 24)]
    rows.append("2016-01-20T00:00:00+09:00,30.0,60,0.5")  # hour 24: a spike
    path.write_text("observed_at,air_temp_c,snow_depth_cm,snowfall_cm\n" + "\n".join(rows) + "\n")
    ingest(env, path, format_name="canonical")
    with store.reader(env[1]) as con:
        row = con.execute("SELECT air_temp_max_c, snowfall_cm, hours, qc_flags FROM "
                          "weather_daily WHERE origin = 'hourly'").fetchone()
    assert row[0] == pytest.approx(-1.1) and row[1] == pytest.approx(12.0) and row[2] == 24
    assert row[3] == ["ignored_flagged_hours:1"]


def test_photos_need_a_camera(env, tmp_path):
    """A site with two cameras needs --camera for a photo directory."""
    report = ingest(env, tmp_path, kind="photos")
    assert "--camera" in report.error


def test_run_id_is_deterministic():
    """The same input loaded the same way has the same run id."""
    assert load.run_id("k", "f", "s", None, "abc") == load.run_id("k", "f", "s", None, "abc")
    assert load.run_id("k", "f", "s", None, "abc") != load.run_id("k", "f", "t", None, "abc")


@pytest.mark.parametrize("relative", ["weather/jma_obsdl/sunshine-data-sapporo.csv",
                                      "weather/jma_obsdl/month.csv",
                                      "images/textures/brick.png"])
def test_real_files_we_cannot_use_are_refused(env, shared_data, relative):
    """Sunshine, monthly aggregates and images are refused in one line, and stored."""
    report = ingest(env, shared_data / relative)
    assert report.error and relative.split("/")[-1] in report.error
    assert "\n" not in report.error


def test_jma_variants_give_one_series_in_the_history(env, shared_data):
    """All obsdl variants load into the same rows of weather_hourly, not copies."""
    folder = shared_data / "weather" / "jma_obsdl"
    home, db, known = env
    sites.add_site(home, "asahikawa", "Asia/Tokyo")
    path = home / "sites" / "asahikawa.toml"
    path.write_text(path.read_text().replace("names = []", 'names = ["旭川"]'))
    known = sites.list_sites(home)
    site = known["asahikawa"]
    first = load.ingest_path(db, "weather", folder / "standard.csv", site, known)
    assert (first.accepted + first.flagged, first.rejected) == (5112, 0)
    with store.reader(db) as con:
        before = con.execute("SELECT observed_at, air_temp_c, snow_depth_cm FROM "
                             "weather_hourly WHERE site_id = 'asahikawa' "
                             "ORDER BY 1").fetchall()
    for name in ("web-format.csv", "split-date.csv", "with-pref.csv"):
        load.ingest_path(db, "weather", folder / name, site, known)
    with store.reader(db) as con:
        after = con.execute("SELECT observed_at, air_temp_c, snow_depth_cm FROM "
                            "weather_hourly WHERE site_id = 'asahikawa' "
                            "ORDER BY 1").fetchall()
        sources = con.execute("SELECT DISTINCT source FROM weather_hourly_obs").fetchall()
        stored = con.execute("SELECT count(*) FROM weather_hourly_obs").fetchone()[0]
        deepest = con.execute("SELECT max(snow_depth_cm) FROM weather_daily WHERE "
                              "site_id = 'asahikawa' AND origin = 'hourly'").fetchone()[0]
    assert after == before and len(after) == 5112
    assert sources == [("jma:旭川",)] and stored == 5112  # replaced, not appended
    assert deepest == 109.0


def test_multi_station_file_routes_to_two_sites(env, shared_data):
    """multi-stn.csv puts 札幌 rows in the Sapporo site and 旭川 rows in Asahikawa's."""
    home, db, _ = env
    sites.add_site(home, "asahikawa", "Asia/Tokyo")
    path = home / "sites" / "asahikawa.toml"
    path.write_text(path.read_text().replace("names = []", 'names = ["旭川"]'))
    known = sites.list_sites(home)
    report = load.ingest_path(db, "weather", shared_data / "weather/jma_obsdl/multi-stn.csv",
                              known["sapporo-tollgate"], known)
    assert report.site_ids == ("asahikawa", "sapporo-tollgate")
    with store.reader(db) as con:
        counts = dict(con.execute("SELECT site_id, count(*) FROM weather_hourly "
                                  "GROUP BY 1").fetchall())
    assert counts == {"asahikawa": 2736, "sapporo-tollgate": 2736}


def test_uci_duplicates_collapse_and_conflicts_would_be_flagged(env, shared_data):
    """The I-94 file's 7,629 repeated weather rows are rejected as duplicates."""
    home, db, _ = env
    sites.add_site(home, "i94", "America/Chicago")
    known = sites.list_sites(home)
    report = load.ingest_path(db, "traffic", shared_data / "traffic" /
                              "Metro_Interstate_Traffic_Volume.csv", known["i94"], known)
    assert report.accepted + report.flagged == 40575
    assert report.rejected == 7629
    assert all(reason.startswith("duplicate of line") for _, reason in report.rejections)
    with store.reader(db) as con:
        assert con.execute("SELECT max(vehicles) FROM traffic_hourly").fetchone()[0] == 7280
        assert con.execute("SELECT count(*) FROM rejected_inputs").fetchone()[0] == 7629


def test_wrong_encoding_is_one_line(env, tmp_path):
    """A canonical CSV saved as Shift_JIS is refused naming the file and encoding."""
    path = tmp_path / "sjis.csv"
    path.write_bytes("observed_at,air_temp_c,station\n2016-01-19T00:00Z,-1,札幌\n"
                     .encode("cp932"))
    report = ingest(env, path, format_name="canonical")
    assert "sjis.csv" in report.error and "utf-8" in report.error
    assert "\n" not in report.error


def test_site_column_mapping_is_detected(env, tmp_path):
    """A site's [columns.weather] lets its own CSV layout load without --format."""
    home, db, _ = env
    sites.add_site(home, "own-station", "Europe/Oslo")
    config = home / "sites" / "own-station.toml"
    config.write_text(config.read_text() + '\n[columns.weather]\nobserved_at = "Tid"\n'
                      'air_temp_c = "Temp_F"\n[units.weather]\nair_temp_c = "degF"\n')
    known = sites.list_sites(home)
    path = tmp_path / "station.csv"
    path.write_text("Tid,Temp_F\n2016-01-19 00:00,32\n2016-01-19 01:00,30.2\n")
    report = load.ingest_path(db, "weather", path, known["own-station"], known)
    assert report.format == "canonical" and report.accepted == 2
    with store.reader(db) as con:
        temps = [r[0] for r in con.execute("SELECT air_temp_c FROM weather_hourly "
                                           "ORDER BY observed_at").fetchall()]
    assert temps == pytest.approx([0.0, -1.0])


FORECAST_CSV = ("issued_at,kind,observed_at,air_temp_c,snow_depth_cm,snowfall_cm\n"
                + "".join(f"2016-01-18T{issue}:00:00+09:00,forecast,"
                          f"2016-01-19T{h:02d}:00:00+09:00,{t},62,0\n"
                          for issue, t in (("06", -3.0), ("18", -1.0)) for h in (1, 2, 3)))


def test_forecasts_go_to_their_own_table_never_to_observations(env, tmp_path):
    """Forecast rows (two issues of the same hours) land in weather_forecast_hourly,
    keyed by issue; weather_hourly and weather_daily stay empty; a repeat changes
    nothing; hours after the present are not flagged future."""
    path = tmp_path / "forecast.csv"
    path.write_text(FORECAST_CSV)
    report = ingest(env, path, now=pd.Timestamp("2016-01-18T10:00Z"))
    assert report.kind == "weather_forecast_hourly" and report.accepted == 6
    assert report.flagged == 0
    before = contents(env[1])
    assert ingest(env, path).repeated and contents(env[1]) == before
    with store.reader(env[1]) as con:
        assert con.execute("SELECT count(*) FROM weather_hourly").fetchone()[0] == 0
        assert con.execute("SELECT count(*) FROM weather_daily").fetchone()[0] == 0
        rows = con.execute("SELECT issued_at, local_date, air_temp_c FROM "
                           "weather_forecast_hourly ORDER BY issued_at, observed_at").fetchall()
    assert len(rows) == 6 and {str(r[1]) for r in rows} == {"2016-01-19"}
    assert [r[2] for r in rows] == [-3.0] * 3 + [-1.0] * 3


def test_a_photo_folder_whose_every_frame_is_refused_is_recorded(tmp_path):
    """All frames unreadable: nothing is loaded, every file is a stored rejection."""
    from corrugation.pipeline import sites, store
    from corrugation.pipeline.ingest.load import ingest_path
    folder = tmp_path / "cam"
    folder.mkdir()
    for name in ("a_20260115_110000.jpg", "b_20260115_120000.jpg"):
        (folder / name).write_bytes(b"not a jpeg")
    site = sites.get_site(tmp_path, "sapporo-tollgate")
    db = tmp_path / "h.duckdb"
    report = ingest_path(db, "photos", folder, site, {site.id: site}, camera_id="gate-north")
    assert not report.error and report.accepted == 0 and report.rejected == 2
    with store.reader(db) as con:
        assert con.execute("SELECT count(*) FROM photos").fetchone() == (0,)
        assert con.execute("SELECT count(*) FROM rejected_inputs").fetchone() == (2,)
