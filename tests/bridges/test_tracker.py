"""HydraTracker: the chosen controller, calibration and filter, trigger to grip, START to reset, glove."""

from __future__ import annotations

import numpy as np
import pytest
from hydra_reports import RawController, encode_report

from server.bridges.calibration import DOCK_POSITION, Calibration
from server.bridges.hydra import HydraOptions, HydraTracker
from server.bridges.hydra_report import HydraButton

REF = (0.0, -0.3, -0.2)
DT = 0.004


STILL = RawController()


def report(seq, right, left=STILL):
    return encode_report(seq, left, right)


def test_right_hand_follows_the_right_controller_with_the_trigger_as_grip():
    tracker = HydraTracker(Calibration(ref_position=REF, ref_quaternion=(1, 0, 0, 0)))
    moved = RawController(position=(0.1, -0.3, -0.3), trigger=0.6)  # 10 cm right, 10 cm up
    for i in range(1000):  # 4 s held still: the filter has settled
        sample, reset = tracker.process(
            report(i, moved, left=RawController(position=(0.5, 0.5, 0.5))), i * DT
        )
    np.testing.assert_allclose(sample.position, np.add(DOCK_POSITION, (0.1, 0.0, 0.1)), atol=1e-3)
    assert sample.grip == pytest.approx(0.6, abs=1 / 255) and sample.fingers is None and not reset


def test_left_hand_reads_the_first_block():
    tracker = HydraTracker(
        Calibration(ref_position=REF, ref_quaternion=(1, 0, 0, 0)), HydraOptions(hand="left")
    )
    sample, _ = tracker.process(
        encode_report(0, RawController(position=REF, trigger=1.0), RawController()), 0.0
    )
    np.testing.assert_allclose(sample.position, DOCK_POSITION, atol=1e-3)
    assert sample.grip == 1.0
    with pytest.raises(ValueError, match="hand"):
        HydraOptions(hand="middle")


def test_start_button_resets_once_per_press():
    tracker = HydraTracker(Calibration(ref_position=REF, ref_quaternion=(1, 0, 0, 0)))
    pressed = RawController(position=REF, buttons=HydraButton.START)
    other = RawController(position=REF, buttons=HydraButton.BUMPER)
    resets = [
        tracker.process(report(i, c), i * DT)[1]
        for i, c in enumerate([other, pressed, pressed, other, pressed])
    ]
    assert resets == [False, True, False, False, True]


def test_without_calibration_the_first_pose_is_the_docking_pose():
    tracker = HydraTracker()
    first, _ = tracker.process(report(0, RawController(position=(0.3, 0.1, -0.4))), 0.0)
    np.testing.assert_allclose(first.position, DOCK_POSITION)
    assert tracker.calibration is not None
    np.testing.assert_allclose(tracker.calibration.ref_position, (0.3, 0.1, -0.4))


def test_bad_reports_are_counted_and_drops_detected():
    tracker = HydraTracker(Calibration(ref_position=REF, ref_quaternion=(1, 0, 0, 0)))
    assert tracker.process(b"\x00" * 30, 0.0) == (None, False)
    tracker.process(report(10, RawController(position=REF)), DT)
    tracker.process(report(14, RawController(position=REF)), 2 * DT)
    assert (tracker.stats.reports, tracker.stats.bad, tracker.stats.sequence.dropped) == (3, 1, 3)


def test_glove_values_become_the_fingers():
    values = [(0.1, 0.2, 0.3, 0.4)]
    tracker = HydraTracker(
        Calibration(ref_position=REF, ref_quaternion=(1, 0, 0, 0)), fingers=lambda: values[0]
    )
    sample, _ = tracker.process(report(0, RawController(position=REF)), 0.0)
    assert sample.fingers == (0.1, 0.2, 0.3, 0.4)
    values[0] = None  # the glove went quiet
    sample, _ = tracker.process(report(1, RawController(position=REF)), DT)
    assert sample.fingers is None
