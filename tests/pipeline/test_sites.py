"""Tests of corrugation.pipeline.sites."""

import dataclasses
import pathlib

import pytest

from corrugation import errors
from corrugation.pipeline import sites
from corrugation.pipeline.vision.calibration import CameraCalibration


def test_shipped_site_is_the_field_study(tmp_path):
    """The Sapporo toll-gate site ships with the paper's thresholds."""
    site = sites.get_site(tmp_path, "sapporo-tollgate")
    assert site.timezone == "Asia/Tokyo"
    assert "札幌" in site.station_names and len(site.cameras) == 2
    assert site.thresholds["snow_depth_min_cm"] == 55.0
    assert (site.thresholds["air_temp_min_c"], site.thresholds["air_temp_max_c"]) == (-2.0, 0.0)


def test_add_site_writes_defaults_that_load_back(tmp_path):
    """sites add creates a TOML file with the default thresholds."""
    site = sites.add_site(tmp_path, "oslo-ring3", "Europe/Oslo", name="Ring 3")
    assert (tmp_path / "sites" / "oslo-ring3.toml").is_file()
    assert sites.get_site(tmp_path, "oslo-ring3") == site
    assert site.thresholds == sites.DEFAULT_THRESHOLDS and site.name == "Ring 3"


@pytest.mark.parametrize("site_id, zone, message", [
    ("ok-site", "Mars/Olympus", "unknown time zone"),
    ("Bad Id", "Asia/Tokyo", "site id"),
    ("sapporo-tollgate", "Asia/Tokyo", "exists already"),
])
def test_add_site_refuses_bad_input(tmp_path, site_id, zone, message):
    """Bad zones, ids and clashes are refused with a reason."""
    with pytest.raises(ValueError, match=message):
        sites.add_site(tmp_path, site_id, zone)


def test_unknown_site_lists_the_known(tmp_path):
    """Asking for a missing site names the known ones and how to add it."""
    with pytest.raises(ValueError, match="sapporo-tollgate.*sites add nowhere"):
        sites.get_site(tmp_path, "nowhere")


def test_user_site_overrides_shipped(tmp_path):
    """A user's file with a shipped id takes precedence."""
    (tmp_path / "sites").mkdir()
    (tmp_path / "sites" / "mine.toml").write_text(
        'id = "sapporo-tollgate"\ntimezone = "UTC"\n')
    assert sites.get_site(tmp_path, "sapporo-tollgate").timezone == "UTC"


def test_broken_site_file_names_the_file(tmp_path):
    """Invalid TOML is reported with the file's path: skipped with a warning by the
    listing (the other sites go on), an error when that site is asked for."""
    (tmp_path / "sites").mkdir()
    (tmp_path / "sites" / "x.toml").write_text("id = \n")
    with pytest.warns(errors.CorrugationWarning, match="x.toml"):
        assert "sapporo-tollgate" in sites.list_sites(tmp_path)
    with pytest.warns(errors.CorrugationWarning):
        with pytest.raises(ValueError, match="site 'x' cannot be read: .*x.toml"):
            sites.get_site(tmp_path, "x")


#: The default synthetic scene's camera (as in the sites module docstring).
CALIBRATION_TOML = """
[[cameras]]
id = "cam"

[cameras.calibration]
image_size_px = [1280, 960]
image_points_px = [[379.4, 470.9], [899.6, 470.9], [753.1, 296.7], [525.9, 296.7]]
road_points_m = [[-3.5, 14.4], [3.5, 14.4], [3.5, 34.4], [-3.5, 34.4]]
road_polygon_px = [[0.0, 921.9], [550.8, 267.1], [728.2, 267.1], [1279.0, 921.9]]
travel_direction = [0.0, 1.0]
"""
CALIBRATION = CameraCalibration(
    image_points_px=[[379.4, 470.9], [899.6, 470.9], [753.1, 296.7], [525.9, 296.7]],
    road_points_m=[[-3.5, 14.4], [3.5, 14.4], [3.5, 34.4], [-3.5, 34.4]],
    road_polygon_px=[[0.0, 921.9], [550.8, 267.1], [728.2, 267.1], [1279.0, 921.9]],
    travel_direction=[0.0, 1.0], image_size_px=(1280, 960))


def write_user_site(home, body=CALIBRATION_TOML, name="x"):
    """A user site file with a header and ``body``; returns its path."""
    (home / "sites").mkdir(exist_ok=True)
    path = home / "sites" / f"{name}.toml"
    path.write_text(f'# my site\nid = "{name}"\ntimezone = "UTC"\n' + body, encoding="utf-8")
    return path


