"""Helpers of the fault-injection suite (docs/RELIABILITY.md); ``env`` is in conftest.

Every fault case asserts the same three things: (1) a clear reason is stored, in
``rejected_inputs`` or as a QC flag on the row; (2) the rest of the batch was still
loaded; (3) rows (or files) in = accepted + flagged + rejected.
"""

import hashlib
import io
import pathlib
import struct
import zlib

import numpy as np
from PIL import Image

from corrugation.pipeline import store
from corrugation.pipeline.ingest import load

SITE = "sapporo-tollgate"


def ingest(env, kind, path, **kwargs):
    """ingest_path of one input into env's database, for the shipped site."""
    _, db, known = env
    return load.ingest_path(db, kind, path, known[SITE], known, **kwargs)


def assert_counts(report, rows_in):
    """The counts identity: every input row (or file) is accounted for, once."""
    assert report.accepted + report.flagged + report.rejected == rows_in, report


def stored_reasons(db, source_path=None):
    """(line, reason) stored in rejected_inputs, for one input or all."""
    with store.reader(db) as con:
        sql = "SELECT line, reason FROM rejected_inputs"
        if source_path is None:
            return con.execute(sql + " ORDER BY ALL").fetchall()
        return con.execute(sql + " WHERE source_path = ? ORDER BY ALL",
                           [str(pathlib.Path(source_path).resolve())]).fetchall()


def table_checksums(db):
    """SHA-256 of every base table's rows (sorted), with the row count, by table."""
    with store.reader(db) as con:
        tables = [r[0] for r in con.execute(
            "SELECT table_name FROM duckdb_tables() ORDER BY 1").fetchall()]
        out = {}
        for table in tables:
            rows = sorted(map(repr, con.execute(f"SELECT * FROM {table}").fetchall()))
            out[table] = (len(rows), hashlib.sha256("\n".join(rows).encode()).hexdigest())
        return out


def jpeg_bytes(width=64, height=48, seed=0):
    """A small, complete JPEG of noise (a distinct content per seed)."""
    pixels = np.random.default_rng(seed).integers(0, 255, (height, width, 3), np.uint8)
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, "JPEG", quality=90)
    return buffer.getvalue()


def jpeg_bomb(width=30000, height=30000):
    """A ~300-byte JPEG whose frame header (SOF0) declares width x height pixels."""
    data = bytearray(jpeg_bytes(16, 16))
    at = data.index(b"\xff\xc0")
    struct.pack_into(">HH", data, at + 5, height, width)
    return bytes(data)


def png_bomb(width=100000, height=100000):
    """A tiny PNG whose IHDR declares width x height pixels (CRC fixed)."""
    buffer = io.BytesIO()
    Image.new("L", (16, 16), 128).save(buffer, "PNG")
    data = bytearray(buffer.getvalue())
    ihdr = bytearray(data[12:29])  # chunk type and data
    ihdr[4:12] = struct.pack(">II", width, height)
    data[12:29] = ihdr
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(ihdr)) & 0xFFFFFFFF)
    return bytes(data)
