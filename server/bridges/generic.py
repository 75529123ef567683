"""The generic bridge: hand poses as JSON from any tracker, on stdin (one per line) or over UDP.

Each line (or datagram) is one JSON object in the world frame (m, wxyz, z up, origin at the
griddle's top centre)::

    {"position": [0.0, -0.1, 0.25], "quaternion": [1, 0, 0, 0], "grip": 0.0}

with an optional ``"fingers": [index, middle, ring, thumb]`` in [0, 1], or ``{"reset": true}`` to
end the episode and start a new one. Poses are checked by the protocol's own :class:`Pose` model, so
what passes here passes the server; a bad line gets one message on stderr naming the line and the
field, and is skipped and counted. Latest wins: a tracker may write faster than the server reads.
"""

from __future__ import annotations

import json
import sys
import threading
from typing import TextIO

from pydantic import ValidationError

from server.bridges.client import InputSlot, PoseSample
from server.bridges.errors import BridgeError
from server.bridges.udp import UdpListener
from server.protocol import Pose

RESET = "reset"
"""What :func:`parse_pose_json` returns for a reset request."""


def parse_pose_json(text: str | bytes) -> PoseSample | str:
    """One line or datagram -> a :class:`PoseSample`, or :data:`RESET`; ``ValueError`` says what
    is wrong (as ``field: reason``)."""
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"not JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(
            f"expected a JSON object with position, quaternion and grip, got {type(data).__name__}"
        )
    if data == {"reset": True}:
        return RESET
    try:
        pose = Pose.model_validate({"seq": 0, **data})
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "pose"
        raise ValueError(f"{where}: {first['msg']}") from None
    return PoseSample(
        position=pose.position, quaternion=pose.quaternion, grip=pose.grip, fingers=pose.fingers
    )


class _Counter:
    """Accepted and skipped inputs, and the skip messages (to ``err``)."""

    def __init__(self, err: TextIO) -> None:
        self.err = err
        self.accepted = 0
        self.skipped = 0

    def take(self, slot: InputSlot, text: str | bytes, where: str) -> None:
        try:
            item = parse_pose_json(text)
        except ValueError as exc:
            self.skipped += 1
            print(f"bridge: {where}: skipped ({exc})", file=self.err, flush=True)
            return
        self.accepted += 1
        if item == RESET:
            slot.request_reset()
        else:
            slot.put(item)


class LineSource(_Counter):
    """Reads JSON lines from ``stream`` (stdin) in a thread; closes the slot at end of input."""

    def __init__(self, stream: TextIO, slot: InputSlot, err: TextIO | None = None) -> None:
        super().__init__(err or sys.stderr)
        self.stream = stream
        self.slot = slot
        self._thread = threading.Thread(target=self._run, name="generic-lines", daemon=True)

    def start(self) -> LineSource:
        self._thread.start()
        return self

    def _run(self) -> None:
        try:
            for number, line in enumerate(self.stream, start=1):
                if line.strip():
                    self.take(self.slot, line, f"line {number}")
        except (OSError, ValueError) as exc:  # an unreadable stream ends the input, with the reason
            print(f"bridge: reading the input failed ({exc}); stopping", file=self.err, flush=True)
        finally:
            self.slot.close()

    def join(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)


class UdpSource(_Counter):
    """Receives one JSON pose per datagram on ``host:port`` in a thread, until :meth:`close`."""

    def __init__(self, host: str, port: int, slot: InputSlot, err: TextIO | None = None) -> None:
        super().__init__(err or sys.stderr)
        self.slot = slot
        self._listener = UdpListener(
            host,
            port,
            "poses",
            lambda data, sender: self.take(slot, data, f"datagram from {sender[0]}:{sender[1]}"),
        )
        self.address = self._listener.address

    def start(self) -> UdpSource:
        self._listener.start()
        return self

    def close(self) -> None:
        self._listener.close()


def parse_host_port(text: str) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port); :class:`BridgeError` for anything else."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise BridgeError(f"--udp {text!r}: expected HOST:PORT, e.g. 127.0.0.1:9871")
    return host, int(port)
