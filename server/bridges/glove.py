"""Per-finger values from a data glove (or WebXR hand tracking) over UDP, merged into the poses.

``--glove udp://HOST:PORT`` listens on that address. Each datagram carries the four finger
closures, index, middle, ring, thumb, each in [0, 1] (0 open, 1 closed), as either

* JSON text: an array of four numbers, e.g. ``[0.1, 0.8, 0.8, 0.3]``, or
* 16 bytes: four little-endian IEEE float32 in the same order.

The newest valid datagram wins. Values older than :data:`STALE_AFTER_S` are no longer used (the pose
then carries the grip alone), so a glove that stops sending does not freeze the fingers. Bad
datagrams (wrong size, not JSON, out of range, not finite) are counted and ignored, with at most one
warning per :data:`WARN_EVERY_S`.
"""

from __future__ import annotations

import json
import logging
import math
import struct
import threading
import time
from urllib.parse import urlsplit

from server.bridges.errors import BridgeError
from server.bridges.udp import UdpListener

log = logging.getLogger(__name__)

STALE_AFTER_S = 1.0
WARN_EVERY_S = 5.0
_FLOATS = struct.Struct("<4f")


def parse_glove_url(url: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` -> (host, port); :class:`BridgeError` for anything else."""
    parts = urlsplit(url)
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme != "udp" or not parts.hostname or port is None or parts.path not in ("", "/"):
        raise BridgeError(f"--glove {url!r}: expected udp://HOST:PORT, e.g. udp://127.0.0.1:9870")
    return parts.hostname, port


def _json_values(data: bytes) -> list | None:
    try:
        values = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None
    return values if isinstance(values, list) else None


def parse_glove_datagram(data: bytes) -> tuple[float, float, float, float]:
    """The four finger values of one datagram; ``ValueError`` says why it is not one."""
    # JSON first when it looks like an array: 16 bytes of float32 may also begin with b"[".
    values = _json_values(data) if data.lstrip()[:1] == b"[" else None
    if values is None:
        if len(data) != _FLOATS.size:
            raise ValueError(f"{len(data)} bytes that are neither a JSON array nor 4 little-endian float32")
        values = list(_FLOATS.unpack(data))
    if len(values) != 4 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise ValueError(f"expected 4 numbers (index, middle, ring, thumb), got {values!r:.80}")
    if not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in values):
        raise ValueError(f"finger values must lie in [0, 1], got {values}")
    return (float(values[0]), float(values[1]), float(values[2]), float(values[3]))


class GloveReceiver:
    """Receives finger datagrams on a UDP socket in a thread; :meth:`latest` gives the newest values."""

    def __init__(self, host: str, port: int, clock=time.monotonic) -> None:
        self._clock = clock
        self._lock = threading.Lock()
        self._values: tuple[float, float, float, float] | None = None
        self._at = 0.0
        self.received = 0
        self.bad = 0
        self._warned_at = -math.inf
        self._listener = UdpListener(host, port, "the glove", lambda data, _sender: self.handle(data))
        self.address = self._listener.address

    def start(self) -> GloveReceiver:
        self._listener.start()
        return self

    def handle(self, data: bytes) -> None:
        """Take one datagram (the receiving thread's work, callable directly)."""
        try:
            values = parse_glove_datagram(data)
        except ValueError as exc:
            self.bad += 1
            now = self._clock()
            if now - self._warned_at >= WARN_EVERY_S:
                self._warned_at = now
                log.warning("glove: ignored a bad datagram (%d so far): %s", self.bad, exc)
            return
        with self._lock:
            self._values, self._at = values, self._clock()
            self.received += 1

    def latest(self) -> tuple[float, float, float, float] | None:
        """The newest finger values, or None if none arrived in the last :data:`STALE_AFTER_S`."""
        with self._lock:
            if self._values is None or self._clock() - self._at > STALE_AFTER_S:
                return None
            return self._values

    def close(self) -> None:
        self._listener.close()
