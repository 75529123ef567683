"""The live failure predictor of a session: the online detector per active segment.

Segments are cut as the predictor cuts them (:data:`sim.episode.SEGMENT_BOUNDS`: the pour from the
cup's grasp to its release, the flip from the spatula's grasp to its release). While one is open,
every recorded 60 Hz frame's hand position (m) and Euler angles (rad, unwrapped over the episode as
the recorder stores them) go to that segment's :class:`~predictor.online.OnlineDetector`; the first
time its score exceeds the model's threshold in the segment an :class:`~server.protocol.Alert` is
raised. Segments without a model run without alerts. Which model a new session uses is
:class:`server.live_models.ModelRegistry`'s answer (store, model dir, packaged default).
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from predictor.online import DetectorSpec, OnlineDetector
from predictor.persistence import load_detector
from server.protocol import Alert
from sim.config import PhaseSelect
from sim.episode import SEGMENT_BOUNDS, Event, Phase, quat_to_euler, unwrap_angles

log = logging.getLogger(__name__)

_BACKLOG = 4
"""Frames kept for a segment whose opening event names a frame already recorded (events carry the
frame of their time, which the command's step has passed)."""


def segments_of(phase: PhaseSelect | str) -> list[Phase]:
    """The segments an episode of ``phase`` plays."""
    phase = PhaseSelect(phase)
    return {
        PhaseSelect.POUR: [Phase.POUR],
        PhaseSelect.FLIP: [Phase.FLIP],
        PhaseSelect.BOTH: [Phase.POUR, Phase.FLIP],
    }[phase]


def load_models(paths: Mapping[str, str]) -> dict[Phase, DetectorSpec]:
    """Load model files per segment name; a file that fails to load is logged and skipped."""
    specs: dict[Phase, DetectorSpec] = {}
    for segment, path in paths.items():
        try:
            specs[Phase(segment)] = load_detector(Path(path))
        except (OSError, ValueError) as exc:
            log.error("cannot load the %s model, running without its alerts: %s", segment, exc)
    return specs


class LivePredictor:
    """Scores a session's frames as they are recorded and raises at most one alert per segment."""

    def __init__(self, specs: Mapping[Phase, DetectorSpec]) -> None:
        self.specs = dict(specs)
        self._detectors: dict[Phase, OnlineDetector] = {p: s.new_session() for p, s in self.specs.items()}
        self.reset()

    def reset(self) -> None:
        """A new episode: no segment open, Euler angles unwrapped afresh."""
        self._open: dict[Phase, int] = {}  # segment -> first frame index
        self._alerted: set[Phase] = set()
        self._euler: np.ndarray | None = None
        self._recent: deque[tuple[int, float, np.ndarray, np.ndarray]] = deque(maxlen=_BACKLOG)
        self.score: float | None = None

    def on_events(self, events: Sequence[Event]) -> list[Alert]:
        """Open and close segments by their bounding events; returns alerts of frames already recorded."""
        alerts = []
        for event in events:
            for segment, (start, end) in SEGMENT_BOUNDS.items():
                if segment not in self._detectors:
                    continue
                if event.kind is start and segment not in self._open:
                    self._open[segment] = event.frame_index
                    self._detectors[segment].reset()
                    self._alerted.discard(segment)
                    for frame in list(self._recent):  # frames of the segment already recorded
                        alert = self._push(segment, *frame) if frame[0] >= event.frame_index else None
                        if alert is not None:
                            alerts.append(alert)
                elif event.kind is end and segment in self._open:
                    del self._open[segment]
                    self.score = None
        return alerts

    def segment_scores(self) -> dict[str, float | None]:
        """The current score of every segment with a model (None while the segment is not open)."""
        return {p.value: (self.score if p in self._open else None) for p in self._detectors}

    def on_frame(
        self, frame_index: int, t: float, hand_pos: np.ndarray, hand_quat: np.ndarray
    ) -> list[Alert]:
        """Feed one recorded frame (hand position (3,) m, quaternion (4,) wxyz); returns new alerts."""
        euler = quat_to_euler(hand_quat)
        if self._euler is not None:
            euler = unwrap_angles(self._euler, euler)
        self._euler = euler
        self._recent.append((frame_index, t, hand_pos, euler))
        alerts = []
        for segment in self._open:
            alert = self._push(segment, frame_index, t, hand_pos, euler)
            if alert is not None:
                alerts.append(alert)
        return alerts

    def _push(
        self, segment: Phase, frame_index: int, t: float, pos: np.ndarray, euler: np.ndarray
    ) -> Alert | None:
        detector = self._detectors[segment]
        self.score = detector.push(pos, euler)
        if not detector.triggered or segment in self._alerted:
            return None
        self._alerted.add(segment)
        return Alert(
            segment=segment.value,
            t=t,
            frame_index=frame_index,
            score=self.score,
            threshold=detector.spec.threshold,
            position=tuple(float(v) for v in pos),
        )
