"""The paper's numerical study (Figs. 12-14), rerun and compared with its numbers.

Zheng et al. ran the lab-track model for natural frequencies between about 1.4 and
5.6 Hz at 9, 12 and 15 rpm and fitted ``n = alpha f^beta`` (eq. 8) at each speed.
:func:`reproduce` reruns that study over several seeds of the initial noise and
checks each qualitative and quantitative claim of the paper; every check records its
measured figures, so a failing claim says by how much.

Two branches. Each impact of the attachment normally builds one crest. In narrow
frequency windows where the bounce count per revolution falls between two whole
numbers, the model instead settles into 2m + 1 crests for m impacts, two crests per
bounce (``ripples_per_impact`` near 2). Eq. (8) describes the one-crest branch, so
the fits and the speed ordering are evaluated on it; points of the other branch are
listed, and the all-point fits are reported beside (docs/MODEL.md, "Two branches").
"""

import dataclasses
import statistics

import numpy as np

from corrugation.model.parameters import TrackParameters
from corrugation.model.powerlaw import PAPER_FITS, fit_power_law, wave_number_power_law
from corrugation.model.sweep import run_sweep, sweep_parameters

#: Natural frequencies of the study [Hz]: Table 2's four and the range of Fig. 14.
FREQUENCIES_HZ = (1.4, 2.0, 2.52, 3.0, 3.56, 4.0, 4.36, 5.03, 5.63)
#: Track speeds of Fig. 14 [rpm].
SPEEDS_RPM = (9.0, 12.0, 15.0)
#: Speeds around the critical speed of eq. (5), 7.4 rpm, at Table 2's 2.52 Hz.
THRESHOLD_SPEEDS_RPM = (6.0, 7.0, 7.4, 7.5, 8.0)
#: Frequencies of Fig. 12 (profiles) at 12 rpm [Hz].
FIG12_FREQUENCIES_HZ = (2.52, 3.56, 4.36, 5.03)
#: Frequencies of Fig. 13 (running spectra) at 12 rpm [Hz].
FIG13_FREQUENCIES_HZ = (2.52, 3.56, 4.36, 5.63)
#: Ripples per impact above which a run is on the two-crest branch [-]: halfway
#: between the one-crest (1) and two-crest (2) branches.
TWO_CREST_RATIO = 1.5


@dataclasses.dataclass
class Reproduction:
    """Outcome of :func:`reproduce`.

    Attributes
    ----------
    points : list of dict
        One per speed and frequency: ``rpm``, ``frequency_hz``, ``wave_number``
        (median over seeds), ``wave_numbers`` (each seed), ``paper_wave_number``,
        ``relative_error``, ``impacts_per_revolution``, ``branch``,
        ``peak_to_peak_m``, ``transient_s``, ``drift_direction``.
    fits : dict
        Eq. (8) fitted on the one-crest branch, by speed (keys "9", "12", "15").
    fits_all_points : dict
        Eq. (8) fitted on every point, by speed.
    paper_fits : dict
        The paper's alpha and beta, by speed.
    threshold : list of dict
        Runs around the critical speed: ``rpm``, ``has_ripples``, ``wave_number``,
        ``peak_to_peak_m``.
    checks : list of dict
        ``name``, ``passed``, ``detail`` for each claim of the paper.
    differences : list of str
        Plain statements of where and why the rerun differs from the paper.
    seeds : int
        Seeds per point.
    """

    points: list
    fits: dict
    fits_all_points: dict
    paper_fits: dict
    threshold: list
    checks: list
    differences: list
    seeds: int

    @property
    def passed(self):
        """Whether every check passed."""
        return all(c["passed"] for c in self.checks)

    def to_dict(self):
        """JSON-ready form (the ``corrugation reproduce --json`` contract)."""
        return dataclasses.asdict(self) | {"passed": self.passed}


def _speed_key(rpm):
    return f"{rpm:g}"


