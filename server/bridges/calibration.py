"""From the Hydra base station's frame to the kitchen's world frame, by a docking pose.

The *docking pose* is a fixed hand pose above the counter (by default the kitchen's hand start,
0.25 m above the griddle's centre, palm down). Calibrating captures the controller's pose in the
base frame while the player holds it where the hand should be at that pose (the *reference*);
afterwards a controller pose ``(p, q)`` maps to the hand pose

    position   = dock_position + scale * R_align (p - ref_position)
    quaternion = (a * q * ref_quaternion^-1 * a^-1) * dock_quaternion

``R_align`` (quaternion ``a``) turns the base frame's axes (x right, y towards the player, z down)
into the kitchen's (x right, y away from the player, z up) for a player at the counter's -y side
facing +y: a half turn about x. So moving the controller 10 cm to the right moves the hand 10 cm
along +x, raising it raises the hand, and turning it by an angle about any axis turns the hand by
that angle about the same axis as the kitchen sees it. ``scale`` (dimensionless) trades reach for
precision.

The calibration is a small JSON file (:meth:`Calibration.save`), by default
``$XDG_CONFIG_HOME/pancake/hydra-calibration.json``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from server.bridges.errors import BridgeError
from sim.config import KitchenConfig
from sim.transforms import conjugate, multiply, normalize, rotate

ALIGN_QUAT = (0.0, 1.0, 0.0, 0.0)
"""wxyz, base-station frame -> kitchen frame: a half turn about x (y and z flip sign)."""
DOCK_POSITION = KitchenConfig().hand_start
"""m, world frame: the docking pose's position (the kitchen's hand start)."""
DOCK_QUATERNION = KitchenConfig().hand_start_quat
"""wxyz: the docking pose's orientation (the kitchen's hand start)."""
CALIBRATION_VERSION = 1


def default_calibration_path() -> Path:
    """``$XDG_CONFIG_HOME/pancake/hydra-calibration.json`` (``~/.config`` when unset)."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "pancake" / "hydra-calibration.json"


def _vector(name: str, value: Sequence[float], size: int) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected {size} finite numbers, got {value!r}")
    return tuple(float(v) for v in arr)


def _unit(name: str, value: Sequence[float]) -> tuple[float, ...]:
    q = _vector(name, value, 4)
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"{name}: a unit quaternion (wxyz) is needed, got norm {norm:.4f}")
    return tuple(c / norm for c in q)


@dataclass(frozen=True)
class Calibration:
    """The reference controller pose (base frame, m and wxyz), the docking pose it stands for
    (world frame) and the motion ``scale``."""

    ref_position: tuple[float, float, float]
    ref_quaternion: tuple[float, float, float, float]
    dock_position: tuple[float, float, float] = DOCK_POSITION
    dock_quaternion: tuple[float, float, float, float] = DOCK_QUATERNION
    scale: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "ref_position", _vector("ref_position", self.ref_position, 3))
        object.__setattr__(self, "ref_quaternion", _unit("ref_quaternion", self.ref_quaternion))
        object.__setattr__(self, "dock_position", _vector("dock_position", self.dock_position, 3))
        object.__setattr__(self, "dock_quaternion", _unit("dock_quaternion", self.dock_quaternion))
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"scale: must be a positive number, got {self.scale!r}")

    @classmethod
    def capture(cls, positions: np.ndarray, quaternions: np.ndarray, scale: float = 1.0) -> Calibration:
        """The calibration whose reference is the mean of controller samples ``positions`` (n, 3) m
        and ``quaternions`` (n, 4) wxyz (averaged in the first sample's hemisphere)."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        quaternions = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4)
        if len(positions) == 0 or len(positions) != len(quaternions):
            raise ValueError("calibration needs at least one controller sample")
        signs = np.sign(quaternions @ quaternions[0])
        signs[signs == 0] = 1.0
        mean_q = normalize((quaternions * signs[:, None]).mean(axis=0))
        return cls(ref_position=tuple(positions.mean(axis=0)), ref_quaternion=tuple(mean_q), scale=scale)

    def apply(self, position: Sequence[float], quaternion: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """The hand pose (position (3,) m, unit quaternion (4,) wxyz, world frame) for a controller
        pose in the base frame."""
        offset = np.asarray(position, dtype=np.float64) - self.ref_position
        out_p = np.asarray(self.dock_position) + self.scale * rotate(ALIGN_QUAT, offset)
        delta_base = multiply(quaternion, conjugate(self.ref_quaternion))
        delta_world = multiply(multiply(ALIGN_QUAT, delta_base), conjugate(ALIGN_QUAT))
        return out_p, normalize(multiply(delta_world, self.dock_quaternion))

    def to_dict(self) -> dict:
        return {
            "version": CALIBRATION_VERSION,
            **{k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()},
        }

    def save(self, path: Path) -> None:
        """Write the calibration as JSON to ``path`` (its folder is created)."""
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        tmp.replace(path)  # a crash mid-write never leaves half a file

    @classmethod
    def load(cls, path: Path) -> Calibration:
        """Read a calibration written by :meth:`save`; :class:`BridgeError` says what is wrong."""
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise BridgeError(f"{path}: no calibration file; create one with --calibrate") from None
        except (OSError, json.JSONDecodeError) as exc:
            raise BridgeError(f"{path}: not a readable calibration file ({exc}); redo --calibrate") from None
        if not isinstance(data, dict) or data.get("version") != CALIBRATION_VERSION:
            raise BridgeError(
                f"{path}: not a version {CALIBRATION_VERSION} calibration file; redo --calibrate"
            )
        fields = {k: v for k, v in data.items() if k != "version"}
        try:
            return cls(**fields)
        except (TypeError, ValueError) as exc:
            raise BridgeError(f"{path}: bad calibration ({exc}); redo --calibrate") from None
