"""The One-Euro filter (Casiez, Roussel and Vogel, "1 € Filter: A Simple Speed-based Low-pass
Filter for Noisy Input in Interactive Systems", CHI 2012) for positions and orientations.

A first-order low-pass filter whose cutoff rises with the signal's speed: at rest a low cutoff
removes the tracker's jitter, in fast motion a high one removes the lag. Per sample, with the time
step ``dt`` (s) and ``alpha(fc) = 1 / (1 + tau / dt)``, ``tau = 1 / (2 pi fc)``:

    speed   = |x - x_hat_prev| / dt                      (of the previous filtered value)
    s_hat   = s_hat_prev + alpha(d_cutoff) (speed - s_hat_prev)
    cutoff  = min_cutoff + beta * s_hat
    x_hat   = x_hat_prev + alpha(cutoff) (x - x_hat_prev)

Vectors use the norm of their rate of change (one cutoff for all components, so a motion is not
distorted); quaternions use the angular speed (rad/s) and move by slerp along the short arc.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from sim.transforms import angle_between, slerp

MIN_DT = 1e-6
"""s; two samples closer than this (a clock that did not advance) are treated as this far apart."""


@dataclass(frozen=True)
class OneEuroConfig:
    """Parameters of one filter. ``beta`` is in cutoff Hz per unit of speed: per m/s for positions,
    per rad/s for orientations."""

    min_cutoff_hz: float = 1.0  # Hz, the cutoff at rest: lower removes more jitter, lags more
    beta: float = 0.5  # Hz per unit/s, how fast the cutoff rises with speed
    d_cutoff_hz: float = 1.0  # Hz, cutoff of the speed estimate itself

    def __post_init__(self) -> None:
        for name in ("min_cutoff_hz", "d_cutoff_hz"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be a positive number of Hz, got {value!r}")
        if not (math.isfinite(self.beta) and self.beta >= 0):
            raise ValueError(f"beta: must be >= 0, got {self.beta!r}")


def smoothing_factor(cutoff_hz: float, dt: float) -> float:
    """``alpha`` of a first-order low-pass filter with cutoff ``cutoff_hz`` sampled every ``dt`` s."""
    tau = 1.0 / (2.0 * math.pi * cutoff_hz)
    return 1.0 / (1.0 + tau / dt)


class _Speed:
    """The low-passed speed and the adaptive cutoff it sets."""

    def __init__(self, config: OneEuroConfig) -> None:
        self.config = config
        self.value = 0.0

    def cutoff(self, speed: float, dt: float) -> float:
        self.value += smoothing_factor(self.config.d_cutoff_hz, dt) * (speed - self.value)
        return self.config.min_cutoff_hz + self.config.beta * self.value


class _OneEuro:
    """The filter's state and step, for a signal with a distance (for the speed) and a blend (the
    low-pass step from the previous filtered value towards the new sample)."""

    def __init__(self, config: OneEuroConfig | None = None) -> None:
        self.config = config or OneEuroConfig()
        self.reset()

    def reset(self) -> None:
        """Forget the past: the next sample passes through unchanged."""
        self._value: np.ndarray | None = None
        self._t = 0.0
        self._speed = _Speed(self.config)

    def _step(
        self,
        x: np.ndarray,
        t: float,
        distance: Callable[[np.ndarray, np.ndarray], float],
        blend: Callable[[np.ndarray, np.ndarray, float], np.ndarray],
    ) -> np.ndarray:
        if self._value is None:
            self._value, self._t = x.copy(), t
            return self._value.copy()
        dt = max(t - self._t, MIN_DT)
        cutoff = self._speed.cutoff(distance(self._value, x) / dt, dt)
        self._value = blend(self._value, x, smoothing_factor(cutoff, dt))
        self._t = t
        return self._value.copy()


def _euclidean(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(b - a))


def _lerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    return a + s * (b - a)  # exactly a when b == a: a constant passes unchanged


class OneEuroFilter(_OneEuro):
    """One-Euro filter of a vector signal ``(n,)`` sampled at times ``t`` (s, increasing)."""

    def __call__(self, x: Sequence[float], t: float) -> np.ndarray:
        """Filter the sample ``x`` taken at time ``t`` (s); returns the filtered value ``(n,)``."""
        return self._step(np.asarray(x, dtype=np.float64), t, _euclidean, _lerp)


class OneEuroQuaternionFilter(_OneEuro):
    """One-Euro filter of a unit quaternion (4,) wxyz sampled at times ``t`` (s, increasing)."""

    def __call__(self, q: Sequence[float], t: float) -> np.ndarray:
        """Filter the unit quaternion ``q`` (wxyz) taken at time ``t`` (s); returns a unit quaternion."""
        return self._step(np.asarray(q, dtype=np.float64), t, angle_between, slerp)
