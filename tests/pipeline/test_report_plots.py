"""Tests of corrugation.pipeline.report_plots: the report's day window and SVG figures."""

import base64
import datetime
import re
import xml.etree.ElementTree as ET
import zoneinfo

import numpy as np
import pandas as pd
import pytest

from corrugation.pipeline import report_plots, sites

SVG = "{http://www.w3.org/2000/svg}"
DAY = datetime.date(2026, 1, 15)


def site_in(timezone="Asia/Tokyo", **thresholds):
    """A site in ``timezone`` with the default thresholds, some replaced."""
    return sites.Site(id="test-site", name="Test", timezone=timezone,
                      thresholds=dict(sites.DEFAULT_THRESHOLDS) | thresholds)


def svg_root(uri):
    """The figure's SVG document, checked to be an SVG data URI."""
    prefix = "data:image/svg+xml;base64,"
    assert uri.startswith(prefix)
    text = base64.b64decode(uri[len(prefix):], validate=True).decode("utf-8")
    root = ET.fromstring(text)
    assert root.tag == f"{SVG}svg"
    return root


def texts(element):
    """Every text drawn under ``element``."""
    return ["".join(t.itertext()) for t in element.iter(f"{SVG}text")]


def axes(root, number):
    """The ``<g id="axes_N">`` group (panels in the order they were made)."""
    found = [g for g in root.iter(f"{SVG}g") if g.get("id") == f"axes_{number}"]
    assert len(found) == 1
    return found[0]


def numbers(element):
    """The tick labels under ``element`` that are numbers."""
    values = []
    for text in texts(element):
        try:
            values.append(float(text.replace("\u2212", "-")))
        except ValueError:
            pass
    return values


def styled(element, tag, start, *, legend=False):
    """Count of ``tag`` elements under ``element`` whose style starts with ``start``,
    legends left out unless ``legend``."""
    def walk(node, in_legend):
        for child in node:
            inside = in_legend or (child.get("id") or "").startswith("legend_")
            if child.tag == f"{SVG}{tag}" and (child.get("style") or "").startswith(start):
                if legend or not inside:
                    yield child
            yield from walk(child, inside)
    return sum(1 for _ in walk(element, False))


def day_data(site, *, hours=24, weather=True, traffic=True, frames=None, qualifying=()):
    """A read_day-shaped dict of one local day: clean hourly weather and traffic."""
    start, _ = report_plots.day_window(site, DAY)
    ending = pd.date_range(start + pd.Timedelta(hours=1), periods=hours, freq="h")
    weather_rows = pd.DataFrame({
        "observed_at": ending, "air_temp_c": np.linspace(-3.0, 0.0, hours),
        "snow_depth_cm": np.linspace(30.0, 34.0, hours), "snowfall_cm": 0.5,
        "qc_flags": [[] for _ in ending]}) if weather else pd.DataFrame()
    traffic_rows = pd.DataFrame({
        "hour_start": ending - pd.Timedelta(hours=1), "vehicles": 100.0,
        "qc_flags": [[] for _ in ending]}) if traffic else pd.DataFrame()
    return {"weather": weather_rows, "traffic": traffic_rows,
            "frames": frames if frames is not None else pd.DataFrame(),
            "ripple_days": pd.DataFrame(),
            "conditions": {"qualifying_hours": list(qualifying)} if qualifying else None}


# ------------------------------------------------------------------ day window


