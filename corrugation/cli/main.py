"""The ``corrugation`` command line.

Every failure ends in one line on stderr, ``corrugation: error: <cause>``, never a
traceback, with an exit code from the one table in :mod:`corrugation.errors`
(docs/RELIABILITY.md, "Exit codes"): 2 for a user error (bad number, missing file,
contradictory flags, a size over its budget), 75 for a history busy for the whole
wait (retry), 74 for a failed write (disk full), 65 for a ``--db`` that is not a
DuckDB database, 130/143 for a flow command stopped by SIGINT/SIGTERM, 70 for a bug.
Set ``CORRUGATION_DEBUG=1`` to see a bug's traceback instead.
"""

import os
import sys
import warnings

from corrugation import errors
from corrugation.cli import arguments, conditions, flows, history, lab, output, road, vision
from corrugation.display import one_line, visible


def build_parser():
    """The parser of every command, one module per group of commands."""
    parser = arguments.Parser(prog="corrugation",
                              description="Washboard corrugation on snowy and icy roads.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=arguments.Parser)
    for group in (lab, road, history, vision, conditions, flows):
        group.register(sub)
    return parser


def main(argv=None):
    """Entry point of the ``corrugation`` console script: the exit code.

    Every failure is one line on stderr with its cause and the code of
    :func:`corrugation.errors.exit_code`; warnings of skipped things (a site file
    that does not parse) are one line each.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("default", errors.CorrugationWarning)
        shown = warnings.showwarning

        def show(message, category, *args, **kwargs):
            if issubclass(category, errors.CorrugationWarning):
                output.warn(message)
            else:
                shown(message, category, *args, **kwargs)
        warnings.showwarning = show
        try:
            args = build_parser().parse_args(argv)
            return args.handler(args)
        except KeyboardInterrupt:
            print("corrugation: error: interrupted (SIGINT)", file=sys.stderr)
            return errors.INTERRUPTED
        except Exception as exc:
            code = errors.exit_code(exc)
            if code == errors.SOFTWARE and os.environ.get("CORRUGATION_DEBUG") == "1":
                raise
            text = str(exc) if code != errors.SOFTWARE else (
                f"internal error, please report it ({type(exc).__name__}: {exc}); "
                "CORRUGATION_DEBUG=1 shows the traceback")
            print(f"corrugation: error: {visible(one_line(text))}", file=sys.stderr)
            return code
