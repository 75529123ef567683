"""Segmentation by semantic events: one labelled pose sequence per episode and phase.

The pour is the segment from the cup's grasp to its release, the flip the segment from the
spatula's grasp to its release (:data:`sim.episode.SEGMENT_BOUNDS`). The label is the phase's
judged outcome in the episode's metadata; episodes whose phase was not judged, or whose phase has
no segment, are left out. The predictor reads only the episode data model: any object with
``meta`` (:class:`~sim.episode.EpisodeMeta`), ``frames`` (a :data:`~sim.episode.FRAME_SCHEMA` table)
and ``events`` (a list of :class:`~sim.episode.Event`) will do (the store's ``StoredEpisode``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import pyarrow as pa

from sim.episode import (
    EpisodeMeta,
    Event,
    EventKind,
    FailureKind,
    Outcome,
    Phase,
    cut_segments,
    frame_arrays,
)

FAILURE_EVENTS: dict[Phase, tuple[EventKind, ...]] = {
    Phase.POUR: (EventKind.BATTER_SPILLED,),
    Phase.FLIP: (EventKind.PANCAKE_OFF_GRIDDLE, EventKind.OBJECT_DROPPED),
}
"""Events that mark the moment a phase visibly fails; detection lead time is measured to the first
of them in the segment (when a failed segment has none, to the segment's end)."""

ONSET_EVENTS: dict[Phase, EventKind] = {
    Phase.POUR: EventKind.POUR_STARTED,
    Phase.FLIP: EventKind.BLADE_UNDER_PANCAKE,
}
"""The event at which each phase's action begins in earnest: the cup starts to pour, the blade gets
under the pancake. Spills and misses are decided a fraction of a second after the pour starts
(``benchmarks/pour_onset.py``), so a detector trained on the frames around it
(:class:`predictor.training.OutcomePredictor`'s ``onset_window``) learns what the approach to a failed
pour looks like. Only training reads it: online, the detector sees poses alone."""


class EpisodeLike(Protocol):
    """What the predictor needs of an episode (the store's ``StoredEpisode`` satisfies it)."""

    meta: EpisodeMeta
    frames: pa.Table
    events: Sequence[Event]


@dataclass(frozen=True)
class SegmentRecord:
    """One labelled segment: the hand's pose over the frames ``[start_frame, start_frame + n)``.

    ``pos`` ``(n, 3)`` m and ``euler`` ``(n, 3)`` rad (unwrapped) at ``rate_hz``; ``failed`` is the
    label; ``failure_frame`` is the frame of the failure event relative to ``start_frame`` (it may
    lie after the segment's end; None for successes); ``onset_frame`` is the frame of the phase's first
    :data:`ONSET_EVENTS` event inside the segment, relative to ``start_frame`` (None when the segment
    holds none); ``group`` is the cross-validation group
    (player style or player), never shared between training and test folds; ``dataset`` the
    dataset its episode was recorded for.
    """

    episode_id: str
    group: str
    phase: Phase
    failed: bool
    failure: FailureKind | None
    pos: np.ndarray
    euler: np.ndarray
    rate_hz: float
    start_frame: int
    failure_frame: int | None
    player_params: Mapping[str, Any] = field(default_factory=dict)
    dataset: str = ""
    onset_frame: int | None = None

    @property
    def n_frames(self) -> int:
        return int(self.pos.shape[0])


def unwrap_sequence(angles: np.ndarray) -> np.ndarray:
    """Angles ``(n, k)`` rad unwrapped along axis 0 exactly as :func:`sim.episode.unwrap_angles`
    would do frame by frame (each frame moved by multiples of 2 pi to lie within pi of the last)."""
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape[0] < 2:
        return angles.copy()
    two_pi = 2.0 * np.pi
    steps = np.round(-np.diff(angles, axis=0) / two_pi)
    shift = np.concatenate([np.zeros((1, angles.shape[1])), np.cumsum(steps, axis=0)])
    return angles + two_pi * shift


def group_of(meta: EpisodeMeta, group_key: str = "style") -> str:
    """The cross-validation group of an episode: ``player_params[group_key]`` when the scripted
    player recorded it, else the player's name."""
    value = meta.player_params.get(group_key)
    return str(value) if value is not None else meta.player


def extract_segments(
    episodes: Sequence[EpisodeLike],
    phase: Phase | str,
    group_key: str = "style",
    min_frames: int = 10,
    skip_short: bool = False,
) -> list[SegmentRecord]:
    """The labelled segments of ``phase`` in ``episodes`` (the first segment of each episode).

    Raises ``ValueError`` for a non-finite pose value (naming the episode, column and frame) and
    for a segment shorter than ``min_frames`` frames, unless ``skip_short`` leaves such segments out.
    """
    phase = Phase(phase)
    if min_frames < 2:
        raise ValueError(f"min_frames: must be >= 2, got {min_frames}")
    records = []
    for episode in episodes:
        meta = episode.meta
        result = meta.result(phase)
        if result is None or result.outcome is Outcome.NOT_ATTEMPTED:
            continue
        n_total = episode.frames.num_rows
        segments = cut_segments(episode.events, phase, n_total)
        if not segments:
            continue
        seg = segments[0]
        if seg.length < min_frames:
            if skip_short:
                continue
            raise ValueError(
                f"episode {meta.episode_id}: the {phase.value} segment has {seg.length} frames, "
                f"fewer than min_frames={min_frames}; pass skip_short=True to leave such episodes out"
            )
        if seg.end_frame > n_total:
            raise ValueError(
                f"episode {meta.episode_id}: segment ends at frame {seg.end_frame} but the episode has "
                f"{n_total} frames"
            )
        arrays = frame_arrays(episode.frames.slice(seg.start_frame, seg.length))
        for column in ("hand_pos", "hand_euler"):
            bad = ~np.isfinite(arrays[column])
            if bad.any():
                row = int(np.argwhere(bad)[0][0])
                raise ValueError(
                    f"episode {meta.episode_id}: non-finite {column} at frame {seg.start_frame + row}"
                )
        failed = result.outcome is Outcome.FAILED
        failure_frame = None
        if failed:
            kinds = FAILURE_EVENTS[phase]
            marks = [
                e.frame_index for e in episode.events if e.kind in kinds and e.frame_index >= seg.start_frame
            ]
            failure_frame = (min(marks) if marks else seg.end_frame) - seg.start_frame
        onsets = [
            e.frame_index
            for e in episode.events
            if e.kind is ONSET_EVENTS[phase] and seg.start_frame <= e.frame_index < seg.end_frame
        ]
        records.append(
            SegmentRecord(
                episode_id=meta.episode_id,
                group=group_of(meta, group_key),
                phase=phase,
                failed=failed,
                failure=result.failure,
                pos=np.ascontiguousarray(arrays["hand_pos"], dtype=np.float64),
                euler=unwrap_sequence(arrays["hand_euler"]),
                rate_hz=float(meta.frame_rate_hz),
                start_frame=seg.start_frame,
                failure_frame=failure_frame,
                player_params=dict(meta.player_params),
                dataset=meta.dataset,
                onset_frame=min(onsets) - seg.start_frame if onsets else None,
            )
        )
    return records
