"""Tests of corrugation.cli: the command-line contract."""

import json
import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from corrugation.cli import main
from corrugation.model.parameters import TrackParameters
from corrugation.model.track import simulate


def run(capsys, *argv):
    """Run the CLI in-process; return (exit code, stdout, stderr)."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_json_contract(capsys):
    """simulate --json prints one object with the documented keys."""
    code, out, _ = run(capsys, "simulate", "--json", "--duration", "100")
    assert code == 0
    result = json.loads(out)
    keys = {"parameters", "wave_number", "wavelength_m", "peak_to_peak_m", "rms_m",
            "rms_per_revolution_m", "final_profile_m", "volume_drift_m2", "transient_s"}
    assert keys <= set(result)
    assert result["parameters"]["rpm"] == 12.0
    assert result["parameters"]["natural_frequency_hz"] == pytest.approx(2.52, abs=0.005)
    assert len(result["final_profile_m"]) == 500
    assert len(result["rms_per_revolution_m"]) == 20


@pytest.mark.parametrize("argv", [
    ["--frequency", "4.36", "--rpm", "15"],
    ["--spring", "50", "--mass", "0.2", "--damping", "0.05", "--dt", "0.005", "--seed", "3"],
])
def test_simulate_flags_reach_the_model(capsys, argv):
    """Each flag sets its parameter, and the JSON matches a direct run."""
    code, out, _ = run(capsys, "simulate", "--json", "--duration", "60", *argv)
    assert code == 0
    result = json.loads(out)
    p = result["parameters"]
    params = TrackParameters(**{k: p[k] for k in (
        "mass_kg", "spring_n_per_m", "damping_n_s_per_m", "rpm", "dt_s", "duration_s",
        "seed")})
    assert result["wave_number"] == simulate(params).summary["wave_number"]
    if "--frequency" in argv:
        assert p["natural_frequency_hz"] == pytest.approx(4.36)
    else:
        assert (p["spring_n_per_m"], p["mass_kg"], p["seed"]) == (50.0, 0.2, 3)


def test_simulate_text_output(capsys):
    """Without --json the summary is printed for people."""
    code, out, _ = run(capsys, "simulate", "--duration", "100")
    assert code == 0
    assert "wave number (spectral peak)" in out and "pattern drift" in out


@pytest.mark.parametrize("argv, message", [
    (["simulate", "--mass", "-1"], "mass_kg must be > 0"),
    (["simulate", "--dt", "0"], "dt_s must be > 0"),
    (["simulate", "--rpm", "0"], "rpm must be > 0"),
    (["simulate", "--rpm", "nan"], "must be finite"),
    (["simulate", "--frequency", "2", "--spring", "25"], "not allowed with"),
    (["simulate", "--frequency", "-3"], "frequency_hz must be > 0"),
    (["reproduce", "--seeds", "0"], "--seeds must be >= 1"),
    (["analyze-profile", "missing.csv"], "no such file"),
    (["analyze-profile", "x.csv", "--rpm", "12", "--speed-m-s", "0.3"], "not allowed with"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_arguments_give_one_line_and_exit_2(capsys, argv, message):
    """User errors: one line on stderr, exit code 2, no traceback."""
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err and out == ""


def test_console_script_error_has_no_traceback(tmp_path):
    """The installed command reports a bad argument in one line, exit 2."""
    exe = os.path.join(os.path.dirname(sys.executable), "corrugation")
    done = subprocess.run([exe, "simulate", "--mass", "-1"], capture_output=True,
                          text=True, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "corrugation: error: mass_kg must be > 0, not -1.0"]


def test_reproduce_json_and_figures(capsys, tmp_path):
    """reproduce --json follows the contract and writes Figs. 12-14."""
    code, out, err = run(capsys, "reproduce", "--seeds", "1", "--json",
                         "--output-dir", str(tmp_path))
    result = json.loads(out)
    assert code == (0 if result["passed"] else 1)
    assert {"rpm", "frequency_hz", "wave_number", "paper_wave_number"} <= set(result["points"][0])
    assert set(result["fits"]) == {"9", "12", "15"}
    assert set(result["paper_fits"]["15"]) == {"alpha", "beta"}
    for name in ("fig12_profiles.png", "fig13_running_spectra.png", "fig14_wave_number.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    assert "reproduce: 32/32 runs" in err  # 27 points x 1 seed + 5 threshold runs


def write_time_series(path, sim, header=True):
    """Write a simulation's history as a 100 Hz laser record, heights in mm."""
    p = sim.parameters
    z = np.concatenate([sim.initial_profile_m, sim.history_m.ravel()])
    t = np.arange(z.size) * p.dt_s
    with open(path, "w") as handle:
        if header:
            handle.write("time_s,height_mm\n")
        for ti, zi in zip(t, z):
            handle.write(f"{ti:.2f},{zi * 1e3:.4f}\n")


def test_analyze_profile_counts_a_record_as_the_simulator_does(capsys, tmp_path):
    """A simulated run written as a laser record gives the simulated wave number."""
    sim = simulate(TrackParameters.from_frequency(3.56, duration_s=150.0))
    path = tmp_path / "laser.csv"
    write_time_series(path, sim)
    code, out, _ = run(capsys, "analyze-profile", str(path), "--rpm", "12", "--json",
                       "--output-dir", str(tmp_path))
    assert code == 0
    result = json.loads(out)
    assert {"wave_number", "wavelength_m", "rms_m", "revolutions"} <= set(result)
    assert result["wave_number"] == sim.summary["wave_number"]
    assert result["revolutions"] == sim.parameters.revolutions + 1  # + the initial one
    assert result["wavelength_m"] == pytest.approx(sim.summary["wavelength_m"], rel=1e-3)
    assert (tmp_path / "laser_running_spectrum.png").exists()


def test_analyze_profile_compare_simulation(capsys, tmp_path):
    """--compare-simulation adds a run with the same speed, track and length."""
    sim = simulate(TrackParameters(rpm=9.0, duration_s=120.0))
    path = tmp_path / "run.txt"
    write_time_series(path, sim, header=False)
    code, out, _ = run(capsys, "analyze-profile", str(path), "--speed-m-s",
                       str(sim.parameters.track_speed_m_s), "--height-unit", "mm",
                       "--compare-simulation", "--json", "--output-dir", str(tmp_path))
    assert code == 0
    result = json.loads(out)
    assert result["simulation"]["wave_number"] == result["wave_number"]
    assert result["simulation"]["parameters"]["rpm"] == pytest.approx(9.0, rel=1e-3)


def test_analyze_profile_warns_on_implausible_heights(capsys, tmp_path):
    """Heights in mm read as metres are flagged on stderr, not silently accepted."""
    sim = simulate(TrackParameters(duration_s=30.0))
    path = tmp_path / "mm.txt"
    write_time_series(path, sim, header=False)
    code, _, err = run(capsys, "analyze-profile", str(path), "--rpm", "12", "--no-figures")
    assert code == 0
    assert "check the height unit" in err
    code, _, err = run(capsys, "analyze-profile", str(path), "--rpm", "12", "--no-figures",
                       "--height-unit", "mm")
    assert "warning" not in err


def test_analyze_profile_needs_a_speed_for_time(capsys, tmp_path):
    """A time series without a speed is refused in one line."""
    path = tmp_path / "t.csv"
    path.write_text("time,height\n0,0\n1,1\n")
    code, _, err = run(capsys, "analyze-profile", str(path))
    assert code == 2 and "track speed" in err


