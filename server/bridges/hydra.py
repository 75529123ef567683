"""The Razer Hydra bridge: a hidraw device in motion mode -> calibrated, filtered hand poses.

:class:`HydraTracker` turns one motion report into a hand target: the chosen controller's pose is
mapped to the kitchen frame by the :class:`~server.bridges.calibration.Calibration`, filtered by
One-Euro filters (position and orientation), the trigger becomes the grip and the START button (the
middle one) asks for a reset on each press. :class:`HydraReader` runs it on a device in a thread,
writing into the client's latest-value slot at the device's own report rate.

:func:`motion_mode` switches the device to motion mode and always back to gamepad mode, on a
normal exit, an error or Ctrl-C (the caller turns SIGINT/SIGTERM into a normal stop).
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from server.bridges.calibration import Calibration
from server.bridges.client import ClientConfig, ClientStats, InputSlot, PoseSample, run_bridge
from server.bridges.errors import BridgeError
from server.bridges.filters import OneEuroConfig, OneEuroFilter, OneEuroQuaternionFilter
from server.bridges.hid import HidrawDevice, Ioctl, find_hidraw
from server.bridges.hydra_report import (
    DATA_INTERFACE,
    GAMEPAD_MODE_REPORT,
    HANDS,
    MOTION_MODE_REPORT,
    PRODUCT_ID,
    REPORT_SIZE,
    VENDOR_ID,
    ControllerState,
    HydraButton,
    SequenceTracker,
    decode_report,
)

log = logging.getLogger(__name__)

RESEND_MOTION_AFTER_S = 5.0
"""No motion report for this long after switching: send the motion-mode report again (as Monado does)."""


@dataclass(frozen=True)
class HydraOptions:
    """How the bridge reads the Hydra. Filter ``beta`` per m/s (position) and per rad/s (orientation)."""

    hand: str = "right"
    position_filter: OneEuroConfig = field(
        default_factory=lambda: OneEuroConfig(min_cutoff_hz=2.0, beta=10.0)
    )
    orientation_filter: OneEuroConfig = field(
        default_factory=lambda: OneEuroConfig(min_cutoff_hz=2.0, beta=1.0)
    )
    reset_button: HydraButton = HydraButton.START

    def __post_init__(self) -> None:
        if self.hand not in HANDS:
            raise ValueError(f"hand: expected one of {', '.join(HANDS)}, got {self.hand!r}")

    @property
    def controller_index(self) -> int:
        return HANDS.index(self.hand)


@dataclass
class TrackerStats:
    """Reports seen, undecodable ones skipped, and the sequence counter's record of losses."""

    reports: int = 0
    bad: int = 0
    sequence: SequenceTracker = field(default_factory=SequenceTracker)


class HydraTracker:
    """Motion reports -> hand targets in the world frame (pure: no I/O, times passed in).

    Without a ``calibration`` the first decoded pose becomes the reference, so the hand starts at
    the docking pose wherever the controller is held. ``fingers`` (a glove's latest values or None)
    is merged into each sample.
    """

    def __init__(
        self,
        calibration: Calibration | None = None,
        options: HydraOptions | None = None,
        fingers: Callable[[], tuple[float, float, float, float] | None] | None = None,
    ) -> None:
        self.calibration = calibration
        self.options = options or HydraOptions()
        self._fingers = fingers
        self._position_filter = OneEuroFilter(self.options.position_filter)
        self._orientation_filter = OneEuroQuaternionFilter(self.options.orientation_filter)
        self._buttons = HydraButton(0)
        self.stats = TrackerStats()

    def controller(self, report: bytes) -> ControllerState | None:
        """The chosen controller in ``report``, or None (counted) when the report cannot be decoded."""
        self.stats.reports += 1
        try:
            decoded = decode_report(report)
        except ValueError as exc:
            self.stats.bad += 1
            log.debug("skipped a report: %s", exc)
            return None
        lost = self.stats.sequence.update(decoded.sequence)
        if lost:
            log.debug("%d Hydra reports dropped before sequence %d", lost, decoded.sequence)
        return decoded.controllers[self.options.controller_index]

    def process(self, report: bytes, t: float) -> tuple[PoseSample | None, bool]:
        """The hand target for a report read at time ``t`` (s, monotonic) and whether the reset
        button was just pressed."""
        state = self.controller(report)
        if state is None:
            return None, False
        if self.calibration is None:
            self.calibration = Calibration.capture(state.position[None], state.quaternion[None])
            log.warning("no calibration: the controller's first pose is taken as the docking pose")
        position, quaternion = self.calibration.apply(state.position, state.quaternion)
        position = self._position_filter(position, t)
        quaternion = self._orientation_filter(quaternion, t)
        pressed = bool(state.buttons & self.options.reset_button) and not (
            self._buttons & self.options.reset_button
        )
        self._buttons = state.buttons
        fingers = self._fingers() if self._fingers is not None else None
        sample = PoseSample(
            position=(float(position[0]), float(position[1]), float(position[2])),
            quaternion=(
                float(quaternion[0]),
                float(quaternion[1]),
                float(quaternion[2]),
                float(quaternion[3]),
            ),
            grip=float(np.clip(state.trigger, 0.0, 1.0)),
            fingers=fingers,
        )
        return sample, pressed


