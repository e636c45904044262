"""Argument types and shared options of the commands: numbers, ranges, dates,
the data home, the oscillator and the figures."""

import argparse
import math
import re

from corrugation.errors import UserError
from corrugation.model.parameters import TrackParameters


DEFAULTS = TrackParameters()


class Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UserError(f"{self.prog}: {message}")


def finite(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}")
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, not {text!r}")
    return value


def count(text):
    """argparse type: a whole number, also written as ``1e6``."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}")
    if not (math.isfinite(value) and value.is_integer()):
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}")
    return int(value)


def numbers(count, form):
    """argparse type: ``count`` comma-separated finite numbers, like ``form``."""
    def parse(text):
        parts = text.split(",")
        if len(parts) != count:
            raise argparse.ArgumentTypeError(f"expected {form}, not {text!r}")
        try:
            values = tuple(float(part) for part in parts)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {form} numbers, not {text!r}")
        if not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f"{text!r}: numbers must be finite")
        return values
    return parse


def band(args):
    """``--band MIN_M MAX_M`` checked: a wavelength band [m]."""
    if not 0 < args.band[0] < args.band[1]:
        raise UserError(f"--band {args.band[0]:g} {args.band[1]:g}: give 0 < MIN_M < MAX_M")
    return tuple(args.band)


def range_type(unit, example):
    """argparse type factory: ``LOW:HIGH`` numbers in ``unit``, 0 < LOW < HIGH."""
    def parse(text):
        parts = text.split(":")
        if len(parts) != 2:
            raise argparse.ArgumentTypeError(
                f"expected LOW:HIGH in {unit}, e.g. {example}, not {text!r}")
        try:
            low, high = (float(p) for p in parts)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected LOW:HIGH numbers in {unit}, not {text!r}")
        if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
            raise argparse.ArgumentTypeError(f"need 0 < LOW < HIGH, not {text!r}")
        return low, high
    return parse


#: ``LOW:HIGH`` natural frequencies [Hz] and speeds [km/h].
frequency_range = range_type("Hz", "1:5.6")


speed_range = range_type("km/h", "4:60")


def date(text):
    """argparse type: a ``YYYY-MM-DD`` calendar date in the years the history holds
    (``records.YEARS``)."""
    import datetime

    from corrugation.pipeline.ingest.records import year_outside
    try:
        if not re.fullmatch(r"\d{4}-\d{2}-\d{2}", text):
            raise ValueError
        day = datetime.date.fromisoformat(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a YYYY-MM-DD date: {text!r}") from None
    if year_outside(day.year):
        raise argparse.ArgumentTypeError(f"{text!r}: {year_outside(day.year)}")
    return day


def oscillator_arguments(parser, frequency_default=None):
    spring = parser.add_mutually_exclusive_group()
    spring.add_argument("--frequency", type=finite, metavar="HZ",
                        default=frequency_default,
                        help="natural frequency f of eq. 7 [Hz] (Table 2: 2.52)")
    spring.add_argument("--spring", type=finite, metavar="N_PER_M",
                        help=f"spring constant k [N/m] (Table 2: {DEFAULTS.spring_n_per_m:g})")
    parser.add_argument("--mass", type=finite, metavar="KG", default=DEFAULTS.mass_kg,
                        help=f"oscillator mass M [kg] (default {DEFAULTS.mass_kg:g})")
    parser.add_argument("--damping", type=finite, metavar="NS_PER_M",
                        default=DEFAULTS.damping_n_s_per_m,
                        help=f"damping c [N s/m] (default {DEFAULTS.damping_n_s_per_m:g})")


def track_parameters(args, **overrides):
    fields = dict(mass_kg=args.mass, damping_n_s_per_m=args.damping, **overrides)
    if args.frequency is not None:
        return TrackParameters.from_frequency(args.frequency, **fields)
    if args.spring is not None:
        fields["spring_n_per_m"] = args.spring
    return TrackParameters(**fields)


def figure_arguments(parser):
    parser.add_argument("--output-dir", default="reports", metavar="DIR",
                        help="where figures go (default reports)")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def home_arguments(parser):
    parser.add_argument("--home", metavar="DIR",
                        help="data home (default $CORRUGATION_HOME, else "
                        "~/.local/share/corrugation)")
    parser.add_argument("--db", metavar="PATH",
                        help="history database (default $CORRUGATION_DB, else "
                        "HOME/history.duckdb)")


def home_paths(args):
    from corrugation.pipeline import paths
    return paths.locations(args.home, args.db)
