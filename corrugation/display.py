"""What the commands show: text from the data made safe, and progress on stderr.

Names, cells and file names come from the inputs and may hold control characters:
ESC starts a terminal escape sequence (colours, a moved cursor, a retitled window),
a line break splits one line into two, a bidirectional override reorders what
follows. :func:`visible` writes each such character as its escape instead.

Long work reports its progress through :class:`ProgressReport` (one reporter for the
commands, the flows and the demo): a rich progress bar on a terminal, and a plain
line about every tenth of the work where standard error is a log file.
"""

import sys
import time

from rich.console import Console
from rich.markup import escape
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                           TimeElapsedColumn)

#: Lines a reporter writes to a log (not a terminal) over the whole work: one about
#: every tenth of it.
LOG_LINES = 10


def visible(text):
    """``text`` with each character that is not printable as its Python escape.

    Control characters (ESC as ``\\x1b``, a line break as ``\\n``), bidirectional
    and other format characters (``\\u202e``), separators other than the space and
    lone surrogates are escaped; every printable character, in any script, is
    kept.

    Parameters
    ----------
    text : str

    Returns
    -------
    str
        One line, with nothing that a terminal acts on.
    """
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable()
                   else ch.encode("unicode_escape", "backslashreplace").decode("ascii")
                   for ch in text)


def one_line(text):
    """``text`` on one line, runs of whitespace (line breaks included) as one space:
    DuckDB's and TOML's messages span several lines."""
    return " ".join(text.split())


def exception_line(exc):
    """The first line of an exception's message, or its type's name when it has
    none: what a one-line error quotes of a library's (DuckDB's, Pillow's) message."""
    text = str(exc).strip()
    return text.splitlines()[0].strip() if text else type(exc).__name__


class ProgressReport:
    """A reporter of long work on standard error: call it with ``(done, total)``.

    On a terminal a rich bar (with ``detail``, e.g. the night being run, beside
    the label); where standard error is a log, the line
    ``"<label>: <done>/<total> <unit>, <seconds> s"`` about every tenth of the work
    and at the end.

    Parameters
    ----------
    label : str
        What is done ("reproduce", "backfill").
    unit : str, optional
        What is counted ("runs", "frames", "nights").
    """

    def __init__(self, label, unit="runs"):
        self.label = label
        self.unit = unit
        self.started = time.perf_counter()
        self.console = Console(stderr=True, highlight=False)
        self.bar = None
        self.task = None

    def __call__(self, done, total, detail=None):
        """Report ``done`` of ``total``."""
        if not self.console.is_terminal:
            if done == total or done % max(1, total // LOG_LINES) == 0:
                print(f"{visible(self.label)}: {done}/{total} {self.unit}, "
                      f"{time.perf_counter() - self.started:.1f} s", file=sys.stderr,
                      flush=True)
            return
        text = escape(visible(self.label if detail is None else f"{self.label} {detail}"))
        if self.bar is None:
            self.bar = Progress(TextColumn("{task.description}"), BarColumn(),
                                MofNCompleteColumn(), TextColumn(self.unit),
                                TimeElapsedColumn(), console=self.console)
            self.bar.start()
            self.task = self.bar.add_task(text, total=total)
        self.bar.update(self.task, completed=done, total=total, description=text)
        if done >= total:
            self.stop()

    def stop(self):
        """End the bar where the work stopped (a run stopped by a signal)."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None