@pytest.mark.parametrize("timezone, day, hours", [
    ("Asia/Tokyo", datetime.date(2026, 1, 15), 24),          # no DST
    ("UTC", datetime.date(2024, 2, 29), 24),                 # a leap day
    ("America/Chicago", datetime.date(2024, 3, 10), 23),     # spring forward
    ("America/Chicago", datetime.date(2024, 11, 3), 25),     # fall back
    ("Europe/London", datetime.date(2024, 10, 27), 25),
    ("Australia/Lord_Howe", datetime.date(2024, 4, 7), 24.5),  # a half-hour shift
])
def test_day_window_is_the_sites_local_day(timezone, day, hours):
    """(start, end) are local midnight to midnight in UTC, DST days included."""
    zone = zoneinfo.ZoneInfo(timezone)
    start, end = report_plots.day_window(site_in(timezone), day)
    midnight = datetime.datetime.combine(day, datetime.time(0), tzinfo=zone)
    assert start == pd.Timestamp(midnight.astimezone(datetime.timezone.utc))
    assert str(start.tz) == "UTC" and str(end.tz) == "UTC"
    assert (end - start) == pd.Timedelta(hours=hours)
    assert end.tz_convert(timezone).date() == day + datetime.timedelta(days=1)
    assert end.tz_convert(timezone).time() == datetime.time(0)


@pytest.mark.parametrize("timezone", ["Asia/Tokyo", "America/Chicago", "Pacific/Chatham"])
def test_local_times_are_naive_wall_clock_times(timezone):
    """UTC instants become the site's wall-clock times, without a zone."""
    instants = pd.date_range("2024-03-09T00:00Z", periods=72, freq="h")
    local = report_plots.local_times(instants, timezone)
    assert local.tz is None
    expected = [i.to_pydatetime().astimezone(zoneinfo.ZoneInfo(timezone)).replace(tzinfo=None)
                for i in instants]
    assert list(local.to_pydatetime()) == expected


def test_local_times_of_the_repeated_hour_coincide():
    """The two UTC hours of a fall-back night show as the same local 01:00."""
    local = report_plots.local_times(
        pd.to_datetime(["2024-11-03T06:00Z", "2024-11-03T07:00Z"]), "America/Chicago")
    assert local[0] == local[1] == pd.Timestamp("2024-11-03T01:00")


# ------------------------------------------------------------------ timeline


def test_timeline_is_an_svg_with_its_labels_and_the_sites_thresholds():
    """The panels' labels, the time zone, and the site's own threshold values."""
    site = site_in(snow_depth_min_cm=12.5, traffic_onset_vehicles_per_h=33.0)
    drawn = texts(svg_root(report_plots.timeline_figure(day_data(site), site, DAY)))
    for label in ("snow depth", "[cm]", "air temp.", "[°C]", "traffic", "[vehicles/h]",
                  "ripple score", "fresh snow", "[cm/h]", "12.5 cm", "onset 33/h"):
        assert label in drawn
    assert any(t.startswith("local time (Asia/Tokyo)") for t in drawn)
    assert not any(t.startswith("no ") and t != "no usable camera frames" for t in drawn)


def test_an_empty_day_says_what_each_panel_lacks():
    """No weather, traffic or frames: each panel says so instead of drawing data."""
    site = site_in()
    data = day_data(site, weather=False, traffic=False)
    drawn = texts(svg_root(report_plots.timeline_figure(data, site, DAY)))
    for text in ("no snow depth", "no air temperature", "no traffic counts",
                 "no usable camera frames"):
        assert text in drawn
    assert "fresh snow" not in drawn


@pytest.mark.parametrize("flagged, off_scale", [(True, True), (False, True), (True, False)])
def test_a_flagged_temperature_does_not_stretch_its_axis(flagged, off_scale):
    """A QC-flagged 45 °C is drawn as a cross at the axis edge, the axis kept to the
    clean values (-3 to 0 °C) and the band; the same value unflagged is data, and
    the axis stretches far above them towards it."""
    site = site_in()
    data = day_data(site)
    data["weather"].loc[5, "air_temp_c"] = 45.0 if off_scale else -1.0
    if flagged:
        data["weather"].at[5, "qc_flags"] = ["range:air_temp_c"]
    root = svg_root(report_plots.timeline_figure(data, site, DAY))
    temperature = axes(root, 2)
    assert ("QC-flagged (at the edge if off scale)" in texts(temperature)) == flagged
    stretched = max(numbers(temperature)) > 10.0
    assert stretched == (off_scale and not flagged)


