"""Tick phase locking: a session's ticks follow shortly after its controller's poses arrive.

A worker reads the newest pose once per command tick (1/60 s by default), and a client streams
poses at about the same rate. Left alone, the two clocks keep whatever phase they start with, so a
pose may wait up to a whole tick before it becomes the hand's target. :class:`PhaseLock` watches how
long the poses waited (arrival in the server to their use) and nudges the tick deadline, by at most
``step_s`` per tick, until the typical wait (the median over the last ``window`` poses) is
``margin_s``: enough slack that a pose arriving a little late still makes its tick. It acts only on
a steady stream (waits within :data:`MAX_SPREAD_S` of each other). The tick period, and so the
simulated time per tick, stays; only when ticks happen within a period moves.
"""

from __future__ import annotations

from collections import deque
from statistics import quantiles

MARGIN_S = 0.003
"""The wait aimed at (s): poses arrive this long before the tick that uses them."""
STEP_S = 0.0005
"""The largest shift of one tick's deadline (s)."""
GAIN = 0.1
"""Share of the phase error corrected per tick: small, since the median it is measured by lags the
ticks by half a window (a larger gain overshoots, and a tick that runs before its pose misses it)."""
WINDOW = 31
"""Poses over which the typical wait is taken."""
MIN_POSES = 10
"""Fewer recent poses than this (no steady stream) leave the phase alone."""
MAX_SPREAD_S = 0.004
"""Waits spread wider than this (s, interquartile range) mean the poses arrive irregularly (a loaded
machine, a jittery network, a client at another rate): then there is no phase to lock to, and the
ticks are left alone rather than chased around the period (which would run the session fast)."""


class PhaseLock:
    """Suggests per tick how much earlier (s; negative: later) the next tick should run."""

    def __init__(
        self,
        margin_s: float = MARGIN_S,
        step_s: float = STEP_S,
        window: int = WINDOW,
        min_poses: int = MIN_POSES,
        max_spread_s: float = MAX_SPREAD_S,
    ) -> None:
        if not (margin_s >= 0 and step_s > 0 and window >= min_poses >= 1):
            raise ValueError(
                f"need margin_s >= 0, step_s > 0 and window >= min_poses >= 1, got "
                f"{margin_s}, {step_s}, {window}, {min_poses}"
            )
        self.margin_s = margin_s
        self.step_s = step_s
        self.min_poses = min_poses
        self.max_spread_s = max_spread_s
        self._waits: deque[float] = deque(maxlen=window)

    def observe(self, wait_s: float) -> None:
        """A pose waited ``wait_s`` (s) from its arrival to the tick that used it."""
        self._waits.append(wait_s)

    def reset(self) -> None:
        """Forget the waits (the stream stopped, or its timing changed)."""
        self._waits.clear()

    def shift(self) -> float:
        """How much earlier to run the next tick (s, within +-``step_s``); 0 without a steady stream."""
        if len(self._waits) < self.min_poses:
            return 0.0
        q1, q2, q3 = quantiles(self._waits, n=4)
        if q3 - q1 > self.max_spread_s:
            return 0.0
        return max(-self.step_s, min(self.step_s, GAIN * (q2 - self.margin_s)))
