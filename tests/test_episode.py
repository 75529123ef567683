"""The episode data model: validation names the bad field; conversions are lossless."""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import pytest
from factories import make_frame, make_frames

from sim.episode import (
    FRAME_SCHEMA,
    EpisodeMeta,
    Event,
    EventKind,
    FailureKind,
    Frame,
    Outcome,
    Phase,
    PhaseResult,
    Segment,
    cut_segments,
    frame_arrays,
    frames_to_table,
    overall_outcome,
    quat_to_euler,
    table_to_frames,
    unwrap_angles,
    validate_frame_table,
)


def _frame_kwargs(**overrides):
    kwargs = make_frame(3).to_row()
    kwargs.update(overrides)
    return kwargs


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("hand_pos", (0.0, math.nan, 0.1), "hand_pos: non-finite"),
        ("target_pos", (0.0, 0.0, math.inf), "target_pos: non-finite"),
        ("hand_pos", (0.0, 0.1), r"hand_pos: expected shape \(3,\)"),
        ("hand_quat", (1.0, 0.0, 0.0), r"hand_quat: expected shape \(4,\)"),
        ("hand_quat", (0.9, 0.0, 0.0, 0.0), "hand_quat: quaternion"),
        ("cup_quat", (0.0, 0.0, 0.0, 0.0), "cup_quat: quaternion"),
        ("grip", 1.5, "grip: 1.5 is above"),
        ("grip", math.nan, "grip: non-finite"),
        ("t", -0.1, "t: -0.1 is below"),
        ("fluid_spilled", -1, "fluid_spilled: must be >= 0"),
        ("fluid_in_cup", 2.5, "fluid_in_cup: expected an integer"),
        ("held_object", "pan", "held_object: unknown HeldObject 'pan'"),
        ("fingers", (0.0, 0.0, 2.0, 0.0), "fingers: value 2"),
        ("hand_euler", "abc", "hand_euler"),
    ],
)
def test_invalid_frame_raises_value_error_naming_the_field(field, value, message):
    with pytest.raises(ValueError, match=message):
        Frame(**_frame_kwargs(**{field: value}))


def test_frames_round_trip_through_arrow_exactly():
    frames = make_frames(50)
    table = frames_to_table(frames)
    assert table.schema.equals(FRAME_SCHEMA)
    assert table_to_frames(table) == frames
    arrays = frame_arrays(table)
    assert arrays["hand_pos"].shape == (50, 3)
    assert arrays["hand_quat"].shape == (50, 4)
    assert arrays["grip"].shape == (50,)
    np.testing.assert_array_equal(arrays["frame_index"], np.arange(50))


def test_validate_frame_table_rejects_bad_columns():
    table = frames_to_table(make_frames(5))
    bad_quat = table.set_column(
        table.schema.get_field_index("hand_quat"),
        FRAME_SCHEMA.field("hand_quat"),
        pa.array([[2.0, 0.0, 0.0, 0.0]] * 5, FRAME_SCHEMA.field("hand_quat").type),
    )
    with pytest.raises(ValueError, match="hand_quat"):
        validate_frame_table(bad_quat)
    with pytest.raises(ValueError, match="lacks the columns"):
        validate_frame_table(table.drop_columns(["grip"]))
    nan_pos = table.set_column(
        table.schema.get_field_index("hand_pos"),
        FRAME_SCHEMA.field("hand_pos"),
        pa.array([[0.0, math.nan, 0.0]] * 5, FRAME_SCHEMA.field("hand_pos").type),
    )
    with pytest.raises(ValueError, match="hand_pos: non-finite"):
        validate_frame_table(nan_pos)
    assert validate_frame_table(table).num_rows == 5


def test_event_validation_and_round_trip():
    event = Event(EventKind.BATTER_SPILLED, 1.5, 90, {"count": np.int64(12), "where": [0.1, 0.2]})
    assert event.data == {"count": 12, "where": [0.1, 0.2]}
    assert Event.from_dict(event.to_dict()) == event
    with pytest.raises(ValueError, match="kind: unknown EventKind 'exploded'"):
        Event("exploded", 0.0, 0)
    with pytest.raises(ValueError, match="t: event time"):
        Event(EventKind.CUP_GRASPED, math.nan, 0)
    with pytest.raises(ValueError, match=r"data\.x: non-finite"):
        Event(EventKind.CUP_GRASPED, 0.0, 0, {"x": math.inf})