def test_rig_record_keeps_its_numbers_and_adds_the_revolution_measure(capsys, tmp_path):
    """The rig path's keys and numbers are the simulator's; final_revolution adds the
    periodic measure (wheel-rig validation definition) of the last revolution, and of
    the compared simulation's."""
    sim = simulate(TrackParameters(duration_s=150.0))
    path = tmp_path / "laser.csv"
    write_time_series(path, sim)
    code, out, _ = run(capsys, "analyze-profile", str(path), "--rpm", "12", "--json",
                       "--no-figures", "--compare-simulation")
    assert code == 0
    result = json.loads(out)
    assert result["wave_number"] == sim.summary["wave_number"]
    assert result["rms_m"] == pytest.approx(sim.summary["rms_m"], rel=1e-3)
    final, simulated = result["final_revolution"], result["simulation"]["final_revolution"]
    assert final["has_ripples"] and simulated["has_ripples"]
    assert final["wave_number"] == simulated["wave_number"] == sim.summary["wave_number"]
    assert final["long_wave_cutoff_m"] == pytest.approx(sim.parameters.circumference_m / 2)
    assert final["crest_trough_m"] == pytest.approx(simulated["crest_trough_m"], rel=0.01)
    code, out, _ = run(capsys, "analyze-profile", str(path), "--rpm", "12", "--no-figures")
    assert "Final revolution, measured as the wheel-rig validation figures are" in out


@pytest.fixture
def home(tmp_path, monkeypatch):
    """A fresh data home in the environment, as a user's shell would set it."""
    monkeypatch.setenv("CORRUGATION_HOME", str(tmp_path / "home"))
    monkeypatch.delenv("CORRUGATION_DB", raising=False)
    return tmp_path / "home"


def weather_csv(path):
    """A small canonical weather file with one bad row."""
    path.write_text("observed_at,air_temp_c,snow_depth_cm\n2016-01-19T12:00+09:00,-1,61\n"
                    "2016-01-19T13:00+09:00,oops,60\n")
    return path


def test_ingest_query_round_trip(capsys, home, tmp_path):
    """ingest prints the counts; query reads them back in each format."""
    path = weather_csv(tmp_path / "w.csv")
    code, out, _ = run(capsys, "ingest", "weather", str(path), "--site", "sapporo-tollgate",
                       "--format", "canonical")
    assert code == 0 and "1 accepted, 0 flagged, 1 rejected" in out
    assert "rejected line 3" in out
    assert (home / "history.duckdb").is_file()
    code, out, _ = run(capsys, "query", "SELECT site_id, air_temp_c FROM weather_hourly",
                       "--format", "json")
    assert json.loads(out) == [{"site_id": "sapporo-tollgate", "air_temp_c": -1.0}]
    code, out, _ = run(capsys, "query", "SELECT line, reason FROM rejected_inputs",
                       "--format", "csv")
    assert out.splitlines()[0] == "line,reason" and out.splitlines()[1].startswith("3,")
    code, out, _ = run(capsys, "query", "SELECT observed_at FROM weather_hourly")
    assert "2016-01-19T03:00:00+00:00" in out and "(1 row)" in out


def test_ingest_json_and_db_flag(capsys, home, tmp_path):
    """--json gives per-input counts; --db puts the history elsewhere."""
    path = weather_csv(tmp_path / "w.csv")
    db = tmp_path / "elsewhere.duckdb"
    code, out, _ = run(capsys, "ingest", "weather", str(path), "--site", "sapporo-tollgate",
                       "--format", "canonical", "--json", "--db", str(db))
    result = json.loads(out)
    assert (result["accepted"], result["flagged"], result["rejected"]) == (1, 0, 1)
    assert result["inputs"][0]["rejections"][0]["line"] == 3
    assert db.is_file() and not (home / "history.duckdb").exists()


def test_ingest_bad_file_keeps_going_and_fails(capsys, home, tmp_path):
    """A missing file is a one-line error and exit 1; the other file still loads."""
    good = weather_csv(tmp_path / "w.csv")
    code, out, err = run(capsys, "ingest", "weather", str(tmp_path / "missing.csv"),
                         str(good), "--site", "sapporo-tollgate", "--format", "canonical")
    assert code == 1
    assert err.strip().splitlines() == [
        f"corrugation: error: {tmp_path / 'missing.csv'}: no such file or directory"]
    assert "1 accepted" in out


@pytest.mark.parametrize("argv, message", [
    (["ingest", "weather", "x.csv", "--site", "atlantis"], "unknown site 'atlantis'"),
    (["ingest", "weather", "x.csv", "--site", "sapporo-tollgate", "--format", "xls"],
     "unknown weather format 'xls'"),
    (["query", "DELETE FROM ingest_runs"], "refused DELETE"),
    (["sites", "add", "x", "--timezone", "Nowhere/Land"], "unknown time zone"),
])
def test_history_commands_user_errors(capsys, home, tmp_path, argv, message):
    """Bad sites, formats, writes and zones: one line, exit 2."""
    weather_csv(tmp_path / "x.csv")
    code, out, err = run(capsys, *[str(tmp_path / a) if a == "x.csv" else a for a in argv])
    if argv[0] == "query":
        run(capsys, "ingest", "weather", str(tmp_path / "x.csv"), "--site",
            "sapporo-tollgate", "--format", "canonical")
        code, out, err = run(capsys, *argv)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_sites_add_then_ingest(capsys, home, tmp_path):
    """A user adds a site and can ingest into it at once."""
    code, out, _ = run(capsys, "sites", "add", "my-road", "--timezone", "Europe/Oslo",
                       "--name", "My road")
    assert code == 0 and "created site my-road" in out
    code, out, _ = run(capsys, "sites")
    assert "my-road" in out and "sapporo-tollgate" in out
    code, out, _ = run(capsys, "ingest", "weather", str(weather_csv(tmp_path / "w.csv")),
                       "--site", "my-road", "--format", "canonical")
    assert code == 0 and "-> my-road" in out
    code, out, _ = run(capsys, "sites", "--json")
    assert {s["id"] for s in json.loads(out)} == {"my-road", "sapporo-tollgate"}


@pytest.fixture(scope="module")
def camera_frame(tmp_path_factory):
    """A small rendered frame on disk and the exact calibration of its camera."""
    import cv2

    from corrugation.pipeline.vision import scenes
    spec = scenes.SceneSpec(image_width_px=640, image_height_px=480,
                            ripple_wavelength_m=0.5, pole_distance_m=None)
    image, truth = scenes.render_scene(spec)
    path = tmp_path_factory.mktemp("frames") / "frame.png"
    cv2.imwrite(str(path), image)
    points = [f"{u!r},{v!r},{x!r},{y!r}" for (u, v), (x, y)
              in zip(truth.image_points.tolist(), truth.road_points_m.tolist())]
    polygon = [f"{u!r},{v!r}" for u, v in truth.road_polygon.tolist()]
    # Four marks nearer the camera, where a 640x480 frame resolves 0.2 m waves.
    road = np.array([[-3.0, 6.0], [3.0, 6.0], [3.0, 11.0], [-3.0, 11.0]])
    image_points = cv2.perspectiveTransform(road[None], truth.road_to_image)[0]
    near = [f"{u!r},{v!r},{x!r},{y!r}" for (u, v), (x, y)
            in zip(image_points.tolist(), road.tolist())]
    return path, truth, points, polygon, near


