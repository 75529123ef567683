"""Per-frame features: hand pose plus its first and second time derivatives.

A frame's raw pose is ``(x, y, z, ax, ay, az)``: position in m (world frame) and the unwrapped
extrinsic x-y-z Euler angles in rad. Its feature vector (:data:`FEATURE_NAMES`, 18 values) is the
pose smoothed, then its first derivative (m/s, rad/s) and its second derivative (m/s², rad/s²).

Derivatives use a *causal* Savitzky-Golay filter: at frame ``i`` a polynomial of degree
``polyorder`` is fitted by least squares to the last ``window`` frames ``i-window+1 .. i`` (time
steps of exactly ``1 / rate_hz``: the recorder's timestamps jitter, its frame rate does not) and
evaluated, with its derivatives, at frame ``i``. The least-squares fit averages out the recorder's
per-frame noise; being causal, the batch features of a whole segment equal the features the online
detector computes frame by frame (:class:`CausalFeatureFilter`), so training and serving agree.
The first ``window - 1`` frames of a segment use the frames available (a polynomial of degree
``min(polyorder, k - 1)`` through ``k`` frames; with one frame the derivatives are 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

POSE_NAMES = ("x", "y", "z", "ax", "ay", "az")
"""The raw pose channels: position (m) and unwrapped Euler angles (rad)."""

FEATURE_NAMES = (
    *POSE_NAMES,
    *(f"d{n}" for n in POSE_NAMES),
    *(f"dd{n}" for n in POSE_NAMES),
)
"""The 18 feature columns: pose, first derivative (per s), second derivative (per s²)."""

N_POSE = len(POSE_NAMES)
N_FEATURES = len(FEATURE_NAMES)

ELAPSED_TIME_NAME = "t"
"""The optional 19th column (:func:`with_elapsed_time`): seconds since the segment's first frame."""


def feature_names(elapsed_time: bool = False) -> tuple[str, ...]:
    """The feature columns: :data:`FEATURE_NAMES`, then ``"t"`` with ``elapsed_time``."""
    return (*FEATURE_NAMES, ELAPSED_TIME_NAME) if elapsed_time else FEATURE_NAMES


def with_elapsed_time(features: np.ndarray, rate_hz: float) -> np.ndarray:
    """``features`` ``(n, k)`` of one segment with a last column appended: the time of each frame
    since the segment's first frame, ``i / rate_hz`` s for row ``i``; shape ``(n, k + 1)``.

    The time prior of eq. 9 already tells the detector where in the segment it is; given to the
    frame classifiers too, it lets them tell a pose held too long (a pour that goes on) from the
    same pose held briefly, which no pose or derivative of one frame shows.
    """
    t = np.arange(features.shape[0], dtype=np.float64) / rate_hz
    return np.column_stack([features, t])


def causal_savgol_coefficients(window: int, polyorder: int, rate_hz: float) -> list[np.ndarray]:
    """Coefficient matrices of the causal Savitzky-Golay filter for every history length.

    Returns a list ``C`` of ``window`` arrays; ``C[k - 1]`` has shape ``(3, k)`` and maps the last
    ``k`` samples (oldest first) to ``(value, first derivative, second derivative)`` at the newest
    sample, for a step of ``1 / rate_hz`` s. Derivatives the local polynomial degree cannot express
    (``k <= 2`` for the second, ``k == 1`` for the first) are 0.
    """
    _check_filter(window, polyorder, rate_hz)
    dt = 1.0 / rate_hz
    out = []
    for k in range(1, window + 1):
        degree = min(polyorder, k - 1)
        tau = (np.arange(k, dtype=np.float64) - (k - 1)) * dt
        vander = np.vander(tau, degree + 1, increasing=True)
        fit = np.linalg.pinv(vander)
        coef = np.zeros((3, k))
        coef[0] = fit[0]
        if degree >= 1:
            coef[1] = fit[1]
        if degree >= 2:
            coef[2] = 2.0 * fit[2]
        out.append(coef)
    return out