def test_phase_results_and_overall_outcome():
    ok = PhaseResult(Phase.POUR, Outcome.OK)
    failed = PhaseResult("flip", "failed", "pushed_off")
    assert failed.failure is FailureKind.PUSHED_OFF
    assert overall_outcome([ok]) is Outcome.OK
    assert overall_outcome([ok, failed]) is Outcome.FAILED
    assert overall_outcome([]) is Outcome.NOT_ATTEMPTED
    with pytest.raises(ValueError, match="must name a failure kind"):
        PhaseResult(Phase.FLIP, Outcome.FAILED)
    with pytest.raises(ValueError, match="'spilled' is not a flip failure"):
        PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.SPILLED)
    with pytest.raises(ValueError, match="outcome: unknown Outcome 'great'"):
        PhaseResult(Phase.FLIP, "great")


def test_episode_meta_round_trip_and_validation():
    meta = EpisodeMeta(
        player="ann",
        device="hydra",
        seed=3,
        scene_config={"phases": ["pour", "flip"]},
        results=(
            PhaseResult(Phase.POUR, Outcome.OK),
            PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.FELL_OFF),
        ),
    )
    assert EpisodeMeta.from_dict(meta.to_dict()) == meta
    assert meta.outcome is Outcome.FAILED
    assert meta.result(Phase.FLIP).failure is FailureKind.FELL_OFF
    with pytest.raises(ValueError, match="status: unknown EpisodeStatus"):
        EpisodeMeta(status="running")
    with pytest.raises(ValueError, match="player"):
        EpisodeMeta(player="  ")
    with pytest.raises(ValueError, match="one result per phase"):
        EpisodeMeta(results=(PhaseResult(Phase.POUR, Outcome.OK), PhaseResult(Phase.POUR, Outcome.OK)))


def test_segments_are_cut_by_their_events():
    events = [
        Event(EventKind.CUP_GRASPED, 1.0, 60),
        Event(EventKind.CUP_RELEASED, 3.0, 180),
        Event(EventKind.SPATULA_GRASPED, 5.0, 300),
        Event(EventKind.SPATULA_RELEASED, 9.0, 540),
        Event(EventKind.CUP_GRASPED, 10.0, 600),
    ]
    assert cut_segments(events, Phase.POUR) == [
        Segment(Phase.POUR, 60, 180, EventKind.CUP_GRASPED, EventKind.CUP_RELEASED)
    ]
    pour = cut_segments(events, Phase.POUR, n_frames=700)
    assert [(s.start_frame, s.end_frame) for s in pour] == [(60, 180), (600, 700)]
    flip = cut_segments(events, Phase.FLIP)
    assert flip[0].length == 240
    assert flip[0].slice() == slice(300, 540)
    with pytest.raises(ValueError, match="end_frame"):
        Segment(Phase.FLIP, 10, 10, EventKind.SPATULA_GRASPED, EventKind.SPATULA_RELEASED)


def test_euler_angles_match_rotation_about_each_axis_and_unwrap():
    for axis in range(3):
        angle = 0.7
        q = np.zeros(4)
        q[0], q[1 + axis] = math.cos(angle / 2), math.sin(angle / 2)
        expected = np.zeros(3)
        expected[axis] = angle
        np.testing.assert_allclose(quat_to_euler(q), expected, atol=1e-12)
    # yaw sweeping through +-pi: raw angles jump by 2 pi, unwrapped ones do not
    yaws = np.linspace(2.5, 4.0, 40)
    qs = np.stack([np.cos(yaws / 2), 0 * yaws, 0 * yaws, np.sin(yaws / 2)], axis=1)
    raw = quat_to_euler(qs)
    assert np.max(np.abs(np.diff(raw[:, 2]))) > 6.0
    unwrapped = [raw[0]]
    for row in raw[1:]:
        unwrapped.append(unwrap_angles(unwrapped[-1], row))
    np.testing.assert_allclose(np.array(unwrapped)[:, 2], yaws, atol=1e-9)