def test_calibrate_writes_the_site_and_a_preview(capsys, home, camera_frame):
    """calibrate copies the shipped site, adds the calibration, saves a preview PNG."""
    from corrugation.pipeline import sites
    path, truth, points, polygon, near = camera_frame
    code, out, err = run(capsys, "calibrate", "--site", "sapporo-tollgate", "--camera",
                         "gate-north", "--image", str(path), "--points", *points,
                         "--polygon", *polygon)
    assert code == 0 and err == ""
    site_file = home / "sites" / "sapporo-tollgate.toml"
    preview = home / "calibration" / "sapporo-tollgate-gate-north-preview.png"
    assert str(site_file) in out and f"wrote {preview}" in out
    assert "across -3.50 to 3.50 m" in out and "0.04 m/px" in out
    calibration = sites.camera_calibration(sites.get_site(home, "sapporo-tollgate"),
                                           "gate-north")
    np.testing.assert_array_equal(calibration.image_points_px, truth.image_points)
    np.testing.assert_array_equal(calibration.road_polygon_px, truth.road_polygon)
    assert calibration.image_size_px == (640, 480)
    assert preview.read_bytes()[:4] == b"\x89PNG"

    # Defaults: the marks' hull as the polygon; a new camera; --preview elsewhere.
    elsewhere = home.parent / "p.png"
    code, out, _ = run(capsys, "calibrate", "--site", "sapporo-tollgate", "--camera",
                       "roof", "--image", str(path), "--points", *near, "--travel=0,1",
                       "--preview", str(elsewhere))
    assert code == 0 and "(new camera)" in out and elsewhere.is_file()
    assert "across -3.00 to 3.00 m" in out
    site = sites.get_site(home, "sapporo-tollgate")
    assert site.cameras == ("gate-north", "gate-south", "roof")
    assert len(site.calibrations["roof"].road_polygon_px) == 4
    assert site.calibrations["gate-north"] == calibration       # left as it was
    code, out, _ = run(capsys, "calibrate", "--site", "sapporo-tollgate", "--camera",
                       "roof", "--image", str(path), "--points", *near, "--travel", "-1,0")
    assert code == 0 and "travel (-1, 0)" in out and "along -3.00 to 3.00 m" in out


def test_calibrate_refuses_a_region_too_far_to_resolve(capsys, home, camera_frame):
    """Marks and region beyond the resolvable road: exit 2, nothing written."""
    path, _, points, _, _ = camera_frame
    code, out, err = run(capsys, "calibrate", "--site", "sapporo-tollgate", "--camera",
                         "gate-north", "--image", str(path), "--points", *points)
    assert code == 2 and "no part of the road region" in err and "nothing written" in err
    assert not (home / "sites").exists()


@pytest.mark.parametrize("change, message", [
    ({"--points": ["1,2,3"] * 4}, "argument --points: expected u,v,x,y, not '1,2,3'"),
    ({"--points": ["1,2,3,east"] * 4}, "expected u,v,x,y numbers"),
    ({"--points": ["100,100,0,0", "200,200,1,1", "300,300,2,2", "100,400,0,5"]},
     "on one line"),
    ({"--site": ["atlantis"]}, "unknown site 'atlantis'"),
    ({"--image": ["missing.png"]}, "missing.png: no such file"),
    ({"--image": ["junk.png"]}, "junk.png: not a readable image"),
    ({"--polygon": ["0,10", "639,10", "320,60"]}, "horizon"),
    ({"--travel": ["0,0"]}, "non-zero"),
    ({"--preview": ["out.nope"]}, "use .png"),
])
def test_calibrate_bad_input_gives_one_line_and_exit_2(capsys, home, tmp_path,
                                                       camera_frame, change, message):
    """Malformed points, bad images, unknown sites, degenerate geometry: nothing written."""
    path, _, _, _, near = camera_frame
    (tmp_path / "junk.png").write_text("not an image")
    argv = {"--site": ["sapporo-tollgate"], "--camera": ["gate-north"],
            "--image": [str(path)], "--points": near} | change
    flat = [str(tmp_path / v) if v in ("missing.png", "junk.png") else v
            for key, values in argv.items() for v in [key, *values]]
    code, out, err = run(capsys, "calibrate", *flat)
    assert code == 2 and out == ""
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (home / "sites").exists() and not (home / "calibration").exists()


def test_detect_json_contract_in_input_order(capsys, home, camera_frame, tmp_path):
    """detect --json lists each image in input order with the contract's keys."""
    path, _, _, _, _ = camera_frame
    junk = tmp_path / "junk.jpg"
    junk.write_text("no image here")
    code, out, err = run(capsys, "detect", str(junk), str(path), "--json")
    assert code == 0
    results = json.loads(out)
    assert [r["path"] for r in results] == [str(junk), str(path)]
    keys = {"path", "frame_ok", "reason", "ripple_present", "ripple_score",
            "wavelength_px", "wavelength_m"}
    assert all(set(r) == keys for r in results)
    assert results[0]["frame_ok"] is False and "unreadable" in results[0]["reason"]
    assert results[1]["frame_ok"] is True and results[1]["wavelength_m"] is None
    assert 0.0 <= results[1]["ripple_score"] <= 1.0


def test_detect_with_a_calibrated_camera_gives_metres(capsys, home, camera_frame):
    """After calibrate, detect --camera SITE:CAM reports the wavelength in metres."""
    path, _, points, polygon, _ = camera_frame
    assert run(capsys, "calibrate", "--site", "sapporo-tollgate", "--camera", "gate-north",
               "--image", str(path), "--points", *points, "--polygon", *polygon)[0] == 0
    code, out, _ = run(capsys, "detect", str(path), "--camera",
                       "sapporo-tollgate:gate-north", "--json")
    assert code == 0
    result = json.loads(out)[0]
    assert result["ripple_present"] is True
    assert result["wavelength_m"] == pytest.approx(0.5, rel=0.1)
    code, out, _ = run(capsys, "detect", str(path), "--camera", "sapporo-tollgate:gate-north")
    assert code == 0 and "ripples" in out and "0.5" in out


@pytest.mark.parametrize("argv, message", [
    (["--camera", "nocolon"], "give SITE:CAMERA"),
    (["--camera", "sapporo-tollgate:gate-south"], "not calibrated"),
    (["--camera", "nowhere:cam"], "unknown site"),
    (["--band", "1.5", "0.2"], "0 < MIN_M < MAX_M"),
])
def test_detect_user_errors(capsys, home, camera_frame, argv, message):
    """Bad --camera or --band values: one line, exit 2."""
    path = camera_frame[0]
    code, _, err = run(capsys, "detect", str(path), *argv)
    assert code == 2 and message in err and err.count("\n") == 1


def test_train_detector_writes_a_loadable_model(capsys, tmp_path):
    """train-detector renders the recipe, fits, and writes a model detect can load."""
    from corrugation.pipeline.vision import presence
    out_path = tmp_path / "model.json"
    code, out, _ = run(capsys, "train-detector", "--out", str(out_path), "--frames", "8",
                       "--workers", "1", "--version", "test-1")
    assert code == 0 and f"wrote {out_path}" in out and "ROC AUC" in out
    model = presence.load_model(out_path)
    assert model.version == "test-1" and model.metadata["recipe"]["frames"] == 8


#: The local day of the rendered frames for ripples, and their times [h]: ripples
#: begin at 14:30 and are fully grown an hour later.
RIPPLE_DAY = "2017-03-21"
RIPPLE_HOURS = (14.0, 14.5, 15.0, 15.5, 16.0, 16.5)


