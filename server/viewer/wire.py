"""Reading what viser 1.1.1 sends a browser: for tools that watch a viewer's stream (tests, benchmarks).

A frame (viser/infra/_infra.py, ``_message_producer``) is: the msgpack payload's decompressed size and
compressed size (8 bytes each, little-endian), the zstd-compressed msgpack ``{"messages": [...],
"timestampSec": ..., "binaryBufferLengths": [...]}``, then the binary buffers, each 8-byte aligned.
A numpy array inside a message is a placeholder ``{"__binary_index": i, "dtype": "<f4"}``. Each
message is a dict with its ``type`` (viser's message class name) and that class's fields.
"""

from __future__ import annotations

import importlib.metadata

import msgpack
import numpy as np
import zstandard

SUBPROTOCOL = f"viser-v{importlib.metadata.version('viser')}"
"""What viser's client offers; the server closes (1002) a connection that offers another version."""


def decode_frame(frame: bytes) -> list[dict]:
    """The messages of one frame; arrays as flat numpy arrays of the placeholder's dtype."""
    if len(frame) < 16:
        raise ValueError(f"a viser frame has a 16-byte header; got {len(frame)} bytes")
    inner_size = int.from_bytes(frame[0:8], "little")
    compressed_size = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(
        frame[16 : 16 + compressed_size], max_output_size=inner_size
    )
    payload = msgpack.unpackb(inner, raw=False)
    buffers, offset = [], 16 + compressed_size
    for length in payload["binaryBufferLengths"]:
        offset += (-offset) % 8
        buffers.append(frame[offset : offset + length])
        offset += length
    return [_resolve(m, buffers) for m in payload["messages"]]


def _resolve(value, buffers: list[bytes]):
    if isinstance(value, dict):
        if "__binary_index" in value and "dtype" in value:
            return np.frombuffer(buffers[value["__binary_index"]], dtype=np.dtype(value["dtype"]))
        return {k: _resolve(v, buffers) for k, v in value.items()}
    if isinstance(value, list):
        return [_resolve(v, buffers) for v in value]
    return value