@pytest.mark.parametrize("extra, message", [
    ("[ripples]\nwavelength_band_m = [1.0, 0.2]\n", "0 < low < high"),
    ("[ripples]\nwavelength_band_m = [0.2]\n", "wavelength_band_m must be"),
    ("[ripples]\nwavelength_band_m = ['a', 'b']\n", "wavelength_band_m must be"),
    ("[ripples]\nband = [0.2, 1.0]\n", "unknown ripples key band"),
    ("ripples = 3\n", "ripples must be a"),
])
def test_a_bad_ripples_table_names_the_file_and_key(tmp_path, extra, message):
    """A malformed [ripples] table fails to load; a good one overrides the default."""
    site = sites.add_site(tmp_path, "road", "Asia/Tokyo")
    assert site.ripples == sites.DEFAULT_RIPPLES
    path = pathlib.Path(site.path)
    text = path.read_text()
    path.write_text(text + extra if extra.startswith("[") else extra + text)
    with pytest.raises(ValueError, match=message):
        sites.load_site(path)
    path.write_text(text + "[ripples]\nwavelength_band_m = [0.3, 0.9]\n")
    assert sites.load_site(path).ripples == {"wavelength_band_m": [0.3, 0.9]}


def test_calibration_is_parsed(tmp_path):
    """A [cameras.calibration] table becomes the camera's CameraCalibration."""
    write_user_site(tmp_path, CALIBRATION_TOML + '\n[[cameras]]\nid = "bare"\n')
    site = sites.get_site(tmp_path, "x")
    assert site.cameras == ("cam", "bare")
    assert set(site.calibrations) == {"cam"}
    assert sites.camera_calibration(site, "cam") == CALIBRATION
    assert sites.get_site(tmp_path, "sapporo-tollgate").calibrations == {}


@pytest.mark.parametrize("old, new, message", [
    ("travel_direction = [0.0, 1.0]\n", "", "missing travel_direction"),
    ("travel_direction", "travel_dir", "unknown key travel_dir"),
    ("[[379.4, 470.9], ", "[", "exactly 4 image points"),
    ("[1280, 960]", "[1280.0, 960.0]", "whole pixels"),
    ("[0.0, 1.0]", '["up", 1.0]', "expected numbers"),
    ("[[0.0, 921.9], ", "[[0.0], ", "unequal length"),
    ("[3.5, 34.4], [-3.5, 34.4]]", "[3.5, 34.4], [3.5, 24.4]]", "one line"),
])
def test_bad_calibration_names_file_and_camera(tmp_path, old, new, message):
    """A broken calibration is a ValueError naming the file, the camera and the fault
    (which the site listing gives as its warning)."""
    assert old in CALIBRATION_TOML
    path = write_user_site(tmp_path, CALIBRATION_TOML.replace(old, new, 1))
    pattern = rf"x\.toml: camera 'cam': calibration: .*{message}"
    with pytest.raises(ValueError, match=pattern):
        sites.load_site(path)
    with pytest.warns(errors.CorrugationWarning, match=pattern):
        sites.list_sites(tmp_path)


def test_camera_calibration_explains_what_is_missing(tmp_path):
    """Unknown cameras list the known ones; uncalibrated ones say how to calibrate."""
    site = sites.get_site(tmp_path, "sapporo-tollgate")
    with pytest.raises(ValueError, match="no camera 'roof'.*gate-north, gate-south"):
        sites.camera_calibration(site, "roof")
    with pytest.raises(ValueError, match="not calibrated: run corrugation calibrate"
                       " --site sapporo-tollgate --camera gate-north"):
        sites.camera_calibration(site, "gate-north")


def test_write_calibration_round_trip_keeps_comments(tmp_path):
    """write_calibration adds or replaces a camera's calibration; comments stay."""
    path = write_user_site(tmp_path, '\n# the cameras\n[[cameras]]\nid = "cam"  # roof\n')
    site = sites.write_calibration(tmp_path, "x", "cam", CALIBRATION)
    assert site.calibrations["cam"] == CALIBRATION and site.cameras == ("cam",)
    assert site == sites.get_site(tmp_path, "x")
    other = dataclasses.replace(CALIBRATION, travel_direction=(1.0, 0.0))
    site = sites.write_calibration(tmp_path, "x", "new-cam", other)
    assert site.cameras == ("cam", "new-cam")
    assert site.calibrations == {"cam": CALIBRATION, "new-cam": other}
    text = path.read_text(encoding="utf-8")
    assert "# my site" in text and "# the cameras" in text and "# roof" in text
    assert text.count("[cameras.calibration]") == 2
    site = sites.write_calibration(tmp_path, "x", "cam", other)     # replaces
    assert site.calibrations["cam"] == other
    assert path.read_text(encoding="utf-8").count("[cameras.calibration]") == 2


def test_write_calibration_adds_cameras_to_a_site_without(tmp_path):
    """A site with no [[cameras]] gets one, on a site made by sites add."""
    sites.add_site(tmp_path, "plain", "UTC")
    site = sites.write_calibration(tmp_path, "plain", "cam", CALIBRATION)
    assert site.cameras == ("cam",) and site.calibrations["cam"] == CALIBRATION
    assert site.thresholds == sites.DEFAULT_THRESHOLDS


