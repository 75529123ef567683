"""A small protocol-speaking WebSocket server on 127.0.0.1 for the client's tests (no game behind it)."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field

from websockets.asyncio.server import ServerConnection, serve

from server.protocol import Error, Welcome, parse_client_message

Script = Callable[["FakeServer", ServerConnection, int], Awaitable[None]]


@dataclass
class FakeServer:
    """Answers ``hello`` with ``welcome`` and records what each connection sent; ``script`` (per
    connection, numbered from 0) decides what happens after the welcome. ``refuse`` maps a
    connection's number to the error it gets instead of a welcome and the close code that follows,
    as the real server refuses."""

    script: Script | None = None
    refuse: dict[int, tuple[Error, int]] = field(default_factory=dict)
    hellos: list = field(default_factory=list)
    messages: list[list] = field(default_factory=list)
    port: int = 0

    async def handler(self, ws: ServerConnection) -> None:
        index = len(self.messages)
        self.messages.append([])
        refusal = self.refuse.get(index)
        if refusal is not None and refusal[1] == 1008:
            await self._refuse(ws, *refusal)  # for good: as the server does, before reading hello
            return
        self.hellos.append(parse_client_message(await ws.recv()))
        if refusal is not None:
            await self._refuse(ws, *refusal)
            return
        welcome = Welcome(
            session_id="s1", episode_id=f"e{index}", role="controller", state_rate_hz=30, viewer_url="/v"
        )
        await ws.send(welcome.model_dump_json())
        if self.script is not None:
            await self.script(self, ws, index)
            return
        await self.record(ws, index)

    @staticmethod
    async def _refuse(ws: ServerConnection, error: Error, close_code: int) -> None:
        await ws.send(error.model_dump_json())
        await ws.close(close_code, error.code.value)

    async def record(
        self, ws: ServerConnection, index: int, limit: int | None = None, delay: float = 0.0
    ) -> None:
        """Record messages until the client closes (or ``limit`` have arrived)."""
        with contextlib.suppress(Exception):
            async for raw in ws:
                self.messages[index].append(parse_client_message(raw))
                if limit is not None and len(self.messages[index]) >= limit:
                    return
                if delay:
                    await asyncio.sleep(delay)

    @contextlib.asynccontextmanager
    async def running(self, **kwargs):
        async with serve(self.handler, "127.0.0.1", 0, **kwargs) as server:
            self.port = server.sockets[0].getsockname()[1]
            yield self

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"
