"""Security faults: queries that try to write or escape, links out of the drop
folders, hostile text in reports, secrets in the environment.

The basic refusals (INSERT, DROP, ATTACH a file, INSTALL, LOAD json, COPY TO, SET,
read_csv and glob of /etc, a DELETE after a SELECT) are in tests/pipeline/store/test_store.py;
links out of a drop folder through ``files_in`` in tests/pipeline/test_night.py;
the report's escaping of every input text in tests/pipeline/test_report.py
(``test_input_text_is_escaped_in_the_html``, ``test_markdown_summary``). This adds
the other statement kinds and file functions, the end-to-end paths and the secrets.
"""

import datetime
import uuid

import pytest

from corrugation.cli import main
from corrugation.pipeline import night, report, sites, store

from faultkit import SITE, ingest, jpeg_bytes, table_checksums

# (SQL, text of the refusal)
REFUSED = [
    ("UPDATE ingest_runs SET kind = 'x'", "refused UPDATE statement: the history is read-only"),
    ("DELETE FROM rejected_inputs", "refused DELETE statement"),
    ("CREATE TABLE t (a INTEGER)", "refused CREATE statement"),
    ("CREATE TEMP TABLE t AS SELECT 1", "refused CREATE statement"),
    ("CREATE MACRO m(a) AS a", "refused CREATE statement"),
    ("CREATE SECRET s (TYPE s3, KEY_ID 'a', SECRET 'b')", "refused CREATE statement"),
    ("ATTACH ':memory:' AS other", "refused ATTACH statement: queries may not attach"),
    ("DETACH history", "refused DETACH statement"),
    ("FORCE INSTALL httpfs", "queries may not install or load extensions"),
    ("LOAD httpfs", "queries may not install or load extensions"),
    ("UPDATE EXTENSIONS", "refused UNKNOWN statement"),  # a bare ValueError before
    ("COPY ingest_runs FROM '/etc/passwd'", "refused COPY statement: queries may not read "
                                            "or write files"),
    ("EXPORT DATABASE '/tmp/corrugation-export'", "refused EXPORT statement"),
    ("PRAGMA database_list", "refused PRAGMA statement"),
    ("RESET threads", "refused SET statement"),
    ("SET enable_external_access = true", "refused SET statement"),
    ("USE memory", "refused SET statement"),
    ("CALL pragma_version()", "refused CALL statement"),
    ("CHECKPOINT", "refused CALL statement"),
    ("VACUUM", "refused VACUUM statement"),
    ("BEGIN TRANSACTION", "refused TRANSACTION statement"),
    # EXPLAIN ANALYZE runs what it explains: judged by the inner statement (before,
    # only the read-only connection stopped these, with an "SQL error").
    ("EXPLAIN ANALYZE DELETE FROM ingest_runs", "refused DELETE statement"),
    ("EXPLAIN ANALYZE COPY (SELECT 1) TO '/tmp/corrugation-x.csv'", "refused COPY statement"),
    ("EXPLAIN CREATE TABLE t AS SELECT 1", "refused CREATE statement"),
    ("SELECT * FROM read_text('/etc/passwd')", "queries may read only the history database"),
    ("SELECT * FROM read_blob('/etc/passwd')", "queries may read only the history database"),
    ("SELECT * FROM read_json_auto('/etc/passwd')", "may read only the history database"),
    ("SELECT * FROM read_parquet('/etc/passwd')", "may read only the history database"),
    ("SELECT * FROM sniff_csv('/etc/passwd')", "may read only the history database"),
    ("SELECT * FROM parquet_metadata('/etc/passwd')", "may read only the history database"),
    ("SELECT * FROM read_csv(['/etc/passwd', '/etc/hosts'])", "may read only the history"),
    ("SELECT * FROM 'https://example.com/x.csv'", "may read only the history database"),
    ("SELECT * FROM duckdb_secrets()", "may read only the history database"),
    ("WITH x AS (SELECT * FROM read_text('/etc/passwd')) SELECT * FROM x", "may read only"),
    ("SUMMARIZE SELECT * FROM read_csv('/etc/passwd')", "may read only the history"),
    ("DESCRIBE SELECT * FROM read_csv('/etc/passwd')", "may read only the history"),
    ("EXPLAIN ANALYZE SELECT * FROM read_text('/etc/passwd')", "may read only the history"),
    ("SELECT * FROM query('SELECT * FROM read_text(''/etc/passwd'')')", "may read only"),
    ("SELECT 1; COPY ingest_runs TO '/tmp/corrugation-y.csv'", "refused COPY statement"),
]
# Not even parsed as a read of a file or a setting: an SQL error, never content.
ERRORS = ["SELECT * FROM '/etc/passwd'", "SELECT getenv('HOME')",
          "SELECT * FROM query('ATTACH '':memory:'' AS m')",
          "SELECT * FROM query('SET lock_configuration = false')",
          "SELECT * FROM sqlite_scan('/etc/passwd', 't')"]


