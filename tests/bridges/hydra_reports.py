"""An encoder of Hydra motion reports for tests: the inverse of :func:`decode_report`."""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from server.bridges.hydra_report import CONTROLLER_OFFSETS, REPORT_SIZE, SEQUENCE_OFFSET

_BLOCK = struct.Struct("<3h4hB2hB2x")


@dataclass(frozen=True)
class RawController:
    """One controller as the device would report it: position in m, quaternion wxyz (any sign),
    buttons bit mask, joystick in [-1, 1], trigger in [0, 1]."""

    position: Sequence[float] = (0.0, 0.0, 0.0)
    quaternion: Sequence[float] = (1.0, 0.0, 0.0, 0.0)
    buttons: int = 0
    joystick: Sequence[float] = (0.0, 0.0)
    trigger: float = 0.0


def _int16(value: float) -> int:
    return int(np.clip(round(value), -32768, 32767))


def encode_report(sequence: int, left: RawController, right: RawController) -> bytes:
    """The 52-byte report for two controllers (positions rounded to mm, the rest to the int16 /
    uint8 steps the device uses)."""
    buf = bytearray(REPORT_SIZE)
    buf[SEQUENCE_OFFSET] = sequence % 256
    for controller, offset in zip((left, right), CONTROLLER_OFFSETS, strict=True):
        _BLOCK.pack_into(
            buf,
            offset,
            *(_int16(v * 1000.0) for v in controller.position),
            *(_int16(v * 32768.0) for v in controller.quaternion),
            controller.buttons,
            *(_int16(v * 32768.0) for v in controller.joystick),
            round(controller.trigger * 255.0),
        )
    return bytes(buf)
