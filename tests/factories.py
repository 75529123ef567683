"""Factories of valid episode data for tests (frames, events, metadata)."""

from __future__ import annotations

import math

from sim.episode import EpisodeMeta, Event, EventKind, Frame, HeldObject


def make_frame(i: int, rate_hz: float = 60.0) -> Frame:
    """A valid frame whose values vary with ``i`` (a hand circling over the griddle)."""
    t = i / rate_hz
    angle = 0.5 * t
    return Frame(
        t=t,
        frame_index=i,
        hand_pos=(0.1 * math.cos(angle), 0.1 * math.sin(angle), 0.2 + 0.01 * i / rate_hz),
        hand_quat=(math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)),
        hand_euler=(0.0, 0.0, angle),
        target_pos=(0.1 * math.cos(angle), 0.1 * math.sin(angle), 0.2),
        target_quat=(math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)),
        grip=min(1.0, t / 2),
        fingers=(0.1, 0.2, 0.3, 0.4),
        held_object=HeldObject.CUP if i >= 30 else HeldObject.NONE,
        cup_pos=(0.2, 0.0, 0.05),
        fluid_in_cup=max(0, 1000 - i),
        fluid_on_griddle=i,
    )


def make_frames(n: int, start: int = 0) -> list[Frame]:
    return [make_frame(i) for i in range(start, start + n)]


def make_events(n_frames: int) -> list[Event]:
    return [
        Event(EventKind.EPISODE_STARTED, 0.0, 0, {}),
        Event(EventKind.CUP_GRASPED, 30 / 60, 30, {"links": ["thumb_tip", "index_tip"]}),
        Event(EventKind.CUP_RELEASED, (n_frames - 1) / 60, n_frames - 1, {"height_m": 0.12}),
    ]


def make_meta(**overrides) -> EpisodeMeta:
    values = {"player": "tester", "device": "scripted", "seed": 7, "scene_config": {"phases": ["pour"]}}
    values.update(overrides)
    return EpisodeMeta(**values)
