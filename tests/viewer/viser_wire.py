"""Decoding viser 1.1.1's server-to-client WebSocket frames (for tests that read what a browser gets).

A frame (viser/infra/_infra.py, ``_message_producer``) is: the msgpack payload's decompressed size and
compressed size (8 bytes each, little-endian), the zstd-compressed msgpack ``{"messages": [...],
"timestampSec": ..., "binaryBufferLengths": [...]}``, then the binary buffers, each 8-byte aligned.
A numpy array inside a message is a placeholder ``{"__binary_index": i, "dtype": "<f4"}``.
"""

from __future__ import annotations

import asyncio

import msgpack
import numpy as np
import zstandard

SUBPROTOCOL = "viser-v1.1.1"
"""What the viser client offers; the server closes (1002) a connection that offers another version."""


def decode_frame(frame: bytes) -> list[dict]:
    """The messages of one frame, each a dict with its ``type`` (the message class name); arrays as
    numpy arrays (flat, of the placeholder's dtype)."""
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


async def receive_until(ws, done, timeout: float = 10.0) -> list[dict]:
    """Decoded messages from the websocket ``ws`` until ``done(messages)`` holds (every message so far)."""
    messages: list[dict] = []
    async with asyncio.timeout(timeout):
        while not done(messages):
            messages += decode_frame(await ws.recv())
    return messages


def replayed(messages: list[dict]) -> bool:
    """True once viser's replay of the scene to a new connection is complete."""
    return any(m["type"] == "ReplayDoneMessage" for m in messages)


def named(messages: list[dict], kind: str, name: str | None = None) -> list[dict]:
    """The messages of type ``kind`` (for scene node ``name`` when given)."""
    return [m for m in messages if m["type"] == kind and (name is None or m.get("name") == name)]
