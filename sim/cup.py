"""The cup: a thin-walled open cylinder (a bottom disc and a ring of wall boxes) on the counter.

Cup frame: origin on the axis at the inside of the bottom, +z up along the axis. The batter's
boundary particles (fluid/) are sampled in this frame.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from sim.config import CupConfig
from sim.transforms import from_axis_angle, rotate, to_wxyz, to_xyzw


class Cup:
    """The cup body in ``client``, standing on the surface at height ``floor_z`` (m)."""

    def __init__(
        self, client: BulletClient, cfg: CupConfig, floor_z: float, xy: tuple[float, float] | None = None
    ):
        self.client = client
        self.cfg = cfg
        r, h, t, n = cfg.radius, cfg.height, cfg.wall, cfg.wall_segments
        shapes, positions, orientations, half_extents = [], [], [], []
        # Bottom: a flat disc (cylinder) under the inside floor.
        shapes.append(pybullet.GEOM_CYLINDER)
        positions.append((0.0, 0.0, -0.5 * t))
        orientations.append((0, 0, 0, 1))
        half_extents.append((0.0, 0.0, 0.0))
        seg = 2.0 * (r + t) * math.tan(math.pi / n) + 0.001
        for i in range(n):
            a = 2.0 * math.pi * i / n
            positions.append(((r + 0.5 * t) * math.cos(a), (r + 0.5 * t) * math.sin(a), 0.5 * h))
            orientations.append(to_xyzw(from_axis_angle((0, 0, 1), a)))
            shapes.append(pybullet.GEOM_BOX)
            half_extents.append((0.5 * t, 0.5 * seg, 0.5 * h))
        self._com = np.array([0.0, 0.0, 0.35 * h])  # centre of mass in the cup frame (m)
        col = client.createCollisionShapeArray(
            shapeTypes=shapes,
            radii=[r + t] + [0.0] * n,
            lengths=[t] + [0.0] * n,
            halfExtents=half_extents,
            collisionFramePositions=positions,
            collisionFrameOrientations=orientations,
        )
        x, y = xy if xy is not None else cfg.position
        self.body = client.createMultiBody(
            baseMass=cfg.mass,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=-1,  # (a viewer draws the cup from its config)
            basePosition=(x, y, floor_z + t),
            baseInertialFramePosition=self._com.tolist(),
        )
        client.changeDynamics(self.body, -1, lateralFriction=0.9)
        self.links = (-1,)

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Cup frame origin (3,) m (inside bottom centre) and orientation (4,) wxyz, world frame."""
        p, q = self.client.getBasePositionAndOrientation(self.body)
        q = to_wxyz(q)
        return np.array(p) - rotate(q, self._com), q

    def velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Linear velocity of the inertial frame (3,) m/s and angular velocity (3,) rad/s, world frame."""
        v, w = self.client.getBaseVelocity(self.body)
        return np.array(v), np.array(w)