def summarize_point(rpm, frequency_hz, summaries):
    """One point of the study from the summaries of its seeds (see :class:`Reproduction`)."""
    n = [s["wave_number"] for s in summaries]
    median_n = statistics.median(n)
    paper = PAPER_FITS.get(int(rpm)) if float(rpm).is_integer() else None
    paper_n = (float(wave_number_power_law(frequency_hz, **paper)) if paper else None)
    ratios = [s["ripples_per_impact"] or 0.0 for s in summaries]
    transients = [s["transient_s"] for s in summaries if s["transient_s"] is not None]
    directions = [s["drift_direction"] for s in summaries]
    return {
        "rpm": rpm,
        "frequency_hz": frequency_hz,
        "wave_number": median_n,
        "wave_numbers": n,
        "paper_wave_number": paper_n,
        "relative_error": (median_n / paper_n - 1.0) if paper_n else None,
        "impacts_per_revolution": statistics.median(
            s["impacts_per_revolution"] for s in summaries),
        "branch": "two-crest" if statistics.median(ratios) > TWO_CREST_RATIO
        else "one-crest",
        "peak_to_peak_m": statistics.median(s["peak_to_peak_m"] for s in summaries),
        "transient_s": statistics.median(transients) if transients else None,
        "drift_direction": max(set(directions), key=directions.count),
    }


def fits_by_speed(points, speeds):
    """Eq. (8) fitted at each speed over the given points; keys as in ``fits``."""
    fits = {}
    for rpm in speeds:
        on_speed = [p for p in points if p["rpm"] == rpm and p["wave_number"] > 0]
        if len({p["frequency_hz"] for p in on_speed}) >= 2:
            fit = fit_power_law([p["frequency_hz"] for p in on_speed],
                                [p["wave_number"] for p in on_speed])
            fit["points"] = len(on_speed)
            fits[_speed_key(rpm)] = fit
    return fits


def _percent(fraction):
    """Signed whole percent, without a "-0 %" for a tiny negative error."""
    return f"{(fraction if abs(fraction) >= 0.005 else 0.0):+.0%}"


def _describe(point):
    return (f"{point['rpm']:g} rpm {point['frequency_hz']:g} Hz: n = "
            f"{point['wave_number']:g} for {point['impacts_per_revolution']:g} impacts")


