"""Key-pose motions: timed hand poses interpolated into a 60 Hz command stream.

A motion is a list of :class:`KeyPose` (time s, palm position m, orientation wxyz, grip); between two
keys the pose moves along a minimum-jerk profile (``ease``) or at constant speed. These only move the
hand: what happens to the cup, the batter, the spatula and the pancake is up to the physics.

:func:`spatula_grasp_keys`, :func:`flip_keys` and :func:`pour_keys` are the scripted motions the tests
and the outcome-map sweep use; they are parameterised by the quantities the paper says decide the
outcome (blade angle and slide speed; pour height and place).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from sim.config import KitchenConfig
from sim.episode import PhaseResult
from sim.kitchen import Command, Kitchen, KitchenState
from sim.spatula import NECK
from sim.transforms import conjugate, from_axis_angle, multiply, rotate, slerp


@dataclass(frozen=True)
class KeyPose:
    """The hand's target at time ``t`` (s): palm ``position`` (3,) m, ``quat`` (4,) wxyz, ``grip``.

    ``ease`` shapes the segment that ends here: minimum jerk (True) or constant speed (False).
    ``pivot`` (3,) m, world frame: the segment that ends here turns the hand rigidly about this point
    (a held object's point there stays put, as in a wrist roll) while the point itself moves on a
    straight line to where this key puts it, instead of moving the palm along a straight line.
    """

    t: float
    position: Sequence[float]
    quat: Sequence[float]
    grip: float = 0.0
    ease: bool = True
    pivot: Sequence[float] | None = None


def pose_between(a: KeyPose, b: KeyPose, s: float) -> tuple[np.ndarray, np.ndarray]:
    """The pose (position (3,) m, quat (4,) wxyz) a fraction ``s`` of the way from ``a`` to ``b``:
    orientation by slerp; position on a straight line, or turned about ``b.pivot`` (which travels
    its own straight line) when set. ``s`` > 1 extrapolates (an overshoot)."""
    quat = slerp(a.quat, b.quat, s)
    if b.pivot is None:
        return np.asarray(a.position) + s * (np.asarray(b.position) - np.asarray(a.position)), quat
    arm = np.asarray(a.position) - np.asarray(b.pivot)
    return np.asarray(b.pivot) + s * _pivot_travel(a, b) + rotate(
        multiply(quat, conjugate(a.quat)), arm
    ), quat


def _pivot_travel(a: KeyPose, b: KeyPose) -> np.ndarray:
    """(3,) m: how far the pivot of the turn from ``a`` to ``b`` travels: what the rotation alone
    leaves of the way to ``b``'s position."""
    arm = np.asarray(a.position) - np.asarray(b.pivot)
    return np.asarray(b.position) - np.asarray(b.pivot) - rotate(multiply(b.quat, conjugate(a.quat)), arm)


def min_jerk(s: float) -> float:
    """Minimum-jerk progress 10 s^3 - 15 s^4 + 6 s^5 for s in [0, 1]."""
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def interpolate(keys: Sequence[KeyPose], dt: float) -> list[Command]:
    """Commands every ``dt`` s from ``keys[0].t`` to ``keys[-1].t`` (keys sorted by time)."""
    if not keys:
        return []
    times = [k.t for k in keys]
    if any(b < a for a, b in itertools.pairwise(times)):
        raise ValueError(f"key poses must be sorted by time, got {times}")
    out: list[Command] = []
    n = math.floor((keys[-1].t - keys[0].t) / dt + 1e-9)
    j = 0
    for i in range(1, n + 1):
        t = keys[0].t + i * dt
        while j < len(keys) - 2 and t > keys[j + 1].t:
            j += 1
        a, b = keys[j], keys[j + 1]
        span = b.t - a.t
        s = 1.0 if span <= 0 else min(1.0, max(0.0, (t - a.t) / span))
        if b.ease:
            s = min_jerk(s)
        pos, quat = pose_between(a, b, s)
        grip = a.grip + s * (b.grip - a.grip)
        out.append(Command(tuple(pos), tuple(quat), float(grip)))
    return out


def hand_for_object(
    obj_pos: np.ndarray, obj_quat: np.ndarray, rel_pos: np.ndarray, rel_quat: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Palm pose that puts a held object at ``obj_pos``/``obj_quat`` given the object's pose in the
    palm frame (``rel_pos``, ``rel_quat``)."""
    hq = multiply(obj_quat, conjugate(rel_quat))
    hp = obj_pos - rotate(hq, rel_pos)
    return hp, hq


def relative_pose(
    st: KitchenState, obj_pos: np.ndarray, obj_quat: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pose of an object (given in the world) in the palm frame of the hand in state ``st``: what a
    player sees of an object in the hand."""
    iq = conjugate(st.hand_quat)
    return rotate(iq, obj_pos - st.hand_pos), multiply(iq, obj_quat)


SPATULA_GRASP_QUAT = from_axis_angle((0.0, 0.0, 1.0), -math.pi / 2)
"""Palm down, fingers pointing -y across the handle (which lies along +x)."""


def spatula_grasp_keys(cfg: KitchenConfig, start: Sequence[float], t0: float = 0.0) -> list[KeyPose]:
    """Take the spatula from its stand: above the handle's back, down, close, lift to 0.15 m."""
    sp = cfg.spatula
    hx, _, hz = sp.handle_size
    yaw_q = from_axis_angle((0, 0, 1), sp.yaw)
    grip_point = np.array(sp.position) + rotate(yaw_q, (-0.3 * hx, 0.0, 0.0))
    palm_half = 0.5 * cfg.hand.palm_size[2]
    q = multiply(yaw_q, SPATULA_GRASP_QUAT)
    # Palm over the handle, shifted so the handle lies under the finger roots.
    offset = rotate(q, (-0.02, 0.0, 0.0))
    above = grip_point + offset + np.array([0.0, 0.0, 0.5 * hz + palm_half + 0.06])
    touch = grip_point + offset + np.array([0.0, 0.0, 0.5 * hz + palm_half + 0.008])
    lifted = touch + np.array([0.0, 0.0, 0.12])
    start = np.asarray(start, dtype=np.float64)
    return [
        KeyPose(t0, start, q, 0.0),
        KeyPose(t0 + 0.8, above, q, 0.0),
        KeyPose(t0 + 1.3, touch, q, 0.0),
        KeyPose(t0 + 1.7, touch, q, 1.0),
        KeyPose(t0 + 1.9, touch, q, 1.0),
        KeyPose(t0 + 2.5, lifted, q, 1.0),
    ]


def flip_keys(
    cfg: KitchenConfig,
    rel: tuple[np.ndarray, np.ndarray],
    pancake_xy: Sequence[float],
    pancake_radius: float,
    blade_angle: float,
    slide_speed: float,
    start_pos: Sequence[float],
    start_quat: Sequence[float],
    t0: float,
    release_at: float | None = None,
    lift: float = 0.08,
    turn_time: float = 0.5,
    shift: float = 0.07,
) -> list[KeyPose]:
    """Slide under the pancake and turn it, holding the spatula whose pose in the palm is ``rel``.

    The blade approaches along +x at ``blade_angle`` (rad, edge down from the griddle plane, the
    unbent blade's angle) and slides at ``slide_speed`` (m/s) from 3 cm before the pancake's rim to
    90 % of its radius past its centre; then it lifts by ``lift`` m while levelling and moving ``shift`` m
    along +y (the roll throws the pancake towards -y), and rolls the spatula half a turn about its
    handle in ``turn_time`` s, raising it as the roll lowers the blade's edge. ``release_at`` (s
    after ``t0``) opens the hand at that moment (a failure fixture). Returns key poses from ``t0``.
    """
    sp = cfg.spatula
    px, py = pancake_xy
    handle_offset = np.array([-0.5 * sp.handle_size[0] - NECK, 0.0, 0.5 * sp.handle_size[2]])
    rest = sp.rest_angle

    def handle_at_edge(edge: np.ndarray, pitch: float) -> tuple[np.ndarray, np.ndarray]:
        """Handle centre and orientation that put the unbent blade's edge at ``edge`` with ``pitch``."""
        hq = from_axis_angle((0, 1, 0), pitch + rest)
        bq = multiply(hq, from_axis_angle((0, 1, 0), -rest))
        hinge = edge - rotate(bq, (sp.blade_length, 0.0, -0.5 * sp.blade_thickness_root))
        return hinge + rotate(hq, handle_offset), hq

    def hand(centre: np.ndarray, hq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return hand_for_object(centre, hq, rel[0], rel[1])

    z_press = -0.002  # the edge target just below the griddle top: the blade presses and bends
    x0 = px - pancake_radius - 0.03
    x1 = px + 0.9 * pancake_radius
    pre = hand(*handle_at_edge(np.array([x0, py, 0.03]), blade_angle))
    down = hand(*handle_at_edge(np.array([x0, py, z_press]), blade_angle))
    end = hand(*handle_at_edge(np.array([x1, py, z_press]), blade_angle))
    t_slide = (x1 - x0) / slide_speed
    # Lift with the blade level, shifted sideways by ``shift`` m against the throw of the roll.
    lift_x = x1 + 0.5 * sp.blade_length - 0.9 * pancake_radius
    lift_edge = np.array([lift_x, py + shift, lift])
    lift_centre, lift_q = handle_at_edge(lift_edge, 0.0)
    up = hand(lift_centre, lift_q)
    # The turn: half a roll about the handle's own axis (a wrist roll). The palm swings round the
    # handle (on a straight line the handle would swing out by the palm's distance from it and
    # sling the pancake), and the handle rises by as much as the roll lowers the blade's edge: the
    # handle rises to the hand, so a roll about it leaves the blade pitched edge-down, and a low
    # lift would strike the griddle with the edge.
    turned_q = multiply(lift_q, from_axis_angle((1, 0, 0), math.pi * 0.999))
    turned_edge = lift_centre + rotate(multiply(turned_q, conjugate(lift_q)), lift_edge - lift_centre)
    rise = max(0.0, lift_edge[2] - turned_edge[2])
    turned = hand(lift_centre + np.array([0.0, 0.0, rise]), turned_q)
    roll = {"pivot": tuple(lift_centre)}
    keys = [
        KeyPose(t0, start_pos, start_quat, 1.0),
        KeyPose(t0 + 1.0, pre[0], pre[1], 1.0),
        KeyPose(t0 + 1.5, down[0], down[1], 1.0),
        KeyPose(t0 + 1.7, down[0], down[1], 1.0),
        KeyPose(t0 + 1.7 + t_slide, end[0], end[1], 1.0, ease=False),
        KeyPose(t0 + 2.4 + t_slide, up[0], up[1], 1.0),
        KeyPose(t0 + 2.4 + t_slide + turn_time, turned[0], turned[1], 1.0, **roll),
        # Hold while the pancake falls free, then out of the landing zone: up, then back.
        KeyPose(t0 + 2.9 + t_slide + turn_time, turned[0], turned[1], 1.0),
        KeyPose(t0 + 3.2 + t_slide + turn_time, turned[0] + np.array([0.0, 0.0, 0.1]), turned[1], 1.0),
        KeyPose(t0 + 3.7 + t_slide + turn_time, turned[0] + np.array([-0.2, 0.0, 0.1]), turned[1], 1.0),
    ]
    if release_at is not None:
        keys = open_hand_at(keys, t0 + release_at)
    return keys


def open_hand_at(keys: Sequence[KeyPose], t: float, duration: float = 0.1) -> list[KeyPose]:
    """``keys`` with the hand opening from ``t`` (s) over ``duration`` s and staying open after.

    The keys between ``t`` and ``t + duration`` are dropped; a turn about a pivot that is cut goes on
    about where its pivot has travelled to by then."""
    grip0 = next((k.grip for k in reversed(keys) if k.t <= t), keys[0].grip)
    opening, pivot_then = _cut(keys, t, grip0)
    opened, pivot_after = _cut(keys, t + duration, 0.0)
    after = [replace(k, grip=0.0) for k in keys if k.t > t + duration]
    if after and after[0].pivot is not None and pivot_after is not None:
        after[0] = replace(after[0], pivot=pivot_after)
    return [k for k in keys if k.t < t] + [opening, replace(opened, pivot=pivot_then)] + after


def _cut(keys: Sequence[KeyPose], t: float, grip: float) -> tuple[KeyPose, tuple | None]:
    """The key at time ``t`` on the path of ``keys`` (with ``grip``; on a turn, with its pivot), and
    where that turn's pivot is at ``t`` (None off a turn)."""
    for a, b in itertools.pairwise(keys):
        if a.t <= t <= b.t:
            s = 0.0 if b.t == a.t else (t - a.t) / (b.t - a.t)
            s = min_jerk(s) if b.ease else s
            pos, quat = pose_between(a, b, s)
            moved = None if b.pivot is None else tuple(np.asarray(b.pivot) + s * _pivot_travel(a, b))
            return KeyPose(t, pos, quat, grip, pivot=b.pivot), moved
    return KeyPose(t, keys[-1].position, keys[-1].quat, grip), None


CUP_GRASP_QUAT = from_axis_angle((1.0, 0.0, 0.0), math.pi / 2)
"""Palm facing +y (towards the cup from its -y side), fingers along +x, thumb up."""


def cup_grasp_keys(
    cfg: KitchenConfig,
    start: Sequence[float],
    t0: float = 0.0,
    start_quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
) -> list[KeyPose]:
    """Take the cup from the counter: round behind it (from ``start``/``start_quat``), in from -y,
    close round it, lift it 0.12 m."""
    cc, hand = cfg.cup, cfg.hand
    x, y = cc.position
    z = cfg.scene.counter_top_z + cc.wall + 0.45 * cc.height
    palm_y = y - cc.radius - cc.wall - 0.5 * hand.palm_size[2] - 0.002
    touch = np.array([x - 0.03, palm_y, z])
    away = touch + np.array([0.0, -0.07, 0.0])
    high = away + np.array([0.0, 0.0, 0.15])
    lifted = touch + np.array([0.0, 0.0, 0.12])
    q = CUP_GRASP_QUAT
    start = np.asarray(start, dtype=np.float64)
    q_start = np.asarray(start_quat, dtype=np.float64)
    return [
        KeyPose(t0, start, q_start, 0.0),
        KeyPose(t0 + 0.8, high, q, 0.0),  # round behind the cup, turning on the way
        KeyPose(t0 + 1.3, away, q, 0.0),
        KeyPose(t0 + 1.7, touch, q, 0.0),
        KeyPose(t0 + 2.1, touch, q, 1.0),
        KeyPose(t0 + 2.2, touch, q, 1.0),
        KeyPose(t0 + 2.8, lifted, q, 1.0),
    ]


def pour_keys(
    rel: tuple[np.ndarray, np.ndarray],
    spot: Sequence[float],
    height: float,
    start_pos: Sequence[float],
    start_quat: Sequence[float],
    t0: float,
    tilt: float = math.radians(130),
    tilt_time: float = 1.2,
    hold: float = 1.5,
) -> list[KeyPose]:
    """Carry the held cup (pose ``rel`` in the palm) over ``spot`` (x, y) m with its bottom ``height`` m
    above the griddle, tilt it by ``tilt`` rad about -x (the mouth towards +y) in ``tilt_time`` s, hold,
    and set it upright again. The batter's fall point is the physics' business."""
    cup_p = np.array([spot[0], spot[1] - 0.04, height])
    upright = hand_for_object(cup_p, np.array([1.0, 0.0, 0.0, 0.0]), rel[0], rel[1])
    tilted = hand_for_object(cup_p, from_axis_angle((1.0, 0.0, 0.0), -tilt), rel[0], rel[1])
    return [
        KeyPose(t0, start_pos, start_quat, 1.0),
        KeyPose(t0 + 1.0, upright[0], upright[1], 1.0),
        KeyPose(t0 + 1.0 + tilt_time, tilted[0], tilted[1], 1.0),
        KeyPose(t0 + 1.0 + tilt_time + hold, tilted[0], tilted[1], 1.0),
        KeyPose(t0 + 1.6 + tilt_time + hold, upright[0], upright[1], 1.0),
    ]


def play_pour(
    kitchen: Kitchen, spot: Sequence[float], height: float, seed: int = 0, cook_wait: float = 3.0, **kw: float
) -> list[PhaseResult]:
    """Reset ``kitchen`` (a pour-phase config), take the cup and pour with :func:`pour_keys`, then wait
    up to ``cook_wait`` s for the pancake to form; returns the judged results."""
    cfg = kitchen.config
    st = kitchen.reset(seed)
    kitchen.run(interpolate(cup_grasp_keys(cfg, st.hand_pos, start_quat=st.hand_quat), cfg.command_dt))
    st = kitchen.state
    rel = relative_pose(st, st.cup_pos, st.cup_quat)
    keys = pour_keys(rel, spot, height, st.hand_pos, st.hand_quat, kitchen.t, **kw)
    kitchen.run(interpolate(keys, cfg.command_dt))
    for _ in range(round(cook_wait / cfg.command_dt)):
        if kitchen.done or kitchen.state.pancake_present:
            break
        kitchen.step(Command(keys[-1].position, keys[-1].quat, 1.0))
    return kitchen.judge()


def play_flip(
    kitchen: Kitchen,
    blade_angle: float,
    slide_speed: float,
    seed: int = 0,
    release_at: float | None = None,
    settle: float = 1.5,
    **flip_kwargs: float,
) -> list[PhaseResult]:
    """Reset ``kitchen`` (a flip-phase config), take the spatula and play :func:`flip_keys`.

    The spatula's pose in the palm is read after the grasp, as a player sees what they hold.
    After the motion the hand holds still for ``settle`` s; returns the judged results.
    """
    cfg = kitchen.config
    st = kitchen.reset(seed)
    kitchen.run(interpolate(spatula_grasp_keys(cfg, st.hand_pos), cfg.command_dt))
    st = kitchen.state
    rel = relative_pose(st, st.spatula_pos, st.spatula_quat)
    radius = 0.25 * (cfg.pancake.diameter[0] + cfg.pancake.diameter[1])
    xy = st.pancake_pos[:2] if st.pancake_present else np.array(cfg.pancake.position)
    keys = flip_keys(
        cfg,
        rel,
        xy,
        radius,
        blade_angle,
        slide_speed,
        st.hand_pos,
        st.hand_quat,
        kitchen.t,
        release_at=release_at,
        **flip_kwargs,
    )
    kitchen.run(interpolate(keys, cfg.command_dt))
    if not kitchen.done:
        kitchen.hold(settle)
    return kitchen.judge()
