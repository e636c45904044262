"""Tests of corrugation.pipeline.night: drop folders, the run lock, the run stamp."""

import datetime

import pytest

from corrugation.pipeline import inputs
from corrugation.pipeline import night

SITE = "sapporo-tollgate"


def test_files_in_skips_links_out_of_the_drop_folder_and_hidden_files(tmp_path):
    """A link leading outside the drop folder is skipped with a note; hidden files wait."""
    outside = tmp_path / "secret.csv"
    outside.write_text("x")
    drop = tmp_path / "drop"
    (drop / "sub").mkdir(parents=True)
    (drop / "a.csv").write_text("a")
    (drop / "sub" / "b.csv").write_text("b")
    (drop / ".partial.csv").write_text("c")
    (drop / "link.csv").symlink_to(outside)
    (drop / "linked-folder").symlink_to(tmp_path)
    (drop / "inside-link.csv").symlink_to(drop / "a.csv")
    files, notes = night.files_in(drop)
    assert [p.name for p in files] == ["a.csv", "inside-link.csv", "b.csv"]
    assert any("link.csv" in n for n in notes) and any("linked-folder" in n for n in notes)


def test_the_nominal_run_time_is_two_the_next_local_morning():
    """A date's night runs at 02:00 local the day after: the stamp of its results."""
    stamp = night.nominal_run_time(datetime.date(2026, 1, 15), "Asia/Tokyo")
    assert stamp.isoformat() == "2026-01-16T02:00:00+09:00"


def test_the_lock_is_released_after_the_run(tmp_path):
    """Once a run releases the site-date's lock, the next run takes it."""
    day = datetime.date(2026, 1, 15)
    with night.night_lock(tmp_path, SITE, day):
        pass
    with night.night_lock(tmp_path, SITE, day) as path:
        assert path.read_text().strip().isdigit()


def test_a_second_holder_of_the_lock_is_refused(tmp_path):
    """While one run holds a site-date's lock, a second is refused with a clear message."""
    day = datetime.date(2026, 1, 15)
    with night.night_lock(tmp_path, SITE, day):
        with pytest.raises(night.NightBusy, match="already running"):
            with night.night_lock(tmp_path, SITE, day):
                pass


def test_a_camera_filed_by_day_is_read_from_the_day_folder(tmp_path):
    """Frames in a YYYY-MM-DD folder are that day's; a flat camera folder is read whole."""
    day = datetime.date(2026, 1, 15)
    assert night.camera_day_folder(tmp_path, day) == tmp_path
    (tmp_path / "2026-01-15").mkdir()
    assert night.camera_day_folder(tmp_path, day) == tmp_path / "2026-01-15"


def test_inside_resolves_links(tmp_path):
    """A link is inside a folder only when what it leads to is."""
    (tmp_path / "drop").mkdir()
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "drop" / "out").symlink_to(tmp_path / "elsewhere")
    (tmp_path / "drop" / "in").symlink_to(tmp_path / "drop")
    assert not inputs.inside(tmp_path / "drop" / "out", tmp_path / "drop")
    assert inputs.inside(tmp_path / "drop" / "in", tmp_path / "drop")
