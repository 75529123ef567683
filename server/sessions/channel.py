"""The transport between the server process and one session's worker process.

* :class:`PoseSlot`: the **latest pose** in shared memory. The server overwrites it for every
  accepted pose; the worker reads whatever is newest at each command tick. A flood of poses
  therefore only overwrites one slot: nothing queues, nothing lags behind.
* A duplex ``multiprocessing`` pipe for everything else. Server -> worker: :class:`Control`
  tuples (``("reset", seed | None)``, ``("stop", reason)``). Worker -> server: :class:`Report`
  tuples, documented at :data:`REPORT_KINDS`.

Times in the slot are ``time.monotonic()`` seconds, one clock for every process on the machine
(Linux ``CLOCK_MONOTONIC``), so the worker can tell how long a pose waited to be applied.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from multiprocessing.context import BaseContext
from typing import Any

_WRITES, _SEQ, _RECEIVED, _POS, _QUAT, _GRIP, _HAS_FINGERS, _FINGERS = 0, 1, 2, 3, 6, 10, 11, 12
_SLOT_SIZE = 16

REPORT_KINDS = {
    "ready": "the worker runs: {'viewer_port': int | None}",
    "episode": "a new episode started: {'episode_id': str, 'seed': int}",
    "broadcast": "(type, json_text): a server message (state, event, alert, outcome) for every client",
    "stats": "once a second: {'tick_lag_s': [s], 'apply_s': [s], 'rtf': float}",
    "ended": "the worker stopped as asked: reason (str)",
    "fatal": "the worker failed and exits: reason (str)",
}
"""What a worker reports, as ``(kind, payload)`` tuples."""

Control = tuple[str, Any]
Report = tuple[str, Any]


@dataclass(frozen=True)
class SlotPose:
    """A pose read from the slot: ``seq`` of the client, ``received_at`` (monotonic s) in the server,
    palm ``position`` (3,) m, ``quaternion`` (4,) wxyz, ``grip`` and optional ``fingers`` (4,) in [0, 1]."""

    writes: int
    seq: int
    received_at: float
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    grip: float
    fingers: tuple[float, float, float, float] | None


class PoseSlot:
    """One pose in shared memory, written by the server and read by the worker under one lock.

    ``writes`` counts the writes, so a reader can tell a new pose from the one it already applied.
    """

    def __init__(self, ctx: BaseContext) -> None:
        self._array = ctx.Array("d", _SLOT_SIZE)

    def write(
        self,
        seq: int,
        received_at: float,
        position: Sequence[float],
        quaternion: Sequence[float],
        grip: float,
        fingers: Sequence[float] | None,
    ) -> None:
        """Replace the pose (the previous one, applied or not, is gone: latest pose wins)."""
        values = [0.0, float(seq), received_at, *position, *quaternion, grip, 0.0, 0.0, 0.0, 0.0, 0.0]
        if fingers is not None:
            values[_HAS_FINGERS] = 1.0
            values[_FINGERS:] = fingers
        with self._array.get_lock():
            values[_WRITES] = self._array[_WRITES] + 1.0
            self._array[:] = values

    def read_newer(self, writes: int) -> SlotPose | None:
        """The pose if it was written after the read that returned ``writes`` (0: never read), else None."""
        with self._array.get_lock():
            if self._array[_WRITES] <= writes:
                return None
            v = self._array[:]
        return SlotPose(
            writes=int(v[_WRITES]),
            seq=int(v[_SEQ]),
            received_at=v[_RECEIVED],
            position=(v[_POS], v[_POS + 1], v[_POS + 2]),
            quaternion=(v[_QUAT], v[_QUAT + 1], v[_QUAT + 2], v[_QUAT + 3]),
            grip=v[_GRIP],
            fingers=tuple(v[_FINGERS:_SLOT_SIZE]) if v[_HAS_FINGERS] else None,
        )
