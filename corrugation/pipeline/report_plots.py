"""The figures of the corrugation-risk reports (:mod:`corrugation.pipeline.report`).

Each function draws one figure with matplotlib (Agg) and returns it as an SVG data
URI, for an ``<img>`` of a self-contained page. The SVG is reproducible: element
ids come from a fixed hash salt and no date is written, so the same data give the
same bytes. Thresholds drawn (snow depth, temperature band, traffic levels) are the
site's, from its ``[thresholds]``.
"""

import base64
import datetime
import io

import matplotlib

matplotlib.use("Agg")

import matplotlib.dates as mdates  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from corrugation.pipeline import qc  # noqa: E402

#: What the page says where a step has not produced its result.
NOT_COMPUTED = "not computed"
#: Fixed salt of the SVG element ids: without it matplotlib draws them at random.
SVG_HASH_SALT = "corrugation-report"
#: Colours of the risk levels of ``risk_daily`` (none, low, moderate, high) and of
#: the conditions engine's severities (watch, warning).
LEVEL_COLOURS = {"none": "#2e7d32", "low": "#9e9d24", "moderate": "#ef6c00",
                 "high": "#c62828", "watch": "#ef6c00", "warning": "#c62828",
                 NOT_COMPUTED: "#757575"}
#: Line colours of the cameras, in the order of their ids.
CAMERA_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def day_window(site, day):
    """The local day as UTC instants ``(start, end)``, midnight to midnight."""
    start = pd.Timestamp(day).tz_localize(site.zone)
    end = pd.Timestamp(day + datetime.timedelta(days=1)).tz_localize(site.zone)
    return start.tz_convert("UTC"), end.tz_convert("UTC")


#: Settings of every figure: fixed SVG ids (matplotlib draws them at random
#: otherwise), text as text (small files; the page's fonts draw it), and labels
#: taken literally (a camera id with "$" is not mathtext).
FIGURE_STYLE = {"svg.hashsalt": SVG_HASH_SALT, "svg.fonttype": "none",
                "text.parse_math": False}


def _svg_data_uri(fig):
    """The figure as a reproducible SVG data URI (no date in it); closes it."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="svg", metadata={"Date": None})
    plt.close(fig)
    return "data:image/svg+xml;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def _figure(rows, height_per_row, width=9.0):
    """Stacked panels sharing the x axis."""
    return plt.subplots(rows, 1, figsize=(width, height_per_row * rows), sharex=True,
                        squeeze=False, layout="constrained")


def local_times(instants, zone):
    """UTC instants as naive local times: matplotlib's axis shows them as given."""
    return pd.DatetimeIndex(instants, tz="UTC").tz_convert(zone).tz_localize(None)


