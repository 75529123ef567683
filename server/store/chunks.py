"""Encoding of frame chunks: a frame table slice as zstd-compressed Parquet bytes."""

from __future__ import annotations

import io

import pyarrow as pa
import pyarrow.parquet as pq

from sim.episode import FRAME_SCHEMA


def encode_frames(table: pa.Table) -> bytes:
    """Serialise a frame table (:data:`FRAME_SCHEMA`) to compressed Parquet bytes."""
    sink = io.BytesIO()
    pq.write_table(table.cast(FRAME_SCHEMA), sink, compression="zstd")
    return sink.getvalue()


def decode_frames(data: bytes) -> pa.Table:
    """The frame table stored in ``data`` (as written by :func:`encode_frames`)."""
    return pq.read_table(io.BytesIO(data)).cast(FRAME_SCHEMA)