@pytest.fixture
def history(env, tmp_path):
    """A history with one ingested file, and its checksums."""
    path = tmp_path / "w.csv"
    path.write_text("observed_at,air_temp_c\n2016-01-19T01:00:00+09:00,-1\n")
    ingest(env, "weather", path)
    return env[1], table_checksums(env[1])


def test_query_refuses_every_write_attach_extension_and_file_read(history, tmp_path):
    """Each refused with its reason in one line; after all of them, every table is as
    it was and no file was written."""
    db, before = history
    files_before = sorted(db.parent.rglob("*"))
    for sql, message in REFUSED:
        with pytest.raises(store.QueryRefused) as info:
            store.query(db, sql)
        assert message in str(info.value) and "\n" not in str(info.value), sql
    for sql in ERRORS:
        with pytest.raises(store.StoreError) as info:
            store.query(db, sql)
        assert "root:" not in str(info.value) and "\n" not in str(info.value), sql
    assert table_checksums(db) == before
    assert sorted(db.parent.rglob("*")) == files_before
    assert not list(tmp_path.parent.glob("corrugation-*"))
    assert store.query(db, "SELECT count(*) FROM weather_hourly")[1] == [(1,)]


@pytest.mark.parametrize("sql", ["UPDATE EXTENSIONS", "EXPLAIN ANALYZE DELETE FROM photos",
                                 "SELECT * FROM read_text('/etc/passwd')"])
def test_the_query_command_refuses_in_one_line_with_exit_2(history, capsys, sql):
    db, _ = history
    code = main(["query", sql, "--db", str(db)])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "refused" in err


def test_ingest_through_the_drop_folder_never_reads_a_linked_file(env, tmp_path):
    """Files from files_in are ingested; the link to a file outside (a weather CSV
    with a canary value) is skipped with a note, and its content is nowhere in the
    history."""
    outside = tmp_path / "outside.csv"
    outside.write_text("observed_at,air_temp_c,station\n"
                       "2016-01-19T05:00:00+09:00,-1.5,CANARY-OUTSIDE\n")
    drop = night.drop_folders(env[0], env[2][SITE]).weather
    drop.mkdir(parents=True)
    (drop / "ok.csv").write_text("observed_at,air_temp_c\n2016-01-19T01:00:00+09:00,-1\n")
    (drop / "evil.csv").symlink_to(outside)
    (drop / "linked").symlink_to(tmp_path)
    files, notes = night.files_in(drop)
    assert [p.name for p in files] == ["ok.csv"] and len(notes) == 2
    for path in files:
        assert ingest(env, "weather", path).error == ""
    assert b"CANARY-OUTSIDE" not in env[1].read_bytes()
    with store.reader(env[1]) as con:
        assert con.execute("SELECT count(*) FROM ingest_runs").fetchone()[0] == 1


