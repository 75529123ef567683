"""An app that serves only the viewer router, on a real uvicorn bound to a free loopback port, and the
session directory it asks for viewer ports (a stand-in for the session manager, not for viser)."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import uvicorn
from fastapi import FastAPI

from server.viewer import proxy


class Sessions:
    """What the proxy asks of the app's session manager (server.viewer.proxy.SessionDirectory)."""

    def __init__(self):
        self.ports: dict[str, int] = {}
        self.starting: set[str] = set()  # sessions whose viewer has no port yet

    def get(self, session_id: str) -> object | None:
        return session_id if session_id in self.ports or session_id in self.starting else None

    def viewer_port(self, session_id: str) -> int | None:
        return self.ports.get(session_id)


def viewer_app() -> FastAPI:
    """An app with the viewer router and an empty :class:`Sessions` as ``app.state.sessions``."""
    app = FastAPI()
    app.include_router(proxy.router)
    app.state.sessions = Sessions()
    return app


@contextmanager
def serve(app: FastAPI) -> Iterator[str]:
    """Run ``app`` on uvicorn at 127.0.0.1:<free port>; yields ``host:port``."""
    server = uvicorn.Server(
        uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning", lifespan="off")
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError("uvicorn did not start")
        time.sleep(0.02)
    try:
        yield f"127.0.0.1:{server.servers[0].sockets[0].getsockname()[1]}"
    finally:
        server.should_exit = True
        thread.join(timeout=10)