@pytest.mark.parametrize("flags", [None, np.nan, ["range:snow_depth_cm"]])
def test_rows_without_a_temperature_flag_draw_as_clean(flags):
    """qc_flags None or NaN (a row read without flags), or a flag of another
    element, leave the temperature unflagged."""
    site = site_in()
    data = day_data(site)
    data["weather"]["qc_flags"] = [flags] * len(data["weather"])
    root = svg_root(report_plots.timeline_figure(data, site, DAY))
    assert "QC-flagged (at the edge if off scale)" not in texts(axes(root, 2))


@pytest.mark.parametrize("flagged_hours", [(), (3,), (0, 7, 23)])
def test_flagged_traffic_hours_are_hatched_not_drawn_as_counts(flagged_hours):
    """Each clean hour is a grey bar; each flagged hour a hatched bar only, with
    its legend entry when there is one."""
    site = site_in()
    data = day_data(site)
    for hour in flagged_hours:
        data["traffic"].at[hour, "qc_flags"] = ["range:vehicles"]
    root = svg_root(report_plots.timeline_figure(data, site, DAY))
    traffic = axes(root, 3)
    assert styled(traffic, "path", "fill: #8c8c8c") == 24 - len(flagged_hours)
    assert styled(traffic, "path", "fill: url(#") == len(flagged_hours)
    assert ("QC-flagged (not used)" in texts(traffic)) == bool(flagged_hours)


def test_no_fresh_snow_axis_without_any_snowfall_value():
    """All-NaN snowfall draws no fresh-snow axis; the depth is still drawn."""
    site = site_in()
    data = day_data(site)
    data["weather"]["snowfall_cm"] = np.nan
    drawn = texts(svg_root(report_plots.timeline_figure(data, site, DAY)))
    assert "fresh snow" not in drawn and "no snow depth" not in drawn


@pytest.mark.parametrize("hours", [0, 1, 5])
def test_qualifying_hours_are_shaded_in_every_panel(hours):
    """Each hour meeting every condition is one gold band in each of the 4 panels."""
    site = site_in()
    start, _ = report_plots.day_window(site, DAY)
    qualifying = [(start + pd.Timedelta(hours=10 + h)).isoformat() for h in range(hours)]
    root = svg_root(report_plots.timeline_figure(day_data(site, qualifying=qualifying),
                                                 site, DAY))
    for number in (1, 2, 3, 4):
        assert styled(axes(root, number), "path", "fill: #ffd700") == hours


def test_camera_panel_lines_and_literal_ids():
    """Usable frames draw one line per camera, named literally (a '$' is no maths);
    unusable frames alone say there are none."""
    site = site_in()
    start, _ = report_plots.day_window(site, DAY)
    at = pd.date_range(start + pd.Timedelta(hours=9), periods=6, freq="30min")
    frames = pd.DataFrame({"camera_id": ["cam$1$"] * 6 + ["north"] * 6,
                           "captured_at": list(at) * 2, "frame_ok": True,
                           "ripple_score": 0.3, "score_smooth": 0.3})
    drawn = texts(svg_root(report_plots.timeline_figure(
        day_data(site, frames=frames), site, DAY)))
    assert "cam$1$" in drawn and "north" in drawn
    assert "no usable camera frames" not in drawn
    frames["frame_ok"] = False
    drawn = texts(svg_root(report_plots.timeline_figure(
        day_data(site, frames=frames), site, DAY)))
    assert "no usable camera frames" in drawn and "north" not in drawn


def test_figures_are_reproducible_by_their_hash_salt(monkeypatch):
    """The same day twice gives the same bytes, with no date in them; without the
    fixed salt matplotlib's ids differ (so the check can fail)."""
    site = site_in()
    data = day_data(site)
    first = report_plots.timeline_figure(data, site, DAY)
    assert report_plots.timeline_figure(data, site, DAY) == first
    assert b"<dc:date>" not in base64.b64decode(first.split(",", 1)[1])
    assert report_plots.FIGURE_STYLE["svg.hashsalt"] == report_plots.SVG_HASH_SALT
    monkeypatch.setitem(report_plots.FIGURE_STYLE, "svg.hashsalt", None)
    assert report_plots.timeline_figure(data, site, DAY) != report_plots.timeline_figure(
        data, site, DAY)