def open_hydra(device: Path | None, ioctl: Ioctl = fcntl.ioctl) -> HidrawDevice:
    """Open the Hydra's data interface: ``device`` if given, else the one found in sysfs."""
    path = device or find_hidraw(VENDOR_ID, PRODUCT_ID, DATA_INTERFACE)
    return HidrawDevice(path, REPORT_SIZE, VENDOR_ID, PRODUCT_ID, ioctl=ioctl)


@contextlib.contextmanager
def motion_mode(device: HidrawDevice) -> Iterator[HidrawDevice]:
    """Switch ``device`` to motion mode for the ``with`` block, and back to gamepad mode after it."""
    device.send_feature(MOTION_MODE_REPORT)
    try:
        yield device
    finally:
        try:
            device.send_feature(GAMEPAD_MODE_REPORT)
        except BridgeError as exc:
            log.error("could not restore the Hydra's gamepad mode: %s", exc)


class HydraReader:
    """Reads reports in a thread and writes the tracker's samples into ``slot``."""

    def __init__(
        self,
        device: HidrawDevice,
        tracker: HydraTracker,
        slot: InputSlot,
        clock=time.monotonic,
        resend_after_s: float = RESEND_MOTION_AFTER_S,
    ) -> None:
        self.device = device
        self.resend_after_s = resend_after_s
        self.tracker = tracker
        self.slot = slot
        self._clock = clock
        self._stop = threading.Event()
        self.error: BaseException | None = None
        self.motion_resends = 0
        self._thread = threading.Thread(target=self._run, name="hydra", daemon=True)

    def start(self) -> HydraReader:
        self._thread.start()
        return self

    def _run(self) -> None:
        last_pose = self._clock()
        try:
            while not self._stop.is_set():
                report = self.device.read_report(timeout=0.1)
                now = self._clock()
                sample, reset = (None, False) if report is None else self.tracker.process(report, now)
                if sample is None:
                    if now - last_pose > self.resend_after_s:
                        self.motion_resends += 1
                        log.warning("no motion reports from the Hydra yet; switching it to motion mode again")
                        self.device.send_feature(MOTION_MODE_REPORT)
                        last_pose = now
                    continue
                last_pose = now
                if reset:
                    self.slot.request_reset()
                self.slot.put(sample)
        except BaseException as exc:  # handed to the main thread, which reports it
            self.error = exc
            self.slot.close()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)


def stream_hydra(
    device: HidrawDevice,
    tracker: HydraTracker,
    config: ClientConfig,
    out: TextIO | None = None,
    on_message: Callable[[object], None] | None = None,
    stop_when: threading.Event | None = None,
) -> ClientStats:
    """Stream ``device`` (already in motion mode) into the session until Ctrl-C, ``stop_when`` or a
    device error (raised here, after the client has closed)."""
    slot = InputSlot()
    reader = HydraReader(device, tracker, slot).start()
    try:
        stats = run_bridge(config, slot, out=out, on_message=on_message, stop_when=stop_when)
    finally:
        reader.stop()
    if reader.error is not None:
        raise reader.error
    return stats


def capture_calibration(
    device: HidrawDevice, hand: str, samples: int = 60, timeout_s: float = 10.0
) -> Calibration:
    """Average ``samples`` poses of the ``hand`` controller (held at the docking pose) into a
    calibration; :class:`BridgeError` if they do not arrive within ``timeout_s``."""
    tracker = HydraTracker(calibration=None, options=HydraOptions(hand=hand))
    positions, quaternions = [], []
    deadline = time.monotonic() + timeout_s
    while len(positions) < samples:
        if time.monotonic() > deadline:
            raise BridgeError(
                f"only {len(positions)} of {samples} Hydra reports arrived in {timeout_s:.0f} s; is the base "
                "station plugged in and the controller awake (press a button)?"
            )
        report = device.read_report(timeout=0.1)
        state = None if report is None else tracker.controller(report)
        if state is not None:
            positions.append(state.position)
            quaternions.append(state.quaternion)
    return Calibration.capture(np.array(positions), np.array(quaternions))
