"""Reading a viewer's stream in tests: viser's frames decoded (server.viewer.wire), collected until a
condition holds."""

from __future__ import annotations

import asyncio

from server.viewer.wire import SUBPROTOCOL, decode_frame

__all__ = ["SUBPROTOCOL", "decode_frame", "named", "receive_until", "replayed"]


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
