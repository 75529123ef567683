"""The hand: the wrist PID tracks the target, the fingers follow the grip, grasps are assisted."""

from __future__ import annotations

import numpy as np

from sim.episode import EventKind, HeldObject
from sim.kitchen import Command
from sim.motions import interpolate, spatula_grasp_keys
from sim.transforms import angle_between, from_euler


def test_wrist_holds_a_static_target(flip_kitchen):
    st = flip_kitchen.reset(0)
    target = Command(st.hand_pos + np.array([0.05, -0.03, 0.02]), from_euler(0.3, -0.2, 0.5), 0.0)
    flip_kitchen.hold(1.5, target)
    s = flip_kitchen.state
    assert np.linalg.norm(s.hand_pos - np.array(target.position)) < 0.002  # m
    assert angle_between(s.hand_quat, target.quat) < np.radians(1.0)


def test_wrist_follows_a_moving_target(flip_kitchen):
    st = flip_kitchen.reset(0)
    dt = flip_kitchen.config.command_dt
    start = st.hand_pos.copy()
    errors = []
    for i in range(1, 61):  # 0.5 m/s along x for one second
        r = flip_kitchen.step(Command(start + np.array([0.5 * i * dt, 0.0, 0.0]), st.hand_quat))
        if i > 20:
            errors.append(np.linalg.norm(r.state.hand_pos - r.state.target_pos))
    assert max(errors) < 0.01  # m


def test_fingers_follow_grip_and_per_finger_values(flip_kitchen):
    st = flip_kitchen.reset(0)
    flip_kitchen.hold(0.5, Command(st.hand_pos, st.hand_quat, 1.0))
    assert np.all(flip_kitchen.state.fingers > 0.9)
    flip_kitchen.hold(0.5, Command(st.hand_pos, st.hand_quat, 0.0, fingers=(1.0, 0.0, 0.0, 0.5)))
    f = flip_kitchen.state.fingers
    assert f[0] > 0.9 and f[1] < 0.1 and f[2] < 0.1 and 0.3 < f[3] < 0.7


def test_grasp_attaches_lifts_and_releases_the_spatula(flip_kitchen):
    cfg = flip_kitchen.config
    st = flip_kitchen.reset(0)
    results = flip_kitchen.run(interpolate(spatula_grasp_keys(cfg, st.hand_pos), cfg.command_dt))
    grasped = [e for r in results for e in r.events if e.kind is EventKind.SPATULA_GRASPED]
    assert len(grasped) == 1 and grasped[0].data["links"] >= 2
    s = flip_kitchen.state
    assert s.held is HeldObject.SPATULA
    assert s.spatula_pos[2] > cfg.spatula.position[2] + 0.08  # lifted off its stand
    r = flip_kitchen.hold(0.3, Command(s.target_pos, s.target_quat, 0.0))
    released = [e for x in r for e in x.events if e.kind is EventKind.SPATULA_RELEASED]
    assert released and released[0].data["reason"] == "opened"
    assert flip_kitchen.state.held is HeldObject.NONE


def test_open_hand_does_not_grasp(flip_kitchen):
    cfg = flip_kitchen.config
    st = flip_kitchen.reset(0)
    keys = spatula_grasp_keys(cfg, st.hand_pos)
    cmds = [Command(c.position, c.quat, 0.0) for c in interpolate(keys, cfg.command_dt)]
    flip_kitchen.run(cmds)
    assert flip_kitchen.state.held is HeldObject.NONE
    assert flip_kitchen.state.spatula_pos[2] < cfg.spatula.position[2] + 0.01