@pytest.fixture(scope="module")
def ripple_frames(tmp_path_factory):
    """A directory of six rendered 640x480 frames of one afternoon, and their camera's
    exact calibration."""
    import cv2

    from corrugation.pipeline.vision import scenes, training
    spec = scenes.SceneSpec(image_width_px=640, image_height_px=480,
                            ripple_wavelength_m=0.5)
    frames = scenes.render_day(spec, RIPPLE_HOURS, onset_hour=14.5, growth_hours=1.0)
    folder = tmp_path_factory.mktemp("ripple-frames")
    for hour, image, _ in frames:
        minutes = round(hour * 60)
        name = f"{RIPPLE_DAY.replace('-', '')}_{minutes // 60:02d}{minutes % 60:02d}00.jpg"
        cv2.imwrite(str(folder / name), image)
    return folder, training.truth_calibration(frames[0][2])


def ingest_ripple_frames(capsys, folder):
    code, out, err = run(capsys, "ingest", "photos", str(folder), "--site",
                         "sapporo-tollgate", "--camera", "gate-north")
    assert code == 0 and f"{len(RIPPLE_HOURS)} accepted" in out, err


def ripples(capsys, *argv):
    return run(capsys, "ripples", "--site", "sapporo-tollgate", "--camera", "gate-north",
               *argv)


def test_ripples_end_to_end(capsys, home, ripple_frames):
    """ingest photos then ripples --json: counts, ISO times, evidence, rows in the views;
    a rerun gives the same; the text output says uncalibrated and points to the views."""
    import datetime
    ingest_ripple_frames(capsys, ripple_frames[0])
    code, out, err = ripples(capsys, "--date", RIPPLE_DAY, "--json")
    assert code == 0 and err == ""
    summary = json.loads(out)
    keys = {"site_id", "camera_id", "local_date", "timezone", "frames", "frames_ok",
            "frames_present", "onset_at", "present_from_start", "growth_stop_at",
            "peak_at", "max_score", "wavelength_m", "wavelength_px", "calibrated",
            "evidence", "evidence_paths", "model_version", "analysed_at"}
    assert keys <= set(summary)
    assert (summary["site_id"], summary["camera_id"], summary["local_date"],
            summary["timezone"]) == ("sapporo-tollgate", "gate-north", RIPPLE_DAY,
                                     "Asia/Tokyo")
    n = len(RIPPLE_HOURS)
    assert summary["frames"] == n
    assert 0 < summary["frames_present"] <= summary["frames_ok"] <= n
    assert summary["calibrated"] is False and summary["wavelength_m"] is None
    assert summary["wavelength_px"] > 0
    onset = datetime.datetime.fromisoformat(summary["onset_at"])
    assert onset.tzinfo is not None and onset.date().isoformat() == RIPPLE_DAY
    assert 0.5 <= summary["max_score"] <= 1
    evidence = summary["evidence_paths"]
    assert 1 <= len(evidence) <= 3 and all(os.path.isfile(p) for p in evidence)
    assert all(p.startswith(str(home / "evidence" / "sapporo-tollgate" / "gate-north"))
               for p in evidence)

    counts = ("frames", "frames_ok", "frames_present", "onset_at", "evidence_paths")
    code, out, _ = ripples(capsys, "--date", RIPPLE_DAY, "--json")
    assert code == 0
    assert {k: json.loads(out)[k] for k in counts} == {k: summary[k] for k in counts}
    code, out, _ = run(capsys, "query", "SELECT (SELECT count(*) FROM ripple_timeline) "
                       "AS frames, (SELECT count(*) FROM ripple_days) AS days",
                       "--format", "json")
    assert json.loads(out) == [{"frames": n, "days": 1}]

    code, out, err = ripples(capsys, "--date", RIPPLE_DAY)
    assert code == 0 and err == ""  # six frames: no progress lines
    assert "uncalibrated analysis" in out
    assert f"frames       {n} ({summary['frames_ok']} passed QC" in out
    assert "JST" in out and " px" in out and evidence[0] in out
    assert "ripple_timeline" in out and "ripple_days" in out and "corrugation query" in out


def test_ripples_uses_the_camera_calibration(capsys, home, ripple_frames, tmp_path):
    """A calibrated camera gives a calibrated analysis with the wavelength in metres;
    --evidence-dir puts the evidence frames there."""
    from corrugation.pipeline import sites
    folder, calibration = ripple_frames
    sites.write_calibration(home, "sapporo-tollgate", "gate-north", calibration)
    ingest_ripple_frames(capsys, folder)
    code, out, _ = ripples(capsys, "--date", RIPPLE_DAY, "--json",
                           "--evidence-dir", str(tmp_path / "ev"))
    summary = json.loads(out)
    assert code == 0 and summary["calibrated"] is True
    assert summary["wavelength_m"] == pytest.approx(0.5, rel=0.15)
    assert summary["evidence_paths"] and all(
        p.startswith(str(tmp_path / "ev")) for p in summary["evidence_paths"])
    code, out, _ = ripples(capsys, "--date", RIPPLE_DAY)
    assert code == 0 and "calibrated analysis (wavelengths in m)" in out
    assert f"{summary['wavelength_m']:.2f} m" in out


def test_ripples_day_without_frames(capsys, home, ripple_frames):
    """A day with no frames is said plainly, with the ingest command, and exits 0."""
    ingest_ripple_frames(capsys, ripple_frames[0])
    code, out, err = ripples(capsys, "--date", "2017-03-20")
    assert code == 0 and err == ""
    assert "no frames of camera gate-north on 2017-03-20" in out
    assert ("corrugation ingest photos DIR --site sapporo-tollgate --camera gate-north"
            in out)
    code, out, _ = ripples(capsys, "--date", "2017-03-20", "--json")
    assert code == 0 and json.loads(out)["frames"] == 0


@pytest.mark.parametrize("argv, message", [
    (["--date", "21/03/2017"], "not a YYYY-MM-DD date: '21/03/2017'"),
    (["--date", "2017-02-30"], "not a YYYY-MM-DD date"),
    (["--date", RIPPLE_DAY, "--camera", "roof"],
     "site sapporo-tollgate has no camera 'roof' (cameras: gate-north, gate-south)"),
    (["--date", RIPPLE_DAY, "--site", "atlantis"], "unknown site 'atlantis'"),
    (["--date", RIPPLE_DAY], "ingest the camera's frames first (corrugation ingest photos"),
    (["--date", RIPPLE_DAY, "--model", "missing.json"], "not a readable model file"),
])
def test_ripples_user_errors(capsys, home, argv, message):
    """Bad dates, unknown cameras or sites, no history, a bad model: one line, exit 2."""
    if "--model" in argv:  # a history, so that the model is what fails
        run(capsys, "ingest", "weather", str(weather_csv(home.parent / "w.csv")),
            "--site", "sapporo-tollgate", "--format", "canonical")
        argv = [str(home.parent / a) if a == "missing.json" else a for a in argv]
    code, out, err = ripples(capsys, *argv)  # a later --site or --camera wins
    assert code == 2 and out == ""
    assert message in err and len(err.strip().splitlines()) == 1


