"""Fault injection, budgets: inputs too large for memory, long fields, image bombs.

* A file over ``inputs.MAX_INPUT_BYTES`` (a sparse file of 3 GiB) is refused from
  its size before a byte is read, in a child process whose address space is
  limited to 1 GiB; a file at the budget ingests within the stated memory.
* A CSV field over the csv module's 128 KiB limit is a per-row rejection or a
  one-line refusal of the file, never a traceback, and the reason stays short.
* An image whose header declares more than ``decoding.MAX_DECODED_PIXELS`` is
  refused before OpenCV is called, in every format OpenCV decodes; formats whose
  size cannot be read first (Radiance HDR, PAM, colour PFM) are refused unread;
  small images of every accepted format still decode.
"""

import io
import json
import os
import resource
import struct
import subprocess
import sys

import cv2
import numpy as np
import pytest
from PIL import Image

from corrugation.pipeline import inputs
from corrugation.pipeline.ingest.records import MAX_REASON_CHARS
from corrugation.pipeline.vision import decoding, detect

from faultkit import SITE, assert_counts, ingest, jpeg_bomb, png_bomb

#: Address space of the child that meets the 3 GiB file [bytes]: half the file's
#: size, so reading it whole cannot succeed. (At 1 GiB, DuckDB's own reservations
#: for the history met the limit now and then, on the code before the budgets too.)
CHILD_ADDRESS_SPACE = 3 * 2**29
#: Resident memory an ingest of a file at the budget may reach [bytes]: the stated
#: budget (1 GiB) and half again for a busy machine's allocator.
AT_BUDGET_RSS = 1.5 * 2**30
BIG = "x" * 200_000  # a field over the csv module's 131,072-character limit


def child(code, *, address_space=None, timeout=300):
    """Run ``code`` in a child Python (address space limited if asked)."""
    def limit():
        if address_space:
            resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit)


def sparse(path, head, size):
    """A file of ``size`` bytes: ``head``, then a hole (no disk used)."""
    with open(path, "wb") as handle:
        handle.write(head)
        handle.truncate(size)
    return path


def test_a_file_larger_than_memory_is_refused_unread_in_a_limited_child(tmp_path):
    """ingest, analyze-profile and detect of 3 GiB sparse files with 1.5 GiB of
    address space: each refused in one line naming the budget; the small good file
    of the same ingest loads."""
    size = 3 * 2**30
    weather = sparse(tmp_path / "huge.csv", b"observed_at,air_temp_c\n"
                     b"2016-01-19T01:00:00+09:00,-1\n", size)
    profile = sparse(tmp_path / "huge-profile.csv", b"distance_m,height_m\n0,0\n", size)
    frame = sparse(tmp_path / "huge.jpg", b"\xff\xd8\xff\xe0", size)
    good = tmp_path / "good.csv"
    good.write_text("observed_at,air_temp_c\n2016-01-19T02:00:00+09:00,-1\n")
    home = tmp_path / "home"
    done = child(f"""
import json, sys
from corrugation.cli import main
from corrugation.pipeline.vision import detect
codes = [main(["ingest", "weather", {str(weather)!r}, {str(good)!r}, "--site", {SITE!r},
               "--home", {str(home)!r}]),
         main(["analyze-profile", {str(profile)!r}, "--no-figures"])]
result = detect.analyze_path({str(frame)!r})
print(json.dumps({{"codes": codes, "detect": result["reason"]}}))
""", address_space=CHILD_ADDRESS_SPACE)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["codes"] == [1, 2]
    budget = f"{inputs.MAX_INPUT_BYTES / 2**20:,.0f} MiB"
    errors = done.stderr.strip().splitlines()
    assert len(errors) == 2 and all(budget in line and "3,072 MiB" in line
                                    for line in errors), errors
    assert out["detect"].startswith("unreadable: ") and budget in out["detect"]
    from corrugation.pipeline import store
    with store.reader(home / "history.duckdb") as con:
        assert con.execute("SELECT count(*) FROM weather_hourly").fetchone()[0] == 1
        reasons = con.execute("SELECT reason FROM rejected_inputs").fetchall()
    assert len(reasons) == 1 and budget in reasons[0][0]


