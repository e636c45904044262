"""Tests of corrugation.pipeline.ingest.photos."""

import hashlib
import os
import shutil

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from corrugation.pipeline.ingest.photos import (
    EXIF_DATETIME_ORIGINAL, EXIF_IFD, EXIF_OFFSET_TIME_ORIGINAL, catalog_photos,
    sniff_frames)
from corrugation.pipeline.ingest.records import COLUMNS, FormatError

CHICAGO = "America/Chicago"
JAN_19_17H_CST_UTC = pd.Timestamp("2016-01-19 23:00", tz="UTC")


def image(seed=0):
    """A small noise image, different for each seed."""
    pixels = np.random.default_rng(seed).integers(0, 256, (24, 32, 3), dtype=np.uint8)
    return Image.fromarray(pixels)


def save_jpeg(path, taken=None, offset=None, seed=0):
    """Write a JPEG, with EXIF DateTimeOriginal (and OffsetTimeOriginal) when given."""
    path.parent.mkdir(parents=True, exist_ok=True)
    exif = Image.Exif()
    if taken:
        exif.get_ifd(EXIF_IFD)[EXIF_DATETIME_ORIGINAL] = taken
    if offset:
        exif.get_ifd(EXIF_IFD)[EXIF_OFFSET_TIME_ORIGINAL] = offset
    image(seed).save(path, "JPEG", exif=exif)
    return path


def save_png(path, seed=0):
    """Write a PNG without EXIF."""
    path.parent.mkdir(parents=True, exist_ok=True)
    image(seed).save(path, "PNG")
    return path


def catalog(root, timezone=CHICAGO, **kwargs):
    return catalog_photos(root, timezone=timezone, **kwargs)


