"""Fault injection, paths: inputs that are not regular files (pipeline/inputs.py).

A FIFO, a socket, a character device, a symbolic link loop, a dangling link and a
directory where a file is expected, given on the command line or sitting in a drop
or camera folder. Each must be refused from its ``stat`` alone, with its reason,
stored where the command stores rejections, while the rest of the batch, the
folder and the night go on. Before the fix, ``open()`` of the FIFO blocked for
ever and the loop raised out of path resolution, so every command here runs in a
child process with a time limit: a hang fails the test instead of the suite.
"""

import json
import os
import socket
import subprocess
import sys
import tempfile

import pytest

from corrugation.pipeline import inputs, store
from corrugation.pipeline import night

from faultkit import SITE, jpeg_bytes

#: Longest a refusal may take [s]: generous for a loaded machine; a hang is for ever.
CHILD_LIMIT_S = 120
DAY = "2016-01-19"
GOOD_WEATHER = ("observed_at,air_temp_c\n2016-01-19T10:00:00+09:00,-1.0\n"
                "2016-01-19T11:00:00+09:00,-1.5\n")


def hostile(folder, suffix):
    """A FIFO, a socket, a link loop and a dangling link in ``folder``, named with
    ``suffix``; {name: text of the reason}."""
    folder.mkdir(parents=True, exist_ok=True)
    os.mkfifo(folder / f"fifo{suffix}")
    # Bound under a short name (AF_UNIX paths are limited to 108 bytes), then moved:
    # the socket's file stays after the socket is closed.
    with tempfile.TemporaryDirectory(dir="/tmp") as short:
        with socket.socket(socket.AF_UNIX) as server:
            server.bind(os.path.join(short, "s"))
        os.rename(os.path.join(short, "s"), folder / f"sock{suffix}")
    (folder / f"loop-a{suffix}").symlink_to(folder / f"loop-b{suffix}")
    (folder / f"loop-b{suffix}").symlink_to(folder / f"loop-a{suffix}")
    (folder / f"dangling{suffix}").symlink_to(folder / "nothing-here")
    return {f"fifo{suffix}": "a FIFO (named pipe), not a regular file",
            f"sock{suffix}": "a socket, not a regular file",
            f"loop-a{suffix}": "a symbolic link loop",
            f"loop-b{suffix}": "a symbolic link loop",
            f"dangling{suffix}": "a dangling symbolic link"}