def test_hostile_names_from_a_real_ingest_render_as_text(env, tmp_path):
    """A site name, station, file name and cell holding HTML or script, loaded by the
    real ingest, come out escaped in the day report and its Markdown."""
    home, db, _ = env
    attack = "<script>alert(1)</script>"
    sites.add_site(home, "hostile", "Asia/Tokyo", name=f"Gate {attack}")
    known = sites.list_sites(home)
    site = known["hostile"]
    path = tmp_path / "<img src=x onerror=alert(1)>.csv"
    path.write_text("observed_at,air_temp_c,station\n"
                    f"2016-01-19T01:00:00+09:00,-1,{attack}\n"
                    f"2016-01-19T02:00:00+09:00,{attack},{attack}\n")
    from corrugation.pipeline.ingest import load
    result = load.ingest_path(db, "weather", path, site, known)
    assert result.rejected == 1 and attack in result.rejections[0][1]
    out = report.write_day_report(db, site, datetime.date(2016, 1, 19),
                                  out_dir=tmp_path / "reports",
                                  missing=[f"camera {attack}: 1 unreadable frame"])
    html = out["html"].read_text(encoding="utf-8")
    for text in (html, out["markdown_text"]):
        assert attack not in text and "<img src=x" not in text
        assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text
    assert "&lt;img src=x onerror=alert(1)&gt;.csv" in html  # the file name
    assert "<script" not in html


def test_no_secret_or_environment_reaches_output_logs_or_the_home(env, tmp_path,
                                                                  monkeypatch, capfd):
    """With secrets in the environment, ingest (good and bad inputs), query, sites,
    conditions, detect and a refused query print none of them, and no file under
    the data home (the database included) holds them."""
    home, db, _ = env
    secret = f"supersecret-{uuid.uuid4().hex}"
    canary = f"canary-{uuid.uuid4().hex}"
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", secret)
    monkeypatch.setenv("CORRUGATION_TEST_CANARY", canary)
    monkeypatch.setenv("CORRUGATION_HOME", str(home))
    (tmp_path / "w.csv").write_text("observed_at,air_temp_c\n2016-01-19T01:00:00+09:00,-1\n"
                                    "2016-01-19T02:00:00+09:00,x\n")
    (tmp_path / "bad.csv").write_bytes(b"\x00\x01")
    camera = tmp_path / "cam"
    camera.mkdir()
    (camera / "20160119_120000.jpg").write_bytes(jpeg_bytes())
    (camera / "20160119_121000.jpg").write_bytes(b"no")
    codes = [
        main(["sites"]),
        main(["ingest", "weather", str(tmp_path / "w.csv"), str(tmp_path / "bad.csv"),
              "--site", SITE, "--json"]),
        main(["ingest", "photos", str(camera), "--site", SITE, "--camera", "gate-north"]),
        main(["ingest", "traffic", str(tmp_path / "missing.csv"), "--site", SITE]),
        main(["query", "SELECT * FROM ingest_runs, rejected_inputs", "--format", "json"]),
        main(["query", "SELECT * FROM duckdb_settings()"]),
        main(["query", "SELECT getenv('AWS_SECRET_ACCESS_KEY')"]),
        main(["conditions", "--site", SITE, "--start", "2016-01-19", "--end", "2016-01-19",
              "--json"]),
        main(["detect", str(camera / "20160119_121000.jpg"), "--json"]),
    ]
    out, err = capfd.readouterr()
    assert codes[0] == 0 and codes[1] == 1 and codes[4] == 0 and codes[6] == 2
    for text in (out, err):
        assert secret not in text and canary not in text
        assert "AWS_SECRET_ACCESS_KEY=" not in text and "CORRUGATION_TEST_CANARY" not in text
    files = [p for p in home.rglob("*") if p.is_file()]
    assert db in files
    for path in files:
        data = path.read_bytes()
        assert secret.encode() not in data and canary.encode() not in data, path
        assert b"CORRUGATION_TEST_CANARY" not in data, path
