"""A small protocol-speaking WebSocket server on 127.0.0.1 for the client's tests (no game behind it)."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field

from websockets.asyncio.server import ServerConnection, serve

from server.protocol import Welcome, parse_client_message

Script = Callable[["FakeServer", ServerConnection, int], Awaitable[None]]


@dataclass
class FakeServer:
    """Answers ``hello`` with ``welcome`` and records what each connection sent; ``script`` (per
    connection, numbered from 0) decides what happens after the welcome. ``hello_answer`` (JSON
    text) replaces the welcome when set."""

    script: Script | None = None
    hello_answer: str | None = None
    hellos: list = field(default_factory=list)
    messages: list[list] = field(default_factory=list)
    port: int = 0

    async def handler(self, ws: ServerConnection) -> None:
        index = len(self.messages)
        self.messages.append([])
        hello = parse_client_message(await ws.recv())
        self.hellos.append(hello)
        if self.hello_answer is not None:
            await ws.send(self.hello_answer)
        else:
            await ws.send(
                Welcome(
                    session_id="s1",
                    episode_id=f"e{index}",
                    role="controller",
                    state_rate_hz=30,
                    viewer_url="/v",
                ).model_dump_json()
            )
        if self.script is not None:
            await self.script(self, ws, index)
            return
        await self.record(ws, index)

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