def evaluate_checks(points, fits, threshold, *, tolerance=0.15, share=0.85,
                    beta_range=(0.70, 0.95), height_spread=0.10,
                    fig12_frequencies_hz=FIG12_FREQUENCIES_HZ, fig12_rpm=12.0,
                    critical_rpm=7.4):
    """Test the paper's claims against a rerun of its study.

    Parameters
    ----------
    points, fits, threshold : list, dict, list
        As in :class:`Reproduction`.
    tolerance : float, optional
        Largest relative distance of n from the paper's fit for a point to agree [-].
    share : float, optional
        Share of the points that must agree [-].
    beta_range : tuple of float, optional
        Accepted range of the fitted exponent beta [-] (paper: 0.85-0.87).
    height_spread : float, optional
        Largest (max - min) / max of the final peak-to-peak height over the
        Fig. 12 frequencies for it to count as "nearly the same" [-].
    fig12_frequencies_hz : tuple of float, optional
        Frequencies compared for the final height [Hz].
    fig12_rpm : float, optional
        Speed of Fig. 12 [rpm].
    critical_rpm : float, optional
        Speed at and below which no ripple may form [rpm] (eq. 5).

    Returns
    -------
    list of dict
        ``name``, ``passed``, ``detail``.
    """
    checks = []

    def check(name, passed, detail):
        checks.append({"name": name, "passed": bool(passed), "detail": detail})

    compared = [p for p in points if p["relative_error"] is not None]
    close = [p for p in compared if abs(p["relative_error"]) <= tolerance]
    worst = max(compared, key=lambda p: abs(p["relative_error"]))
    check("n within 15 % of the paper's fit",
          len(close) >= share * len(compared),
          f"{len(close)}/{len(compared)} points within {tolerance:.0%} "
          f"(need {share:.0%}); worst {_describe(worst)} vs paper "
          f"{worst['paper_wave_number']:.1f} ({_percent(worst['relative_error'])})")

    betas = {k: f["beta"] for k, f in fits.items()}
    check("beta within range at each speed",
          betas and all(beta_range[0] <= b <= beta_range[1] for b in betas.values()),
          ", ".join(f"{k} rpm: {b:.3f}" for k, b in betas.items())
          + f" (range {beta_range[0]}-{beta_range[1]}, one-crest branch)")

    one_crest = [p for p in points if p["branch"] == "one-crest"]
    speeds = sorted({p["rpm"] for p in points})
    violations = []
    for f in sorted({p["frequency_hz"] for p in points}):
        ns = [next((p["wave_number"] for p in one_crest
                    if p["rpm"] == rpm and p["frequency_hz"] == f), None)
              for rpm in speeds]
        ns = [n for n in ns if n is not None]
        if any(a <= b for a, b in zip(ns, ns[1:])):
            violations.append(f"{f:g} Hz: {ns}")
    skipped = [_describe(p) for p in points if p["branch"] != "one-crest"]
    check("n falls with speed at every f", not violations,
          ("; ".join(violations) if violations else "n strictly falls with speed")
          + (f" (two-crest points left out: {'; '.join(skipped)})" if skipped else ""))

    below = [t for t in threshold if t["rpm"] <= critical_rpm]
    above = [t for t in threshold if t["rpm"] > critical_rpm]
    check("no ripples at or below 7.4 rpm, clear ripples above",
          below and above and not any(t["has_ripples"] for t in below)
          and all(t["has_ripples"] for t in above),
          "; ".join(f"{t['rpm']:g} rpm: "
                    + (f"n = {t['wave_number']}, {t['peak_to_peak_m'] * 1e3:.2f} mm"
                       if t["has_ripples"] else "flat") for t in threshold))

    heights = [p["peak_to_peak_m"] for p in points
               if p["rpm"] == fig12_rpm and p["frequency_hz"] in fig12_frequencies_hz]
    spread = (max(heights) - min(heights)) / max(heights) if heights else float("nan")
    every_f = []
    for rpm in speeds:
        on_speed = [p["peak_to_peak_m"] * 1e3 for p in points if p["rpm"] == rpm]
        every_f.append(f"{rpm:g} rpm {min(on_speed):.1f}-{max(on_speed):.1f} mm")
    check("final peak-to-peak nearly the same across f",
          heights and spread <= height_spread,
          f"{fig12_rpm:g} rpm, {', '.join(f'{f:g}' for f in fig12_frequencies_hz)} Hz: "
          + ", ".join(f"{h * 1e3:.1f}" for h in heights)
          + f" mm (spread {spread:.1%}, limit {height_spread:.0%}); over every f: "
          + ", ".join(every_f))

    slopes = {}
    for rpm in speeds:
        rows = [(p["frequency_hz"], p["transient_s"]) for p in points
                if p["rpm"] == rpm and p["transient_s"]]
        if len(rows) >= 2:
            f, t = np.log(np.array(rows)).T
            slopes[rpm] = float(np.polyfit(f, t, 1)[0])
    check("shorter transient at higher f",
          slopes and all(s < 0 for s in slopes.values()),
          ", ".join(f"{rpm:g} rpm: transient ~ f^{s:.2f}" for rpm, s in slopes.items()))

    backward = [_describe(p) for p in points if p["drift_direction"] != "forward"]
    check("pattern moves forward", not backward,
          "every rippled point drifts forward" if not backward
          else "not forward: " + "; ".join(backward))
    return checks


