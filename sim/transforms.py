"""Quaternion and pose helpers (wxyz everywhere; xyzw only at the pybullet boundary).

All quaternions are unit ``(4,)`` arrays ``(w, x, y, z)``; rotation vectors are ``(3,)`` axis * angle
in rad. Functions are plain numpy on single poses (the kitchen steps one pose at a time).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

IDENTITY_WXYZ = np.array([1.0, 0.0, 0.0, 0.0])


def to_xyzw(q_wxyz: Sequence[float]) -> tuple[float, float, float, float]:
    """wxyz -> pybullet's xyzw order."""
    return (float(q_wxyz[1]), float(q_wxyz[2]), float(q_wxyz[3]), float(q_wxyz[0]))


def to_wxyz(q_xyzw: Sequence[float]) -> np.ndarray:
    """pybullet's xyzw -> wxyz ``(4,)``."""
    return np.array([q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]], dtype=np.float64)


def normalize(q: Sequence[float]) -> np.ndarray:
    """Unit quaternion with non-negative w (the same rotation)."""
    q = np.asarray(q, dtype=np.float64)
    n = float(np.linalg.norm(q))
    if not math.isfinite(n) or n < 1e-12:
        raise ValueError(f"quaternion {list(q)} has no direction (norm {n})")
    q = q / n
    return -q if q[0] < 0 else q


def _plain(q: Sequence[float]) -> Sequence[float]:
    """A float64 vector's values as Python floats (the same numbers, several times faster to multiply
    than the numpy scalars its elements are); anything else, columns of quaternions included, as it
    is."""
    return q.tolist() if isinstance(q, np.ndarray) and q.dtype == np.float64 and q.ndim == 1 else q


def _product(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product ``a * b`` of two wxyz quaternions given as plain numbers."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def multiply(a: Sequence[float], b: Sequence[float]) -> np.ndarray:
    """Hamilton product ``a * b`` (apply b, then a) of wxyz quaternions: ``(4,)`` each, or ``(4, n)``
    columns of components (broadcast against a ``(4,)`` one)."""
    return np.array(_product(_plain(a), _plain(b)))


def conjugate(q: Sequence[float]) -> np.ndarray:
    """Inverse of a unit quaternion."""
    return np.array([q[0], -q[1], -q[2], -q[3]], dtype=np.float64)


def from_axis_angle(axis: Sequence[float], angle: float) -> np.ndarray:
    """Rotation of ``angle`` rad about ``axis`` (any length > 0), wxyz."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    s = math.sin(0.5 * angle)
    return np.array([math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s])


def norm(v: np.ndarray) -> float:
    """Euclidean length of a float64 vector, bit for bit ``np.linalg.norm(v)`` at a third of its cost.

    (``np.linalg.norm`` is ``sqrt(v.dot(v))``; the dot product runs in BLAS, whose rounding a plain
    float sum does not reproduce, so the results a simulation produced stay the same only this way.)
    """
    return math.sqrt(v.dot(v))


def _rotvec(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """Rotation vector (rad, angle in [0, pi]) of the unit quaternion (w, x, y, z), plain floats."""
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    s = norm(np.array((x, y, z)))
    if s < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    k = 2.0 * math.atan2(s, w) / s
    return (x * k, y * k, z * k)


def to_rotvec(q: Sequence[float]) -> np.ndarray:
    """Rotation vector (axis * angle, rad, angle in [0, pi]) of a unit quaternion."""
    return np.array(_rotvec(float(q[0]), float(q[1]), float(q[2]), float(q[3])))


def rotvec_between(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    """Rotation vector (3,) rad, world frame, that turns orientation ``b`` into ``a`` (of
    ``a * conjugate(b)``), as plain floats: the wrist controller's orientation error every step."""
    bw, bx, by, bz = _plain(b)
    return _rotvec(*_product(_plain(a), (float(bw), -float(bx), -float(by), -float(bz))))


def rotate(q: Sequence[float], v: Sequence[float]) -> np.ndarray:
    """Vector ``v`` (3,) rotated by the unit quaternion ``q``."""
    # Plain float arithmetic: this runs several times per physics step, where numpy's cross is slow.
    w, x, y, z = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return np.array(
        [vx + w * tx + y * tz - z * ty, vy + w * ty + z * tx - x * tz, vz + w * tz + x * ty - y * tx]
    )


class Slerp:
    """Spherical interpolation from ``a`` (s=0) to ``b`` (s=1) along the short arc, set up once for
    the many ``s`` of one segment (the kitchen interpolates every physics step between commands)."""

    def __init__(self, a: Sequence[float], b: Sequence[float]):
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        d = float(np.dot(a, b))
        if d < 0.0:
            b, d = -b, -d
        self._a, self._b = a, b
        self._linear = d > 0.9995  # nearly parallel: normalised linear interpolation
        if self._linear:
            self._delta = b - a
        else:
            self._theta = math.acos(min(1.0, d))
            self._sin = math.sin(self._theta)

    def __call__(self, s: float) -> np.ndarray:
        """The unit quaternion (4,) wxyz at ``s`` in [0, 1]."""
        if self._linear:
            out = self._a + s * self._delta
            return out / norm(out)
        sa = math.sin((1.0 - s) * self._theta) / self._sin
        sb = math.sin(s * self._theta) / self._sin
        return sa * self._a + sb * self._b


def slerp(a: Sequence[float], b: Sequence[float], s: float) -> np.ndarray:
    """Spherical interpolation from ``a`` (s=0) to ``b`` (s=1) along the short arc."""
    return Slerp(a, b)(s)


def angle_between(a: Sequence[float], b: Sequence[float]) -> float:
    """Rotation angle (rad, [0, pi]) taking orientation ``a`` to ``b``."""
    d = abs(float(np.dot(a, b)))
    return 2.0 * math.acos(min(1.0, d))


def from_euler(ax: float, ay: float, az: float) -> np.ndarray:
    """wxyz quaternion of extrinsic x-y-z Euler angles (rad), pybullet's convention."""
    qx = from_axis_angle((1.0, 0.0, 0.0), ax)
    qy = from_axis_angle((0.0, 1.0, 0.0), ay)
    qz = from_axis_angle((0.0, 0.0, 1.0), az)
    return multiply(qz, multiply(qy, qx))


def matrix(q: Sequence[float]) -> np.ndarray:
    """3x3 rotation matrix of the unit wxyz quaternion ``q`` (columns: the rotated axes)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