def test_train_detector_on_labelled_photos(capsys, home, tmp_path):
    """--labels adds a road office's own labelled frames; bad rows give one line, exit 2."""
    import cv2

    from corrugation.pipeline.vision import presence, scenes
    rows = ["path,ripple_present"]
    for i, wavelength in enumerate([0.5, None, 0.8, None, 0.4, None]):
        image, _ = scenes.render_scene(scenes.SceneSpec(
            image_width_px=640, image_height_px=480, ripple_wavelength_m=wavelength,
            hour=16.0, seed=i, snow_texture_seed=i))
        cv2.imwrite(str(tmp_path / f"f{i}.jpg"), image)
        rows.append(f"f{i}.jpg,{'yes' if wavelength else 'no'}")
    (tmp_path / "junk.jpg").write_text("not a photo")
    rows.append("junk.jpg,no")
    labels = tmp_path / "labels.csv"
    labels.write_text("\n".join(rows) + "\n")
    out_path = tmp_path / "model.json"
    code, out, err = run(capsys, "train-detector", "--out", str(out_path), "--frames", "6",
                         "--workers", "1", "--labels", str(labels))
    assert code == 0 and "junk.jpg: skipped: unreadable" in err
    recipe = presence.load_model(out_path).metadata["recipe"]
    assert recipe["labelled_photos"]["photos"] == 7
    assert recipe["labelled_photos"]["skipped"] == 1
    assert recipe["synthetic"]["frames"] == 6

    labels.write_text("path,ripple_present\nf0.jpg,maybe\n")
    code, _, err = run(capsys, "train-detector", "--out", str(out_path), "--labels",
                       str(labels))   # checked before the 400 default frames render
    assert code == 2 and "line 2" in err and err.count("\n") == 1
    code, _, err = run(capsys, "train-detector", "--out", str(out_path), "--frames", "0")
    assert code == 2 and "needs --labels" in err


def test_train_detector_site_registers_a_model_that_ripples_then_uses(capsys, home,
                                                                     tmp_path):
    """train-detector --site trains on the camera's frame labels, cross-validates by
    day against the default and registers the model; ripples uses a registered
    model only while its CV AUC beats the default's, and says which it used."""
    import daykit

    from corrugation.pipeline import paths, store
    from corrugation.pipeline.vision import presence
    folder = tmp_path / "frames"
    folder.mkdir()
    daykit.render_days(folder, "gate-north")
    code, out, err = run(capsys, "ingest", "photos", str(folder), "--site",
                         "sapporo-tollgate", "--camera", "gate-north")
    assert code == 0, err
    db = paths.database_path(None, home)
    code, _, err = run(capsys, "train-detector", "--site", "sapporo-tollgate", "--camera",
                       "gate-north", "--frames", "0", "--workers", "1")
    assert code == 2 and "no frame labelled ripples or no_ripples" in err
    assert err.count("\n") == 1
    daykit.label_rendered(db, "sapporo-tollgate", "gate-north")

    code, out, err = run(capsys, "train-detector", "--site", "sapporo-tollgate", "--camera",
                         "gate-north", "--frames", "0", "--workers", "1")
    assert code == 0, err
    model_file = home / "models" / "sapporo-tollgate-gate-north-v1.json"
    assert f"registered sapporo-tollgate-gate-north-v1 (view detector_models): " \
           f"{model_file}" in out
    assert "trained on 12 labelled frames of 3 days (6 with ripples)" in out
    assert "3-fold cross-validation grouped by local day" in out
    assert "site model" in out and "default model" in out
    with store.reader(db) as con:
        cv, default = con.execute("SELECT cv_roc_auc, default_roc_auc FROM "
                                  "detector_models").fetchone()
    beats = cv > default
    assert ("it beats the default" in out) is beats
    assert ("the default model stays in use" in out) is not beats

    def ripples_model():
        code, out, err = ripples(capsys, "--date", "2026-01-14", "--json")
        assert code == 0, err
        summary = json.loads(out)
        return summary["model_source"], summary["model_version"], summary["model_file"]

    shipped = presence.default_model().version
    expected = (("site", "sapporo-tollgate-gate-north-v1", str(model_file)) if beats
                else ("default", shipped, None))
    assert ripples_model() == expected
    # The choice follows the registered AUCs: one that beats the default is used,
    # one that does not is not.
    for new_cv, used in ((default + 0.01, True), (default - 0.01, False)):
        with store.writer(db) as con:
            con.execute("UPDATE detector_model_results SET cv_roc_auc = ?", [new_cv])
        assert ripples_model() == (
            ("site", "sapporo-tollgate-gate-north-v1", str(model_file)) if used
            else ("default", shipped, None))
    code, out, _ = ripples(capsys, "--date", "2026-01-14")
    assert re.search(rf"^  model +{re.escape(shipped)} \(the shipped default model\)$", out,
                     re.M)
    assert re.search(r"^  why +no sustained presence", out, re.M)

    for argv, message in ((["--out", "x.json"], "--out does not go with --site"),
                          (["--camera", "nope"], "has no camera 'nope'")):
        code, _, err = run(capsys, "train-detector", "--site", "sapporo-tollgate", *argv)
        assert code == 2 and message in err
    code, _, err = run(capsys, "train-detector", "--camera", "gate-north")
    assert code == 2 and "need --site" in err


# --- corrugation conditions -------------------------------------------------------

CONDITIONS_CSV = "\n".join(
    ["observed_at,air_temp_c,snow_depth_cm,snowfall_cm"]
    + [f"2016-01-17T{h:02d}:00:00+09:00,-5,{60 + h},1" for h in range(1, 7)]
    + [f"2016-01-18T{h:02d}:00:00+09:00,-5,63,0" for h in range(1, 24)]
    + ["2016-01-19T00:00:00+09:00,-5,63,0"]
    + [f"2016-01-19T{h:02d}:00:00+09:00,{-1 if h in (13, 14) else -5},62,0"
       for h in range(1, 24)]) + "\n"


@pytest.fixture
def conditions_home(tmp_path, capsys):
    """A data home with a site and a little hourly weather ingested."""
    home = str(tmp_path)
    assert run(capsys, "sites", "add", "test-road", "--timezone", "Asia/Tokyo",
               "--home", home)[0] == 0
    path = tmp_path / "w.csv"
    path.write_text(CONDITIONS_CSV)
    assert run(capsys, "ingest", "weather", str(path), "--site", "test-road", "--format",
               "canonical", "--home", home)[0] == 0
    return home


def test_conditions_json_contract(capsys, conditions_home):
    """--json: one object per date with the issue's keys and values."""
    code, out, _ = run(capsys, "conditions", "--site", "test-road", "--start",
                       "2016-01-18", "--end", "2016-01-19", "--json",
                       "--home", conditions_home)
    assert code == 0
    days = json.loads(out)
    assert [d["date"] for d in days] == ["2016-01-18", "2016-01-19"]
    for day in days:
        assert {"date", "snow", "temperature", "traffic", "triggered", "severity",
                "hours", "explanation"} <= set(day)
        assert {day[k] for k in ("snow", "temperature", "traffic")} <= {
            "pass", "fail", "unknown"}
        assert day["severity"] in ("none", "watch", "warning")
    assert days[1]["triggered"] is True and days[1]["hours"] == 2
    assert days[1]["traffic"] == "unknown" and "traffic unknown" in days[1]["explanation"]
    assert days[0]["triggered"] is False
    code, out, _ = run(capsys, "conditions", "--site", "test-road", "--start",
                       "2016-01-19", "--end", "2016-01-19", "--home", conditions_home)
    assert code == 0 and "2016-01-19  hourly" in out and "daily_conditions" in out


