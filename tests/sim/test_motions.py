"""Key-pose interpolation: straight reaches, and turns about a pivot that keep a held point in place."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.motions import KeyPose, interpolate, open_hand_at, pose_between
from sim.players.humanize import Humanity, humanize
from sim.transforms import conjugate, from_axis_angle, multiply, rotate

DT = 1 / 60
PIVOT = np.array([0.1, 0.05, 0.08])  # m, e.g. a spatula handle's centre
ARM = np.array([-0.02, 0.0, 0.04])  # m, the palm's offset from it
Q0 = from_axis_angle((0.0, 1.0, 0.0), 0.25)


def _roll(rise: float = 0.0) -> tuple[KeyPose, KeyPose]:
    """Half a roll (0.999 pi, about the x axis) of a hand holding a point at PIVOT, which rises by
    ``rise`` m meanwhile."""
    turn = from_axis_angle((1.0, 0.0, 0.0), math.pi * 0.999)
    start = KeyPose(0.0, tuple(PIVOT + ARM), tuple(Q0), 1.0)
    end_pos = PIVOT + np.array([0.0, 0.0, rise]) + rotate(turn, ARM)
    end = KeyPose(0.5, tuple(end_pos), tuple(multiply(turn, Q0)), 1.0, pivot=tuple(PIVOT))
    return start, end


def _held_point(position, quat) -> np.ndarray:
    """Where the point held at PIVOT is for a hand at ``position``/``quat`` (world, m)."""
    return np.asarray(position) + rotate(multiply(quat, conjugate(Q0)), -ARM)


def test_a_straight_segment_interpolates_position_linearly():
    a = KeyPose(0.0, (0.0, 0.0, 0.2), (1.0, 0.0, 0.0, 0.0))
    b = KeyPose(1.0, (0.3, 0.0, 0.2), (1.0, 0.0, 0.0, 0.0))
    pos, _ = pose_between(a, b, 0.25)
    assert pos == pytest.approx([0.075, 0.0, 0.2])


def test_a_turn_about_a_pivot_keeps_the_held_point_in_place():
    start, end = _roll()
    commands = interpolate([start, end], DT)
    held = np.array([_held_point(c.position, c.quat) for c in commands])
    assert np.abs(held - PIVOT).max() < 1e-9
    # the palm itself swings round the pivot: on a straight line it would pass through it
    palm = np.array([c.position for c in commands])
    assert np.linalg.norm(palm - PIVOT, axis=1) == pytest.approx(np.linalg.norm(ARM), abs=1e-9)
    assert palm[-1] == pytest.approx(end.position)


def test_a_rising_pivot_travels_on_a_straight_line_while_the_hand_turns():
    start, end = _roll(rise=0.03)
    for s in (0.0, 0.3, 0.7, 1.0):
        pos, quat = pose_between(start, end, s)
        assert _held_point(pos, quat) == pytest.approx(PIVOT + np.array([0.0, 0.0, 0.03 * s]), abs=1e-9)


def test_an_overshoot_of_a_turn_stays_on_its_arc():
    start, end = _roll()
    rest = KeyPose(1.0, end.position, end.quat, 1.0)
    keen = Humanity(timing_sigma=0.0, hesitation_prob=0.0, overshoot_prob=1.0, overshoot_frac=0.2)
    keys = humanize([start, end, rest], keen, np.random.default_rng(3))
    assert len(keys) == 4, "the turn ends at rest and should overshoot"
    past, back = keys[1], keys[2]  # past the end of the turn, then back to it
    assert past.pivot == end.pivot and back.pivot == end.pivot
    for c in interpolate(keys, DT):
        assert _held_point(c.position, c.quat) == pytest.approx(PIVOT, abs=1e-9)


def test_opening_the_hand_mid_turn_keeps_the_arc():
    start, end = _roll()
    keys = open_hand_at([start, end], 0.2)
    assert len(keys) == 4 and all(k.pivot == pytest.approx(end.pivot) for k in keys[1:])
    commands = interpolate(keys, DT)
    assert commands[-1].grip == 0.0
    for c in commands:
        assert _held_point(c.position, c.quat) == pytest.approx(PIVOT, abs=1e-9)


def test_opening_the_hand_mid_rising_turn_goes_on_about_the_travelled_pivot():
    start, end = _roll(rise=0.03)
    keys = open_hand_at([start, end], 0.2)
    commands = interpolate(keys, DT)
    assert commands[-1].position == pytest.approx(end.position, abs=1e-9)
    # the held point still rises on its straight line, monotonically, and never leaves it
    held = np.array([_held_point(c.position, c.quat) for c in commands])
    assert np.abs(held[:, :2] - PIVOT[:2]).max() < 1e-9
    assert np.all(np.diff(held[:, 2]) >= -1e-12) and held[-1, 2] == pytest.approx(PIVOT[2] + 0.03)