def describe_differences(points, fits, fits_all_points, paper_fits):
    """Where and why a rerun differs from the paper, in plain sentences.

    Parameters
    ----------
    points, fits, fits_all_points, paper_fits
        As in :class:`Reproduction`.

    Returns
    -------
    list of str
    """
    lines = []
    for key, fit in fits.items():
        paper = paper_fits.get(key)
        if not paper:
            continue
        on_speed = sorted((p for p in points if f"{p['rpm']:g}" == key
                           and p["branch"] == "one-crest"),
                          key=lambda p: p["frequency_hz"])
        low, high = on_speed[0], on_speed[-1]
        lines.append(
            f"{key} rpm: beta {fit['beta']:.3f} against the paper's {paper['beta']:.4f}, "
            f"alpha {fit['alpha']:.2f} against {paper['alpha']:.4f}: n is "
            f"{_percent(low['relative_error'])} off the paper's fit at {low['frequency_hz']:g} Hz "
            f"and {_percent(high['relative_error'])} at {high['frequency_hz']:g} Hz.")
    for p in points:
        if p["branch"] != "two-crest":
            continue
        key = f"{p['rpm']:g}"
        every = fits_all_points.get(key, {}).get("beta", float("nan"))
        lines.append(
            f"{key} rpm {p['frequency_hz']:g} Hz: the bounce count per revolution falls "
            f"between two whole numbers and the surface locks into {p['wave_number']:g} "
            f"crests for {p['impacts_per_revolution']:g} impacts (two per bounce); the "
            f"paper's fit gives {p['paper_wave_number']:.1f}. It is left out of the fit "
            f"and the speed ordering; with it, beta at {key} rpm would be {every:.3f}.")
    return lines


def reproduce(seeds=5, frequencies_hz=FREQUENCIES_HZ, speeds_rpm=SPEEDS_RPM,
              base=None, workers=None, progress=None):
    """Rerun the paper's Fig. 14 study and check its claims.

    Parameters
    ----------
    seeds : int, optional
        Seeds of the initial noise per point.
    frequencies_hz : sequence of float, optional
        Natural frequencies [Hz].
    speeds_rpm : sequence of float, optional
        Track speeds [rpm].
    base : TrackParameters, optional
        Everything else (default: Table 2).
    workers : int, optional
        Threads (default: all cores).
    progress : callable, optional
        ``progress(done, total)``.

    Returns
    -------
    Reproduction
    """
    if seeds < 1:
        raise ValueError(f"seeds must be >= 1, not {seeds}")
    base = base or TrackParameters()
    study = sweep_parameters(base, rpm=speeds_rpm, frequency_hz=frequencies_hz,
                             seed=range(seeds))
    around = sweep_parameters(base, rpm=THRESHOLD_SPEEDS_RPM)
    summaries = run_sweep(study + around, workers=workers, progress=progress)
    study_summaries, around_summaries = summaries[:len(study)], summaries[len(study):]

    points = []
    for i in range(0, len(study), seeds):
        p = study[i]
        points.append(summarize_point(p.rpm, frequencies_hz[(i // seeds) % len(frequencies_hz)],
                             study_summaries[i:i + seeds]))
    threshold = [{"rpm": p.rpm, "has_ripples": s["has_ripples"],
                  "wave_number": s["wave_number"], "peak_to_peak_m": s["peak_to_peak_m"]}
                 for p, s in zip(around, around_summaries)]
    fits = fits_by_speed([p for p in points if p["branch"] == "one-crest"], speeds_rpm)
    fits_all = fits_by_speed(points, speeds_rpm)
    paper_fits = {_speed_key(rpm): dict(fit) for rpm, fit in PAPER_FITS.items()}
    checks = evaluate_checks(points, fits, threshold)
    differences = describe_differences(points, fits, fits_all, paper_fits)
    return Reproduction(points, fits, fits_all, paper_fits, threshold, checks,
                        differences, seeds)