def corrugation(*args, timeout=CHILD_LIMIT_S, prefect_api=None):
    """``corrugation ARGS`` in a child process: (exit code, stdout, stderr). A flow
    command given ``prefect_api`` uses that server instead of a temporary one."""
    env = {**os.environ, "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
           # the temporary server can take long on a loaded machine
           "PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS": "120"}
    if prefect_api:
        env["PREFECT_API_URL"] = prefect_api
    done = subprocess.run([sys.executable, "-m", "corrugation.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env)
    return done.returncode, done.stdout, done.stderr


def rejected(db):
    """{source file name: [reason, ...]} of rejected_inputs."""
    with store.reader(db) as con:
        rows = con.execute("SELECT source_path, reason FROM rejected_inputs").fetchall()
    out = {}
    for path, reason in rows:
        out.setdefault(os.path.basename(path), []).append(reason)
    return out


def test_ingest_refuses_each_non_regular_input_and_loads_the_good_one(tmp_path):
    """ingest weather of a FIFO, a socket, a loop, a dangling link, /dev/zero and a
    folder with one good file: each refused in one stderr line and one stored
    rejection, the good file loaded, all within the time limit."""
    expected = hostile(tmp_path / "in", ".csv")
    (tmp_path / "in" / "folder.csv").mkdir()
    expected["folder.csv"] = "a directory, not a regular file"
    good = tmp_path / "in" / "good.csv"
    good.write_text(GOOD_WEATHER)
    home = tmp_path / "home"
    paths = [tmp_path / "in" / name for name in expected] + ["/dev/zero", good]
    code, out, err = corrugation("ingest", "weather", *paths, "--site", SITE, "--home",
                                 home, "--json")
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == len(expected) + 1  # one line per refused input
    assert any("/dev/zero: a character device, not a regular file" in line
               for line in lines)
    report = json.loads(out)
    assert report["accepted"] == 2 and report["rejected"] == len(expected) + 1
    stored = rejected(home / "history.duckdb")
    for name, reason in expected.items():
        assert len(stored[name]) == 1 and reason in stored[name][0], (name, stored)
    assert "character device" in stored["zero"][0]


def test_a_camera_folder_with_non_regular_frames_catalogues_the_good_ones(tmp_path):
    """Two good frames and four hostile *.jpg entries: 2 accepted, 4 rejected with
    their reasons, frames in = accepted + rejected."""
    folder = tmp_path / "gate-north"
    expected = hostile(folder, ".jpg")
    for minute in (0, 10):
        (folder / f"20160119_12{minute:02d}00.jpg").write_bytes(jpeg_bytes(seed=minute))
    home = tmp_path / "home"
    code, out, err = corrugation("ingest", "photos", folder, "--site", SITE, "--camera",
                                 "gate-north", "--home", home, "--json")
    assert code == 0, err
    report = json.loads(out)["inputs"][0]
    assert (report["accepted"], report["flagged"], report["rejected"]) == (2, 0, 5)
    reasons = [reason for reason in rejected(home / "history.duckdb")["gate-north"]]
    for name, reason in expected.items():
        matching = [text for text in reasons if f"/{name}:" in text]
        assert len(matching) == 1 and reason in matching[0], (name, reasons)


def test_detect_fails_each_non_regular_frame_and_analyses_the_good_one(tmp_path):
    """detect over hostile entries and one good frame: a failed frame with the reason
    for each, in input order, and the good frame analysed."""
    expected = hostile(tmp_path / "in", ".jpg")
    good = tmp_path / "in" / "good.jpg"
    good.write_bytes(jpeg_bytes(640, 480, seed=3))
    paths = [tmp_path / "in" / name for name in expected] + [good]
    code, out, err = corrugation("detect", *paths, "--json")
    assert code == 0, err
    results = json.loads(out)
    assert [r["path"] for r in results] == [str(p) for p in paths]
    for result, reason in zip(results, expected.values()):
        assert result["frame_ok"] is False and result["reason"].startswith("unreadable")
        assert reason in result["reason"], result
    assert "unreadable" not in (results[-1]["reason"] or "")


@pytest.mark.parametrize("command", [
    ["calibrate", "--site", SITE, "--camera", "gate-north", "--image", "{fifo}",
     "--points", "0,0,0,0", "1,0,1,0", "1,1,1,1", "0,1,0,1", "--home", "{tmp}/home"],
    ["analyze-profile", "{fifo}", "--no-figures"],
    ["train-detector", "--out", "{tmp}/m.json", "--frames", "0", "--labels", "{fifo}",
     "--home", "{tmp}/home"],
    ["calibrate-conditions", "--site", SITE, "--labels", "{fifo}", "--home", "{tmp}/home"],
], ids=["calibrate", "analyze-profile", "train-detector-labels",
        "calibrate-conditions-labels"])
def test_single_file_commands_refuse_a_fifo_in_one_line(tmp_path, command):
    """A FIFO given as the one input file: exit 2, one stderr line saying so."""
    fifo = tmp_path / "input.csv"
    os.mkfifo(fifo)
    args = [part.format(fifo=fifo, tmp=tmp_path) for part in command]
    code, _, err = corrugation(*args)
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert "a FIFO (named pipe), not a regular file" in err


def test_files_in_returns_what_ingest_must_refuse_and_never_raises(tmp_path):
    """files_in over a drop folder with a loop, a dangling link, a FIFO and a socket:
    all returned for ingest to refuse (with the good file), no exception; a drop
    folder that is itself a loop is a note, not an error."""
    drop = tmp_path / "drop"
    expected = hostile(drop, ".csv")
    (drop / "good.csv").write_text(GOOD_WEATHER)
    files, notes = night.files_in(drop)
    assert sorted(p.name for p in files) == sorted([*expected, "good.csv"])
    assert notes == []
    assert all(inputs.refusal(p) for p in files if p.name != "good.csv")
    (tmp_path / "loop-x").symlink_to(tmp_path / "loop-y")
    (tmp_path / "loop-y").symlink_to(tmp_path / "loop-x")
    files, notes = night.files_in(tmp_path / "loop-x")
    assert files == [] and len(notes) == 1 and "symbolic link loop" in notes[0]


@pytest.mark.slow
def test_the_nightly_flow_refuses_hostile_drops_and_finishes_the_night(tmp_path,
                                                                      prefect_api):
    """corrugation nightly with hostile entries in the weather drop and the camera
    folder, and a loop in place of the second camera's folder: the night ends (no
    hang), the good weather and frames are in, each hostile entry is a stored
    rejection and a line of the night's missing list."""
    home = tmp_path / "home"
    drop = home / "drop" / SITE
    weather = hostile(drop / "weather", ".csv")
    (drop / "weather" / "good.csv").write_text(GOOD_WEATHER)
    camera = hostile(drop / "cameras" / "gate-north", ".jpg")
    for minute in (0, 10):
        (drop / "cameras" / "gate-north" / f"20160119_12{minute:02d}00.jpg").write_bytes(
            jpeg_bytes(320, 240, seed=minute))
    (drop / "cameras" / "gate-south").symlink_to(drop / "cameras" / "gate-south")
    code, out, err = corrugation("nightly", "--site", SITE, "--date", DAY, "--home", home,
                                 "--json", timeout=4 * CHILD_LIMIT_S,
                                 prefect_api=prefect_api)
    assert code == 1, err  # incomplete: the refused inputs are missing
    summary = json.loads(out)[0]
    assert summary["frames"]["gate-north"]["frames"] == 2
    missing = "\n".join(summary["missing"])
    for name in weather:
        assert f"/{name}:" in missing
    assert "gate-south" in missing and "symbolic link loop" in missing
    stored = rejected(home / "history.duckdb")
    for name, reason in weather.items():
        assert reason in stored[name][0]
    frames = stored["gate-north"]
    for name, reason in camera.items():
        assert any(f"/{name}:" in text and reason in text for text in frames), name
    assert any("symbolic link loop" in text for text in stored["gate-south"])
    with store.reader(home / "history.duckdb") as con:
        assert con.execute("SELECT count(*) FROM weather_hourly").fetchone()[0] == 2
        assert con.execute("SELECT count(*) FROM photos").fetchone()[0] == 2


@pytest.mark.parametrize("camera", ["gate/../x", "bad\x1b[31m", "two words", "../../etc",
                                    "-starts-with-dash"])
def test_camera_ids_a_site_refuses_are_one_line_and_store_nothing(tmp_path, camera):
    """--camera with a path separator, a control character or a space: refused in one
    line by a site that lists cameras and by one that lists none; nothing stored."""
    from corrugation.cli import main
    home = tmp_path / "home"
    assert main(["sites", "add", "bare-road", "--timezone", "Asia/Tokyo",
                 "--home", str(home)]) == 0
    folder = tmp_path / "frames"
    folder.mkdir()
    (folder / "20160119_120000.jpg").write_bytes(jpeg_bytes(seed=1))
    for site in (SITE, "bare-road"):
        code, _, err = corrugation("ingest", "photos", folder, "--site", site, "--camera",
                                   camera, "--home", home)
        assert code == 2, err
        assert "\x1b" not in err and len(err.strip().splitlines()) == 1
    assert not (home / "history.duckdb").exists()


def test_camera_ids_of_a_site_without_cameras_follow_the_pattern(tmp_path, capsys):
    """A site that lists no cameras stores a safe id, and ripples reads it back."""
    from corrugation.cli import main
    home = tmp_path / "home"
    main(["sites", "add", "bare-road", "--timezone", "Asia/Tokyo", "--home", str(home)])
    folder = tmp_path / "frames"
    folder.mkdir()
    (folder / "20160119_120000.jpg").write_bytes(jpeg_bytes(seed=1))
    assert main(["ingest", "photos", str(folder), "--site", "bare-road", "--camera",
                 "cam-7.north", "--home", str(home)]) == 0
    assert main(["ripples", "--site", "bare-road", "--camera", "cam-7.north", "--date",
                 DAY, "--json", "--home", str(home)]) == 0
    assert main(["ripples", "--site", "bare-road", "--camera", "cam 7", "--date", DAY,
                 "--home", str(home)]) == 2
    err = capsys.readouterr().err
    assert "camera id 'cam 7'" in err and len(err.strip().splitlines()) == 1
