"""Moving rigid bodies as Akinci et al. 2012 boundary particles, and point samplers for them.

Each body is sampled once in its body frame (points [m], shape (N,3)); every substep the particles are
placed from the body's pose (position [m], quaternion wxyz) and given the rigid velocity
``v + omega x (x_b - c)`` [m/s]. The boundary particle volume is ``V_b = 1 / sum_k W(x_b - x_k)`` over
the particles of the same body (Akinci et al. 2012, eq. 4), and ``psi_b = rho0 V_b`` (eq. 5).
"""

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .kernels import poly6_np


def _grid_on_rect(u: float, v: float, spacing: float) -> np.ndarray:
    """Points (K,2) covering [-u,u] x [-v,v] with at most ``spacing`` between neighbours, edges included."""
    nu = max(1, math.ceil(2 * u / spacing))
    nv = max(1, math.ceil(2 * v / spacing))
    a = np.linspace(-u, u, nu + 1)
    b = np.linspace(-v, v, nv + 1)
    return np.stack(np.meshgrid(a, b, indexing="ij"), axis=-1).reshape(-1, 2)


def sample_box_surface(half_extents, spacing: float) -> np.ndarray:
    """Points on the surface of a box centred at the body origin, body frame.

    Args:
        half_extents: (3,) half sizes [m] (as pybullet's ``createCollisionShape(halfExtents=...)``).
        spacing: largest distance between neighbouring points [m]; use <= the fluid particle spacing.

    Returns:
        (N,3) float64 points [m]; edges and corners appear once.
    """
    he = np.asarray(half_extents, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(he)) or np.any(he <= 0):
        raise ValueError(f"half_extents must be 3 finite numbers > 0, got {half_extents!r}")
    if not math.isfinite(spacing) or spacing <= 0:
        raise ValueError(f"spacing must be a finite number > 0, got {spacing!r}")
    pts = []
    for axis in range(3):
        u_ax, v_ax = [a for a in range(3) if a != axis]
        uv = _grid_on_rect(he[u_ax], he[v_ax], spacing)
        for sign in (-1.0, 1.0):
            p = np.zeros((len(uv), 3))
            p[:, axis] = sign * he[axis]
            p[:, u_ax] = uv[:, 0]
            p[:, v_ax] = uv[:, 1]
            pts.append(p)
    allp = np.concatenate(pts)
    return np.unique(np.round(allp, 9), axis=0)


def sample_cylinder_cup(radius: float, height: float, spacing: float, wall_layers: int = 1) -> np.ndarray:
    """Points on an open-topped cylindrical cup, body frame: origin at the centre of the bottom, axis +z.

    Args:
        radius: inner radius [m] of the side wall.
        height: height of the side wall above the bottom [m].
        spacing: largest distance between neighbouring points [m]; use <= the fluid particle spacing.
        wall_layers: number of concentric layers (>= 1), each ``spacing`` further out / further down.

    Returns:
        (N,3) float64 points [m]: bottom discs at z = 0, -spacing, ... and side walls up to z = height.
    """
    for name, val in (("radius", radius), ("height", height), ("spacing", spacing)):
        if not math.isfinite(val) or val <= 0:
            raise ValueError(f"{name} must be a finite number > 0, got {val!r}")
    if not isinstance(wall_layers, int) or wall_layers < 1:
        raise ValueError(f"wall_layers must be an integer >= 1, got {wall_layers!r}")
    pts = []
    for layer in range(wall_layers):
        rad = radius + layer * spacing
        zb = -layer * spacing
        # bottom disc: rings of radius k*spacing
        pts.append(np.array([[0.0, 0.0, zb]]))
        nr = math.ceil(rad / spacing)
        for k in range(1, nr + 1):
            rk = rad * k / nr
            m = max(6, math.ceil(2 * math.pi * rk / spacing))
            th = np.arange(m) * 2 * math.pi / m
            pts.append(np.stack([rk * np.cos(th), rk * np.sin(th), np.full(m, zb)], axis=1))
        # side wall
        m = max(6, math.ceil(2 * math.pi * rad / spacing))
        th = np.arange(m) * 2 * math.pi / m
        nz = max(1, math.ceil((height - zb) / spacing))
        for z in np.linspace(zb, height, nz + 1)[1:]:
            pts.append(np.stack([rad * np.cos(th), rad * np.sin(th), np.full(m, z)], axis=1))
    return np.concatenate(pts)


def akinci_volumes(points: np.ndarray, h: float) -> np.ndarray:
    """V_b = 1 / sum_k W_poly6(x_b - x_k) over the same body's points (Akinci et al. 2012, eq. 4) [m^3]."""
    tree = cKDTree(points)
    pairs = tree.query_pairs(h, output_type="ndarray")
    delta = np.full(len(points), poly6_np(np.zeros(1), h)[0])
    if len(pairs):
        w = poly6_np(np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1), h)
        np.add.at(delta, pairs[:, 0], w)
        np.add.at(delta, pairs[:, 1], w)
    return 1.0 / delta


def quat_wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3,3) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of quaternions (w, x, y, z)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def advance_quat(q: np.ndarray, omega: np.ndarray, tau: float) -> np.ndarray:
    """Orientation after rotating at world-frame angular velocity omega [rad/s] for tau [s]."""
    ang = float(np.linalg.norm(omega)) * tau
    if ang < 1e-12:
        return q
    axis = omega / np.linalg.norm(omega)
    dq = np.concatenate([[math.cos(ang / 2)], math.sin(ang / 2) * axis])
    out = quat_mul(dq, q)
    return out / np.linalg.norm(out)


@dataclass
class BodyState:
    """Kinematic state of one body as given by the caller (world frame)."""

    name: str
    start: int  # first boundary particle index
    count: int  # number of boundary particles
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [m]
    quat_wxyz: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    linear_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [m/s]
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [rad/s]
    friction: float = 1.0  # scale of the viscous coupling (0 free slip, 1 the fluid's viscosity)
    reach: float = 0.0  # largest distance of a boundary point from the body origin [m]

    def pose_at(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), rotation matrix (3,3)) after moving with the current velocity for tau [s]."""
        pos = self.position + self.linear_velocity * tau
        rot = quat_wxyz_to_matrix(advance_quat(self.quat_wxyz, self.angular_velocity, tau))
        return pos, rot