@pytest.mark.slow
def test_a_file_at_the_budget_ingests_within_the_stated_memory(tmp_path):
    """A canonical traffic CSV just under MAX_INPUT_BYTES (the reader with the
    highest peak per byte) ingests whole, and the child's peak resident memory
    stays under AT_BUDGET_RSS."""
    path = tmp_path / "at-budget.csv"
    hours = np.arange(np.datetime64("1900-01-01T00"), np.datetime64("2261-01-01T00"))
    text = "hour_start,vehicles\n" + "".join(
        f"{hour}:00:00Z,{index % 500}\n" for index, hour in enumerate(hours[:1_400_000]))
    text = text[:inputs.MAX_INPUT_BYTES].rsplit("\n", 1)[0] + "\n"  # whole lines only
    path.write_text(text)
    rows = text.count("\n") - 1
    assert 0.9 * inputs.MAX_INPUT_BYTES < path.stat().st_size <= inputs.MAX_INPUT_BYTES
    done = child(f"""
import json, resource
from corrugation.cli import main
code = main(["ingest", "traffic", {str(path)!r}, "--site", {SITE!r}, "--home",
             {str(tmp_path / "home")!r}, "--json"])
print(json.dumps({{"code": code,
                   "peak": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}}))
""")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    report, measured = json.loads(lines[0]), json.loads(lines[-1])
    assert measured["code"] == 0
    assert report["accepted"] + report["flagged"] + report["rejected"] == rows
    assert measured["peak"] < AT_BUDGET_RSS, measured


GOOD_HOURS = "2016-01-19T01:00:00+09:00,-1\n2016-01-19T03:00:00+09:00,-2\n"
# (id, kind, file name, text, rows in, or the refusal's text when the file is refused)
LONG_FIELDS = [
    ("canonical-weather", "weather", "w.csv",
     f"observed_at,air_temp_c\n{GOOD_HOURS}2016-01-19T02:00:00+09:00,{BIG}\n", 3),
    ("canonical-weather-quoted", "weather", "q.csv",
     f'observed_at,air_temp_c,station\n2016-01-19T01:00:00+09:00,-1,a\n'
     f'2016-01-19T02:00:00+09:00,-2,"{BIG}"\n', 2),
    ("canonical-weather-header", "weather", "h.csv", f"observed_at,{BIG}\n{GOOD_HOURS}",
     "not a weather format"),
    ("canonical-traffic", "traffic", "t.csv",
     f"hour_start,vehicles\n2016-01-19T01:00:00+09:00,5\n2016-01-19T02:00:00+09:00,{BIG}\n",
     "field larger than field limit"),
    ("uci-hourly", "traffic", "u.csv",
     "holiday,temp,rain_1h,snow_1h,clouds_all,weather_main,weather_description,date_time,"
     f"traffic_volume\nNone,288,0,0,40,Clouds,{BIG},2012-10-02 09:00:00,5545\n",
     "field larger than field limit"),
    ("ghcn-long", "weather", "g.csv",
     f"USW00014922,20140101,TMAX,-100,,,W,\nUSW00014922,20140102,TMAX,{BIG},,,W,\n", 2),
    ("etrn", "weather", "石狩地方札幌2020_1.csv",
     ",日,平均気温(℃),最高気温(℃),最低気温(℃),降雪量合計(cm),最深積雪(cm)\n"
     f"0,1,-2.0,1.0,-5.0,3,40\n1,2,{BIG},1.0,-5.0,3,40\n", "field larger than field limit"),
]


