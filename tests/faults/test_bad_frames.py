"""Fault injection, photos: a camera folder of good frames and every bad kind.

The catalogue (``ingest_path(..., "photos", folder)``) must refuse each bad frame
with a stored reason naming it, catalogue the good ones, and account for every
image file; neither it nor the detector may decode a decompression bomb (a tiny
file whose header declares a huge frame): the catalogue never decodes pixels at all,
and ``analyze_path`` refuses the frame before OpenCV allocates it.
"""

import shutil

import pytest
from PIL import ImageFile

from corrugation.pipeline import store
from corrugation.pipeline.vision import detect

from faultkit import assert_counts, ingest, jpeg_bomb, jpeg_bytes, png_bomb, stored_reasons

STAMP = "20160119_12{:02d}00"

# (file name, content maker, text of the stored reason)
BAD = [
    ("truncated", lambda: jpeg_bytes(seed=11)[:1500], "truncated JPEG"),
    ("truncated-in-header", lambda: jpeg_bytes(seed=12)[:200], "unreadable image header"),
    ("zero-bytes", lambda: b"", "not a JPEG or PNG image"),
    ("text-named-jpg", lambda: b"this is not a photo\n", "not a JPEG or PNG image"),
    ("bomb-jpeg-30000", lambda: jpeg_bomb(30000, 30000), "decompression bomb"),
    ("bomb-jpeg-65000", lambda: jpeg_bomb(65000, 65000), "decompression bomb"),
    ("bomb-png-100000", lambda: png_bomb(100000, 100000), "decompression bomb"),
]
PNG_CUT = ("cut-png", "truncated PNG")


def camera_folder(tmp_path):
    """Three good frames, each bad kind, a PNG without IEND, a frame with no time, a
    copy, and a link to a frame outside the folder. Returns folder, image files in,
    and {file name: expected reason}."""
    folder = tmp_path / "gate-north"
    folder.mkdir()
    for minute in range(3):
        (folder / f"{STAMP.format(minute * 10)}.jpg").write_bytes(jpeg_bytes(seed=minute))
    expected = {}
    for minute, (name, make, reason) in enumerate(BAD, start=3):
        path = folder / f"{STAMP.format(minute * 5)}-{name}.{'png' if 'png' in name else 'jpg'}"
        path.write_bytes(make())
        expected[path.name] = reason
    good_png = tmp_path / "whole.png"
    from PIL import Image
    Image.new("RGB", (32, 24), (90, 90, 90)).save(good_png)
    cut = folder / f"{STAMP.format(50)}-{PNG_CUT[0]}.png"
    cut.write_bytes(good_png.read_bytes()[:-12])
    expected[cut.name] = PNG_CUT[1]
    (folder / "no-time.jpg").write_bytes(jpeg_bytes(seed=21))
    expected["no-time.jpg"] = "no capture time"
    shutil.copy(folder / f"{STAMP.format(0)}.jpg", folder / f"{STAMP.format(55)}-copy.jpg")
    expected[f"{STAMP.format(55)}-copy.jpg"] = "duplicate of"
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "20160119_125900.jpg").write_bytes(jpeg_bytes(seed=31))
    (folder / "20160119_125900-link.jpg").symlink_to(outside / "20160119_125900.jpg")
    expected["20160119_125900-link.jpg"] = "a link out of the folder"
    (folder / "notes.txt").write_text("not an image: ignored with a note")
    images = [p for p in folder.iterdir() if p.suffix in (".jpg", ".png")]
    return folder, len(images), expected


def test_every_bad_frame_is_refused_with_its_reason_and_the_good_ones_load(
        env, tmp_path, monkeypatch):
    """3 good frames catalogued; each of the 11 bad ones refused with its reason."""
    def no_decoding(self, *args, **kwargs):
        raise AssertionError("the catalogue decoded pixels")
    monkeypatch.setattr(ImageFile.ImageFile, "load", no_decoding)
    folder, images_in, expected = camera_folder(tmp_path)
    report = ingest(env, "photos", folder, camera_id="gate-north")
    assert report.error == ""
    assert_counts(report, images_in)
    assert (report.accepted, report.flagged, report.rejected) == (3, 0, len(expected))
    stored = [reason for _, reason in stored_reasons(env[1], folder)]
    assert len(stored) == len(expected)
    for name, reason in expected.items():
        matching = [text for text in stored if name in text]
        assert len(matching) == 1 and reason in matching[0], (name, matching)
    with store.reader(env[1]) as con:
        paths = [p for (p,) in con.execute("SELECT path FROM photos").fetchall()]
    assert sorted(p.rsplit("/", 1)[1] for p in paths) == [
        f"{STAMP.format(m)}.jpg" for m in (0, 10, 20)]
    assert not any("elsewhere" in p for p in paths)


@pytest.mark.parametrize("name, make, reason", BAD[1:], ids=[b[0] for b in BAD[1:]])
def test_the_detector_refuses_a_bad_frame_without_decoding_a_bomb(tmp_path, monkeypatch,
                                                                  name, make, reason):
    """analyze_path: frame_ok False and the reason; OpenCV never sees a bomb."""
    path = tmp_path / f"{name}.{'png' if 'png' in name else 'jpg'}"
    path.write_bytes(make())
    if "bomb" in name:
        def no_decoding(*args, **kwargs):
            raise AssertionError("a decompression bomb reached OpenCV")
        monkeypatch.setattr(detect.cv2, "imdecode", no_decoding)
    result = detect.analyze_path(path)
    assert result["frame_ok"] is False and result["ripple_score"] is None
    assert result["reason"].startswith("unreadable: ")
    if "bomb" in name:
        assert "decompression bomb" in result["reason"]


def test_a_batch_with_bad_frames_gives_one_result_per_frame_in_order(tmp_path):
    """analyze_paths over good and bad frames: no exception, results in input order,
    each bad frame failed with a reason (the bombs without being decoded)."""
    folder, _, expected = camera_folder(tmp_path)
    paths = sorted(p for p in folder.iterdir() if p.suffix in (".jpg", ".png")
                   and not p.is_symlink())
    results = detect.analyze_paths(paths, workers=1)
    assert [r["path"] for r in results] == [str(p) for p in paths]
    for path, result in zip(paths, results):
        if "bomb" in path.name or "zero" in path.name or "text" in path.name:
            assert result["frame_ok"] is False and result["reason"].startswith("unreadable")
        assert isinstance(result["frame_ok"], bool)


def test_a_frame_still_being_written_is_refused_then_loads_once_complete(env, tmp_path):
    """Half a JPEG: refused as truncated; the whole file on the next run: catalogued."""
    folder = tmp_path / "gate-north"
    folder.mkdir()
    (folder / f"{STAMP.format(0)}.jpg").write_bytes(jpeg_bytes(seed=1))
    whole = jpeg_bytes(seed=2)
    growing = folder / f"{STAMP.format(10)}.jpg"
    growing.write_bytes(whole[: len(whole) // 2])
    first = ingest(env, "photos", folder, camera_id="gate-north")
    assert (first.accepted, first.rejected) == (1, 1)
    assert "truncated JPEG" in first.rejections[0][1]
    growing.write_bytes(whole)
    second = ingest(env, "photos", folder, camera_id="gate-north")
    assert (second.accepted, second.rejected) == (2, 0)
    with store.reader(env[1]) as con:
        assert con.execute("SELECT count(*) FROM photos").fetchone()[0] == 2
        assert con.execute("SELECT bytes FROM photos WHERE path = ?",
                           [str(growing)]).fetchone()[0] == len(whole)
