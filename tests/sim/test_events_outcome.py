"""Debouncing, event frames and the outcome judge's rules."""

from __future__ import annotations

import numpy as np
import pytest

from sim.config import KitchenConfig, PhaseSelect
from sim.episode import Event, EventKind, FailureKind, HeldObject, Outcome
from sim.events import Debounced, EventDetector, Sensors, frame_index_at
from sim.kitchen import KitchenState
from sim.outcome import judge_flip, judge_pour


def test_debounce_ignores_flicker_and_switches_after_n_steps():
    d = Debounced(3)
    assert [d.update(v) for v in (True, False, True, True)] == [None, None, None, None]
    assert d.update(True) is True and d.value
    assert d.update(False) is None and d.update(True) is None  # a one-step drop is ignored


def test_frame_index_is_the_60_hz_frame():
    assert frame_index_at(0.0) == 0 and frame_index_at(1 / 60) == 1 and frame_index_at(0.999) == 59


def test_lift_turn_land_sequence_from_sensor_readings():
    det = EventDetector(KitchenConfig().events)
    seq = []
    t = 0.0
    for bottom, touch, up, speed in (
        [(0.0, True, 1.0, 0.0)] * 10
        + [(0.05, False, 0.2, 0.5)] * 10
        + [(0.06, False, -0.9, 0.5)] * 10
        + [(0.0, True, -1.0, 0.01)] * 10
    ):
        t += 1 / 240
        s = Sensors(t=t, pancake_present=True, pancake_bottom_z=bottom, pancake_touches_griddle=touch,
                    pancake_up_z=up, pancake_speed=speed)  # fmt: skip
        seq += [e.kind for e in det.update(s)]
    assert seq == [EventKind.PANCAKE_LIFTED, EventKind.PANCAKE_TURNED, EventKind.PANCAKE_LANDED]


def state(**kw) -> KitchenState:
    z3, q = np.zeros(3), np.array([1.0, 0, 0, 0])
    base = dict(
        t=10.0, frame_index=600, hand_pos=z3, hand_quat=q, hand_lin_vel=z3, hand_ang_vel=z3, target_pos=z3,
        target_quat=q, grip=0.0, fingers=np.zeros(4), held=HeldObject.NONE, cup_pos=z3, cup_quat=q, cup_load=0.0,
        spatula_pos=z3, spatula_quat=q, blade_pitch=0.0, blade_bend=0.0, pancake_present=True,
        pancake_pos=np.array([0.0, 0.0, 0.007]), pancake_quat=q, pancake_up_z=-1.0, pancake_speed=0.0,
        pancake_touches_griddle=True, pancake_on_griddle_xy=True,
    )  # fmt: skip
    base.update(kw)
    return KitchenState(**base)


def ev(kind, t, **data):
    return Event(kind, t, int(t * 60), data)


CFG = KitchenConfig(phase=PhaseSelect.BOTH)
GRASP = ev(EventKind.SPATULA_GRASPED, 1.0)


@pytest.mark.parametrize(
    "st,events,expected",
    [
        (state(), [GRASP], None),
        (state(pancake_up_z=1.0), [GRASP], FailureKind.NOT_TURNED),
        (
            state(pancake_on_griddle_xy=False),
            [GRASP, ev(EventKind.PANCAKE_OFF_GRIDDLE, 3.0)],
            FailureKind.PUSHED_OFF,
        ),
        (
            state(pancake_on_griddle_xy=False),
            [GRASP, ev(EventKind.PANCAKE_LIFTED, 2.0), ev(EventKind.PANCAKE_OFF_GRIDDLE, 3.0)],
            FailureKind.FELL_OFF,
        ),
        (
            state(pancake_up_z=1.0),
            [GRASP, ev(EventKind.OBJECT_DROPPED, 2.0, object="spatula")],
            FailureKind.SPATULA_DROPPED,
        ),
        (state(aborted=True, abort_reason="x"), [GRASP], FailureKind.ABORTED),
    ],
)
def test_flip_judge(st, events, expected):
    r = judge_flip(CFG, st, events)
    assert r.failure is expected
    assert r.outcome is (Outcome.OK if expected is None else Outcome.FAILED)


def test_flip_not_attempted_without_spatula_or_pancake():
    assert judge_flip(CFG, state(), []).outcome is Outcome.NOT_ATTEMPTED
    assert judge_flip(CFG, state(pancake_present=False), [GRASP]).outcome is Outcome.NOT_ATTEMPTED


def formed(diameter, blobs=1, over_edge=False):
    return ev(EventKind.PANCAKE_FORMED, 5.0, diameter=diameter, blobs=blobs, over_edge=over_edge)


@pytest.mark.parametrize(
    "on,spilled,events,expected",
    [
        (500, 10, [formed(0.11)], None),
        (500, 200, [formed(0.11)], FailureKind.SPILLED),
        (20, 480, [], FailureKind.MISSED_GRIDDLE),
        (500, 0, [formed(0.05)], FailureKind.TOO_LITTLE),
        (500, 0, [formed(0.2)], FailureKind.TOO_MUCH),
        (500, 0, [formed(0.11, over_edge=True)], FailureKind.TOO_MUCH),
        (500, 0, [formed(0.11, blobs=2)], FailureKind.TORN),
    ],
)
def test_pour_judge(on, spilled, events, expected):
    st = state(fluid_on_griddle=on, fluid_spilled=spilled)
    r = judge_pour(CFG, st, events, poured=on + spilled, total=on + spilled)
    assert r.failure is expected


def test_pour_not_attempted_when_nothing_poured():
    assert judge_pour(CFG, state(), [], poured=0, total=800).outcome is Outcome.NOT_ATTEMPTED


def test_pour_started_and_stopped_once_from_a_draining_cup():
    det = EventDetector(KitchenConfig().events)
    kinds, t = [], 0.0
    counts = [700] * 100 + [700 - i // 4 for i in range(800)] + [500] * 200
    for n in counts:
        t += 1 / 240
        kinds += [e.kind for e in det.update(Sensors(t=t, fluid_in_cup=n))]
    assert kinds == [EventKind.POUR_STARTED, EventKind.POUR_STOPPED]
