"""The flip on the real engine: the scripted motion only moves the hand, physics decides the outcome."""

from __future__ import annotations

import math

import pytest

from sim.episode import EventKind, FailureKind, Outcome, Phase
from sim.motions import play_flip


def kinds(kitchen):
    return [e.kind for e in kitchen.events]


def test_flat_moderate_slide_flips_the_pancake(flip_kitchen):
    (result,) = play_flip(flip_kitchen, math.radians(4), 0.3, seed=0)
    assert result.phase is Phase.FLIP
    assert result.outcome is Outcome.OK, result
    st = flip_kitchen.state
    assert st.pancake_up_z < -0.9 and st.pancake_touches_griddle and st.pancake_on_griddle_xy
    ev = kinds(flip_kitchen)
    for k in (
        EventKind.SPATULA_GRASPED,
        EventKind.SPATULA_TOUCHES_GRIDDLE,
        EventKind.BLADE_UNDER_PANCAKE,
        EventKind.PANCAKE_LIFTED,
        EventKind.PANCAKE_TURNED,
        EventKind.PANCAKE_LANDED,
    ):
        assert k in ev, k
    assert EventKind.PANCAKE_OFF_GRIDDLE not in ev
    assert (
        ev.index(EventKind.BLADE_UNDER_PANCAKE)
        < ev.index(EventKind.PANCAKE_LIFTED)
        < ev.index(EventKind.PANCAKE_TURNED)
    )


def test_steep_blade_pushes_the_pancake_off(flip_kitchen):
    (result,) = play_flip(flip_kitchen, math.radians(30), 0.1, seed=0)
    assert result.failure is FailureKind.PUSHED_OFF, result
    assert EventKind.PANCAKE_OFF_GRIDDLE in kinds(flip_kitchen)
    assert EventKind.PANCAKE_LIFTED not in kinds(flip_kitchen)
    assert not flip_kitchen.state.pancake_on_griddle_xy


def test_very_fast_slide_fails(flip_kitchen):
    (result,) = play_flip(flip_kitchen, math.radians(12), 3.0, seed=0)
    assert result.outcome is Outcome.FAILED, result
    assert result.failure in (FailureKind.FELL_OFF, FailureKind.PUSHED_OFF, FailureKind.NOT_TURNED)


def test_opening_the_hand_mid_flip_drops_the_spatula(flip_kitchen):
    (result,) = play_flip(flip_kitchen, math.radians(4), 0.3, seed=0, release_at=3.0)
    assert result.failure is FailureKind.SPATULA_DROPPED, result
    ev = kinds(flip_kitchen)
    assert EventKind.SPATULA_RELEASED in ev and EventKind.OBJECT_DROPPED in ev
    released = next(e for e in flip_kitchen.events if e.kind is EventKind.SPATULA_RELEASED)
    assert released.data["reason"] == "opened"
    assert flip_kitchen.state.held.value == "none"


@pytest.mark.parametrize("angle,speed", [(4, 0.3)])
def test_blade_bends_when_pressed_on_the_griddle(flip_kitchen, angle, speed):
    bends = []
    original = flip_kitchen.step

    def spy(cmd):
        r = original(cmd)
        bends.append(r.state.blade_bend)
        return r

    flip_kitchen.step = spy
    try:
        play_flip(flip_kitchen, math.radians(angle), speed, seed=0)
    finally:
        del flip_kitchen.step
    assert max(bends) > 0.01  # rad: the hinge spring gives when the blade is pressed down
