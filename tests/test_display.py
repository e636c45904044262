"""Tests of corrugation.display: safe text and progress on stderr."""

import pytest

from corrugation import display


def test_progress_in_a_log_writes_a_line_about_every_tenth(capsys):
    """Off a terminal: one plain line per tenth of the work and one at the end."""
    report = display.ProgressReport("reproduce", "runs")
    for done in range(0, 21):
        report(done, 20)
    lines = capsys.readouterr().err.splitlines()
    assert [line.split(",")[0] for line in lines] == [
        f"reproduce: {done}/20 runs" for done in range(0, 21, 2)]


def test_progress_labels_are_shown_safely(capsys):
    """A label from the data cannot write escape sequences to the log."""
    display.ProgressReport("site \x1b[31mred", "nights")(1, 1)
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\\x1b[31mred" in err


@pytest.mark.parametrize("text, expected", [
    ("DuckDB said\n  LINE 1: SELECT", "DuckDB said"), ("", "ValueError")])
def test_exception_line(text, expected):
    """The first line of a library's message, or the exception's type."""
    assert display.exception_line(ValueError(text)) == expected