def test_columns_and_values(tmp_path):
    """A frame is catalogued by absolute path with its hash, size and EXIF time."""
    path = save_jpeg(tmp_path / "cam" / "frame.jpg", "2016:01:19 17:00:00")
    result = catalog(tmp_path / "cam", camera_id="cam-7")
    frame = result.frame
    assert list(frame.columns) == COLUMNS["photos"]
    assert str(frame["captured_at"].dtype) == "datetime64[ns, UTC]"
    row = frame.iloc[0]
    assert row["path"] == str(path.resolve()) and os.path.isabs(row["path"])
    assert row["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert row["bytes"] == path.stat().st_size
    assert (row["camera_id"], row["status"], row["time_source"], row["line"]) == (
        "cam-7", "ok", "exif", None)
    assert row["captured_at"] == JAN_19_17H_CST_UTC
    assert result.rejected == [] and result.format == "frames"


@pytest.mark.parametrize("timezone, taken, expected", [
    ("America/Chicago", "2016:01:19 17:00:00", "2016-01-19 23:00"),
    ("Asia/Tokyo", "2016:01:19 17:00:00", "2016-01-19 08:00"),
    ("UTC", "2016:01:19 17:00:00", "2016-01-19 17:00"),
    ("America/Chicago", "2016:07:19 17:00:00", "2016-07-19 22:00"),  # CDT, UTC-5
])
def test_exif_local_time_in_site_zone(tmp_path, timezone, taken, expected):
    """EXIF DateTimeOriginal without offset is local time in the site's zone."""
    save_jpeg(tmp_path / "a.jpg", taken)
    assert catalog(tmp_path, timezone).frame["captured_at"].tolist() == [
        pd.Timestamp(expected, tz="UTC")]


def test_exif_offset_time_original_wins_over_zone(tmp_path):
    """OffsetTimeOriginal gives the instant whatever the site's zone."""
    save_jpeg(tmp_path / "a.jpg", "2016:01:19 17:00:00", offset="+09:00")
    assert catalog(tmp_path).frame["captured_at"].tolist() == [
        pd.Timestamp("2016-01-19 08:00", tz="UTC")]


def test_exif_beats_file_name(tmp_path):
    """When both exist, the EXIF time is used, not the file name's."""
    save_jpeg(tmp_path / "20200101_000000.jpg", "2016:01:19 17:00:00")
    frame = catalog(tmp_path).frame
    assert frame["time_source"].tolist() == ["exif"]
    assert frame["captured_at"].tolist() == [JAN_19_17H_CST_UTC]


@pytest.mark.parametrize("name", [
    "20160119_170000.png",
    "IMG_20160119_170000.png",
    "20160119T170000.png",
    "20160119-170000.PNG",
    "2016-01-19_17-00-00.png",
    "2016-01-19T17:00:00.png",
    "cam2_2016_01_19 17.00.00_0007.png",
    "20160119170000.png",
])
def test_file_name_patterns(tmp_path, name):
    """Common camera file names give the local time of a PNG without EXIF."""
    save_png(tmp_path / name)
    result = catalog(tmp_path)
    assert result.rejected == []
    assert result.frame["time_source"].tolist() == ["filename"]
    assert result.frame["captured_at"].tolist() == [JAN_19_17H_CST_UTC]


def test_file_name_offset(tmp_path):
    """A Z after the seconds makes the file-name time UTC."""
    save_png(tmp_path / "20160119T170000Z.png")
    assert catalog(tmp_path).frame["captured_at"].tolist() == [
        pd.Timestamp("2016-01-19 17:00", tz="UTC")]


@pytest.mark.parametrize("name", ["snapshot.png", "IMG_0001.png", "20161345_250000.png"])
def test_no_time_refused_and_mtime_not_used(tmp_path, name):
    """Without EXIF or a valid file-name time a frame is refused, despite its mtime."""
    path = save_png(tmp_path / name)
    os.utime(path, (1453244400, 1453244400))  # 2016-01-19 23:00 UTC
    result = catalog(tmp_path)
    assert result.frame.empty
    assert len(result.rejected) == 1
    assert result.rejected[0].line is None
    assert str(path.resolve()) in result.rejected[0].reason
    assert "no capture time" in result.rejected[0].reason


def test_mtime_never_overrides_file_name(tmp_path):
    """A modification time far from the file-name time does not change captured_at."""
    path = save_png(tmp_path / "20160119_170000.png")
    os.utime(path, (0, 0))
    assert catalog(tmp_path).frame["captured_at"].tolist() == [JAN_19_17H_CST_UTC]


def test_spring_forward_time_refused_fall_back_time_first(tmp_path):
    """A skipped local time is refused; a repeated one is the daylight-time instant."""
    save_png(tmp_path / "20160313_023000.png", seed=1)
    save_png(tmp_path / "20161106_013000.png", seed=2)
    result = catalog(tmp_path)
    assert result.frame["captured_at"].tolist() == [
        pd.Timestamp("2016-11-06 06:30", tz="UTC")]
    assert len(result.rejected) == 1
    assert "20160313_023000.png" in result.rejected[0].reason
    assert "does not exist in America/Chicago" in result.rejected[0].reason
    assert any("1 frames at a local time repeated" in note for note in result.notes)


def truncated_jpeg(path):
    save_jpeg(path, "2016:01:19 17:00:00")
    path.write_bytes(path.read_bytes()[:-200])


def truncated_png(path):
    save_png(path)
    path.write_bytes(path.read_bytes()[:-12])


def cut_header_jpeg(path):
    save_jpeg(path, "2016:01:19 17:00:00")
    path.write_bytes(path.read_bytes()[:100])


def text_as_jpeg(path):
    path.write_text("this is not a photo\n")


def gif_as_jpeg(path):
    image().save(path, "GIF")


@pytest.mark.parametrize("name, make, reason", [
    ("20160119_170000.jpg", truncated_jpeg,
     "truncated JPEG (the file does not end with the end-of-image marker FF D9)"),
    ("20160119_170000.png", truncated_png,
     "truncated PNG (the file does not end with the IEND chunk)"),
    ("20160119_170000.jpg", cut_header_jpeg, "unreadable image header"),
    ("20160119_170000.jpg", text_as_jpeg, "not a JPEG or PNG image"),
    ("20160119_170000.jpg", gif_as_jpeg, "not a JPEG or PNG image"),
])
def test_corrupt_files_rejected(tmp_path, name, make, reason):
    """Truncated files and non-images are rejected with a reason naming the file."""
    path = tmp_path / name
    make(path)
    result = catalog(tmp_path)
    assert result.frame.empty
    assert [r.line for r in result.rejected] == [None]
    assert reason in result.rejected[0].reason
    assert str(path.resolve()) in result.rejected[0].reason


def test_exact_copy_rejected_as_duplicate(tmp_path):
    """A byte copy is a duplicate of the first file in sorted path order."""
    later = save_jpeg(tmp_path / "b" / "20160119_180000.jpg", "2016:01:19 17:00:00")
    earlier = tmp_path / "a" / "copy.jpg"
    earlier.parent.mkdir()
    shutil.copyfile(later, earlier)  # created second, but sorts first
    save_jpeg(tmp_path / "b" / "other.jpg", "2016:01:19 17:00:00", seed=5)
    result = catalog(tmp_path)
    assert result.frame["path"].tolist() == [str(earlier.resolve()),
                                             str((tmp_path / "b" / "other.jpg").resolve())]
    assert [r.reason for r in result.rejected] == [
        f"{later.resolve()}: duplicate of {earlier.resolve()}"]


def test_tree_walked_and_other_files_ignored(tmp_path):
    """Nested folders are walked, extensions in any case, other files only counted."""
    save_jpeg(tmp_path / "2016" / "01" / "19" / "A.JPG", "2016:01:19 17:00:00", seed=1)
    save_jpeg(tmp_path / "2016" / "01" / "b.jpeg", "2016:01:19 18:00:00", seed=2)
    save_png(tmp_path / "c_20160119_190000.png", seed=3)
    (tmp_path / "notes.txt").write_text("camera moved")
    (tmp_path / "2016" / "thumbs.db").write_bytes(b"\0" * 10)
    result = catalog(tmp_path)
    assert result.rejected == []
    relatives = ("2016/01/19/A.JPG", "2016/01/b.jpeg", "c_20160119_190000.png")
    assert result.frame["path"].tolist() == [str((tmp_path / relative).resolve())
                                             for relative in relatives]
    assert result.frame["captured_at"].tolist() == [
        JAN_19_17H_CST_UTC + pd.Timedelta(hours=h) for h in (0, 1, 2)]
    assert result.frame["time_source"].tolist() == ["exif", "exif", "filename"]
    assert "2 files that are not .jpg, .jpeg or .png ignored" in result.notes


def test_empty_directory(tmp_path):
    """An empty directory gives an empty catalogue with the canonical columns."""
    result = catalog(tmp_path)
    assert result.frame.empty and list(result.frame.columns) == COLUMNS["photos"]


def test_not_a_directory_refused(tmp_path):
    """A file given as root is a FormatError."""
    with pytest.raises(FormatError, match="not a directory"):
        catalog(save_png(tmp_path / "20160119_170000.png"))


@pytest.mark.parametrize("layout, expected", [
    ({"deep/er/x.JPEG": b"x"}, True),
    ({"a.png": b"x"}, True),
    ({"notes.txt": b"x", "sub/data.csv": b"x"}, False),
    ({}, False),
])
def test_sniff_frames(tmp_path, layout, expected):
    """A directory is frames when it holds an image file anywhere below it."""
    for relative, data in layout.items():
        path = tmp_path / "root" / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    (tmp_path / "root").mkdir(exist_ok=True)
    assert sniff_frames(tmp_path / "root") is expected


def test_sniff_frames_refuses_a_file(tmp_path):
    """An image file itself is not a frames directory."""
    assert not sniff_frames(save_png(tmp_path / "a.png"))
