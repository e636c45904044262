"""Tests of corrugation.pipeline.sites."""

import pytest

from corrugation.pipeline import sites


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
    """Invalid TOML is reported with the file's path."""
    (tmp_path / "sites").mkdir()
    (tmp_path / "sites" / "x.toml").write_text("id = \n")
    with pytest.raises(ValueError, match="x.toml"):
        sites.list_sites(tmp_path)
