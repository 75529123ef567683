"""The four-finger hand in a pybullet world: a free-floating multibody whose fingers follow a grip.

The wrist (the palm, the URDF base) has no joint to the world: :class:`sim.controller.WristController`
pushes it with forces and torques. The fingers are position-controlled joints with limited torque.
Grip 0 is open, 1 closed; per-finger values (index, middle, ring, thumb) override the grip.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from sim.config import HandConfig
from sim.hand_urdf import write_hand_urdf
from sim.transforms import to_xyzw

N_JOINTS = 12
FINGER_JOINT_IDS = ((0, 1, 2), (3, 4, 5), (6, 7, 8), (9, 10, 11))  # index, middle, ring, thumb
FINGER_OF_JOINT = np.array(
    [next(f for f, ids in enumerate(FINGER_JOINT_IDS) if j in ids) for j in range(N_JOINTS)]
)
"""The finger (index into FINGER_JOINT_IDS) each joint 0..11 belongs to."""


class Hand:
    """The hand's body in ``client``, created at ``position`` (m) / ``quat_wxyz``.

    Attributes: ``body`` (pybullet id), ``links`` (-1 palm, then joints 0..11), ``mass`` (kg, all
    links), ``inertia`` (kg m^2, a scalar bound on the composite inertia about the palm centre).
    """

    def __init__(
        self, client: BulletClient, cfg: HandConfig, position: Sequence[float], quat_wxyz: Sequence[float]
    ):
        self.client = client
        self.cfg = cfg
        path = write_hand_urdf(cfg)
        self.body = client.loadURDF(str(path), tuple(position), to_xyzw(quat_wxyz), useFixedBase=False)
        if client.getNumJoints(self.body) != N_JOINTS:
            raise RuntimeError(f"hand URDF has {client.getNumJoints(self.body)} joints, expected {N_JOINTS}")
        self.links = tuple(range(-1, N_JOINTS))
        self.joint_ids = list(range(N_JOINTS))
        client.changeDynamics(self.body, -1, linearDamping=0.0, angularDamping=0.0)
        for link in self.links:
            client.changeDynamics(self.body, link, lateralFriction=1.0, spinningFriction=0.001)
        masses = [client.getDynamicsInfo(self.body, link)[0] for link in self.links]
        self.mass = float(sum(masses))
        self.inertia = self._composite_inertia()
        self._close = np.array(
            [cfg.finger_close_angle] * 9
            + [cfg.thumb_close_abduction, cfg.thumb_close_flexion, cfg.thumb_close_flexion]
        )
        self._cap = np.full(N_JOINTS, np.inf)
        self._targets = np.zeros(N_JOINTS)
        self.set_fingers(np.zeros(4))

    def _composite_inertia(self) -> float:
        """Largest principal inertia of the whole hand about the palm centre at reset (kg m^2)."""
        c = self.client
        base_pos = np.array(c.getBasePositionAndOrientation(self.body)[0])
        total = max(c.getDynamicsInfo(self.body, -1)[2])
        for j in self.joint_ids:
            info = c.getDynamicsInfo(self.body, j)
            pos = np.array(c.getLinkState(self.body, j)[0])
            total += max(info[2]) + info[0] * float(np.sum((pos - base_pos) ** 2))
        return float(total)

    # --- fingers ---------------------------------------------------------------------------------

    def set_fingers(self, values: Sequence[float]) -> None:
        """Drive the fingers to closure ``values`` (4,) in [0, 1]: index, middle, ring, thumb."""
        # Called every command: one gather and two whole-array operations, no per-finger indexing.
        values = np.asarray(values, dtype=np.float64).clip(0.0, 1.0)
        targets = np.minimum(values[FINGER_OF_JOINT] * self._close, self._cap)
        if (targets == self._targets).all() and hasattr(self, "_driven"):
            return
        self._targets = targets
        self._driven = True
        n = N_JOINTS
        self.client.setJointMotorControlArray(
            self.body,
            self.joint_ids,
            pybullet.POSITION_CONTROL,
            targetPositions=targets.tolist(),
            forces=[self.cfg.finger_force] * n,
            positionGains=[self.cfg.finger_gain] * n,
            velocityGains=[1.0] * n,
        )

    def joint_angles(self) -> np.ndarray:
        """Measured joint angles (12,) in rad."""
        return np.array([s[0] for s in self.client.getJointStates(self.body, self.joint_ids)])

    def finger_closure(self) -> np.ndarray:
        """Measured closure (4,) in [0, 1] per finger (mean over its joints of angle / closed angle)."""
        q = [s[0] for s in self.client.getJointStates(self.body, self.joint_ids)]
        c = self._close.tolist()  # plain floats: the same quotients, faster than numpy scalars
        out = [sum([q[j] / c[j] for j in ids]) / len(ids) for ids in FINGER_JOINT_IDS]
        return np.array([min(1.0, max(0.0, v)) for v in out])

    def cap_fingers(self, angles: np.ndarray | None) -> None:
        """Hold the fingers at most at ``angles`` (12,) rad (a grasped object's shape), None to free them."""
        self._cap = (
            np.full(N_JOINTS, np.inf) if angles is None else np.asarray(angles, dtype=np.float64).copy()
        )

    # --- wrist -----------------------------------------------------------------------------------

    def apply_wrench(
        self, force: Sequence[float], torque: Sequence[float], position: Sequence[float]
    ) -> None:
        """Apply ``force`` (N) at ``position`` (the palm centre, m) and ``torque`` (N m), world frame, this step."""
        c = self.client
        c.applyExternalForce(self.body, -1, force, position, pybullet.WORLD_FRAME)
        c.applyExternalTorque(self.body, -1, torque, pybullet.WORLD_FRAME)
