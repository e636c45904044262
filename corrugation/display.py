"""Text from the data made safe to show: in a terminal, a log line, a TOML comment.

Names, cells and file names come from the inputs and may hold control characters:
ESC starts a terminal escape sequence (colours, a moved cursor, a retitled window),
a line break splits one line into two, a bidirectional override reorders what
follows. :func:`visible` writes each such character as its escape instead.
"""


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
