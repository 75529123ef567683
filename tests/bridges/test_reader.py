"""HydraReader on a FIFO standing in for the hidraw node: samples, resets, motion-mode resends, errors."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hydra_reports import RawController, encode_report
from polling import wait_for

from server.bridges.calibration import DOCK_POSITION, Calibration
from server.bridges.client import InputSlot
from server.bridges.errors import BridgeError
from server.bridges.hid import hidiocsfeature
from server.bridges.hydra import HydraReader, HydraTracker, capture_calibration, open_hydra
from server.bridges.hydra_report import MOTION_MODE_REPORT, HydraButton

REF = (0.0, -0.3, -0.2)


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "hidraw-fake"
    os.mkfifo(path)
    return path


def test_reports_become_samples_and_start_asks_for_a_reset(fifo):
    sent = []
    device = open_hydra(fifo, ioctl=lambda fd, request, buf: sent.append((request, bytes(buf))))
    writer = os.open(fifo, os.O_WRONLY)
    slot = InputSlot()
    tracker = HydraTracker(Calibration(ref_position=REF, ref_quaternion=(1, 0, 0, 0)))
    reader = HydraReader(device, tracker, slot, resend_after_s=0.3).start()
    try:
        assert wait_for(lambda: len(sent) >= 1)  # nothing came: motion mode was asked again
        assert sent[0] == (hidiocsfeature(91), MOTION_MODE_REPORT)
        up = RawController(position=(0.0, -0.3, -0.25), trigger=1.0)
        os.write(writer, encode_report(0, RawController(), up))
        os.write(
            writer, encode_report(1, RawController(), RawController(position=REF, buttons=HydraButton.START))
        )
        assert wait_for(lambda: slot.take().resets == 1)
        assert wait_for(lambda: tracker.stats.reports == 2)
        np.testing.assert_allclose(slot.take().sample.position, DOCK_POSITION, atol=0.05)
    finally:
        reader.stop()
        os.close(writer)
        device.close()
    assert reader.error is None and reader.motion_resends >= 1


def test_a_read_error_closes_the_slot_and_is_kept(fifo):
    device = open_hydra(fifo, ioctl=lambda *a: None)
    slot = InputSlot()
    reader = HydraReader(device, HydraTracker(), slot)
    device.close()  # as if unplugged: reads now fail
    reader.start()
    assert wait_for(lambda: slot.closed)
    reader.stop()
    assert isinstance(reader.error, (BridgeError, OSError, ValueError))


def test_calibration_capture_averages_the_held_pose(fifo):
    device = open_hydra(fifo, ioctl=lambda *a: None)
    writer = os.open(fifo, os.O_WRONLY)
    try:
        rng = np.random.default_rng(1)
        data = b"".join(
            encode_report(i, RawController(), RawController(position=np.add(REF, rng.normal(0, 5e-4, 3))))
            for i in range(60)
        )
        os.write(writer, data)
        cal = capture_calibration(device, "right", samples=60, timeout_s=10.0)
        np.testing.assert_allclose(cal.ref_position, REF, atol=1e-3)
        with pytest.raises(BridgeError, match="only 0 of 5 Hydra reports arrived"):
            capture_calibration(device, "right", samples=5, timeout_s=0.3)
    finally:
        os.close(writer)
        device.close()
