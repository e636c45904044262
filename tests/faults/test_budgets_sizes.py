"""Sizes far out of range are refused with their budget, before any work starts.

Before, ``simulate --dt 1e-9`` tried to allocate 37 GiB and ended in a MemoryError
traceback, ``--duration 1e12`` too; study sizes were parsed only as integers, and
nothing bounded a backfill range (1900-2100 started 73,000 nights). The budgets
are named constants with their reasons: ``model.parameters.MAX_STEPS`` and
``MAX_CELLS_PER_REVOLUTION``, ``cli.road.STUDY_MAX_POINTS``, ``STUDY_MAX_PASSAGES``,
``STUDY_MAX_TRAVERSALS``, ``REPRODUCE_MAX_SEEDS``, and
``cli.flows.BACKFILL_MAX_NIGHTS`` (``--max-nights``).
"""

import os
import pathlib
import signal
import subprocess
import sys

import pytest

from corrugation import errors
from corrugation.cli import main

CORRUGATION = str(pathlib.Path(sys.executable).with_name("corrugation"))


@pytest.mark.parametrize("argv, budget", [
    (["simulate", "--dt", "1e-9"], "cells per revolution"),
    (["simulate", "--duration", "1e12"], "steps (duration / dt)"),
    (["simulate", "--frequency", "1e9", "--dt", "1e-11"], "cells per revolution"),
    (["simulate", "--dt", "1e-4", "--duration", "1e5"], "steps (duration / dt)"),
    (["simulate", "--rpm", "1e-6"], "cells per revolution"),
    (["vehicle-study", "--points", "1e6"], "--points"),
    (["vehicle-study", "--passages", "1e9"], "--passages"),
    (["vehicle-study", "--points", "150", "--passages", "5000"], "--points x --passages"),
    (["speed-study", "--points", "1e6"], "--points"),
    (["speed-study", "--points", "150", "--passages", "5000"], "--points x --passages"),
    (["reproduce", "--seeds", "1e6", "--no-figures"], "--seeds"),
])
def test_a_size_over_its_budget_is_refused_with_the_budget(capfd, argv, budget):
    """One line naming the size, the budget and its reason; exit 2; no output."""
    code = main(argv)
    out, err = capfd.readouterr()
    assert code == errors.USAGE and out == ""
    assert err.count("\n") == 1 and err.startswith(f"corrugation: error: {budget}")
    assert "over the budget of" in err


def test_a_compared_simulation_over_its_budget_is_refused(capfd, tmp_path):
    """``analyze-profile --compare-simulation`` of a record far longer than a run
    may be (its duration follows the record) is refused by the steps budget."""
    record = tmp_path / "record.csv"
    # A 10^6 s time series at 0.001 rpm: the simulated run would be 10^8 steps.
    record.write_text("time_s,height_m\n" + "".join(
        f"{t * 1e5},{0.001 * (t % 2)}\n" for t in range(11)))
    code = main(["analyze-profile", str(record), "--rpm", "0.1", "--compare-simulation",
                 "--no-figures"])
    out, err = capfd.readouterr()
    assert code == errors.USAGE and err.count("\n") == 1
    assert "over the budget of" in err


def test_sizes_within_their_budgets_still_run(capfd):
    """The budgets leave the paper's runs alone: a 7,200 s run (10 x Table 2)."""
    assert main(["simulate", "--duration", "7200", "--json"]) == 0
    assert capfd.readouterr().out.startswith("{")


def backfill(*argv, timeout=120):
    """``corrugation backfill`` in a session of its own (killed whole if it runs
    past ``timeout`` [s], as one that starts its nights would)."""
    env = {name: value for name, value in os.environ.items()
           if not name.startswith(("PREFECT_", "CORRUGATION_"))}
    child = subprocess.Popen([CORRUGATION, "backfill", "--site", "sapporo-tollgate", *argv],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=env, start_new_session=True)
    try:
        out, err = child.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(child.pid, signal.SIGKILL)
        child.communicate()
        pytest.fail(f"backfill still running after {timeout} s: it started the nights")
    return subprocess.CompletedProcess(child.args, child.returncode, out, err)


def test_a_backfill_of_73000_nights_needs_max_nights(tmp_path):
    """1900-2100 is refused in one line asking for --max-nights, before Prefect
    starts (the command returns at once; it started 73,000 nights before); a
    --max-nights below the range is refused with the range and the cap."""
    home = str(tmp_path / "home")
    done = backfill("--start", "1900-01-01", "--end", "2100-12-31", "--home", home)
    assert done.returncode == errors.USAGE and done.stdout == ""
    assert done.stderr.count("\n") == 1 and "73,414 nights" in done.stderr
    assert "--max-nights 73414" in done.stderr
    done = backfill("--start", "2026-01-01", "--end", "2026-01-31", "--max-nights", "7",
                    "--home", home)
    assert done.returncode == errors.USAGE and done.stderr.count("\n") == 1
    assert "31 nights is over the budget of 7 nights" in done.stderr
    assert not (tmp_path / "home" / "prefect").exists()  # refused before Prefect


def test_the_budget_helper_names_value_budget_and_reason():
    """``errors.check_budget`` (the helper new commands reuse) refuses with one
    line and passes a value within."""
    assert errors.check_budget("--runs", 10, 10, "runs", "why") == 10
    with pytest.raises(errors.BudgetExceeded, match=r"^--runs: 1,000,001 runs is over "
                       r"the budget of 1,000,000 runs \(about a day\)$"):
        errors.check_budget("--runs", 1_000_001, 1_000_000, "runs", "about a day")
    with pytest.raises(ValueError, match="1e\\+12 steps"):
        errors.check_budget("steps", 1e12 + 0.5, 10, "steps", "x")
