"""The pancake: a rigid elliptic disc with a tapered rim, its mesh built procedurally.

Pancake frame: origin at the centre of its underside, +z out of its top (the uncooked side faces
+z after it forms; a flipped pancake has its +z pointing down). The underside is the full ellipse of
semi-axes (a, b); the rim tapers over ``rim`` (m) up to the top face, so a thin blade pushed along the
griddle meets a slope, not a wall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from sim.scene import BaseState
from sim.transforms import from_axis_angle, rotate, to_xyzw

SEGMENTS = 24
ANGULAR_DAMPING = 0.9
"""pybullet angular damping of the pancake (fraction of angular velocity removed per second)."""


@dataclass(frozen=True)
class PancakeShape:
    """Size of a pancake: semi-axes ``a`` (along its x) and ``b`` (m), ``thickness`` (m), ``rim`` (m).

    The profile across the rim (from the centre outwards): the flat underside reaches to
    ``a - BEVEL_FRACTION * rim``, bevels up to the full semi-axes at ``BEVEL_HEIGHT * thickness``, then
    tapers over ``rim`` up to the flat top. The bevel lifts the pancake's edge clear of the griddle, so a
    blade edge thinner than the bevel meets a slope that rides the pancake up onto it.
    """

    a: float
    b: float
    thickness: float
    rim: float

    def __post_init__(self) -> None:
        for name in ("a", "b", "thickness", "rim"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be > 0 m, got {v!r}")
        if self.rim >= 0.5 * min(self.a, self.b):
            raise ValueError(f"rim {self.rim} m must be under half the semi-axes ({self.a}, {self.b}) m")

    @property
    def diameter(self) -> float:
        """Mean diameter (m): twice the geometric mean of the semi-axes."""
        return 2.0 * math.sqrt(self.a * self.b)

    def volume(self) -> float:
        """Volume (m^3) of the pancake's mesh."""
        verts, faces = pancake_mesh(self)
        tri = verts[faces]
        return float(abs(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()) / 6.0)


BEVEL_FRACTION = 1.0
"""Width of the underside bevel as a fraction of the rim width."""
BEVEL_HEIGHT = 0.3
"""Height of the bevel (where the pancake is widest) as a fraction of its thickness."""


def pancake_mesh(shape: PancakeShape, segments: int = SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (3 n + 2, 3) m and outward triangles (6 n, 3) of the pancake in its frame."""
    ang = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    c, s = np.cos(ang), np.sin(ang)
    h = shape.thickness

    def ring(inset: float, z: float) -> np.ndarray:
        return np.stack([(shape.a - inset) * c, (shape.b - inset) * s, np.full(segments, z)], axis=1)

    rings = [ring(BEVEL_FRACTION * shape.rim, 0.0), ring(0.0, BEVEL_HEIGHT * h), ring(shape.rim, h)]
    verts = np.concatenate([*rings, [[0.0, 0.0, 0.0]], [[0.0, 0.0, h]]])
    n = segments
    cb, ct = 3 * n, 3 * n + 1
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(cb, j, i), (ct, 2 * n + i, 2 * n + j)]
        for r in range(2):
            lo, hi = r * n, (r + 1) * n
            faces += [(lo + i, lo + j, hi + j), (lo + i, hi + j, hi + i)]
    return verts, np.array(faces, dtype=np.int64)


def pancake_inertia(shape: PancakeShape, mass: float) -> tuple[float, float, float]:
    """Diagonal inertia (kg m^2) of an elliptic disc about its centre of mass."""
    h = shape.thickness
    return (
        mass * (shape.b**2 / 4 + h * h / 12),
        mass * (shape.a**2 / 4 + h * h / 12),
        mass * (shape.a**2 + shape.b**2) / 4,
    )


class Pancake:
    """A pancake body in ``client`` resting with its underside centre at ``position`` (3,) m, yawed ``yaw``."""

    def __init__(
        self,
        client: BulletClient,
        shape: PancakeShape,
        density: float,
        friction: float,
        position: tuple[float, float, float],
        yaw: float = 0.0,
    ):
        self.client = client
        self.shape = shape
        verts, faces = pancake_mesh(shape)
        col = client.createCollisionShape(pybullet.GEOM_MESH, vertices=verts.tolist())
        vis = client.createVisualShape(
            pybullet.GEOM_MESH,
            vertices=verts.tolist(),
            indices=faces.reshape(-1).tolist(),
            rgbaColor=(0.93, 0.78, 0.45, 1.0),
        )
        self.mass = density * shape.volume()
        self._com = np.array([0.0, 0.0, 0.45 * shape.thickness])  # centre of mass in the pancake frame
        quat = from_axis_angle((0.0, 0.0, 1.0), yaw)
        self.body = client.createMultiBody(
            baseMass=self.mass,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=tuple(float(v) for v in position),  # the link frame; pybullet reports the COM
            baseOrientation=to_xyzw(quat),
            baseInertialFramePosition=self._com.tolist(),
        )
        client.changeDynamics(
            self.body,
            -1,
            lateralFriction=friction,
            localInertiaDiagonal=pancake_inertia(shape, self.mass),
            linearDamping=0.0,
            # A cooked pancake is limp: it does not rock on its rim like a coin after landing.
            angularDamping=ANGULAR_DAMPING,
            rollingFriction=0.002,
            spinningFriction=0.002,
            restitution=0.0,
            ccdSweptSphereRadius=0.002,
        )
        self.links = (-1,)

    def pose(self, base: BaseState) -> tuple[np.ndarray, np.ndarray]:
        """Pancake frame origin (underside centre, 3,) m and orientation (4,) wxyz, world frame, from
        the pancake's ``base`` state (its centre of mass is the base's position)."""
        q = np.array(base.quat)
        return np.array(base.pos) - rotate(q, self._com), q

    @staticmethod
    def up(base: BaseState) -> np.ndarray:
        """The pancake's +z axis in the world (3,), from its ``base`` state."""
        return rotate(base.quat, (0.0, 0.0, 1.0))

    def remove(self) -> None:
        """Take the pancake out of the world."""
        self.client.removeBody(self.body)
