"""Tests of corrugation.model.sweep."""

from corrugation.model.parameters import TrackParameters
from corrugation.model.sweep import run_sweep, sweep_parameters
from corrugation.model.track import simulate


def test_sweep_parameters_is_the_product_in_order():
    """Every combination, the last axis varying fastest."""
    runs = sweep_parameters(rpm=[9.0, 12.0], frequency_hz=[2.0, 3.0], seed=[0, 1, 2])
    assert len(runs) == 12
    assert [r.seed for r in runs[:3]] == [0, 1, 2]
    assert runs[3].natural_frequency_hz == runs[4].natural_frequency_hz
    assert {r.rpm for r in runs[:6]} == {9.0}


def test_run_sweep_matches_serial_runs_and_reports_progress():
    """Threaded summaries equal one-by-one runs, in input order."""
    base = TrackParameters(duration_s=60.0)
    runs = sweep_parameters(base, frequency_hz=[1.4, 2.52, 5.03], seed=[0, 1])
    calls = []
    summaries = run_sweep(runs, workers=2, progress=lambda d, t: calls.append((d, t)))
    assert summaries == [simulate(p).summary for p in runs]
    assert calls[-1] == (6, 6) and len(calls) == 6
