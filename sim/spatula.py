"""The spatula: a handle and a thin tapered blade on a spring-damped hinge (the paper's dampened joints).

Spatula frame (the base, the handle): origin at the handle's centre, +x along the handle towards the
blade, z up when it lies flat. The blade hangs from a revolute hinge about +y at the handle's +x end,
bent up from the handle's axis by ``rest_angle`` at rest (a turner: the handle rises from the blade
towards the hand, the blade lies flatter). Pressed against the griddle the blade bends further up
against the hinge spring ``tau = -k q - c dq/dt`` (q the hinge angle from rest, rad), applied every step.

Blade frame (link 0): origin at the hinge, +x to the front edge; its underside is flat (z = -t_root/2)
and its top tapers from ``blade_thickness_root`` at the hinge to ``blade_thickness_edge`` at the edge,
so the edge can slide under a pancake.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from sim.config import SpatulaConfig
from sim.scene import BaseState
from sim.transforms import from_axis_angle, multiply, rotate, to_wxyz, to_xyzw

HANDLE_LINK = 0
CCD_RADIUS = 0.0015
"""m, swept-sphere radius of the spatula's continuous collision detection."""
NECK = 0.012
"""m, gap between the hinge and the handle's front end."""
"""The handle is link 0; the blade is the base (pybullet's collision margin is settable on a base only,
and the thin blade needs a small one)."""


def blade_vertices(cfg: SpatulaConfig) -> np.ndarray:
    """Corners (8, 3) of the tapered blade in the blade frame (m)."""
    length, w, t0, t1 = cfg.blade_length, cfg.blade_width, cfg.blade_thickness_root, cfg.blade_thickness_edge
    z0 = -0.5 * t0
    out = []
    for y in (-0.5 * w, 0.5 * w):
        out += [(0.0, y, z0), (0.0, y, z0 + t0), (length, y, z0), (length, y, z0 + t1)]
    return np.array(out)


def blade_edge_local(cfg: SpatulaConfig) -> np.ndarray:
    """Centre of the blade's front edge on its underside, blade frame (3,) m."""
    return np.array([cfg.blade_length, 0.0, -0.5 * cfg.blade_thickness_root])