def test_write_calibration_copies_a_shipped_site(tmp_path):
    """A shipped site is copied to the home with its comments; the shipped file stays."""
    shipped = sites.shipped_sites_dir() / "sapporo-tollgate.toml"
    before = shipped.read_bytes()
    site = sites.write_calibration(tmp_path, "sapporo-tollgate", "gate-south", CALIBRATION)
    assert shipped.read_bytes() == before
    copy = tmp_path / "sites" / "sapporo-tollgate.toml"
    assert site.path == str(copy) and sites.get_site(tmp_path, site.id).path == str(copy)
    assert site.cameras == ("gate-north", "gate-south")
    assert set(site.calibrations) == {"gate-south"}
    text = copy.read_text(encoding="utf-8")
    for line in before.decode("utf-8").splitlines():
        assert line in text
    assert site.thresholds == sites.get_site(tmp_path / "elsewhere", site.id).thresholds


@pytest.mark.parametrize("site_id, camera_id, message", [
    ("nowhere", "cam", "unknown site"),
    ("sapporo-tollgate", "../escape", "camera id"),
])
def test_write_calibration_refuses_bad_ids(tmp_path, site_id, camera_id, message):
    """Unknown sites and unsafe new camera ids are refused, nothing written."""
    with pytest.raises(ValueError, match=message):
        sites.write_calibration(tmp_path, site_id, camera_id, CALIBRATION)
    assert not (tmp_path / "sites").exists()


def test_write_thresholds_keeps_comments_and_notes_the_old_value(tmp_path):
    """Only the keys given change; each gets the note and its old value; the
    file's other comments and values stay."""
    site = sites.add_site(tmp_path, "plain", "UTC")
    before = pathlib.Path(site.path).read_text(encoding="utf-8")
    site = sites.write_thresholds(tmp_path, "plain", {"air_temp_min_c": -1.2},
                                  "calibrated 2026-12-14")
    assert site.thresholds == sites.DEFAULT_THRESHOLDS | {"air_temp_min_c": -1.2}
    text = pathlib.Path(site.path).read_text(encoding="utf-8")
    assert "air_temp_min_c = -1.2 # calibrated 2026-12-14; was -2.0" in text
    for line in before.splitlines():
        if not line.startswith("air_temp_min_c"):
            assert line in text


def test_write_thresholds_copies_a_shipped_site_and_refuses_unknown_keys(tmp_path):
    """A shipped site is copied first (the shipped file stays); unknown keys are
    refused before anything is written."""
    with pytest.raises(ValueError, match="unknown threshold snow_cm"):
        sites.write_thresholds(tmp_path, "sapporo-tollgate", {"snow_cm": 1.0}, "x")
    assert not (tmp_path / "sites").exists()
    shipped = sites.shipped_sites_dir() / "sapporo-tollgate.toml"
    before = shipped.read_bytes()
    site = sites.write_thresholds(tmp_path, "sapporo-tollgate",
                                  {"snow_depth_min_cm": 60.0}, "x")
    assert shipped.read_bytes() == before
    assert site.path == str(tmp_path / "sites" / "sapporo-tollgate.toml")
    assert site.thresholds["snow_depth_min_cm"] == 60.0
    assert "made by corrugation calibrate-conditions" in pathlib.Path(site.path).read_text()


@pytest.mark.parametrize("edit, message", [
    (("snow_depth_min_cm =", "snow_depth_mim_cm ="), "unknown threshold snow_depth_mim_cm"),
    (("air_temp_max_c = 0.0", "air_temp_max_c = 'zero'"), "thresholds.air_temp_max_c must be"),
])
def test_a_misspelt_or_bad_threshold_is_refused_by_name(tmp_path, edit, message):
    """[thresholds] refuses an unknown key (a typo is not ignored) and a non-number."""
    path = pathlib.Path(sites.add_site(tmp_path, "road", "Asia/Tokyo").path)
    text = path.read_text()
    assert edit[0] in text
    path.write_text(text.replace(edit[0], edit[1]))
    with pytest.raises(ValueError, match=message):
        sites.load_site(path)


@pytest.mark.parametrize("table, message", [
    ('[drop]\nweather = "w"\nfolder = "x"\n', "unknown drop key folder"),
    ('[drop]\nweather = 3\n', "drop.weather must be a folder"),
    ('[drop.cameras]\nnorth = "n"\n', "names camera north, not among"),
])
def test_a_bad_drop_table_is_refused(tmp_path, table, message):
    """[drop] takes weather, traffic and the site's own cameras' folders only."""
    path = pathlib.Path(sites.add_site(tmp_path, "road", "Asia/Tokyo").path)
    path.write_text(path.read_text() + table)
    with pytest.raises(ValueError, match=message):
        sites.load_site(path)


def test_the_drop_table_is_part_of_the_site(tmp_path):
    """A good [drop] table is read once, with the site, into Site.drop."""
    path = pathlib.Path(sites.add_site(tmp_path, "road", "Asia/Tokyo").path)
    path.write_text(path.read_text() + '[drop]\nweather = "in/weather"\n')
    assert sites.load_site(path).drop == {"weather": "in/weather"}
