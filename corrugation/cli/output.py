"""What the commands print: JSON of the results, warnings, millimetres."""

import base64
import datetime
import decimal
import json
import math
import sys

from corrugation.display import one_line, visible


def warn(message):
    print(f"corrugation: warning: {visible(one_line(str(message)))}", file=sys.stderr)


def print_json(obj):
    def default(value):
        if hasattr(value, "isoformat"):  # datetime, date, pandas.Timestamp
            return value.isoformat()
        if hasattr(value, "item"):
            return value.item()
        raise TypeError(f"not JSON serialisable: {type(value).__name__}")
    print(json.dumps(nan_to_none(obj), default=default, allow_nan=False))


def nan_to_none(obj):
    """JSON has no inf or NaN (a flat surface's wavelength is infinite): null."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [nan_to_none(v) for v in obj]
    return obj


def mm(value):
    return "-" if value is None else f"{value * 1e3:.1f} mm"


def cell_text(value):
    """A value of any DuckDB type as the text of a CSV or table cell.

    As :func:`json_value`, except: exact digits for DECIMAL, ``nan``/``inf`` as
    written, a BLOB as DuckDB writes it (``\\xAA`` for each byte that is not
    printable ASCII), a list of plain values ``;``-separated (the QC flags), other
    nested values as JSON.
    """
    if value is None:
        return ""
    if isinstance(value, (float, decimal.Decimal)):
        return str(value)
    if isinstance(value, (bytes, bytearray, memoryview)):
        return "".join(chr(b) if 32 <= b < 127 and b != 92 else f"\\x{b:02X}"
                       for b in bytes(value))
    if isinstance(value, (list, tuple)) and not any(
            isinstance(v, (list, tuple, dict)) for v in value):
        return ";".join(cell_text(v) for v in value)
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(json_value(value), ensure_ascii=False, allow_nan=False)
    converted = json_value(value)
    return converted if isinstance(converted, str) else str(converted)


def print_table(columns, rows, *, total=None, capped=0):
    """Rows as an aligned text table; every cell and name made :func:`visible`.

    ``total`` is the number of rows of the result, when more than ``rows`` (those
    shown); ``capped`` the row cap the result met, if it met one.
    """
    text = [[visible(cell_text(v)) for v in row] for row in rows]
    names = [visible(c) for c in columns]
    widths = [max([len(c)] + [len(r[i]) for r in text]) for i, c in enumerate(names)]
    print("  ".join(c.ljust(w) for c, w in zip(names, widths)))
    print("  ".join("-" * w for w in widths))
    for r in text:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths)))
    total = len(rows) if total is None else total
    more = (f", first {len(rows)} shown; use --format csv for all" if total > len(rows)
            else "")
    if capped:
        more += (f"; capped at --max-rows {capped:,}: the query has more (narrow it, or"
                 f" raise --max-rows)")
    print(f"({total:,} row{'s' if total != 1 else ''}{more})")


def json_value(value):
    """A value of any DuckDB type as JSON can carry it (docs/SCHEMA.md, "Query output").

    Numbers stay numbers: DECIMAL as an integer when whole, else a double (JSON
    readers parse numbers as doubles), HUGEINT exactly; NaN and infinities are
    null (JSON has none). Instants, dates and times are ISO 8601, an INTERVAL an
    ISO 8601 duration (DuckDB gives months as 30 days), a BLOB base64, a UUID or
    BIT its text; LIST and ARRAY are lists, STRUCT and MAP objects (a MAP's keys as
    text; one with composite keys comes as ``{"key": [...], "value": [...]}``).
    """
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, decimal.Decimal):
        return int(value) if value == value.to_integral_value() else float(value)
    if isinstance(value, datetime.timedelta):
        return iso_duration(value)
    if isinstance(value, (bytes, bytearray, memoryview)):
        return base64.b64encode(bytes(value)).decode("ascii")
    if isinstance(value, dict):
        return {json_key(k): json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_value(v) for v in value]
    if hasattr(value, "isoformat"):  # datetime, date, time, pandas.Timestamp
        return value.isoformat()
    if hasattr(value, "item"):  # a NumPy scalar
        return json_value(value.item())
    return str(value)  # UUID, and whatever DuckDB adds


def json_key(key):
    value = json_value(key)
    return value if isinstance(value, str) else json.dumps(value)


def iso_duration(delta):
    """A timedelta as an ISO 8601 duration: ``P423DT4H5M6.789S``, ``-PT1S``."""
    sign, delta = ("-", -delta) if delta < datetime.timedelta(0) else ("", delta)
    hours, rest = divmod(delta.seconds, 3600)
    minutes, seconds = divmod(rest, 60)
    second = (f"{seconds}.{delta.microseconds:06d}".rstrip("0") if delta.microseconds
              else f"{seconds}")
    clock = "".join(f"{n}{unit}" for n, unit in ((hours, "H"), (minutes, "M")) if n)
    clock += f"{second}S" if seconds or delta.microseconds else ""
    day = f"{delta.days}D" if delta.days else ""
    if not day and not clock:
        clock = "0S"
    return f"{sign}P{day}" + (f"T{clock}" if clock else "")
