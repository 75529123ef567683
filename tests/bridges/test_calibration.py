"""The docking-pose calibration: base-frame motions map to the same motions in the kitchen."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from server.bridges.calibration import DOCK_POSITION, DOCK_QUATERNION, Calibration
from server.bridges.errors import BridgeError
from sim.transforms import angle_between, from_axis_angle, multiply

REF_P = (0.05, -0.30, -0.20)  # m, base frame (x right, y towards the player, z down)
REF_Q = tuple(from_axis_angle((0.3, -1.0, 0.4), 1.1))


@pytest.fixture
def cal():
    return Calibration(ref_position=REF_P, ref_quaternion=REF_Q)


def test_the_reference_pose_maps_to_the_docking_pose(cal):
    p, q = cal.apply(REF_P, REF_Q)
    np.testing.assert_allclose(p, DOCK_POSITION, atol=1e-12)
    assert angle_between(q, DOCK_QUATERNION) < 1e-7
    assert DOCK_POSITION[2] > 0.1  # above the griddle


@pytest.mark.parametrize(
    ("base_move", "kitchen_move"),
    [
        ((0.1, 0.0, 0.0), (0.1, 0.0, 0.0)),  # right stays right (+x)
        ((0.0, 0.0, -0.1), (0.0, 0.0, 0.1)),  # up (base -z) is up (+z)
        ((0.0, -0.1, 0.0), (0.0, 0.1, 0.0)),  # away from the player (base -y) is +y
    ],
)
def test_translations_keep_their_direction(cal, base_move, kitchen_move):
    p, _ = cal.apply(np.add(REF_P, base_move), REF_Q)
    np.testing.assert_allclose(p - np.asarray(DOCK_POSITION), kitchen_move, atol=1e-12)


def test_scale_scales_the_motion_only():
    cal = Calibration(ref_position=REF_P, ref_quaternion=REF_Q, scale=0.5)
    p, _ = cal.apply(np.add(REF_P, (0.2, 0.0, 0.0)), REF_Q)
    np.testing.assert_allclose(p, np.add(DOCK_POSITION, (0.1, 0.0, 0.0)), atol=1e-12)


def test_rotations_turn_the_hand_about_the_matching_kitchen_axis(cal):
    # turning the controller 30 deg about the base's down axis (base +z) turns the hand 30 deg about
    # the kitchen's down axis (-z), i.e. -30 deg about +z
    turn = from_axis_angle((0.0, 0.0, 1.0), math.radians(30))
    _, q = cal.apply(REF_P, multiply(turn, REF_Q))
    expected = multiply(from_axis_angle((0.0, 0.0, -1.0), math.radians(30)), DOCK_QUATERNION)
    assert angle_between(q, expected) < 1e-7
    # rolling about the base's right axis (x) rolls about the kitchen's x
    roll = from_axis_angle((1.0, 0.0, 0.0), 0.4)
    _, q = cal.apply(REF_P, multiply(roll, REF_Q))
    assert angle_between(q, multiply(roll, DOCK_QUATERNION)) < 1e-7


def test_capture_averages_samples_across_the_quaternion_sign():
    rng = np.random.default_rng(0)
    positions = np.asarray(REF_P) + rng.normal(0.0, 1e-3, size=(60, 3))
    quats = np.array([REF_Q] * 60)
    quats[::2] *= -1.0  # the same rotation, either sign
    cal = Calibration.capture(positions, quats)
    np.testing.assert_allclose(cal.ref_position, REF_P, atol=1e-3)
    assert angle_between(cal.ref_quaternion, REF_Q) < 1e-7
    with pytest.raises(ValueError, match="at least one"):
        Calibration.capture(np.zeros((0, 3)), np.zeros((0, 4)))


def test_save_and_load_round_trip(tmp_path, cal):
    path = tmp_path / "cfg" / "hydra-calibration.json"
    cal.save(path)
    assert Calibration.load(path) == cal
    assert json.loads(path.read_text())["version"] == 1


def test_bad_files_say_to_recalibrate(tmp_path, cal):
    path = tmp_path / "cal.json"
    with pytest.raises(BridgeError, match="no calibration file; create one with --calibrate"):
        Calibration.load(path)
    path.write_text("{not json")
    with pytest.raises(BridgeError, match="redo --calibrate"):
        Calibration.load(path)
    data = cal.to_dict()
    data["ref_quaternion"] = [0.0, 0.0, 0.0, 0.0]
    path.write_text(json.dumps(data))
    with pytest.raises(BridgeError, match=r"ref_quaternion.*unit quaternion"):
        Calibration.load(path)
    path.write_text(json.dumps({**cal.to_dict(), "version": 99}))
    with pytest.raises(BridgeError, match="version 1"):
        Calibration.load(path)