def _check_filter(window: int, polyorder: int, rate_hz: float) -> None:
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 3:
        raise ValueError(f"window: must be an integer >= 3 frames, got {window!r}")
    if (
        isinstance(polyorder, bool)
        or not isinstance(polyorder, (int, np.integer))
        or not 2 <= polyorder < window
    ):
        raise ValueError(
            f"polyorder: must be an integer in [2, window - 1] = [2, {window - 1}], got {polyorder!r}"
        )
    if not isinstance(rate_hz, (int, float, np.floating)) or not math.isfinite(rate_hz) or rate_hz <= 0:
        raise ValueError(f"rate_hz: must be a positive frame rate in Hz, got {rate_hz!r}")


def pose_array(pos: np.ndarray, euler: np.ndarray) -> np.ndarray:
    """Stack position ``(n, 3)`` m and Euler angles ``(n, 3)`` rad into a pose array ``(n, 6)``.

    Raises ``ValueError`` on wrong shapes or non-finite values (naming the first bad frame).
    """
    pos = np.asarray(pos, dtype=np.float64)
    euler = np.asarray(euler, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 3 or euler.shape != pos.shape:
        raise ValueError(f"pos and euler must both have shape (n, 3), got {pos.shape} and {euler.shape}")
    pose = np.concatenate([pos, euler], axis=1)
    bad = ~np.isfinite(pose)
    if bad.any():
        frame, channel = np.argwhere(bad)[0]
        raise ValueError(
            f"non-finite pose value {pose[frame, channel]!r} in channel {POSE_NAMES[channel]!r} at frame {frame}"
        )
    return pose


def segment_features(
    pos: np.ndarray, euler: np.ndarray, rate_hz: float, window: int = 9, polyorder: int = 2
) -> np.ndarray:
    """Unstandardised features ``(n, 18)`` of a segment (columns :data:`FEATURE_NAMES`).

    ``pos``: ``(n, 3)`` hand positions in m; ``euler``: ``(n, 3)`` unwrapped angles in rad; frames at
    the constant ``rate_hz``. Row ``i`` depends on frames ``0..i`` only (see the module docstring).
    """
    pose = pose_array(pos, euler)
    coefs = causal_savgol_coefficients(window, polyorder, rate_hz)
    n = pose.shape[0]
    out = np.empty((n, 3, N_POSE))
    head = min(n, window - 1)
    for i in range(head):
        out[i] = coefs[i] @ pose[: i + 1]
    if n >= window:
        windows = np.lib.stride_tricks.sliding_window_view(pose, window, axis=0)  # (n-w+1, 6, w)
        out[window - 1 :] = np.einsum("dk,nck->ndc", coefs[window - 1], windows)
    return out.reshape(n, N_FEATURES)


@dataclass
class CausalFeatureFilter:
    """Incremental twin of :func:`segment_features`: one pose in, one feature row out.

    ``push(pos, euler)`` takes one frame's position (3,) m and Euler angles (3,) rad, unwraps the
    angles against the previous frame (:func:`sim.episode.unwrap_angles` semantics) and returns the
    frame's unstandardised feature vector ``(18,)``. ``reset()`` starts a new segment.
    """

    rate_hz: float
    window: int = 9
    polyorder: int = 2

    def __post_init__(self) -> None:
        self._coefs = causal_savgol_coefficients(self.window, self.polyorder, self.rate_hz)
        self._buffer = np.zeros((self.window, N_POSE))
        self.reset()

    def reset(self) -> None:
        """Forget the history (a new segment starts)."""
        self._count = 0
        self._previous: tuple[float, float, float] | None = None

    def push(self, pos: tuple[float, float, float], euler: tuple[float, float, float]) -> np.ndarray:
        """The feature vector ``(18,)`` of the newest frame (see the class docstring)."""
        ax, ay, az = float(euler[0]), float(euler[1]), float(euler[2])
        prev = self._previous
        if prev is not None:
            two_pi = 2.0 * math.pi
            ax += two_pi * round((prev[0] - ax) / two_pi)
            ay += two_pi * round((prev[1] - ay) / two_pi)
            az += two_pi * round((prev[2] - az) / two_pi)
        row = (float(pos[0]), float(pos[1]), float(pos[2]), ax, ay, az)
        if not all(map(math.isfinite, row)):
            raise ValueError(f"non-finite pose {row!r} at frame {self._count} of the segment")
        self._previous = (ax, ay, az)
        buf = self._buffer
        buf[:-1] = buf[1:]
        buf[-1] = row
        self._count += 1
        k = min(self._count, self.window)
        return (self._coefs[k - 1] @ buf[self.window - k :]).ravel()
