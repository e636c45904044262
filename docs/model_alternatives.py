"""Evidence for docs/MODEL.md: each reading of the paper against its numbers.

Run: ``.venv/bin/python docs/model_alternatives.py`` (about 10 s). For every reading
of an underspecified point of the paper, reruns the Fig. 14 study (one seed; the
seeds barely matter, see MODEL.md) and prints how close it comes to the paper.
"""


import numpy as np

from corrugation.model import reproduction
from corrugation.model.parameters import TrackParameters
from corrugation.model.sweep import run_sweep, sweep_parameters

GRAVITY_M_S2 = 9.81

READINGS = {
    "chosen: Â_S=200 (eq.3), A_S=800 (eq.4), deposit ahead": {},
    "both coefficients 800": dict(force_coefficient_n_per_m=800.0),
    "both coefficients 200": dict(deformation_coefficient_n_per_m=200.0),
    "deposit split half/half (Fig. 10 symmetric)": dict(deposit="split"),
    "deposit behind the contact": dict(deposit="behind"),
    "dt halved to 0.005 s (grid follows)": dict(dt_s=0.005),
    "gravity enters: static penetration M g / k": "gravity",
}


def study(overrides):
    base = TrackParameters()
    if overrides == "gravity":
        runs = [p.replace(static_penetration_m=p.mass_kg * GRAVITY_M_S2 / p.spring_n_per_m)
                for p in sweep_parameters(base, rpm=reproduction.SPEEDS_RPM,
                                          frequency_hz=reproduction.FREQUENCIES_HZ)]
    else:
        runs = sweep_parameters(base.replace(**overrides), rpm=reproduction.SPEEDS_RPM,
                                frequency_hz=reproduction.FREQUENCIES_HZ)
    summaries = run_sweep(runs)
    points = [reproduction.summarize_point(p.rpm, f, [s]) for p, s, f in zip(
        runs, summaries, list(reproduction.FREQUENCIES_HZ) * len(reproduction.SPEEDS_RPM))]
    return points, summaries


def main():
    print("| reading | n within 15 % | beta 9/12/15 rpm (all points) | two-crest points "
          "| n falls with speed | max volume drift [m^2] |")
    print("|---|---|---|---|---|---|")
    for name, overrides in READINGS.items():
        points, summaries = study(overrides)
        errors = np.array([abs(p["relative_error"]) for p in points])
        fits = reproduction.fits_by_speed([p for p in points if p["wave_number"] > 0],
                                  reproduction.SPEEDS_RPM)
        betas = "/".join(f"{fits[k]['beta']:.2f}" if k in fits else "-"
                         for k in ("9", "12", "15"))
        two = sum(p["branch"] == "two-crest" for p in points)
        by_f = {}
        for p in points:
            by_f.setdefault(p["frequency_hz"], []).append(p["wave_number"])
        falls = sum(all(a > b for a, b in zip(ns, ns[1:])) for ns in by_f.values())
        drift = max(abs(s["volume_drift_m2"]) for s in summaries)
        print(f"| {name} | {np.sum(errors <= 0.15)}/{errors.size} | {betas} | {two} "
              f"| {falls}/{len(by_f)} f | {drift:.1e} |")
    transient_fractions()


def transient_fractions():
    """How the transient's threshold changes its trend with f."""
    from corrugation.model import pattern
    from corrugation.model.track import simulate
    print()
    print("| transient threshold | slope of log transient on log f, 9/12/15 rpm |")
    print("|---|---|")
    for fraction in (0.5, 0.9):
        slopes = []
        for rpm in reproduction.SPEEDS_RPM:
            t = []
            for f in reproduction.FREQUENCIES_HZ:
                sim = simulate(TrackParameters.from_frequency(f, rpm=rpm))
                rms = pattern.rms_per_revolution_m(sim.history_m)
                t.append(pattern.transient_revolutions(rms, fraction))
            slopes.append(np.polyfit(np.log(reproduction.FREQUENCIES_HZ), np.log(t), 1)[0])
        print(f"| {fraction:.0%} of the final rms | "
              + "/".join(f"{s:.2f}" for s in slopes) + " |")


if __name__ == "__main__":
    main()
