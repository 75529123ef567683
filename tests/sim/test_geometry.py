"""Procedural geometry: the hand URDF, the pancake mesh and the cooking footprint fit."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from sim.config import CookingConfig, HandConfig
from sim.cooking import count_blobs, footprint, pancake_shape
from sim.hand_urdf import hand_urdf, write_hand_urdf
from sim.pancake import PancakeShape, pancake_mesh
from sim.transforms import from_euler, multiply, normalize, rotate, slerp, to_rotvec, to_wxyz, to_xyzw


def test_hand_urdf_has_palm_three_fingers_and_an_opposed_thumb(tmp_path):
    root = ET.fromstring(hand_urdf(HandConfig()))
    joints = [j.get("name") for j in root.iter("joint")]
    assert len(joints) == 12
    assert joints[9:] == ["thumb_abd", "thumb_mcp", "thumb_ip"]
    assert {j.split("_")[0] for j in joints} == {"index", "middle", "ring", "thumb"}
    path = write_hand_urdf(HandConfig(), tmp_path)
    assert path.read_text() == hand_urdf(HandConfig())
    assert write_hand_urdf(HandConfig(), tmp_path) == path  # same config, same file


def test_pancake_mesh_volume_and_tapered_rim():
    shape = PancakeShape(0.05, 0.04, 0.008, 0.01)
    verts, faces = pancake_mesh(shape)
    assert faces.max() < len(verts)
    full = math.pi * 0.05 * 0.04 * 0.008
    assert 0.6 * full < shape.volume() < full  # the tapered rim and bevel take some volume
    bottom = verts[np.isclose(verts[:, 2], 0.0)]
    top = verts[np.isclose(verts[:, 2], 0.008)]
    assert np.abs(bottom[:, 0]).max() < 0.05 and np.abs(top[:, 0]).max() < 0.05  # widest above the griddle
    with pytest.raises(ValueError):
        PancakeShape(0.05, 0.05, 0.0, 0.01)


def test_footprint_of_a_disc_of_particles_gives_its_size_and_volume():
    spacing = 0.004
    g = np.arange(-0.06, 0.0601, spacing)
    xx, yy = np.meshgrid(g, g)
    pts = np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, 0.002)], axis=1)
    pts = pts[np.hypot(pts[:, 0], pts[:, 1]) <= 0.05]
    cfg = CookingConfig()
    fp = footprint(pts + np.array([0.02, -0.01, 0.0]), 2 * spacing**3, spacing, cfg)  # two layers: ~8 mm deep
    assert fp.blobs == 1
    assert fp.diameter == pytest.approx(0.1, rel=0.08)
    assert fp.centre == pytest.approx((0.02, -0.01), abs=1e-3)
    shape = pancake_shape(fp, cfg, cfg.rim_width)
    assert shape.thickness > cfg.min_thickness
    assert shape.volume() == pytest.approx(fp.volume, rel=1e-6)  # the pancake holds the batter's volume


def test_two_separate_puddles_are_two_blobs():
    a = np.random.default_rng(0).uniform(-0.02, 0.02, (200, 2))
    n, labels = count_blobs(np.concatenate([a, a + np.array([0.1, 0.0])]), 0.01)
    assert n == 2 and len(set(labels.tolist())) == 2


def test_quaternion_helpers_agree_with_each_other():
    q = from_euler(0.3, -0.2, 1.0)
    assert np.allclose(to_wxyz(to_xyzw(q)), q)
    r = multiply(q, normalize([1, 0.2, 0.1, -0.3]))
    v = rotate(r, (1.0, 2.0, 3.0))
    assert np.linalg.norm(v) == pytest.approx(math.sqrt(14))
    assert np.linalg.norm(to_rotvec(slerp(q, q, 0.5) * -1.0)) == pytest.approx(np.linalg.norm(to_rotvec(q)))
    with pytest.raises(ValueError):
        normalize([0, 0, 0, 0])
