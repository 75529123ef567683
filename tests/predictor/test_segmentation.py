"""Segmentation by events: labels, failure frames, unwrapping, and clear errors on bad episodes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pyarrow as pa
import pytest

from predictor.segmentation import ONSET_EVENTS, extract_segments, unwrap_sequence
from predictor.synthetic import SyntheticEpisode, euler_to_quat, make_episode
from sim.episode import EventKind, Phase, quat_to_euler, unwrap_angles


def test_segments_match_the_events(flip_episodes, flip_segments):
    assert len(flip_segments) == len(flip_episodes)
    for ep, seg in zip(flip_episodes, flip_segments, strict=True):
        grasp = next(e for e in ep.events if e.kind is EventKind.SPATULA_GRASPED)
        release = next(e for e in ep.events if e.kind is EventKind.SPATULA_RELEASED)
        assert seg.start_frame == grasp.frame_index
        assert seg.n_frames == release.frame_index - grasp.frame_index
        assert seg.failed == (ep.meta.result(Phase.FLIP).failure is not None)
        assert seg.group == ep.meta.player_params["style"]
        if seg.failed:
            off = next(e for e in ep.events if e.kind is EventKind.PANCAKE_OFF_GRIDDLE)
            assert seg.failure_frame == off.frame_index - grasp.frame_index
        else:
            assert seg.failure_frame is None
    assert extract_segments(flip_episodes, "pour") == []


@pytest.mark.parametrize("phase", ["pour", "flip"])
def test_the_onset_frame_is_the_first_onset_event_inside_the_segment(phase):
    """The onset (the pour's start, the blade under the pancake) is read from the events, relative to
    the segment's start; an onset outside the segment or none at all gives None."""
    ep = make_episode(phase, True, "s", np.random.default_rng(5))
    kind = ONSET_EVENTS[Phase(phase)]
    onset = next(e for e in ep.events if e.kind is kind)
    (seg,) = extract_segments([ep], phase)
    assert 0 < seg.onset_frame == onset.frame_index - seg.start_frame < seg.failure_frame
    later = dataclasses.replace(onset, frame_index=onset.frame_index + 5)
    twice = SyntheticEpisode(ep.meta, ep.frames, [*ep.events, later])
    assert extract_segments([twice], phase)[0].onset_frame == seg.onset_frame
    for events in (
        [e for e in ep.events if e.kind is not kind],
        [dataclasses.replace(e, frame_index=seg.start_frame - 1) if e.kind is kind else e for e in ep.events],
    ):
        (none,) = extract_segments([SyntheticEpisode(ep.meta, ep.frames, events)], phase)
        assert none.onset_frame is None and none.failure_frame == seg.failure_frame


def test_unwrap_sequence_equals_framewise_unwrap():
    rng = np.random.default_rng(1)
    raw = np.cumsum(rng.normal(0, 0.9, (200, 3)), axis=0)
    wrapped = (raw + np.pi) % (2 * np.pi) - np.pi
    expected = [wrapped[0]]
    for row in wrapped[1:]:
        expected.append(unwrap_angles(expected[-1], row))
    np.testing.assert_allclose(unwrap_sequence(wrapped), np.array(expected), atol=1e-12)


def test_euler_to_quat_inverts_quat_to_euler():
    rng = np.random.default_rng(2)
    e = rng.uniform([-3, -1.4, -3], [3, 1.4, 3], (50, 3))
    np.testing.assert_allclose(quat_to_euler(euler_to_quat(e)), e, atol=1e-9)


def _with_nan(episode: SyntheticEpisode, frame: int) -> SyntheticEpisode:
    col = episode.frames.column("hand_pos").to_pylist()
    col[frame] = [0.0, float("nan"), 0.0]
    idx = episode.frames.schema.get_field_index("hand_pos")
    table = episode.frames.set_column(
        idx, episode.frames.schema.field(idx), pa.array(col, episode.frames.schema.field(idx).type)
    )
    return SyntheticEpisode(episode.meta, table, episode.events)


def test_nan_frames_raise_value_error():
    ep = make_episode("flip", False, "s", np.random.default_rng(4))
    bad = _with_nan(ep, 30)
    with pytest.raises(ValueError, match=f"episode {ep.meta.episode_id}: non-finite hand_pos at frame 30"):
        extract_segments([bad], "flip")


def test_too_short_segments_raise_or_are_skipped():
    ep = make_episode("flip", False, "s", np.random.default_rng(5))
    with pytest.raises(ValueError, match="fewer than min_frames=1000"):
        extract_segments([ep], "flip", min_frames=1000)
    assert extract_segments([ep], "flip", min_frames=1000, skip_short=True) == []
