"""The Razer Hydra's USB protocol: the mode feature reports and the 52-byte motion report.

The layout is the one read by two open drivers, the ROS ``razer_hydra`` package
(``src/hydra.cpp``, after the VRPN driver) and Monado's ``src/xrt/drivers/hydra/hydra_driver.c``:

Feature report (91 bytes, sent with ``HIDIOCSFEATURE(91)`` to interface 0; byte 0 is the report
number 0): all zero except byte 6 = 0x01, byte 8 = 0x04, and for *motion* mode byte 9 = 0x03 and
byte 89 = 0x06, for *gamepad* mode (the power-on mode, restored on exit) byte 89 = 0x05.

Motion report (52 bytes, little-endian)::

    bytes 0-6    header (not used)
    byte  7      sequence counter, uint8, +1 per report (mod 256)
    bytes 8-29   controller 0 (the one labelled L)
    bytes 30-51  controller 1 (the one labelled R)

Each 22-byte controller block::

    +0   int16 x3   position x, y, z in mm, in the base station's frame (x right, y towards the
                    user, z down, seen from the user facing the base)
    +6   int16 x4   orientation quaternion w, x, y, z, scaled by 32768 (renormalised on decode)
    +14  uint8      buttons, a bit mask of :class:`HydraButton`
    +15  int16 x2   joystick x, y, scaled by 32768 (-1 .. 1)
    +19  uint8      trigger, 0 .. 255
    +20  2 bytes    unused
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

import numpy as np

VENDOR_ID = 0x1532
PRODUCT_ID = 0x0300
DATA_INTERFACE = 0
REPORT_SIZE = 52
FEATURE_REPORT_SIZE = 91
SEQUENCE_OFFSET = 7
CONTROLLER_OFFSETS = (8, 30)
"""Byte offsets of the controller blocks: index 0 is the left controller, 1 the right."""
HANDS = ("left", "right")

_BLOCK = struct.Struct("<3h4hB2hB2x")
MM = 0.001  # m per raw position unit
QUAT_SCALE = 32768.0
JOYSTICK_SCALE = 32768.0
TRIGGER_SCALE = 255.0


class HydraButton(enum.IntFlag):
    """The buttons' bits in a controller block (the drivers' odd order, not the printed numbers')."""

    BUMPER = 1 << 0
    BUTTON_3 = 1 << 1
    BUTTON_1 = 1 << 2
    BUTTON_2 = 1 << 3
    BUTTON_4 = 1 << 4
    START = 1 << 5
    JOYSTICK = 1 << 6


def _feature_report(mode_byte: int, motion: bool) -> bytes:
    buf = bytearray(FEATURE_REPORT_SIZE)
    buf[6], buf[8] = 0x01, 0x04
    if motion:
        buf[9] = 0x03
    buf[89] = mode_byte
    return bytes(buf)


MOTION_MODE_REPORT = _feature_report(0x06, motion=True)
"""Feature report that switches the Hydra to streaming motion reports."""
GAMEPAD_MODE_REPORT = _feature_report(0x05, motion=False)
"""Feature report that puts the Hydra back into its power-on gamepad mode."""


@dataclass(frozen=True)
class ControllerState:
    """One controller in one report: ``position`` (3,) m and ``quaternion`` (4,) wxyz unit, both in
    the base station's frame; ``joystick`` (2,) in [-1, 1]; ``trigger`` in [0, 1]."""

    position: np.ndarray
    quaternion: np.ndarray
    buttons: HydraButton
    joystick: np.ndarray
    trigger: float


@dataclass(frozen=True)
class HydraReport:
    """A decoded motion report: its sequence counter and both controllers (left, right)."""

    sequence: int
    controllers: tuple[ControllerState, ControllerState]


def decode_report(report: bytes) -> HydraReport:
    """Decode a 52-byte motion report; ``ValueError`` for a report of another size or a zero quaternion."""
    if len(report) != REPORT_SIZE:
        raise ValueError(f"a Hydra motion report has {REPORT_SIZE} bytes, got {len(report)}")
    controllers = []
    for hand, offset in zip(HANDS, CONTROLLER_OFFSETS, strict=True):
        x, y, z, qw, qx, qy, qz, buttons, jx, jy, trigger = _BLOCK.unpack_from(report, offset)
        quat = np.array([qw, qx, qy, qz], dtype=np.float64) / QUAT_SCALE
        norm = float(np.linalg.norm(quat))
        if norm < 0.5:
            # an unplugged or undocked controller can report zeros; no rotation can be read from it
            raise ValueError(f"the {hand} controller reports a quaternion of length {norm:.3f}")
        controllers.append(
            ControllerState(
                position=np.array([x, y, z], dtype=np.float64) * MM,
                quaternion=quat / norm,
                buttons=HydraButton(buttons & 0x7F),
                joystick=np.array([jx, jy], dtype=np.float64) / JOYSTICK_SCALE,
                trigger=trigger / TRIGGER_SCALE,
            )
        )
    return HydraReport(sequence=report[SEQUENCE_OFFSET], controllers=(controllers[0], controllers[1]))


class SequenceTracker:
    """Counts reports lost between two received ones from the 8-bit sequence counter.

    A gap of ``k`` between consecutive counters (mod 256) means ``k - 1`` reports were dropped; a
    repeated counter counts as a duplicate. More than 255 lost in a row cannot be told apart.
    """

    def __init__(self) -> None:
        self.last: int | None = None
        self.received = 0
        self.dropped = 0
        self.duplicates = 0

    def update(self, sequence: int) -> int:
        """Record ``sequence`` (0..255); returns how many reports were dropped just before it."""
        if not 0 <= sequence <= 255:
            raise ValueError(f"sequence counter must be 0..255, got {sequence}")
        self.received += 1
        lost = 0
        if self.last is not None:
            gap = (sequence - self.last) % 256
            if gap == 0:
                self.duplicates += 1
            else:
                lost = gap - 1
        self.dropped += lost
        self.last = sequence
        return lost