class Spatula:
    """The spatula body in ``client``, its handle centred at ``position`` (default ``cfg.position``).

    The multibody's base is the blade (frame at the hinge) and link 0 the handle; the handle's link
    frame is at the hinge too, the handle box reaching back along its -x behind a short neck.
    """

    def __init__(
        self,
        client: BulletClient,
        cfg: SpatulaConfig,
        position: Sequence[float] | None = None,
        margin: float = 0.0002,
    ):
        self.client = client
        self.cfg = cfg
        hx, hy, hz = cfg.handle_size
        # Handle centre in the handle frame: behind a neck of NECK m and raised so that its underside
        # is level with the hinge (it never hangs below the blade's plane).
        self._handle_offset = np.array([-0.5 * hx - NECK, 0.0, 0.5 * hz])
        handle_shape = client.createCollisionShape(
            pybullet.GEOM_BOX,
            halfExtents=(0.5 * hx, 0.5 * hy, 0.5 * hz),
            collisionFramePosition=self._handle_offset,
        )
        verts = blade_vertices(cfg)
        blade_shape = client.createCollisionShape(pybullet.GEOM_MESH, vertices=verts.tolist())
        length, w = cfg.blade_length, cfg.blade_width
        self._blade_com = np.array([0.42 * length, 0.0, 0.0])
        yaw = from_axis_angle((0, 0, 1), cfg.yaw)
        centre = np.asarray(position if position is not None else cfg.position, dtype=np.float64)
        hinge = centre - rotate(yaw, self._handle_offset)
        blade_q = multiply(yaw, from_axis_angle((0, 1, 0), -cfg.rest_angle))
        self.body = client.createMultiBody(
            baseMass=cfg.blade_mass,
            baseCollisionShapeIndex=blade_shape,
            baseVisualShapeIndex=-1,  # (a viewer draws the blade from blade_vertices)
            basePosition=hinge.tolist(),
            baseOrientation=to_xyzw(blade_q),
            baseInertialFramePosition=self._blade_com.tolist(),
            linkMasses=[cfg.handle_mass],
            linkCollisionShapeIndices=[handle_shape],
            linkVisualShapeIndices=[-1],
            linkPositions=[(0.0, 0.0, 0.0)],
            linkOrientations=[to_xyzw(from_axis_angle((0, 1, 0), cfg.rest_angle))],
            linkInertialFramePositions=[self._handle_offset.tolist()],
            linkInertialFrameOrientations=[(0, 0, 0, 1)],
            linkParentIndices=[0],
            linkJointTypes=[pybullet.JOINT_REVOLUTE],
            linkJointAxis=[(0.0, 1.0, 0.0)],
        )
        m = cfg.blade_mass
        client.changeDynamics(
            self.body,
            -1,
            localInertiaDiagonal=(
                m * w * w / 12,
                m * length * length / 12,
                m * (w * w + length * length) / 12,
            ),
            lateralFriction=cfg.blade_friction,
            collisionMargin=margin,
            ccdSweptSphereRadius=CCD_RADIUS,  # the thin blade would tunnel through the griddle when dropped
        )
        mh = cfg.handle_mass
        client.changeDynamics(
            self.body,
            HANDLE_LINK,
            localInertiaDiagonal=(
                mh * (hy * hy + hz * hz) / 12,
                mh * (hx * hx + hz * hz) / 12,
                mh * (hx * hx + hy * hy) / 12,
            ),
            jointLowerLimit=-cfg.hinge_limit,
            jointUpperLimit=cfg.hinge_limit,
            lateralFriction=0.9,
            ccdSweptSphereRadius=CCD_RADIUS,
        )
        client.setJointMotorControl2(self.body, HANDLE_LINK, pybullet.VELOCITY_CONTROL, force=0.0)
        self.links = (-1, HANDLE_LINK)

    def apply_hinge_spring(self) -> float:
        """Apply this step's spring-damper torque on the hinge; returns the bend q (rad, + blade up)."""
        q, dq = self.client.getJointState(self.body, HANDLE_LINK)[:2]
        tau = -self.cfg.hinge_stiffness * q - self.cfg.hinge_damping * dq
        self.client.setJointMotorControl2(self.body, HANDLE_LINK, pybullet.TORQUE_CONTROL, force=tau)
        return q

    def bend(self) -> float:
        """The hinge's bend from rest (rad, + is the blade bent further up)."""
        return float(self.client.getJointState(self.body, HANDLE_LINK)[0])

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Handle centre (3,) m and handle orientation (4,) wxyz, world frame."""
        s = self.client.getLinkState(self.body, HANDLE_LINK, computeForwardKinematics=True)
        q = to_wxyz(s[5])
        return np.array(s[4]) + rotate(q, self._handle_offset), q

    def blade_pose(self, base: BaseState) -> tuple[np.ndarray, np.ndarray]:
        """Blade frame origin (the hinge, 3,) m and orientation (4,) wxyz, world frame, from the
        spatula's ``base`` state (the blade is the base)."""
        q = np.array(base.quat)
        return np.array(base.pos) - rotate(q, self._blade_com), q

    @staticmethod
    def blade_pitch(base: BaseState) -> float:
        """Angle (rad) of the blade's +x below the horizontal (positive: edge pointing down), from the
        spatula's ``base`` state (the blade is the base, so its orientation is the blade's)."""
        s = float(rotate(base.quat, (1.0, 0.0, 0.0))[2])
        s = -1.0 if s < -1.0 else 1.0 if s > 1.0 else s  # np.clip's result (a NaN stays NaN), cheaper
        return float(-np.arcsin(s))
