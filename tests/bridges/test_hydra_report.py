"""The Hydra's report decoder (against encoded known poses), sequence tracking, feature reports and ioctl."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydra_reports import RawController, encode_report

from server.bridges.hid import hidiocsfeature, ioc
from server.bridges.hydra_report import (
    FEATURE_REPORT_SIZE,
    GAMEPAD_MODE_REPORT,
    MOTION_MODE_REPORT,
    REPORT_SIZE,
    HydraButton,
    SequenceTracker,
    decode_report,
)


def unit(q):
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q)


def test_round_trip_of_known_poses_on_both_controllers():
    left = RawController(
        position=(0.123, -0.045, 0.310),
        quaternion=unit((0.9, 0.1, -0.3, 0.2)),
        buttons=HydraButton.BUMPER | HydraButton.BUTTON_2,
        joystick=(0.5, -0.25),
        trigger=0.2,
    )
    right = RawController(
        position=(-0.250, 0.400, -0.075),
        quaternion=unit((0.2, -0.7, 0.1, 0.6)),
        buttons=HydraButton.START | HydraButton.JOYSTICK,
        joystick=(-1.0, 0.75),
        trigger=1.0,
    )
    report = decode_report(encode_report(42, left, right))
    assert report.sequence == 42
    for raw, got in zip((left, right), report.controllers, strict=True):
        np.testing.assert_allclose(got.position, raw.position, atol=0.5e-3)  # mm steps
        np.testing.assert_allclose(got.quaternion, raw.quaternion, atol=1e-4)
        assert got.buttons == raw.buttons
        np.testing.assert_allclose(got.joystick, raw.joystick, atol=1 / 32768)
        assert got.trigger == pytest.approx(raw.trigger, abs=1 / 255)
    # the second controller really is the second block: they differ in every field
    assert not np.allclose(report.controllers[0].position, report.controllers[1].position)


def test_signs_and_scales_at_the_extremes():
    left = RawController(position=(-32.768, 32.767, -0.001), quaternion=(-1.0, 0.0, 0.0, 0.0), trigger=0.0)
    right = RawController(position=(0.001, 0.0, 0.0), quaternion=(0.0, 0.0, 0.0, 0.99997), trigger=1.0)
    left_state, right_state = decode_report(encode_report(0, left, right)).controllers
    np.testing.assert_allclose(left_state.position, (-32.768, 32.767, -0.001))  # int16 mm, signed
    np.testing.assert_allclose(right_state.position, (0.001, 0.0, 0.0))
    # -1.0 encodes as -32768 and decodes to exactly -1 (the same rotation as +1), renormalised
    np.testing.assert_allclose(left_state.quaternion, (-1.0, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(right_state.quaternion, (0.0, 0.0, 0.0, 1.0))
    assert (left_state.trigger, right_state.trigger) == (0.0, 1.0)


def test_raw_bytes_decode_as_little_endian_int16_in_mm():
    report = bytearray(REPORT_SIZE)
    report[7] = 200
    report[8:10] = (1000).to_bytes(2, "little", signed=True)  # left x = 1000 mm
    report[12:14] = (-5).to_bytes(2, "little", signed=True)  # left z = -5 mm
    report[14:16] = (32767).to_bytes(2, "little", signed=True)  # left qw
    report[36:38] = (16384).to_bytes(2, "little", signed=True)  # right qw
    report[40:42] = (16384).to_bytes(2, "little", signed=True)  # right qy
    report[22] = 0xFF  # bit 7 is not a button
    report[27] = 51  # left trigger
    decoded = decode_report(bytes(report))
    left, right = decoded.controllers
    assert decoded.sequence == 200
    np.testing.assert_allclose(left.position, (1.0, 0.0, -0.005))
    np.testing.assert_allclose(right.quaternion, (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0))
    assert left.buttons == HydraButton(0x7F) and left.trigger == pytest.approx(0.2)


@pytest.mark.parametrize("size", [0, 51, 53, 64])
def test_a_report_of_another_size_is_refused(size):
    with pytest.raises(ValueError, match="52 bytes"):
        decode_report(bytes(size))


def test_a_zero_quaternion_is_refused_naming_the_controller():
    report = encode_report(1, RawController(), RawController(quaternion=(0.0, 0.0, 0.0, 0.0)))
    with pytest.raises(ValueError, match="right controller"):
        decode_report(report)


def test_sequence_tracker_counts_drops_across_the_wrap():
    tracker = SequenceTracker()
    assert [tracker.update(s) for s in (250, 251, 253, 254, 2, 3, 3)] == [0, 0, 1, 0, 3, 0, 0]
    assert (tracker.received, tracker.dropped, tracker.duplicates) == (7, 4, 1)
    with pytest.raises(ValueError):
        tracker.update(256)


def test_feature_reports_match_the_drivers_bytes():
    assert len(MOTION_MODE_REPORT) == len(GAMEPAD_MODE_REPORT) == FEATURE_REPORT_SIZE == 91
    motion = {i: b for i, b in enumerate(MOTION_MODE_REPORT) if b}
    gamepad = {i: b for i, b in enumerate(GAMEPAD_MODE_REPORT) if b}
    assert motion == {6: 0x01, 8: 0x04, 9: 0x03, 89: 0x06}
    assert gamepad == {6: 0x01, 8: 0x04, 89: 0x05}
    assert MOTION_MODE_REPORT[0] == 0  # the report number


def test_hidiocsfeature_91_is_the_kernels_number():
    # _IOC(_IOC_READ|_IOC_WRITE, 'H', 0x06, 91): dir 3 << 30 | size 91 << 16 | 'H' << 8 | 6
    assert hidiocsfeature(91) == 0xC05B4806
    assert hidiocsfeature(91) == (3 << 30) | (91 << 16) | (ord("H") << 8) | 0x06
    # HIDIOCGRAWNAME(256) = _IOC(_IOC_READ, 'H', 0x04, 256), as <linux/hidraw.h> has it
    assert ioc(2, "H", 0x04, 256) == 0x81004804
    with pytest.raises(ValueError, match="14 bits"):
        ioc(3, "H", 6, 1 << 14)