@pytest.mark.parametrize("name, kind, filename, text, rows", LONG_FIELDS,
                         ids=[case[0] for case in LONG_FIELDS])
def test_a_field_over_128_kib_is_a_row_or_file_refusal_in_one_short_line(
        env, tmp_path, name, kind, filename, text, rows):
    """No traceback: a per-row rejection (the other rows load) or one stored line
    refusing the file; every reason at most MAX_REASON_CHARS and a few words."""
    path = tmp_path / filename
    path.write_text(text)
    report = ingest(env, kind, path)
    limit = MAX_REASON_CHARS + 40
    if isinstance(rows, str):
        assert report.error and "\n" not in report.error and len(report.error) < limit
        assert rows in report.error
    else:
        assert report.error == "", report.error
        assert_counts(report, rows)
        assert report.accepted + report.flagged == rows - 1
        assert all(len(reason) < limit for _, reason in report.rejections)


@pytest.mark.parametrize("command", [
    ["train-detector", "--out", "{tmp}/m.json", "--frames", "0", "--labels", "{csv}"],
    ["calibrate-conditions", "--site", SITE, "--labels", "{csv}"],
], ids=["train-detector", "calibrate-conditions"])
def test_a_labels_field_over_128_kib_is_one_line_and_exit_2(tmp_path, capsys, command):
    """--labels with a field over the csv module's limit: exit 2, one line."""
    from corrugation.cli import main
    labels = tmp_path / "labels.csv"
    labels.write_text(f"path,ripple_present,date,ripples\n\"{BIG}\",1,2016-01-19,1\n")
    argv = [part.format(tmp=tmp_path, csv=labels) for part in command]
    code = main(argv + ["--home", str(tmp_path / "home")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "field larger than field limit" in err


def _encoded(ext, grey=False):
    """A 64 x 48 image in ``ext``, encoded by OpenCV (GIF by Pillow)."""
    image = np.random.default_rng(0).integers(0, 255, (48, 64, 3), np.uint8)
    if ext == ".gif":
        buffer = io.BytesIO()
        Image.fromarray(image).save(buffer, "GIF")
        return buffer.getvalue()
    if ext in (".hdr", ".pfm"):
        image = image.astype(np.float32) / 255
    ok, data = cv2.imencode(ext, image[..., 0] if grey else image)
    assert ok
    return data.tobytes()


def _tiff_bomb(width, height):
    data = bytearray(_encoded(".tiff"))
    assert data[:2] == b"II"
    (ifd,) = struct.unpack_from("<I", data, 4)
    (entries,) = struct.unpack_from("<H", data, ifd)
    for i in range(entries):
        at = ifd + 2 + 12 * i
        tag, kind = struct.unpack_from("<HH", data, at)
        if tag in (256, 257):  # ImageWidth, ImageLength
            fmt = "<H" if kind == 3 else "<I"
            struct.pack_into(fmt, data, at + 8, width if tag == 256 else height)
    return bytes(data)


def _bmp_bomb(width, height):
    data = bytearray(_encoded(".bmp"))
    struct.pack_into("<ii", data, 18, width, height)
    return bytes(data)


def _gif_bomb(width, height):
    data = bytearray(_encoded(".gif"))
    struct.pack_into("<HH", data, 6, width, height)
    return bytes(data)


def _sun_rle_bomb(width, height):
    """A Sun raster header of type 2 (run-length encoded) and a few bytes of runs."""
    return struct.pack(">8I", 0x59A66A95, width, height, 8, 64, 2, 0, 0) + b"\x80\xff\x10" * 20


def _webp_bomb(width, height):
    buffer = io.BytesIO()
    Image.new("RGB", (64, 48), (90, 90, 90)).save(buffer, "WEBP", quality=80)  # lossy: VP8
    data = bytearray(buffer.getvalue())
    at = data.index(b"\x9d\x01\x2a") + 3  # the VP8 key frame's start code
    struct.pack_into("<HH", data, at, width, height)
    return bytes(data)


# 8000 x 7500 = 60 Mpx: over the 50 Mpx budget, under Pillow's own bomb limit (179 Mpx)
# and OpenCV's (1 Gpx), so before the budget OpenCV decoded these.
W, H = 8000, 7500
BOMBS = {
    "jpeg": lambda: jpeg_bomb(W, H), "png": lambda: png_bomb(W, H),
    "tiff": lambda: _tiff_bomb(W, H), "bmp": lambda: _bmp_bomb(W, H),
    "gif": lambda: _gif_bomb(W, H), "sun-rle": lambda: _sun_rle_bomb(W, H),
    "webp": lambda: _webp_bomb(16000, 16000),  # VP8 sizes have 14 bits
    "pgm": lambda: f"P5\n{W} {H}\n255\n".encode() + bytes(64),
}
UNSIZABLE = {"hdr": (".hdr", "Radiance HDR"), "pam": (".pam", "PAM"),
             "colour-pfm": (".pfm", "colour PFM")}


@pytest.fixture
def no_opencv_decode(monkeypatch):
    """cv2.imdecode fails the test if called."""
    def refuse(*args, **kwargs):
        raise AssertionError("OpenCV decoded a file that is over the budget or unsized")
    monkeypatch.setattr(decoding.cv2, "imdecode", refuse)


@pytest.mark.parametrize("name", list(BOMBS))
def test_an_image_over_the_pixel_budget_is_refused_before_opencv(tmp_path, name,
                                                                 no_opencv_decode):
    """Each format's header declaring more than MAX_DECODED_PIXELS: a failed frame
    with the budget in the reason, OpenCV never called."""
    path = tmp_path / f"bomb-{name}.img"
    path.write_bytes(BOMBS[name]())
    result = detect.analyze_path(path)
    assert result["frame_ok"] is False
    assert result["reason"].startswith("unreadable: declared image size too large"), result
    assert f"{decoding.MAX_DECODED_PIXELS / 1e6:g} Mpx" in result["reason"]


@pytest.mark.parametrize("name", list(UNSIZABLE))
def test_a_format_that_cannot_be_sized_first_is_refused_unread(tmp_path, name,
                                                               no_opencv_decode):
    """Radiance HDR (run-length encoded floats), PAM and colour PFM: refused with the
    format named, OpenCV never called."""
    ext, described = UNSIZABLE[name]
    path = tmp_path / f"frame{ext}"
    path.write_bytes(_encoded(ext))
    result = detect.analyze_path(path)
    assert result["frame_ok"] is False
    assert f"a {described} image, a format whose size cannot be read" in result["reason"]


@pytest.mark.parametrize("ext", [".jpg", ".png", ".tiff", ".bmp", ".webp", ".ppm", ".pgm",
                                 ".sr", ".jp2", ".gif"])
def test_every_accepted_format_still_decodes(tmp_path, ext):
    """A small image of each format OpenCV decodes and Pillow sizes: read whole."""
    path = tmp_path / f"frame{ext}"
    path.write_bytes(_encoded(ext, grey=ext == ".pgm"))
    gray, reduction = detect.read_grey(path)
    assert gray.shape == (48, 64) and reduction == 1.0


def test_calibrate_refuses_an_image_bomb_in_one_line(tmp_path, capsys, no_opencv_decode):
    """calibrate --image of a 60 Mpx header: exit 2, one line, nothing decoded."""
    from corrugation.cli import main
    path = tmp_path / "bomb.png"
    path.write_bytes(png_bomb(W, H))
    code = main(["calibrate", "--site", SITE, "--camera", "gate-north", "--image", str(path),
                 "--points", "0,0,0,0", "1,0,1,0", "1,1,1,1", "0,1,0,1",
                 "--home", str(tmp_path / "home")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "declared image size too large" in err
    assert not os.path.exists(tmp_path / "home" / "sites")
