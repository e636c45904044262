"""Tests of corrugation.demo: the sample season end to end, on a short season."""

import io

import pytest

from corrugation.pipeline import store

pytestmark = pytest.mark.usefixtures("prefect_server")


def test_a_short_demo_runs_every_night_and_prints_where_things_are(tmp_path):
    """Two days at one frame an hour: every night completes, the reports and the
    history exist, and the example query's answer is printed; a rerun skips both."""
    from corrugation import demo
    home = tmp_path / "demo"
    out = io.StringIO()
    assert demo.run_demo(home, home / "history.duckdb", out=out, days=2,
                         frame_interval_min=60) == 0
    text = out.getvalue()
    assert "reports:" in text and "history:" in text and "corrugation query" in text
    assert f"--home '{home.resolve()}'" in text
    assert (home / "reports" / demo.DEMO_SITE / "index.html").is_file()
    assert (home / "reports" / demo.DEMO_SITE / "2026-01-12.html").is_file()
    columns, rows = store.query(home / "history.duckdb", demo.EXAMPLE_QUERY)
    assert [str(r[0]) for r in rows if str(r[0]) >= "2026-01-12"] == ["2026-01-12",
                                                                       "2026-01-13"]
    again = io.StringIO()
    assert demo.run_demo(home, home / "history.duckdb", out=again, days=2,
                         frame_interval_min=60) == 0
    assert again.getvalue().count("already complete") == 2