@pytest.mark.parametrize("argv, message", [
    (["--start", "2016-01-32", "--end", "2016-02-01"], "not a YYYY-MM-DD date"),
    (["--start", "2016-01-19", "--end", "2016-01-18"], "is after --end"),
    (["--start", "2017-01-01", "--end", "2017-01-02"], "no weather of site test-road"),
    (["--site", "nowhere", "--start", "2016-01-19", "--end", "2016-01-19"],
     "unknown site 'nowhere'"),
])
def test_conditions_errors_are_one_line(capsys, conditions_home, argv, message):
    """Bad dates, start after end, no weather, unknown site: one line, exit 2."""
    if "--site" not in argv:
        argv = ["--site", "test-road", *argv]
    code, out, err = run(capsys, "conditions", *argv, "--home", conditions_home)
    assert code == 2 and message in err and err.count("\n") == 1 and out == ""


def test_conditions_without_history(capsys, tmp_path):
    """No database yet: one line, exit 2."""
    code, _, err = run(capsys, "conditions", "--site", "sapporo-tollgate", "--start",
                       "2016-01-19", "--end", "2016-01-19", "--home", str(tmp_path))
    assert code == 2 and "no history" in err and err.count("\n") == 1


# --- corrugation calibrate-conditions ---------------------------------------------

#: The warmest hour of each labelled day, cycling: ripples only on the -0.5 degC
#: days, while the rule's band (-2 to 0 degC) also triggers the -1.5 degC ones.
CALIBRATION_PEAKS_C = (-0.5, -1.5, -3.0)