# ------------------------------------------------------------------ growth, season


GROWTH = [{"passage": p, "height_m": 1e-4 * p, "low_m": 0.8e-4 * p, "high_m": 1.2e-4 * p}
          for p in (500, 0, 1000, 1500)]


@pytest.mark.parametrize("hazard_m, reached", [(None, None), (0.1, None), (0.1, 1000.0)])
def test_growth_figure_labels_and_hazard(hazard_m, reached):
    """Axis labels and the band always; the hazard level and its passage only when given."""
    drawn = texts(svg_root(report_plots.growth_figure(GROWTH, hazard_m, reached)))
    assert {"vehicle passages", "ripple height [mm]", "band",
            "predicted height (median)"} <= set(drawn)
    assert (f"hazard {hazard_m * 1e3:g} mm" in drawn) if hazard_m else not any(
        t.startswith("hazard ") for t in drawn)
    assert ("hazard reached" in drawn) == (reached is not None)


def test_growth_figure_without_a_band():
    """Medians alone (no low_m/high_m) draw the line without a band."""
    median = [{"passage": g["passage"], "height_m": g["height_m"]} for g in GROWTH]
    drawn = texts(svg_root(report_plots.growth_figure(median)))
    assert "predicted height (median)" in drawn and "band" not in drawn


def season(rows):
    """A read_season-shaped frame from (risk_level, severity, ripples) per day."""
    days = [datetime.date(2026, 1, 10) + datetime.timedelta(days=i) for i in range(len(rows))]
    n = len(rows)
    return pd.DataFrame({
        "air_temp_min_c": np.linspace(-5, -2, n), "air_temp_max_c": np.linspace(-1, 1, n),
        "snow_depth_cm": np.linspace(30, 40, n), "snowfall_cm": 1.0,
        "vehicles": 1000.0, "traffic_hours": 24.0,
        "severity": [r[1] for r in rows], "ripples": [r[2] for r in rows],
        "doubtful": False, "risk_level": [r[0] for r in rows]},
        index=pd.Index(days, name="local_date"))


def test_season_figure_is_an_svg_with_its_labels():
    """The season's panels are labelled, with the site's thresholds."""
    site = site_in(snow_depth_min_cm=7.0)
    drawn = texts(svg_root(report_plots.season_figure(
        season([("low", "watch", True)] * 3), site)))
    for label in ("deepest snow", "[cm]", "air temp.", "min-max [°C]", "traffic",
                  "[vehicles/day]", "risk", "ripples", "fresh snow", "[cm/day]", "7 cm"):
        assert label in drawn


@pytest.mark.parametrize("risk, severity, shown", [
    ("high", np.nan, "high"), ("low", "warning", "low"), (np.nan, "watch", "watch"),
    (np.nan, "warning", "warning"), ("none", np.nan, "none"), (np.nan, np.nan, None),
])
def test_season_status_strip_shows_risk_else_severity(risk, severity, shown):
    """A day's square is its risk level's colour, else its conditions' severity's;
    a day with neither has no square."""
    root = svg_root(report_plots.season_figure(season([(risk, severity, True)]), site_in()))
    status = axes(root, 4)
    for level, colour in report_plots.LEVEL_COLOURS.items():
        count = styled(status, "use", f"fill: {colour}")
        assert count == (1 if shown is not None and colour == report_plots.LEVEL_COLOURS[
            shown] else 0), level


def test_season_ripple_days_are_filled_clean_days_open():
    """Ripples seen: a filled dot; a clean road: an open one; unknown: none."""
    rows = [(np.nan, np.nan, r) for r in (True, True, False, np.nan, True)]
    status = axes(svg_root(report_plots.season_figure(season(rows), site_in())), 4)
    assert styled(status, "use", "fill: #9467bd") == 3
    assert styled(status, "use", "fill-opacity: 0; stroke: #9467bd") == 1
