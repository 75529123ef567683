"""A UDP socket read in a thread: each datagram is handed to a callback (glove values, poses)."""

from __future__ import annotations

import socket
import threading
from collections.abc import Callable

from server.bridges.errors import BridgeError

MAX_DATAGRAM = 65536


class UdpListener:
    """Listens on ``host:port`` (port 0: any free one, see :attr:`address`) and calls
    ``handle(data, sender)`` for each datagram, in a thread, until :meth:`close`. ``what`` names
    the input in the error raised when the address cannot be bound."""

    def __init__(
        self, host: str, port: int, what: str, handle: Callable[[bytes, tuple[str, int]], None]
    ) -> None:
        self._handle = handle
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((host, port))
        except OSError as exc:
            self._sock.close()
            raise BridgeError(f"cannot listen for {what} on udp://{host}:{port} ({exc.strerror})") from None
        self._sock.settimeout(0.1)  # so that close() is noticed within 0.1 s
        self.address: tuple[str, int] = self._sock.getsockname()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"udp-{what}", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, sender = self._sock.recvfrom(MAX_DATAGRAM)
            except TimeoutError:
                continue
            except OSError:
                return  # closed
            self._handle(data, sender)

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        self._sock.close()