def calibration_weather():
    """28 Dec 2015 - 12 Jan 2016 hourly (JST): 3 cm of fresh snow every night on
    70 cm, settling 1 cm every 6 h; -6 degC except 11:00-14:00 at the day's peak
    (-6 before 1 Jan)."""
    lines = ["observed_at,air_temp_c,snow_depth_cm,snowfall_cm"]
    for i, day in enumerate(pd.date_range("2015-12-28", "2016-01-12", freq="D")):
        peak = CALIBRATION_PEAKS_C[(i - 4) % 3] if i >= 4 else -6.0
        for hour in range(1, 25):
            end = day + pd.Timedelta(hours=hour)
            depth = 70 + min(hour, 3) - (max(hour - 3, 0) // 6)
            temp = peak if 11 <= hour <= 14 else -6.0
            lines.append(f"{end.isoformat()}+09:00,{temp},{depth},{1 if hour <= 3 else 0}")
    return "\n".join(lines) + "\n"


def calibration_labels():
    """date,ripples for 1-12 Jan 2016: 1 on the -0.5 degC days."""
    days = pd.date_range("2016-01-01", "2016-01-12", freq="D")
    return "date,ripples\n" + "".join(
        f"{d:%Y-%m-%d},{int(CALIBRATION_PEAKS_C[i % 3] == -0.5)}\n" for i, d in enumerate(days))


@pytest.fixture
def calibration_home(tmp_path, capsys):
    """A data home with the calibration weather ingested and a labels CSV."""
    home = str(tmp_path)
    assert run(capsys, "sites", "add", "test-road", "--timezone", "Asia/Tokyo",
               "--home", home)[0] == 0
    weather = tmp_path / "w.csv"
    weather.write_text(calibration_weather())
    assert run(capsys, "ingest", "weather", str(weather), "--site", "test-road",
               "--home", home)[0] == 0
    labels = tmp_path / "labels.csv"
    labels.write_text(calibration_labels())
    return home, labels


def test_calibrate_conditions_writes_a_proposal_and_leaves_the_config(capsys,
                                                                     calibration_home):
    """The rule's false alarms on -1.5 degC days show in the confusion matrix; the
    tree proposes -1 degC for the band's lower end; the files are written under
    the home; the site config is unchanged without --apply."""
    home, labels = calibration_home
    site_file = pathlib.Path(home) / "sites" / "test-road.toml"
    before = site_file.read_text()
    code, out, _ = run(capsys, "calibrate-conditions", "--site", "test-road", "--labels",
                       str(labels), "--home", home, "--json")
    assert code == 0
    report = json.loads(out)
    assert {"site", "period", "labels", "rule", "model", "files", "applied",
            "site_path"} <= set(report)
    assert report["period"] == {"start": "2016-01-01", "end": "2016-01-12"}
    assert {k: report["rule"][k] for k in ("tp", "fp", "fn", "tn")} == {
        "tp": 4, "fp": 4, "fn": 0, "tn": 4}
    assert report["rule"]["precision"] == 0.5 and report["rule"]["recall"] == 1.0
    proposal = report["model"]["proposal"]
    assert proposal["air_temp_min_c"] == {
        "current": -2.0, "proposed": -1.0, "changed": True, "feature": "max_air_temp_c",
        "note": proposal["air_temp_min_c"]["note"]}
    assert [k for k, e in proposal.items() if e["changed"]] == ["air_temp_min_c"]
    assert report["model"]["cv"]["folds"] == 4
    assert report["model"]["tree_beats_rule"] is True
    folder = pathlib.Path(home) / "calibration" / "test-road-conditions"
    assert sorted(p.name for p in folder.iterdir()) == [
        "days.csv", "evidence.json", "proposal.toml", "tree.txt"]
    assert "air_temp_min_c = -1.0 # CHANGED, current -2.0" in (folder / "proposal.toml").read_text()
    assert report["applied"] is False and site_file.read_text() == before
    code, out, _ = run(capsys, "calibrate-conditions", "--site", "test-road", "--labels",
                       str(labels), "--home", home)
    assert code == 0 and "tp 4, fp 4, fn 0, tn 4" in out
    assert "air_temp_min_c: -2.0 -> -1.0" in out and "--apply" in out
    assert "caution" not in out
    assert site_file.read_text() == before


def test_calibrate_conditions_cautions_when_the_tree_does_not_beat_the_rule(
        capsys, calibration_home, tmp_path):
    """Labels the rule already gets right leave the tree nothing to win: the proposal
    carries a caution."""
    home, _ = calibration_home
    days = pd.date_range("2016-01-01", "2016-01-12", freq="D")
    labels = tmp_path / "rule-labels.csv"
    # The rule triggers on the -0.5 and -1.5 degC days: label those as ripples,
    # except one, so the tree's split cannot do better than the rule.
    labels.write_text("date,ripples\n" + "".join(
        f"{d:%Y-%m-%d},{int(CALIBRATION_PEAKS_C[i % 3] != -3.0 and i != 1)}\n"
        for i, d in enumerate(days)))
    code, out, _ = run(capsys, "calibrate-conditions", "--site", "test-road", "--labels",
                       str(labels), "--home", home, "--json")
    report = json.loads(out)
    cv = report["model"]["cv"]
    assert report["model"]["tree_beats_rule"] is (
        cv["tree_balanced_accuracy"]["mean"] > cv["rule_balanced_accuracy"]["mean"])
    assert report["model"]["tree_beats_rule"] is False
    assert any(e["changed"] for e in report["model"]["proposal"].values())
    evidence = json.loads((pathlib.Path(home) / "calibration" / "test-road-conditions"
                           / "evidence.json").read_text())
    assert evidence["model"]["tree_beats_rule"] is False   # the file says what is printed
    code, out, _ = run(capsys, "calibrate-conditions", "--site", "test-road", "--labels",
                       str(labels), "--home", home)
    assert code == 0 and "caution" in out


def test_calibrate_conditions_apply_changes_the_config(capsys, calibration_home, tmp_path):
    """--apply writes the proposal into the site file (comments kept); the next
    evaluation uses it; --out puts the evidence elsewhere."""
    home, labels = calibration_home
    out_dir = tmp_path / "evidence"
    code, out, _ = run(capsys, "calibrate-conditions", "--site", "test-road", "--labels",
                       str(labels), "--home", home, "--apply", "--out", str(out_dir))
    assert code == 0 and "applied to" in out and (out_dir / "proposal.toml").is_file()
    text = (pathlib.Path(home) / "sites" / "test-road.toml").read_text()
    assert "air_temp_min_c = -1.0 # corrugation calibrate-conditions" in text
    assert "# Zheng et al." in text
    code, out, _ = run(capsys, "conditions", "--site", "test-road", "--start",
                       "2016-01-01", "--end", "2016-01-03", "--json", "--home", home)
    assert [d["triggered"] for d in json.loads(out)] == [True, False, False]


@pytest.mark.parametrize("labels, message", [
    ("date,ripples\n2016-01-01,maybe\n", "line 2: ripples 'maybe'"),
    ("when,ripples\n2016-01-01,1\n", "no date column"),
    ("date,ripples\n2016-01-01,1\n2016-01-02,0\n", "1 day(s) with ripples and 1 without"),
    ("date,ripples\n2017-01-01,1\n", "no labelled day of site test-road from"),
], ids=["bad value", "no date column", "too few labels", "outside the period"])
def test_calibrate_conditions_bad_labels_exit_2(capsys, calibration_home, tmp_path,
                                                labels, message):
    """A bad or insufficient labels CSV: one line on stderr, exit 2, nothing written."""
    home, _ = calibration_home
    path = tmp_path / "bad.csv"
    path.write_text(labels)
    argv = ["calibrate-conditions", "--site", "test-road", "--labels", str(path),
            "--home", home]
    if "outside" in message or "from" in message:
        argv += ["--start", "2016-01-01", "--end", "2016-01-12"]
    code, out, err = run(capsys, *argv)
    assert code == 2 and message in err and err.count("\n") == 1 and out == ""
    assert not (pathlib.Path(home) / "calibration").exists()


def test_calibrate_conditions_without_camera_labels(capsys, calibration_home):
    """No --labels and no analysed camera days: says how to get labels."""
    home, _ = calibration_home
    code, _, err = run(capsys, "calibrate-conditions", "--site", "test-road", "--home", home)
    assert code == 2 and "no labelled day of site test-road" in err and "--labels" in err


# --- corrugation outlook -----------------------------------------------------------

def test_outlook_json_and_text(capsys, conditions_home, tmp_path):
    """A forecast of the 20th issued on the 19th (4 cm of snow in the night, then
    settling; 10:00-12:00 at -1 degC): --json has the conditions keys and source,
    issued_at; the text labels it a forecast; no forecast: exit 2."""
    path = tmp_path / "forecast.csv"
    path.write_text("issued_at,kind,observed_at,air_temp_c,snow_depth_cm,snowfall_cm\n"
                    + "".join(f"2016-01-19T23:00:00+09:00,forecast,2016-01-20T{h:02d}:00:00"
                              f"+09:00,{-1 if h in (10, 11, 12) else -5},"
                              f"{62 + min(h, 4) - (h > 4)},{int(h <= 4)}\n"
                              for h in range(1, 24)))
    assert run(capsys, "ingest", "weather", str(path), "--site", "test-road",
               "--home", conditions_home)[0] == 0
    code, out, _ = run(capsys, "outlook", "--site", "test-road", "--date", "2016-01-20",
                       "--json", "--home", conditions_home)
    assert code == 0
    result = json.loads(out)
    assert {"date", "snow", "temperature", "traffic", "triggered", "severity", "hours",
            "explanation", "source", "issued_at"} <= set(result)
    assert result["source"] == "forecast" and result["issued_at"] == "2016-01-19T14:00:00+00:00"
    assert result["triggered"] is True and result["hours"] == 3
    code, out, _ = run(capsys, "outlook", "--site", "test-road", "--date", "2016-01-20",
                       "--home", conditions_home)
    assert code == 0 and "outlook for 2016-01-20 (forecast issued" in out
    assert "2016-01-20  forecast" in out and "conditions_outlook" in out
    code, _, err = run(capsys, "outlook", "--site", "test-road", "--date", "2016-01-20",
                       "--issued-before", "2016-01-19T12:00", "--home", conditions_home)
    assert code == 2 and "no forecast of site test-road for 2016-01-20 issued" in err
    code, _, err = run(capsys, "outlook", "--site", "test-road", "--date", "2016-01-20",
                       "--issued-before", "soon", "--home", conditions_home)
    assert code == 2 and "not an ISO 8601 instant" in err


# --- corrugation rig ----------------------------------------------------------------


def test_rig_json_contract(capsys):
    """rig --json prints one object with the issue's keys, one rms per pass."""
    code, out, _ = run(capsys, "rig", "--speed-m-s", "1.5", "--passes", "6", "--seed", "2",
                       "--wheel-mass-kg", "1.3", "--bed-density-kg-m3", "1600",
                       "--track-length-m", "3", "--json")
    assert code == 0
    result = json.loads(out)
    assert {"speed_m_s", "wheel_mass_kg", "bed_density_kg_m3", "passes", "rms_per_pass_m",
            "crest_trough_m", "wavelength_m", "has_ripples", "final_profile_m"} <= set(result)
    assert (result["speed_m_s"], result["wheel_mass_kg"], result["bed_density_kg_m3"],
            result["passes"], result["seed"]) == (1.5, 1.3, 1600.0, 6, 2)
    assert len(result["rms_per_pass_m"]) == 6
    assert len(result["final_profile_m"]) == 1500


def test_rig_text_output(capsys):
    """rig without --json prints the growth, crest to trough and wavelength."""
    code, out, _ = run(capsys, "rig", "--speed-m-s", "1.0", "--passes", "3")
    assert code == 0
    assert "crest to trough" in out and "wavelength" in out and "pass    3" in out


@pytest.mark.parametrize("argv, message", [
    (["--speed-m-s", "0"], "--speed-m-s must be > 0"),
    (["--speed-m-s", "1", "--passes", "0"], "--passes must be >= 1"),
    (["--speed-m-s", "1", "--passes", "999999"], "over the budget of 5,000 passes"),
    (["--speed-m-s", "1", "--bed-density-kg-m3", "900"], "bed density must be within"),
    (["--speed-m-s", "1", "--track-length-m", "1e6"], "over the budget of 200,000 cells"),
    (["--speed-m-s", "nan"], "must be finite"),
    ([], "required"),
])
def test_rig_errors(capsys, argv, message):
    """Bad rig settings end in one line and exit 2."""
    code, _, err = run(capsys, "rig", *argv)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1


# --- corrugation risk, vehicle-study, fit-site --------------------------------------

#: A [risk] table that keeps the CLI's ensembles small.
SMALL_RISK = ("\n[risk]\nensemble_members = 8\nadvice_members = 3\n"
              "max_simulated_passages = 60\nmax_passage_scale = 20.0\n"
              "road_length_m = 20.0\n")


@pytest.fixture
def risk_home(conditions_home, capsys):
    """The conditions home with small ensembles and the 18th-19th evaluated."""
    site_file = pathlib.Path(conditions_home) / "sites" / "test-road.toml"
    site_file.write_text(site_file.read_text() + SMALL_RISK)
    assert run(capsys, "conditions", "--site", "test-road", "--start", "2016-01-18",
               "--end", "2016-01-19", "--home", conditions_home)[0] == 0
    return conditions_home


def test_risk_json_contract(capsys, risk_home):
    """risk --json: the issue's keys; a triggered day is simulated, stored once."""
    code, out, _ = run(capsys, "risk", "--site", "test-road", "--date", "2016-01-19",
                       "--json", "--home", risk_home)
    assert code == 0
    result = json.loads(out)
    assert {"site", "date", "triggered", "risk_level", "predicted_height_m",
            "predicted_wavelength_m", "height_band_m", "passages_to_hazard",
            "advice"} <= set(result)
    assert result["site"] == "test-road" and result["date"] == "2016-01-19"
    assert result["triggered"] is True and result["ensemble_members"] == 8
    assert len(result["height_band_m"]) == 2 and result["advice"][-1]["effect"] is None
    code, out, _ = run(capsys, "query", "SELECT risk_level, passages FROM risk_daily",
                       "--format", "json", "--home", risk_home)
    rows = json.loads(out)
    assert code == 0 and rows == [{"risk_level": result["risk_level"], "passages": 60}]


def test_risk_text_and_untriggered_day(capsys, risk_home):
    """Text output names the risk and the advice; an untriggered day is risk none."""
    code, out, _ = run(capsys, "risk", "--site", "test-road", "--date", "2016-01-19",
                       "--home", risk_home)
    assert code == 0 and "Advice the measurements support, ranked" in out
    assert "risk_daily" in out
    code, out, _ = run(capsys, "risk", "--site", "test-road", "--date", "2016-01-18",
                       "--json", "--home", risk_home)
    result = json.loads(out)
    assert code == 0 and result["triggered"] is False and result["risk_level"] == "none"
    assert result["height_band_m"] == [None, None] and result["advice"] == []


@pytest.mark.parametrize("argv, message", [
    (["--date", "2016-02-01"], "no conditions for site test-road on 2016-02-01"),
    (["--date", "19-01-2016"], "not a YYYY-MM-DD date"),
])
def test_risk_errors(capsys, risk_home, argv, message):
    """No conditions for the date, or a bad date: one line, exit 2."""
    code, _, err = run(capsys, "risk", "--site", "test-road", *argv, "--home", risk_home)
    assert code == 2 and message in err and err.count("\n") == 1


def test_vehicle_study_json_contract(capsys):
    """vehicle-study --json: points with the issue's keys, eq. 8 fit and a band."""
    code, out, _ = run(capsys, "vehicle-study", "--frequency-range", "1:4", "--points", "3",
                       "--passages", "200", "--speed-kmh", "25", "--json")
    assert code == 0
    study = json.loads(out)
    assert len(study["points"]) == 3 and study["speed_kmh"] == 25.0
    for point in study["points"]:
        assert {"frequency_hz", "wave_number", "wavelength_m", "predicted_height_m",
                "vertical_acceleration_m_s2", "off_ground_fraction",
                "load_variation"} <= set(point)
    assert [p["frequency_hz"] for p in study["points"]] == [1.0, 2.5, 4.0]
    assert {"alpha", "beta"} <= set(study["fit"]) and study["fit"]["beta"] > 0
    low, high = study["recommended_frequency_hz"]
    assert 1.0 <= low <= high <= 4.0


@pytest.mark.parametrize("argv, message", [
    (["--frequency-range", "5:1"], "need 0 < LOW < HIGH"),
    (["--frequency-range", "1-5"], "expected LOW:HIGH"),
    (["--frequency-range", "a:b"], "expected LOW:HIGH numbers"),
    (["--speed-kmh", "0"], "--speed-kmh must be > 0"),
    (["--points", "1"], "--points must be >= 2"),
])
def test_vehicle_study_errors(capsys, argv, message):
    """Bad ranges and values: one line on stderr, exit 2."""
    code, _, err = run(capsys, "vehicle-study", *argv)
    assert code == 2 and message in err and err.count("\n") == 1


def test_speed_study_json_contract(capsys):
    """speed-study --json: points with the issue's keys and the onset speed."""
    code, out, _ = run(capsys, "speed-study", "--speed-range", "4:20", "--points", "3",
                       "--passages", "100", "--json")
    assert code == 0
    study = json.loads(out)
    assert [p["speed_kmh"] for p in study["points"]] == [4.0, 12.0, 20.0]
    for point in study["points"]:
        assert {"speed_kmh", "wavelength_m", "predicted_height_m", "has_ripples",
                "off_ground_fraction"} <= set(point)
    assert not study["points"][0]["has_ripples"]
    assert study["onset_speed_kmh"] in (12.0, 20.0)
    assert study["onset_speed_is_input"] is True and study["validated"] is False


def test_speed_study_says_its_onset_is_an_input(capsys):
    """The table ends with the onset, why it is not an output, and the checks."""
    code, out, _ = run(capsys, "speed-study", "--speed-range", "4:20", "--points", "2",
                       "--passages", "50")
    assert code == 0
    assert "is an input: this onset is not a model output" in out
    assert "unvalidated" in out and "height at most field max" in out


@pytest.mark.parametrize("argv, message", [
    (["--speed-range", "20:5"], "need 0 < LOW < HIGH"),
    (["--speed-range", "5-20"], "expected LOW:HIGH in km/h"),
    (["--speed-range", "1:20"], "resolve this vehicle only above"),
    (["--points", "1"], "--points must be >= 2"),
])
def test_speed_study_errors(capsys, argv, message):
    """Bad ranges and sizes: one line on stderr, exit 2."""
    code, _, err = run(capsys, "speed-study", *argv)
    assert code == 2 and message in err and err.count("\n") == 1


def test_fit_site_without_observations_exits_2(capsys, risk_home):
    """No observed ripple days: a clear one-line message, exit 2, nothing written."""
    code, _, err = run(capsys, "fit-site", "--site", "test-road", "--home", risk_home)
    assert code == 2 and "no observed ripple days" in err and err.count("\n") == 1
    assert "[snow]" not in (pathlib.Path(risk_home) / "sites" / "test-road.toml").read_text()


def test_fit_site_writes_the_snow_table(capsys, risk_home):
    """With an observed onset the fit is reported and written to [snow]."""
    from corrugation.pipeline import store
    db = pathlib.Path(risk_home) / "history.duckdb"
    row = {"site_id": "test-road", "camera_id": "cam", "local_date": "2016-01-19",
           "timezone": "Asia/Tokyo", "frames": 10, "frames_ok": 10, "frames_present": 5,
           "onset_at": pd.Timestamp("2016-01-19 06:00", tz="UTC"),
           "present_from_start": False, "max_score": 0.9, "wavelength_m": 2.0,
           "calibrated": True, "evidence_paths": [], "smooth_window_min": 30.0,
           "presence_threshold": 0.5, "sustain_frames": 3, "growth_fraction": 0.9,
           "model_version": "test", "analysed_at": pd.Timestamp("2016-01-20", tz="UTC")}
    with store.writer(db) as con:
        con.execute(f"INSERT INTO ripple_day_results ({', '.join(row)}) VALUES "
                    f"({', '.join('?' for _ in row)})", list(row.values()))
    code, out, _ = run(capsys, "fit-site", "--site", "test-road", "--json",
                       "--home", risk_home)
    assert code == 0
    fit = json.loads(out)
    assert [o["date"] for o in fit["observations"]] == ["2016-01-19"]
    assert fit["observations"][0]["wavelength_m"] == 2.0
    assert set(fit["snow"]) == {"force_coefficient_n_per_m",
                                "deformation_coefficient_n_per_m"}
    text = (pathlib.Path(risk_home) / "sites" / "test-road.toml").read_text()
    assert "[snow]" in text and "corrugation fit-site" in text
