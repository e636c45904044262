"""Tests of corrugation.model.reproduction: the paper's claims on a rerun."""

import pytest

from corrugation.model import reproduction


@pytest.fixture(scope="module")
def rerun():
    """The Fig. 14 study with 2 seeds per point."""
    return reproduction.reproduce(seeds=2)


def test_every_claim_of_the_paper_holds(rerun):
    """All checks pass: the issue's acceptance figures for the reproduction."""
    failed = [f"{c['name']}: {c['detail']}" for c in rerun.checks if not c["passed"]]
    assert not failed


def test_wave_numbers_close_to_the_papers_fits(rerun):
    """n within 15 % of the paper's eq. 8 at >= 85 % of the points."""
    errors = [abs(p["relative_error"]) for p in rerun.points]
    assert len(errors) == 27
    assert sum(e <= 0.15 for e in errors) >= 0.85 * len(errors)


@pytest.mark.parametrize("rpm", ["9", "12", "15"])
def test_beta_in_range(rerun, rpm):
    """The fitted exponent of eq. 8 lies in [0.70, 0.95] at each speed."""
    assert 0.70 <= rerun.fits[rpm]["beta"] <= 0.95


def test_more_waves_at_lower_speed(rerun):
    """At every frequency n(9 rpm) > n(12 rpm) > n(15 rpm) on the one-crest branch."""
    for f in reproduction.FREQUENCIES_HZ:
        ns = [p["wave_number"] for p in rerun.points
              if p["frequency_hz"] == f and p["branch"] == "one-crest"]
        assert ns == sorted(ns, reverse=True) and len(set(ns)) == len(ns)


def test_two_crest_points_are_reported_not_hidden(rerun):
    """Points left out of the fit are listed, with the all-point fit beside."""
    two = [p for p in rerun.points if p["branch"] == "two-crest"]
    for p in two:
        assert any(f"{p['frequency_hz']:g} Hz" in line for line in rerun.differences)
    assert set(rerun.fits_all_points) == {"9", "12", "15"}
    assert len(two) <= 2


def test_json_contract(rerun):
    """to_dict carries points, fits and paper_fits with the documented keys."""
    out = rerun.to_dict()
    assert {"rpm", "frequency_hz", "wave_number", "paper_wave_number"} <= set(out["points"][0])
    assert set(out["fits"]["12"]) >= {"alpha", "beta"}
    assert out["paper_fits"]["12"] == {"alpha": 8.0985, "beta": 0.8491}


def test_checks_fail_on_a_bad_rerun(rerun):
    """The checks can fail: a rerun with n doubled at 9 rpm is caught."""
    points = [dict(p) for p in rerun.points]
    for p in points:
        if p["rpm"] == 9.0:
            p["wave_number"] *= 2
            p["relative_error"] = p["wave_number"] / p["paper_wave_number"] - 1
    checks = {c["name"]: c for c in reproduction.evaluate_checks(
        points, rerun.fits, rerun.threshold)}
    assert not checks["n within 15 % of the paper's fit"]["passed"]
    assert checks["n falls with speed at every f"]["passed"]
    threshold = [dict(t, has_ripples=True) for t in rerun.threshold]
    checks = {c["name"]: c for c in reproduction.evaluate_checks(
        rerun.points, rerun.fits, threshold)}
    assert not checks["no ripples at or below 7.4 rpm, clear ripples above"]["passed"]
