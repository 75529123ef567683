"""The real server for tests: ``pancake serve`` on uvicorn on a free 127.0.0.1 port, in a subprocess.

Use the context manager or the fixture::

    from live_server import live_server, start_server   # tests/ is on pytest's pythonpath

    def test_something(live_server):                     # a fresh data dir per test
        httpx.get(f"{live_server.base_url}/healthz")

    with start_server(tmp_path, env={"PANCAKE_MAX_SESSIONS": "2"}) as server:
        ...
        server.kill9()                                   # SIGKILL, as a crash would
    with start_server(tmp_path) as again:                # same data dir: the store survives
        ...

The server's stdout and stderr go to ``<data_dir>/server-<port>.log``; a server that does not come up
raises with the tail of that log. Nothing here binds or reaches any address but 127.0.0.1.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import pytest

STARTUP_TIMEOUT_S = 60.0
"""How long a server may take to answer ``/healthz`` (imports and migrations on a loaded machine)."""
STOP_TIMEOUT_S = 15.0
"""How long a SIGTERM'd server may take to shut down before it is killed."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class LiveServer:
    """A running ``pancake serve``: its URLs, process and data directory."""

    port: int
    data_dir: Path
    process: subprocess.Popen
    log_path: Path
    env: dict[str, str] = field(repr=False)

    @property
    def base_url(self) -> str:
        """``http://127.0.0.1:<port>``."""
        return f"http://127.0.0.1:{self.port}"

    @property
    def ws_base_url(self) -> str:
        """``ws://127.0.0.1:<port>`` (append e.g. ``/ws/sessions/<id>``)."""
        return f"ws://127.0.0.1:{self.port}"

    def log(self) -> str:
        """Everything the server has logged so far."""
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def kill9(self) -> None:
        """SIGKILL the server (no shutdown hooks run, as in a crash) and reap it.

        Session worker processes are in the server's process group and are killed with it, as they
        would be when a machine's supervisor kills the group.
        """
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait(timeout=STOP_TIMEOUT_S)

    def stop(self) -> None:
        """Shut the server down gracefully (SIGTERM), killing it if it does not stop in time."""
        if self.process.poll() is not None:
            return
        self.process.send_signal(signal.SIGTERM)
        try:
            self.process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.kill9()


def _wait_healthy(server: LiveServer, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if server.process.poll() is not None:
            raise RuntimeError(
                f"pancake serve exited with {server.process.returncode}; its log:\n{server.log()[-4000:]}"
            )
        try:
            if httpx.get(f"{server.base_url}/healthz", timeout=2.0).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    server.kill9()
    raise RuntimeError(
        f"pancake serve did not answer /healthz in {timeout_s:g} s; its log:\n{server.log()[-4000:]}"
    )


@contextmanager
def start_server(
    data_dir: Path,
    env: Mapping[str, str] | None = None,
    port: int | None = None,
    timeout_s: float = STARTUP_TIMEOUT_S,
) -> Iterator[LiveServer]:
    """Run ``pancake serve --port <port>`` with ``PANCAKE_DATA_DIR=data_dir`` until the block ends.

    ``env`` adds or overrides environment variables (``PANCAKE_*`` settings). The server runs in a
    process group of its own so :meth:`LiveServer.kill9` takes its workers with it. Yields once
    ``/healthz`` answers 200; stops the server (SIGTERM, then SIGKILL) afterwards.
    """
    data_dir = Path(data_dir)
    data_dir.mkdir(parents=True, exist_ok=True)
    port = port or free_port()
    full_env = {**os.environ, "PANCAKE_DATA_DIR": str(data_dir), "PANCAKE_HOST": "127.0.0.1"}
    full_env.update(env or {})
    log_path = data_dir / f"server-{port}.log"
    with log_path.open("ab") as log_file:
        process = subprocess.Popen(
            [sys.executable, "-m", "server.cli", "serve", "--host", "127.0.0.1", "--port", str(port)],
            env=full_env,
            stdout=log_file,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            cwd=data_dir,  # not the caller's: tests/ holds folders named like the packages
        )
    server = LiveServer(port=port, data_dir=data_dir, process=process, log_path=log_path, env=full_env)
    try:
        _wait_healthy(server, timeout_s)
        yield server
    finally:
        server.stop()


@pytest.fixture
def live_server(tmp_path) -> Iterator[LiveServer]:
    """A server on a fresh data directory under ``tmp_path`` (default settings)."""
    with start_server(tmp_path / "server") as server:
        yield server