def _no_data(ax, text):
    """Say in the panel's middle what data it lacks."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center",
            color="0.45", fontsize=9)


@matplotlib.rc_context(FIGURE_STYLE)
def timeline_figure(data, site, day):
    """The day's timeline, like the paper's Figs. 3-5, as an SVG data URI.

    Panels sharing the local time axis: snow depth (line, with the site's minimum
    depth) and fresh snow per hour (bars); air temperature with the site's band
    shaded; vehicles per hour with the onset and strong levels; the smoothed ripple
    score of each camera (raw scores as dots) with its onset and growth stop. The
    hours meeting every condition (``daily_conditions.qualifying_hours``) are shaded
    across all panels. Values QC-flagged for their element are drawn as red
    crosses: shown, but not used by the conditions engine.

    Parameters
    ----------
    data : dict
        As :func:`corrugation.pipeline.report.read_day`.
    site : sites.Site
        The site: its zone and ``thresholds``.
    day : datetime.date
        The local date.

    Returns
    -------
    str
        ``data:image/svg+xml;base64,...``.
    """
    t = site.thresholds
    zone = site.zone
    start, end = (local_times([i], zone)[0] for i in day_window(site, day))
    fig, axes = _figure(4, 1.7)
    axes = axes[:, 0]
    hour = pd.Timedelta(hours=1)
    weather, traffic = data["weather"], data["traffic"]

    depth_ax, temp_ax, traffic_ax, ripple_ax = axes
    if len(weather):
        at = local_times(weather["observed_at"], zone)
        for ax, column, colour, level in (
                (depth_ax, "snow_depth_cm", "tab:blue", (t["snow_depth_min_cm"],)),
                (temp_ax, "air_temp_c", "tab:red",
                 (t["air_temp_min_c"], t["air_temp_max_c"]))):
            bad = np.array([qc.flagged(f, column) for f in weather["qc_flags"]], bool)
            values = weather[column].to_numpy(float)
            clean = np.where(bad, np.nan, values)
            ax.plot(at, clean, color=colour, lw=1.4, marker=".", ms=4)
            if bad.any() and np.isfinite(values[bad]).any():
                # A flagged value is often absurd (45 degC): the axis keeps to the
                # clean values and the threshold, and the flagged ones sit at its edge.
                shown = np.concatenate([clean[np.isfinite(clean)], level])
                pad = max(1.0, 0.1 * (shown.max() - shown.min()))
                low, high = shown.min() - pad, shown.max() + pad
                ax.set_ylim(low, high)
                ax.plot(at[bad], np.clip(values[bad], low, high), "x", color="red", ms=6,
                        clip_on=False, label="QC-flagged (at the edge if off scale)")
        snowfall = weather["snowfall_cm"].to_numpy(float)
        if np.isfinite(snowfall).any():
            fresh_ax = depth_ax.twinx()
            # A weather hour is the hour ending at observed_at: the bar spans it.
            fresh_ax.bar(at - hour / 2, snowfall, width=1 / 24, color="tab:cyan",
                         alpha=0.6)
            fresh_ax.set_ylabel("fresh snow\n[cm/h]", fontsize=8)
            fresh_ax.tick_params(labelsize=8)
            fresh_ax.set_ylim(0, max(1.0, np.nanmax(snowfall) * 1.3))
    else:
        _no_data(depth_ax, "no snow depth")
        _no_data(temp_ax, "no air temperature")
    depth_ax.axhline(t["snow_depth_min_cm"], color="tab:blue", ls=":", lw=1,
                     label=f"{t['snow_depth_min_cm']:g} cm")
    depth_ax.set_ylabel("snow depth\n[cm]", fontsize=8)
    depth_ax.legend(loc="upper left", fontsize=7)
    temp_ax.axhspan(t["air_temp_min_c"], t["air_temp_max_c"], color="tab:orange",
                    alpha=0.25, label=f"{t['air_temp_min_c']:g} to {t['air_temp_max_c']:g} °C")
    temp_ax.set_ylabel("air temp.\n[°C]", fontsize=8)
    temp_ax.legend(loc="upper left", fontsize=7)

    if len(traffic):
        begins = local_times(traffic["hour_start"], zone)
        bad = np.array([qc.flagged(f, "vehicles") for f in traffic["qc_flags"]], bool)
        vehicles = traffic["vehicles"].to_numpy(float)
        traffic_ax.bar(begins[~bad] + hour / 2, vehicles[~bad], width=1 / 24,
                       color="0.55", alpha=0.8)
        if bad.any():
            traffic_ax.bar(begins[bad] + hour / 2, vehicles[bad], width=1 / 24,
                           color="mistyrose", edgecolor="red", hatch="///", lw=0.5,
                           label="QC-flagged (not used)")
    else:
        _no_data(traffic_ax, "no traffic counts")
    traffic_ax.axhline(t["traffic_onset_vehicles_per_h"], color="tab:orange", lw=1,
                       ls="--", label=f"onset {t['traffic_onset_vehicles_per_h']:g}/h")
    traffic_ax.axhline(t["traffic_strong_vehicles_per_h"], color="tab:red", lw=1,
                       ls="--", label=f"strong {t['traffic_strong_vehicles_per_h']:g}/h")
    traffic_ax.set_ylim(0, max(traffic_ax.get_ylim()[1],
                               1.15 * t["traffic_strong_vehicles_per_h"]))
    traffic_ax.set_ylabel("traffic\n[vehicles/h]", fontsize=8)
    traffic_ax.legend(loc="upper left", fontsize=7)

    _ripple_panel(ripple_ax, data, zone)

    qualifying = data["conditions"]["qualifying_hours"] if data["conditions"] else []
    for ending in local_times([pd.Timestamp(h, tz="UTC") for h in qualifying], zone):
        for ax in axes:
            ax.axvspan(ending - hour, ending, color="gold", alpha=0.25, lw=0)
    for ax in axes:
        ax.grid(True, axis="x", color="0.9")
        ax.tick_params(labelsize=8)
    ripple_ax.set_xlim(start, end)
    ripple_ax.xaxis.set_major_locator(mdates.HourLocator(byhour=range(0, 24, 3)))
    ripple_ax.xaxis.set_major_formatter(mdates.DateFormatter("%H:%M"))
    ripple_ax.set_xlabel(f"local time ({site.timezone}); shaded: hours meeting every "
                         "condition", fontsize=8)
    return _svg_data_uri(fig)


def _ripple_panel(ax, data, zone):
    """Smoothed ripple score per camera, with the presence threshold and onsets."""
    frames, days = data["frames"], data["ripple_days"]
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("ripple score\n[0-1]", fontsize=8)
    usable = frames[frames["frame_ok"].astype(bool)] if len(frames) else frames
    if not len(usable):
        _no_data(ax, "no usable camera frames")
        return
    cameras = sorted(set(usable["camera_id"]))
    for i, camera in enumerate(cameras):
        colour = CAMERA_COLOURS[i % len(CAMERA_COLOURS)]
        mine = usable[usable["camera_id"] == camera]
        at = local_times(mine["captured_at"], zone)
        ax.plot(at, mine["ripple_score"], ".", color=colour, ms=2, alpha=0.4)
        ax.plot(at, mine["score_smooth"], color=colour, lw=1.4, label=camera)
        row = days[days["camera_id"] == camera] if len(days) else days
        for _, day in row.iterrows():
            for column, marker in (("onset_at", "v"), ("growth_stop_at", "s")):
                if pd.notna(day[column]):
                    when = local_times([day[column]], zone)[0]
                    ax.axvline(when, color=colour, lw=0.8, ls=":")
                    ax.plot([when], [1.0], marker, color=colour, ms=6)
    if len(days) and days["presence_threshold"].notna().any():
        ax.axhline(float(days["presence_threshold"].dropna().iloc[0]), color="0.4",
                   lw=0.8, ls="--", label="presence")
    ax.plot([], [], "v", color="0.3", label="onset")
    ax.plot([], [], "s", color="0.3", label="growth stop")
    ax.legend(loc="upper left", fontsize=7, ncol=min(4, len(cameras) + 3))


@matplotlib.rc_context(FIGURE_STYLE)
def growth_figure(growth, hazard_height_m=None, passages_to_hazard=None):
    """Simulated ripple height against passages, with its band and the hazard.

    Parameters
    ----------
    growth : list of dict
        ``risk_daily.growth_json``: ``passage``, ``height_m``, ``low_m``, ``high_m``.
    hazard_height_m : float, optional
        The hazard height [m], drawn as a level.
    passages_to_hazard : float, optional
        Passages until the median reaches it, marked when it does.

    Returns
    -------
    str
        An SVG data URI.
    """
    frame = pd.DataFrame(growth).sort_values("passage")
    fig, axes = _figure(1, 2.6, width=7.0)
    ax = axes[0, 0]
    if {"low_m", "high_m"} <= set(frame):
        ax.fill_between(frame["passage"], frame["low_m"] * 1e3, frame["high_m"] * 1e3,
                        color="tab:blue", alpha=0.2, label="band")
    ax.plot(frame["passage"], frame["height_m"] * 1e3, color="tab:blue", lw=1.5,
            label="predicted height (median)")
    if hazard_height_m is not None:
        ax.axhline(hazard_height_m * 1e3, color="tab:red", ls="--", lw=1,
                   label=f"hazard {hazard_height_m * 1e3:g} mm")
    if passages_to_hazard is not None:
        ax.axvline(passages_to_hazard, color="tab:red", ls=":", lw=1,
                   label="hazard reached")
    ax.set_xlabel("vehicle passages", fontsize=8)
    ax.set_ylabel("ripple height [mm]", fontsize=8)
    ax.tick_params(labelsize=8)
    ax.grid(True, color="0.9")
    ax.legend(loc="upper left", fontsize=7)
    return _svg_data_uri(fig)


@matplotlib.rc_context(FIGURE_STYLE)
def season_figure(season, site):
    """The season at a glance, one point per local date, as an SVG data URI.

    Panels: deepest snow (line, with the site's minimum depth) and fresh snow
    (bars); daily minimum to maximum air temperature (bars) against the site's
    band; vehicles per day; and a strip of the ripple days (filled: ripples seen,
    open: clean road) and the risk level (or, where it was not computed, the
    conditions' severity) of each day.

    Parameters
    ----------
    season : pandas.DataFrame
        As :func:`corrugation.pipeline.report.read_season`.
    site : sites.Site
        The site: its ``thresholds``.

    Returns
    -------
    str
        An SVG data URI.
    """
    t = site.thresholds
    fig, axes = _figure(4, 1.6, width=10.0)
    depth_ax, temp_ax, traffic_ax, status_ax = axes[:, 0]
    days = pd.to_datetime(pd.Series(season.index, dtype=object))
    bar_days = 0.8  # bar width [days]
    depth_ax.plot(days, season["snow_depth_cm"].astype(float), color="tab:blue",
                  marker=".", lw=1.2)
    depth_ax.axhline(t["snow_depth_min_cm"], color="tab:blue", ls=":", lw=1,
                     label=f"{t['snow_depth_min_cm']:g} cm")
    fresh_ax = depth_ax.twinx()
    fresh_ax.bar(days, season["snowfall_cm"].astype(float), width=bar_days,
                 color="tab:cyan", alpha=0.5)
    fresh_ax.set_ylabel("fresh snow\n[cm/day]", fontsize=8)
    fresh_ax.tick_params(labelsize=8)
    depth_ax.set_ylabel("deepest snow\n[cm]", fontsize=8)
    depth_ax.legend(loc="upper left", fontsize=7)

    low = season["air_temp_min_c"].astype(float)
    high = season["air_temp_max_c"].astype(float)
    # A day's range as a line from its minimum to its maximum, which stays visible
    # when the two are equal.
    temp_ax.vlines(days, low, high, color="tab:red", lw=3)
    temp_ax.plot(days, low, "_", color="tab:blue", ms=8)
    temp_ax.plot(days, high, "_", color="tab:red", ms=8)
    temp_ax.axhspan(t["air_temp_min_c"], t["air_temp_max_c"], color="tab:orange",
                    alpha=0.25, label=f"{t['air_temp_min_c']:g} to {t['air_temp_max_c']:g} °C")
    temp_ax.set_ylabel("air temp.\nmin-max [°C]", fontsize=8)
    temp_ax.legend(loc="upper left", fontsize=7)

    traffic_ax.bar(days, season["vehicles"].astype(float), width=bar_days, color="0.55")
    traffic_ax.set_ylabel("traffic\n[vehicles/day]", fontsize=8)

    ripples = season["ripples"]
    seen = ripples.eq(True).to_numpy()
    clean = ripples.eq(False).to_numpy()
    status_ax.plot(days[seen], np.ones(seen.sum()), "o", color="tab:purple", ms=7)
    status_ax.plot(days[clean], np.ones(clean.sum()), "o", mfc="none",
                   color="tab:purple", ms=7)
    level = season["risk_level"].where(season["risk_level"].notna(), season["severity"])
    for when, name in zip(days, level):
        if isinstance(name, str):
            status_ax.plot([when], [0], "s", ms=8,
                           color=LEVEL_COLOURS.get(name, LEVEL_COLOURS[NOT_COMPUTED]))
    status_ax.set_yticks([0, 1], ["risk", "ripples"], fontsize=8)
    status_ax.set_ylim(-0.6, 1.6)
    for ax in axes[:, 0]:
        ax.grid(True, axis="x", color="0.9")
        ax.tick_params(labelsize=8)
    if len(days):
        status_ax.set_xlim(days.min() - pd.Timedelta(days=1),
                           days.max() + pd.Timedelta(days=1))
    span_days = (days.max() - days.min()).days + 1 if len(days) else 1
    status_ax.xaxis.set_major_locator(mdates.DayLocator(interval=max(1, span_days // 12)))
    status_ax.xaxis.set_major_formatter(mdates.DateFormatter("%m-%d"))
    status_ax.set_xlabel("local date; risk: green none, olive low, orange moderate or "
                         "watch, red high or warning", fontsize=8)
    return _svg_data_uri(fig)


