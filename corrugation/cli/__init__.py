"""The ``corrugation`` command line: :func:`main` (the console script) and
:func:`build_parser`; one module per group of commands (:mod:`.lab`, :mod:`.road`,
:mod:`.history`, :mod:`.vision`, :mod:`.conditions`, :mod:`.flows`), the argument
types and shared options in :mod:`.arguments`, what the commands print in
:mod:`.output`."""

from corrugation.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
